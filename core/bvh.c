/* bvh.c - allocation, copy, SAH cost, depth, refit and validation of the
 * editable binary BVH (bvh.h). Collapse lives in bvh_collapse.c. */
#include "bvh.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "aabb.h"
#include "err.h"

int bvh_init(bvh_t *t, uint32_t cap, uint32_t ntris, char *err, size_t errlen)
{
    memset(t, 0, sizeof *t);
    t->nodes = malloc((size_t)(cap ? cap : 1) * sizeof *t->nodes);
    t->tris = malloc((size_t)(ntris ? ntris : 1) * sizeof *t->tris);
    if (!t->nodes || !t->tris) {
        bvh_free(t);
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for a BVH of %u nodes", cap);
    }
    t->cap = cap;
    t->ntris = ntris;
    t->root = BVH_NONE;
    return BVH_OK;
}

void bvh_free(bvh_t *t)
{
    free(t->nodes);
    free(t->tris);
    memset(t, 0, sizeof *t);
    t->root = BVH_NONE;
}

int bvh_copy(bvh_t *dst, const bvh_t *src, char *err, size_t errlen)
{
    int rc = bvh_init(dst, src->cap ? src->cap : src->nnodes, src->ntris, err, errlen);
    if (rc)
        return rc;
    memcpy(dst->nodes, src->nodes, (size_t)src->nnodes * sizeof *src->nodes);
    memcpy(dst->tris, src->tris, (size_t)src->ntris * sizeof *src->tris);
    dst->nnodes = src->nnodes;
    dst->root = src->root;
    return BVH_OK;
}

void bvh_cost_sums(const bvh_t *t, double *inner, double *leaf)
{
    double si = 0, sl = 0;
    for (uint32_t i = 0; i < t->nnodes; i++) {
        const bvh_node *n = &t->nodes[i];
        double a = aabb_area(n->lo, n->hi);
        if (bvh_is_leaf(n))
            sl += a * n->count;
        else
            si += a;
    }
    *inner = si;
    *leaf = sl;
}

double bvh_cost(const bvh_t *t, bvh_cost_model cm)
{
    if (!t->nnodes || t->root == BVH_NONE)
        return 0.0;
    double si, sl;
    bvh_cost_sums(t, &si, &sl);
    const bvh_node *r = &t->nodes[t->root];
    double ar = aabb_area(r->lo, r->hi);
    if (!(ar > 0))
        return cm.ci * t->ntris;
    return (cm.ct * si + cm.ci * sl) / ar;
}

uint32_t bvh_leaves(const bvh_t *t)
{
    uint32_t n = 0;
    for (uint32_t i = 0; i < t->nnodes; i++)
        n += bvh_is_leaf(&t->nodes[i]);
    return n;
}

uint32_t bvh_depth(const bvh_t *t)
{
    if (!t->nnodes || t->root == BVH_NONE)
        return 0;
    /* Iterative DFS with an explicit stack: trees can be very deep. */
    uint32_t *stack = malloc((size_t)t->nnodes * 2 * sizeof *stack);
    if (!stack)
        return 0;
    uint32_t sp = 0, best = 0;
    stack[sp++] = t->root;
    stack[sp++] = 1;
    while (sp) {
        uint32_t d = stack[--sp], i = stack[--sp];
        const bvh_node *n = &t->nodes[i];
        if (d > best)
            best = d;
        if (!bvh_is_leaf(n) && sp + 4 <= t->nnodes * 2) {
            stack[sp++] = n->left;
            stack[sp++] = d + 1;
            stack[sp++] = n->right;
            stack[sp++] = d + 1;
        }
    }
    free(stack);
    return best;
}

void bvh_refit_all(bvh_t *t, const mesh_t *m)
{
    if (!t->nnodes || t->root == BVH_NONE)
        return;
    /* Post-order without recursion: collect a pre-order list, then walk it backwards. */
    uint32_t *order = malloc((size_t)t->nnodes * sizeof *order);
    if (!order)
        return;
    uint32_t n = 0, head = 0;
    order[n++] = t->root;
    while (head < n) {
        const bvh_node *nd = &t->nodes[order[head++]];
        if (!bvh_is_leaf(nd) && n + 2 <= t->nnodes) {
            order[n++] = nd->left;
            order[n++] = nd->right;
        }
    }
    for (uint32_t k = n; k-- > 0;) {
        bvh_node *nd = &t->nodes[order[k]];
        aabb_empty(nd->lo, nd->hi);
        if (bvh_is_leaf(nd)) {
            for (uint32_t j = 0; j < nd->count; j++) {
                float lo[3], hi[3];
                mesh_tri_bounds(m, t->tris[nd->left + j], lo, hi);
                aabb_grow(nd->lo, nd->hi, lo, hi);
            }
        } else {
            const bvh_node *a = &t->nodes[nd->left], *b = &t->nodes[nd->right];
            aabb_grow(nd->lo, nd->hi, a->lo, a->hi);
            aabb_grow(nd->lo, nd->hi, b->lo, b->hi);
        }
    }
    free(order);
}

static int box_has_nan(const bvh_node *n)
{
    for (int k = 0; k < 3; k++)
        if (isnan(n->lo[k]) || isnan(n->hi[k]))
            return 1;
    return 0;
}

int bvh_validate(const bvh_t *t, const mesh_t *m, char *err, size_t errlen)
{
    int rc = BVH_OK;
    if (t->nnodes == 0 || t->root >= t->nnodes)
        return bvh_seterr(err, errlen, BVH_EINVAL, "empty tree or root %u out of range", t->root);
    if (t->nodes[t->root].parent != BVH_NONE)
        return bvh_seterr(err, errlen, BVH_EINVAL, "root %u has parent %u", t->root,
                          t->nodes[t->root].parent);
    unsigned char *seen = calloc(t->nnodes, 1);
    unsigned char *tseen = calloc(t->ntris ? t->ntris : 1, 1);
    uint32_t *stack = malloc((size_t)t->nnodes * sizeof *stack);
    if (!seen || !tseen || !stack) {
        rc = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory validating the tree");
        goto out;
    }
    uint32_t sp = 0, visited = 0, tris_seen = 0;
    stack[sp++] = t->root;
    while (sp) {
        uint32_t i = stack[--sp];
        if (seen[i]) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL, "node %u reached twice (cycle or shared child)", i);
            goto out;
        }
        seen[i] = 1;
        visited++;
        const bvh_node *n = &t->nodes[i];
        if (box_has_nan(n)) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL, "node %u has NaN in its box", i);
            goto out;
        }
        if (bvh_is_leaf(n)) {
            if ((uint64_t)n->left + n->count > t->ntris) {
                rc = bvh_seterr(err, errlen, BVH_EINVAL, "leaf %u range %u+%u exceeds %u triangles",
                                i, n->left, n->count, t->ntris);
                goto out;
            }
            for (uint32_t j = 0; j < n->count; j++) {
                uint32_t tri = t->tris[n->left + j];
                if (tri >= t->ntris || (m && tri >= m->ntris)) {
                    rc = bvh_seterr(err, errlen, BVH_EINVAL, "leaf %u names triangle %u out of range",
                                    i, tri);
                    goto out;
                }
                if (tseen[tri]) {
                    rc = bvh_seterr(err, errlen, BVH_EINVAL, "triangle %u referenced twice (leaf %u)",
                                    tri, i);
                    goto out;
                }
                tseen[tri] = 1;
                tris_seen++;
                if (m) {
                    float lo[3], hi[3];
                    mesh_tri_bounds(m, tri, lo, hi);
                    if (!aabb_contains(n->lo, n->hi, lo, hi)) {
                        rc = bvh_seterr(err, errlen, BVH_EINVAL,
                                        "leaf %u box does not contain triangle %u", i, tri);
                        goto out;
                    }
                }
            }
        } else {
            uint32_t c[2] = {n->left, n->right};
            for (int k = 0; k < 2; k++) {
                if (c[k] >= t->nnodes) {
                    rc = bvh_seterr(err, errlen, BVH_EINVAL, "node %u child %u out of range", i, c[k]);
                    goto out;
                }
                const bvh_node *ch = &t->nodes[c[k]];
                if (ch->parent != i) {
                    rc = bvh_seterr(err, errlen, BVH_EINVAL,
                                    "node %u: child %u has parent link %u", i, c[k], ch->parent);
                    goto out;
                }
                if (!aabb_contains(n->lo, n->hi, ch->lo, ch->hi)) {
                    rc = bvh_seterr(err, errlen, BVH_EINVAL,
                                    "node %u box does not contain child %u", i, c[k]);
                    goto out;
                }
                if (sp >= t->nnodes) {
                    rc = bvh_seterr(err, errlen, BVH_EINVAL, "more edges than nodes at node %u", i);
                    goto out;
                }
                stack[sp++] = c[k];
            }
            if (n->left == n->right) {
                rc = bvh_seterr(err, errlen, BVH_EINVAL, "node %u has the same child twice", i);
                goto out;
            }
        }
    }
    if (visited != t->nnodes) {
        rc = bvh_seterr(err, errlen, BVH_EINVAL, "%u of %u nodes unreachable from the root",
                        t->nnodes - visited, t->nnodes);
        goto out;
    }
    if (tris_seen != t->ntris || (m && t->ntris != m->ntris)) {
        rc = bvh_seterr(err, errlen, BVH_EINVAL, "leaves reference %u triangles, tree has %u%s",
                        tris_seen, t->ntris, m && t->ntris != m->ntris ? ", mesh differs" : "");
        goto out;
    }
out:
    free(seen);
    free(tseen);
    free(stack);
    return rc;
}

size_t bvh_bytes(const bvh_t *t)
{
    return (size_t)t->cap * sizeof *t->nodes + (size_t)t->ntris * sizeof *t->tris;
}
