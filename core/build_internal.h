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
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "aabb.h"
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

/* A box as six scalar accumulators: loops that grow one keep it in
 * registers (the 4-lane form above went through memory in the bounds
 * passes, and aabb_grow's loop over the axes is not unrolled at -O2).
 * Same comparisons as build_grow4 and aabb_grow, so all give the same bits. */
typedef struct build_box {
    float lo[3], hi[3];
} build_box;

static inline void build_box_empty(build_box *x)
{
    aabb_empty(x->lo, x->hi);
}

static inline void build_box_grow(build_box *x, const float lo[3], const float hi[3])
{
    x->lo[0] = lo[0] < x->lo[0] ? lo[0] : x->lo[0];
    x->lo[1] = lo[1] < x->lo[1] ? lo[1] : x->lo[1];
    x->lo[2] = lo[2] < x->lo[2] ? lo[2] : x->lo[2];
    x->hi[0] = hi[0] > x->hi[0] ? hi[0] : x->hi[0];
    x->hi[1] = hi[1] > x->hi[1] ? hi[1] : x->hi[1];
    x->hi[2] = hi[2] > x->hi[2] ? hi[2] : x->hi[2];
}

/* Copies the box out element by element (so it can stay in registers). */
static inline void build_box_store(const build_box *x, float lo[3], float hi[3])
{
    lo[0] = x->lo[0];
    lo[1] = x->lo[1];
    lo[2] = x->lo[2];
    hi[0] = x->hi[0];
    hi[1] = x->hi[1];
    hi[2] = x->hi[2];
}

/* The SAH sweeps evaluate costs in float on extents scaled by 1 / (largest
 * extent of the node box lo/hi), so areas stay at most 3 per triangle at any
 * coordinate range; the scale is 1 when that extent is 0 or its inverse is
 * not finite. Returns the scale; *unscale turns a scaled half-area cost back
 * into an unnormalized area (2 ext^2, or 2). */
static inline float build_cost_scale(const float lo[3], const float hi[3], double *unscale)
{
    float ext = 0;
    for (int k = 0; k < 3; k++) {
        float d = hi[k] - lo[k];
        ext = d > ext ? d : ext;
    }
    const int norm = ext > 0 && isfinite(1.0f / ext);
    *unscale = norm ? 2.0 * (double)ext * ext : 2.0;
    return norm ? 1.0f / ext : 1.0f;
}

/* Half the surface area of box lo/hi with extents scaled by inv, in float. */
static inline float build_half_area(const float lo[3], const float hi[3], float inv)
{
    float dx = (hi[0] - lo[0]) * inv, dy = (hi[1] - lo[1]) * inv, dz = (hi[2] - lo[2]) * inv;
    return dx * dy + dy * dz + dz * dx;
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

/* Node bookkeeping of the depth-first order (build_drive, build_small). */

/* Opens the next node as the right child of parent (the root when parent is
 * BVH_NONE) and returns its index. */
static inline uint32_t build_node_open(bvh_t *t, uint32_t parent)
{
    uint32_t ni = t->nnodes++;
    t->nodes[ni].parent = parent;
    if (parent == BVH_NONE)
        t->root = ni;
    else
        t->nodes[parent].right = ni;
    return ni;
}

/* Makes node ni inner and opens the next node as its left child. */
static inline uint32_t build_node_descend(bvh_t *t, uint32_t ni)
{
    uint32_t li = t->nnodes++;
    t->nodes[ni].left = li;
    t->nodes[ni].count = 0;
    t->nodes[li].parent = ni;
    return li;
}

static inline void build_node_box(bvh_t *t, uint32_t ni, const float lo[3], const float hi[3])
{
    memcpy(t->nodes[ni].lo, lo, sizeof t->nodes[ni].lo);
    memcpy(t->nodes[ni].hi, hi, sizeof t->nodes[ni].hi);
}

/* Makes node ni a leaf of cnt triangles from tris[first]. */
static inline void build_node_leaf(bvh_t *t, uint32_t ni, uint32_t first, uint32_t cnt)
{
    t->nodes[ni].left = first;
    t->nodes[ni].right = BVH_NONE;
    t->nodes[ni].count = cnt;
}

/* A range of refs waiting for its node: the unit of work of build_drive. */
typedef struct build_task {
    uint32_t b, e, parent; /* refs [b, e); parent node, BVH_NONE for the root */
    float lo[3], hi[3];    /* box of refs [b, e) */
    float clo[3], chi[3];  /* bounds of their lo + hi, where the builder keeps them */
} build_task;

/* A builder's split step. Called for a range too large for build_small (when
 * the driver uses it) whose node box is already written: returns 0 to make
 * the range a leaf, or fills L and R (b, e, boxes, and centroid bounds where
 * the builder keeps them; not parent) with [task->b, m) and [m, task->e),
 * refs reordered so that each side is contiguous, and returns 1. */
typedef int (*build_split_fn)(void *ctx, const build_task *task, build_task *L, build_task *R);

typedef struct build_driver {
    bvh_t *t;             /* allocated by build_tree_alloc */
    const build_cfg *cfg;
    build_ref *refs;      /* the order leaves index; becomes t->tris */
    int small;            /* ranges of at most BUILD_SMALL refs go to build_small */
    int cent;             /* the root task gets centroid bounds */
    build_split_fn split;
    void *ctx;            /* split's first argument */
} build_driver;

/* Fills L and R with [b, m) and [m, e) of refs: ranges, boxes and, when
 * cent, centroid bounds. */
void build_task_split(const build_ref *refs, uint32_t b, uint32_t m, uint32_t e, int cent,
                      build_task *L, build_task *R);

/* Unnormalized SAH child cost SA_L n_L + SA_R n_R of two filled tasks. */
static inline double build_child_cost(const build_task *L, const build_task *R)
{
    return aabb_area(L->lo, L->hi) * (double)(L->e - L->b) +
           aabb_area(R->lo, R->hi) * (double)(R->e - R->b);
}

/* Builds the whole tree top-down (build_drive.c): nodes in depth-first order
 * (node, left subtree, right subtree), parents and child links set, leaves
 * of the ranges split declines, t->tris from refs at the end. Iterative, so
 * any depth works. Returns 0, or BVH_ENOMEM when the task stack cannot grow
 * (the tree is then partial; bvh_build frees it). */
int build_drive(const build_driver *d, char *err, size_t errlen);

/* The builders. Each fills an already-allocated tree t (build_tree_alloc). */
int build_median(const mesh_t *m, const build_cfg *c, bvh_t *t, char *err, size_t errlen);
int build_sah_binned(const mesh_t *m, const build_cfg *c, bvh_t *t, char *err, size_t errlen);
int build_sah_sweep(const mesh_t *m, const build_cfg *c, bvh_t *t, char *err, size_t errlen);

#endif
