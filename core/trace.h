/* trace.h - the CPU ray caster: a compact traversal copy of a BVH and
 * closest-hit / any-hit ray queries over it.
 *
 * Robustness (DESIGN.md section 4):
 *  - ray/triangle: watertight (Woop, Benthin, Wald 2013) including the
 *    double-precision recomputation when an edge function is exactly 0, so
 *    rays through shared edges and vertices of a closed mesh never slip through;
 *  - ray/box: Ize 2013 (far distance scaled by 1 + 2*gamma(3), folded into the
 *    inverse direction used for far planes; NaN-ignoring min/max), correct for
 *    axis-parallel rays and zero-thickness boxes;
 *  - degenerate triangles (mesh_tri_degenerate: zero area as stored in
 *    float) are left out of the layout and so never hit;
 *  - a ray with NaN or Inf in its origin or direction, an all-zero direction,
 *    or tmax NaN or < 0 is a miss. Hits have 0 <= t <= tmax (t in units of d,
 *    which need not be normalized; any magnitude works: d is rescaled by an
 *    exact power of two internally when it is extreme). A ray starting on a
 *    surface may report that surface at t ~ 0 or skip it (the same answer
 *    from every tracer); callers offset such origins (render.h says how);
 *  - the result is deterministic and independent of traversal order and
 *    layout: the hit is the smallest (t, mesh triangle index) among the
 *    triangles accepted by the watertight test and by the slab test of the
 *    triangle's own bounding box (see trace_common.h), so every tracer here
 *    (binary, stackless, 4-wide, 8-wide, SIMD or portable) returns the same
 *    triangle and bit-identical t, u, v;
 *  - any depth: the binary traversal uses a fixed stack of TRACE_STACK
 *    entries when the tree is shallow enough for it (a traversal stack never
 *    holds more than depth-1 entries) and otherwise a stackless traversal that
 *    walks parent links (O(1) memory, correct at any depth); the 8-wide path
 *    falls back to the 4-wide one when its stack could overflow (more than
 *    TRACE_STACK8 wide levels), the 4-wide to the binary one (more than
 *    TRACE_STACK4). Tested on a 10k-level tree.
 *
 * Rays and the layout are in the MESH frame (mesh.h: original = stored +
 * m->offset). trace_world_rays converts rays given in the input's frame. */
#ifndef BVH_TRACE_H
#define BVH_TRACE_H

#include <stddef.h>
#include <stdint.h>

#include "bvh.h"
#include "mesh.h"

/* Fixed traversal stacks, in the units of trace_bvh's stack bounds: the
 * binary walks hold up to TRACE_STACK entries (trees needing more are walked
 * stacklessly), the 4-wide closest-hit walk 3 * TRACE_STACK4 and its any-hit
 * walk TRACE_STACK4_ANY (a tree needing more uses the binary path), the
 * 8-wide ones 7 * TRACE_STACK8 and TRACE_STACK8_ANY (else the 4-wide path).
 * Kept below a page each: a larger traversal stack costs a stack probe per
 * call. */
#define TRACE_STACK 256
#define TRACE_STACK4 64
#define TRACE_STACK8 32
#define TRACE_STACK4_ANY 128
#define TRACE_STACK8_ANY 128

typedef struct trace_ray {
    float o[3], d[3], tmax; /* mesh frame; hits at t in [0, tmax] */
} trace_ray;

typedef struct trace_hit {
    uint32_t tri; /* mesh triangle index, UINT32_MAX for a miss */
    float t;      /* +inf for a miss */
    float u, v;   /* barycentrics: point = (1-u-v) v0 + u v1 + v v2 */
} trace_hit;

/* Work counters, accumulated (callers zero them). */
typedef struct trace_counters {
    uint64_t rays;  /* queries */
    uint64_t nodes; /* inner nodes visited (binary: inner nodes whose two child
                       boxes were tested; 4- and 8-wide: wide nodes visited) */
    uint64_t tris;  /* ray/triangle tests */
    uint64_t packs; /* 4- and 8-wide walks: SIMD triangle packs tested (binary walks: 0) */
} trace_counters;

/* Binary node: an inner node holding both children's boxes (one cache line),
 * as structure of arrays: lo[axis][child], hi[axis][child].
 * ref[k] with TRACE_LEAF set is a leaf: (ref & ~TRACE_LEAF) is the first
 * stored triangle (tv, tid) and cnt[k] the number of triangles (0 possible
 * when all its triangles were degenerate); otherwise ref[k] is an inner node
 * index. Slot 0 holds the child whose box (as the tree stores it) has the
 * smaller surface area, the tree's left child on a tie; the binary walks
 * enter it first where they have no other order (trace_layout.c). */
#define TRACE_LEAF 0x80000000u

typedef struct trace_node2 {
    float lo[3][2], hi[3][2];
    uint32_t ref[2];
    uint32_t cnt[2];
} trace_node2; /* 64 bytes */

/* 4-wide node collapsed from the binary tree, boxes as structure of arrays.
 * A leaf slot has (ref & ~TRACE_LEAF) = its first triangle pack and cnt its
 * triangles (packs: ceil(cnt / 4), consecutive). Unused slots have an empty
 * box (lo = +inf, hi = -inf) and are never hit. The wide node arrays are in
 * depth-first order: each node's largest-box inner child right after it (the
 * greedy collapse, TRACE_LAYOUT_GREEDY: each node's children side by side). */
typedef struct trace_node4 {
    float lo[3][4], hi[3][4];
    uint32_t ref[4];
    uint32_t cnt[4];
} trace_node4; /* 128 bytes */

/* A stored triangle: its vertices as three rows x, y, z of four floats,
 * tv[4 * axis + vertex], the fourth of each row 0 (so one aligned 16-byte
 * load gives one coordinate of all three vertices). */
#define TRACE_TRI_FLOATS 12

/* 8-wide node (AVX2 path), collapsed from the binary tree like trace_node4;
 * leaf slots refer to packs of eight triangles (trace_tri8). */
typedef struct trace_node8 {
    float lo[3][8], hi[3][8];
    uint32_t ref[8];
    uint32_t cnt[8];
} trace_node8; /* 256 bytes */

/* Four triangles for the wide paths' SIMD triangle test: v[vertex][axis]
 * [lane]. Unused lanes have NaN vertices (never hit) and id UINT32_MAX. */
typedef struct trace_tri4 {
    float v[3][3][4];
    uint32_t id[4]; /* mesh triangle index */
} trace_tri4; /* 160 bytes */

/* Eight triangles for the 8-wide path's AVX2 triangle test, likewise. */
typedef struct trace_tri8 {
    float v[3][3][8];
    uint32_t id[8];
} trace_tri8; /* 320 bytes */

/* The greedy collapse (TRACE_LAYOUT_GREEDY): subtrees of at most this many
 * triangles become one leaf of the 4-wide tree (one pack), of the 8-wide
 * tree (one pack of eight); leaves of one wide node with adjacent triangles
 * and nested boxes share a pack up to that many (trace_collapse.c,
 * merge_leaves). */
#define TRACE_WIDE_LEAF 4
#define TRACE_WIDE8_LEAF 8

/* The cost model of the wide walks, which the default collapse minimizes
 * (trace_collapse.c: a dynamic program over every binary subtree, Ylitie,
 * Karras, Laine 2017, section 3) and trace_bvh_wide_cost reports:
 *   cost = (sum over wide inner nodes N of NODE * SA(N)
 *          + sum over wide leaves L of SA(L) * (PACK * packs(L) + TRI * |L|)) / SA(root)
 * with packs(L) = ceil(|L| / lanes). A wide leaf is a binary subtree (its
 * stored triangles are one contiguous range) of at most MAX_PACKS packs.
 * Units: one wide node visit = 1. Fitted to this CPU's 8-wide walk (AMD EPYC
 * Zen 5, 2 cores shared, gcc -O2) by
 *   make bench-bins
 *   build/bench/bench_trace rays SCENE 256 192 /tmp/s.rays
 *   build/bench/bench_trace wide SCENE /tmp/s.rays 3 200 fit
 * which times 28 collapses of the binned and the optimized tree (the DP under
 * several pack costs and leaf limits, the greedy one) interleaved, and fits
 * the CPU time per ray by least squares on (1, wide nodes, packs) per ray
 * (the lanes' own share cannot be told apart from the packs': triangle
 * tests ~ packs x fill, so TRI = 0). Measured ns per node / per pack, their
 * ratio (primary rays; shadow rays): oa_thor inside 9.4 / 12.5, 1.33 (8.3 /
 * 7.6, 0.92); cyberparcour01 inside 8.1 / 5.2, 0.65 (6.0 / 10.8, 1.82).
 * Armadillo and sphere_100k vary too little between collapses for a fit
 * (their time per ray is 40-150 ns of ray set-up and memory latency beside
 * ~2-7 nodes). PACK = 1.2, the mean ratio. A wide node of a 4-wide tree is
 * cheaper but so is its pack: the 4-wide walk (CPUs without AVX2) was not
 * fitted on its own and uses the same constants. */
#define TRACE_WIDE4_COST_NODE 1.0
#define TRACE_WIDE4_COST_PACK 1.2
#define TRACE_WIDE4_COST_TRI 0.0
#define TRACE_WIDE4_MAX_PACKS 4
#define TRACE_WIDE8_COST_NODE 1.0
#define TRACE_WIDE8_COST_PACK 1.2
#define TRACE_WIDE8_COST_TRI 0.0
#define TRACE_WIDE8_MAX_PACKS 4

typedef struct trace_bvh {
    trace_node2 *n2;     /* inner nodes, depth-first order */
    uint32_t *parent2;   /* parent inner node of each inner node (BVH_NONE at the root) */
    uint32_t n2count;
    trace_node4 *n4;     /* 4-wide inner nodes; NULL unless built (TRACE_LAYOUT_WIDE4) */
    uint32_t n4count;
    trace_node8 *n8;     /* 8-wide inner nodes; NULL unless built and the CPU runs the AVX2 path */
    uint32_t n8count;
    trace_tri4 *p4;      /* triangle packs of the 4-wide leaves */
    uint32_t p4count;
    trace_tri8 *p8;      /* triangle packs of the 8-wide leaves (with n8) */
    uint32_t p8count;
    float *tv;           /* TRACE_TRI_FLOATS per stored triangle (leaf order), see above */
    uint32_t *tid;       /* mesh triangle index per stored triangle */
    uint32_t ntris;      /* stored (non-degenerate) triangles */
    uint32_t degenerate; /* triangles left out */
    float root_box[6];   /* lo xyz, hi xyz of the whole tree */
    float root_lo4[4], root_hi4[4]; /* root_box as lo xyz -inf and hi xyz +inf (the
                                       8-wide set-up's four-lane root box test) */
    uint32_t root_ref, root_cnt;   /* binary root (inner index or TRACE_LEAF | first) */
    uint32_t root4_ref, root4_cnt; /* 4-wide root (inner index or TRACE_LEAF | pack) */
    uint32_t root8_ref, root8_cnt; /* 8-wide root (inner index or TRACE_LEAF | p8 pack) */
    uint32_t depth2;     /* levels of the binary tree (root alone = 1) */
    uint32_t depth4;     /* levels of 4-wide inner nodes (0 without n4) */
    uint32_t depth8;     /* levels of 8-wide inner nodes (0 without n8) */
    /* Exact bounds on the traversal stacks for this tree (trace_layout.c
     * computes them from the node arrays), which decide whether a fixed stack
     * suffices. Depth alone would be far too strict: a chain of nodes with one
     * leaf child each is deep but never pushes, and optimized trees over many
     * identical triangles are such chains (hard_duplicate_10k: depth 366).
     * stack2: most nodes with two inner children on a root path (the binary
     * walks push one entry at such a node). stack4, stack8: most entries of
     * the closest-hit wide walks (4-wide: hit slots - 1 per node, leaves
     * included; 8-wide: hit inner slots - 1), summed along a root path.
     * stack4_any, stack8_any: most (node, mask) entries of the any-hit wide
     * walks (one where an inner slot is taken and a used slot follows it). */
    uint32_t stack2, stack4, stack4_any, stack8, stack8_any;
} trace_bvh;

/* Which parts of the layout to build (trace_bvh_build_layout), OR-ed:
 *  BINARY: the binary nodes, parent links and stored triangles. Always built
 *          (the wide trees are collapsed from it and every walk falls back to
 *          it); the flag exists so callers can say what they use.
 *  WIDE4:  the 4-wide tree (n4, p4).
 *  WIDE8:  the 8-wide tree (n8, p8); ignored unless trace_cpu_avx2().
 *  FAST:   what trace_closest4 / trace_occluded4 run on this CPU: the 8-wide
 *          tree with AVX2, else the 4-wide one; with AVX2 also the 4-wide
 *          tree when this tree is too deep for the 8-wide walks' stacks (so
 *          the fast path takes the same walk as with ALL).
 *  ALL:    BINARY | WIDE4 | WIDE8, what trace_bvh_build builds.
 *  GREEDY: the wide trees are collapsed greedily (each wide node opens its
 *          largest-area entry until it has `width`; every subtree of at most
 *          TRACE_WIDE_LEAF / TRACE_WIDE8_LEAF triangles is a leaf), the
 *          layout before the cost-optimal collapse; for comparisons. Without
 *          it the wide trees are the cheapest under the model above.
 * Every walk works on every subset: a wide walk whose tree is absent runs
 * the next narrower walk that exists (8-wide -> 4-wide -> binary), exactly as
 * when its fixed stack is too small; results are the same (only the work
 * counters and the speed differ). trace_walk_kind says which walk runs. */
enum {
    TRACE_LAYOUT_BINARY = 1u << 0,
    TRACE_LAYOUT_WIDE4 = 1u << 1,
    TRACE_LAYOUT_WIDE8 = 1u << 2,
    TRACE_LAYOUT_FAST = 1u << 3,
    TRACE_LAYOUT_GREEDY = 1u << 4,
    TRACE_LAYOUT_ALL = TRACE_LAYOUT_BINARY | TRACE_LAYOUT_WIDE4 | TRACE_LAYOUT_WIDE8,
    TRACE_LAYOUT_ALL_FLAGS = TRACE_LAYOUT_ALL | TRACE_LAYOUT_FAST | TRACE_LAYOUT_GREEDY
};

/* Builds the traversal layout of tree t over mesh m: copies triangle vertices
 * in leaf order (dropping degenerate triangles), builds the binary node
 * array and the wide ones layouts asks for (TRACE_LAYOUT_* above; an unknown
 * bit is BVH_EINVAL). Checks the tree's structure (indices in range, no
 * cycles, triangle ids < m->ntris); boxes are those of the tree, grown where
 * needed to contain their contents. Returns 0, or an error with *out zeroed.
 * trace_bvh_build is trace_bvh_build_layout with TRACE_LAYOUT_ALL. */
int trace_bvh_build_layout(trace_bvh *out, const bvh_t *t, const mesh_t *m, unsigned layouts,
                           char *err, size_t errlen);
int trace_bvh_build(trace_bvh *out, const bvh_t *t, const mesh_t *m, char *err, size_t errlen);

/* A cost model of the wide walks (the constants above are the default):
 * NODE, PACK and TRI as in the formula, leaves of at most max_packs packs. */
typedef struct trace_wide_model {
    double node, pack, tri;
    uint32_t max_packs; /* >= 1 */
} trace_wide_model;

/* trace_bvh_build_layout with the cost-optimal collapse minimizing other
 * models (m4 for the 4-wide tree, m8 for the 8-wide one; NULL: the default)
 * - for fitting and measuring the model (bench_trace fit); the wide cost
 * reported by trace_bvh_wide_cost stays the default model's. A model with a
 * negative or non-finite constant or max_packs 0 is BVH_EINVAL. */
int trace_bvh_build_model(trace_bvh *out, const bvh_t *t, const mesh_t *m, unsigned layouts,
                          const trace_wide_model *m4, const trace_wide_model *m8, char *err,
                          size_t errlen);
void trace_bvh_free(trace_bvh *tb);
size_t trace_bvh_bytes(const trace_bvh *tb);

/* The cost of tb's width-wide tree (4 or 8) under the wide walk's model
 * (TRACE_WIDE*_COST_*, above), divided by the root box's area like the SAH
 * cost; 0 for an empty tree, NAN when that tree was not built (or width is
 * neither 4 nor 8). */
double trace_bvh_wide_cost(const trace_bvh *tb, int width);

/* Robust binary traversal: closest hit nearer child first (a node's leaf
 * children tested at the node, SSE2 triangle test when the compiler targets
 * SSE2); any hit unordered with an early exit. Return 1 on a hit (h filled),
 * 0 on a miss (h->tri = UINT32_MAX, h->t = +inf). c may be NULL.
 * trace_occluded stops at the first hit; h may be NULL there. */
int trace_closest(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c);
int trace_occluded(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c);

/* The stackless parent-link traversal the binary path uses for deep trees
 * (exposed so tests can run it on any tree). Same results. */
int trace_closest_stackless(const trace_bvh *tb, const trace_ray *r, trace_hit *h,
                            trace_counters *c);
int trace_occluded_stackless(const trace_bvh *tb, const trace_ray *r, trace_hit *h,
                             trace_counters *c);

/* Fast path: the widest traversal this CPU runs on this layout - 8-wide with
 * AVX2 when the CPU has it (runtime check) and the layout has n8, else 4-wide
 * (SSE2 intrinsics when the compiler targets SSE2, a portable scalar fallback
 * otherwise) when it has n4, else the binary walk. Same results as
 * trace_closest (bit-identical t, u, v and the same triangle). */
int trace_closest4(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c);
int trace_occluded4(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c);

/* The two wide traversals by name (tests, benches). The 8-wide one runs the
 * 4-wide one when tb has no 8-wide tree (not built, CPU without AVX2, or not
 * x86-64), the 4-wide one the binary one when tb has no 4-wide tree (see
 * TRACE_LAYOUT_*). Counters: nodes = nodes visited by the walk that ran. */
int trace_closest_bvh4(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c);
int trace_occluded_bvh4(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c);
int trace_closest_bvh8(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c);
int trace_occluded_bvh8(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c);

/* 1 when this build has the 8-wide AVX2 path and the CPU runs it. */
int trace_cpu_avx2(void);

/* Which implementation the fast path uses: "bvh8-avx2", "bvh4-sse2" or
 * "bvh4-portable". trace_wide4_kind: the 4-wide one ("bvh4-sse2" or
 * "bvh4-portable"). */
const char *trace_wide_kind(void);
const char *trace_wide4_kind(void);

/* The walk this tree actually gets (the layout may lack a wide tree, see
 * TRACE_LAYOUT_*, and the fixed stacks may not hold it, see TRACE_STACK):
 * wide != 0 names trace_closest4 / trace_occluded4's, else
 * trace_closest / trace_occluded's; any_hit picks the any-hit walk. One of
 * "bvh8-avx2", "bvh4-sse2", "bvh4-portable", "bvh2" or "bvh2-stackless". */
const char *trace_walk_kind(const trace_bvh *tb, int wide, int any_hit);

/* Casts n rays given in the INPUT's frame: records of 7 floats ox oy oz dx dy
 * dz tmax. Origins are moved into the mesh frame in double (o - m->offset),
 * then rounded to float. Writes per ray the mesh triangle index (any_hit: 0)
 * or -1, and t in units of the given direction (+inf for a miss; with any_hit
 * the t of the hit found, not necessarily the closest). Uses the fast path. */
int trace_world_rays(const trace_bvh *tb, const mesh_t *m, const float *rays7, size_t n,
                     int any_hit, int32_t *out_tri, float *out_t, char *err, size_t errlen);

/* --- reference (trace_ref.c): brute force over every triangle in double --- */

typedef struct trace_ref_hit {
    uint32_t tri; /* UINT32_MAX for a miss */
    double t;
    double b[3];  /* barycentrics of v0, v1, v2 */
} trace_ref_hit;

/* Ray o + t d against triangle tri of m in double: returns 1 when the ray's
 * line crosses the triangle's plane (t and signed barycentrics b filled, the
 * point inside when all b >= 0), 0 when the triangle is degenerate or the ray
 * is parallel to its plane. Does not look at any t interval. */
int trace_ref_tri(const mesh_t *m, uint32_t tri, const double o[3], const double d[3],
                  double *t, double b[3]);

/* Closest hit over all non-degenerate triangles with 0 <= t <= tmax and all
 * barycentrics >= 0 (ties broken by the smaller triangle index). Returns 1 on
 * a hit. The ray is in the mesh frame, in double. */
int trace_ref_closest(const mesh_t *m, const double o[3], const double d[3], double tmax,
                      trace_ref_hit *h);

#endif
