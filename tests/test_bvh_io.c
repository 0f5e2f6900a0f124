/* test_bvh_io.c - BVH serialization: JSON and binary round trips (bit-exact),
 * the float/double printers of json_out, and malformed inputs (which must
 * give errors, never crashes). Trees are built here from random boxes, so
 * the test needs no mesh and no builder. */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "aabb.h"
#include "bvh.h"
#include "bvh_io.h"
#include "err.h"
#include "json_out.h"
#include "testlib.h"

/* ---- memory sink: core's membuf (sink.h); MP gives its bytes unsigned ---- */

#define MP(m) ((unsigned char *)(m).data)

/* ---- random trees ---- */

static float rand_coord(uint64_t *s, int wild)
{
    if (!wild)
        return (float)(test_randf(s) * 200 - 100);
    switch (test_rand(s) % 6) {
    case 0: { /* any finite bit pattern */
        for (;;) {
            uint32_t u = (uint32_t)test_rand(s);
            float f;
            memcpy(&f, &u, sizeof f);
            if (isfinite(f))
                return f;
        }
    }
    case 1: { /* subnormal, either sign */
        uint32_t u = (uint32_t)(test_rand(s) & 0x807fffffu);
        float f;
        memcpy(&f, &u, sizeof f);
        return f;
    }
    case 2:
        return test_rand(s) & 1 ? -0.0f : 0.0f;
    default:
        return (float)((test_randf(s) * 2 - 1) * pow(10, (double)(test_rand(s) % 60) - 30));
    }
}

/* Builds a balanced tree over `n` triangle ids in random order, grouped into
 * leaves of 1..max_leaf; leaf boxes are random, inner boxes their unions.
 * Node slots are shuffled when `shuffle` (root then lands anywhere). */
static int make_tree(bvh_t *t, uint32_t n, uint32_t max_leaf, int wild, int shuffle,
                     uint64_t seed)
{
    uint64_t s = seed;
    char err[256];
    if (bvh_init(t, 2 * n, n, err, sizeof err))
        return -1;
    for (uint32_t i = 0; i < n; i++)
        t->tris[i] = i;
    for (uint32_t i = n; i > 1; i--) {
        uint32_t j = (uint32_t)(test_rand(&s) % i);
        uint32_t x = t->tris[i - 1];
        t->tris[i - 1] = t->tris[j];
        t->tris[j] = x;
    }
    /* Leaves. */
    uint32_t nleaves = 0, pos = 0;
    while (pos < n) {
        uint32_t c = 1 + (uint32_t)(test_rand(&s) % max_leaf);
        if (c > n - pos)
            c = n - pos;
        bvh_node *nd = &t->nodes[nleaves++];
        for (int k = 0; k < 3; k++) {
            float a = rand_coord(&s, wild), b = rand_coord(&s, wild);
            nd->lo[k] = a < b ? a : b;
            nd->hi[k] = a < b ? b : a;
        }
        nd->left = pos;
        nd->right = BVH_NONE;
        nd->count = c;
        nd->parent = BVH_NONE;
        pos += c;
    }
    /* Pair up level by level (balanced). */
    uint32_t *level = malloc((size_t)nleaves * sizeof *level);
    if (!level)
        return -1;
    uint32_t nl = nleaves, next = nleaves;
    for (uint32_t i = 0; i < nl; i++)
        level[i] = i;
    while (nl > 1) {
        uint32_t m = 0;
        for (uint32_t i = 0; i + 1 < nl; i += 2) {
            bvh_node *p = &t->nodes[next];
            const bvh_node *a = &t->nodes[level[i]], *b = &t->nodes[level[i + 1]];
            aabb_empty(p->lo, p->hi);
            aabb_grow(p->lo, p->hi, a->lo, a->hi);
            aabb_grow(p->lo, p->hi, b->lo, b->hi);
            p->left = level[i];
            p->right = level[i + 1];
            p->count = 0;
            p->parent = BVH_NONE;
            t->nodes[level[i]].parent = next;
            t->nodes[level[i + 1]].parent = next;
            level[m++] = next++;
        }
        if (nl & 1)
            level[m++] = level[nl - 1];
        nl = m;
    }
    t->root = level[0];
    t->nnodes = next;
    free(level);
    if (shuffle && t->nnodes > 1) {
        uint32_t nn = t->nnodes;
        uint32_t *perm = malloc((size_t)nn * sizeof *perm); /* old -> new */
        bvh_node *copy = malloc((size_t)nn * sizeof *copy);
        if (!perm || !copy)
            return -1;
        for (uint32_t i = 0; i < nn; i++)
            perm[i] = i;
        for (uint32_t i = nn; i > 1; i--) {
            uint32_t j = (uint32_t)(test_rand(&s) % i);
            uint32_t x = perm[i - 1];
            perm[i - 1] = perm[j];
            perm[j] = x;
        }
        memcpy(copy, t->nodes, (size_t)nn * sizeof *copy);
        for (uint32_t i = 0; i < nn; i++) {
            bvh_node nd = copy[i];
            if (nd.parent != BVH_NONE)
                nd.parent = perm[nd.parent];
            if (!nd.count) {
                nd.left = perm[nd.left];
                nd.right = perm[nd.right];
            }
            t->nodes[perm[i]] = nd;
        }
        t->root = perm[t->root];
        free(perm);
        free(copy);
    }
    return 0;
}

/* Bit-exact comparison; returns NULL when equal, else what differs. */
static const char *tree_diff(const bvh_t *a, const bvh_t *b, uint32_t *where)
{
    *where = 0;
    if (a->nnodes != b->nnodes)
        return "node count";
    if (a->ntris != b->ntris)
        return "tri count";
    if (a->root != b->root)
        return "root";
    for (uint32_t i = 0; i < a->nnodes; i++) {
        const bvh_node *x = &a->nodes[i], *y = &b->nodes[i];
        *where = i;
        if (memcmp(x->lo, y->lo, sizeof x->lo) || memcmp(x->hi, y->hi, sizeof x->hi))
            return "box bits";
        if (x->left != y->left || x->count != y->count)
            return "left/count";
        if (!x->count && x->right != y->right)
            return "right";
        if (x->count && y->right != BVH_NONE)
            return "leaf right";
        if (x->parent != y->parent)
            return "parent";
    }
    for (uint32_t i = 0; i < a->ntris; i++) {
        *where = i;
        if (a->tris[i] != b->tris[i])
            return "tris";
    }
    return NULL;
}

typedef int (*writer_fn)(const bvh_t *, const double *, bvh_write_fn, void *, char *, size_t);

static void roundtrip(writer_fn w, const char *what)
{
    static const struct {
        uint32_t n, max_leaf;
        int wild, shuffle;
    } cfg[] = {{1, 1, 0, 0},   {2, 1, 0, 1},   {3, 4, 1, 1},   {17, 1, 1, 1},
               {1000, 1, 0, 1}, {1000, 8, 1, 1}, {20000, 1, 1, 1}, {5000, 3, 0, 0}};
    const double offsets[][3] = {{0, 0, 0},
                                 {1e7, -1e7, 1e7},
                                 {0.1, -3.0000000000000004, 1e-300},
                                 {-0.0, 123456789.123456789, 5e-324}};
    for (size_t c = 0; c < sizeof cfg / sizeof cfg[0]; c++) {
        bvh_t t, r;
        CHECK(make_tree(&t, cfg[c].n, cfg[c].max_leaf, cfg[c].wild, cfg[c].shuffle, 100 + c) == 0);
        char err[256] = "";
        CHECKF(bvh_validate(&t, NULL, err, sizeof err) == 0, "test tree invalid: %s", err);
        const double *off = offsets[c % 4];
        membuf m = {0};
        int rc = w(&t, c == 0 ? NULL : off, membuf_write_fn, &m, err, sizeof err);
        CHECKF(rc == 0, "%s write: %s", what, err);
        double back[3] = {9, 9, 9};
        rc = bvh_read(MP(m), m.len, &r, back, err, sizeof err);
        CHECKF(rc == 0, "%s read (cfg %zu): %s", what, c, err);
        uint32_t where;
        const char *d = tree_diff(&t, &r, &where);
        CHECKF(!d, "%s cfg %zu: %s differs at %u", what, c, d, where);
        const double zero[3] = {0, 0, 0};
        CHECKF(memcmp(back, c == 0 ? zero : off, sizeof back) == 0, "%s: offset bits differ", what);
        CHECK(r.cap >= r.nnodes);
        CHECKF(bvh_validate(&r, NULL, err, sizeof err) == 0, "read tree invalid: %s", err);
        /* Writing the read tree again gives the same bytes. */
        membuf m2 = {0};
        CHECK(w(&r, back, membuf_write_fn, &m2, err, sizeof err) == 0);
        CHECK(m2.len == m.len && memcmp(MP(m2), MP(m), m.len) == 0);
        membuf_free(&m);
        membuf_free(&m2);
        bvh_free(&t);
        bvh_free(&r);
    }
}

static void test_roundtrip_json(void) { roundtrip(bvh_write_json, "json"); }
static void test_roundtrip_binary(void) { roundtrip(bvh_write_binary, "binary"); }

/* ---- json_out's number printers ---- */

static int float_text(float f, char *buf, size_t cap)
{
    membuf m = {0};
    json_out j;
    json_init(&j, membuf_write_fn, &m, 0);
    json_float(&j, f);
    int rc = json_finish(&j);
    if (rc || m.len + 1 > cap) {
        membuf_free(&m);
        return -1;
    }
    memcpy(buf, MP(m), m.len);
    buf[m.len] = 0;
    membuf_free(&m);
    return 0;
}

/* Strict JSON number grammar. */
static int json_number_ok(const char *s)
{
    if (*s == '-')
        s++;
    if (*s == '0')
        s++;
    else if (*s >= '1' && *s <= '9')
        while (*s >= '0' && *s <= '9')
            s++;
    else
        return 0;
    if (*s == '.') {
        s++;
        if (!(*s >= '0' && *s <= '9'))
            return 0;
        while (*s >= '0' && *s <= '9')
            s++;
    }
    if (*s == 'e' || *s == 'E') {
        s++;
        if (*s == '+' || *s == '-')
            s++;
        if (!(*s >= '0' && *s <= '9'))
            return 0;
        while (*s >= '0' && *s <= '9')
            s++;
    }
    return *s == 0;
}

static int sig_digits(const char *s)
{
    int n = 0, started = 0, trailing = 0;
    for (; *s && *s != 'e'; s++) {
        if (*s < '0' || *s > '9')
            continue;
        if (*s != '0')
            started = 1;
        if (started) {
            n++;
            trailing = *s == '0' ? trailing + 1 : 0;
        }
    }
    return n - trailing;
}

static void check_float(float f, int *bad, int *longer, char *first_bad, size_t cap)
{
    char buf[64], ref[64];
    if (float_text(f, buf, sizeof buf) != 0 || !json_number_ok(buf)) {
        if (!(*bad)++)
            snprintf(first_bad, cap, "%a -> '%s' (bad text)", (double)f, buf);
        return;
    }
    float g = strtof(buf, NULL);
    if (memcmp(&f, &g, sizeof f) != 0) {
        if (!(*bad)++)
            snprintf(first_bad, cap, "%a -> '%s' -> %a", (double)f, buf, (double)g);
        return;
    }
    int k;
    for (k = 1; k < 9; k++) {
        snprintf(ref, sizeof ref, "%.*g", k, (double)f);
        if (strtof(ref, NULL) == f)
            break;
    }
    if (f != 0 && sig_digits(buf) > k) {
        if (!(*longer)++)
            snprintf(first_bad, cap, "%a -> '%s', %%.%dg gives '%s'", (double)f, buf, k, ref);
    }
}

static void test_json_float_roundtrip(void)
{
    uint64_t s = 42;
    int bad = 0, longer = 0;
    char first[160] = "";
    static const float special[] = {0.0f,       -0.0f,         FLT_MIN,   -FLT_MIN,   FLT_MAX,
                                    -FLT_MAX,   FLT_TRUE_MIN, 1.0f,      0.1f,       0.5f,
                                    100.0f,     1e8f,          16777216.f, 16777217.f, 246952192.f,
                                    3.3911049e38f, 1e-45f,     1e-38f,    123456.7f,  -7.0e-10f};
    for (size_t i = 0; i < sizeof special / sizeof special[0]; i++)
        check_float(special[i], &bad, &longer, first, sizeof first);
    /* Powers of two (the asymmetric intervals) and their neighbours. */
    for (int e = -149; e <= 127; e++)
        for (int d = -1; d <= 1; d++) {
            float f = ldexpf(1.0f, e);
            uint32_t u;
            memcpy(&u, &f, sizeof u);
            u = (uint32_t)((int64_t)u + d);
            memcpy(&f, &u, sizeof f);
            if (isfinite(f))
                check_float(f, &bad, &longer, first, sizeof first);
        }
    /* Random bit patterns: every exponent, subnormals, both signs. */
    for (int i = 0; i < 200000; i++) {
        uint32_t u = (uint32_t)test_rand(&s);
        if (i % 8 == 0)
            u &= 0x807fffffu; /* subnormal */
        float f;
        memcpy(&f, &u, sizeof f);
        if (isfinite(f))
            check_float(f, &bad, &longer, first, sizeof first);
    }
    /* Integers around 2^24..2^30 (where ties between decimals occur). */
    for (int i = 0; i < 20000; i++) {
        float f = (float)(int64_t)(test_rand(&s) % (1ull << 31));
        check_float(f, &bad, &longer, first, sizeof first);
    }
    CHECKF(bad == 0, "%d floats do not read back: %s", bad, first);
    CHECKF(longer == 0, "%d floats printed longer than the shortest: %s", longer, first);
    /* Non-finite values are written as null. */
    char buf[64];
    CHECK(float_text(NAN, buf, sizeof buf) == 0 && strcmp(buf, "null") == 0);
    CHECK(float_text(-INFINITY, buf, sizeof buf) == 0 && strcmp(buf, "null") == 0);
}

static void test_json_num_roundtrip(void)
{
    uint64_t s = 7;
    int bad = 0;
    char first[160] = "";
    for (int i = 0; i < 100000; i++) {
        uint64_t u = test_rand(&s);
        double d;
        if (i % 4 == 0)
            d = (test_randf(&s) - 0.5) * 1e6; /* everyday values */
        else if (i % 4 == 1)
            u &= 0x800fffffffffffffull; /* subnormal */
        if (i % 4 != 0)
            memcpy(&d, &u, sizeof d);
        if (i == 0)
            d = -0.0;
        if (i == 1)
            d = DBL_MAX;
        if (i == 2)
            d = 5e-324;
        if (i == 3)
            d = 1e15;
        if (!isfinite(d))
            continue;
        membuf m = {0};
        json_out j;
        json_init(&j, membuf_write_fn, &m, 0);
        json_num(&j, d);
        CHECK(json_finish(&j) == 0);
        char buf[64];
        CHECK(m.len < sizeof buf);
        memcpy(buf, MP(m), m.len);
        buf[m.len] = 0;
        membuf_free(&m);
        double g = strtod(buf, NULL);
        if (!json_number_ok(buf) || memcmp(&g, &d, sizeof d) != 0) {
            if (!bad++)
                snprintf(first, sizeof first, "%a -> '%s' -> %a", d, buf, g);
        }
    }
    CHECKF(bad == 0, "%d doubles do not read back: %s", bad, first);
}

/* ---- malformed input ---- */

/* A valid document: root 0 over leaves 1 and 2 (tris 1 and 0). */
static const char base_doc[] =
    "{\"format\":\"bvhopt-bvh\",\"version\":1,\"offset\":[0,0,0],\"triangles\":2,\"root\":0,"
    "\"node_count\":3,\"nodes\":[{\"lo\":[0,0,0],\"hi\":[2,2,2],\"children\":[1,2]},"
    "{\"lo\":[0,0,0],\"hi\":[1,1,1],\"first\":0,\"count\":1},"
    "{\"lo\":[1,1,1],\"hi\":[2,2,2],\"first\":1,\"count\":1}],\"tris\":[1,0]}";

/* base_doc with the first occurrence of `from` replaced by `to`. */
static char *edited(const char *from, const char *to)
{
    const char *at = strstr(base_doc, from);
    if (!at)
        return NULL;
    size_t n = strlen(base_doc), a = (size_t)(at - base_doc), f = strlen(from), t = strlen(to);
    char *s = malloc(n - f + t + 1);
    if (!s)
        return NULL;
    memcpy(s, base_doc, a);
    memcpy(s + a, to, t);
    memcpy(s + a + t, at + f, n - a - f + 1);
    return s;
}

/* Reads exactly len bytes from a private heap copy, so ASan sees any
 * read past the end. Returns the error code. */
static int read_copy(const void *data, size_t len, char *err, size_t errlen)
{
    unsigned char *copy = malloc(len ? len : 1);
    if (!copy)
        return -1;
    memcpy(copy, data, len);
    bvh_t t;
    double off[3];
    int rc = bvh_read(copy, len, &t, off, err, errlen);
    if (rc == 0) {
        char e2[256];
        if (bvh_validate(&t, NULL, e2, sizeof e2) != 0)
            rc = -2; /* accepted a tree that is not valid */
        bvh_free(&t);
    } else if (t.nodes || t.tris || t.nnodes) {
        rc = -3; /* failure must leave the output empty */
    }
    free(copy);
    return rc;
}

static void test_json_base_valid(void)
{
    char err[256] = "";
    CHECKF(read_copy(base_doc, strlen(base_doc), err, sizeof err) == 0, "%s", err);
    /* White space everywhere between tokens, and keys in another order. */
    const char *spaced =
        " \n{ \"nodes\" : [ { \"children\" : [ 1 , 2 ] , \"hi\" : [ 2 , 2 , 2 ] , \"lo\" : [ 0 , "
        "0 , 0 ] } ,\r\n\t{ \"count\" : 1 , \"first\" : 0 , \"lo\" : [ 0 , 0 , 0 ] , \"hi\" : [ "
        "1 , 1 , 1 ] } , { \"hi\" : [ 2 , 2 , 2 ] , \"first\" : 1 , \"lo\" : [ 1 , 1 , 1 ] , "
        "\"count\" : 1 } ] , \"tris\" : [ 1 , 0 ] , \"root\" : 0 , \"node_count\" : 3 , "
        "\"triangles\" : 2 , \"offset\" : [ 1.5e7 , -2E-3 , 0.0 ] , \"version\" : 1 , \"format\" "
        ": \"bvhopt-bvh\" }\n\n";
    bvh_t t;
    double off[3];
    CHECKF(bvh_read(spaced, strlen(spaced), &t, off, err, sizeof err) == 0, "%s", err);
    CHECK(t.nnodes == 3 && t.ntris == 2 && t.root == 0 && t.tris[0] == 1);
    CHECK(t.nodes[1].parent == 0 && t.nodes[2].parent == 0 && t.nodes[0].parent == BVH_NONE);
    CHECK(t.nodes[2].count == 1 && t.nodes[2].left == 1 && t.nodes[2].right == BVH_NONE);
    CHECK(off[0] == 1.5e7 && off[1] == -2e-3 && off[2] == 0);
    bvh_free(&t);
}

static void test_json_malformed(void)
{
    static const struct {
        const char *from, *to, *want; /* want: a substring of the message */
    } cases[] = {
        {"bvhopt-bvh", "bvhopt-mesh", "format"},
        {"\"version\":1", "\"version\":2", "version"},
        {"\"version\":1", "\"version\":1.0", "integer"},
        {"\"version\":1", "\"version\":-1", "negative"},
        {"\"version\":1", "\"version\":01", "leading zero"},
        {"\"version\":1", "\"version\":\"1\"", "integer"},
        {"\"node_count\":3", "\"node_count\":4", "node_count"},
        {"\"node_count\":3", "\"node_count\":2", "node_count"},
        {"\"node_count\":3", "\"node_count\":4294967295", "node_count"},
        {"\"triangles\":2", "\"triangles\":3", "triangles"},
        {"\"triangles\":2", "\"triangles\":1", "triangles"},
        {"\"root\":0", "\"root\":3", "root"},
        {"\"root\":0", "\"root\":1", "unreachable"},
        {"\"root\":0", "\"root\":4294967296", "too large"},
        {"\"root\":0", "\"root\":99999999999999999999999999", "too large"},
        {"[1,2]", "[1,3]", "out of range"},
        {"[1,2]", "[1,4294967295]", "out of range"},
        {"[1,2]", "[1,1]", "twice"},
        {"[1,2]", "[0,2]", "twice"}, /* cycle through the root */
        {"[1,2]", "[1, 2, 3]", "expected ']'"},
        {"[1,2]", "[1]", "expected ','"},
        {"\"tris\":[1,0]", "\"tris\":[1,1]", "twice"},
        {"\"tris\":[1,0]", "\"tris\":[1,2]", "out of range"},
        {"\"tris\":[1,0]", "\"tris\":[1,0,]", "integer"},
        {"\"first\":1,\"count\":1", "\"first\":1,\"count\":2", "exceeds"},
        {"\"first\":1,\"count\":1", "\"first\":0,\"count\":1", "another leaf"},
        {"\"first\":1,\"count\":1", "\"first\":1,\"count\":0", "count is 0"},
        {"\"first\":1,\"count\":1", "\"first\":1", "needs"},
        {"\"first\":1,\"count\":1", "\"first\":1,\"count\":1,\"children\":[1,2]", "both"},
        {"\"hi\":[2,2,2]", "\"hi\":[2,2,1e39]", "out of range"},
        {"\"hi\":[2,2,2]", "\"hi\":[2,2,1e99999]", "out of range"},
        {"\"hi\":[2,2,2]", "\"hi\":[2,2,null]", "null"},
        {"\"hi\":[2,2,2]", "\"hi\":[2,2,NaN]", "expected a number"},
        {"\"hi\":[2,2,2]", "\"hi\":[2,2,Infinity]", "expected a number"},
        {"\"hi\":[2,2,2]", "\"hi\":[2,2,.5]", "expected a number"},
        {"\"hi\":[2,2,2]", "\"hi\":[2,2,2.]", "digit"},
        {"\"hi\":[2,2,2]", "\"hi\":[2,2,2e]", "digit"},
        {"\"hi\":[2,2,2]", "\"hi\":[2,2,0x10]", "expected"},
        {"\"hi\":[2,2,2]", "\"hi\":[2,2]", "expected ','"},
        {"\"hi\":[2,2,2]", "\"hi\":[1,2,2]", "contain"},
        {"\"hi\":[1,1,1]", "\"hi\":[-1,1,1]", "lo > hi"},
        {"\"hi\":[2,2,2]", "\"hi\":[2,2,2],\"hi\":[2,2,2]", "duplicate"},
        {"\"hi\":[2,2,2]", "\"high\":[2,2,2]", "unknown key"},
        {"\"root\":0", "\"root\":0,\"root\":0", "duplicate"},
        {"\"root\":0", "\"root\":0,\"extra\":0", "unknown key"},
        {"\"root\":0,", "", "missing key \"root\""},
        {",\"tris\":[1,0]", "", "missing key \"tris\""},
        {"\"format\"", "\"form\\u0061t\"", "escape"},
        {"\"format\"", "\"form\nat\"", "control"},
        {"\"format\"", "\"formatformatformatformat\"", "too long"},
        {"\"offset\":[0,0,0]", "\"offset\":[0,0,1e400]", "out of range"},
        {"\"offset\":[0,0,0]", "\"offset\":[0,0]", "expected ','"},
        {"\"nodes\":[", "\"nodes\":[[[[[[[[[[[[[[[[[[[[", "expected '{'"},
        {"\"nodes\":[{", "\"nodes\":[{{", "expected '\"'"},
        {"\"nodes\":[{", "\"nodes\":[{}", "missing"},
        {"\"tris\":[1,0]}", "\"tris\":[1,0]}x", "after the end"},
        {"\"tris\":[1,0]}", "\"tris\":[1,0]}}", "after the end"},
        {"\"tris\":[1,0]}", "\"tris\":[1,0]", "expected ','"},
        {"{\"format\"", "[{\"format\"", "not a BVH"},
        {":1,", ":1 ", "expected ','"},
    };
    char err[256];
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char *doc = edited(cases[i].from, cases[i].to);
        CHECKF(doc, "case %zu: pattern not in the base document", i);
        err[0] = 0;
        int rc = read_copy(doc, strlen(doc), err, sizeof err);
        free(doc);
        CHECKF(rc == BVH_EINVAL, "case %zu (%s -> %s): rc %d, '%s'", i, cases[i].from, cases[i].to,
               rc, err);
        CHECKF(strstr(err, cases[i].want), "case %zu (%s -> %s): message '%s' lacks '%s'", i,
               cases[i].from, cases[i].to, err, cases[i].want);
    }
}

static void test_json_garbage(void)
{
    char err[256];
    static const char *const docs[] = {"", " ", "{", "}", "{}", "[]", "null", "hello", "\"x\"",
                                       "{\"format\"", "{\"format\":", "{\"format\":\"bvhopt-bvh\"",
                                       "{\"format\":\"bvhopt-bvh\",}", "{,}", "{\"\":1}",
                                       "\xef\xbb\xbf{}", "{\"nodes\":[]}"};
    for (size_t i = 0; i < sizeof docs / sizeof docs[0]; i++) {
        int rc = read_copy(docs[i], strlen(docs[i]), err, sizeof err);
        CHECKF(rc == BVH_EINVAL, "doc %zu: rc %d", i, rc);
    }
    /* Deep nesting: never recursion, just an error at the first '['. */
    size_t n = 200000;
    char *deep = malloc(n + 40);
    CHECK(deep);
    memset(deep, '[', n);
    CHECK(read_copy(deep, n, err, sizeof err) == BVH_EINVAL);
    memcpy(deep, "{\"nodes\":", 9);
    CHECK(read_copy(deep, n, err, sizeof err) == BVH_EINVAL);
    CHECKF(strstr(err, "byte 10"), "'%s'", err);
    memset(deep, '{', n);
    CHECK(read_copy(deep, n, err, sizeof err) == BVH_EINVAL);
    /* A very long number. */
    memcpy(deep, "{\"version\":", 11);
    memset(deep + 11, '7', n - 11);
    CHECK(read_copy(deep, n, err, sizeof err) == BVH_EINVAL);
    CHECKF(strstr(err, "too large"), "'%s'", err);
    memcpy(deep, "{\"offset\":[1", 12);
    memset(deep + 12, '7', n - 12);
    CHECK(read_copy(deep, n, err, sizeof err) == BVH_EINVAL);
    CHECKF(strstr(err, "too long"), "'%s'", err);
    free(deep);
    /* NUL bytes and random bytes. */
    char withnul[sizeof base_doc];
    memcpy(withnul, base_doc, sizeof base_doc);
    withnul[40] = 0;
    CHECK(read_copy(withnul, sizeof base_doc - 1, err, sizeof err) == BVH_EINVAL);
    uint64_t s = 5;
    unsigned char junk[512];
    for (int k = 0; k < 2000; k++) {
        size_t len = (size_t)(test_rand(&s) % sizeof junk);
        for (size_t i = 0; i < len; i++)
            junk[i] = (unsigned char)test_rand(&s);
        if (len && k % 2)
            junk[0] = '{';
        CHECK(read_copy(junk, len, err, sizeof err) == BVH_EINVAL);
    }
}

/* Every prefix of a valid document fails; random byte edits either fail or
 * give a tree that validates. */
static void fuzz_doc(const unsigned char *doc, size_t len, const char *what)
{
    char err[256];
    for (size_t n = 0; n < len; n++) {
        int rc = read_copy(doc, n, err, sizeof err);
        CHECKF(rc == BVH_EINVAL, "%s prefix %zu: rc %d", what, n, rc);
    }
    CHECKF(read_copy(doc, len, err, sizeof err) == 0, "%s: %s", what, err);
    unsigned char *m = malloc(len);
    CHECK(m);
    uint64_t s = 99;
    static const unsigned char interesting[] = {'0', '1', '9', '-', '.', 'e', ',', ':', '[', ']',
                                                '{', '}', '"', ' ', 0, 0xff, 0x80};
    for (int k = 0; k < 4000; k++) {
        memcpy(m, doc, len);
        int edits = 1 + (int)(test_rand(&s) % 3);
        for (int e = 0; e < edits; e++) {
            size_t at = (size_t)(test_rand(&s) % len);
            if (test_rand(&s) % 2)
                m[at] = interesting[test_rand(&s) % sizeof interesting];
            else
                m[at] ^= (unsigned char)(1u << (test_rand(&s) % 8));
        }
        int rc = read_copy(m, len, err, sizeof err);
        CHECKF(rc == 0 || rc == BVH_EINVAL, "%s edit %d: rc %d (%s)", what, k, rc, err);
    }
    free(m);
}

static void test_json_fuzz(void)
{
    fuzz_doc((const unsigned char *)base_doc, strlen(base_doc), "json");
    bvh_t t;
    CHECK(make_tree(&t, 9, 2, 1, 1, 3) == 0);
    membuf m = {0};
    char err[256];
    CHECK(bvh_write_json(&t, (double[3]){1e7, 2, 3}, membuf_write_fn, &m, err, sizeof err) == 0);
    CHECK(m.len > 1 && MP(m)[m.len - 1] == '\n');
    fuzz_doc(MP(m), m.len - 1, "json9"); /* without the newline: every prefix is incomplete */
    membuf_free(&m);
    bvh_free(&t);
}

/* ---- binary ---- */

static void put32(unsigned char *b, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        b[i] = (unsigned char)(v >> (8 * i));
}

static void test_binary_layout(void)
{
    bvh_t t;
    CHECK(make_tree(&t, 3, 1, 0, 0, 11) == 0);
    membuf m = {0};
    char err[256];
    CHECK(bvh_write_binary(&t, (double[3]){1, 2, 3}, membuf_write_fn, &m, err, sizeof err) == 0);
    CHECK(m.len == 64 + 36 * (size_t)t.nnodes + 4 * (size_t)t.ntris);
    CHECK(memcmp(MP(m), "BVHOPTB\0", 8) == 0);
    CHECK(MP(m)[8] == 1 && MP(m)[9] == 0 && MP(m)[12] == 4 && MP(m)[13] == 3 && MP(m)[14] == 2 &&
          MP(m)[15] == 1);
    CHECK(MP(m)[16] == t.nnodes && MP(m)[20] == 3 && MP(m)[24] == t.root);
    double one;
    memcpy(&one, MP(m) + 32, 8); /* little-endian host assumed by this check only */
    CHECK(one == 1.0);
    for (int i = 56; i < 64; i++)
        CHECK(MP(m)[i] == 0);
    /* Leaf 0: a = first, b = 0xFFFFFFFF, count. */
    const unsigned char *n0 = MP(m) + 64;
    CHECK(n0[24] == t.nodes[0].left && n0[28] == 0xff && n0[31] == 0xff && n0[32] == 1);
    membuf_free(&m);
    bvh_free(&t);
}

static void test_binary_malformed(void)
{
    bvh_t t;
    CHECK(make_tree(&t, 4, 1, 0, 0, 12) == 0); /* leaves 0..3, inner 4, 5, root 6 */
    CHECK(t.nnodes == 7 && t.root == 6);
    membuf m = {0};
    char err[256];
    CHECK(bvh_write_binary(&t, NULL, membuf_write_fn, &m, err, sizeof err) == 0);
    bvh_free(&t);
    unsigned char *b = malloc(m.len + 8);
    CHECK(b);
    const size_t node = 64, rec = 36, tris = 64 + 7 * 36;
    static const struct {
        size_t at;
        uint32_t v;
        const char *want;
    } cases[] = {
        {0, 0, "magic"}, /* byte 7 changed, see below */
        {8, 2, "version"},
        {12, 0x04030201u, "endian"},
        {16, 8, "truncated"},
        {16, 6, "trailing"},
        {16, 0xffffffffu, "truncated"},
        {16, 0, "node count"},
        {20, 5, "truncated"},
        {20, 0x40000000u, "truncated"},
        {24, 7, "root"},
        {24, 5, "unreachable"},
        {28, 1, "reserved"},
        {60, 1, "reserved"},
        {node + 4 * rec + 24, 9, "out of range"},           /* inner 4's child */
        {node + 4 * rec + 24, 5, "twice"},                  /* 4 -> 5 shares/cycles */
        {node + 6 * rec + 24, 6, "twice"},                  /* root as its own child */
        {node + 4 * rec + 28, 0xffffffffu, "no second child"},
        {node + 0 * rec + 28, 1, "0xFFFFFFFF"},
        {node + 0 * rec + 32, 2, "another leaf"},
        {node + 0 * rec + 24, 4, "exceeds"},
        {node + 0 * rec + 0, 0x7fc00000u, "not finite"},
        {node + 0 * rec + 0, 0x7f800000u, "not finite"},
        {node + 0 * rec + 0, 0x7f000000u, "lo > hi"},
        {tris, 1, "twice"},
        {tris + 4, 4, "out of range"},
        {32, 0, NULL}, /* offset word: still fine */
        {36, 0x7ff00000u, "offset"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        memcpy(b, MP(m), m.len);
        size_t len = m.len;
        if (i == 0)
            b[7] = 'X';
        else if (cases[i].at == tris && cases[i].v == 1)
            memcpy(b + tris, b + tris + 4, 4); /* duplicate the next id */
        else
            put32(b + cases[i].at, cases[i].v);
        err[0] = 0;
        int rc = read_copy(b, len, err, sizeof err);
        if (!cases[i].want) {
            CHECKF(rc == 0, "case %zu: %s", i, err);
            continue;
        }
        CHECKF(rc == BVH_EINVAL, "case %zu: rc %d '%s'", i, rc, err);
        CHECKF(strstr(err, cases[i].want), "case %zu: '%s' lacks '%s'", i, err, cases[i].want);
    }
    /* Appended bytes, every truncation, random edits. */
    memcpy(b, MP(m), m.len);
    b[m.len] = 0;
    CHECK(read_copy(b, m.len + 1, err, sizeof err) == BVH_EINVAL);
    free(b);
    fuzz_doc(MP(m), m.len, "binary");
    membuf_free(&m);
    CHECK(read_copy("BVHOP", 5, err, sizeof err) == BVH_EINVAL);
    CHECKF(strstr(err, "truncated"), "'%s'", err);
    CHECK(read_copy("BVHOPTB", 8, err, sizeof err) == BVH_EINVAL);
    CHECKF(strstr(err, "truncated"), "'%s'", err);
}

/* ---- writer errors ---- */

static void test_write_errors(void)
{
    bvh_t t;
    CHECK(make_tree(&t, 500, 2, 1, 1, 21) == 0);
    char err[256];
    for (int bin = 0; bin < 2; bin++) {
        writer_fn w = bin ? bvh_write_binary : bvh_write_json;
        membuf full = {0};
        CHECK(w(&t, NULL, membuf_write_fn, &full, err, sizeof err) == 0);
        for (size_t cut = 1; cut < full.len; cut += full.len / 7 + 1) {
            membuf m = {0};
            m.limit = cut;
            CHECKF(w(&t, NULL, membuf_write_fn, &m, err, sizeof err) == BVH_EIO, "cut %zu", cut);
            membuf_free(&m);
        }
        membuf_free(&full);
        /* Empty trees, non-finite offsets and boxes are refused. */
        bvh_t e;
        CHECK(bvh_init(&e, 4, 1, err, sizeof err) == 0);
        membuf m = {0};
        CHECK(w(&e, NULL, membuf_write_fn, &m, err, sizeof err) == BVH_EINVAL);
        bvh_free(&e);
        CHECK(w(&t, (double[3]){0, NAN, 0}, membuf_write_fn, &m, err, sizeof err) == BVH_EINVAL);
        float keep = t.nodes[3].hi[1];
        t.nodes[3].hi[1] = INFINITY;
        CHECK(w(&t, NULL, membuf_write_fn, &m, err, sizeof err) == BVH_EINVAL);
        t.nodes[3].hi[1] = keep;
        membuf_free(&m);
    }
    bvh_free(&t);
}

/* A file through bvh_write_file_fn reads back. */
static void test_file_sink(void)
{
    bvh_t t, r;
    CHECK(make_tree(&t, 300, 3, 0, 1, 31) == 0);
    char err[256];
    FILE *f = tmpfile();
    CHECK(f);
    CHECK(bvh_write_json(&t, NULL, bvh_write_file_fn, f, err, sizeof err) == 0);
    long n = ftell(f);
    CHECK(n > 0);
    rewind(f);
    char *buf = malloc((size_t)n);
    CHECK(buf && fread(buf, 1, (size_t)n, f) == (size_t)n);
    fclose(f);
    CHECK(buf[n - 1] == '\n');
    CHECKF(bvh_read(buf, (size_t)n, &r, NULL, err, sizeof err) == 0, "%s", err);
    uint32_t where;
    CHECK(!tree_diff(&t, &r, &where));
    free(buf);
    bvh_free(&t);
    bvh_free(&r);
}

static const test_case cases[] = {
    {"roundtrip_json", test_roundtrip_json},
    {"roundtrip_binary", test_roundtrip_binary},
    {"json_float_roundtrip", test_json_float_roundtrip},
    {"json_num_roundtrip", test_json_num_roundtrip},
    {"json_base_valid", test_json_base_valid},
    {"json_malformed", test_json_malformed},
    {"json_garbage", test_json_garbage},
    {"json_fuzz", test_json_fuzz},
    {"binary_layout", test_binary_layout},
    {"binary_malformed", test_binary_malformed},
    {"write_errors", test_write_errors},
    {"file_sink", test_file_sink},
    {NULL, NULL},
};

TEST_MAIN(cases)
