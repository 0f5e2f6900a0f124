/* trace_common.h - internal to the tracer: the running best hit (shared by
 * every traversal), the leaf loop of the binary ones (trace.c), and what the
 * wide ones share (pack lanes, the any-hit stack, node plane offsets).
 *
 * Why every traversal returns the same hit: a triangle X is accepted when the
 * watertight test gives 0 <= t_X <= tmax and the slab test of X's own
 * bounding box passes with culling distance t_X * TRACE_CULL; the answer is
 * the accepted triangle with the smallest (t, mesh index). A traversal skips
 * a box only when the same slab test fails at its current culling distance
 * best_t * TRACE_CULL >= t_X * TRACE_CULL for the winner X. The slab test is
 * monotonic in the box and in the culling distance, and every box on the way
 * to X contains X's own box, so every traversal, in any order and over any
 * layout whose boxes contain their triangles, reaches X; and X is the same
 * whichever other triangles were tested. The triangle test and the slab test
 * compute the same IEEE operations in scalar and SIMD code. (The slab test's
 * culling distance enters only as one more candidate of the far minimum, so
 * the monotonicity holds.) */
#ifndef BVH_TRACE_COMMON_H
#define BVH_TRACE_COMMON_H

#include <math.h>
#include <stdint.h>

#include "trace.h"
#include "trace_box.h"
#include "trace_tri.h"

typedef struct trace_best {
    float t, u, v;
    uint32_t tri;  /* UINT32_MAX while nothing is accepted */
    float tcull;   /* t * TRACE_CULL */
} trace_best;

static inline void trace_best_init(trace_best *b, const trace_rs *s)
{
    b->t = s->tmax;
    b->u = b->v = 0.0f;
    b->tri = UINT32_MAX;
    b->tcull = s->tmax * TRACE_CULL;
}

/* Offers triangle id hit at t <= b->t with barycentrics u, w, whose own box
 * has passed the slab test at t * TRACE_CULL; returns 1 when it becomes the
 * best hit. */
TRACE_INLINE int trace_offer_boxed(uint32_t id, float t, float u, float w, trace_best *b)
{
    if (!(t < b->t || id < b->tri))
        return 0;
    b->t = t;
    b->u = u;
    b->v = w;
    b->tri = id;
    b->tcull = t * TRACE_CULL;
    return 1;
}

/* Offers triangle id (record r) hit at t <= b->t with barycentrics u, w;
 * returns 1 when it becomes the best hit. */
TRACE_INLINE int trace_offer(const trace_rs *s, const float *r, uint32_t id, float t, float u,
                             float w, trace_best *b)
{
    if (!(t < b->t || id < b->tri))
        return 0;
    if (!trace_tri_box_hit(r, s, t * TRACE_CULL))
        return 0;
    b->t = t;
    b->u = u;
    b->v = w;
    b->tri = id;
    b->tcull = t * TRACE_CULL;
    return 1;
}

/* The triangle test of the binary traversals: trace_tri_hit1 (SSE) when
 * the compiler targets SSE2, trace_tri_hit otherwise. */
#ifdef TRACE_TRI_SSE
typedef trace_tri1_consts trace_leaf_consts;
#define trace_leaf_consts_init trace_tri1_init
#define TRACE_LEAF_TRI(s, k, r, tlim, t, u, w) trace_tri_hit1(s, k, r, tlim, t, u, w)
#else
typedef int trace_leaf_consts;
static inline void trace_leaf_consts_init(trace_leaf_consts *k, const trace_rs *s)
{
    (void)s;
    *k = 0;
}
#define TRACE_LEAF_TRI(s, k, r, tlim, t, u, w) ((void)(k), trace_tri_hit(s, r, tlim, t, u, w))
#endif

/* Tests the cnt stored triangles (tv, tid) from first. Returns 1 when
 * any_hit and a triangle was accepted. */
TRACE_INLINE int trace_leaf(const trace_bvh *tb, const trace_rs *s, const trace_leaf_consts *k,
                            uint32_t first, uint32_t cnt, trace_best *b, int any_hit,
                            trace_counters *c)
{
    const float *r = tb->tv + TRACE_TRI_FLOATS * (size_t)first;
    for (uint32_t i = 0; i < cnt; i++, r += TRACE_TRI_FLOATS) {
        float t, u, w;
        if (c)
            c->tris++;
        if (TRACE_LEAF_TRI(s, k, r, b->t, &t, &u, &w) &&
            trace_offer(s, r, tb->tid[first + i], t, u, w, b) && any_hit)
            return 1;
    }
    return 0;
}

/* --- shared by the wide traversals (trace_pack4.h, trace_wide.c, trace_wide8.c) --- */

/* The index of the lowest set bit of a non-zero mask. */
static inline int trace_lowest(unsigned mask)
{
#if defined(__GNUC__)
    return __builtin_ctz(mask);
#else
    int j = 0;
    while (!(mask >> j & 1))
        j++;
    return j;
#endif
}

/* Lane l of a triangle pack of `lanes` lanes (trace_tri4 or trace_tri8,
 * v[vertex][axis][lane] from v0) as a stored-triangle record. */
static inline void trace_pack_lane(const float *v0, unsigned lanes, unsigned l,
                                   float r[TRACE_TRI_FLOATS])
{
    for (unsigned a = 0; a < 3; a++) {
        for (unsigned j = 0; j < 3; j++)
            r[4 * a + j] = v0[(3 * j + a) * lanes + l];
        r[4 * a + 3] = 0.0f;
    }
}

/* After a pack test: offers the lanes in `bits` (accepted by the SIMD test,
 * their own boxes' slab test included, t, u, w in ts, us, ws) and those in
 * `zbits` (an edge function exactly 0: retested by trace_tri_hit for its
 * double-precision recomputation, then by trace_offer), in lane order.
 * Returns 1 when any_hit and a triangle was accepted. */
TRACE_INLINE int trace_pack_offer(const trace_rs *s, const float *v0, const uint32_t *id,
                                  unsigned lanes, unsigned bits, unsigned zbits, const float *ts,
                                  const float *us, const float *ws, trace_best *b, int any_hit)
{
    for (unsigned todo = bits | zbits; todo; todo &= todo - 1) {
        unsigned l = (unsigned)trace_lowest(todo);
        float v[TRACE_TRI_FLOATS], tt, u, w;
        if (bits >> l & 1) {
            tt = ts[l] + 0.0f; /* -0 -> +0 */
            if (tt <= b->t && trace_offer_boxed(id[l], tt, us[l], ws[l], b) && any_hit)
                return 1;
            continue;
        }
        trace_pack_lane(v0, lanes, l, v);
        if (trace_tri_hit(s, v, b->t, &tt, &u, &w) && trace_offer(s, v, id[l], tt, u, w, b) &&
            any_hit)
            return 1;
    }
    return 0;
}

/* The any-hit walks of the wide trees keep (node, children still to visit)
 * pairs, at most one per level. trace_any_next picks the next child: the
 * lowest bit of *mask, refilling node and mask from the stack when *mask is
 * empty; returns 0 when the walk is over. */
typedef struct trace_any_ent {
    uint32_t node, mask;
} trace_any_ent;

TRACE_INLINE int trace_any_next(const trace_any_ent *st, unsigned *sp, uint32_t *ni,
                                unsigned *mask, unsigned *slot)
{
    if (!*mask) {
        if (!*sp)
            return 0;
        --*sp;
        *ni = st[*sp].node;
        *mask = st[*sp].mask;
    }
    *slot = (unsigned)trace_lowest(*mask);
    *mask &= *mask - 1;
    return 1;
}

/* Going down to inner child ref of node *ni: the node is kept on the stack
 * while it has children left (written unconditionally: the stack needs one
 * spare entry). */
TRACE_INLINE void trace_any_down(trace_any_ent *st, unsigned *sp, uint32_t *ni, unsigned mask,
                                 uint32_t ref)
{
    st[*sp].node = *ni;
    st[*sp].mask = mask;
    *sp += mask != 0;
    *ni = ref;
}

/* The per-ray values of the wide slab tests: the float offsets of the near
 * and far planes (x, y, z) inside a wide node of `width` lanes (lo at 0, hi
 * at 3 * width), by the signs of the ray's direction. */
typedef struct trace_wide_off {
    unsigned nx, ny, nz, fx, fy, fz;
} trace_wide_off;

static inline trace_wide_off trace_wide_offsets(const trace_rs *s, unsigned width)
{
    trace_wide_off o;
    const unsigned hi = 3 * width;
    o.nx = s->neg[0] ? hi : 0, o.ny = (s->neg[1] ? hi : 0) + width;
    o.nz = (s->neg[2] ? hi : 0) + 2 * width;
    o.fx = s->neg[0] ? 0 : hi, o.fy = (s->neg[1] ? 0 : hi) + width;
    o.fz = (s->neg[2] ? 0 : hi) + 2 * width;
    return o;
}

/* The hit children in mask (a bit per slot, `width` slots) ordered by entry
 * distance tn, nearest first, ties in slot order (insertion sort): writes
 * their slots to ks, returns how many. Width is a constant at every call:
 * four slots are scanned in a fixed loop the compiler unrolls, more by
 * their set bits (each measured the faster there; the 8-wide walk now sorts
 * with a network instead, trace_wide8.c sort8_keys). */
TRACE_INLINE int trace_order_hits(unsigned mask, const float *tn, int *ks, int width)
{
    int m = 0;
    for (int j = 0; width <= 4 ? j < width : mask != 0; j++) {
        if (width > 4) {
            j = trace_lowest(mask);
            mask &= mask - 1;
        } else if (!(mask >> j & 1)) {
            continue;
        }
        int i = m++;
        while (i > 0 && tn[ks[i - 1]] > tn[j]) {
            ks[i] = ks[i - 1];
            i--;
        }
        ks[i] = j;
    }
    return m;
}

/* The closest-hit stacks hold a node and its entry distance; an entry is
 * skipped when a hit has moved the culling distance in front of it (for a
 * box that passed, the slab test at the new distance is tn <= tcull).
 * trace_pop_near pops until an entry passes; returns 0 when none is left. */
typedef struct trace_near_ent {
    uint32_t ref;
    float tn;
} trace_near_ent;

TRACE_INLINE int trace_pop_near(const trace_near_ent *st, unsigned *sp, float tcull, uint32_t *ref)
{
    while (*sp) {
        --*sp;
        if (st[*sp].tn <= tcull) {
            *ref = st[*sp].ref;
            return 1;
        }
    }
    return 0;
}

/* 1 when the ray misses the whole tree's box (every traversal starts here). */
static inline int trace_root_miss(const trace_bvh *tb, const trace_rs *s, const trace_best *b)
{
    float tn;
    return !trace_box_hit(tb->root_box, s, b->tcull, &tn);
}

/* Writes the answer in the caller's units; returns 1 on a hit. */
static inline int trace_best_out(const trace_best *b, const trace_rs *s, trace_hit *h)
{
    int hit = b->tri != UINT32_MAX;
    if (h) {
        h->tri = b->tri;
        h->t = hit ? (s->texp ? ldexpf(b->t, s->texp) : b->t) : INFINITY;
        h->u = hit ? b->u : 0.0f;
        h->v = hit ? b->v : 0.0f;
    }
    return hit;
}

static inline int trace_miss(trace_hit *h)
{
    if (h) {
        h->tri = UINT32_MAX;
        h->t = INFINITY;
        h->u = h->v = 0.0f;
    }
    return 0;
}

#endif
