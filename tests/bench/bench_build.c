/* bench_build.c - our three top-down builders on one scene, one thread,
 * leaf size 1, C_T = C_I = 1 (the settings of the Embree comparison).
 *
 *   bench_build FILE REPS
 * prints per builder and repetition:
 *   build scene=S tris=T builder=B rep=R sec=X wall=W cost=C nodes=N depth=D
 * (sec: process CPU seconds of bvh_build, wall: its wall seconds;
 * the cost is bvh_cost of the tree just built; it is the same every rep).
 * After the timed runs, each builder's tree is checked once: bvh_validate, and
 * the cost recomputed here from boxes refitted to the triangles (so a builder
 * cannot look better by storing boxes that are too small):
 *   build_check scene=S builder=B valid=0|1 cost=C recount=C2 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "aabb.h"
#include "bench_mesh.h"
#include "bench_util.h"
#include "build.h"
#include "bvh.h"
#include "mesh.h"

/* SAH cost (C_T = C_I = 1) of t with every box recomputed from the triangles:
 * nodes are visited children-first with an explicit stack. NAN on failure. */
static double recount_cost(const bvh_t *t, const mesh_t *m)
{
    float(*box)[6] = malloc((size_t)t->nnodes * sizeof *box);
    uint32_t *st = malloc(2 * (size_t)t->nnodes * sizeof *st);
    double inner = 0, leaf = 0, cost = NAN;
    if (!box || !st)
        goto out;
    size_t len = 0;
    st[len++] = t->root;
    while (len) { /* entries: node, or node | 0x80000000 when its children are done */
        uint32_t e = st[--len], n = e & 0x7fffffffu;
        const bvh_node *nd = &t->nodes[n];
        float *b = box[n];
        aabb_empty(b, b + 3);
        if (bvh_is_leaf(nd)) {
            for (uint32_t i = 0; i < nd->count; i++) {
                float lo[3], hi[3];
                mesh_tri_bounds(m, t->tris[nd->left + i], lo, hi);
                aabb_grow(b, b + 3, lo, hi);
            }
            leaf += aabb_area(b, b + 3) * nd->count;
        } else if (e & 0x80000000u) {
            aabb_grow(b, b + 3, box[nd->left], box[nd->left] + 3);
            aabb_grow(b, b + 3, box[nd->right], box[nd->right] + 3);
            inner += aabb_area(b, b + 3);
        } else {
            st[len++] = n | 0x80000000u;
            st[len++] = nd->left;
            st[len++] = nd->right;
        }
    }
    double sa = aabb_area(box[t->root], box[t->root] + 3);
    cost = sa > 0 ? (inner + leaf) / sa : (double)t->ntris;
out:
    free(box);
    free(st);
    return cost;
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: bench_build FILE REPS\n");
        return 2;
    }
    const char *path = argv[1];
    int reps = atoi(argv[2]) > 0 ? atoi(argv[2]) : 5;
    char name[256], err[512];
    mesh_t m;
    if (bench_load_mesh("bench_build", path, &m, name, sizeof name))
        return 1;
    static const bvh_builder builders[] = {BVH_BUILD_MEDIAN, BVH_BUILD_SAH_BINNED,
                                           BVH_BUILD_SAH_SWEEP};
    int status = 0;
    for (size_t b = 0; b < sizeof builders / sizeof *builders && !status; b++) {
        bvh_build_opts o;
        bvh_build_opts_default(&o);
        o.builder = builders[b];
        o.max_leaf = 1;
        o.cost = BVH_COST_DEFAULT;
        for (int r = 0; r < reps; r++) {
            bvh_t t;
            double t0 = bench_cpu_process(), w0 = bench_now();
            if (bvh_build(&m, &o, &t, err, sizeof err)) {
                fprintf(stderr, "bench_build: %s: %s: %s\n", path, bvh_builder_name(o.builder),
                        err);
                status = 1;
                break;
            }
            double sec = bench_cpu_process() - t0, wall = bench_now() - w0;
            bench_rec("build",
                      "scene=%s tris=%u builder=%s bins=%u rep=%d sec=%.9g wall=%.9g "
                      "cost=%.9g nodes=%u depth=%u",
                      name, m.ntris, bvh_builder_name(o.builder), o.bins, r, sec, wall,
                      bvh_cost(&t, BVH_COST_DEFAULT), t.nnodes, bvh_depth(&t));
            if (r == reps - 1) {
                int valid = bvh_validate(&t, &m, err, sizeof err) == 0;
                if (!valid)
                    fprintf(stderr, "bench_build: %s: %s: invalid tree: %s\n", path,
                            bvh_builder_name(o.builder), err);
                bench_rec("build_check", "scene=%s builder=%s valid=%d cost=%.9g recount=%.9g",
                          name, bvh_builder_name(o.builder), valid, bvh_cost(&t, BVH_COST_DEFAULT),
                          recount_cost(&t, &m));
            }
            bvh_free(&t);
        }
    }
    mesh_free(&m);
    return status;
}
