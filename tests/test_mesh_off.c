/* test_mesh_off.c - the OFF loader. */
#include "test_mesh_util.h"

/* ---- OFF --------------------------------------------------------------------------- */

static void test_off(void)
{
    mesh_t m;
    const char *s = "# made by hand\nOFF\n# counts follow\n\n5 2 0\n0 0 0\n1 0 0 # first\n"
                    "1 1 0\n0 1 0\n\n0.5 0.5 9\n4 0 1 2 3 255 0 0\n3 0 1 4 0.1 0.2 0.3 1.0\n";
    CHECK(mesh_detect(s, strlen(s)) == MESH_FMT_OFF);
    CHECKF(load_str(s, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.nverts == 5 && m.ntris == 3 && m.hi[2] == 9);
    CHECK(m.idx[3] == 0 && m.idx[4] == 2 && m.idx[5] == 3 && m.idx[8] == 4);
    mesh_free(&m);
    const char *c = "COFF 3 1 0\n0 0 0 1 0 0 1\n1 0 0 0 1 0 1\n0 1 0 0 0 1 1\n3 0 1 2";
    CHECKF(load_str(c, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 1);
    mesh_free(&m);
    CHECK_FAILS(load_str("OFF\n353535235358 6 0\n-0.5 -0.5 0.5\n0.5 -0.5 0.5\n", MESH_FMT_AUTO,
                         &m),
                m, "line 2: header claims 353535235358 vertices");
    CHECK_FAILS(load_str("OFF\n3 4\n0.1 0.2 0.3\n0.2 0.3 0.4\n0.3 0.4 0.5\n0\n2\r20\n4\n",
                         MESH_FMT_OFF, &m),
                m, "line 6: face has 0 vertices");
    CHECK_FAILS(load_str("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", MESH_FMT_OFF, &m), m,
                "line 6: face lists 4 vertices but has only 3 indices");
    CHECK_FAILS(load_str("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", MESH_FMT_OFF, &m), m,
                "line 6: vertex index 3 out of range");
    CHECK_FAILS(load_str("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 -1\n", MESH_FMT_OFF, &m), m,
                "line 6: vertex index -1 out of range");
    CHECK_FAILS(load_str("OFF\n3 1 0\n0 0 0\n1 0 1e19\n0 1 0\n3 0 1 2\n", MESH_FMT_OFF, &m), m,
                "line 4: vertex coordinate exceeds");
    CHECK_FAILS(load_str("OFF\n3 1 0\n0 0 0\n1 0\n0 1 0\n3 0 1 2\n", MESH_FMT_OFF, &m), m,
                "line 4: vertex has 2 coordinates");
    CHECK_FAILS(load_str("OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", MESH_FMT_OFF, &m), m,
                "line 6: unexpected end of file after 1 of 2 faces");
    CHECK_FAILS(load_str("OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n", MESH_FMT_OFF, &m), m,
                "line 2: the header declares 0 faces");
    CHECK_FAILS(load_str("OFF\nthree 1 0\n", MESH_FMT_OFF, &m), m, "line 2: malformed counts");
    CHECK_FAILS(load_str("OFF BINARY\n3 1 0\n", MESH_FMT_OFF, &m), m, "line 1: binary OFF");
    CHECK_FAILS(load_str("NOPE\n", MESH_FMT_OFF, &m), m, "line 1: not an OFF file");
}

static const test_case cases[] = {
    {"off", test_off},
    {NULL, NULL},
};

TEST_MAIN(cases)
