/* build_sweep.c - full-sweep SAH builder, and the exact sweep for small
 * subtrees that the binned builder uses too (build_small).
 *
 * At every node all n - 1 split positions along each of the three axes, in
 * centroid order, are evaluated. The references are sorted once per axis
 * (stable LSD radix sort on the centroid, ties in triangle order) into three
 * arrays, and the split keeps all three sorted by stable partitions, so the
 * build is O(n log n) for balanced trees and every sweep streams memory.
 * Coincident centroids are split in half. Costs are evaluated in float on
 * extents divided by the node's largest extent (no overflow at any scale). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "build_internal.h"
#include "err.h"

typedef struct mini_task {
    uint32_t b, e, parent;
    float lo[3], hi[3];
} mini_task;

/* Order-preserving map of a float to a signed integer (-0 taken as +0). */
static inline int32_t float_order(float f)
{
    f += 0.0f;
    int32_t i;
    memcpy(&i, &f, sizeof i);
    return i < 0 ? i ^ INT32_MAX : i;
}

/* build_small (build_internal.h): the three centroid orders of the subtree
 * are ranked once (branch-free counting); each split is the best of all
 * positions on all axes and the other two orders are partitioned stably;
 * finally the refs are put in the order the leaves use. Costs are evaluated
 * in float on extents divided by the subtree's largest extent. */
void build_small(bvh_t *t, const build_cfg *cfg, build_ref *refs, uint32_t b0, uint32_t e0,
                 uint32_t ni, const float lo0[3], const float hi0[3])
{
    build_ref *r = refs + b0;
    const uint32_t n = e0 - b0;
    int32_t key[3][BUILD_SMALL];
    uint8_t ord[3][BUILD_SMALL], side[BUILD_SMALL], tmp[BUILD_SMALL];
    float rc[BUILD_SMALL];
    for (int a = 0; a < 3; a++) {
        int32_t *ka = key[a];
        for (uint32_t i = 0; i < n; i++)
            ka[i] = float_order(r[i].lo[a] + r[i].hi[a]);
        /* rank = number of smaller keys, ties by position (stable) */
        for (uint32_t i = 0; i < n; i++) {
            const int32_t ki = ka[i];
            uint32_t rank = 0;
            for (uint32_t j = 0; j < i; j++)
                rank += ka[j] <= ki;
            for (uint32_t j = i + 1; j < n; j++)
                rank += ka[j] < ki;
            ord[a][rank] = (uint8_t)i;
        }
    }
    double unscale;
    const float inv = build_cost_scale(lo0, hi0, &unscale);
    mini_task stack[BUILD_SMALL];
    uint32_t sp = 0;
    mini_task cur;
    cur.b = 0;
    cur.e = n;
    memcpy(cur.lo, lo0, sizeof cur.lo);
    memcpy(cur.hi, hi0, sizeof cur.hi);
    for (;;) {
        build_node_box(t, ni, cur.lo, cur.hi);
        const uint32_t b = cur.b, e = cur.e, cnt = e - b;
        mini_task L, R;
        int leaf = cnt <= 1, ba = 0;
        uint32_t split = b + cnt / 2;
        if (cnt == 2 && cfg->max_leaf < 2) {
            /* single-triangle children: only order 0 matters from here on */
            const build_ref *p = &r[ord[0][b]], *q = &r[ord[0][b + 1]];
            memcpy(L.lo, p->lo, sizeof L.lo);
            memcpy(L.hi, p->hi, sizeof L.hi);
            memcpy(R.lo, q->lo, sizeof R.lo);
            memcpy(R.hi, q->hi, sizeof R.hi);
            ba = -1;
        } else if (!leaf) {
            float best = INFINITY;
            for (int a = 0; a < 3; a++) {
                const uint8_t *o = ord[a];
                if (key[a][o[e - 1]] == key[a][o[b]])
                    continue; /* no extent along this axis */
                build_box x;
                build_box_empty(&x);
                for (uint32_t i = e - 1; i > b; i--) {
                    build_box_grow(&x, r[o[i]].lo, r[o[i]].hi);
                    rc[i - b] = build_half_area(x.lo, x.hi, inv) * (float)(e - i);
                }
                build_box_empty(&x);
                for (uint32_t i = b; i + 1 < e; i++) {
                    build_box_grow(&x, r[o[i]].lo, r[o[i]].hi);
                    float c = build_half_area(x.lo, x.hi, inv) * (float)(i - b + 1) + rc[i + 1 - b];
                    if (c < best) {
                        best = c;
                        ba = a;
                        split = i + 1;
                        memcpy(L.lo, x.lo, sizeof L.lo);
                        memcpy(L.hi, x.hi, sizeof L.hi);
                    }
                }
            }
            /* the right box of the best plane, or both halves when the
             * centroids coincide (halved in order 0: ties keep ref order) */
            const uint8_t *o = ord[ba];
            float lo[4], hi[4];
            if (best == INFINITY) {
                build_empty4(lo, hi);
                for (uint32_t i = b; i < split; i++)
                    build_grow4(lo, hi, r[o[i]].lo, r[o[i]].hi);
                memcpy(L.lo, lo, sizeof L.lo);
                memcpy(L.hi, hi, sizeof L.hi);
            }
            build_empty4(lo, hi);
            for (uint32_t i = split; i < e; i++)
                build_grow4(lo, hi, r[o[i]].lo, r[o[i]].hi);
            memcpy(R.lo, lo, sizeof R.lo);
            memcpy(R.hi, hi, sizeof R.hi);
            double cost = best == INFINITY ? aabb_area(L.lo, L.hi) * (double)(split - b) +
                                                 aabb_area(R.lo, R.hi) * (double)(e - split)
                                           : (double)best * unscale;
            leaf = build_want_leaf(cfg, cnt, aabb_area(cur.lo, cur.hi), cost);
        }
        if (leaf) {
            build_node_leaf(t, ni, b0 + b, cnt);
            if (!sp)
                break;
            cur = stack[--sp];
            ni = build_node_open(t, cur.parent);
            continue;
        }
        if (ba >= 0) {
            for (uint32_t i = b; i < e; i++)
                side[ord[ba][i]] = i < split;
            for (int a = 0; a < 3; a++) {
                if (a == ba)
                    continue;
                uint8_t *o = ord[a];
                uint32_t l = b, k = 0;
                for (uint32_t i = b; i < e; i++) {
                    uint8_t v = o[i], s = side[v];
                    o[l] = v;
                    tmp[k] = v;
                    l += s;
                    k += 1u - s;
                }
                memcpy(o + l, tmp, k);
            }
        }
        R.b = split;
        R.e = e;
        R.parent = ni;
        stack[sp++] = R;
        L.b = b;
        L.e = split;
        ni = build_node_descend(t, ni);
        cur = L;
    }
    build_ref out[BUILD_SMALL];
    for (uint32_t i = 0; i < n; i++)
        out[i] = r[ord[0][i]];
    memcpy(r, out, n * sizeof *r);
}

/* ---- the full-sweep builder ------------------------------------------------ */

typedef struct sw_ctx {
    const build_cfg *cfg;
    build_ref *ord[3];   /* the refs sorted by centroid on each axis; leaves index ord[0] */
    build_ref *tmp;      /* n refs of scratch for the stable partitions */
    float *rc;           /* n: cost right of each position */
    unsigned char *flag; /* per triangle: left of the chosen split */
} sw_ctx;

/* Stable LSD radix sort of ids[0..n) by keys (keys[i] belongs to ids[i]),
 * 8 bits at a time; digits where all keys agree are skipped. The result is
 * left in ids/keys. tid, tkey: scratch of n entries. */
static void radix_sort(uint32_t *ids, uint32_t *keys, uint32_t *tid, uint32_t *tkey, uint32_t n)
{
    uint32_t cnt[4][256];
    memset(cnt, 0, sizeof cnt);
    for (uint32_t i = 0; i < n; i++) {
        uint32_t k = keys[i];
        cnt[0][k & 255]++;
        cnt[1][(k >> 8) & 255]++;
        cnt[2][(k >> 16) & 255]++;
        cnt[3][k >> 24]++;
    }
    uint32_t *si = ids, *sk = keys, *di = tid, *dk = tkey;
    for (int d = 0; d < 4; d++) {
        uint32_t *c = cnt[d], sum = 0;
        int trivial = 0;
        for (int v = 0; v < 256; v++) {
            if (c[v] == n)
                trivial = 1;
            uint32_t x = c[v];
            c[v] = sum;
            sum += x;
        }
        if (trivial)
            continue;
        const int sh = 8 * d;
        for (uint32_t i = 0; i < n; i++) {
            uint32_t o = c[(sk[i] >> sh) & 255]++;
            di[o] = si[i];
            dk[o] = sk[i];
        }
        uint32_t *t = si;
        si = di;
        di = t;
        t = sk;
        sk = dk;
        dk = t;
    }
    if (si != ids)
        memcpy(ids, si, (size_t)n * sizeof *ids);
}

/* Order-preserving map of a float to an unsigned integer (-0 taken as +0). */
static inline uint32_t float_key(float f)
{
    f += 0.0f;
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return (u & 0x80000000u) ? ~u : (u | 0x80000000u);
}

/* build_split_fn: the best of all positions on all three axes (or halves
 * when the centroids coincide), or a leaf where SAH prefers one; on a split
 * the other two orders are partitioned stably so all three stay sorted. */
static int sw_split(void *ctx, const build_task *task, build_task *L, build_task *R)
{
    sw_ctx *x = ctx;
    /* locals, so the compiler knows the arrays apart (restrict) and keeps
     * the best box in registers rather than storing through L */
    build_ref *const ord[3] = {x->ord[0], x->ord[1], x->ord[2]};
    build_ref *restrict tmp = x->tmp;
    float *restrict rc = x->rc;
    unsigned char *restrict flag = x->flag;
    float llo[3], lhi[3];
    const uint32_t b = task->b, e = task->e, cnt = e - b;
    double unscale;
    const float inv = build_cost_scale(task->lo, task->hi, &unscale);
    float best = INFINITY;
    int ba = 0;
    uint32_t split = b + cnt / 2;
    for (int a = 0; a < 3; a++) {
        const build_ref *o = ord[a];
        if (!(o[e - 1].lo[a] + o[e - 1].hi[a] > o[b].lo[a] + o[b].hi[a]))
            continue; /* no extent along this axis */
        float lo[4], hi[4];
        build_empty4(lo, hi);
        for (uint32_t i = e - 1; i > b; i--) {
            build_grow4(lo, hi, o[i].lo, o[i].hi);
            rc[i] = build_half_area(lo, hi, inv) * (float)(e - i);
        }
        build_empty4(lo, hi);
        for (uint32_t i = b; i + 1 < e; i++) {
            build_grow4(lo, hi, o[i].lo, o[i].hi);
            float c = build_half_area(lo, hi, inv) * (float)(i - b + 1) + rc[i + 1];
            if (c < best) {
                best = c;
                ba = a;
                split = i + 1;
                memcpy(llo, lo, sizeof llo);
                memcpy(lhi, hi, sizeof lhi);
            }
        }
    }
    double cost;
    if (best == INFINITY) {
        /* coincident centroids: halve (order 0 keeps triangle order) */
        build_task_split(ord[0], b, split, e, 0, L, R);
        cost = build_child_cost(L, R);
    } else {
        memcpy(L->lo, llo, sizeof L->lo);
        memcpy(L->hi, lhi, sizeof L->hi);
        build_range_bounds(ord[ba], split, e, R->lo, R->hi, NULL, NULL);
        cost = (double)best * unscale;
    }
    if (build_want_leaf(x->cfg, cnt, aabb_area(task->lo, task->hi), cost))
        return 0; /* leaf ranges index order 0, which becomes tris */
    /* Keep the other two orders sorted: stable partition by side. */
    for (uint32_t i = b; i < e; i++)
        flag[build_ref_id(&ord[ba][i])] = i < split;
    for (int a = 0; a < 3; a++) {
        if (a == ba)
            continue;
        build_ref *o = ord[a];
        uint32_t l = b, k = 0;
        for (uint32_t i = b; i < e; i++) {
            build_ref v = o[i];
            uint32_t s = flag[build_ref_id(&v)];
            o[l] = v;
            tmp[k] = v;
            l += s;
            k += 1u - s;
        }
        memcpy(o + l, tmp, (size_t)k * sizeof *tmp);
    }
    L->b = b;
    L->e = R->b = split;
    R->e = e;
    return 1;
}

int build_sah_sweep(const mesh_t *m, const build_cfg *cfg, bvh_t *t, char *err, size_t errlen)
{
    const uint32_t n = m->ntris;
    build_ref *mem = build_big_alloc((size_t)4 * n * sizeof *mem);
    uint32_t *u32 = malloc((size_t)4 * n * sizeof *u32);
    sw_ctx x;
    x.cfg = cfg;
    x.rc = malloc((size_t)n * sizeof *x.rc);
    x.flag = malloc(n);
    int rc;
    if (!mem || !u32 || !x.rc || !x.flag) {
        rc = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for a sweep build of %u triangles",
                        n);
        goto out;
    }
    /* base (triangle order) -> three sorted copies; base then serves as tmp */
    build_ref *base = mem;
    for (int a = 0; a < 3; a++)
        x.ord[a] = mem + (size_t)(a + 1) * n;
    build_refs_init(m, base);
    for (int a = 0; a < 3; a++) {
        uint32_t *ids = u32, *keys = u32 + n, *tid = u32 + 2 * (size_t)n,
                 *tkey = u32 + 3 * (size_t)n;
        for (uint32_t i = 0; i < n; i++) {
            ids[i] = i;
            keys[i] = float_key(base[i].lo[a] + base[i].hi[a]);
        }
        radix_sort(ids, keys, tid, tkey, n);
        for (uint32_t i = 0; i < n; i++)
            x.ord[a][i] = base[ids[i]];
    }
    x.tmp = base;
    build_driver d = {t, cfg, x.ord[0], 1, 0, sw_split, &x};
    rc = build_drive(&d, err, errlen);
out:
    free(mem);
    free(u32);
    free(x.rc);
    free(x.flag);
    return rc;
}
