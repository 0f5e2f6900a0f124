/* trace_layout.c - builds the compact traversal copy of a bvh_t (trace.h):
 * binary nodes holding their children's boxes (64 bytes), parent links for
 * the stackless fallback, a 4-wide tree collapsed from the binary one, and the
 * triangle vertices copied in leaf order (degenerate triangles left out). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "aabb.h"
#include "err.h"
#include "trace.h"

/* aligned_alloc needs a size that is a multiple of the alignment. */
static void *alloc64(size_t n, size_t size)
{
    size_t bytes = (n ? n : 1) * size;
    bytes = (bytes + 63) & ~(size_t)63;
    return aligned_alloc(64, bytes);
}

void trace_bvh_free(trace_bvh *tb)
{
    free(tb->n2);
    free(tb->parent2);
    free(tb->n4);
    free(tb->tv);
    free(tb->tid);
    memset(tb, 0, sizeof *tb);
}

size_t trace_bvh_bytes(const trace_bvh *tb)
{
    return (size_t)tb->n2count * (sizeof(trace_node2) + sizeof(uint32_t)) +
           (size_t)tb->n4count * sizeof(trace_node4) +
           (size_t)tb->ntris * (9 * sizeof(float) + sizeof(uint32_t));
}

static void box_set(float *b, const float lo[3], const float hi[3])
{
    for (int k = 0; k < 3; k++) {
        b[k] = lo[k];
        b[3 + k] = hi[k];
    }
}

static void box_grow(float *b, const float *a)
{
    for (int k = 0; k < 3; k++) {
        b[k] = a[k] < b[k] ? a[k] : b[k];
        b[3 + k] = a[3 + k] > b[3 + k] ? a[3 + k] : b[3 + k];
    }
}

static int box_nan(const float lo[3], const float hi[3])
{
    for (int k = 0; k < 3; k++)
        if (isnan(lo[k]) || isnan(hi[k]))
            return 1;
    return 0;
}

typedef struct dfs_item {
    uint32_t node;  /* bvh_t node */
    uint32_t pidx;  /* parent's binary index, BVH_NONE for the root */
    uint32_t slot;  /* child slot in the parent */
    uint32_t depth; /* root = 1 */
} dfs_item;

/* Copies one leaf's non-degenerate triangles; returns the slot contents. */
static void copy_leaf(trace_bvh *tb, const bvh_t *t, const mesh_t *m, const bvh_node *n, float *box,
                      uint32_t *ref, uint32_t *cnt)
{
    uint32_t first = tb->ntris;
    for (uint32_t j = 0; j < n->count; j++) {
        uint32_t tri = t->tris[n->left + j];
        const uint32_t *ix = m->idx + 3 * (size_t)tri;
        const float *p0 = m->pos + 3 * (size_t)ix[0], *p1 = m->pos + 3 * (size_t)ix[1],
                    *p2 = m->pos + 3 * (size_t)ix[2];
        if (mesh_tri_degenerate(m, tri)) {
            tb->degenerate++;
            continue;
        }
        float *v = tb->tv + 9 * (size_t)tb->ntris;
        memcpy(v, p0, 3 * sizeof(float));
        memcpy(v + 3, p1, 3 * sizeof(float));
        memcpy(v + 6, p2, 3 * sizeof(float));
        float tbx[6];
        for (int k = 0; k < 3; k++) {
            float lo = p0[k] < p1[k] ? p0[k] : p1[k], hi = p0[k] > p1[k] ? p0[k] : p1[k];
            tbx[k] = p2[k] < lo ? p2[k] : lo;
            tbx[3 + k] = p2[k] > hi ? p2[k] : hi;
        }
        box_grow(box, tbx);
        tb->tid[tb->ntris++] = tri;
    }
    *ref = TRACE_LEAF | first;
    *cnt = tb->ntris - first;
}

static int build_binary(trace_bvh *tb, const bvh_t *t, const mesh_t *m, uint32_t ninner, char *err,
                        size_t errlen)
{
    int rc = BVH_OK;
    unsigned char *seen = calloc(t->nnodes, 1);
    size_t cap = 64, sp = 0;
    dfs_item *st = malloc(cap * sizeof *st);
    if (!seen || !st) {
        rc = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory building the trace layout");
        goto out;
    }
    st[sp++] = (dfs_item){t->root, BVH_NONE, 0, 1};
    while (sp) {
        dfs_item it = st[--sp];
        if (it.node >= t->nnodes) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL, "tree names node %u of %u", it.node, t->nnodes);
            goto out;
        }
        if (seen[it.node]) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL, "node %u reached twice (cycle or shared child)",
                            it.node);
            goto out;
        }
        seen[it.node] = 1;
        const bvh_node *n = &t->nodes[it.node];
        if (box_nan(n->lo, n->hi)) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL, "node %u has NaN in its box", it.node);
            goto out;
        }
        if (it.depth > tb->depth2)
            tb->depth2 = it.depth;
        float box[6];
        uint32_t ref, cnt;
        box_set(box, n->lo, n->hi);
        if (bvh_is_leaf(n)) {
            if ((uint64_t)n->left + n->count > t->ntris) {
                rc = bvh_seterr(err, errlen, BVH_EINVAL, "leaf %u range %u+%u exceeds %u entries",
                                it.node, n->left, n->count, t->ntris);
                goto out;
            }
            for (uint32_t j = 0; j < n->count; j++)
                if (t->tris[n->left + j] >= m->ntris) {
                    rc = bvh_seterr(err, errlen, BVH_EINVAL,
                                    "leaf %u names triangle %u of a %u-triangle mesh", it.node,
                                    t->tris[n->left + j], m->ntris);
                    goto out;
                }
            if (tb->ntris + (uint64_t)n->count > m->ntris) {
                rc = bvh_seterr(err, errlen, BVH_EINVAL,
                                "tree references more triangles than the mesh has");
                goto out;
            }
            copy_leaf(tb, t, m, n, box, &ref, &cnt);
        } else {
            if (tb->n2count >= ninner) {
                rc = bvh_seterr(err, errlen, BVH_EINVAL, "tree has more inner nodes than a binary "
                                "tree of %u nodes can have", t->nnodes);
                goto out;
            }
            ref = tb->n2count++;
            cnt = 0;
            tb->parent2[ref] = it.pidx;
            if (sp + 2 > cap) {
                cap *= 2;
                dfs_item *ns = realloc(st, cap * sizeof *st);
                if (!ns) {
                    rc = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory building the trace layout");
                    goto out;
                }
                st = ns;
            }
            /* right pushed first: the left child gets the next index */
            st[sp++] = (dfs_item){n->right, ref, 1, it.depth + 1};
            st[sp++] = (dfs_item){n->left, ref, 0, it.depth + 1};
        }
        if (it.pidx == BVH_NONE) {
            memcpy(tb->root_box, box, sizeof box);
            tb->root_ref = ref;
            tb->root_cnt = cnt;
        } else {
            trace_node2 *p = &tb->n2[it.pidx];
            memcpy(p->box[it.slot], box, sizeof box);
            p->ref[it.slot] = ref;
            p->cnt[it.slot] = cnt;
        }
    }
    /* Children have larger indices than parents: grow bottom-up so every box
     * contains its children's boxes. */
    for (uint32_t i = tb->n2count; i-- > 0;) {
        trace_node2 *p = &tb->n2[i];
        for (int k = 0; k < 2; k++)
            if (!(p->ref[k] & TRACE_LEAF)) {
                const trace_node2 *c = &tb->n2[p->ref[k]];
                box_grow(p->box[k], c->box[0]);
                box_grow(p->box[k], c->box[1]);
            }
    }
    if (!(tb->root_ref & TRACE_LEAF)) {
        box_grow(tb->root_box, tb->n2[tb->root_ref].box[0]);
        box_grow(tb->root_box, tb->n2[tb->root_ref].box[1]);
    }
out:
    free(seen);
    free(st);
    return rc;
}

static double box_area(const float *b)
{
    return aabb_area(b, b + 3);
}

typedef struct wide_item {
    uint32_t bin;   /* binary inner node */
    uint32_t widx;  /* its wide index */
    uint32_t depth; /* wide depth, root = 1 */
} wide_item;

static int build_wide(trace_bvh *tb, char *err, size_t errlen)
{
    if (tb->root_ref & TRACE_LEAF) {
        tb->root4_ref = tb->root_ref;
        tb->root4_cnt = tb->root_cnt;
        tb->depth4 = 1;
        return BVH_OK;
    }
    size_t cap = 64, sp = 0;
    wide_item *st = malloc(cap * sizeof *st);
    if (!st)
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory building the 4-wide layout");
    tb->root4_ref = 0;
    tb->root4_cnt = 0;
    tb->n4count = 1;
    st[sp++] = (wide_item){tb->root_ref, 0, 1};
    while (sp) {
        wide_item it = st[--sp];
        if (it.depth > tb->depth4)
            tb->depth4 = it.depth;
        /* Open the binary subtree: replace the largest inner entry by its
         * two children until there are four entries or only leaves. */
        const float *box[4];
        uint32_t ref[4], cnt[4];
        int n = 0;
        const trace_node2 *b = &tb->n2[it.bin];
        for (int k = 0; k < 2; k++, n++) {
            box[n] = b->box[k];
            ref[n] = b->ref[k];
            cnt[n] = b->cnt[k];
        }
        while (n < 4) {
            int best = -1;
            double ba = -1.0;
            for (int k = 0; k < n; k++)
                if (!(ref[k] & TRACE_LEAF) && box_area(box[k]) > ba) {
                    ba = box_area(box[k]);
                    best = k;
                }
            if (best < 0)
                break;
            const trace_node2 *c = &tb->n2[ref[best]];
            box[best] = c->box[0];
            ref[best] = c->ref[0];
            cnt[best] = c->cnt[0];
            box[n] = c->box[1];
            ref[n] = c->ref[1];
            cnt[n] = c->cnt[1];
            n++;
        }
        trace_node4 *w = &tb->n4[it.widx];
        for (int k = 0; k < 4; k++) {
            for (int a = 0; a < 3; a++) {
                w->lo[a][k] = k < n ? box[k][a] : INFINITY;
                w->hi[a][k] = k < n ? box[k][3 + a] : -INFINITY;
            }
            w->ref[k] = k < n ? ref[k] : TRACE_LEAF;
            w->cnt[k] = k < n ? cnt[k] : 0;
        }
        if (sp + 4 > cap) {
            cap *= 2;
            wide_item *ns = realloc(st, cap * sizeof *ns);
            if (!ns) {
                free(st);
                return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory building the 4-wide layout");
            }
            st = ns;
        }
        for (int k = n; k-- > 0;)
            if (!(ref[k] & TRACE_LEAF)) {
                uint32_t wi = tb->n4count++;
                st[sp++] = (wide_item){ref[k], wi, it.depth + 1};
                w->ref[k] = wi;
            }
    }
    free(st);
    return BVH_OK;
}

int trace_bvh_build(trace_bvh *out, const bvh_t *t, const mesh_t *m, char *err, size_t errlen)
{
    memset(out, 0, sizeof *out);
    if (!t || !m || !t->nnodes || t->root >= t->nnodes)
        return bvh_seterr(err, errlen, BVH_EINVAL, "trace: empty tree or root out of range");
    if (m->ntris >= TRACE_LEAF || t->nnodes >= TRACE_LEAF)
        return bvh_seterr(err, errlen, BVH_ELIMIT, "trace: tree or mesh too large for the layout");
    uint32_t ninner = t->nnodes / 2 + 1; /* a binary tree with L leaves has L - 1 inner nodes */
    out->n2 = alloc64(ninner, sizeof *out->n2);
    out->parent2 = malloc((size_t)ninner * sizeof *out->parent2);
    out->n4 = alloc64(ninner, sizeof *out->n4);
    out->tv = malloc((size_t)(m->ntris ? m->ntris : 1) * 9 * sizeof(float));
    out->tid = malloc((size_t)(m->ntris ? m->ntris : 1) * sizeof(uint32_t));
    if (!out->n2 || !out->parent2 || !out->n4 || !out->tv || !out->tid) {
        trace_bvh_free(out);
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for the trace layout");
    }
    int rc = build_binary(out, t, m, ninner, err, errlen);
    if (!rc)
        rc = build_wide(out, err, errlen);
    if (rc)
        trace_bvh_free(out);
    return rc;
}
