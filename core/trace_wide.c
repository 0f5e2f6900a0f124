/* trace_wide.c - the fast path: 4-wide traversal of the layout collapsed from
 * the binary tree (trace_collapse.c), four slab tests at once.
 *
 * SIMD through SSE2 intrinsics when the compiler targets SSE2 (every x86-64);
 * otherwise a portable scalar emulation of the same four-lane operations.
 * Four child boxes are tested at once with exactly the operations of
 * trace_slab (trace_box.h) in the same order - sub, mul, max(cand, acc),
 * min(cand, acc) with SSE's NaN semantics - and leaves hold packs of four
 * triangles tested at once with the operations of trace_tri_hit
 * (trace_tri.h). Results are therefore identical to trace_closest (see
 * trace_common.h). Closest hit visits the hit children nearest first (the
 * others pushed with their entry distance); any hit keeps (node, children
 * left) pairs, one per level, and visits children in slot order. */
#include <math.h>

#include "trace.h"
#include "trace_common.h"
#include "trace_pack4.h"

const char *trace_wide4_kind(void) { return V4_KIND; }

/* The per-ray broadcasts of the 4-wide slab test. */
typedef struct box4_consts {
    v4 ox, oy, oz, ix, iy, iz, jx, jy, jz, zero;
    trace_wide_off off;
} box4_consts;

static inline void box4_init(box4_consts *k, const trace_rs *s)
{
    k->ox = v4_set1(s->o[0]), k->oy = v4_set1(s->o[1]), k->oz = v4_set1(s->o[2]);
    k->ix = v4_set1(s->inv[0]), k->iy = v4_set1(s->inv[1]), k->iz = v4_set1(s->inv[2]);
    k->jx = v4_set1(s->invf[0]), k->jy = v4_set1(s->invf[1]), k->jz = v4_set1(s->invf[2]);
    k->zero = v4_set1(0.0f);
    k->off = trace_wide_offsets(s, 4);
}

/* The slab tests of the four children of n at culling distance tc: bit j of
 * the result is set when child j is hit; *t0 gets the entry distances. The
 * max / min of the candidates ignoring NaN are taken as a pairwise tree,
 * which gives exactly the value of trace_slab's chain with less latency. */
TRACE_INLINE int node4_hit(const trace_node4 *n, const box4_consts *k, v4 tc, v4 *t0)
{
    const float *base = &n->lo[0][0];
    v4 tnx = v4_mul(v4_sub(v4_load(base + k->off.nx), k->ox), k->ix);
    v4 tfx = v4_mul(v4_sub(v4_load(base + k->off.fx), k->ox), k->jx);
    v4 tny = v4_mul(v4_sub(v4_load(base + k->off.ny), k->oy), k->iy);
    v4 tfy = v4_mul(v4_sub(v4_load(base + k->off.fy), k->oy), k->jy);
    v4 tnz = v4_mul(v4_sub(v4_load(base + k->off.nz), k->oz), k->iz);
    v4 tfz = v4_mul(v4_sub(v4_load(base + k->off.fz), k->oz), k->jz);
    *t0 = v4_max(tnz, v4_max(v4_max(tnx, k->zero), v4_max(tny, k->zero)));
    v4 t1 = v4_min(tfz, v4_min(v4_min(tfx, tc), v4_min(tfy, tc)));
    return m4_bits(v4_le(*t0, t1));
}

typedef struct stack_ent {
    uint32_t ref, cnt;
    float tn;
} stack_ent;

/* Closest-hit traversal, nearest child first; needs tb->stack4 <=
 * 3 * TRACE_STACK4 (trace.h: at most three pushes per node on the path). */
TRACE_INLINE void trav4(const trace_bvh *tb, const trace_rs *s, trace_best *b, trace_counters *c)
{
    if (trace_root_miss(tb, s, b))
        return;
    tri_consts k;
    tri_consts_init(&k, s);
    if (tb->root4_ref & TRACE_LEAF) {
        leaf4(tb->p4, s, &k, tb->root4_ref & ~TRACE_LEAF, tb->root4_cnt, b, 0, c);
        return;
    }
    box4_consts bk;
    box4_init(&bk, s);
    stack_ent st[3 * TRACE_STACK4];
    unsigned sp = 0;
    uint32_t ref = tb->root4_ref, cnt = tb->root4_cnt;
    for (;;) {
        if (!(ref & TRACE_LEAF)) {
            const trace_node4 *n = &tb->n4[ref];
            if (c)
                c->nodes++;
            v4 t0;
            int mask = node4_hit(n, &bk, v4_set1(b->tcull), &t0);
            if (mask) {
                float tns[4];
                v4_store(tns, t0);
                if (!(mask & (mask - 1))) {
                    int j = trace_lowest((unsigned)mask);
                    ref = n->ref[j];
                    cnt = n->cnt[j];
                    continue;
                }
                /* Two or more: nearest next, the others pushed farthest first. */
                int ks[4], m = trace_order_hits((unsigned)mask, tns, ks, 4);
                for (int i = m - 1; i > 0; i--) {
                    st[sp].ref = n->ref[ks[i]];
                    st[sp].cnt = n->cnt[ks[i]];
                    st[sp].tn = tns[ks[i]];
                    sp++;
                }
                ref = n->ref[ks[0]];
                cnt = n->cnt[ks[0]];
                continue;
            }
        } else {
            leaf4(tb->p4, s, &k, ref & ~TRACE_LEAF, cnt, b, 0, c);
        }
        for (;;) {
            if (!sp)
                return;
            sp--;
            if (st[sp].tn <= b->tcull) {
                ref = st[sp].ref;
                cnt = st[sp].cnt;
                break;
            }
        }
    }
}

/* Any-hit traversal without ordering: the stack holds (node, children still
 * to visit) pairs, at most one per level; needs tb->stack4_any <=
 * TRACE_STACK4_ANY. */
TRACE_INLINE int trav4_any(const trace_bvh *tb, const trace_rs *s, trace_best *b,
                           trace_counters *c)
{
    if (trace_root_miss(tb, s, b))
        return 0;
    tri_consts k;
    tri_consts_init(&k, s);
    if (tb->root4_ref & TRACE_LEAF)
        return leaf4(tb->p4, s, &k, tb->root4_ref & ~TRACE_LEAF, tb->root4_cnt, b, 1, c);
    box4_consts bk;
    box4_init(&bk, s);
    const v4 tc = v4_set1(b->tcull);
    trace_any_ent st[TRACE_STACK4_ANY + 1];
    unsigned sp = 0;
    uint32_t ni = tb->root4_ref;
    for (;;) {
        if (c)
            c->nodes++;
        v4 t0;
        unsigned mask = (unsigned)node4_hit(&tb->n4[ni], &bk, tc, &t0), j;
        while (trace_any_next(st, &sp, &ni, &mask, &j)) {
            const trace_node4 *n = &tb->n4[ni];
            uint32_t ref = n->ref[j];
            if (!(ref & TRACE_LEAF)) {
                trace_any_down(st, &sp, &ni, mask, ref);
                goto next;
            }
            if (leaf4(tb->p4, s, &k, ref & ~TRACE_LEAF, n->cnt[j], b, 1, c))
                return 1;
        }
        return 0;
    next:;
    }
}

/* Entry points specialized at compile time on any_hit and on counting (so
 * neither is tested in the loops). */
#define WIDE4_ENTRY(name, any_hit, counted)                                                       \
    static int name(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)    \
    {                                                                                             \
        trace_rs s;                                                                               \
        if (counted)                                                                              \
            c->rays++;                                                                            \
        if (!tb->n2 || !trace_rs_init(&s, r))                                                     \
            return trace_miss(h);                                                                 \
        trace_best b;                                                                             \
        trace_best_init(&b, &s);                                                                  \
        if (any_hit)                                                                              \
            trav4_any(tb, &s, &b, counted ? c : NULL);                                            \
        else                                                                                      \
            trav4(tb, &s, &b, counted ? c : NULL);                                                \
        return trace_best_out(&b, &s, h);                                                         \
    }
WIDE4_ENTRY(closest4_plain, 0, 0)
WIDE4_ENTRY(closest4_counted, 0, 1)
WIDE4_ENTRY(occluded4_plain, 1, 0)
WIDE4_ENTRY(occluded4_counted, 1, 1)

int trace_closest_bvh4(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    if (!tb->n4 || tb->stack4 > 3 * TRACE_STACK4)
        return trace_closest(tb, r, h, c);
    return c ? closest4_counted(tb, r, h, c) : closest4_plain(tb, r, h, c);
}

int trace_occluded_bvh4(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    if (!tb->n4 || tb->stack4_any > TRACE_STACK4_ANY)
        return trace_occluded(tb, r, h, c);
    return c ? occluded4_counted(tb, r, h, c) : occluded4_plain(tb, r, h, c);
}
