/* test_mesh_obj.c - the Wavefront OBJ loader: index forms, fans, line endings, number
 * parsing, the mesh frame, degeneracy, limits, bad input, streamed loading. */
#include "test_mesh_util.h"

/* ---- OBJ ------------------------------------------------------------------------ */

static void test_obj_basic(void)
{
    mesh_t m;
    const char *s = "# a square\nv 0 0 0\nv 2 0 0\nv 2 4 0\nv 0 4 -6\nf 1 2 3\nf 1 3 4\n";
    CHECKF(load_str(s, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.nverts == 4 && m.ntris == 2 && m.degenerate == 0);
    CHECK(m.offset[0] == 1 && m.offset[1] == 2 && m.offset[2] == -3);
    CHECK(m.lo[0] == 0 && m.lo[1] == 0 && m.lo[2] == -6);
    CHECK(m.hi[0] == 2 && m.hi[1] == 4 && m.hi[2] == 0);
    CHECK(m.pos[0] == -1 && m.pos[1] == -2 && m.pos[2] == 3);
    CHECK(orig(&m, 3, 2) == -6);
    CHECK(m.idx[0] == 0 && m.idx[1] == 1 && m.idx[2] == 2);
    CHECK(m.idx[3] == 0 && m.idx[4] == 2 && m.idx[5] == 3);
    CHECK(mesh_bytes(&m) == 4 * 12 + 2 * 12);
    float lo[3], hi[3];
    mesh_tri_bounds(&m, 1, lo, hi);
    CHECK(lo[0] == -1 && hi[0] == 1 && lo[1] == -2 && hi[1] == 2 && lo[2] == -3 && hi[2] == 3);
    mesh_free(&m);
    CHECK(m.pos == NULL && m.ntris == 0);
    mesh_free(&m); /* twice is harmless */
}

static void test_obj_index_forms(void)
{
    mesh_t m;
    const char *s = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n"
                    "vn 0 0 1\nf 1/1 2/2 3/3\nf 2//1 4//1 3//1\nf 1/1/1 2/2/1 4/3/1\n"
                    "f 3/1/ 2/2/ 1/3/\n";
    CHECKF(load_str(s, MESH_FMT_OBJ, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 4);
    const uint32_t want[12] = {0, 1, 2, 1, 3, 2, 0, 1, 3, 2, 1, 0};
    for (int i = 0; i < 12; i++)
        CHECKF(m.idx[i] == want[i], "idx[%d] = %u", i, m.idx[i]);
    mesh_free(&m);
}

static void test_obj_negative_indices(void)
{
    mesh_t m;
    const char *s = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 5 5 5\nf -4 -1 -2\nf 1/-1/-1 -3//-1 4\n";
    CHECKF(load_str(s, MESH_FMT_OBJ, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 3 && m.nverts == 4);
    CHECK(m.idx[0] == 0 && m.idx[1] == 1 && m.idx[2] == 2);
    CHECK(m.idx[3] == 0 && m.idx[4] == 3 && m.idx[5] == 2);
    CHECK(m.idx[6] == 0 && m.idx[7] == 1 && m.idx[8] == 3);
    mesh_free(&m);
}

static void test_obj_polygon_fan(void)
{
    mesh_t m;
    const char *s = "v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\nf 1 2 3 4 5\nf 5 4 3 2\n";
    CHECKF(load_str(s, MESH_FMT_OBJ, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 5);
    const uint32_t want[15] = {0, 1, 2, 0, 2, 3, 0, 3, 4, 4, 3, 2, 4, 2, 1};
    for (int i = 0; i < 15; i++)
        CHECKF(m.idx[i] == want[i], "idx[%d] = %u", i, m.idx[i]);
    mesh_free(&m);
}

static void test_obj_crlf_and_no_final_newline(void)
{
    mesh_t m;
    const char *s = "v 0 0 0\r\nv 1 0 0\r\n\r\nv 0 1 0 \r\nf 1 2 3\r\n";
    CHECKF(load_str(s, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 1 && m.nverts == 3);
    mesh_free(&m);
    /* no final newline, with the last line in every position of the padded tail */
    for (int pad = 0; pad < 80; pad++) {
        char buf[512];
        int n = snprintf(buf, sizeof buf, "v 0 0 0\nv 1 0 0\nv 0 1 0\n#%*s\nf 1 2 3", pad, "");
        CHECKF(load(buf, (size_t)n, MESH_FMT_OBJ, &m) == 0, "pad %d: %s", pad, g_err);
        CHECK(m.ntris == 1 && m.idx[2] == 2);
        mesh_free(&m);
        n = snprintf(buf, sizeof buf, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n#%*s", pad, "");
        CHECKF(load(buf, (size_t)n, MESH_FMT_OBJ, &m) == 0, "pad %d: %s", pad, g_err);
        mesh_free(&m);
        n = snprintf(buf, sizeof buf, "f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 %d.25", pad);
        CHECKF(load(buf, (size_t)n, MESH_FMT_OBJ, &m) == 0, "pad %d: %s", pad, g_err);
        CHECK(orig(&m, 2, 2) == pad + 0.25);
        mesh_free(&m);
    }
}

static void test_obj_long_lines(void)
{
    /* a 100 KB comment, a vertex line padded with spaces, a 3000-gon */
    const int n = 3000;
    size_t cap = 400000, len = 0;
    char *s = malloc(cap);
    s[len++] = '#';
    memset(s + len, 'x', 100000);
    len += 100000;
    s[len++] = '\n';
    for (int i = 0; i < n; i++) {
        double a = 2 * M_PI * i / n;
        len += (size_t)snprintf(s + len, cap - len, "v%s %.9f %.9f 0\n", i == 0 ? "          " : "",
                                cos(a), sin(a));
    }
    len += (size_t)snprintf(s + len, cap - len, "f");
    for (int i = 1; i <= n; i++)
        len += (size_t)snprintf(s + len, cap - len, " %d", i);
    mesh_t m;
    CHECKF(load(s, len, MESH_FMT_OBJ, &m) == 0, "%s", g_err);
    CHECK(m.nverts == (uint32_t)n && m.ntris == (uint32_t)n - 2);
    CHECK(m.idx[3 * (n - 3) + 2] == (uint32_t)n - 1);
    CHECK(mesh_ok(&m));
    mesh_free(&m);
    free(s);
}

static void test_obj_ignored_statements(void)
{
    mesh_t m;
    const char *s = "mtllib a.mtl\no thing\ng group1 group2\ns off\nusemtl red\n"
                    "v 0 0 0 1\nv 1 0 0 0.5 0.5 0.5\nv 0 1 0 # comment\n"
                    "vt 0.5 0.5\nvn 0 0 1\nvp 0.1\nl 1 2\np 1\n\tf 1 2 3 # trailing\n"
                    "curv2 1 2\ncstype bspline\n";
    CHECKF(load_str(s, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.nverts == 3 && m.ntris == 1);
    mesh_free(&m);
}

static void test_obj_number_formats(void)
{
    mesh_t m;
    const char *s = "v 2. +1 1e+2\nv 2.e-1 .5 -1E2\nv -0 +0.0 1e-2\nv 3.0e0 -.25 1.5E+1\n"
                    "v 0.000000000000000000000000123 1234567890123456789012e-5 -4e-320\n"
                    "f 1 2 3\nf 2 3 4\n";
    CHECKF(load_str(s, MESH_FMT_OBJ, &m) == 0, "%s", g_err);
    CHECK(m.lo[2] == -100 && m.hi[2] == 100);
    CHECK(m.lo[0] == 0 && m.hi[0] == 3 && m.hi[1] == 1234567890123456789012e-5);
    CHECK(m.lo[1] == -0.25);
    mesh_free(&m);
}

/* Fast path and fallback give exactly strtod's result. */
static void test_parse_num_exact(void)
{
    uint64_t seed = 42;
    char buf[128];
    const char *fmts[] = {"%.17g", "%.6g", "%.7g", "%.9g", "%.3e", "%.15g", "%.1f", "%.20f"};
    for (int i = 0; i < 40000; i++) {
        double x;
        uint64_t r = test_rand(&seed);
        switch (i % 4) {
        case 0: x = (test_randf(&seed) - 0.5) * 2000; break;
        case 1: memcpy(&x, &r, 8); break; /* any bit pattern */
        case 2: x = ldexp(test_randf(&seed), (int)(r % 200) - 100); break;
        default: x = (double)(int64_t)(r >> (r % 60)) / 1000.0; break;
        }
        if (!isfinite(x))
            continue;
        int n = snprintf(buf, sizeof buf - PN_PAD - 2, fmts[(i / 4) % 8], x);
        if (n <= 0 || n >= (int)sizeof buf - PN_PAD - 2)
            continue;
        buf[n] = '\n';
        memset(buf + n + 1, 0, PN_PAD);
        double got = 0, want = strtod(buf, NULL);
        const char *e = pn_double(buf, &got);
        CHECKF(e == buf + n, "%.*s: end at %d", n, buf, e ? (int)(e - buf) : -1);
        CHECKF(memcmp(&got, &want, 8) == 0, "%.*s: got %.17g want %.17g", n, buf, got, want);
    }
    const char *edge[] = {"0",      "-0",   "1e22",   "1e23", "9007199254740993", "4.9e-324",
                          "2.2250738585072011e-308", "1.7976931348623157e308", "1e-400",
                          "123456789012345678901234567890e-10", ".1", "1.", "+.5e+1",
                          "0.00000000000000000000000000000000000000001",
                          "89255.0e-22", "8.9255e-18", "1448997445238699", NULL};
    for (int i = 0; edge[i]; i++) {
        int n = snprintf(buf, sizeof buf, "%s\n", edge[i]);
        memset(buf + n, 0, PN_PAD);
        double got = 0, want = strtod(edge[i], NULL);
        const char *e = pn_double(buf, &got);
        CHECKF(e == buf + n - 1, "%s: bad end", edge[i]);
        CHECKF(memcmp(&got, &want, 8) == 0, "%s: got %.17g want %.17g", edge[i], got, want);
    }
    const char *junk[] = {"", "-", "+", ".", "e5", "1e", "1e+", "-.e1", "x1", NULL};
    for (int i = 0; junk[i]; i++) {
        int n = snprintf(buf, sizeof buf, "%s\n", junk[i]);
        memset(buf + n, 0, PN_PAD);
        double got;
        CHECKF(pn_double(buf, &got) == NULL, "'%s' accepted", junk[i]);
    }
    /* a very long mantissa goes through the fallback */
    char lng[3000];
    memset(lng, '1', 2000);
    strcpy(lng + 2000, "e-1990\n");
    memset(lng + 2007, 0, PN_PAD);
    double got, want = strtod(lng, NULL);
    CHECK(pn_double(lng, &got) == lng + 2006 && got == want);
    int64_t v;
    strcpy(buf, "-12345 ");
    CHECK(pn_int(buf, &v) == buf + 6 && v == -12345);
}

static void test_obj_far_offset_precision(void)
{
    mesh_t m;
    /* a 1 mm triangle 1e7 from the origin, and a partner 1 unit away */
    const char *s = "v 10000000.001 -10000000.000 10000000.000\n"
                    "v 10000000.002 -10000000.000 10000000.000\n"
                    "v 10000000.001 -9999999.999 10000000.0005\n"
                    "v 10000001 -10000001 10000001\n"
                    "f 1 2 3\nf 1 2 4\n";
    CHECKF(load_str(s, MESH_FMT_OBJ, &m) == 0, "%s", g_err);
    CHECK(fabs(m.offset[0] - 1e7) < 1 && fabs(m.offset[1] + 1e7) < 1 &&
          fabs(m.offset[2] - 1e7) < 1);
    CHECK(m.degenerate == 0);
    const float *a = m.pos, *b = m.pos + 3, *c = m.pos + 6;
    double e1[3], e2[3];
    for (int k = 0; k < 3; k++) {
        e1[k] = (double)b[k] - a[k];
        e2[k] = (double)c[k] - a[k];
    }
    double cx = e1[1] * e2[2] - e1[2] * e2[1], cy = e1[2] * e2[0] - e1[0] * e2[2],
           cz = e1[0] * e2[1] - e1[1] * e2[0];
    double area = 0.5 * sqrt(cx * cx + cy * cy + cz * cz);
    CHECKF(area > 0.4e-6 && area < 0.7e-6, "area %g", area); /* exact: ~0.559e-6 */
    CHECK(fabs(orig(&m, 0, 0) - 10000000.001) < 1e-6);
    CHECK(!mesh_tri_degenerate(&m, 0));
    mesh_free(&m);
}

static void test_degenerate_counting(void)
{
    mesh_t m;
    const char *s = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nv 0 0 0\nv 3 3 3\nv 1.5 1.5 1.5\n"
                    "f 1 2 3\n"  /* fine */
                    "f 1 1 2\n"  /* repeated index */
                    "f 1 2 4\n"  /* collinear */
                    "f 1 5 2\n"  /* coincident positions */
                    "f 1 6 7\n"  /* collinear through the origin */
                    "f 2 3 6\n"; /* fine */
    CHECKF(load_str(s, MESH_FMT_OBJ, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 6 && m.degenerate == 4);
    CHECK(!mesh_tri_degenerate(&m, 0) && mesh_tri_degenerate(&m, 1) &&
          mesh_tri_degenerate(&m, 2) && mesh_tri_degenerate(&m, 3) &&
          mesh_tri_degenerate(&m, 4) && !mesh_tri_degenerate(&m, 5));
    mesh_free(&m);
}

static void test_limits(void)
{
    mesh_t m;
    const char *s = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n";
    mesh_limits lim = {1, 0};
    CHECK_FAILS(load_lim(s, strlen(s), MESH_FMT_OBJ, &lim, &m), m, "line 6: more than 1 triangles");
    CHECK(mesh_load_memory(s, strlen(s), MESH_FMT_OBJ, &lim, &m, NULL, 0) == BVH_ELIMIT);
    lim = (mesh_limits){0, 3};
    CHECK_FAILS(load_lim(s, strlen(s), MESH_FMT_OBJ, &lim, &m), m, "line 4: more than 3 vertices");
    CHECK(load_lim(s, strlen(s), MESH_FMT_OBJ, &lim, &m) == BVH_ELIMIT);
    lim = (mesh_limits){2, 4};
    CHECKF(load_lim(s, strlen(s), MESH_FMT_OBJ, &lim, &m) == 0, "%s", g_err);
    mesh_free(&m);
    const char *off = "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n";
    lim = (mesh_limits){1, 0};
    CHECK(load_lim(off, strlen(off), MESH_FMT_AUTO, &lim, &m) == BVH_ELIMIT);
    CHECKF(strstr(g_err, "line 2") && strstr(g_err, "limit"), "%s", g_err);
    lim = (mesh_limits){0, 2};
    CHECK(load_lim(off, strlen(off), MESH_FMT_AUTO, &lim, &m) == BVH_ELIMIT);
    CHECK(is_zeroed(&m));
}

static void test_obj_bad_input(void)
{
    mesh_t m;
    const char *v3 = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    char buf[512];
    struct {
        const char *body, *want;
    } cases[] = {
        {"v 1 nan 0\nf 1 2 3\n", "line 4: vertex coordinate is NaN"},
        {"v 1 0 -inf\nf 1 2 3\n", "line 4: vertex coordinate is infinite"},
        {"v 1e999 0 0\nf 1 2 3\n", "line 4: vertex coordinate is infinite"},
        {"v 2e18 0 0\nf 1 2 3\n", "line 4: vertex coordinate exceeds"},
        {"v 1 2\nf 1 2 3\n", "line 4: vertex has 2 coordinates"},
        {"v 1 2 3.1+e2\n", "line 4: malformed number '3.1+e2'"},
        {"v 1 2 3.1-e2\n", "line 4: malformed number '3.1-e2'"},
        {"v 1 2 0x10\n", "line 4: malformed number '0x10'"},
        {"v 1 2 3 junk\n", "line 4: malformed number 'junk'"},
        {"f 1 2 4\n", "line 4: vertex index 4 out of range"},
        {"f 1 2 3\nf 3 99 1\nf 2 7 1\n", "line 5: vertex index 99 out of range"},
        {"f 1 0 2\n", "line 4: vertex index 0"},
        {"f 1 2 -4\n", "line 4: relative vertex index -4 refers before the first vertex"},
        {"f 1 2 99999999999999999999\n", "line 4: vertex index"},
        {"f 1 2\n", "line 4: face has 2 vertices"},
        {"f\n", "line 4: face has 0 vertices"},
        {"f 1 2 x\n", "line 4: malformed face index 'x'"},
        {"f 1 2 3x\n", "line 4: malformed face index '3x'"},
        {"f 1 2 3/1/1/1\n", "line 4: malformed face index"},
        {"l 1 2\np 1\n", "line 5: end of file and no faces"},
        {"\x01\x02\x03\n", "line 4: unexpected byte 0x01"},
        {"v\x80 1 2 3\n", "line 4: malformed statement"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        snprintf(buf, sizeof buf, "%s%s", v3, cases[i].body);
        CHECK_FAILS(load_str(buf, MESH_FMT_OBJ, &m), m, cases[i].want);
        CHECK(load_str(buf, MESH_FMT_OBJ, &m) == BVH_EINVAL);
    }
    CHECK_FAILS(load_str("# nothing\n", MESH_FMT_OBJ, &m), m, "line 1: end of file and no faces");
    CHECK_FAILS(load_str("f 1 2 3\n", MESH_FMT_OBJ, &m), m,
                "line 1: vertex index 3 out of range (the file has 0 vertices)");
}

/* OBJ files are streamed (mesh_load_obj_fd: blocks of whole lines, a partial
 * line carried over, a line longer than the block grows the buffer, a missing
 * final '\n' added) and the arrays are reserved and prepared by obj_room. For
 * every block size, including 1, the text's own length and one off it, and
 * for a size hint that forces the arrays to grow: the same return code,
 * message and mesh, bit for bit, as mesh_load_memory on the same bytes. */
static char g_spath[64];

static int stream_same(const char *buf, size_t len, size_t block, uint64_t hint,
                       const mesh_limits *lim, char *why, size_t whylen)
{
    int fd = open(g_spath, O_RDWR | O_TRUNC);
    if (fd < 0 || (len && write(fd, buf, len) != (ssize_t)len) || lseek(fd, 0, SEEK_SET) != 0) {
        snprintf(why, whylen, "cannot write %s", g_spath);
        if (fd >= 0)
            close(fd);
        return 0;
    }
    mesh_t a, b;
    char ea[sizeof g_err] = "", eb[sizeof g_err] = "";
    memset(&a, 0x5a, sizeof a);
    int ra = mesh_load_obj_fd(fd, hint, block, lim, &a, ea, sizeof ea);
    close(fd);
    int rb = load_lim(buf, len, MESH_FMT_OBJ, lim, &b);
    snprintf(eb, sizeof eb, "%s", g_err);
    int ok = ra == rb && strcmp(ea, eb) == 0;
    if (ok && ra == 0)
        ok = same_mesh(&a, &b) && !memcmp(a.lo, b.lo, sizeof a.lo) &&
             !memcmp(a.hi, b.hi, sizeof a.hi);
    else if (ok)
        ok = is_zeroed(&a);
    if (!ok)
        snprintf(why, whylen, "block %zu hint %llu: stream %d '%s' vs memory %d '%s'", block,
                 (unsigned long long)hint, ra, ea, rb, eb);
    if (ra == 0)
        mesh_free(&a);
    if (rb == 0)
        mesh_free(&b);
    return ok;
}

static void test_obj_stream(void)
{
    snprintf(g_spath, sizeof g_spath, "/tmp/test_mesh_stream_XXXXXX");
    int fd = mkstemp(g_spath);
    CHECK(fd >= 0);
    close(fd);
#define T(lit) {lit, sizeof lit - 1}
    static const struct {
        const char *t;
        size_t len;
    } texts[] = {
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3"),
        T("\xEF\xBB\xBFv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
        T("v 0 0 0\r\nv 1 0 0\r\n\r\nv 0 1 0 \r\nf 1 2 3\r\n"),
        T("# a comment line that is longer than the small blocks\n\n\nv 1e3 -2.5 .5\n"
          "v 1 2 3 1\nv 4 5 6 0.1 0.2 0.3\nv 7 8 9\nvt 0 0\nvn 0 0 1\ng x\n"
          "f 1/1/1 2/2/2 3//3 4\nf -1 -2 -3\n"),
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 2 1 0\nf 1 2 3 4 5 1 2 3 4 5\n"),
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1.5e\nf 1 2 3\n"),
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"),
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n"),
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
        T("v 0 0 0\nv 1 0\x00 0\nv 0 1 0\nf 1 2 3\n"),
        T("f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0"),
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"),
        T("\n"),
        T("v"),
        T("\xEF\xBB\xBF"),
        T("\xEF\xBB\xBF\n"),
        T("\xEF\xBB\xBFv"),
    };
#undef T
    char why[1200];
    for (size_t i = 0; i < sizeof texts / sizeof texts[0]; i++) {
        const char *t = texts[i].t;
        size_t len = texts[i].len; /* one holds a NUL */
        size_t blocks[] = {1, 2, 3, 7, 8, 9, 16, 17, 63, 64, 65, len - 1, len, len + 1, 0}; /* 0: default */
        for (size_t k = 0; k < sizeof blocks / sizeof blocks[0]; k++) {
            CHECKF(stream_same(t, len, blocks[k], len, NULL, why, sizeof why), "text %zu: %s", i,
                   why);
            CHECKF(stream_same(t, len, blocks[k], 0, NULL, why, sizeof why), "text %zu: %s", i,
                   why);
        }
    }
    /* a mid-size text: the arrays' windows and reservation growth (size hint
     * 0), limits at the exact counts, and random edits */
    size_t cap = 200000, len = 0;
    char *s = malloc(cap);
    uint64_t seed = 17;
    const uint32_t nv = 2000, nt = 3000;
    for (uint32_t i = 0; i < nv; i++)
        len += (size_t)snprintf(s + len, cap - len, "v %.7f %u -%.3f\n", test_randf(&seed), i,
                                test_randf(&seed) * 1e3);
    for (uint32_t t = 0; t < nt; t++)
        len += (size_t)snprintf(s + len, cap - len, "f %u %u/%u %u\n", t % nv + 1,
                                (t * 7) % nv + 1, t, (t * 13 + 1) % nv + 1);
    const size_t mid_blocks[] = {0, 100, 4096, len - 1, len, len + 1};
    for (size_t k = 0; k < sizeof mid_blocks / sizeof mid_blocks[0]; k++) {
        CHECKF(stream_same(s, len, mid_blocks[k], len, NULL, why, sizeof why), "%s", why);
        CHECKF(stream_same(s, len, mid_blocks[k], 0, NULL, why, sizeof why), "%s", why);
    }
    const mesh_limits lims[] = {{nt, nv}, {nt - 1, 0}, {0, nv - 1}, {1, 1}, {256, 256}, {257, 0}};
    for (size_t k = 0; k < sizeof lims / sizeof lims[0]; k++)
        CHECKF(stream_same(s, len, 512, k & 1 ? 0 : len, &lims[k], why, sizeof why),
               "limits %zu: %s", k, why);
    char *b = malloc(len);
    for (int round = 0; round < 200; round++) {
        memcpy(b, s, len);
        size_t n = round < 20 ? (size_t)(round + 1) * len / 21 : len; /* never empty */
        int flips = 1 + (int)(test_rand(&seed) % 4);
        for (int k = 0; round >= 20 && k < flips; k++) {
            size_t at = test_rand(&seed) % len;
            uint64_t r = test_rand(&seed);
            b[at] = (r & 1) ? (char)(r >> 8) : "0 \n-.e9/#\r"[r % 10];
        }
        size_t block = 1 + (size_t)(test_rand(&seed) % 300);
        CHECKF(stream_same(b, n, block, round & 1 ? 0 : n, NULL, why, sizeof why), "round %d: %s",
               round, why);
    }
    free(b);
    free(s);
    /* 4 MB of triangles over few vertices: the triangle array earns large
     * pages part way (obj_huge_ok), in both paths */
    cap = (size_t)5 << 20;
    s = malloc(cap);
    len = (size_t)snprintf(s, cap, "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 1\n");
    while (len + 32 < ((size_t)4 << 20))
        len += (size_t)snprintf(s + len, cap - len, "f %u %u %u\n",
                                (unsigned)(test_rand(&seed) % 4) + 1,
                                (unsigned)(test_rand(&seed) % 4) + 1, 4u);
    CHECKF(stream_same(s, len, 0, len, NULL, why, sizeof why), "%s", why);
    free(s);
    unlink(g_spath);
    /* a descriptor that cannot be read: BVH_EIO with the reason */
    fd = open("/tmp", O_RDONLY);
    CHECK(fd >= 0);
    mesh_t m;
    char err[256];
    memset(&m, 0x5a, sizeof m);
    CHECK(mesh_load_obj_fd(fd, 0, 0, NULL, &m, err, sizeof err) == BVH_EIO);
    close(fd);
    CHECKF(strstr(err, "line 1: read error") && is_zeroed(&m), "%s", err);
}

static const test_case cases[] = {
    {"obj_basic", test_obj_basic},
    {"obj_index_forms", test_obj_index_forms},
    {"obj_negative_indices", test_obj_negative_indices},
    {"obj_polygon_fan", test_obj_polygon_fan},
    {"obj_crlf_and_no_final_newline", test_obj_crlf_and_no_final_newline},
    {"obj_long_lines", test_obj_long_lines},
    {"obj_ignored_statements", test_obj_ignored_statements},
    {"obj_number_formats", test_obj_number_formats},
    {"parse_num_exact", test_parse_num_exact},
    {"obj_far_offset_precision", test_obj_far_offset_precision},
    {"degenerate_counting", test_degenerate_counting},
    {"limits", test_limits},
    {"obj_bad_input", test_obj_bad_input},
    {"obj_stream", test_obj_stream},
    {NULL, NULL},
};

TEST_MAIN(cases)
