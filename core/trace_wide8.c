/* trace_wide8.c - the 8-wide fast path (AVX2, chosen at run time) and the
 * fast path's dispatch (trace_closest4 / trace_occluded4).
 *
 * The 8-wide tree is collapsed from the binary one like the 4-wide tree
 * (trace_collapse.c), with leaves of one or more packs of eight triangles.
 * Its functions are compiled for AVX2 with
 * __attribute__((target("avx2"))) and only called when
 * __builtin_cpu_supports("avx2") says so (the layout is built only then);
 * the rest of the library keeps the SSE2 baseline, so the build runs on any
 * x86-64. With other CPUs and compilers the 8-wide entry points run the
 * 4-wide traversal.
 *
 * Eight child boxes are tested at once with exactly the operations of
 * trace_slab (trace_box.h) - sub, mul, max(cand, acc), min(cand, acc) with
 * SSE/AVX NaN semantics, the same pairwise tree as the 4-wide path - and a
 * pack with the operations of trace_tri_hit lane by lane, so results are
 * identical to every other tracer (see trace_common.h). No FMA: the target
 * is "avx2" only, and contraction is off (trace_tri.h).
 *
 * Traversal: closest hit tests a node's hit leaves at the node, then visits
 * the hit inner children nearest first (farther ones pushed with their entry
 * distance, skipped when a hit has moved the culling distance in front of
 * them); any hit keeps (node, children left) pairs, one per level, and
 * visits children in slot order (measured: ordering does not pay there). */
#include <math.h>

#include "trace.h"
#include "trace_common.h"

#if (defined(__x86_64__) || defined(__i386__)) && defined(__GNUC__) && defined(__SSE2__) && \
    !defined(TRACE_PORTABLE) && !defined(TRACE_NO_AVX2)
#define TRACE_HAVE_AVX2 1
#endif

#ifdef TRACE_HAVE_AVX2
#include <immintrin.h>

#define T8_FN __attribute__((target("avx2")))
#define T8_INLINE static inline __attribute__((always_inline, target("avx2")))

int trace_cpu_avx2(void)
{
    return __builtin_cpu_supports("avx2") ? 1 : 0;
}

/* Eight-lane vectors for the pack test (trace_packtest.h), named like the
 * four-lane ones of trace_pack4.h. */
T8_INLINE __m256 v8_load(const float *p) { return _mm256_load_ps(p); }
T8_INLINE __m256 v8_set1(float x) { return _mm256_set1_ps(x); }
T8_INLINE __m256 v8_add(__m256 a, __m256 b) { return _mm256_add_ps(a, b); }
T8_INLINE __m256 v8_sub(__m256 a, __m256 b) { return _mm256_sub_ps(a, b); }
T8_INLINE __m256 v8_mul(__m256 a, __m256 b) { return _mm256_mul_ps(a, b); }
T8_INLINE __m256 v8_div(__m256 a, __m256 b) { return _mm256_div_ps(a, b); }
T8_INLINE __m256 v8_max(__m256 cand, __m256 acc) { return _mm256_max_ps(cand, acc); }
T8_INLINE __m256 v8_min(__m256 cand, __m256 acc) { return _mm256_min_ps(cand, acc); }
T8_INLINE __m256 v8_le(__m256 a, __m256 b) { return _mm256_cmp_ps(a, b, _CMP_LE_OQ); }
T8_INLINE __m256 v8_ge(__m256 a, __m256 b) { return _mm256_cmp_ps(a, b, _CMP_GE_OQ); }
T8_INLINE __m256 v8_lt(__m256 a, __m256 b) { return _mm256_cmp_ps(a, b, _CMP_LT_OQ); }
T8_INLINE __m256 v8_gt(__m256 a, __m256 b) { return _mm256_cmp_ps(a, b, _CMP_GT_OQ); }
T8_INLINE __m256 v8_eq(__m256 a, __m256 b) { return _mm256_cmp_ps(a, b, _CMP_EQ_OQ); }
T8_INLINE __m256 v8_neq(__m256 a, __m256 b) { return _mm256_cmp_ps(a, b, _CMP_NEQ_UQ); }
T8_INLINE __m256 m8_or(__m256 a, __m256 b) { return _mm256_or_ps(a, b); }
T8_INLINE __m256 m8_and(__m256 a, __m256 b) { return _mm256_and_ps(a, b); }
T8_INLINE __m256 m8_andnot(__m256 a, __m256 b) { return _mm256_andnot_ps(a, b); } /* ~a & b */
T8_INLINE int m8_bits(__m256 a) { return _mm256_movemask_ps(a); }
T8_INLINE void v8_store(float *p, __m256 a) { _mm256_storeu_ps(p, a); }

/* The pack test on eight lanes: tri_consts8, tri_consts8_init, leaf8. */
#define PT_LANES 8
#define PT_PACK trace_tri8
#define PT_CONSTS tri_consts8
#define PT_INIT tri_consts8_init
#define PT_LEAF leaf8
#define PT_FN T8_INLINE
#define PT_V __m256
#define PT_M __m256
#define V(op) v8_##op
#define M(op) m8_##op
#include "trace_packtest.h"
#undef V
#undef M

/* The per-ray broadcasts of the 8-wide slab test. */
typedef struct box8_consts {
    __m256 ox, oy, oz, ix, iy, iz, jx, jy, jz, zero;
    trace_wide_off off;
} box8_consts;

T8_INLINE void box8_init(box8_consts *k, const trace_rs *s)
{
    k->ox = _mm256_set1_ps(s->o[0]), k->oy = _mm256_set1_ps(s->o[1]);
    k->oz = _mm256_set1_ps(s->o[2]);
    k->ix = _mm256_set1_ps(s->inv[0]), k->iy = _mm256_set1_ps(s->inv[1]);
    k->iz = _mm256_set1_ps(s->inv[2]);
    k->jx = _mm256_set1_ps(s->invf[0]), k->jy = _mm256_set1_ps(s->invf[1]);
    k->jz = _mm256_set1_ps(s->invf[2]);
    k->zero = _mm256_setzero_ps();
    k->off = trace_wide_offsets(s, 8);
}

/* The slab tests of the eight children of n at culling distance tc: bit j
 * set when child j is hit, *t0 the entry distances (the operations of
 * node4_hit, trace_wide.c). */
T8_INLINE unsigned node8_hit(const trace_node8 *n, const box8_consts *k, __m256 tc, __m256 *t0)
{
    const float *base = &n->lo[0][0];
    __m256 tnx = v8_mul(v8_sub(v8_load(base + k->off.nx), k->ox), k->ix);
    __m256 tfx = v8_mul(v8_sub(v8_load(base + k->off.fx), k->ox), k->jx);
    __m256 tny = v8_mul(v8_sub(v8_load(base + k->off.ny), k->oy), k->iy);
    __m256 tfy = v8_mul(v8_sub(v8_load(base + k->off.fy), k->oy), k->jy);
    __m256 tnz = v8_mul(v8_sub(v8_load(base + k->off.nz), k->oz), k->iz);
    __m256 tfz = v8_mul(v8_sub(v8_load(base + k->off.fz), k->oz), k->jz);
    *t0 = _mm256_max_ps(tnz,
                        _mm256_max_ps(_mm256_max_ps(tnx, k->zero), _mm256_max_ps(tny, k->zero)));
    __m256 t1 = _mm256_min_ps(tfz, _mm256_min_ps(_mm256_min_ps(tfx, tc), _mm256_min_ps(tfy, tc)));
    return (unsigned)m8_bits(v8_le(*t0, t1));
}

/* Closest-hit traversal; needs tb->stack8 <= 7 * TRACE_STACK8 (trace.h: at
 * most seven pushes per node on the path). The hit leaf children of a node are tested at the node;
 * its hit inner children that still pass at the culling distance are then
 * visited nearest first, the others pushed farthest first. */
T8_INLINE void trav8_closest(const trace_bvh *tb, const trace_rs *s, trace_best *b,
                             trace_counters *c)
{
    if (trace_root_miss(tb, s, b))
        return;
    tri_consts8 k;
    tri_consts8_init(&k, s);
    if (tb->root8_ref & TRACE_LEAF) {
        leaf8(tb->p8, s, &k, tb->root8_ref & ~TRACE_LEAF, tb->root8_cnt, b, 0, c);
        return;
    }
    box8_consts bk;
    box8_init(&bk, s);
    trace_near_ent st[7 * TRACE_STACK8 + 1];
    unsigned sp = 0;
    uint32_t ni = tb->root8_ref;
    for (;;) {
        const trace_node8 *n = &tb->n8[ni];
        if (c)
            c->nodes++;
        __m256 t0;
        unsigned mask = node8_hit(n, &bk, _mm256_set1_ps(b->tcull), &t0);
        unsigned leaves = (unsigned)_mm256_movemask_ps(
            _mm256_castsi256_ps(_mm256_load_si256((const __m256i *)(const void *)n->ref)));
        unsigned lm = mask & leaves, im = mask & ~leaves;
        if (lm) {
            do {
                int j = __builtin_ctz(lm);
                leaf8(tb->p8, s, &k, n->ref[j] & ~TRACE_LEAF, n->cnt[j], b, 0, c);
                lm &= lm - 1;
            } while (lm);
            im &= (unsigned)_mm256_movemask_ps(
                _mm256_cmp_ps(t0, _mm256_set1_ps(b->tcull), _CMP_LE_OQ));
        }
        if (im) {
            if (!(im & (im - 1))) {
                ni = n->ref[__builtin_ctz(im)];
                continue;
            }
            float tns[8];
            _mm256_storeu_ps(tns, t0);
            int j0 = __builtin_ctz(im);
            im &= im - 1;
            int j1 = __builtin_ctz(im);
            im &= im - 1;
            int nr = tns[j1] < tns[j0] ? j1 : j0, fr = j0 ^ j1 ^ nr;
            if (!im) { /* two: push the farther, go to the nearer */
                st[sp].ref = n->ref[fr];
                st[sp].tn = tns[fr];
                sp++;
                ni = n->ref[nr];
                continue;
            }
            /* three or more: nearest next, the others pushed farthest first */
            int ks[8], m = trace_order_hits(im | 1u << j0 | 1u << j1, tns, ks, 8);
            for (int i = m - 1; i > 0; i--) {
                st[sp].ref = n->ref[ks[i]];
                st[sp].tn = tns[ks[i]];
                sp++;
            }
            ni = n->ref[ks[0]];
            continue;
        }
        if (!trace_pop_near(st, &sp, b->tcull, &ni))
            return;
    }
}

/* Any-hit traversal without ordering: the stack holds (node, children still
 * to visit) pairs, at most one per level (needs tb->stack8_any <=
 * TRACE_STACK8_ANY). An inner root is tested as a node
 * without the root box test first (its children's boxes lie in the root
 * box: the same rays pass). */
T8_INLINE int trav8_any(const trace_bvh *tb, const trace_rs *s, trace_best *b, trace_counters *c)
{
    tri_consts8 k;
    tri_consts8_init(&k, s);
    if (tb->root8_ref & TRACE_LEAF) {
        if (trace_root_miss(tb, s, b))
            return 0;
        return leaf8(tb->p8, s, &k, tb->root8_ref & ~TRACE_LEAF, tb->root8_cnt, b, 1, c);
    }
    box8_consts bk;
    box8_init(&bk, s);
    const __m256 tc = _mm256_set1_ps(b->tcull);
    trace_any_ent st[TRACE_STACK8_ANY + 1];
    unsigned sp = 0;
    uint32_t ni = tb->root8_ref;
    for (;;) {
        if (c)
            c->nodes++;
        __m256 t0;
        unsigned mask = node8_hit(&tb->n8[ni], &bk, tc, &t0), j;
        while (trace_any_next(st, &sp, &ni, &mask, &j)) {
            const trace_node8 *n = &tb->n8[ni];
            uint32_t ref = n->ref[j];
            if (!(ref & TRACE_LEAF)) {
                trace_any_down(st, &sp, &ni, mask, ref);
                goto next;
            }
            if (leaf8(tb->p8, s, &k, ref & ~TRACE_LEAF, n->cnt[j], b, 1, c))
                return 1;
        }
        return 0;
    next:;
    }
}

/* Entry points specialized at compile time on any_hit and on counting. */
#define WIDE8_ENTRY(name, any_hit, counted)                                                       \
    static T8_FN int name(const trace_bvh *tb, const trace_ray *r, trace_hit *h,                  \
                          trace_counters *c)                                                      \
    {                                                                                             \
        trace_rs s;                                                                               \
        if (counted)                                                                              \
            c->rays++;                                                                            \
        if (!trace_rs_init(&s, r))                                                                \
            return trace_miss(h);                                                                 \
        trace_best b;                                                                             \
        trace_best_init(&b, &s);                                                                  \
        if (any_hit)                                                                              \
            trav8_any(tb, &s, &b, counted ? c : NULL);                                            \
        else                                                                                      \
            trav8_closest(tb, &s, &b, counted ? c : NULL);                                        \
        return trace_best_out(&b, &s, h);                                                         \
    }
WIDE8_ENTRY(closest8_plain, 0, 0)
WIDE8_ENTRY(closest8_counted, 0, 1)
WIDE8_ENTRY(occluded8_plain, 1, 0)
WIDE8_ENTRY(occluded8_counted, 1, 1)

static int use8(const trace_bvh *tb, int any_hit)
{
    if (!tb->n8)
        return 0;
    return any_hit ? tb->stack8_any <= TRACE_STACK8_ANY : tb->stack8 <= 7 * TRACE_STACK8;
}

int trace_closest_bvh8(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    if (!use8(tb, 0))
        return trace_closest_bvh4(tb, r, h, c);
    return c ? closest8_counted(tb, r, h, c) : closest8_plain(tb, r, h, c);
}

int trace_occluded_bvh8(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    if (!use8(tb, 1))
        return trace_occluded_bvh4(tb, r, h, c);
    return c ? occluded8_counted(tb, r, h, c) : occluded8_plain(tb, r, h, c);
}

#else /* no AVX2 path in this build */

int trace_cpu_avx2(void)
{
    return 0;
}

int trace_closest_bvh8(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    return trace_closest_bvh4(tb, r, h, c);
}

int trace_occluded_bvh8(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    return trace_occluded_bvh4(tb, r, h, c);
}

#endif

int trace_closest4(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    return tb->n8 ? trace_closest_bvh8(tb, r, h, c) : trace_closest_bvh4(tb, r, h, c);
}

int trace_occluded4(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    return tb->n8 ? trace_occluded_bvh8(tb, r, h, c) : trace_occluded_bvh4(tb, r, h, c);
}

const char *trace_wide_kind(void)
{
    return trace_cpu_avx2() ? "bvh8-avx2" : trace_wide4_kind();
}

const char *trace_walk_kind(const trace_bvh *tb, int wide, int any_hit)
{
#ifdef TRACE_HAVE_AVX2
    if (wide && use8(tb, any_hit))
        return "bvh8-avx2";
#endif
    if (wide && tb->n4 &&
        (any_hit ? tb->stack4_any <= TRACE_STACK4_ANY : tb->stack4 <= 3 * TRACE_STACK4))
        return trace_wide4_kind();
    return tb->stack2 <= TRACE_STACK ? "bvh2" : "bvh2-stackless";
}
