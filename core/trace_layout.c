/* trace_layout.c - builds the compact traversal copy of a bvh_t (trace.h):
 * binary nodes holding their children's boxes (64 bytes), parent links for
 * the stackless fallback, a 4-wide tree collapsed from the binary one (with
 * subtrees of up to TRACE_WIDE_LEAF triangles merged into leaves of SIMD
 * triangle packs), and the triangle vertices copied in leaf order
 * (degenerate triangles left out). */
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
    free(tb->p4);
    free(tb->tv);
    free(tb->tid);
    memset(tb, 0, sizeof *tb);
}

size_t trace_bvh_bytes(const trace_bvh *tb)
{
    return (size_t)tb->n2count * (sizeof(trace_node2) + sizeof(uint32_t)) +
           (size_t)tb->n4count * sizeof(trace_node4) + (size_t)tb->p4count * sizeof(trace_tri4) +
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

static void slot_get(const trace_node2 *n, int c, float *b)
{
    for (int a = 0; a < 3; a++) {
        b[a] = n->lo[a][c];
        b[3 + a] = n->hi[a][c];
    }
}

static void slot_set(trace_node2 *n, int c, const float *b)
{
    for (int a = 0; a < 3; a++) {
        n->lo[a][c] = b[a];
        n->hi[a][c] = b[3 + a];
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
            slot_set(p, (int)it.slot, box);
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
                float b[6], cb[6];
                slot_get(p, k, b);
                slot_get(c, 0, cb);
                box_grow(b, cb);
                slot_get(c, 1, cb);
                box_grow(b, cb);
                slot_set(p, k, b);
            }
    }
    if (!(tb->root_ref & TRACE_LEAF)) {
        float cb[6];
        slot_get(&tb->n2[tb->root_ref], 0, cb);
        box_grow(tb->root_box, cb);
        slot_get(&tb->n2[tb->root_ref], 1, cb);
        box_grow(tb->root_box, cb);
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

/* Copies the stored triangles [first, first + cnt) into packs of four;
 * returns the first pack's index. */
static uint32_t make_packs(trace_bvh *tb, uint32_t first, uint32_t cnt)
{
    uint32_t p0 = tb->p4count;
    for (uint32_t i = 0; i < cnt; i += 4) {
        trace_tri4 *p = &tb->p4[tb->p4count++];
        for (uint32_t l = 0; l < 4; l++) {
            int used = i + l < cnt;
            const float *v = tb->tv + 9 * (size_t)(first + i + l);
            for (int j = 0; j < 3; j++)
                for (int a = 0; a < 3; a++)
                    p->v[j][a][l] = used ? v[3 * j + a] : NAN;
            p->id[l] = used ? tb->tid[first + i + l] : UINT32_MAX;
        }
    }
    return p0;
}

typedef struct wide_item {
    uint32_t bin;   /* binary inner node */
    uint32_t widx;  /* its wide index */
    uint32_t depth; /* wide depth, root = 1 */
} wide_item;

/* An entry while opening a binary subtree into a wide node. */
typedef struct wide_ent {
    float box[6];
    uint32_t ref, cnt;   /* binary reference */
    uint32_t first, num; /* its stored triangle range */
} wide_ent;

static int wide_is_leaf(const wide_ent *e)
{
    return (e->ref & TRACE_LEAF) || e->num <= TRACE_WIDE_LEAF;
}

static int build_wide(trace_bvh *tb, char *err, size_t errlen)
{
    uint32_t n = tb->n2count;
    uint32_t *sub = malloc(2 * (size_t)(n ? n : 1) * sizeof *sub); /* first, count per inner node */
    size_t cap = 64, sp = 0;
    wide_item *st = malloc(cap * sizeof *st);
    if (!sub || !st) {
        free(sub);
        free(st);
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory building the 4-wide layout");
    }
    /* Each subtree's triangles are contiguous (depth-first leaf order). */
    for (uint32_t i = n; i-- > 0;) {
        const trace_node2 *p = &tb->n2[i];
        uint32_t f[2], c[2];
        for (int k = 0; k < 2; k++) {
            int leaf = (p->ref[k] & TRACE_LEAF) != 0;
            f[k] = leaf ? p->ref[k] & ~TRACE_LEAF : sub[2 * p->ref[k]];
            c[k] = leaf ? p->cnt[k] : sub[2 * p->ref[k] + 1];
        }
        sub[2 * i] = f[0];
        sub[2 * i + 1] = c[0] + c[1];
    }
    wide_ent root;
    memcpy(root.box, tb->root_box, sizeof root.box);
    root.ref = tb->root_ref;
    root.cnt = tb->root_cnt;
    root.first = (root.ref & TRACE_LEAF) ? root.ref & ~TRACE_LEAF : sub[2 * root.ref];
    root.num = (root.ref & TRACE_LEAF) ? root.cnt : sub[2 * root.ref + 1];
    tb->depth4 = 1;
    if (wide_is_leaf(&root)) {
        tb->root4_ref = TRACE_LEAF | make_packs(tb, root.first, root.num);
        tb->root4_cnt = root.num;
        free(sub);
        free(st);
        return BVH_OK;
    }
    tb->root4_ref = 0;
    tb->root4_cnt = 0;
    tb->n4count = 1;
    st[sp++] = (wide_item){root.ref, 0, 1};
    while (sp) {
        wide_item it = st[--sp];
        if (it.depth > tb->depth4)
            tb->depth4 = it.depth;
        /* Open the binary subtree: replace the largest entry that is not a
         * wide leaf by its two children until there are four entries. */
        wide_ent e[4];
        int ne = 0;
        uint32_t bin = it.bin;
        for (int k = 0; k < 2; k++, ne++) {
            const trace_node2 *b = &tb->n2[bin];
            slot_get(b, k, e[ne].box);
            e[ne].ref = b->ref[k];
            e[ne].cnt = b->cnt[k];
            int leaf = (b->ref[k] & TRACE_LEAF) != 0;
            e[ne].first = leaf ? b->ref[k] & ~TRACE_LEAF : sub[2 * b->ref[k]];
            e[ne].num = leaf ? b->cnt[k] : sub[2 * b->ref[k] + 1];
        }
        while (ne < 4) {
            int best = -1;
            double ba = -1.0;
            for (int k = 0; k < ne; k++)
                if (!wide_is_leaf(&e[k]) && box_area(e[k].box) > ba) {
                    ba = box_area(e[k].box);
                    best = k;
                }
            if (best < 0)
                break;
            const trace_node2 *c = &tb->n2[e[best].ref];
            wide_ent kids[2];
            for (int k = 0; k < 2; k++) {
                slot_get(c, k, kids[k].box);
                kids[k].ref = c->ref[k];
                kids[k].cnt = c->cnt[k];
                int leaf = (c->ref[k] & TRACE_LEAF) != 0;
                kids[k].first = leaf ? c->ref[k] & ~TRACE_LEAF : sub[2 * c->ref[k]];
                kids[k].num = leaf ? c->cnt[k] : sub[2 * c->ref[k] + 1];
            }
            e[best] = kids[0];
            e[ne++] = kids[1];
        }
        if (sp + 4 > cap) {
            cap *= 2;
            wide_item *ns = realloc(st, cap * sizeof *ns);
            if (!ns) {
                free(sub);
                free(st);
                return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory building the 4-wide layout");
            }
            st = ns;
        }
        trace_node4 *w = &tb->n4[it.widx];
        for (int k = 0; k < 4; k++) {
            for (int a = 0; a < 3; a++) {
                w->lo[a][k] = k < ne ? e[k].box[a] : INFINITY;
                w->hi[a][k] = k < ne ? e[k].box[3 + a] : -INFINITY;
            }
            w->ref[k] = TRACE_LEAF;
            w->cnt[k] = 0;
        }
        for (int k = 0; k < ne; k++)
            if (wide_is_leaf(&e[k])) {
                w->ref[k] = TRACE_LEAF | make_packs(tb, e[k].first, e[k].num);
                w->cnt[k] = e[k].num;
            }
        for (int k = ne; k-- > 0;)
            if (!wide_is_leaf(&e[k])) {
                uint32_t wi = tb->n4count++;
                st[sp++] = (wide_item){e[k].ref, wi, it.depth + 1};
                w = &tb->n4[it.widx];
                w->ref[k] = wi;
            }
    }
    free(sub);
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
    out->p4 = alloc64(m->ntris, sizeof *out->p4);
    out->tv = malloc((size_t)(m->ntris ? m->ntris : 1) * 9 * sizeof(float));
    out->tid = malloc((size_t)(m->ntris ? m->ntris : 1) * sizeof(uint32_t));
    if (!out->n2 || !out->parent2 || !out->n4 || !out->p4 || !out->tv || !out->tid) {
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
