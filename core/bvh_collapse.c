/* bvh_collapse.c - bottom-up SAH leaf collapse (bvh_collapse in bvh.h).
 *
 * Pass 1 (post-order, iterative): for every node the subtree's triangle
 * count and its best unnormalized SAH cost, and whether it should become a
 * leaf: count <= max_leaf and C_I * count * SA <= C_T * SA + cost(L) + cost(R).
 * Pass 2 (pre-order): a new compact tree in depth-first order (left child
 * right after its parent), each leaf owning a contiguous range of the new
 * tris array. Boxes are kept, so the cost can only go down. */
#include <stdlib.h>
#include <string.h>

#include "aabb.h"
#include "bvh.h"
#include "err.h"

typedef struct emit_item {
    uint32_t old, parent; /* old node index, new parent index */
    uint32_t side;        /* 0: parent's left, 1: parent's right */
} emit_item;

int bvh_collapse(bvh_t *t, const mesh_t *m, bvh_cost_model cm, uint32_t max_leaf, char *err,
                 size_t errlen)
{
    (void)m;
    if (!t || t->nnodes == 0 || t->root >= t->nnodes)
        return bvh_seterr(err, errlen, BVH_EINVAL, "collapse: empty tree");
    if (max_leaf < 1)
        return bvh_seterr(err, errlen, BVH_EINVAL, "collapse: max_leaf must be at least 1");
    uint32_t nn = t->nnodes;
    int rc = BVH_OK;
    uint32_t *order = malloc((size_t)nn * sizeof *order);
    uint32_t *cnt = malloc((size_t)nn * sizeof *cnt);
    double *cost = malloc((size_t)nn * sizeof *cost);
    unsigned char *mk = calloc(nn, 1); /* 1: becomes (or is) a leaf */
    emit_item *stack = malloc((size_t)nn * sizeof *stack);
    uint32_t *gather = malloc((size_t)nn * sizeof *gather);
    bvh_node *nodes = NULL;
    uint32_t *tris = NULL;
    if (!order || !cnt || !cost || !mk || !stack || !gather) {
        rc = bvh_seterr(err, errlen, BVH_ENOMEM, "collapse: out of memory for %u nodes", nn);
        goto out;
    }

    /* Pre-order list (parents before children); walked backwards it is a
     * valid bottom-up order. */
    uint32_t no = 0, head = 0;
    order[no++] = t->root;
    while (head < no) {
        const bvh_node *nd = &t->nodes[order[head++]];
        if (bvh_is_leaf(nd))
            continue;
        if (nd->left >= nn || nd->right >= nn || no + 2 > nn) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL, "collapse: malformed tree at node %u",
                            order[head - 1]);
            goto out;
        }
        order[no++] = nd->left;
        order[no++] = nd->right;
    }
    for (uint32_t k = no; k-- > 0;) {
        uint32_t i = order[k];
        const bvh_node *nd = &t->nodes[i];
        double sa = aabb_area(nd->lo, nd->hi);
        if (bvh_is_leaf(nd)) {
            cnt[i] = nd->count;
            cost[i] = cm.ci * nd->count * sa;
            mk[i] = 1;
            continue;
        }
        uint64_t c = (uint64_t)cnt[nd->left] + cnt[nd->right];
        double keep = cm.ct * sa + cost[nd->left] + cost[nd->right];
        double asleaf = cm.ci * (double)c * sa;
        cnt[i] = c > UINT32_MAX ? UINT32_MAX : (uint32_t)c;
        if (c <= max_leaf && asleaf <= keep) {
            cost[i] = asleaf;
            mk[i] = 1;
        } else {
            cost[i] = keep;
        }
    }

    /* Pass 2: emit the new tree. */
    uint32_t cap = t->cap >= nn ? t->cap : nn;
    nodes = malloc((size_t)cap * sizeof *nodes);
    tris = malloc((size_t)(t->ntris ? t->ntris : 1) * sizeof *tris);
    if (!nodes || !tris) {
        rc = bvh_seterr(err, errlen, BVH_ENOMEM, "collapse: out of memory for %u nodes", nn);
        goto out;
    }
    uint32_t sp = 0, nnew = 0, ntri = 0;
    stack[sp++] = (emit_item){t->root, BVH_NONE, 0};
    while (sp) {
        emit_item it = stack[--sp];
        const bvh_node *od = &t->nodes[it.old];
        uint32_t ni = nnew++;
        bvh_node *nd = &nodes[ni];
        memcpy(nd->lo, od->lo, sizeof nd->lo);
        memcpy(nd->hi, od->hi, sizeof nd->hi);
        nd->parent = it.parent;
        if (it.parent != BVH_NONE) {
            if (it.side)
                nodes[it.parent].right = ni;
            else
                nodes[it.parent].left = ni;
        }
        if (mk[it.old]) {
            /* Gather the subtree's triangles, left to right. */
            nd->left = ntri;
            nd->right = BVH_NONE;
            uint32_t gp = 0;
            gather[gp++] = it.old;
            while (gp) {
                const bvh_node *g = &t->nodes[gather[--gp]];
                if (bvh_is_leaf(g)) {
                    if ((uint64_t)g->left + g->count > t->ntris ||
                        (uint64_t)ntri + g->count > t->ntris) {
                        rc = bvh_seterr(err, errlen, BVH_EINVAL,
                                        "collapse: leaf range %u+%u out of range", g->left,
                                        g->count);
                        goto out;
                    }
                    memcpy(tris + ntri, t->tris + g->left, (size_t)g->count * sizeof *tris);
                    ntri += g->count;
                } else {
                    if (gp + 2 > nn) {
                        rc = bvh_seterr(err, errlen, BVH_EINVAL, "collapse: malformed tree");
                        goto out;
                    }
                    gather[gp++] = g->right;
                    gather[gp++] = g->left;
                }
            }
            nd->count = ntri - nd->left;
            continue;
        }
        nd->count = 0;
        if (sp + 2 > nn) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL, "collapse: malformed tree");
            goto out;
        }
        /* right pushed first so the left child is emitted right after its parent */
        stack[sp++] = (emit_item){od->right, ni, 1};
        stack[sp++] = (emit_item){od->left, ni, 0};
    }
    if (ntri != t->ntris) {
        rc = bvh_seterr(err, errlen, BVH_EINVAL, "collapse: leaves hold %u of %u triangles", ntri,
                        t->ntris);
        goto out;
    }
    free(t->nodes);
    free(t->tris);
    t->nodes = nodes;
    t->tris = tris;
    t->nnodes = nnew;
    t->cap = cap;
    t->root = 0;
    nodes = NULL;
    tris = NULL;
out:
    free(order);
    free(cnt);
    free(cost);
    free(mk);
    free(stack);
    free(gather);
    free(nodes);
    free(tris);
    return rc;
}
