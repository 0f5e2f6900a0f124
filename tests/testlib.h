/* testlib.h - the project's minimal unit-test harness.
 *
 * Each tests/test_*.c defines a table of cases and ends with TEST_MAIN(table).
 * The binary prints "CASES N" (the number of cases it will run), then one
 * line per case: "PASS name", "FAIL name: file:line: what" or "SKIP name:
 * why"; tests/run.sh counts them and fails a binary that reports fewer or
 * exits non-zero. An optional argument runs only
 * the cases whose name contains it. */
#ifndef TESTLIB_H
#define TESTLIB_H

#include <stdint.h>
#include <stdio.h>

#include "bvh.h"
#include "mesh.h"

typedef struct test_case {
    const char *name;
    void (*fn)(void);
} test_case;

void test_fail(const char *file, int line, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
void test_skip(const char *why);
int test_failed(void);
int test_run_all(const test_case *cases, int argc, char **argv);

/* Path of a scene in ../shared/scenes (or $BVHOPT_SCENES); NULL when absent. */
const char *test_scene(const char *name);

/* Deterministic generator (splitmix64) for randomized tests. */
uint64_t test_rand(uint64_t *state);
double test_randf(uint64_t *state); /* uniform in [0, 1) */

/* ---- fixtures shared by the tests ---- */

/* n random triangles (own vertices each) of size ~size, centres in [0, 1)^3;
 * core's gen_soup_box (gen.h). Prints the error and returns it on failure. */
int test_soup(mesh_t *m, uint32_t n, uint64_t seed, double size);
/* The same with centres in [lo, lo + width)^3; flat puts every z at 0. */
int test_soup_in(mesh_t *m, uint32_t n, uint64_t seed, double lo, double width, double size,
                 int flat);

/* The first n (1..4) of four fixed triangles A, B, C, D whose boxes are unit
 * cubes: A = [0,1]x[0,1]x[0,1], B = [2,3]x[0,1]x[0,1], C = [0,1]x[4,5]x[0,1],
 * D = [2,3]x[4,5]x[0,1]. */
int test_four_mesh(uint32_t n, mesh_t *m);
/* The hand-built tree over them: root 0 = {1, 4}, 1 = {A 2, B 3},
 * 4 = {C 5, D 6}, leaf k holding triangle k; boxes exact (SA: leaves 6,
 * pairs 14, root 46; cost 98/46 at C_T = C_I = 1). */
int test_four_tree(bvh_t *t, char *err, size_t errlen);

/* A caterpillar over the n = m->ntris >= 2 triangles: inner node n + j has
 * leaf j and the next inner node (the last: the two last leaves) as children,
 * the leaf on the left when leaf_left (else on the right); root n, depth n,
 * boxes refitted. Returns 0, or an error of bvh_init. */
int test_chain_tree(bvh_t *t, const mesh_t *m, int leaf_left, char *err, size_t errlen);

#define CHECK(c)                                                                                   \
    do {                                                                                           \
        if (!(c)) {                                                                                \
            test_fail(__FILE__, __LINE__, "%s", #c);                                               \
            return;                                                                                \
        }                                                                                          \
    } while (0)

#define CHECKF(c, ...)                                                                             \
    do {                                                                                           \
        if (!(c)) {                                                                                \
            test_fail(__FILE__, __LINE__, __VA_ARGS__);                                            \
            return;                                                                                \
        }                                                                                          \
    } while (0)

#define SKIP(why)                                                                                  \
    do {                                                                                           \
        test_skip(why);                                                                            \
        return;                                                                                    \
    } while (0)

#define TEST_MAIN(table)                                                                           \
    int main(int argc, char **argv) { return test_run_all(table, argc, argv); }

#endif
