/* bvh.h - the editable binary BVH, its SAH cost, validation and leaf collapse.
 *
 * One representation serves builders, the optimizer and serialization: an
 * array of nodes with parent links that can be edited in place. Nodes are kept
 * as an array of small structs rather than separate arrays because every hot
 * loop that edits the tree (refit, removal, insertion search) reads a node's box
 * and links together; the traversal layout (trace.h) is a separate compact copy.
 *
 * Boxes are in the mesh frame (see mesh.h). Leaves refer to a range of `tris`,
 * whose entries are triangle indices into the mesh. */
#ifndef BVH_BVH_H
#define BVH_BVH_H

#include <stddef.h>
#include <stdint.h>

#include "mesh.h"

#define BVH_NONE UINT32_MAX

typedef struct bvh_node {
    float lo[3], hi[3];
    uint32_t parent; /* BVH_NONE for the root */
    uint32_t left;   /* inner: first child;  leaf: first entry of bvh.tris */
    uint32_t right;  /* inner: second child; leaf: BVH_NONE */
    uint32_t count;  /* inner: 0;            leaf: number of triangles (>= 1) */
} bvh_node;          /* 40 bytes */

typedef struct bvh {
    bvh_node *nodes;
    uint32_t nnodes; /* slots 0..nnodes-1 are all part of the tree */
    uint32_t cap;    /* allocated slots */
    uint32_t root;
    uint32_t *tris;  /* ntris triangle indices, in leaf order */
    uint32_t ntris;
} bvh_t;

/* SAH cost constants: C_T per inner node traversal, C_I per triangle test. */
typedef struct bvh_cost_model {
    double ct, ci;
} bvh_cost_model;

#define BVH_COST_DEFAULT ((bvh_cost_model){1.0, 1.0})

static inline int bvh_is_leaf(const bvh_node *n) { return n->count != 0; }

/* Allocates room for cap nodes and ntris triangle entries; zero nodes used. */
int bvh_init(bvh_t *t, uint32_t cap, uint32_t ntris, char *err, size_t errlen);
void bvh_free(bvh_t *t);

/* Deep copy (dst is overwritten; free it first if it held a tree). */
int bvh_copy(bvh_t *dst, const bvh_t *src, char *err, size_t errlen);

/* SAH cost (C_T * sum_inner SA + C_I * sum_leaf SA * count) / SA(root),
 * accumulated in double. A tree whose root box has zero area costs
 * C_I * ntris (every ray that reaches it tests every triangle). */
double bvh_cost(const bvh_t *t, bvh_cost_model cm);

/* The two sums of the cost, unnormalized: inner = sum_inner SA(N),
 * leaf = sum_leaf SA(N) * |N|. */
void bvh_cost_sums(const bvh_t *t, double *inner, double *leaf);

/* Depth of the deepest leaf (root alone = 1). */
uint32_t bvh_depth(const bvh_t *t);

/* Number of leaves. */
uint32_t bvh_leaves(const bvh_t *t);

/* Recomputes every box bottom-up from the triangles (leaves) and children. */
void bvh_refit_all(bvh_t *t, const mesh_t *m);

/* Checks every invariant: root has no parent; each child's parent link points
 * back; every node is reachable exactly once (no cycles); each triangle index
 * 0..ntris-1 is referenced by exactly one leaf; each box contains its
 * children's boxes and its triangles' bounds; no NaN in any box.
 * m may be NULL (then triangle bounds are not checked). Returns 0 if valid,
 * BVH_EINVAL with the first violation described otherwise. */
int bvh_validate(const bvh_t *t, const mesh_t *m, char *err, size_t errlen);

/* Replaces the tree by one where every subtree of at most max_leaf triangles
 * whose SAH cost as a single leaf is no higher than as a subtree becomes a
 * leaf (bottom-up). Node order becomes depth-first; tris is reordered so
 * leaves own contiguous ranges. Returns 0 or an error. */
int bvh_collapse(bvh_t *t, const mesh_t *m, bvh_cost_model cm, uint32_t max_leaf,
                 char *err, size_t errlen);

/* Bytes used by the tree's arrays (allocated capacity). */
size_t bvh_bytes(const bvh_t *t);

#endif
