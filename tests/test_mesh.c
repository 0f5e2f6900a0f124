/* test_mesh.c - the mesh module beyond one format: junk and mutated input,
 * mesh_from_doubles, format names and detection, file and memory loading,
 * large files and the load budget, the fixtures and the optional corpora.
 * Each format's loader has its own file: test_mesh_obj.c, _ply, _stl, _off. */
#include "test_mesh_util.h"

/* ---- bad input, all formats ---------------------------------------------------------- */

static void test_not_a_mesh(void)
{
    mesh_t m;
    unsigned char png[64] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13, 'I', 'H'};
    CHECK(mesh_detect(png, sizeof png) == MESH_FMT_AUTO);
    CHECK_FAILS(load(png, sizeof png, MESH_FMT_AUTO, &m), m, "byte 0: not a mesh");
    CHECK(strstr(g_err, "PNG"));
    CHECK_FAILS(load(png, sizeof png, MESH_FMT_OBJ, &m), m, "line 1: unexpected byte 0x89");
    CHECK(load(png, sizeof png, MESH_FMT_PLY, &m) != 0 && is_zeroed(&m));
    CHECK(load(png, sizeof png, MESH_FMT_STL, &m) != 0 && is_zeroed(&m));
    CHECK(load(png, sizeof png, MESH_FMT_OFF, &m) != 0 && is_zeroed(&m));
    /* UTF-16 text (big endian, with BOM) */
    const char *txt = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    unsigned char u16[128];
    size_t n = 0;
    u16[n++] = 0xfe;
    u16[n++] = 0xff;
    for (const char *p = txt; *p; p++) {
        u16[n++] = 0;
        u16[n++] = (unsigned char)*p;
    }
    CHECK(mesh_detect(u16, n) == MESH_FMT_AUTO);
    CHECK_FAILS(load(u16, n, MESH_FMT_AUTO, &m), m, "UTF-16");
    CHECK(load(u16, n, MESH_FMT_OBJ, &m) != 0 && strstr(g_err, "line 1"));
    CHECK(load(u16 + 2, n - 2, MESH_FMT_AUTO, &m) != 0 && strstr(g_err, "UTF-16"));
    /* random bytes, forced into every loader */
    uint64_t seed = 7;
    unsigned char junk[4096];
    for (int round = 0; round < 40; round++) {
        size_t len = 1 + test_rand(&seed) % sizeof junk;
        for (size_t i = 0; i < len; i++)
            junk[i] = (unsigned char)test_rand(&seed);
        for (int f = 0; f <= MESH_FMT_OFF; f++) {
            int rc = load(junk, len, (mesh_format)f, &m);
            CHECKF(rc != 0 && is_zeroed(&m) && g_err[0], "random bytes accepted as %d", f);
            CHECKF(strstr(g_err, "line") || strstr(g_err, "byte"), "%s", g_err);
        }
    }
    CHECK_FAILS(load("", 0, MESH_FMT_AUTO, &m), m, "byte 0: empty file");
    CHECK_FAILS(load("", 0, MESH_FMT_OBJ, &m), m, "empty");
    CHECK_FAILS(load_str("hello world\n", MESH_FMT_AUTO, &m), m, "byte 0: not a mesh");
}

/* Cuts and byte flips of valid files: never a crash, a hang or a leak; every
 * result is either a valid mesh or a clean failure with a located message. */
static void test_mutations(void)
{
    static const char *const texts[] = {
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 1\nf 1 2 3\nf 2/1 4/2 3/3\nf -1 -2 -3 -4\n",
        "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 1\n3 0 1 2\n4 0 1 3 2 255 0 0\n",
        ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
         "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
         "end_header\n0 0 0\n1 0 0\n0 1 0\n1 1 1\n3 0 1 2\n4 0 1 3 2\n"),
        ("solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
         "vertex 0 1 0\nendloop\nendfacet\nendsolid s\n"),
    };
    bytes bins[2];
    make_ply_binary(&bins[0], 0);
    make_stl_binary(&bins[1], 2, "bin");
    uint64_t seed = 99;
    mesh_t m;
    for (int f = 0; f < 6; f++) {
        const unsigned char *src = f < 4 ? (const unsigned char *)texts[f] : bins[f - 4].b;
        size_t len = f < 4 ? strlen(texts[f]) : bins[f - 4].n;
        unsigned char *b = malloc(len);
        for (int round = 0; round < 300; round++) {
            memcpy(b, src, len);
            size_t n = len;
            if (round < 100) {
                n = (size_t)round * len / 100;
            } else {
                int flips = 1 + (int)(test_rand(&seed) % 4);
                for (int k = 0; k < flips; k++) {
                    size_t at = test_rand(&seed) % len;
                    uint64_t r = test_rand(&seed);
                    b[at] = (r & 1) ? (unsigned char)(r >> 8) : (unsigned char)"0 \n-.e9/#"[r % 9];
                }
            }
            int rc = load(b, n, MESH_FMT_AUTO, &m);
            if (rc == 0) {
                CHECKF(mesh_ok(&m), "format %d round %d: invalid mesh accepted", f, round);
                mesh_free(&m);
            } else {
                CHECKF(is_zeroed(&m), "format %d round %d: output not zeroed", f, round);
                CHECKF(strstr(g_err, "line") || strstr(g_err, "byte"),
                       "format %d round %d: message without a place: %s", f, round, g_err);
            }
        }
        free(b);
    }
    free(bins[0].b);
    free(bins[1].b);
}

/* ---- API -------------------------------------------------------------------------------- */

static void test_from_doubles(void)
{
    mesh_t m;
    char err[256];
    const double v[] = {1e9, 1e9, 1e9, 1e9 + 1, 1e9, 1e9, 1e9, 1e9 + 1, 1e9 + 0.5};
    const uint32_t idx[] = {0, 1, 2, 2, 2, 1};
    CHECKF(mesh_from_doubles(v, 3, idx, 2, &m, err, sizeof err) == 0, "%s", err);
    CHECK(m.nverts == 3 && m.ntris == 2 && m.degenerate == 1);
    CHECK(m.offset[0] == 1e9 + 0.5 && m.offset[2] == 1e9 + 0.25);
    CHECK(m.pos[3] == 0.5f && m.pos[8] == 0.25f);
    mesh_free(&m);
    const uint32_t bad[] = {0, 1, 3};
    CHECK(mesh_from_doubles(v, 3, bad, 1, &m, err, sizeof err) == BVH_EINVAL);
    CHECK(strstr(err, "triangle 0") && is_zeroed(&m));
    CHECK(mesh_from_doubles(v, 3, idx, 0, &m, err, sizeof err) == BVH_EINVAL);
    double vn[9];
    memcpy(vn, v, sizeof vn);
    vn[4] = NAN;
    CHECK(mesh_from_doubles(vn, 3, idx, 2, &m, err, sizeof err) == BVH_EINVAL);
    CHECK(strstr(err, "vertex 1") && strstr(err, "NaN") && is_zeroed(&m));
    vn[4] = -1e19;
    CHECK(mesh_from_doubles(vn, 3, idx, 2, &m, NULL, 0) == BVH_EINVAL);
}

static void test_format_names_and_detect(void)
{
    mesh_format f;
    CHECK(mesh_format_parse("OBJ", &f) == 0 && f == MESH_FMT_OBJ);
    CHECK(mesh_format_parse("ply", &f) == 0 && f == MESH_FMT_PLY);
    CHECK(mesh_format_parse("Stl", &f) == 0 && f == MESH_FMT_STL);
    CHECK(mesh_format_parse("off", &f) == 0 && f == MESH_FMT_OFF);
    CHECK(mesh_format_parse("auto", &f) == 0 && f == MESH_FMT_AUTO);
    CHECK(mesh_format_parse("gltf", &f) == -1 && mesh_format_parse(NULL, &f) == -1);
    CHECK(!strcmp(mesh_format_name(MESH_FMT_OBJ), "obj") &&
          !strcmp(mesh_format_name(MESH_FMT_OFF), "off"));
    CHECK(mesh_detect("# c\n\nv 1 2 3\n", 13) == MESH_FMT_OBJ);
    CHECK(mesh_detect("\xEF\xBB\xBFo x\nv 1 2 3\n", 17) == MESH_FMT_OBJ);
    CHECK(mesh_detect("ply\nformat", 10) == MESH_FMT_PLY);
    CHECK(mesh_detect("STOFF\n", 6) == MESH_FMT_OFF);
    CHECK(mesh_detect("OFFX\n", 5) == MESH_FMT_AUTO);
    CHECK(mesh_detect("", 0) == MESH_FMT_AUTO);
    /* the override wins over detection */
    mesh_t m;
    const char *s = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    CHECK(load_str(s, MESH_FMT_OBJ, &m) != 0 && strstr(g_err, "line 2: unexpected byte 0x33"));
    CHECK(load_str(s, MESH_FMT_OFF, &m) == 0);
    mesh_free(&m);
}

static void test_load_file(void)
{
    char path[] = "/tmp/test_mesh_XXXXXX";
    int fd = mkstemp(path);
    CHECK(fd >= 0);
    const char *s = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3";
    CHECK(write(fd, s, strlen(s)) == (ssize_t)strlen(s));
    close(fd);
    mesh_t m;
    char err[256];
    CHECKF(mesh_load_file(path, MESH_FMT_AUTO, NULL, &m, err, sizeof err) == 0, "%s", err);
    CHECK(m.ntris == 1);
    mesh_free(&m);
    fd = open(path, O_WRONLY | O_TRUNC);
    close(fd);
    CHECK(mesh_load_file(path, MESH_FMT_AUTO, NULL, &m, err, sizeof err) == BVH_EINVAL);
    CHECK(strstr(err, "empty") && is_zeroed(&m));
    unlink(path);
    CHECK(mesh_load_file(path, MESH_FMT_AUTO, NULL, &m, err, sizeof err) == BVH_EIO);
    CHECK(strstr(err, path) && is_zeroed(&m));
    CHECK(mesh_load_file("/tmp", MESH_FMT_AUTO, NULL, &m, err, sizeof err) == BVH_EIO);
}

static void test_large_files(void)
{
    const uint32_t nv = 300000, nt = 300000; /* 14 MB of OBJ, 11 MB of PLY */
    size_t cap = (size_t)nv * 40 + (size_t)nt * 40;
    char *s = malloc(cap);
    size_t len = 0;
    uint64_t seed = 5;
    for (uint32_t i = 0; i < nv; i++)
        len += (size_t)snprintf(s + len, cap - len, "v %.6f %.4f %u\n", 1e5 + i * 0.001,
                                (double)(test_rand(&seed) % 100000) / 1e4, i % 1000);
    for (uint32_t t = 0; t < nt; t++)
        len += (size_t)snprintf(s + len, cap - len, "f %u %u %u\n", t + 1, (t + 1) % nv + 1,
                                (t + 7) % nv + 1);
    char path[] = "/tmp/test_mesh_big_XXXXXX";
    mesh_t a, b;
    char err[256];
    CHECKF(load_file_and_memory(s, len, path, &a, &b, err, sizeof err) == 0, "%s", err);
    CHECK(a.nverts == nv && a.ntris == nt && same_mesh(&a, &b));
    /* the same mesh as binary PLY (big endian, doubles) */
    bytes w = {0};
    w.be = 1;
    char hdr[256];
    snprintf(hdr, sizeof hdr,
             "ply\nformat binary_big_endian 1.0\nelement vertex %u\nproperty double x\n"
             "property double y\nproperty double z\nelement face %u\n"
             "property list uchar uint vertex_indices\nend_header\n",
             nv, nt);
    put_str(&w, hdr);
    const char *p = s;
    for (uint32_t i = 0; i < nv; i++) {
        char *e;
        double x = strtod(p + 2, &e), y = strtod(e, &e), z = strtod(e, &e);
        put_f64(&w, x);
        put_f64(&w, y);
        put_f64(&w, z);
        p = e + 1;
    }
    for (uint32_t t = 0; t < nt; t++) {
        put_uint(&w, 3, 1);
        for (int k = 0; k < 3; k++)
            put_uint(&w, a.idx[3 * (size_t)t + k], 4);
    }
    int fd = open(path, O_WRONLY | O_TRUNC);
    CHECK(fd >= 0 && write(fd, w.b, w.n) == (ssize_t)w.n);
    close(fd);
    mesh_t c;
    CHECKF(mesh_load_file(path, MESH_FMT_AUTO, NULL, &c, err, sizeof err) == 0, "%s", err);
    CHECK(same_mesh(&a, &c));
    mesh_free(&c);
    unlink(path);
    free(w.b);
    mesh_free(&a);
    mesh_free(&b);
    free(s);
}

/* The rule that lets a mapped loader drop the parsed file pages only when its
 * budget (file + 1.5x the mesh) needs it: exact at its edges; and an ASCII
 * STL file that drops (checked every 64 KiB) gives the mesh of
 * mesh_load_memory, bit for bit. */
static void test_drop_budget(void)
{
    mesh_acc a;
    memset(&a, 0, sizeof a);
    a.nv = a.nt = a.vcap = a.tcap = 1000;
    CHECK(!mesh_acc_drop_due(&a, 0, MESH_DROP_SLACK));
    CHECK(mesh_acc_drop_due(&a, 0, MESH_DROP_SLACK - 1));
    CHECK(mesh_acc_drop_due(&a, 1, MESH_DROP_SLACK));
    a.nv = 1100; /* 100 vertices more than triangles: 600 bytes over 1.5x */
    CHECK(!mesh_acc_drop_due(&a, 0, MESH_DROP_SLACK + 600));
    CHECK(mesh_acc_drop_due(&a, 0, MESH_DROP_SLACK + 599));
    a.nv = 1000;
    a.vcap = (((size_t)4 << 20) + 23) / 24; /* advised huge: up to a 2 MiB page unused */
    CHECK(!mesh_acc_drop_due(&a, 0, MESH_DROP_SLACK + ((size_t)2 << 20)));
    CHECK(mesh_acc_drop_due(&a, 0, MESH_DROP_SLACK + ((size_t)2 << 20) - 1));

    const uint32_t nf = 3000; /* ~330 KB of ASCII STL, one facet a pentagon */
    size_t cap = (size_t)nf * 400 + 64;
    char *s = malloc(cap);
    size_t len = (size_t)snprintf(s, cap, "solid t\n");
    uint64_t seed = 11;
    for (uint32_t f = 0; f < nf; f++) {
        len += (size_t)snprintf(s + len, cap - len, "facet normal 0 0 1\n outer loop\n");
        for (int k = 0; k < (f == 1234 ? 5 : 3); k++)
            len += (size_t)snprintf(s + len, cap - len, "  vertex %.7g %.7g %.7g\n",
                                    (double)(test_rand(&seed) % 100000) / 7e2,
                                    (double)(test_rand(&seed) % 100000) / 9e2, f * 0.01);
        len += (size_t)snprintf(s + len, cap - len, " endloop\nendfacet\n");
    }
    len += (size_t)snprintf(s + len, cap - len, "endsolid t");
    char path[] = "/tmp/test_mesh_drop_XXXXXX";
    mesh_t m1, m2;
    char err[256];
    CHECKF(load_file_and_memory(s, len, path, &m1, &m2, err, sizeof err) == 0, "%s", err);
    CHECK(m1.ntris == nf + 2 && same_mesh(&m1, &m2) && !memcmp(m1.lo, m2.lo, sizeof m1.lo) &&
          !memcmp(m1.hi, m2.hi, sizeof m1.hi));
    mesh_free(&m1);
    mesh_free(&m2);
    unlink(path);
    free(s);
}

static int load_path(const char *path, mesh_t *m)
{
    memset(m, 0x5a, sizeof *m);
    g_err[0] = 0;
    return mesh_load_file(path, MESH_FMT_AUTO, NULL, m, g_err, sizeof g_err);
}

/* The small files in tests/fixtures/mesh (run from the repository root). */
static void test_fixtures(void)
{
    const char *dir = "tests/fixtures/mesh";
    if (access(dir, R_OK) != 0)
        SKIP("tests/fixtures/mesh not found (run from the repository root)");
    struct {
        const char *file;
        uint32_t ntris; /* 0: must fail */
        const char *want;
    } fx[] = {
        {"cube.obj", 12, NULL},
        {"cube.off", 12, NULL},
        {"cube.ply", 12, NULL},
        {"tri.stl", 2, NULL},
        {"bad_nan.obj", 0, "line 3: vertex coordinate is NaN"},
        {"bad_index0.obj", 0, "line 4: vertex index 0"},
        {"bad_index_range.obj", 0, "line 5: vertex index 9 out of range"},
        {"bad_number.obj", 0, "line 3: malformed number '3.1+e2'"},
        {"bad_two_vertices.obj", 0, "line 4: face has 2 vertices"},
        {"bad_no_faces.obj", 0, "line 5: end of file and no faces"},
        {"bad_bomb.off", 0, "line 2: header claims 353535235358 vertices"},
        {"bad_lying_face.off", 0, "line 6: face lists 4 vertices but has only 3"},
        {"bad_inf.ply", 0, "line 12: vertex coordinate is infinite"},
        {"bad_facet.stl", 0, "line 6: facet has 2 vertices"},
        {"bad_png.obj", 0, "byte 0: not a mesh"},
    };
    for (size_t i = 0; i < sizeof fx / sizeof fx[0]; i++) {
        char path[512];
        snprintf(path, sizeof path, "%s/%s", dir, fx[i].file);
        mesh_t m;
        int rc = load_path(path, &m);
        if (fx[i].ntris) {
            CHECKF(rc == 0, "%s: %s", fx[i].file, g_err);
            CHECKF(m.ntris == fx[i].ntris && mesh_ok(&m) && m.degenerate == 0, "%s: %u",
                   fx[i].file, m.ntris);
            CHECKF(m.lo[0] == 0 && m.hi[1] == 1 && m.offset[0] == 0.5, "%s: bounds", fx[i].file);
            mesh_free(&m);
        } else {
            CHECKF(rc != 0 && is_zeroed(&m), "%s accepted", fx[i].file);
            CHECKF(strstr(g_err, fx[i].want), "%s: '%s' lacks '%s'", fx[i].file, g_err,
                   fx[i].want);
        }
    }
}

/* ---- optional corpora ------------------------------------------------------------------- */

#define ASSIMP "/usr/share/assimp/models"

static void test_assimp_invalid(void)
{
    if (access(ASSIMP "/invalid", R_OK) != 0)
        SKIP("assimp-testmodels not installed");
    struct {
        const char *file, *want;
    } bad[] = {
        {"invalid/malformed.obj", "line 28: vertex index 0"},
        {"invalid/malformed2.obj", "line 23: face has 0 vertices"},
        {"invalid/OutOfMemory.off", "line 2: header claims 353535235358 vertices"},
        {"OFF/invalid.off", "line 6: face has 0 vertices"},
        {"invalid/empty.obj", "empty file"},
        {"invalid/empty.off", "empty file"},
        {"invalid/empty.ply", "empty file"},
        {"OBJ/number_formats.obj", "line 11: malformed number '3.1+e2'"},
        {"OBJ/testpoints.obj", "no faces"},
        {"OBJ/testline.obj", "no faces"},
        {"OBJ/box_UTF16BE.obj", "UTF-16"},
        {"PLY/points.ply", "no faces"},
    };
    mesh_t m;
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        char path[512];
        snprintf(path, sizeof path, ASSIMP "/%s", bad[i].file);
        if (access(path, R_OK) != 0)
            continue;
        int rc = load_path(path, &m);
        CHECKF(rc != 0 && is_zeroed(&m), "%s accepted", bad[i].file);
        CHECKF(strstr(g_err, bad[i].want), "%s: '%s' lacks '%s'", bad[i].file, g_err,
               bad[i].want);
    }
}

static void test_assimp_good(void)
{
    if (access(ASSIMP, R_OK) != 0)
        SKIP("assimp-testmodels not installed");
    struct {
        const char *file;
        uint32_t ntris;
    } good[] = {
        {"OBJ/box_longline.obj", 0},  {"OBJ/box_without_lineending.obj", 0},
        {"OBJ/box.obj", 12},          {"OBJ/concave_polygon.obj", 0},
        {"OBJ/spider.obj", 0},        {"PLY/cube.ply", 12},
        {"PLY/cube_binary.ply", 12},  {"PLY/Wuson.ply", 0},
        {"PLY/float-color.ply", 1},   {"STL/Spider_ascii.stl", 0},
        {"STL/Spider_binary.stl", 0}, {"STL/triangle_with_two_solids.stl", 2},
        {"STL/triangle_with_empty_solid.stl", 1}, {"STL/3DSMaxExport.STL", 0},
        {"OFF/Cube.off", 12},         {"OFF/Wuson.off", 0},
    };
    mesh_t m;
    uint32_t spider[2] = {0, 0};
    for (size_t i = 0; i < sizeof good / sizeof good[0]; i++) {
        char path[512];
        snprintf(path, sizeof path, ASSIMP "/%s", good[i].file);
        if (access(path, R_OK) != 0)
            continue;
        CHECKF(load_path(path, &m) == 0, "%s: %s", good[i].file, g_err);
        CHECKF(mesh_ok(&m), "%s", good[i].file);
        CHECKF(!good[i].ntris || m.ntris == good[i].ntris, "%s: %u triangles", good[i].file,
               m.ntris);
        if (strstr(good[i].file, "Spider_"))
            spider[strstr(good[i].file, "binary") != NULL] = m.ntris;
        mesh_free(&m);
    }
    CHECKF(spider[0] == spider[1], "spider ascii %u vs binary %u", spider[0], spider[1]);
}

static void test_scenes(void)
{
    /* counts from ../shared/scenes/README.md; zero-area triangles as float32
     * for the real scenes (written at float32 precision, so the mesh frame
     * gives the same count); -1: checked separately */
    struct {
        const char *name;
        uint32_t ntris, nverts;
        int degenerate;
    } sc[] = {
        {"bunny.obj", 3674, 1839, 0},
        {"armadillo.obj", 52000, 26002, 0},
        {"refined_elephant.obj", 88928, 44460, 0},
        {"fandisk_large.obj", 31682, 15843, 0},
        {"oa_thor.obj", 42063, 24305, 285},
        {"oacmpctf3.obj", 58761, 35737, 156},
        {"cyberparcour01.obj", 49200, 28466, 0},
        {"ons_reborn.obj", 125101, 111350, 55},
        {"city_composite.obj", 931286, 464259, 0},
        {"hard_far_offset.obj", 37392, 38712, -1},
        {"hard_degenerate_mix.obj", 32000, 30201, -1},
        {"hard_diagonal_slivers.obj", 20000, 60000, 0},
        {"hard_coplanar_z0.obj", 26000, 28201, 0},
        {"hard_duplicate_10k.obj", 11050, 3153, 0},
        {"hard_multiscale.obj", 12012, 36036, -1},
    };
    int found = 0;
    for (size_t i = 0; i < sizeof sc / sizeof sc[0]; i++) {
        const char *path = test_scene(sc[i].name);
        if (!path)
            continue;
        found++;
        mesh_t m;
        char err[256];
        CHECKF(mesh_load_file(path, MESH_FMT_AUTO, NULL, &m, err, sizeof err) == 0, "%s: %s",
               sc[i].name, err);
        CHECKF(m.ntris == sc[i].ntris && m.nverts == sc[i].nverts, "%s: %u tris %u verts",
               sc[i].name, m.ntris, m.nverts);
        CHECK(mesh_ok(&m));
        if (!strcmp(sc[i].name, "hard_far_offset.obj")) {
            CHECK(fabs(m.offset[0] - 1e7) < 200 && fabs(m.offset[1] + 1e7) < 200);
            /* as float32 in the input frame 25671 collapse; the mesh frame keeps them */
            CHECKF(m.degenerate < 100, "far offset: %u degenerate", m.degenerate);
        }
        /* 11000 exactly zero-area, up to 596 more needles collapse in float */
        if (!strcmp(sc[i].name, "hard_degenerate_mix.obj"))
            CHECKF(m.degenerate >= 11000 && m.degenerate <= 11596, "%u", m.degenerate);
        if (!strcmp(sc[i].name, "hard_multiscale.obj"))
            CHECKF(m.degenerate < 3000, "%u", m.degenerate); /* the 3000 dust ones at most */
        if (sc[i].degenerate >= 0)
            CHECKF(m.degenerate == (uint32_t)sc[i].degenerate, "%s: %u degenerate", sc[i].name,
                   m.degenerate);
        mesh_free(&m);
    }
    if (!found)
        SKIP("no scenes in ../shared/scenes");
}

static const test_case cases[] = {
    {"not_a_mesh", test_not_a_mesh},
    {"mutations", test_mutations},
    {"from_doubles", test_from_doubles},
    {"format_names_and_detect", test_format_names_and_detect},
    {"load_file", test_load_file},
    {"large_files", test_large_files},
    {"drop_budget", test_drop_budget},
    {"fixtures", test_fixtures},
    {"assimp_invalid", test_assimp_invalid},
    {"assimp_good", test_assimp_good},
    {"scenes", test_scenes},
    {NULL, NULL},
};

TEST_MAIN(cases)
