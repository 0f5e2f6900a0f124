/* build_internal.h - what the builders (build*.c) share: the 32-byte
 * triangle reference they partition, tree allocation, a growable task stack,
 * the leaf rule, the exact small-subtree sweep, and the per-builder entry
 * points that bvh_build dispatches to. Not part of the public API.
 *
 * Layout note: the builders keep per-triangle boxes as an array of 32-byte
 * references that is partitioned in place (each node's range contiguous),
 * rather than boxes and centroids as separate arrays indexed through a
 * permutation: every pass then streams memory instead of gathering it,
 * which is what makes large scenes fast. Centroids are recomputed as lo + hi
 * (twice the centroid: same order and bins, no multiply). */
#ifndef BVH_BUILD_INTERNAL_H
#define BVH_BUILD_INTERNAL_H

#include <float.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "build.h"
#include "bvh.h"
#include "mesh.h"

/* Subtrees of at most this many triangles are finished by build_small. */
#define BUILD_SMALL 16

/* A triangle's box, four lanes per corner so box updates vectorize.
 * lo[3] holds the triangle index's bits, hi[3] is 0; lane 3 of any box
 * accumulated from refs is junk and never read. */
typedef struct build_ref {
    float lo[4];
    float hi[4];
} build_ref;

static inline uint32_t build_ref_id(const build_ref *r)
{
    uint32_t id;
    memcpy(&id, &r->lo[3], sizeof id);
    return id;
}

static inline void build_grow4(float lo[4], float hi[4], const float alo[4], const float ahi[4])
{
    float a[4], d[4];
    for (int k = 0; k < 4; k++) {
        a[k] = alo[k] < lo[k] ? alo[k] : lo[k];
        d[k] = ahi[k] > hi[k] ? ahi[k] : hi[k];
    }
    for (int k = 0; k < 4; k++) {
        lo[k] = a[k];
        hi[k] = d[k];
    }
}

static inline void build_empty4(float lo[4], float hi[4])
{
    for (int k = 0; k < 4; k++) {
        lo[k] = FLT_MAX;
        hi[k] = -FLT_MAX;
    }
}

/* Surface area of a (non-empty) box of float extents, in double. */
static inline double build_area(const float lo[3], const float hi[3])
{
    double dx = (double)hi[0] - (double)lo[0];
    double dy = (double)hi[1] - (double)lo[1];
    double dz = (double)hi[2] - (double)lo[2];
    return 2.0 * (dx * dy + dy * dz + dz * dx);
}

/* Options as the builders use them (defaults filled in, checked). */
typedef struct build_cfg {
    uint32_t max_leaf, bins;
    double ct, ci;
} build_cfg;

/* A leaf only when the range is small enough and no more expensive than its
 * best split (split_cost: the unnormalized SA_L n_L + SA_R n_R). */
static inline int build_want_leaf(const build_cfg *cfg, uint32_t n, double area,
                                  double split_cost)
{
    if (n <= 1)
        return 1;
    if (n > cfg->max_leaf)
        return 0;
    return cfg->ci * n * area <= cfg->ct * area + cfg->ci * split_cost;
}

/* malloc-compatible (free()-able) allocation; large blocks are aligned and
 * marked for transparent huge pages where the OS offers them. */
void *build_big_alloc(size_t bytes);

/* Allocates the output tree for ntris triangles: cap = 2 * ntris - 1 nodes. */
int build_tree_alloc(bvh_t *t, uint32_t ntris, char *err, size_t errlen);

/* Fills refs[0..ntris) in triangle order (boxes exactly mesh_tri_bounds). */
void build_refs_init(const mesh_t *m, build_ref *refs);

/* Box of refs[b, e) and, when clo is not NULL, bounds of their lo + hi. */
void build_range_bounds(const build_ref *refs, uint32_t b, uint32_t e, float lo[3], float hi[3],
                        float clo[3], float chi[3]);
void build_cent_bounds(const build_ref *refs, uint32_t b, uint32_t e, float clo[3],
                       float chi[3]);

/* Exact SAH sweep for a whole small subtree (build_sweep.c): builds the
 * subtree over refs[b, e) (1 <= e - b <= BUILD_SMALL, box lo/hi) with node ni
 * (allocated, parent linked) as its root, allocating further nodes from
 * t->nnodes in depth-first order, and reorders refs[b, e) so that leaves own
 * contiguous ranges. Coincident centroids split in half in ref order. */
void build_small(bvh_t *t, const build_cfg *cfg, build_ref *refs, uint32_t b, uint32_t e,
                 uint32_t ni, const float lo[3], const float hi[3]);

/* A growable array of fixed-size elements used as an explicit stack, so
 * builders never recurse (degenerate inputs can make trees n levels deep). */
typedef struct build_stack {
    unsigned char *data;
    size_t len, cap, elem;
} build_stack;

void build_stack_init(build_stack *s, size_t elem);
void build_stack_free(build_stack *s);
/* Returns a slot for one more element, or NULL when out of memory. */
void *build_stack_push(build_stack *s);
/* Copies the top element into out and removes it; 0 when empty. */
int build_stack_pop(build_stack *s, void *out);

/* The builders. Each fills an already-allocated tree t (build_tree_alloc). */
int build_median(const mesh_t *m, const build_cfg *c, bvh_t *t, char *err, size_t errlen);
int build_sah_binned(const mesh_t *m, const build_cfg *c, bvh_t *t, char *err, size_t errlen);
int build_sah_sweep(const mesh_t *m, const build_cfg *c, bvh_t *t, char *err, size_t errlen);

#endif
