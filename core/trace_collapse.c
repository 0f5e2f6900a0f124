/* trace_collapse.c - the wide trees of the traversal layout (trace.h),
 * collapsed from its binary tree (trace_layout.c builds that first).
 *
 * Default: the cost-optimal collapse (Ylitie, Karras, Laine 2017, "Efficient
 * Incoherent Ray Traversal on GPUs Through Compressed Wide BVHs", section 3,
 * with the CPU walks' cost model of trace.h, TRACE_WIDE*_COST_*). For every
 * binary inner node n, bottom up, and every slot budget s = 1..width:
 *   C(n, s) = the least cost of n's subtree as at most s entries of a wide node,
 *   C(n, 1) = min(leaf(n), NODE * SA(n) + D(n, width)),
 *   C(n, s) = min(C(n, s - 1), D(n, s)) for s > 1,
 *   D(n, s) = min over k of C(left, k) + C(right, s - k),
 * where leaf(n) is n's subtree as one wide leaf: its stored triangles are one
 * contiguous range (depth-first leaf order), in ceil(|n| / lanes) packs, at
 * most MAX_PACKS of them (a binary leaf is always a leaf, whatever its size).
 * A subtree without stored triangles (all degenerate) costs nothing and takes
 * no slot. The choices are kept per (n, s) and the wide nodes emitted from the
 * root down. The greedy collapse (TRACE_LAYOUT_GREEDY) is the layout before
 * it: each wide node opens its largest-area entry until it has `width`, every
 * subtree of at most TRACE_WIDE_LEAF / TRACE_WIDE8_LEAF triangles is a leaf.
 *
 * Every wide slot's box is the binary slot box of the subtree it holds, so
 * boxes contain their triangles and every walk returns the same hits
 * (trace_common.h). Wide nodes are laid out depth first, every node after its
 * parent (the stack bounds need that, trace_layout.c). */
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

static double box_area(const float *b)
{
    return aabb_area(b, b + 3);
}

/* Copies the stored triangles [first, first + cnt) into packs of `lanes`
 * (4 or 8) triangles; returns the first pack's index. Unused lanes get NaN
 * vertices (never hit) and id UINT32_MAX. With no pack array yet, only
 * counts the packs. */
static uint32_t make_packs(trace_bvh *tb, int lanes, uint32_t first, uint32_t cnt)
{
    uint32_t p0 = lanes == 8 ? tb->p8count : tb->p4count;
    if (lanes == 8 ? !tb->p8 : !tb->p4) {
        uint32_t np = cnt / (uint32_t)lanes + (cnt % (uint32_t)lanes != 0);
        *(lanes == 8 ? &tb->p8count : &tb->p4count) += np;
        return p0;
    }
    for (uint32_t i = 0; i < cnt; i += (uint32_t)lanes) {
        float *v0;
        uint32_t *id;
        if (lanes == 8) {
            trace_tri8 *p = &tb->p8[tb->p8count++];
            v0 = &p->v[0][0][0], id = p->id;
        } else {
            trace_tri4 *p = &tb->p4[tb->p4count++];
            v0 = &p->v[0][0][0], id = p->id;
        }
        for (uint32_t l = 0; l < (uint32_t)lanes; l++) {
            int used = i + l < cnt;
            const float *r = tb->tv + TRACE_TRI_FLOATS * (size_t)(first + i + l);
            for (int j = 0; j < 3; j++)
                for (int a = 0; a < 3; a++)
                    v0[(3 * j + a) * lanes + (int)l] = used ? r[4 * a + j] : NAN;
            id[l] = used ? tb->tid[first + i + l] : UINT32_MAX;
        }
    }
    return p0;
}

/* An entry while opening a binary subtree into a wide node. */
typedef struct wide_ent {
    float box[6];
    uint32_t ref, cnt;   /* binary reference */
    uint32_t first, num; /* its stored triangle range */
} wide_ent;

/* How one wide tree is made: its width, the largest subtree that becomes one
 * leaf, the triangles per pack. */
typedef struct wide_kind {
    int width;
    uint32_t max_leaf;
    int lanes;
} wide_kind;

static int wide_is_leaf(const wide_ent *e, const wide_kind *wk)
{
    return (e->ref & TRACE_LEAF) || e->num <= wk->max_leaf;
}

/* The work arrays of the wide builds. */
typedef struct wide_ctx {
    uint32_t *sub;                /* first, count per binary inner node */
    const unsigned char *swapped; /* per binary inner node, see slot_swap */
} wide_ctx;

/* Child k (in the tree's own order) of binary inner node bin as an entry;
 * wc->sub holds (first, count) of every inner node's triangles. */
static wide_ent wide_child(const trace_bvh *tb, const wide_ctx *wc, uint32_t bin, int k)
{
    const uint32_t *sub = wc->sub;
    const trace_node2 *b = &tb->n2[bin];
    k ^= wc->swapped[bin];
    wide_ent e;
    slot_get(b, k, e.box);
    e.ref = b->ref[k];
    e.cnt = b->cnt[k];
    int leaf = (b->ref[k] & TRACE_LEAF) != 0;
    e.first = leaf ? b->ref[k] & ~TRACE_LEAF : sub[2 * b->ref[k]];
    e.num = leaf ? b->cnt[k] : sub[2 * b->ref[k] + 1];
    return e;
}

static wide_ent wide_root(const trace_bvh *tb, const uint32_t *sub)
{
    wide_ent e;
    memcpy(e.box, tb->root_box, sizeof e.box);
    e.ref = tb->root_ref;
    e.cnt = tb->root_cnt;
    e.first = (e.ref & TRACE_LEAF) ? e.ref & ~TRACE_LEAF : sub[2 * e.ref];
    e.num = (e.ref & TRACE_LEAF) ? e.cnt : sub[2 * e.ref + 1];
    return e;
}

typedef struct wide_item {
    uint32_t bin;   /* binary inner node */
    uint32_t widx;  /* its wide index */
    uint32_t depth; /* wide depth, root = 1 */
} wide_item;

/* Writes slot k of wide node widx (width 4 or 8); box NULL: an empty slot. */
static void wide_set(trace_bvh *tb, int width, uint32_t widx, int k, const float *box,
                     uint32_t ref, uint32_t cnt)
{
    float *lo, *hi;
    uint32_t *r, *c;
    if (width == 8) {
        trace_node8 *w = &tb->n8[widx];
        lo = &w->lo[0][k], hi = &w->hi[0][k], r = &w->ref[k], c = &w->cnt[k];
    } else {
        trace_node4 *w = &tb->n4[widx];
        lo = &w->lo[0][k], hi = &w->hi[0][k], r = &w->ref[k], c = &w->cnt[k];
    }
    for (int a = 0; a < 3; a++) {
        lo[a * width] = box ? box[a] : INFINITY;
        hi[a * width] = box ? box[3 + a] : -INFINITY;
    }
    *r = ref;
    *c = cnt;
}

/* A wide leaf's reference; makes its packs (appended: the packs of one wide
 * node end up next to each other). */
static uint32_t leaf_ref(trace_bvh *tb, const wide_kind *wk, const wide_ent *e)
{
    return TRACE_LEAF | (e->num ? make_packs(tb, wk->lanes, e->first, e->num) : 0);
}

/* Merges leaf entries of one wide node that can share a pack: stored
 * triangle ranges adjacent, at most max_leaf triangles together, and one box
 * (up to rounding) containing the other, so the merged slot has the larger
 * box and a ray never tests more packs than before. Without this, trees over
 * piles of identical triangles (hard_duplicate_10k after insertion: chains
 * with a one-triangle leaf per node) get a one-triangle pack per slot, 2.55
 * triangles per 8-lane pack instead of 5. Returns how many merges were made;
 * ne shrinks accordingly (entry order otherwise kept). */
static int merge_leaves(wide_ent *e, int *ne, const wide_kind *wk)
{
    int merged = 0;
    for (int a = 0; a < *ne; a++) {
        if (!wide_is_leaf(&e[a], wk) || !e[a].num)
            continue;
        for (int b = 0; b < *ne; b++) {
            if (b == a || !wide_is_leaf(&e[b], wk) || !e[b].num ||
                e[a].num + e[b].num > wk->max_leaf)
                continue;
            if (e[a].first + e[a].num != e[b].first && e[b].first + e[b].num != e[a].first)
                continue;
            float u[6];
            memcpy(u, e[a].box, sizeof u);
            box_grow(u, e[b].box);
            double au = box_area(u), amax = box_area(e[a].box);
            if (box_area(e[b].box) > amax)
                amax = box_area(e[b].box);
            if (!(au <= amax * (1.0 + 1.0 / 1048576.0)))
                continue;
            memcpy(e[a].box, u, sizeof u);
            e[a].first = e[a].first < e[b].first ? e[a].first : e[b].first;
            e[a].num += e[b].num;
            e[a].ref = TRACE_LEAF; /* a leaf made here (wide_is_leaf) */
            e[a].cnt = e[a].num;
            for (int k = b; k + 1 < *ne; k++)
                e[k] = e[k + 1];
            --*ne;
            merged++;
            if (b < a)
                a--;
            b = -1; /* e[a] changed: look at every other entry again */
        }
    }
    return merged;
}

/* Counts the wide leaves (maximal subtrees that are leaves for wk) and
 * their packs (into tb's pack count; an upper bound for build_wide, whose
 * merged leaves need fewer). */
static int make_wide_packs(trace_bvh *tb, wide_ctx *wc, const wide_kind *wk, uint32_t *nleaves,
                           char *err, size_t errlen)
{
    size_t cap = 64, sp = 0;
    wide_ent *st = malloc(cap * sizeof *st);
    if (!st)
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory building the wide layout");
    *nleaves = 0;
    st[sp++] = wide_root(tb, wc->sub);
    while (sp) {
        wide_ent e = st[--sp];
        if (wide_is_leaf(&e, wk)) {
            ++*nleaves;
            if (e.num)
                make_packs(tb, wk->lanes, e.first, e.num); /* counts them */
            continue;
        }
        if (sp + 2 > cap) {
            cap *= 2;
            wide_ent *ns = realloc(st, cap * sizeof *ns);
            if (!ns) {
                free(st);
                return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory building the wide layout");
            }
            st = ns;
        }
        st[sp++] = wide_child(tb, wc, e.ref, 1);
        st[sp++] = wide_child(tb, wc, e.ref, 0);
    }
    free(st);
    return BVH_OK;
}

/* The terms of the wide cost model (trace_bvh_wide_cost) of a tree being
 * made: SA of the inner nodes, SA x packs and SA x triangles of the leaves. */
static void cost_terms(double *acc, const wide_ent *e, int leaf, int lanes)
{
    double a = box_area(e->box);
    if (!leaf) {
        acc[0] += a;
    } else if (e->num) {
        acc[1] += a * (double)(e->num / (uint32_t)lanes + (e->num % (uint32_t)lanes != 0));
        acc[2] += a * (double)e->num;
    }
}

/* Collapses the binary tree into a wk->width-wide one: each wide node opens
 * its binary subtree, replacing the entry of largest area that is not a wide
 * leaf by its two children until there are `width` entries. With acc, only
 * adds the tree's cost terms (cost_terms) to acc[0..2] and writes nothing. */
static int build_wide(trace_bvh *tb, const wide_ctx *wc, const wide_kind *wk, uint32_t *root_ref,
                      uint32_t *root_cnt, uint32_t *count, uint32_t *depth, double *acc,
                      char *err, size_t errlen)
{
    const int width = wk->width;
    wide_ent root = wide_root(tb, wc->sub);
    *depth = 1;
    *count = 0;
    if (acc)
        cost_terms(acc, &root, wide_is_leaf(&root, wk), wk->lanes);
    if (wide_is_leaf(&root, wk)) {
        *root_ref = acc ? 0 : leaf_ref(tb, wk, &root);
        *root_cnt = root.num;
        return BVH_OK;
    }
    size_t cap = 64, sp = 0;
    wide_item *st = malloc(cap * sizeof *st);
    if (!st)
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory building the wide layout");
    *root_ref = 0;
    *root_cnt = 0;
    *count = 1;
    st[sp++] = (wide_item){root.ref, 0, 1};
    while (sp) {
        wide_item it = st[--sp];
        if (it.depth > *depth)
            *depth = it.depth;
        wide_ent e[8];
        int ne = 2;
        e[0] = wide_child(tb, wc, it.bin, 0);
        e[1] = wide_child(tb, wc, it.bin, 1);
        do {
            while (ne < width) {
                int best = -1;
                double ba = -1.0;
                for (int k = 0; k < ne; k++)
                    if (!wide_is_leaf(&e[k], wk) && box_area(e[k].box) > ba) {
                        ba = box_area(e[k].box);
                        best = k;
                    }
                if (best < 0)
                    break;
                uint32_t bin = e[best].ref;
                e[best] = wide_child(tb, wc, bin, 0);
                e[ne++] = wide_child(tb, wc, bin, 1);
            }
        } while (merge_leaves(e, &ne, wk)); /* merged slots free room to open more */
        if (sp + (size_t)width > cap) {
            cap *= 2;
            wide_item *ns = realloc(st, cap * sizeof *ns);
            if (!ns) {
                free(st);
                return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory building the wide layout");
            }
            st = ns;
        }
        if (acc) {
            for (int k = 0; k < ne; k++)
                cost_terms(acc, &e[k], wide_is_leaf(&e[k], wk), wk->lanes);
            for (int k = ne; k-- > 0;)
                if (!wide_is_leaf(&e[k], wk))
                    st[sp++] = (wide_item){e[k].ref, (*count)++, it.depth + 1};
            continue;
        }
        for (int k = 0; k < width; k++)
            wide_set(tb, width, it.widx, k, NULL, TRACE_LEAF, 0);
        for (int k = 0; k < ne; k++)
            if (wide_is_leaf(&e[k], wk))
                wide_set(tb, width, it.widx, k, e[k].box, leaf_ref(tb, wk, &e[k]), e[k].num);
        for (int k = ne; k-- > 0;)
            if (!wide_is_leaf(&e[k], wk)) {
                uint32_t wi = (*count)++;
                st[sp++] = (wide_item){e[k].ref, wi, it.depth + 1};
                wide_set(tb, width, it.widx, k, e[k].box, wi, 0);
            }
    }
    free(st);
    return BVH_OK;
}

/* p (from alloc64) cut down to its first n elements of size bytes, still
 * 64-byte aligned. Shrinking with realloc usually keeps the block in place
 * (glibc does), so the large pack arrays are not held twice at the peak;
 * realloc does not promise alignment, so a moved block that lost it is
 * copied into a fresh aligned one. NULL only when that copy finds no memory
 * (p freed too); a failed realloc leaves p as it was (valid, untrimmed). */
static void *shrink64(void *p, size_t n, size_t size)
{
    size_t bytes = ((n ? n : 1) * size + 63) & ~(size_t)63;
    void *r = realloc(p, bytes);
    if (!r)
        return p;
    if (((uintptr_t)r & 63) == 0)
        return r;
    void *q = alloc64(n, size);
    if (q)
        memcpy(q, r, (n ? n : 1) * size);
    free(r);
    return q;
}

/* One greedy wide tree: packs, nodes (a wide tree has fewer inner nodes than
 * leaves), blocks trimmed to size. */
static int build_one_greedy(trace_bvh *tb, wide_ctx *wc, const wide_kind *wk, char *err,
                          size_t errlen)
{
    uint32_t nleaves = 0;
    int w8 = wk->width == 8;
    int rc = make_wide_packs(tb, wc, wk, &nleaves, err, errlen); /* counts the packs */
    if (rc)
        return rc;
    void *packs = alloc64(w8 ? tb->p8count : tb->p4count,
                          w8 ? sizeof(trace_tri8) : sizeof(trace_tri4));
    if (!packs)
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory building the wide layout");
    if (w8)
        tb->p8 = packs, tb->p8count = 0;
    else
        tb->p4 = packs, tb->p4count = 0;
    /* build_wide makes the packs (no more than counted) */
    void *nodes = alloc64(nleaves, w8 ? sizeof(trace_node8) : sizeof(trace_node4));
    if (!nodes)
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory building the wide layout");
    if (w8)
        tb->n8 = nodes;
    else
        tb->n4 = nodes;
    if (w8)
        rc = build_wide(tb, wc, wk, &tb->root8_ref, &tb->root8_cnt, &tb->n8count, &tb->depth8,
                        NULL, err, errlen);
    else
        rc = build_wide(tb, wc, wk, &tb->root4_ref, &tb->root4_cnt, &tb->n4count, &tb->depth4,
                        NULL, err, errlen);
    if (rc)
        return rc;
    int ok;
    if (w8)
        ok = (tb->n8 = shrink64(tb->n8, tb->n8count, sizeof *tb->n8)) != NULL &&
             (tb->p8 = shrink64(tb->p8, tb->p8count, sizeof *tb->p8)) != NULL;
    else
        ok = (tb->n4 = shrink64(tb->n4, tb->n4count, sizeof *tb->n4)) != NULL &&
             (tb->p4 = shrink64(tb->p4, tb->p4count, sizeof *tb->p4)) != NULL;
    return ok ? BVH_OK
              : bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory building the wide layout");
}

/* The first stored triangle and the triangle count of each binary inner
 * node's subtree (2 per node), which the wide builds read; NULL when out of
 * memory. Each subtree's triangles are contiguous (depth-first leaf order). */
static uint32_t *subtree_spans(const trace_bvh *tb)
{
    uint32_t n = tb->n2count;
    uint32_t *sub = malloc(2 * (size_t)(n ? n : 1) * sizeof *sub);
    if (!sub)
        return NULL;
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
    return sub;
}

/* ---- the cost-optimal collapse ---- */

/* The cost model of one wide tree (trace.h, TRACE_WIDE*_COST_*). */
typedef struct wide_model {
    int width, lanes;
    double node, pack, tri;
    uint32_t max_leaf; /* largest leaf made from an inner subtree */
} wide_model;

static int wide_model_of(int width, const trace_wide_model *tm, wide_model *wm)
{
    const trace_wide_model d4 = {TRACE_WIDE4_COST_NODE, TRACE_WIDE4_COST_PACK,
                                 TRACE_WIDE4_COST_TRI, TRACE_WIDE4_MAX_PACKS},
                           d8 = {TRACE_WIDE8_COST_NODE, TRACE_WIDE8_COST_PACK,
                                 TRACE_WIDE8_COST_TRI, TRACE_WIDE8_MAX_PACKS};
    if (width != 4 && width != 8)
        return 0;
    if (!tm)
        tm = width == 8 ? &d8 : &d4;
    *wm = (wide_model){width, width, tm->node, tm->pack, tm->tri,
                       (uint32_t)width * tm->max_packs};
    return 1;
}

/* A leaf of num triangles in a box of surface area `area`. */
static double leaf_cost(const wide_model *wm, double area, uint32_t num)
{
    if (!num)
        return 0.0;
    uint32_t packs = num / (uint32_t)wm->lanes + (num % (uint32_t)wm->lanes != 0);
    return area * (wm->pack * (double)packs + wm->tri * (double)num);
}

/* pick[] values besides a split (the left child's slots, 0..width). */
#define PICK_FEWER 0xFF /* C(n, s) = C(n, s - 1) */
#define PICK_LEAF 0xFE  /* C(n, 1): the subtree is one leaf */
#define PICK_OPEN 0xFD  /* C(n, 1): the subtree is one wide inner node */

/* The tables of the dynamic program, per binary inner node n:
 * cost[width * n + s - 1] = C(n, s), pick[(width + 1) * n + s] its choice,
 * pick[(width + 1) * n] the split of D(n, width) (n opened). */
typedef struct dp_tab {
    wide_model wm;
    double *cost;
    unsigned char *pick;
} dp_tab;

/* C(e, s) of an entry (a binary child). */
static double ent_cost(const dp_tab *d, const wide_ent *e, int s)
{
    if (s == 0)
        return e->num ? HUGE_VAL : 0.0;
    if (e->ref & TRACE_LEAF)
        return leaf_cost(&d->wm, box_area(e->box), e->num);
    return d->cost[(size_t)d->wm.width * e->ref + (size_t)(s - 1)];
}

/* The surface area of binary inner node i's own box (its slot in the parent,
 * the root box at the root): what a wide slot holding it gets. */
static double inner_area(const trace_bvh *tb, uint32_t i)
{
    uint32_t p = tb->parent2[i];
    float b[6];
    if (p == BVH_NONE)
        return box_area(tb->root_box);
    slot_get(&tb->n2[p], tb->n2[p].ref[0] == i ? 0 : 1, b);
    return box_area(b);
}

/* Fills the tables bottom up (children have larger indices than parents). */
static int dp_solve(const trace_bvh *tb, const wide_ctx *wc, dp_tab *d)
{
    const int w = d->wm.width;
    uint32_t n = tb->n2count ? tb->n2count : 1;
    d->cost = malloc((size_t)n * (size_t)w * sizeof *d->cost);
    d->pick = malloc((size_t)n * (size_t)(w + 1));
    if (!d->cost || !d->pick)
        return BVH_ENOMEM;
    for (uint32_t i = tb->n2count; i-- > 0;) {
        wide_ent l = wide_child(tb, wc, i, 0), r = wide_child(tb, wc, i, 1);
        double dist[9];
        unsigned char split[9];
        for (int s = 0; s <= w; s++) {
            double best = HUGE_VAL;
            int bk = 0;
            for (int k = 0; k <= s; k++) {
                double c = ent_cost(d, &l, k) + ent_cost(d, &r, s - k);
                if (c < best)
                    best = c, bk = k;
            }
            dist[s] = best;
            split[s] = (unsigned char)bk;
        }
        double *cost = d->cost + (size_t)w * i;
        unsigned char *pick = d->pick + (size_t)(w + 1) * i;
        uint32_t num = wc->sub[2 * i + 1];
        double area = inner_area(tb, i);
        double leaf = num <= d->wm.max_leaf ? leaf_cost(&d->wm, area, num) : HUGE_VAL;
        double open = d->wm.node * area + dist[w];
        pick[0] = split[w];
        cost[0] = leaf <= open ? leaf : open;
        pick[1] = leaf <= open ? PICK_LEAF : PICK_OPEN;
        for (int s = 2; s <= w; s++) {
            if (dist[s] < cost[s - 2]) {
                cost[s - 1] = dist[s];
                pick[s] = split[s];
            } else {
                cost[s - 1] = cost[s - 2];
                pick[s] = PICK_FEWER;
            }
        }
    }
    return BVH_OK;
}

/* Appends to out the entries of e's subtree in s slots as the tables chose
 * them: leaves (ref = TRACE_LEAF, or a binary leaf's) and inner nodes to
 * open. Recursion only where both children get slots (depth <= width). */
static void dp_frontier(const dp_tab *d, const trace_bvh *tb, const wide_ctx *wc, wide_ent e,
                        int s, wide_ent *out, int *no)
{
    const int w = d->wm.width;
    for (;;) {
        if (!e.num || s <= 0)
            return; /* nothing to trace there */
        if (e.ref & TRACE_LEAF) {
            out[(*no)++] = e;
            return;
        }
        const unsigned char *pick = d->pick + (size_t)(w + 1) * e.ref;
        while (s > 1 && pick[s] == PICK_FEWER)
            s--;
        if (s == 1) {
            if (pick[1] == PICK_LEAF) {
                e.ref = TRACE_LEAF;
                e.cnt = e.num;
            }
            out[(*no)++] = e;
            return;
        }
        int k = pick[s];
        wide_ent l = wide_child(tb, wc, e.ref, 0), r = wide_child(tb, wc, e.ref, 1);
        if (k > 0 && k < s)
            dp_frontier(d, tb, wc, l, k, out, no);
        else if (k == s) {
            e = l;
            continue;
        }
        e = r;
        s -= k;
    }
}

/* Emits the wide tree the tables chose: with write == 0 only counts the
 * nodes (*count) and the packs (tb's pack count), else fills the arrays
 * allocated for those counts. Nodes get their index when the walk reaches
 * them, the inner children of a node largest box first: depth first, the
 * child a ray most likely enters next to its parent. */
static int dp_emit(trace_bvh *tb, const wide_ctx *wc, const dp_tab *d, int write,
                   uint32_t *root_ref, uint32_t *root_cnt, uint32_t *count, uint32_t *depth)
{
    const int width = d->wm.width;
    const wide_kind wk = {width, d->wm.max_leaf, d->wm.lanes};
    wide_ent root = wide_root(tb, wc->sub);
    *depth = 1;
    *count = 0;
    if (!(root.ref & TRACE_LEAF) && d->pick[(size_t)(width + 1) * root.ref + 1] == PICK_LEAF)
        root.ref = TRACE_LEAF, root.cnt = root.num;
    if (root.ref & TRACE_LEAF) {
        *root_ref = leaf_ref(tb, &wk, &root);
        *root_cnt = root.num;
        return BVH_OK;
    }
    typedef struct emit_item {
        uint32_t bin, parent, depth;
        int slot;
    } emit_item;
    size_t cap = 64, sp = 0;
    emit_item *st = malloc(cap * sizeof *st);
    if (!st)
        return BVH_ENOMEM;
    *root_ref = 0;
    *root_cnt = 0;
    st[sp++] = (emit_item){root.ref, BVH_NONE, 1, 0};
    while (sp) {
        emit_item it = st[--sp];
        uint32_t wi = (*count)++;
        if (it.depth > *depth)
            *depth = it.depth;
        if (write && it.parent != BVH_NONE) {
            if (width == 8)
                tb->n8[it.parent].ref[it.slot] = wi;
            else
                tb->n4[it.parent].ref[it.slot] = wi;
        }
        wide_ent e[8];
        int ne = 0;
        int k0 = d->pick[(size_t)(width + 1) * it.bin];
        dp_frontier(d, tb, wc, wide_child(tb, wc, it.bin, 0), k0, e, &ne);
        dp_frontier(d, tb, wc, wide_child(tb, wc, it.bin, 1), width - k0, e, &ne);
        if (sp + (size_t)width > cap) {
            cap *= 2;
            emit_item *ns = realloc(st, cap * sizeof *ns);
            if (!ns) {
                free(st);
                return BVH_ENOMEM;
            }
            st = ns;
        }
        if (write)
            for (int k = 0; k < width; k++)
                wide_set(tb, width, wi, k, NULL, TRACE_LEAF, 0);
        int inner[8], ni = 0;
        for (int k = 0; k < ne; k++) {
            if (e[k].ref & TRACE_LEAF) {
                uint32_t ref = leaf_ref(tb, &wk, &e[k]); /* counts or makes the packs */
                if (write)
                    wide_set(tb, width, wi, k, e[k].box, ref, e[k].num);
                continue;
            }
            if (write)
                wide_set(tb, width, wi, k, e[k].box, 0, 0); /* ref set when reached */
            /* insertion by area, ascending: the largest is pushed last */
            int j = ni++;
            while (j > 0 && box_area(e[inner[j - 1]].box) > box_area(e[k].box)) {
                inner[j] = inner[j - 1];
                j--;
            }
            inner[j] = k;
        }
        for (int j = 0; j < ni; j++)
            st[sp++] = (emit_item){e[inner[j]].ref, wi, it.depth + 1, inner[j]};
    }
    free(st);
    return BVH_OK;
}

/* One cost-optimal wide tree: tables, a counting pass, the arrays, the
 * writing pass. */
static int build_one_dp(trace_bvh *tb, const wide_ctx *wc, int width,
                        const trace_wide_model *model, char *err, size_t errlen)
{
    dp_tab d = {0};
    wide_model_of(width, model, &d.wm);
    int w8 = width == 8, rc = dp_solve(tb, wc, &d);
    free(d.cost); /* the choices (pick) are all the emission needs */
    d.cost = NULL;
    uint32_t rref, rcnt, count, depth;
    if (!rc) {
        if (w8)
            tb->p8count = 0;
        else
            tb->p4count = 0;
        rc = dp_emit(tb, wc, &d, 0, &rref, &rcnt, &count, &depth);
    }
    if (!rc) {
        void *packs = alloc64(w8 ? tb->p8count : tb->p4count,
                              w8 ? sizeof(trace_tri8) : sizeof(trace_tri4));
        void *nodes = alloc64(count, w8 ? sizeof(trace_node8) : sizeof(trace_node4));
        if (w8)
            tb->p8 = packs, tb->n8 = nodes, tb->p8count = 0;
        else
            tb->p4 = packs, tb->n4 = nodes, tb->p4count = 0;
        rc = packs && nodes ? BVH_OK : BVH_ENOMEM;
    }
    if (!rc) {
        if (w8)
            rc = dp_emit(tb, wc, &d, 1, &tb->root8_ref, &tb->root8_cnt, &tb->n8count, &tb->depth8);
        else
            rc = dp_emit(tb, wc, &d, 1, &tb->root4_ref, &tb->root4_cnt, &tb->n4count, &tb->depth4);
    }
    free(d.cost);
    free(d.pick);
    return rc ? bvh_seterr(err, errlen, rc, "out of memory building the wide layout") : BVH_OK;
}

/* The cost (trace_bvh_wide_cost) the greedy collapse would give, without
 * making it; +inf when out of memory. */
static double greedy_dry_cost(trace_bvh *tb, const wide_ctx *wc, const wide_kind *wk)
{
    wide_model wm;
    wide_model_of(wk->width, NULL, &wm);
    double acc[3] = {0, 0, 0}, ra = box_area(tb->root_box);
    uint32_t ref, cnt, count, depth;
    if (build_wide(tb, wc, wk, &ref, &cnt, &count, &depth, acc, NULL, 0))
        return HUGE_VAL;
    double sum = wm.node * acc[0] + wm.pack * acc[1] + wm.tri * acc[2];
    return sum > 0.0 ? sum / ra : 0.0;
}

int trace_collapse_wide(trace_bvh *tb, const unsigned char *swapped, int width, int greedy,
                        const trace_wide_model *model, char *err, size_t errlen)
{
    if (width != 4 && width != 8)
        return bvh_seterr(err, errlen, BVH_EINVAL, "trace: no %d-wide layout", width);
    wide_ctx wc;
    wc.swapped = swapped;
    wc.sub = subtree_spans(tb);
    if (!wc.sub)
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory building the wide layout");
    const wide_kind k4 = {4, TRACE_WIDE_LEAF, 4}, k8 = {8, TRACE_WIDE8_LEAF, 8};
    const wide_kind *wk = width == 8 ? &k8 : &k4;
    int rc;
    if (greedy) {
        rc = build_one_greedy(tb, &wc, wk, err, errlen);
    } else {
        rc = build_one_dp(tb, &wc, width, model, err, errlen);
        /* The greedy tree as well, kept when the model says it is cheaper:
         * its leaf merging (merge_leaves) joins leaves of different binary
         * subtrees, which the dynamic program cannot (deep chains over
         * nearly nested boxes, e.g. piles of identical triangles). Built
         * only when a dry run of it costs less (rare), so it does not add to
         * the peak memory. Not with a caller's model: that is for measuring
         * the DP itself. */
        trace_bvh g = *tb;
        if (width == 8)
            g.n8 = NULL, g.p8 = NULL, g.n8count = g.p8count = 0;
        else
            g.n4 = NULL, g.p4 = NULL, g.n4count = g.p4count = 0;
        if (!rc && !model && greedy_dry_cost(tb, &wc, wk) < trace_bvh_wide_cost(tb, width) &&
            build_one_greedy(&g, &wc, wk, err, errlen) == BVH_OK &&
            trace_bvh_wide_cost(&g, width) < trace_bvh_wide_cost(tb, width)) {
            trace_bvh t = *tb;
            *tb = g;
            g = t; /* g now holds the DP tree, freed below */
        }
        if (width == 8)
            free(g.n8), free(g.p8);
        else
            free(g.n4), free(g.p4);
    }
    free(wc.sub);
    return rc;
}

double trace_bvh_wide_cost(const trace_bvh *tb, int width)
{
    wide_model wm;
    if (!wide_model_of(width, NULL, &wm) || (width == 8 ? !tb->n8 : !tb->n4))
        return NAN;
    uint32_t rref = width == 8 ? tb->root8_ref : tb->root4_ref;
    uint32_t rcnt = width == 8 ? tb->root8_cnt : tb->root4_cnt;
    uint32_t count = width == 8 ? tb->n8count : tb->n4count;
    double ra = box_area(tb->root_box), sum;
    if (rref & TRACE_LEAF) {
        sum = leaf_cost(&wm, ra, rcnt);
    } else {
        sum = wm.node * ra;
        for (uint32_t i = 0; i < count; i++)
            for (int k = 0; k < width; k++) {
                float b[6];
                uint32_t ref, cnt;
                for (int a = 0; a < 3; a++) {
                    b[a] = width == 8 ? tb->n8[i].lo[a][k] : tb->n4[i].lo[a][k];
                    b[3 + a] = width == 8 ? tb->n8[i].hi[a][k] : tb->n4[i].hi[a][k];
                }
                ref = width == 8 ? tb->n8[i].ref[k] : tb->n4[i].ref[k];
                cnt = width == 8 ? tb->n8[i].cnt[k] : tb->n4[i].cnt[k];
                if (b[0] > b[3])
                    continue; /* unused slot */
                sum += (ref & TRACE_LEAF) ? leaf_cost(&wm, box_area(b), cnt)
                                          : wm.node * box_area(b);
            }
    }
    return sum > 0.0 ? sum / ra : 0.0;
}
