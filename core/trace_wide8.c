/* trace_wide8.c - the 8-wide fast path (AVX2, chosen at run time) and the
 * fast path's dispatch (trace_closest4 / trace_occluded4).
 *
 * The 8-wide tree is collapsed from the binary one like the 4-wide tree
 * (trace_layout.c), with leaves of up to TRACE_WIDE8_LEAF triangles in packs
 * of eight. Its functions are compiled for AVX2 with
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

/* Per-ray broadcast constants of the eight-lane triangle test. */
typedef struct tri_consts8 {
    __m256 ox, oy, oz, sx, sy, sz;
    unsigned fx, fy, fz; /* float offsets of axes kx, ky, kz in a vertex of a pack */
} tri_consts8;

T8_INLINE void tri_consts8_init(tri_consts8 *k, const trace_rs *s)
{
    k->ox = _mm256_set1_ps(s->okx);
    k->oy = _mm256_set1_ps(s->oky);
    k->oz = _mm256_set1_ps(s->okz);
    k->sx = _mm256_set1_ps(s->sx);
    k->sy = _mm256_set1_ps(s->sy);
    k->sz = _mm256_set1_ps(s->sz);
    k->fx = 8u * s->kx;
    k->fy = 8u * s->ky;
    k->fz = 8u * s->kz;
}

/* Lane l of a pack as a stored-triangle record (TRACE_TRI_FLOATS). */
static inline void pack8_tri(const trace_tri8 *q, int l, float r[TRACE_TRI_FLOATS])
{
    for (int a = 0; a < 3; a++) {
        for (int j = 0; j < 3; j++)
            r[4 * a + j] = q->v[j][a][l];
        r[4 * a + 3] = 0.0f;
    }
}

#define V8_SUB _mm256_sub_ps
#define V8_MUL _mm256_mul_ps
#define V8_LD _mm256_load_ps
#define V8_BITS(m) ((unsigned)_mm256_movemask_ps(m))

/* The watertight test on eight triangles at once: leaf4 (trace_pack4.h)
 * with eight lanes, the same operations in the same order. */
T8_INLINE int leaf8(const trace_tri8 *packs, const trace_rs *s, const tri_consts8 *k,
                    uint32_t first, uint32_t cnt, trace_best *b, int any_hit, trace_counters *c)
{
    const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f);
    for (uint32_t p = 0; p < cnt; p += 8) {
        const trace_tri8 *q = &packs[first + p / 8];
        const float *f = &q->v[0][0][0];
        if (c)
            c->tris += cnt - p < 8 ? cnt - p : 8;
        __m256 ax0 = V8_SUB(V8_LD(f + k->fx), k->ox), ay0 = V8_SUB(V8_LD(f + k->fy), k->oy);
        __m256 az0 = V8_SUB(V8_LD(f + k->fz), k->oz);
        __m256 bx0 = V8_SUB(V8_LD(f + 24 + k->fx), k->ox), by0 = V8_SUB(V8_LD(f + 24 + k->fy), k->oy);
        __m256 bz0 = V8_SUB(V8_LD(f + 24 + k->fz), k->oz);
        __m256 cx0 = V8_SUB(V8_LD(f + 48 + k->fx), k->ox), cy0 = V8_SUB(V8_LD(f + 48 + k->fy), k->oy);
        __m256 cz0 = V8_SUB(V8_LD(f + 48 + k->fz), k->oz);
        __m256 ax = V8_SUB(ax0, V8_MUL(k->sx, az0)), ay = V8_SUB(ay0, V8_MUL(k->sy, az0));
        __m256 bx = V8_SUB(bx0, V8_MUL(k->sx, bz0)), by = V8_SUB(by0, V8_MUL(k->sy, bz0));
        __m256 cx = V8_SUB(cx0, V8_MUL(k->sx, cz0)), cy = V8_SUB(cy0, V8_MUL(k->sy, cz0));
        __m256 eu = V8_SUB(V8_MUL(cx, by), V8_MUL(cy, bx));
        __m256 ev = V8_SUB(V8_MUL(ax, cy), V8_MUL(ay, cx));
        __m256 ew = V8_SUB(V8_MUL(bx, ay), V8_MUL(by, ax));
        unsigned zbits = V8_BITS(_mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps(eu, zero, _CMP_EQ_OQ),
                                                           _mm256_cmp_ps(ev, zero, _CMP_EQ_OQ)),
                                              _mm256_cmp_ps(ew, zero, _CMP_EQ_OQ)));
        __m256 neg = _mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps(eu, zero, _CMP_LT_OQ),
                                               _mm256_cmp_ps(ev, zero, _CMP_LT_OQ)),
                                  _mm256_cmp_ps(ew, zero, _CMP_LT_OQ));
        __m256 pos = _mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps(eu, zero, _CMP_GT_OQ),
                                               _mm256_cmp_ps(ev, zero, _CMP_GT_OQ)),
                                  _mm256_cmp_ps(ew, zero, _CMP_GT_OQ));
        /* one sign, not all zero */
        __m256 inside = _mm256_andnot_ps(_mm256_and_ps(neg, pos), _mm256_or_ps(neg, pos));
        if (!(V8_BITS(inside) & ~zbits) && !zbits)
            continue;
        __m256 det = _mm256_add_ps(_mm256_add_ps(eu, ev), ew);
        __m256 T = _mm256_add_ps(_mm256_add_ps(V8_MUL(eu, V8_MUL(k->sz, az0)),
                                               V8_MUL(ev, V8_MUL(k->sz, bz0))),
                                 V8_MUL(ew, V8_MUL(k->sz, cz0)));
        __m256 rcp = _mm256_div_ps(one, det);
        __m256 t = V8_MUL(T, rcp);
        __m256 ok = _mm256_and_ps(
            _mm256_and_ps(inside, _mm256_cmp_ps(det, zero, _CMP_NEQ_UQ)),
            _mm256_and_ps(_mm256_cmp_ps(t, zero, _CMP_GE_OQ),
                          _mm256_cmp_ps(t, _mm256_set1_ps(b->t), _CMP_LE_OQ)));
        unsigned bits = V8_BITS(ok) & ~zbits;
        zbits &= cnt - p >= 8 ? 255u : (1u << (cnt - p)) - 1u;
        if (!bits && !zbits)
            continue;
        float ts[8], us[8], ws[8];
        _mm256_storeu_ps(ts, t);
        _mm256_storeu_ps(us, V8_MUL(ev, rcp));
        _mm256_storeu_ps(ws, V8_MUL(ew, rcp));
        for (unsigned todo = bits | zbits; todo; todo &= todo - 1) {
            int l = __builtin_ctz(todo);
            float v[TRACE_TRI_FLOATS], tt, u, w;
            if (bits >> l & 1) {
                tt = ts[l] + 0.0f;
                u = us[l];
                w = ws[l];
                if (tt > b->t)
                    continue;
                pack8_tri(q, l, v);
            } else { /* an edge function exactly 0 */
                pack8_tri(q, l, v);
                if (!trace_tri_hit(s, v, b->t, &tt, &u, &w))
                    continue;
            }
            if (trace_offer(s, v, q->id[l], tt, u, w, b) && any_hit)
                return 1;
        }
    }
    return 0;
}

/* The slab test of the eight children of n; bit j set when child j is hit.
 * t0 gets the entry distances. */
#define NODE8_TEST(n, tcull_v, t0, mask)                                                          \
    do {                                                                                          \
        const float *base_ = &(n)->lo[0][0];                                                      \
        __m256 tnx_ = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base_ + nx), ox), ix);           \
        __m256 tfx_ = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base_ + fx), ox), jx);           \
        __m256 tny_ = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base_ + ny), oy), iy);           \
        __m256 tfy_ = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base_ + fy), oy), jy);           \
        __m256 tnz_ = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base_ + nz), oz), iz);           \
        __m256 tfz_ = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base_ + fz), oz), jz);           \
        t0 = _mm256_max_ps(tnz_, _mm256_max_ps(_mm256_max_ps(tnx_, zero),                        \
                                               _mm256_max_ps(tny_, zero)));                       \
        __m256 t1_ = _mm256_min_ps(tfz_, _mm256_min_ps(_mm256_min_ps(tfx_, tcull_v),              \
                                                       _mm256_min_ps(tfy_, tcull_v)));            \
        mask = (unsigned)_mm256_movemask_ps(_mm256_cmp_ps(t0, t1_, _CMP_LE_OQ));                  \
    } while (0)

/* Closest-hit traversal; needs depth8 <= TRACE_STACK8 (at most seven pushes
 * per wide level). The hit leaf children of a node are tested at the node;
 * its hit inner children that still pass at the culling distance are then
 * visited nearest first, the others pushed farthest first. */
T8_INLINE void trav8_closest(const trace_bvh *tb, const trace_rs *s, trace_best *b,
                             trace_counters *c)
{
    float tn;
    if (!trace_box_hit(tb->root_box, s, b->tcull, &tn))
        return;
    tri_consts8 k;
    tri_consts8_init(&k, s);
    if (tb->root8_ref & TRACE_LEAF) {
        leaf8(tb->p8, s, &k, tb->root8_ref & ~TRACE_LEAF, tb->root8_cnt, b, 0, c);
        return;
    }
    const __m256 ox = _mm256_set1_ps(s->o[0]), oy = _mm256_set1_ps(s->o[1]),
                 oz = _mm256_set1_ps(s->o[2]);
    const __m256 ix = _mm256_set1_ps(s->inv[0]), iy = _mm256_set1_ps(s->inv[1]),
                 iz = _mm256_set1_ps(s->inv[2]);
    const __m256 jx = _mm256_set1_ps(s->invf[0]), jy = _mm256_set1_ps(s->invf[1]),
                 jz = _mm256_set1_ps(s->invf[2]);
    const __m256 zero = _mm256_setzero_ps();
    const unsigned nx = s->neg[0] ? 24 : 0, ny = (s->neg[1] ? 24 : 0) + 8,
                   nz = (s->neg[2] ? 24 : 0) + 16;
    const unsigned fx = s->neg[0] ? 0 : 24, fy = (s->neg[1] ? 0 : 24) + 8,
                   fz = (s->neg[2] ? 0 : 24) + 16;
    struct {
        uint32_t ref;
        float tn;
    } st[7 * TRACE_STACK8 + 1];
    unsigned sp = 0;
    uint32_t ni = tb->root8_ref;
    for (;;) {
        const trace_node8 *n = &tb->n8[ni];
        __m256 t0;
        unsigned mask;
        if (c)
            c->nodes++;
        NODE8_TEST(n, _mm256_set1_ps(b->tcull), t0, mask);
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
            int ks[8], m = 2;
            ks[0] = nr;
            ks[1] = fr;
            for (; im; im &= im - 1) {
                int j = __builtin_ctz(im), i = m++;
                while (i > 0 && tns[ks[i - 1]] > tns[j]) {
                    ks[i] = ks[i - 1];
                    i--;
                }
                ks[i] = j;
            }
            for (int i = m - 1; i > 0; i--) {
                st[sp].ref = n->ref[ks[i]];
                st[sp].tn = tns[ks[i]];
                sp++;
            }
            ni = n->ref[ks[0]];
            continue;
        }
        for (;;) {
            if (!sp)
                return;
            sp--;
            if (st[sp].tn <= b->tcull) {
                ni = st[sp].ref;
                break;
            }
        }
    }
}

/* Any-hit traversal without ordering: the stack holds (node, children still
 * to visit) pairs, at most one per level. An inner root is tested as a node
 * without the root box test first (its children's boxes lie in the root
 * box: the same rays pass). */
T8_INLINE int trav8_any(const trace_bvh *tb, const trace_rs *s, trace_best *b, trace_counters *c)
{
    tri_consts8 k;
    tri_consts8_init(&k, s);
    if (tb->root8_ref & TRACE_LEAF) {
        float tn;
        if (!trace_box_hit(tb->root_box, s, b->tcull, &tn))
            return 0;
        return leaf8(tb->p8, s, &k, tb->root8_ref & ~TRACE_LEAF, tb->root8_cnt, b, 1, c);
    }
    const __m256 ox = _mm256_set1_ps(s->o[0]), oy = _mm256_set1_ps(s->o[1]),
                 oz = _mm256_set1_ps(s->o[2]);
    const __m256 ix = _mm256_set1_ps(s->inv[0]), iy = _mm256_set1_ps(s->inv[1]),
                 iz = _mm256_set1_ps(s->inv[2]);
    const __m256 jx = _mm256_set1_ps(s->invf[0]), jy = _mm256_set1_ps(s->invf[1]),
                 jz = _mm256_set1_ps(s->invf[2]);
    const __m256 zero = _mm256_setzero_ps(), tcull = _mm256_set1_ps(b->tcull);
    const unsigned nx = s->neg[0] ? 24 : 0, ny = (s->neg[1] ? 24 : 0) + 8,
                   nz = (s->neg[2] ? 24 : 0) + 16;
    const unsigned fx = s->neg[0] ? 0 : 24, fy = (s->neg[1] ? 0 : 24) + 8,
                   fz = (s->neg[2] ? 0 : 24) + 16;
    struct {
        uint32_t node, mask;
    } st[TRACE_STACK8 + 1];
    unsigned sp = 0;
    uint32_t ni = tb->root8_ref;
    for (;;) {
        const trace_node8 *n = &tb->n8[ni];
        __m256 t0;
        unsigned mask;
        if (c)
            c->nodes++;
        NODE8_TEST(n, tcull, t0, mask);
        (void)t0;
        for (;;) {
            if (!mask) {
                if (!sp)
                    return 0;
                sp--;
                ni = st[sp].node;
                mask = st[sp].mask;
                n = &tb->n8[ni];
            }
            int j = __builtin_ctz(mask);
            mask &= mask - 1;
            uint32_t ref = n->ref[j];
            if (!(ref & TRACE_LEAF)) {
                st[sp].node = ni;
                st[sp].mask = mask;
                sp += mask != 0;
                ni = ref;
                break;
            }
            if (leaf8(tb->p8, s, &k, ref & ~TRACE_LEAF, n->cnt[j], b, 1, c))
                return 1;
        }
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

static int use8(const trace_bvh *tb)
{
    return tb->n8 && tb->depth8 <= TRACE_STACK8;
}

int trace_closest_bvh8(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    if (!use8(tb))
        return trace_closest_bvh4(tb, r, h, c);
    return c ? closest8_counted(tb, r, h, c) : closest8_plain(tb, r, h, c);
}

int trace_occluded_bvh8(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    if (!use8(tb))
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
