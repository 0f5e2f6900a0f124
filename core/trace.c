/* trace.c - the robust binary traversal (closest hit and any hit), its
 * stackless fallback for deep trees, and casting rays given in the input's
 * frame. See trace.h for the guarantees and trace_common.h for why every
 * traversal returns the same hit. */
#include <math.h>
#include <stdint.h>

#include "err.h"
#include "trace.h"
#include "trace_common.h"

/* Float offsets of the near and far planes (x, y, z) inside a trace_node2,
 * for this ray's direction signs. */
static inline void node2_offsets(const trace_rs *s, unsigned off[6])
{
    for (int a = 0; a < 3; a++) {
        off[a] = (s->neg[a] ? 6u : 0u) + 2u * (unsigned)a;
        off[3 + a] = (s->neg[a] ? 0u : 6u) + 2u * (unsigned)a;
    }
}

TRACE_INLINE int child_hit(const trace_node2 *n, unsigned c, const unsigned off[6],
                           const trace_rs *s, float tcull, float *tn)
{
    const float *b = &n->lo[0][0];
    return trace_slab(b[off[0] + c], b[off[1] + c], b[off[2] + c], b[off[3] + c], b[off[4] + c],
                      b[off[5] + c], s, tcull, tn);
}

/* Both children's slab tests; bit k of the result is set when child k is
 * hit, tn[k] its entry distance. With SSE2 the two run in two lanes with the
 * operations of trace_slab in the same order (so the same results). */
#if defined(__SSE2__) && !defined(TRACE_PORTABLE)
#include <emmintrin.h>
static inline __m128 load2(const float *p)
{
    return _mm_loadl_pi(_mm_setzero_ps(), (const __m64 *)(const void *)p);
}

/* trace_slab on the lanes of the near (n*) and far (f*) plane vectors: the
 * hit mask; *t0 gets the entry distances. */
TRACE_INLINE int slab_lanes(__m128 nx, __m128 ny, __m128 nz, __m128 fx, __m128 fy, __m128 fz,
                            const trace_rs *s, float tcull, __m128 *t0)
{
    const __m128 ox = _mm_set1_ps(s->o[0]), oy = _mm_set1_ps(s->o[1]), oz = _mm_set1_ps(s->o[2]);
    __m128 tnx = _mm_mul_ps(_mm_sub_ps(nx, ox), _mm_set1_ps(s->inv[0]));
    __m128 tny = _mm_mul_ps(_mm_sub_ps(ny, oy), _mm_set1_ps(s->inv[1]));
    __m128 tnz = _mm_mul_ps(_mm_sub_ps(nz, oz), _mm_set1_ps(s->inv[2]));
    __m128 tfx = _mm_mul_ps(_mm_sub_ps(fx, ox), _mm_set1_ps(s->invf[0]));
    __m128 tfy = _mm_mul_ps(_mm_sub_ps(fy, oy), _mm_set1_ps(s->invf[1]));
    __m128 tfz = _mm_mul_ps(_mm_sub_ps(fz, oz), _mm_set1_ps(s->invf[2]));
    const __m128 zero = _mm_setzero_ps(), tc = _mm_set1_ps(tcull);
    /* NaN-ignoring max / min as a pairwise tree: the value of trace_slab's chain */
    *t0 = _mm_max_ps(tnz, _mm_max_ps(_mm_max_ps(tnx, zero), _mm_max_ps(tny, zero)));
    __m128 t1 = _mm_min_ps(tfz, _mm_min_ps(_mm_min_ps(tfx, tc), _mm_min_ps(tfy, tc)));
    return _mm_movemask_ps(_mm_cmple_ps(*t0, t1));
}

TRACE_INLINE int node2_hit(const trace_node2 *n, const unsigned off[6], const trace_rs *s,
                           float tcull, float tn[2])
{
    const float *b = &n->lo[0][0];
    __m128 t0;
    int m = slab_lanes(load2(b + off[0]), load2(b + off[1]), load2(b + off[2]), load2(b + off[3]),
                       load2(b + off[4]), load2(b + off[5]), s, tcull, &t0);
    _mm_storel_pi((__m64 *)(void *)tn, t0);
    return m & 3;
}

/* The slab tests of the children of two nodes at once (a's in lanes 0-1,
 * b2's in lanes 2-3): the 4-bit hit mask. */
TRACE_INLINE int node2x2_hit(const trace_node2 *a, const trace_node2 *b2, const unsigned off[6],
                             const trace_rs *s, float tcull)
{
    const float *pa = &a->lo[0][0], *pb = &b2->lo[0][0];
#define LOAD22(k) _mm_loadh_pi(load2(pa + off[k]), (const __m64 *)(const void *)(pb + off[k]))
    __m128 t0;
    return slab_lanes(LOAD22(0), LOAD22(1), LOAD22(2), LOAD22(3), LOAD22(4), LOAD22(5), s, tcull,
                      &t0);
#undef LOAD22
}
#else
TRACE_INLINE int node2_hit(const trace_node2 *n, const unsigned off[6], const trace_rs *s,
                           float tcull, float tn[2])
{
    int h0 = child_hit(n, 0, off, s, tcull, &tn[0]);
    int h1 = child_hit(n, 1, off, s, tcull, &tn[1]);
    return h0 | h1 << 1;
}

TRACE_INLINE int node2x2_hit(const trace_node2 *a, const trace_node2 *b2, const unsigned off[6],
                             const trace_rs *s, float tcull)
{
    float tn[4];
    return node2_hit(a, off, s, tcull, tn) | node2_hit(b2, off, s, tcull, tn + 2) << 2;
}
#endif

/* Closest-hit traversal with a fixed stack; needs tb->stack2 <= TRACE_STACK
 * (an entry is pushed only at a node with two inner children, and the
 * entries are siblings of distinct nodes on the current root path). The
 * hit leaf children of a node are tested at the node (the nearer first), then
 * its hit inner children that still pass at the culling distance are visited
 * nearer first, the farther pushed. */
TRACE_INLINE void trav_closest(const trace_bvh *tb, const trace_rs *s,
                               const trace_leaf_consts *lkp, trace_best *b, trace_counters *c)
{
    const trace_leaf_consts lk = *lkp;
    unsigned off[6];
    node2_offsets(s, off);
    trace_near_ent st[TRACE_STACK];
    unsigned sp = 0;
    uint32_t ni = tb->root_ref;
    for (;;) {
        const trace_node2 *n = &tb->n2[ni];
        if (c)
            c->nodes++;
        float tn2[2];
        unsigned mask = (unsigned)node2_hit(n, off, s, b->tcull, tn2);
        uint32_t r0 = n->ref[0], r1 = n->ref[1];
        unsigned leaves = (r0 >> 31) | (r1 >> 31) << 1;
        unsigned lm = mask & leaves, im = mask & ~leaves;
        unsigned f = tn2[1] < tn2[0]; /* the nearer child */
        if (lm) {
            if (lm == 3) {
                trace_leaf(tb, s, &lk, (f ? r1 : r0) & ~TRACE_LEAF, n->cnt[f], b, 0, c);
                if (tn2[1 - f] <= b->tcull)
                    trace_leaf(tb, s, &lk, (f ? r0 : r1) & ~TRACE_LEAF, n->cnt[1 - f], b, 0, c);
            } else {
                unsigned j = lm >> 1;
                trace_leaf(tb, s, &lk, (j ? r1 : r0) & ~TRACE_LEAF, n->cnt[j], b, 0, c);
            }
            /* A hit may have moved the culling distance in front of a sibling:
             * for a box that passed, the slab test at the new distance is
             * tn <= tcull. */
            im &= (unsigned)(tn2[0] <= b->tcull) | (unsigned)(tn2[1] <= b->tcull) << 1;
        }
        if (im == 3) {
            if (f) {
                st[sp].ref = r0;
                st[sp].tn = tn2[0];
                ni = r1;
            } else {
                st[sp].ref = r1;
                st[sp].tn = tn2[1];
                ni = r0;
            }
            sp++;
        } else if (im == 1) {
            ni = r0;
        } else if (im == 2) {
            ni = r1;
        } else if (!trace_pop_near(st, &sp, b->tcull, &ni)) {
            return;
        }
#if defined(__GNUC__)
        /* Keeps GCC from turning the choice into conditional moves: they make
         * the next node's address wait for this node's box test, while a
         * predicted branch lets the loads run ahead (measured 4% on primary
         * rays; the any-hit walk below gets the same effect by pipelining). */
        __asm__ volatile("" ::: "memory");
#endif
    }
}

/* Any-hit traversal with a fixed stack (same bound), children in slot order,
 * software-pipelined one level ahead: a node is entered with the hit mask of
 * its two children already known (computed at its parent, or kept on the
 * stack with it), and while its hit leaves are tested the masks of its two
 * children's children are computed (for both, four slab tests in one SSE
 * operation; a leaf child's lanes test the node itself and are ignored). So
 * the branch that picks the next node depends on no box test in flight and
 * resolves early; mispredicted, it costs a refill instead of a refill plus
 * the box-test latency. Measured on armadillo shadow rays: 1.4x the
 * unpipelined loop. The nodes visited (and counted) are exactly those of the
 * plain walk; only tests of boxes that are then never used are added. */
TRACE_INLINE int trav_any(const trace_bvh *tb, const trace_rs *s, const trace_leaf_consts *lkp,
                          trace_best *b, trace_counters *c)
{
    const trace_leaf_consts lk = *lkp;
    unsigned off[6];
    node2_offsets(s, off);
    const float tcull = b->tcull; /* fixed until the first hit ends the query */
    /* + 1: the unconditional write above the top */
    uint32_t st_ref[TRACE_STACK + 1];
    unsigned char st_mask[TRACE_STACK + 1];
    unsigned sp = 0;
    const trace_node2 *n2 = tb->n2;
    uint32_t ni = tb->root_ref;
    float tn2[2];
    unsigned mn = (unsigned)node2_hit(&n2[ni], off, s, tcull, tn2); /* hit children of ni */
    for (;;) {
        const trace_node2 *n = &n2[ni];
        if (c)
            c->nodes++;
        uint32_t r0 = n->ref[0], r1 = n->ref[1];
        const trace_node2 *a0 = r0 & TRACE_LEAF ? n : &n2[r0];
        const trace_node2 *a1 = r1 & TRACE_LEAF ? n : &n2[r1];
        unsigned mm = (unsigned)node2x2_hit(a0, a1, off, s, tcull); /* the next level */
        unsigned leaves = (r0 >> 31) | (r1 >> 31) << 1;
        unsigned lm = mn & leaves, im = mn & ~leaves;
        if (lm) {
            if ((lm & 1) && trace_leaf(tb, s, &lk, r0 & ~TRACE_LEAF, n->cnt[0], b, 1, c))
                return 1;
            if ((lm & 2) && trace_leaf(tb, s, &lk, r1 & ~TRACE_LEAF, n->cnt[1], b, 1, c))
                return 1;
        }
        st_ref[sp] = r1;
        st_mask[sp] = (unsigned char)(mm >> 2);
        sp += im == 3;
        if (im) {
            unsigned first = im & 1;
            ni = first ? r0 : r1;
            mn = first ? mm & 3 : mm >> 2;
        } else {
            if (!sp)
                return 0;
            sp--;
            ni = st_ref[sp];
            mn = st_mask[sp];
        }
    }
}

/* Which child of n this ray visits first: the one whose box centre comes
 * first along d (recomputed identically on the way down and up). */
static inline int first_child(const trace_node2 *n, const trace_rs *s)
{
    float dot = 0.0f;
    for (int k = 0; k < 3; k++)
        dot += ((n->lo[k][1] + n->hi[k][1]) - (n->lo[k][0] + n->hi[k][0])) * s->d[k];
    return dot < 0.0f;
}

/* Stackless traversal (in the spirit of Hapala et al. 2011): the state is a
 * node and how many of its children were tried; going up uses parent2. */
TRACE_INLINE int trav_stackless(const trace_bvh *tb, const trace_rs *s,
                                const trace_leaf_consts *lkp, trace_best *b, int any_hit,
                                trace_counters *c)
{
    const trace_leaf_consts lk = *lkp;
    unsigned off[6];
    node2_offsets(s, off);
    uint32_t node = tb->root_ref;
    int phase = 0; /* 0: entering, 1: first child done, 2: both done */
    for (;;) {
        const trace_node2 *n = &tb->n2[node];
        if (phase < 2) {
            if (phase == 0 && c)
                c->nodes++;
            int f = first_child(n, s);
            unsigned k = (unsigned)(phase == 0 ? f : 1 - f);
            phase++;
            float tn;
            if (child_hit(n, k, off, s, b->tcull, &tn)) {
                if (n->ref[k] & TRACE_LEAF) {
                    if (trace_leaf(tb, s, &lk, n->ref[k] & ~TRACE_LEAF, n->cnt[k], b, any_hit, c))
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

/* The binary entry points: one query, specialized at compile time (every
 * call site passes constants) on the kind of walk and on counting. */
enum { WALK_CLOSEST, WALK_ANY, WALK_STACKLESS_CLOSEST, WALK_STACKLESS_ANY };

TRACE_INLINE void walk(const trace_bvh *tb, const trace_rs *s, trace_best *b, int kind,
                       trace_counters *c)
{
    if (trace_root_miss(tb, s, b))
        return;
    trace_leaf_consts lk;
    trace_leaf_consts_init(&lk, s);
    if (tb->root_ref & TRACE_LEAF) {
        trace_leaf(tb, s, &lk, tb->root_ref & ~TRACE_LEAF, tb->root_cnt, b,
                   kind == WALK_ANY || kind == WALK_STACKLESS_ANY, c);
        return;
    }
    switch (kind) {
    case WALK_CLOSEST:
        trav_closest(tb, s, &lk, b, c);
        break;
    case WALK_ANY:
        trav_any(tb, s, &lk, b, c);
        break;
    default:
        trav_stackless(tb, s, &lk, b, kind == WALK_STACKLESS_ANY, c);
        break;
    }
}

TRACE_INLINE int query(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c,
                       int any_hit, int stackless)
{
    trace_rs s;
    if (c)
        c->rays++;
    if (!tb->n2 || !trace_rs_init(&s, r))
        return trace_miss(h);
    trace_best b;
    trace_best_init(&b, &s);
    /* the fixed stack holds at most stack2 entries (trace.h) */
    int kind = (stackless || tb->stack2 > TRACE_STACK ? 2 : 0) + (any_hit ? 1 : 0);
    if (c)
        walk(tb, &s, &b, kind, c);
    else
        walk(tb, &s, &b, kind, NULL);
    return trace_best_out(&b, &s, h);
}

int trace_closest(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    return query(tb, r, h, c, 0, 0);
}

int trace_occluded(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c)
{
    return query(tb, r, h, c, 1, 0);
}

int trace_closest_stackless(const trace_bvh *tb, const trace_ray *r, trace_hit *h,
                            trace_counters *c)
{
    return query(tb, r, h, c, 0, 1);
}

int trace_occluded_stackless(const trace_bvh *tb, const trace_ray *r, trace_hit *h,
                             trace_counters *c)
{
    return query(tb, r, h, c, 1, 1);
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
