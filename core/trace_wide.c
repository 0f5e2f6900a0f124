/* trace_wide.c - the fast path: 4-wide traversal of the layout collapsed from
 * the binary tree (trace_layout.c), four slab tests at once.
 *
 * SIMD through SSE2 intrinsics when the compiler targets SSE2 (every x86-64);
 * otherwise a portable scalar emulation of the same four-lane operations. The
 * lane operations are exactly those of trace_box_hit (trace_box.h) in the same
 * order - sub, mul, max(cand, acc), min(cand, acc) with SSE's NaN semantics -
 * so a box gets the same answer and entry distance here as in the binary
 * path, and triangles go through the same watertight test. Results are
 * therefore identical to trace_closest (see trace_common.h). */
#include <math.h>

#include "trace.h"
#include "trace_common.h"

#if defined(__SSE2__) && !defined(TRACE_PORTABLE)
#include <emmintrin.h>
typedef __m128 v4;
#define V4_KIND "bvh4-sse2"
static inline v4 v4_load(const float *p) { return _mm_load_ps(p); }
static inline v4 v4_set1(float x) { return _mm_set1_ps(x); }
static inline v4 v4_sub(v4 a, v4 b) { return _mm_sub_ps(a, b); }
static inline v4 v4_mul(v4 a, v4 b) { return _mm_mul_ps(a, b); }
/* maxps/minps return the second operand when either is NaN. */
static inline v4 v4_max(v4 cand, v4 acc) { return _mm_max_ps(cand, acc); }
static inline v4 v4_min(v4 cand, v4 acc) { return _mm_min_ps(cand, acc); }
static inline int v4_le_mask(v4 a, v4 b) { return _mm_movemask_ps(_mm_cmple_ps(a, b)); }
static inline void v4_store(float *p, v4 a) { _mm_storeu_ps(p, a); }
#else
typedef struct v4 {
    float f[4];
} v4;
#define V4_KIND "bvh4-portable"
static inline v4 v4_load(const float *p)
{
    v4 r;
    for (int i = 0; i < 4; i++)
        r.f[i] = p[i];
    return r;
}
static inline v4 v4_set1(float x)
{
    v4 r;
    for (int i = 0; i < 4; i++)
        r.f[i] = x;
    return r;
}
static inline v4 v4_sub(v4 a, v4 b)
{
    for (int i = 0; i < 4; i++)
        a.f[i] -= b.f[i];
    return a;
}
static inline v4 v4_mul(v4 a, v4 b)
{
    for (int i = 0; i < 4; i++)
        a.f[i] *= b.f[i];
    return a;
}
static inline v4 v4_max(v4 cand, v4 acc)
{
    for (int i = 0; i < 4; i++)
        acc.f[i] = cand.f[i] > acc.f[i] ? cand.f[i] : acc.f[i];
    return acc;
}
static inline v4 v4_min(v4 cand, v4 acc)
{
    for (int i = 0; i < 4; i++)
        acc.f[i] = cand.f[i] < acc.f[i] ? cand.f[i] : acc.f[i];
    return acc;
}
static inline int v4_le_mask(v4 a, v4 b)
{
    int m = 0;
    for (int i = 0; i < 4; i++)
        m |= (a.f[i] <= b.f[i]) << i;
    return m;
}
static inline void v4_store(float *p, v4 a)
{
    for (int i = 0; i < 4; i++)
        p[i] = a.f[i];
}
#endif

const char *trace_wide_kind(void) { return V4_KIND; }

typedef struct stack_ent {
    uint32_t ref, cnt;
    float tn;
} stack_ent;

/* Needs depth4 <= TRACE_STACK (at most three pushes per wide level). */
TRACE_INLINE int trav4(const trace_bvh *tb, const trace_rs *s, trace_best *b, int any_hit,
                       trace_counters *c)
{
    float tn;
    if (!trace_box_hit(tb->root_box, s, b->tcull, &tn))
        return 0;
    if (tb->root4_ref & TRACE_LEAF)
        return trace_leaf(tb, s, tb->root4_ref & ~TRACE_LEAF, tb->root4_cnt, tn, b, any_hit, c) ||
               b->tri != UINT32_MAX;
    const v4 ox = v4_set1(s->o[0]), oy = v4_set1(s->o[1]), oz = v4_set1(s->o[2]);
    const v4 ix = v4_set1(s->inv[0]), iy = v4_set1(s->inv[1]), iz = v4_set1(s->inv[2]);
    const v4 zero = v4_set1(0.0f), inf = v4_set1(INFINITY), scale = v4_set1(TRACE_IZE_SCALE);
    /* float offsets of the near / far planes inside a node (lo at 0, hi at 12) */
    size_t nx = s->nearo[0] < 3 ? 0 : 12, ny = (s->nearo[1] < 3 ? 0 : 12) + 4,
           nz = (s->nearo[2] < 3 ? 0 : 12) + 8;
    size_t fx = nx == 0 ? 12 : 0, fy = ny == 4 ? 16 : 4, fz = nz == 8 ? 20 : 8;
    stack_ent st[3 * TRACE_STACK];
    unsigned sp = 0;
    uint32_t ref = tb->root4_ref, cnt = tb->root4_cnt;
    for (;;) {
        if (!(ref & TRACE_LEAF)) {
            const trace_node4 *n = &tb->n4[ref];
            const float *base = &n->lo[0][0];
            if (c)
                c->nodes++;
            v4 tnx = v4_mul(v4_sub(v4_load(base + nx), ox), ix);
            v4 tfx = v4_mul(v4_sub(v4_load(base + fx), ox), ix);
            v4 tny = v4_mul(v4_sub(v4_load(base + ny), oy), iy);
            v4 tfy = v4_mul(v4_sub(v4_load(base + fy), oy), iy);
            v4 tnz = v4_mul(v4_sub(v4_load(base + nz), oz), iz);
            v4 tfz = v4_mul(v4_sub(v4_load(base + fz), oz), iz);
            v4 t0 = v4_max(tnz, v4_max(tny, v4_max(tnx, zero)));
            v4 t1 = v4_min(tfz, v4_min(tfy, v4_min(tfx, inf)));
            t1 = v4_min(v4_mul(t1, scale), v4_set1(b->tcull));
            int mask = v4_le_mask(t0, t1);
            if (mask) {
                float tns[4];
                v4_store(tns, t0);
                if (!(mask & (mask - 1))) {
                    int k = mask & 1 ? 0 : mask & 2 ? 1 : mask & 4 ? 2 : 3;
                    ref = n->ref[k];
                    cnt = n->cnt[k];
                    tn = tns[k];
                    continue;
                }
                /* Two or more: nearest next, the others pushed farthest first. */
                int ks[4], m = 0;
                for (int k = 0; k < 4; k++)
                    if (mask >> k & 1) {
                        int j = m++;
                        while (j > 0 && tns[ks[j - 1]] > tns[k]) {
                            ks[j] = ks[j - 1];
                            j--;
                        }
                        ks[j] = k;
                    }
                for (int j = m - 1; j > 0; j--) {
                    st[sp].ref = n->ref[ks[j]];
                    st[sp].cnt = n->cnt[ks[j]];
                    st[sp].tn = tns[ks[j]];
                    sp++;
                }
                ref = n->ref[ks[0]];
                cnt = n->cnt[ks[0]];
                tn = tns[ks[0]];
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

static int run4(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c,
                int any_hit)
{
    trace_rs s;
    if (c)
        c->rays++;
    if (!tb->n2 || !trace_rs_init(&s, r))
        return trace_miss(h);
    trace_best b;
    trace_best_init(&b, &s);
    if (c)
        trav4(tb, &s, &b, any_hit, c);
    else
        trav4(tb, &s, &b, any_hit, NULL);
    return trace_best_out(&b, &s, h);
}

int trace_closest4(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    if (tb->depth4 > TRACE_STACK)
        return trace_closest(tb, r, h, c);
    return run4(tb, r, h, c, 0);
}

int trace_occluded4(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    if (tb->depth4 > TRACE_STACK)
        return trace_occluded(tb, r, h, c);
    return run4(tb, r, h, c, 1);
}
