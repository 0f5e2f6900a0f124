/* test_mesh_ply.c - the PLY loader: ASCII and binary in both byte orders, bad headers
 * and bodies. */
#include "test_mesh_util.h"

/* ---- PLY --------------------------------------------------------------------------- */

static void test_ply_ascii(void)
{
    mesh_t m;
    const char *s = "ply\r\nformat ascii 1.0\r\ncomment hello\r\nobj_info x\r\n"
                    "element vertex 5\r\nproperty float x\r\nproperty float y\r\n"
                    "property double z\r\nproperty uchar red\r\nproperty list uchar int junk\r\n"
                    "element edge 1\r\nproperty int a\r\nproperty int b\r\n"
                    "element face 2\r\nproperty uchar flags\r\n"
                    "property list uint8 uint32 vertex_index\r\nend_header\r\n"
                    "0 0 0 255 0\r\n1 0 0 1 2 7 7\r\n1 1 0 3 0\r\n0 1 0 4 1 9\r\n"
                    "0.5 0.5 8 5 0\r\n"
                    "0 1\r\n"
                    "7 4 0 1 2 3\r\n9 3 0 1 4";
    CHECKF(load_str(s, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.nverts == 5 && m.ntris == 3);
    CHECK(m.lo[2] == 0 && m.hi[2] == 8 && orig(&m, 4, 2) == 8);
    CHECK(m.idx[3] == 0 && m.idx[4] == 2 && m.idx[5] == 3 && m.idx[8] == 4);
    mesh_free(&m);
}

static void test_ply_binary_both_endians(void)
{
    for (int be = 0; be < 2; be++) {
        bytes w;
        make_ply_binary(&w, be);
        mesh_t m;
        CHECKF(mesh_detect(w.b, w.n) == MESH_FMT_PLY, "detect");
        CHECKF(load(w.b, w.n, MESH_FMT_AUTO, &m) == 0, "be=%d: %s", be, g_err);
        CHECK(m.nverts == 4 && m.ntris == 3);
        CHECK(orig(&m, 1, 0) == 1e7 + 1.25 && orig(&m, 2, 1) == -2 && orig(&m, 3, 2) == 3);
        CHECK(m.offset[0] == 1e7 + 0.75 && m.offset[1] == -2.5 && m.offset[2] == 1.5);
        CHECK(m.idx[0] == 0 && m.idx[1] == 1 && m.idx[2] == 2);
        CHECK(m.idx[3] == 0 && m.idx[4] == 2 && m.idx[5] == 3);
        CHECK(m.idx[6] == 3 && m.idx[7] == 1 && m.idx[8] == 0);
        mesh_free(&m);
        /* every truncation fails cleanly, naming a byte offset */
        for (size_t cut = 0; cut < w.n; cut++) {
            int rc = load(w.b, cut, MESH_FMT_PLY, &m);
            CHECKF(rc != 0 && is_zeroed(&m), "cut %zu accepted", cut);
            CHECKF(strstr(g_err, "byte") || strstr(g_err, "line"), "cut %zu: %s", cut, g_err);
        }
        free(w.b);
    }
}

static void test_ply_bad(void)
{
    mesh_t m;
    const char *hdr = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
                      "property float x\nproperty float y\nproperty float z\n"
                      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
    size_t h = strlen(hdr);
    bytes w = {0};
    put_str(&w, hdr);
    for (int i = 0; i < 9; i++)
        put_f32(&w, (float)(i % 3 == 0));
    put_uint(&w, 3, 1);
    put_uint(&w, 0, 4);
    put_uint(&w, 1, 4);
    put_uint(&w, 2, 4);
    CHECKF(load(w.b, w.n, MESH_FMT_PLY, &m) == 0, "%s", g_err);
    mesh_free(&m);
    /* NaN coordinate at the second vertex's y */
    float nan = NAN;
    memcpy(w.b + h + 16, &nan, 4);
    char want[64];
    snprintf(want, sizeof want, "byte %zu: vertex coordinate is NaN", h + 16);
    CHECK_FAILS(load(w.b, w.n, MESH_FMT_PLY, &m), m, want);
    memset(w.b + h + 16, 0, 4);
    /* the face list lies about its length */
    w.b[h + 36] = 200;
    snprintf(want, sizeof want, "byte %zu: truncated face list", h + 36);
    CHECK_FAILS(load(w.b, w.n, MESH_FMT_PLY, &m), m, want);
    w.b[h + 36] = 2;
    CHECK_FAILS(load(w.b, w.n, MESH_FMT_PLY, &m), m, "has 2 vertices");
    w.b[h + 36] = 3;
    /* index out of range */
    w.b[h + 45] = 3;
    snprintf(want, sizeof want, "byte %zu: face 0: vertex index 3 out of range", h + 45);
    CHECK_FAILS(load(w.b, w.n, MESH_FMT_PLY, &m), m, want);
    free(w.b);
    /* absurd counts fail before allocating */
    const char *bomb = "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000000\n"
                       "property float x\nproperty float y\nproperty float z\n"
                       "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                       "0000000000000000000000000000000000000000";
    CHECK_FAILS(load_str(bomb, MESH_FMT_AUTO, &m), m, "byte");
    CHECK(strstr(g_err, "4000000000000"));
    /* ASCII problems, with line numbers */
    const char *a = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                    "property float y\nproperty float z\nelement face 1\n"
                    "property list uchar int vertex_indices\nend_header\n";
    char buf[1024];
    snprintf(buf, sizeof buf, "%s0 0 0\n1 0 nan\n0 1 0\n3 0 1 2\n", a);
    CHECK_FAILS(load_str(buf, MESH_FMT_PLY, &m), m, "line 11: vertex coordinate is NaN");
    snprintf(buf, sizeof buf, "%s0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", a);
    CHECK_FAILS(load_str(buf, MESH_FMT_PLY, &m), m, "line 13: list claims 4 entries but has 3");
    snprintf(buf, sizeof buf, "%s0 0 0\n1 0 0\n0 1 0\n3 0 1 2 1\n", a);
    CHECK_FAILS(load_str(buf, MESH_FMT_PLY, &m), m, "line 13: extra value");
    snprintf(buf, sizeof buf, "%s0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", a);
    CHECK_FAILS(load_str(buf, MESH_FMT_PLY, &m), m, "line 13: vertex index 3 out of range");
    snprintf(buf, sizeof buf, "%s0 0 0\n1 0 0\n", a);
    CHECK_FAILS(load_str(buf, MESH_FMT_PLY, &m), m, "line 9: header claims 3 'vertex' elements");
    snprintf(buf, sizeof buf, "%s0.0000 0.0000 0.0000\n1 0 0\n", a);
    CHECK_FAILS(load_str(buf, MESH_FMT_PLY, &m), m,
                "line 11: unexpected end of file after 2 of 3 'vertex' elements");
    snprintf(buf, sizeof buf, "%s0 0 0\n1 0 3.1+e2\n0 1 0\n3 0 1 2\n", a);
    CHECK_FAILS(load_str(buf, MESH_FMT_PLY, &m), m, "line 11: malformed number '3.1+e2'");
    CHECK_FAILS(load_str("ply\nformat ascii 1.0\nelement vertex 3\n", MESH_FMT_PLY, &m), m,
                "line 4: unexpected end of file in the header");
    CHECK_FAILS(load_str("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                         "property float y\nproperty float z\nend_header\n0 0 0\n",
                         MESH_FMT_PLY, &m),
                m, "line 7: no faces");
    CHECK_FAILS(load_str("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                         "property float y\nproperty list uchar int z\nelement face 1\n"
                         "property list uchar int vertex_indices\nend_header\n",
                         MESH_FMT_PLY, &m),
                m, "line 9: vertex element has no scalar 'z' property");
    CHECK_FAILS(load_str("ply\nformat xml 1.0\n", MESH_FMT_PLY, &m), m,
                "line 2: unknown PLY format 'xml'");
    CHECK_FAILS(load_str("ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\n",
                         MESH_FMT_PLY, &m),
                m, "line 4: unknown property type 'quad'");
}

static const test_case cases[] = {
    {"ply_ascii", test_ply_ascii},
    {"ply_binary_both_endians", test_ply_binary_both_endians},
    {"ply_bad", test_ply_bad},
    {NULL, NULL},
};

TEST_MAIN(cases)
