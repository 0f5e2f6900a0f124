/* trace.c - the robust binary traversal (closest hit and any hit), its
 * stackless fallback for deep trees, and casting rays given in the input's
 * frame. See trace.h for the guarantees and trace_common.h for why every
 * traversal returns the same hit. */
#include <math.h>
#include <stdlib.h>

#include "err.h"
#include "trace.h"
#include "trace_common.h"

typedef struct stack_ent {
    uint32_t ref, cnt;
    float tn;
} stack_ent;

/* Ordered traversal with a fixed stack; needs depth2 - 1 <= TRACE_STACK
 * (the stack holds at most one entry per level above the current node). */
TRACE_INLINE int trav_stack(const trace_bvh *tb, const trace_rs *s, trace_best *b, int any_hit,
                            trace_counters *c)
{
    float tn;
    if (!trace_box_hit(tb->root_box, s, b->tcull, &tn))
        return 0;
    stack_ent st[TRACE_STACK];
    unsigned sp = 0;
    uint32_t ref = tb->root_ref, cnt = tb->root_cnt;
    for (;;) {
        if (!(ref & TRACE_LEAF)) {
            const trace_node2 *n = &tb->n2[ref];
            if (c)
                c->nodes++;
            float t0, t1;
            int h0 = trace_box_hit(n->box[0], s, b->tcull, &t0);
            int h1 = trace_box_hit(n->box[1], s, b->tcull, &t1);
            if (h0 && h1) {
                int f = t1 < t0;
                st[sp].ref = n->ref[1 - f];
                st[sp].cnt = n->cnt[1 - f];
                st[sp].tn = f ? t0 : t1;
                sp++;
                ref = n->ref[f];
                cnt = n->cnt[f];
                tn = f ? t1 : t0;
                continue;
            }
            if (h0 || h1) {
                int k = h1;
                ref = n->ref[k];
                cnt = n->cnt[k];
                tn = k ? t1 : t0;
                continue;
            }
        } else if (trace_leaf(tb, s, ref & ~TRACE_LEAF, cnt, tn, b, any_hit, c)) {
            return 1;
        }
        for (;;) {
            if (!sp)
                return b->tri != UINT32_MAX;
            sp--;
            if (st[sp].tn <= b->tcull) {
                ref = st[sp].ref;
                cnt = st[sp].cnt;
                tn = st[sp].tn;
                break;
            }
        }
    }
}

/* Which child of n this ray visits first: the one whose box centre comes
 * first along d (recomputed identically on the way down and up). */
static inline int first_child(const trace_node2 *n, const trace_rs *s)
{
    float dot = 0.0f;
    for (int k = 0; k < 3; k++)
        dot += ((n->box[1][k] + n->box[1][3 + k]) - (n->box[0][k] + n->box[0][3 + k])) * s->d[k];
    return dot < 0.0f;
}

/* Stackless traversal (in the spirit of Hapala et al. 2011): the state is a
 * node and how many of its children were tried; going up uses parent2. */
TRACE_INLINE int trav_stackless(const trace_bvh *tb, const trace_rs *s, trace_best *b, int any_hit,
                                trace_counters *c)
{
    float tn;
    if (!trace_box_hit(tb->root_box, s, b->tcull, &tn))
        return 0;
    if (tb->root_ref & TRACE_LEAF)
        return trace_leaf(tb, s, tb->root_ref & ~TRACE_LEAF, tb->root_cnt, tn, b, any_hit, c) ||
               b->tri != UINT32_MAX;
    uint32_t node = tb->root_ref;
    int phase = 0; /* 0: entering, 1: first child done, 2: both done */
    for (;;) {
        const trace_node2 *n = &tb->n2[node];
        if (phase < 2) {
            if (phase == 0 && c)
                c->nodes++;
            int f = first_child(n, s);
            int k = phase == 0 ? f : 1 - f;
            phase++;
            if (trace_box_hit(n->box[k], s, b->tcull, &tn)) {
                if (n->ref[k] & TRACE_LEAF) {
                    if (trace_leaf(tb, s, n->ref[k] & ~TRACE_LEAF, n->cnt[k], tn, b, any_hit, c))
                        return 1;
                } else {
                    node = n->ref[k];
                    phase = 0;
                }
            }
            continue;
        }
        if (node == tb->root_ref)
            return b->tri != UINT32_MAX;
        uint32_t p = tb->parent2[node];
        const trace_node2 *pn = &tb->n2[p];
        int slot = pn->ref[0] == node ? 0 : 1;
        phase = slot == first_child(pn, s) ? 1 : 2;
        node = p;
    }
}

static int use_stackless(const trace_bvh *tb)
{
    return tb->depth2 > TRACE_STACK;
}

int trace_closest(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    trace_rs s;
    if (c)
        c->rays++;
    if (!tb->n2 || !trace_rs_init(&s, r))
        return trace_miss(h);
    trace_best b;
    trace_best_init(&b, &s);
    if (use_stackless(tb)) {
        if (c)
            trav_stackless(tb, &s, &b, 0, c);
        else
            trav_stackless(tb, &s, &b, 0, NULL);
    } else if (c) {
        trav_stack(tb, &s, &b, 0, c);
    } else {
        trav_stack(tb, &s, &b, 0, NULL);
    }
    return trace_best_out(&b, &s, h);
}

int trace_occluded(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    trace_rs s;
    if (c)
        c->rays++;
    if (!tb->n2 || !trace_rs_init(&s, r))
        return trace_miss(h);
    trace_best b;
    trace_best_init(&b, &s);
    if (use_stackless(tb)) {
        if (c)
            trav_stackless(tb, &s, &b, 1, c);
        else
            trav_stackless(tb, &s, &b, 1, NULL);
    } else if (c) {
        trav_stack(tb, &s, &b, 1, c);
    } else {
        trav_stack(tb, &s, &b, 1, NULL);
    }
    return trace_best_out(&b, &s, h);
}

int trace_closest_stackless(const trace_bvh *tb, const trace_ray *r, trace_hit *h,
                            trace_counters *c)
{
    trace_rs s;
    if (c)
        c->rays++;
    if (!tb->n2 || !trace_rs_init(&s, r))
        return trace_miss(h);
    trace_best b;
    trace_best_init(&b, &s);
    trav_stackless(tb, &s, &b, 0, c);
    return trace_best_out(&b, &s, h);
}

int trace_occluded_stackless(const trace_bvh *tb, const trace_ray *r, trace_hit *h,
                             trace_counters *c)
{
    trace_rs s;
    if (c)
        c->rays++;
    if (!tb->n2 || !trace_rs_init(&s, r))
        return trace_miss(h);
    trace_best b;
    trace_best_init(&b, &s);
    trav_stackless(tb, &s, &b, 1, c);
    return trace_best_out(&b, &s, h);
}

int trace_world_rays(const trace_bvh *tb, const mesh_t *m, const float *rays7, size_t n,
                     int any_hit, int32_t *out_tri, float *out_t, char *err, size_t errlen)
{
    if (!tb || !m || (n && (!rays7 || !out_tri || !out_t)))
        return bvh_seterr(err, errlen, BVH_EINVAL, "trace_world_rays: missing argument");
    for (size_t i = 0; i < n; i++) {
        const float *q = rays7 + 7 * i;
        trace_ray r;
        for (int k = 0; k < 3; k++) {
            r.o[k] = (float)((double)q[k] - m->offset[k]);
            r.d[k] = q[3 + k];
        }
        r.tmax = q[6];
        trace_hit h;
        int hit = any_hit ? trace_occluded4(tb, &r, &h, NULL) : trace_closest4(tb, &r, &h, NULL);
        out_tri[i] = hit ? (any_hit ? 0 : (int32_t)h.tri) : -1;
        out_t[i] = hit ? h.t : INFINITY;
    }
    return BVH_OK;
}
