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
 * them; three or more ordered by a sorting network, sort8_keys); any hit
 * keeps (node, children left) pairs, one per level, and visits children in
 * slot order (measured: ordering does not pay there). */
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

/* The per-ray broadcasts of the 8-wide walks, shared by the slab tests and
 * the pack test. The walks are compiled once per dominant axis kz (a
 * constant in each copy: trav8_closest and trav8_any are inlined with kz =
 * 0, 1, 2), so that every offset into a node or a pack is a constant and the
 * axes' broadcasts serve both tests: axes x' = kz + 1, y' = kz + 2 (mod 3),
 * z' = kz. The pack test's kx, ky are x', y' whatever the sign of d[kz]
 * (trace_rs swaps them when d[kz] < 0): swapping them negates the three
 * edge functions, det and T exactly (IEEE negation is exact), so the
 * accepted lanes and t, u, v are bit for bit those of trace_tri_hit. The
 * slab test's extremes over the axes are NaN-ignoring and start from 0 and
 * tcull (trace_box.h), so their values (hit masks, entry distances) do not
 * depend on the order of the axes. */
typedef struct ray8 {
    __m256 ox, oy, oz;       /* o[x'], o[y'], o[z'] */
    __m256 nix, niy, niz;    /* -inv[x'], -inv[y'], -inv[z'] */
    __m256 njx, njy, njz;    /* -invf[x'], -invf[y'], -invf[z'] */
    __m256 sx, sy, nsz;      /* shear: d[x'] / d[z'], d[y'] / d[z'] as trace_rs has them; -inv[z'] */
    unsigned fx, fy, fz;     /* float offsets of x', y', z' in a pack's vertex (constants) */
} ray8;

#define AX1(kz) ((kz) == 2 ? 0u : (kz) + 1u)
#define AX2(kz) ((kz) == 0 ? 2u : (kz) - 1u)

T8_INLINE void ray8_init(ray8 *k, const trace_rs *s, const unsigned kz)
{
    const unsigned a1 = AX1(kz), a2 = AX2(kz);
    k->ox = _mm256_set1_ps(s->o[a1]), k->oy = _mm256_set1_ps(s->o[a2]);
    k->oz = _mm256_set1_ps(s->o[kz]);
    k->nix = _mm256_set1_ps(-s->inv[a1]), k->niy = _mm256_set1_ps(-s->inv[a2]);
    k->niz = _mm256_set1_ps(-s->inv[kz]);
    k->njx = _mm256_set1_ps(-s->invf[a1]), k->njy = _mm256_set1_ps(-s->invf[a2]);
    k->njz = _mm256_set1_ps(-s->invf[kz]);
    /* trace_rs_shear's products: sx, sy for kx, ky, or swapped */
    k->sx = _mm256_set1_ps(s->kx == a1 ? s->sx : s->sy);
    k->sy = _mm256_set1_ps(s->kx == a1 ? s->sy : s->sx);
    k->nsz = k->niz;
    k->fx = 8 * a1, k->fy = 8 * a2, k->fz = 8 * kz;
}

/* One axis of a slab test on eight lanes: trace_slab's distances
 * (plane - o) * inv computed as (o - plane) * -inv, which is the same value
 * (IEEE negation is exact; a zero may change sign, which neither the
 * extremes nor the hit tests see), so that a node's plane can be the memory
 * operand of the subtraction. The near plane is hi where d < 0, i.e. where
 * -inv's sign bit is clear (inv is never NaN or -0). */
T8_INLINE __m256 slab8_axis(__m256 lo, __m256 hi, __m256 o, __m256 ninv, __m256 ninvf,
                            __m256 *tf)
{
    const __m256 dlo = v8_sub(o, lo), dhi = v8_sub(o, hi);
    *tf = v8_mul(_mm256_blendv_ps(dlo, dhi, ninv), ninvf);
    return v8_mul(_mm256_blendv_ps(dhi, dlo, ninv), ninv);
}

/* One axis of own_box8: the triangles' extent on the axis whose vertex rows
 * start at f + fa, then its slab distances, accumulated. */
T8_INLINE void own_axis8(const float *f, unsigned fa, __m256 o, __m256 ninv, __m256 ninvf,
                         __m256 *tn, __m256 *tf)
{
    const __m256 q0 = v8_load(f + fa), q1 = v8_load(f + 24 + fa), q2 = v8_load(f + 48 + fa);
    const __m256 lo = v8_min(q2, v8_min(q0, q1)), hi = v8_max(q2, v8_max(q0, q1));
    __m256 tfa, tna = slab8_axis(lo, hi, o, ninv, ninvf, &tfa);
    *tn = v8_max(tna, *tn);
    *tf = v8_min(tfa, *tf);
}

/* The pack test's own-box test (trace_packtest.h): trace_tri_box_hit's
 * operations per lane, the extremes NaN-ignoring from 0 and t * TRACE_CULL. */
T8_INLINE unsigned own_box8(const float *f, __m256 t, const ray8 *k)
{
    /* The vertices are loaded again: an empty asm hides that f is the
     * pointer the pack test loaded from, which otherwise made GCC keep those
     * nine loads on the stack through every pack's early out. */
    __asm__("" : "+r"(f));
    const __m256 zero = _mm256_setzero_ps();
    __m256 tn = zero, tf = v8_mul(v8_add(t, zero), v8_set1(TRACE_CULL)); /* -0 -> +0, as offered */
    own_axis8(f, k->fx, k->ox, k->nix, k->njx, &tn, &tf);
    own_axis8(f, k->fy, k->oy, k->niy, k->njy, &tn, &tf);
    own_axis8(f, k->fz, k->oz, k->niz, k->njz, &tn, &tf);
    return (unsigned)m8_bits(v8_le(tn, tf));
}

/* The pack test on eight lanes: leaf8. */
#define PT_OWN_BOX own_box8
#define PT_LANES 8
#define PT_PACK trace_tri8
#define PT_CONSTS ray8
#define PT_CONSTS_GIVEN 1
#define PT_LEAF leaf8
#define PT_FN T8_INLINE
#define PT_V __m256
#define PT_M __m256
#define V(op) v8_##op
#define M(op) m8_##op
#include "trace_packtest.h"
#undef V
#undef M

/* The 8-wide walks' ray set-up: fills s with exactly the values
 * trace_rs_init gives (the same IEEE operations on the SSE lanes x, y, z: a
 * lane's division or product is the scalar one; lane 3 of o and d is 0) in
 * fewer instructions, keeping o, inv and invf as vectors for the root box
 * test (rs8_root_miss). Returns 0 when the ray can hit nothing. */
typedef struct rs8_vec {
    __m128 o, inv, invf; /* lane 3: 0, +inf, +inf */
} rs8_vec;

T8_INLINE int rs8_init(trace_rs *s, rs8_vec *v, const trace_ray *r)
{
    /* one load per field, as in trace_rs_init (store forwarding) */
    const volatile float *ro = r->o, *rd = r->d;
    const __m128 zero = _mm_setzero_ps();
    const __m128 o = _mm_setr_ps(ro[0], ro[1], ro[2], 0.0f);
    const __m128 d = _mm_setr_ps(rd[0], rd[1], rd[2], 0.0f);
    const float tmax = *(const volatile float *)&r->tmax;
    /* x - x is 0 for finite x and NaN for NaN or +-inf */
    const __m128 fin = _mm_add_ps(_mm_sub_ps(o, o), _mm_sub_ps(d, d));
    const __m128 a = _mm_andnot_ps(_mm_set1_ps(-0.0f), d);
    const __m128 a2 = _mm_max_ps(a, _mm_movehl_ps(a, a)); /* max(ax, az), max(ay, 0) */
    const float m = _mm_cvtss_f32(_mm_max_ss(a2, _mm_shuffle_ps(a2, a2, 1)));
    if (_mm_movemask_ps(_mm_cmpneq_ps(fin, zero)) || !(m > 0.0f) || !(tmax >= 0.0f))
        return 0;
    if (TRACE_UNLIKELY(m < 1.0f / 65536.0f || m > 65536.0f)) {
        if (!trace_rs_init(s, r)) /* rescales d (passes: the same checks passed here) */
            return 0;
        v->o = _mm_setr_ps(s->o[0], s->o[1], s->o[2], 0.0f);
        v->inv = _mm_setr_ps(s->inv[0], s->inv[1], s->inv[2], INFINITY);
        v->invf = _mm_setr_ps(s->invf[0], s->invf[1], s->invf[2], INFINITY);
        return 1;
    }
    const __m128 inv = _mm_div_ps(_mm_set1_ps(1.0f), d); /* 1 / -0 = -inf; lane 3: +inf */
    const __m128 invf = _mm_mul_ps(inv, _mm_set1_ps(TRACE_IZE_SCALE));
    const unsigned neg = (unsigned)_mm_movemask_ps(_mm_cmplt_ps(inv, zero));
    _mm_storeu_ps(s->o, o);
    _mm_storeu_ps(s->d, d);
    _mm_storeu_ps(s->inv, inv);
    _mm_storeu_ps(s->invf, invf);
    s->neg[0] = (int)(neg & 1u), s->neg[1] = (int)(neg >> 1 & 1u), s->neg[2] = (int)(neg >> 2 & 1u);
    s->tmax = tmax;
    s->texp = 0;
    trace_rs_shear(s);
    v->o = o, v->inv = inv, v->invf = invf;
    return 1;
}

/* trace_root_miss on SSE lanes: the slab test's operations on x, y, z (lane
 * 3 has planes -inf and +inf: unconstrained) and its NaN-ignoring extremes,
 * accumulated from 0 and tcull, then over the lanes (the same values). */
T8_INLINE int rs8_root_miss(const trace_bvh *tb, const rs8_vec *v, float tcull)
{
    const __m128 lo = _mm_loadu_ps(tb->root_lo4), hi = _mm_loadu_ps(tb->root_hi4);
    const __m128 negm = _mm_cmplt_ps(v->inv, _mm_setzero_ps());
    const __m128 np = _mm_blendv_ps(lo, hi, negm), fp = _mm_blendv_ps(hi, lo, negm);
    __m128 tn = _mm_max_ps(_mm_mul_ps(_mm_sub_ps(np, v->o), v->inv), _mm_setzero_ps());
    __m128 tf = _mm_min_ps(_mm_mul_ps(_mm_sub_ps(fp, v->o), v->invf), _mm_set1_ps(tcull));
    tn = _mm_max_ps(tn, _mm_shuffle_ps(tn, tn, _MM_SHUFFLE(1, 0, 3, 2)));
    tf = _mm_min_ps(tf, _mm_shuffle_ps(tf, tf, _MM_SHUFFLE(1, 0, 3, 2)));
    tn = _mm_max_ps(tn, _mm_shuffle_ps(tn, tn, _MM_SHUFFLE(2, 3, 0, 1)));
    tf = _mm_min_ps(tf, _mm_shuffle_ps(tf, tf, _MM_SHUFFLE(2, 3, 0, 1)));
    return !(_mm_cvtss_f32(tn) <= _mm_cvtss_f32(tf));
}

/* The slab tests of the eight children of n at culling distance tc: bit j
 * set when child j is hit, *t0 the entry distances (the extremes as a
 * pairwise tree like node4_hit, trace_wide.c). Axis a's planes are at the
 * constant offsets 8a (lo) and 24 + 8a (hi) of the node. */
T8_INLINE unsigned node8_hit(const trace_node8 *n, const ray8 *k, __m256 tc, __m256 *t0,
                             const unsigned kz)
{
    const unsigned a1 = AX1(kz), a2 = AX2(kz);
    const __m256 zero = _mm256_setzero_ps();
    const float *lo = &n->lo[0][0], *hi = &n->hi[0][0];
    __m256 tfx, tfy, tfz;
    __m256 tnx = slab8_axis(v8_load(lo + 8 * a1), v8_load(hi + 8 * a1), k->ox, k->nix, k->njx, &tfx);
    __m256 tny = slab8_axis(v8_load(lo + 8 * a2), v8_load(hi + 8 * a2), k->oy, k->niy, k->njy, &tfy);
    __m256 tnz = slab8_axis(v8_load(lo + 8 * kz), v8_load(hi + 8 * kz), k->oz, k->niz, k->njz, &tfz);
    *t0 = _mm256_max_ps(tnz, _mm256_max_ps(_mm256_max_ps(tnx, zero), _mm256_max_ps(tny, zero)));
    __m256 t1 = _mm256_min_ps(tfz, _mm256_min_ps(_mm256_min_ps(tfx, tc), _mm256_min_ps(tfy, tc)));
    return (unsigned)m8_bits(v8_le(*t0, t1));
}

/* The hit inner children im (at least three) of a node ordered nearest
 * first, without branches: keys of the entry distance's float bits (t0 >=
 * +0 and never NaN, so the bits order as integers) with the slot in the low
 * three bits, INT_MAX for the other slots, sorted ascending by a 19-exchange
 * network in six layers. Dropping the distance's three low bits only
 * reorders near-equal distances, and the order never changes the hit
 * (trace_common.h). *nearest gets the first slot by a minimum over the lanes
 * (the next node's address waits for it, not for the whole network).
 * Against the insertion sort it replaces (trace_order_hits): 5-6 % fewer
 * instructions per pass over the bench rays (core/README.md). */
T8_INLINE __m256i sort8_keys(__m256 t0, unsigned im, int *nearest)
{
    const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    const __m256i bit = _mm256_sllv_epi32(_mm256_set1_epi32(1), iota);
    const __m256i sel = _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32((int)im), bit), bit);
    __m256i k =
        _mm256_or_si256(_mm256_and_si256(_mm256_castps_si256(t0), _mm256_set1_epi32(~7)), iota);
    k = _mm256_blendv_epi8(_mm256_set1_epi32(0x7FFFFFFF), k, sel);
    /* the nearest slot by a minimum over the lanes (shorter than the whole
     * network: the next node's address waits for it) */
    __m256i m = _mm256_min_epi32(k, _mm256_shuffle_epi32(k, 0x4E));
    m = _mm256_min_epi32(m, _mm256_shuffle_epi32(m, 0xB1));
    m = _mm256_min_epi32(m, _mm256_permute2x128_si256(m, m, 1));
    *nearest = _mm_cvtsi128_si32(_mm256_castsi256_si128(m)) & 7;
    __m256i p;
#define CX(perm, imm)                                                                             \
    p = (perm);                                                                                   \
    k = _mm256_blend_epi32(_mm256_min_epi32(k, p), _mm256_max_epi32(k, p), imm)
    CX(_mm256_shuffle_epi32(k, 0x4E), 0xCC);                       /* (0,2)(1,3)(4,6)(5,7) */
    CX(_mm256_permute4x64_epi64(k, 0x4E), 0xF0);                   /* (0,4)(1,5)(2,6)(3,7) */
    CX(_mm256_shuffle_epi32(k, 0xB1), 0xAA);                       /* (0,1)(2,3)(4,5)(6,7) */
    CX(_mm256_permutevar8x32_epi32(k, _mm256_setr_epi32(0, 1, 4, 5, 2, 3, 6, 7)), 0x30); /* (2,4)(3,5) */
    CX(_mm256_permutevar8x32_epi32(k, _mm256_setr_epi32(0, 4, 2, 6, 1, 5, 3, 7)), 0x50); /* (1,4)(3,6) */
    CX(_mm256_permutevar8x32_epi32(k, _mm256_setr_epi32(0, 2, 1, 4, 3, 6, 5, 7)), 0x54); /* (1,2)(3,4)(5,6) */
#undef CX
    return k;
}

/* Closest-hit traversal; needs tb->stack8 <= 7 * TRACE_STACK8 (trace.h: at
 * most seven pushes per node on the path). The hit leaf children of a node
 * are tested at the node; its hit inner children that still pass at the
 * culling distance are then visited nearest first, the others pushed
 * farthest first. The stack is a pair of arrays (node, entry distance), so
 * that three or more children are pushed by one 8-lane store each, sp
 * moving by their count less one (the arrays have room for the lanes
 * beyond). */
T8_INLINE void trav8_closest(const trace_bvh *tb, const trace_rs *s, trace_best *b,
                             trace_counters *c, const unsigned kz)
{
    ray8 k;
    ray8_init(&k, s, kz);
    if (tb->root8_ref & TRACE_LEAF) {
        leaf8(tb->p8, s, &k, tb->root8_ref & ~TRACE_LEAF, tb->root8_cnt, b, 0, c);
        return;
    }
    uint32_t st_ref[7 * TRACE_STACK8 + 8];
    float st_tn[7 * TRACE_STACK8 + 8];
    unsigned sp = 0;
    uint32_t ni = tb->root8_ref;
    for (;;) {
        const trace_node8 *n = &tb->n8[ni];
        if (c)
            c->nodes++;
        __m256 t0;
        unsigned mask = node8_hit(n, &k, _mm256_set1_ps(b->tcull), &t0, kz);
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
            int j0 = __builtin_ctz(im);
            unsigned im2 = im & (im - 1);
            if (!(im2 & (im2 - 1))) { /* two: push the farther, go to the nearer */
                float tns[8];
                _mm256_storeu_ps(tns, t0);
                int j1 = __builtin_ctz(im2);
                int nr = tns[j1] < tns[j0] ? j1 : j0, fr = j0 ^ j1 ^ nr;
                st_ref[sp] = n->ref[fr];
                st_tn[sp] = tns[fr];
                sp++;
                ni = n->ref[nr];
                continue;
            }
            /* three or more: sorted keys; the nearest next, the others pushed
             * farthest first (all eight lanes stored, sp moved by m - 1) */
            int nearest;
            __m256i key = sort8_keys(t0, im, &nearest);
            unsigned m = (unsigned)__builtin_popcount(im);
            const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
            __m256i lanes = _mm256_and_si256(key, _mm256_set1_epi32(7));
            __m256i rev = _mm256_permutevar8x32_epi32(
                lanes, _mm256_sub_epi32(_mm256_set1_epi32((int)m - 1), iota));
            const __m256i refs = _mm256_load_si256((const __m256i *)(const void *)n->ref);
            _mm256_storeu_si256((__m256i *)(void *)(st_ref + sp),
                                _mm256_permutevar8x32_epi32(refs, rev));
            _mm256_storeu_ps(st_tn + sp, _mm256_permutevar8x32_ps(t0, rev));
            sp += m - 1;
            ni = n->ref[nearest];
            continue;
        }
        for (;;) {
            if (!sp)
                return;
            --sp;
            if (st_tn[sp] <= b->tcull) {
                ni = st_ref[sp];
                break;
            }
        }
    }
}

/* Any-hit traversal without ordering: at each node the hit leaf children
 * first (a hit ends the walk), then the hit inner children in slot order; the
 * stack holds (node, inner children still to visit) pairs, at most one per
 * level (needs tb->stack8_any <= TRACE_STACK8_ANY: trace_layout.c counts an
 * entry wherever an inner slot is taken and a used slot follows it, a bound
 * on these). An inner root is tested as a node without the root box test
 * first (its children's boxes lie in the root box: the same rays pass). */
T8_INLINE int trav8_any(const trace_bvh *tb, const trace_rs *s, trace_best *b, trace_counters *c,
                        const unsigned kz)
{
    ray8 k;
    ray8_init(&k, s, kz);
    if (tb->root8_ref & TRACE_LEAF)
        return leaf8(tb->p8, s, &k, tb->root8_ref & ~TRACE_LEAF, tb->root8_cnt, b, 1, c);
    const __m256 tc = _mm256_set1_ps(b->tcull);
    trace_any_ent st[TRACE_STACK8_ANY + 1];
    unsigned sp = 0;
    uint32_t ni = tb->root8_ref;
    for (;;) {
        const trace_node8 *n = &tb->n8[ni];
        if (c)
            c->nodes++;
        __m256 t0;
        unsigned mask = node8_hit(n, &k, tc, &t0, kz);
        unsigned leaves = (unsigned)_mm256_movemask_ps(
            _mm256_castsi256_ps(_mm256_load_si256((const __m256i *)(const void *)n->ref)));
        for (unsigned lm = mask & leaves; lm; lm &= lm - 1) {
            int j = __builtin_ctz(lm);
            if (leaf8(tb->p8, s, &k, n->ref[j] & ~TRACE_LEAF, n->cnt[j], b, 1, c))
                return 1;
        }
        unsigned im = mask & ~leaves;
        while (!im) {
            if (!sp)
                return 0;
            --sp;
            ni = st[sp].node;
            im = st[sp].mask;
            n = &tb->n8[ni];
        }
        int j = __builtin_ctz(im);
        im &= im - 1;
        st[sp].node = ni; /* kept while inner children remain (the stack has a spare entry) */
        st[sp].mask = im;
        sp += im != 0;
        ni = n->ref[j];
    }
}

/* Entry points specialized at compile time on any_hit and on counting, each
 * with a copy of the walk per dominant axis. The closest-hit walk starts
 * with the root box test; the any-hit walk only on a leaf root (see
 * trav8_any). */
#define WIDE8_WALK(any_hit, counted, kz)                                                                 \
    do {                                                                                          \
        if (any_hit)                                                                              \
            trav8_any(tb, &s, &b, counted ? c : NULL, kz);                                        \
        else                                                                                      \
            trav8_closest(tb, &s, &b, counted ? c : NULL, kz);                                    \
    } while (0)
#define WIDE8_ENTRY(name, any_hit, counted)                                                       \
    static T8_FN int name(const trace_bvh *tb, const trace_ray *r, trace_hit *h,                  \
                          trace_counters *c)                                                      \
    {                                                                                             \
        trace_rs s;                                                                               \
        rs8_vec v;                                                                                \
        if (counted)                                                                              \
            c->rays++;                                                                            \
        if (!rs8_init(&s, &v, r))                                                                 \
            return trace_miss(h);                                                                 \
        trace_best b;                                                                             \
        trace_best_init(&b, &s);                                                                  \
        if ((!(any_hit) || (tb->root8_ref & TRACE_LEAF)) && rs8_root_miss(tb, &v, b.tcull))       \
            return trace_miss(h);                                                                 \
        if (s.kz == 0)                                                                            \
            WIDE8_WALK(any_hit, counted, 0);                                                               \
        else if (s.kz == 1)                                                                       \
            WIDE8_WALK(any_hit, counted, 1);                                                               \
        else                                                                                      \
            WIDE8_WALK(any_hit, counted, 2);                                                               \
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
