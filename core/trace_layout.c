/* trace_layout.c - builds the compact traversal copy of a bvh_t (trace.h):
 * binary nodes holding their children's boxes (64 bytes; the smaller box
 * first, slot_swap), parent links for the stackless fallback, the triangle
 * vertices copied in leaf order (degenerate triangles left out), and, as the
 * caller asks (TRACE_LAYOUT_*), the 4-wide and 8-wide trees collapsed from the
 * binary one (trace_collapse.c), and the stack bounds of every walk. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "aabb.h"
#include "err.h"
#include "trace.h"
#include "trace_collapse.h"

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
    free(tb->n8);
    free(tb->p4);
    free(tb->p8);
    free(tb->tv);
    free(tb->tid);
    memset(tb, 0, sizeof *tb);
}

size_t trace_bvh_bytes(const trace_bvh *tb)
{
    return (size_t)tb->n2count * (sizeof(trace_node2) + sizeof(uint32_t)) +
           (size_t)tb->n4count * sizeof(trace_node4) + (size_t)tb->n8count * sizeof(trace_node8) +
           (size_t)tb->p4count * sizeof(trace_tri4) + (size_t)tb->p8count * sizeof(trace_tri8) +
           (size_t)tb->ntris * (TRACE_TRI_FLOATS * sizeof(float) + sizeof(uint32_t));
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
        float *r = tb->tv + TRACE_TRI_FLOATS * (size_t)tb->ntris;
        for (int k = 0; k < 3; k++) {
            r[4 * k] = p0[k];
            r[4 * k + 1] = p1[k];
            r[4 * k + 2] = p2[k];
            r[4 * k + 3] = 0.0f;
        }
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

/* Slot order of the binary nodes: the child with the smaller box (surface
 * area, as the tree stores it; the left child on a tie) goes to slot 0, which
 * the any-hit walk enters first and the closest-hit walk enters first on equal
 * entry distances (a ray starting inside both boxes). A smaller box holds less
 * empty space around its triangles, so a ray that meets it is more likely to
 * hit one early. Measured with the bench's rays (binned SAH, leaf 1): oa_thor
 * inside view, shadow rays 25.7 -> 21.5 nodes and 2.66 -> 2.17 triangles per
 * ray, primary 17.5 -> 16.4 nodes; armadillo unchanged (27.8 nodes, 3.81 ->
 * 3.71 triangles per shadow ray). Results do not depend on the order
 * (trace_common.h). swapped[i] records that inner node i holds the tree's
 * right child in slot 0; the wide builds undo it (wide_child), so the wide
 * trees keep the tree's own order: with the binary order the 8-wide any-hit
 * walk visited more nodes on oa_thor. */
static int slot_swap(const bvh_t *t, const bvh_node *n)
{
    if (n->left >= t->nnodes || n->right >= t->nnodes)
        return 0; /* reported when the child is reached */
    const bvh_node *l = &t->nodes[n->left], *r = &t->nodes[n->right];
    return aabb_area(r->lo, r->hi) < aabb_area(l->lo, l->hi);
}

static int build_binary(trace_bvh *tb, const bvh_t *t, const mesh_t *m, uint32_t ninner,
                        unsigned char *swapped, char *err, size_t errlen)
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
            /* slot 1 pushed first: slot 0 gets the next index */
            int sw = slot_swap(t, n);
            swapped[ref] = (unsigned char)sw;
            st[sp++] = (dfs_item){sw ? n->left : n->right, ref, 1, it.depth + 1};
            st[sp++] = (dfs_item){sw ? n->right : n->left, ref, 0, it.depth + 1};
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
    for (int k = 0; k < 3; k++) {
        tb->root_lo4[k] = tb->root_box[k];
        tb->root_hi4[k] = tb->root_box[3 + k];
    }
    tb->root_lo4[3] = -INFINITY;
    tb->root_hi4[3] = INFINITY;
out:
    free(seen);
    free(st);
    return rc;
}

/* The children of inner node i of the width-wide array (2: n2): their refs,
 * and whether each slot can be hit at all (an unused wide slot has an empty
 * box, lo = +inf > hi = -inf; a NaN bound counts as usable). */
static int node_slots(const trace_bvh *tb, int width, uint32_t i, uint32_t ref[8], int used[8])
{
    for (int k = 0; k < width; k++) {
        float lo, hi;
        if (width == 2)
            ref[k] = tb->n2[i].ref[k], lo = tb->n2[i].lo[0][k], hi = tb->n2[i].hi[0][k];
        else if (width == 4)
            ref[k] = tb->n4[i].ref[k], lo = tb->n4[i].lo[0][k], hi = tb->n4[i].hi[0][k];
        else
            ref[k] = tb->n8[i].ref[k], lo = tb->n8[i].lo[0][k], hi = tb->n8[i].hi[0][k];
        used[k] = !(lo > hi);
    }
    return width;
}

/* The stack bounds of trace.h for one node array (count inner nodes, root
 * inner node 0 unless root_ref is a leaf). The arrays are in depth-first
 * order, every child after its parent, so one forward pass carries the
 * entries accumulated along the root path to each node: acc[c] = acc[p] +
 * what the walk can push at p on its way to c. A child before its parent
 * (not produced by this layout) gives UINT32_MAX: the walks then fall back. */
static int stack_bounds(const trace_bvh *tb, int width, uint32_t count, uint32_t root_ref,
                        uint32_t *closest, uint32_t *any)
{
    *closest = *any = 0;
    if (!count || (root_ref & TRACE_LEAF))
        return BVH_OK;
    uint32_t *acc = calloc(2 * (size_t)count, sizeof *acc); /* closest, any per node */
    if (!acc)
        return BVH_ENOMEM;
    for (uint32_t i = 0; i < count; i++) {
        uint32_t ref[8];
        int used[8], nused = 0, ninner = 0, last_used = -1;
        node_slots(tb, width, i, ref, used);
        for (int k = 0; k < width; k++) {
            if (!used[k])
                continue;
            nused++, last_used = k;
            ninner += !(ref[k] & TRACE_LEAF);
        }
        /* closest: binary and 8-wide push all hit inner children but one,
         * 4-wide all hit children but one */
        uint32_t push = width == 4 ? (uint32_t)(nused > 0 ? nused - 1 : 0)
                                   : (uint32_t)(ninner > 0 ? ninner - 1 : 0);
        uint32_t here = acc[2 * i] + push;
        if (here > *closest)
            *closest = here;
        if (acc[2 * i + 1] > *any)
            *any = acc[2 * i + 1];
        for (int k = 0; k < width; k++) {
            if (!used[k] || (ref[k] & TRACE_LEAF))
                continue;
            if (ref[k] <= i || ref[k] >= count) {
                *closest = *any = UINT32_MAX;
                free(acc);
                return BVH_OK;
            }
            acc[2 * ref[k]] = here;
            /* any-hit: the node stays on the stack when a later slot remains */
            acc[2 * ref[k] + 1] = acc[2 * i + 1] + (k < last_used);
        }
    }
    free(acc);
    return BVH_OK;
}

static int all_stack_bounds(trace_bvh *tb, char *err, size_t errlen)
{
    uint32_t any2 = 0;
    int rc = stack_bounds(tb, 2, tb->n2count, tb->root_ref, &tb->stack2, &any2);
    if (!rc && tb->n4)
        rc = stack_bounds(tb, 4, tb->n4count, tb->root4_ref, &tb->stack4, &tb->stack4_any);
    if (!rc && tb->n8)
        rc = stack_bounds(tb, 8, tb->n8count, tb->root8_ref, &tb->stack8, &tb->stack8_any);
    return rc ? bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for the trace layout") : BVH_OK;
}

/* The wide trees layouts asks for (the binary one is built). With
 * TRACE_LAYOUT_FAST on an AVX2 CPU the 4-wide tree is added only when the
 * 8-wide walks' fixed stacks cannot hold this tree, so that trace_closest4 /
 * trace_occluded4 take the same walk as with every layout built. */
static int build_wides(trace_bvh *tb, unsigned layouts, const unsigned char *swapped,
                       const trace_wide_model *m4, const trace_wide_model *m8, char *err,
                       size_t errlen)
{
    int avx2 = trace_cpu_avx2(), fast = (layouts & TRACE_LAYOUT_FAST) != 0;
    int greedy = (layouts & TRACE_LAYOUT_GREEDY) != 0;
    int want8 = avx2 && (fast || (layouts & TRACE_LAYOUT_WIDE8));
    int want4 = (layouts & TRACE_LAYOUT_WIDE4) || (fast && !avx2);
    int rc = BVH_OK;
    if (want8)
        rc = trace_collapse_wide(tb, swapped, 8, greedy, m8, err, errlen);
    if (!rc && want8 && fast && !want4) {
        if (stack_bounds(tb, 8, tb->n8count, tb->root8_ref, &tb->stack8, &tb->stack8_any))
            rc = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for the trace layout");
        want4 = tb->stack8 > 7 * TRACE_STACK8 || tb->stack8_any > TRACE_STACK8_ANY;
    }
    if (!rc && want4)
        rc = trace_collapse_wide(tb, swapped, 4, greedy, m4, err, errlen);
    return rc;
}

static int model_ok(const trace_wide_model *w)
{
    return !w || (isfinite(w->node) && isfinite(w->pack) && isfinite(w->tri) && w->node >= 0 &&
                  w->pack >= 0 && w->tri >= 0 && w->max_packs >= 1 && w->max_packs <= 1024);
}

int trace_bvh_build_layout(trace_bvh *out, const bvh_t *t, const mesh_t *m, unsigned layouts,
                           char *err, size_t errlen)
{
    return trace_bvh_build_model(out, t, m, layouts, NULL, NULL, err, errlen);
}

int trace_bvh_build_model(trace_bvh *out, const bvh_t *t, const mesh_t *m, unsigned layouts,
                          const trace_wide_model *m4, const trace_wide_model *m8, char *err,
                          size_t errlen)
{
    memset(out, 0, sizeof *out);
    if (!model_ok(m4) || !model_ok(m8))
        return bvh_seterr(err, errlen, BVH_EINVAL, "trace: wide cost model out of range");
    if (layouts & ~(unsigned)TRACE_LAYOUT_ALL_FLAGS)
        return bvh_seterr(err, errlen, BVH_EINVAL, "trace: unknown layout flags 0x%x", layouts);
    if (!t || !m || !t->nnodes || t->root >= t->nnodes)
        return bvh_seterr(err, errlen, BVH_EINVAL, "trace: empty tree or root out of range");
    if (m->ntris >= TRACE_LEAF || t->nnodes >= TRACE_LEAF)
        return bvh_seterr(err, errlen, BVH_ELIMIT, "trace: tree or mesh too large for the layout");
    uint32_t ninner = t->nnodes / 2 + 1; /* a binary tree with L leaves has L - 1 inner nodes */
    out->n2 = alloc64(ninner, sizeof *out->n2);
    out->parent2 = malloc((size_t)ninner * sizeof *out->parent2);
    out->tv = alloc64(m->ntris, TRACE_TRI_FLOATS * sizeof(float));
    out->tid = malloc((size_t)(m->ntris ? m->ntris : 1) * sizeof(uint32_t));
    unsigned char *swapped = malloc(ninner); /* see slot_swap; freed before returning */
    if (!out->n2 || !out->parent2 || !out->tv || !out->tid || !swapped) {
        free(swapped);
        trace_bvh_free(out);
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for the trace layout");
    }
    int rc = build_binary(out, t, m, ninner, swapped, err, errlen);
    if (!rc)
        rc = build_wides(out, layouts, swapped, m4, m8, err, errlen);
    free(swapped);
    if (!rc)
        rc = all_stack_bounds(out, err, errlen);
    if (rc)
        trace_bvh_free(out);
    return rc;
}

int trace_bvh_build(trace_bvh *out, const bvh_t *t, const mesh_t *m, char *err, size_t errlen)
{
    return trace_bvh_build_layout(out, t, m, TRACE_LAYOUT_ALL, err, errlen);
}
