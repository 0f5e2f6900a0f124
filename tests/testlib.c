#include "testlib.h"

#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "gen.h"

static int g_failed;
static const char *g_skip;
static char g_msg[1024];

void test_fail(const char *file, int line, const char *fmt, ...)
{
    va_list ap;
    int n = snprintf(g_msg, sizeof g_msg, "%s:%d: ", file, line);
    va_start(ap, fmt);
    if (n > 0 && (size_t)n < sizeof g_msg)
        vsnprintf(g_msg + n, sizeof g_msg - (size_t)n, fmt, ap);
    va_end(ap);
    g_failed = 1;
}

void test_skip(const char *why) { g_skip = why; }

int test_failed(void) { return g_failed; }

int test_run_all(const test_case *cases, int argc, char **argv)
{
    int fails = 0, n = 0;
    for (const test_case *c = cases; c->name; c++)
        n += argc <= 1 || strstr(c->name, argv[1]) != NULL;
    printf("CASES %d\n", n); /* tests/run.sh fails a run that reports fewer */
    for (const test_case *c = cases; c->name; c++) {
        if (argc > 1 && !strstr(c->name, argv[1]))
            continue;
        g_failed = 0;
        g_skip = NULL;
        g_msg[0] = 0;
        c->fn();
        if (g_failed) {
            printf("FAIL %s: %s\n", c->name, g_msg);
            fails++;
        } else if (g_skip) {
            printf("SKIP %s: %s\n", c->name, g_skip);
        } else {
            printf("PASS %s\n", c->name);
        }
        fflush(stdout);
    }
    return fails ? 1 : 0;
}

const char *test_scene(const char *name)
{
    static char path[4096];
    const char *dir = getenv("BVHOPT_SCENES");
    if (!dir)
        dir = "../shared/scenes";
    snprintf(path, sizeof path, "%s/%s", dir, name);
    return access(path, R_OK) == 0 ? path : NULL;
}

uint64_t test_rand(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

double test_randf(uint64_t *s) { return (double)(test_rand(s) >> 11) * (1.0 / 9007199254740992.0); }

int test_soup_in(mesh_t *m, uint32_t n, uint64_t seed, double lo, double width, double size,
                 int flat)
{
    char err[256];
    gen_mesh g;
    int rc = gen_soup_box(n, seed, lo, width, size, flat, &g, err, sizeof err);
    if (!rc)
        rc = gen_to_mesh(&g, m, err, sizeof err);
    gen_free(&g);
    if (rc)
        fprintf(stderr, "test_soup: %s\n", err);
    return rc;
}

int test_soup(mesh_t *m, uint32_t n, uint64_t seed, double size)
{
    return test_soup_in(m, n, seed, 0, 1, size, 0);
}

int test_four_mesh(uint32_t n, mesh_t *m)
{
    static const double v[4][3][3] = {
        {{0, 0, 0}, {1, 0, 0}, {0, 1, 1}},
        {{2, 0, 0}, {3, 0, 0}, {2, 1, 1}},
        {{0, 4, 0}, {1, 4, 0}, {0, 5, 1}},
        {{2, 4, 0}, {3, 4, 0}, {2, 5, 1}},
    };
    uint32_t idx[12];
    for (uint32_t i = 0; i < 12; i++)
        idx[i] = i;
    char err[256];
    int rc = mesh_from_doubles(&v[0][0][0], 3 * n, idx, n, m, err, sizeof err);
    if (rc)
        fprintf(stderr, "test_four_mesh: %s\n", err);
    return rc;
}

int test_four_tree(bvh_t *t, char *err, size_t errlen)
{
    int rc = bvh_init(t, 7, 4, err, errlen);
    if (rc)
        return rc;
    bvh_node *n = t->nodes;
    n[0] = (bvh_node){{0, 0, 0}, {3, 5, 1}, BVH_NONE, 1, 4, 0};
    n[1] = (bvh_node){{0, 0, 0}, {3, 1, 1}, 0, 2, 3, 0};
    n[2] = (bvh_node){{0, 0, 0}, {1, 1, 1}, 1, 0, BVH_NONE, 1};
    n[3] = (bvh_node){{2, 0, 0}, {3, 1, 1}, 1, 1, BVH_NONE, 1};
    n[4] = (bvh_node){{0, 4, 0}, {3, 5, 1}, 0, 5, 6, 0};
    n[5] = (bvh_node){{0, 4, 0}, {1, 5, 1}, 4, 2, BVH_NONE, 1};
    n[6] = (bvh_node){{2, 4, 0}, {3, 5, 1}, 4, 3, BVH_NONE, 1};
    for (uint32_t i = 0; i < 4; i++)
        t->tris[i] = i;
    t->nnodes = 7;
    t->root = 0;
    return 0;
}

int test_chain_tree(bvh_t *t, const mesh_t *m, int leaf_left, char *err, size_t errlen)
{
    const uint32_t n = m->ntris;
    int rc = bvh_init(t, 2 * n - 1, n, err, errlen);
    if (rc)
        return rc;
    for (uint32_t i = 0; i < n; i++) {
        t->tris[i] = i;
        t->nodes[i] = (bvh_node){{0, 0, 0}, {0, 0, 0}, BVH_NONE, i, BVH_NONE, 1};
    }
    for (uint32_t j = 0; j + 1 < n; j++) {
        uint32_t me = n + j, next = j + 2 < n ? n + j + 1 : n - 1;
        uint32_t l = leaf_left ? j : next, r = leaf_left ? next : j;
        t->nodes[me] = (bvh_node){{0, 0, 0}, {0, 0, 0}, j ? me - 1 : BVH_NONE, l, r, 0};
        t->nodes[j].parent = me;
        t->nodes[next].parent = me;
    }
    t->nnodes = 2 * n - 1;
    t->root = n;
    bvh_refit_all(t, m);
    return 0;
}
