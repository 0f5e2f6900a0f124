/* test_mesh_stl.c - the STL loader: ASCII and binary. */
#include "test_mesh_util.h"

/* ---- STL --------------------------------------------------------------------------- */

static void test_stl_ascii(void)
{
    mesh_t m;
    const char *s = "solid one\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n"
                    "   vertex 1 0 0\n   vertex 0 1 0\n  endloop\n endfacet\nendsolid one\n"
                    "solid two\nFACET NORMAL 0 0 -1\nOUTER LOOP\nVERTEX 0 0 5\nVERTEX 0 1 5\n"
                    "VERTEX 1 1 5\nVERTEX 1 0 5\nENDLOOP\nENDFACET\nENDSOLID two";
    CHECK(mesh_detect(s, strlen(s)) == MESH_FMT_STL);
    CHECKF(load_str(s, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 3 && m.nverts == 7 && m.hi[2] == 5 && m.offset[2] == 2.5);
    CHECK(m.idx[3] == 3 && m.idx[4] == 4 && m.idx[5] == 5 && m.idx[8] == 6);
    mesh_free(&m);
    CHECK_FAILS(load_str("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                         "endloop\nendfacet\nendsolid\n",
                         MESH_FMT_STL, &m),
                m, "line 6: facet has 2 vertices");
    CHECK_FAILS(load_str("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                         "vertex 0 inf 0\nendloop\nendfacet\nendsolid\n",
                         MESH_FMT_STL, &m),
                m, "line 6: vertex coordinate is infinite");
    CHECK_FAILS(load_str("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                         "vertex 0 1 0\nendloop\n",
                         MESH_FMT_STL, &m),
                m, "line 7: unexpected end of file (expected 'endfacet')");
    CHECK_FAILS(load_str("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0\n",
                         MESH_FMT_STL, &m),
                m, "line 5: unexpected end of file (expected a number)");
    CHECK_FAILS(load_str("solid empty\nendsolid empty\n", MESH_FMT_AUTO, &m), m,
                "line 2: no facets");
}

static void test_stl_binary(void)
{
    bytes w;
    /* a header that starts with "solid" must not fool the detection */
    make_stl_binary(&w, 3, "solid but binary");
    mesh_t m;
    CHECK(mesh_detect(w.b, w.n) == MESH_FMT_STL);
    CHECKF(load(w.b, w.n, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 3 && m.nverts == 9 && m.degenerate == 0);
    CHECK(orig(&m, 4, 1) == 1e6 + 1.5 && m.lo[0] == 1e6 && m.hi[0] == 1e6 + 2.5);
    CHECK(m.idx[5] == 5);
    mesh_free(&m);
    /* truncated: the size no longer matches, so the header's "solid" would
     * suggest ASCII, but the content is binary */
    CHECK_FAILS(load(w.b, w.n - 7, MESH_FMT_STL, &m), m, "byte 184: truncated binary STL");
    CHECK_FAILS(load(w.b, 50, MESH_FMT_STL, &m), m, "byte 50: truncated binary STL header");
    float inf = INFINITY;
    memcpy(w.b + 84 + 50 + 12 + 20, &inf, 4);
    CHECK_FAILS(load(w.b, w.n, MESH_FMT_AUTO, &m), m, "byte 166: vertex coordinate is infinite");
    free(w.b);
    make_stl_binary(&w, 0, "empty");
    CHECK_FAILS(load(w.b, w.n, MESH_FMT_STL, &m), m, "byte 80: binary STL with 0 triangles");
    free(w.b);
    make_stl_binary(&w, 4, "limit");
    mesh_limits lim = {3, 0};
    CHECK(load_lim(w.b, w.n, MESH_FMT_STL, &lim, &m) == BVH_ELIMIT && is_zeroed(&m));
    CHECK(strstr(g_err, "byte 80") && strstr(g_err, "limit"));
    free(w.b);
}

static const test_case cases[] = {
    {"stl_ascii", test_stl_ascii},
    {"stl_binary", test_stl_binary},
    {NULL, NULL},
};

TEST_MAIN(cases)
