/* trace_wide.c - the fast path: 4-wide traversal of the layout collapsed from
 * the binary tree (trace_layout.c), four slab tests at once.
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

/* The index of the lowest set bit of a non-zero 4-bit mask. */
static inline int lowest4(unsigned mask)
{
#if defined(__GNUC__)
    return __builtin_ctz(mask);
#else
    return mask & 1 ? 0 : mask & 2 ? 1 : mask & 4 ? 2 : 3;
#endif
}

typedef struct stack_ent {
    uint32_t ref, cnt;
    float tn;
} stack_ent;

/* Closest-hit traversal, nearest child first; needs depth4 <= TRACE_STACK4
 * (at most three pushes per wide level). */
TRACE_INLINE void trav4(const trace_bvh *tb, const trace_rs *s, trace_best *b, trace_counters *c)
{
    float tn;
    if (!trace_box_hit(tb->root_box, s, b->tcull, &tn))
        return;
    tri_consts k;
    tri_consts_init(&k, s);
    if (tb->root4_ref & TRACE_LEAF) {
        leaf4(tb->p4, s, &k, tb->root4_ref & ~TRACE_LEAF, tb->root4_cnt, b, 0, c);
        return;
    }
    const v4 ox = v4_set1(s->o[0]), oy = v4_set1(s->o[1]), oz = v4_set1(s->o[2]);
    const v4 ix = v4_set1(s->inv[0]), iy = v4_set1(s->inv[1]), iz = v4_set1(s->inv[2]);
    const v4 jx = v4_set1(s->invf[0]), jy = v4_set1(s->invf[1]), jz = v4_set1(s->invf[2]);
    const v4 zero = v4_set1(0.0f);
    /* float offsets of the near / far planes inside a node (lo at 0, hi at 12) */
    const unsigned nx = s->neg[0] ? 12 : 0, ny = (s->neg[1] ? 12 : 0) + 4,
                   nz = (s->neg[2] ? 12 : 0) + 8;
    const unsigned fx = s->neg[0] ? 0 : 12, fy = (s->neg[1] ? 0 : 12) + 4,
                   fz = (s->neg[2] ? 0 : 12) + 8;
    stack_ent st[3 * TRACE_STACK4];
    unsigned sp = 0;
    uint32_t ref = tb->root4_ref, cnt = tb->root4_cnt;
    for (;;) {
        if (!(ref & TRACE_LEAF)) {
            const trace_node4 *n = &tb->n4[ref];
            const float *base = &n->lo[0][0];
            if (c)
                c->nodes++;
            v4 tnx = v4_mul(v4_sub(v4_load(base + nx), ox), ix);
            v4 tfx = v4_mul(v4_sub(v4_load(base + fx), ox), jx);
            v4 tny = v4_mul(v4_sub(v4_load(base + ny), oy), iy);
            v4 tfy = v4_mul(v4_sub(v4_load(base + fy), oy), jy);
            v4 tnz = v4_mul(v4_sub(v4_load(base + nz), oz), iz);
            v4 tfz = v4_mul(v4_sub(v4_load(base + fz), oz), jz);
            /* max / min of the candidates ignoring NaN: a pairwise tree
             * gives exactly the value of trace_slab's chain, with less latency */
            v4 t0 = v4_max(tnz, v4_max(v4_max(tnx, zero), v4_max(tny, zero)));
            const v4 tc = v4_set1(b->tcull);
            v4 t1 = v4_min(tfz, v4_min(v4_min(tfx, tc), v4_min(tfy, tc)));
            int mask = m4_bits(v4_le(t0, t1));
            if (mask) {
                float tns[4];
                v4_store(tns, t0);
                if (!(mask & (mask - 1))) {
                    int j = lowest4((unsigned)mask);
                    ref = n->ref[j];
                    cnt = n->cnt[j];
                    continue;
                }
                /* Two or more: nearest next, the others pushed farthest first. */
                int ks[4], m = 0;
                for (int j = 0; j < 4; j++)
                    if (mask >> j & 1) {
                        int i = m++;
                        while (i > 0 && tns[ks[i - 1]] > tns[j]) {
                            ks[i] = ks[i - 1];
                            i--;
                        }
                        ks[i] = j;
                    }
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
 * to visit) pairs, at most one per level. */
TRACE_INLINE int trav4_any(const trace_bvh *tb, const trace_rs *s, trace_best *b,
                           trace_counters *c)
{
    float tn;
    if (!trace_box_hit(tb->root_box, s, b->tcull, &tn))
        return 0;
    tri_consts k;
    tri_consts_init(&k, s);
    if (tb->root4_ref & TRACE_LEAF)
        return leaf4(tb->p4, s, &k, tb->root4_ref & ~TRACE_LEAF, tb->root4_cnt, b, 1, c);
    const v4 ox = v4_set1(s->o[0]), oy = v4_set1(s->o[1]), oz = v4_set1(s->o[2]);
    const v4 ix = v4_set1(s->inv[0]), iy = v4_set1(s->inv[1]), iz = v4_set1(s->inv[2]);
    const v4 jx = v4_set1(s->invf[0]), jy = v4_set1(s->invf[1]), jz = v4_set1(s->invf[2]);
    const v4 zero = v4_set1(0.0f), tc = v4_set1(b->tcull);
    const unsigned nx = s->neg[0] ? 12 : 0, ny = (s->neg[1] ? 12 : 0) + 4,
                   nz = (s->neg[2] ? 12 : 0) + 8;
    const unsigned fx = s->neg[0] ? 0 : 12, fy = (s->neg[1] ? 0 : 12) + 4,
                   fz = (s->neg[2] ? 0 : 12) + 8;
    struct {
        uint32_t node, mask;
    } st[TRACE_STACK4 + 1];
    unsigned sp = 0;
    uint32_t ni = tb->root4_ref;
    for (;;) {
        const trace_node4 *n = &tb->n4[ni];
        const float *base = &n->lo[0][0];
        if (c)
            c->nodes++;
        v4 tnx = v4_mul(v4_sub(v4_load(base + nx), ox), ix);
        v4 tfx = v4_mul(v4_sub(v4_load(base + fx), ox), jx);
        v4 tny = v4_mul(v4_sub(v4_load(base + ny), oy), iy);
        v4 tfy = v4_mul(v4_sub(v4_load(base + fy), oy), jy);
        v4 tnz = v4_mul(v4_sub(v4_load(base + nz), oz), iz);
        v4 tfz = v4_mul(v4_sub(v4_load(base + fz), oz), jz);
        v4 t0 = v4_max(tnz, v4_max(v4_max(tnx, zero), v4_max(tny, zero)));
        v4 t1 = v4_min(tfz, v4_min(v4_min(tfx, tc), v4_min(tfy, tc)));
        unsigned mask = (unsigned)m4_bits(v4_le(t0, t1));
        for (;;) {
            if (!mask) {
                if (!sp)
                    return 0;
                sp--;
                ni = st[sp].node;
                mask = st[sp].mask;
                n = &tb->n4[ni];
            }
            int j = lowest4(mask);
            mask &= mask - 1;
            uint32_t ref = n->ref[j];
            if (!(ref & TRACE_LEAF)) {
                st[sp].node = ni;
                st[sp].mask = mask;
                sp += mask != 0;
                ni = ref;
                break;
            }
            if (leaf4(tb->p4, s, &k, ref & ~TRACE_LEAF, n->cnt[j], b, 1, c))
                return 1;
        }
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
    if (tb->depth4 > TRACE_STACK4)
        return trace_closest(tb, r, h, c);
    return c ? closest4_counted(tb, r, h, c) : closest4_plain(tb, r, h, c);
}

int trace_occluded_bvh4(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    if (tb->depth4 > TRACE_STACK4)
        return trace_occluded(tb, r, h, c);
    return c ? occluded4_counted(tb, r, h, c) : occluded4_plain(tb, r, h, c);
}
