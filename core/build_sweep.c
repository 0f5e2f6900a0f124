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
#include <float.h>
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
    float ext = 0;
    for (int k = 0; k < 3; k++) {
        float d = hi0[k] - lo0[k];
        ext = d > ext ? d : ext;
    }
    const int norm = ext > 0 && isfinite(1.0f / ext);
    const float inv = norm ? 1.0f / ext : 1.0f;
    const double unscale = norm ? 2.0 * (double)ext * ext : 2.0;
    mini_task stack[BUILD_SMALL];
    uint32_t sp = 0;
    mini_task cur;
    cur.b = 0;
    cur.e = n;
    memcpy(cur.lo, lo0, sizeof cur.lo);
    memcpy(cur.hi, hi0, sizeof cur.hi);
    for (;;) {
        bvh_node *nd = &t->nodes[ni];
        memcpy(nd->lo, cur.lo, sizeof nd->lo);
        memcpy(nd->hi, cur.hi, sizeof nd->hi);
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
                float l0 = FLT_MAX, l1 = FLT_MAX, l2 = FLT_MAX;
                float h0 = -FLT_MAX, h1 = -FLT_MAX, h2 = -FLT_MAX;
                for (uint32_t i = e - 1; i > b; i--) {
                    const build_ref *p = &r[o[i]];
                    l0 = p->lo[0] < l0 ? p->lo[0] : l0;
                    l1 = p->lo[1] < l1 ? p->lo[1] : l1;
                    l2 = p->lo[2] < l2 ? p->lo[2] : l2;
                    h0 = p->hi[0] > h0 ? p->hi[0] : h0;
                    h1 = p->hi[1] > h1 ? p->hi[1] : h1;
                    h2 = p->hi[2] > h2 ? p->hi[2] : h2;
                    float dx = (h0 - l0) * inv, dy = (h1 - l1) * inv, dz = (h2 - l2) * inv;
                    rc[i - b] = (dx * dy + dy * dz + dz * dx) * (float)(e - i);
                }
                l0 = l1 = l2 = FLT_MAX;
                h0 = h1 = h2 = -FLT_MAX;
                for (uint32_t i = b; i + 1 < e; i++) {
                    const build_ref *p = &r[o[i]];
                    l0 = p->lo[0] < l0 ? p->lo[0] : l0;
                    l1 = p->lo[1] < l1 ? p->lo[1] : l1;
                    l2 = p->lo[2] < l2 ? p->lo[2] : l2;
                    h0 = p->hi[0] > h0 ? p->hi[0] : h0;
                    h1 = p->hi[1] > h1 ? p->hi[1] : h1;
                    h2 = p->hi[2] > h2 ? p->hi[2] : h2;
                    float dx = (h0 - l0) * inv, dy = (h1 - l1) * inv, dz = (h2 - l2) * inv;
                    float c = (dx * dy + dy * dz + dz * dx) * (float)(i - b + 1) + rc[i + 1 - b];
                    if (c < best) {
                        best = c;
                        ba = a;
                        split = i + 1;
                        L.lo[0] = l0;
                        L.lo[1] = l1;
                        L.lo[2] = l2;
                        L.hi[0] = h0;
                        L.hi[1] = h1;
                        L.hi[2] = h2;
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
            double cost = best == INFINITY ? build_area(L.lo, L.hi) * (double)(split - b) +
                                                 build_area(R.lo, R.hi) * (double)(e - split)
                                           : (double)best * unscale;
            leaf = build_want_leaf(cfg, cnt, build_area(cur.lo, cur.hi), cost);
        }
        if (leaf) {
            nd->left = b0 + b;
            nd->right = BVH_NONE;
            nd->count = cnt;
            if (!sp)
                break;
            cur = stack[--sp];
            ni = t->nnodes++;
            t->nodes[ni].parent = cur.parent;
            t->nodes[cur.parent].right = ni;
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
        uint32_t li = t->nnodes++;
        nd->left = li;
        nd->count = 0;
        t->nodes[li].parent = ni;
        ni = li;
        cur = L;
    }
    build_ref out[BUILD_SMALL];
    for (uint32_t i = 0; i < n; i++)
        out[i] = r[ord[0][i]];
    memcpy(r, out, n * sizeof *r);
}

/* ---- the full-sweep builder ------------------------------------------------ */

typedef struct sw_task {
    uint32_t b, e, parent;
    float lo[3], hi[3];
} sw_task;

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

int build_sah_sweep(const mesh_t *m, const build_cfg *cfg, bvh_t *t, char *err, size_t errlen)
{
    const uint32_t n = m->ntris;
    build_ref *mem = build_big_alloc((size_t)4 * n * sizeof *mem);
    uint32_t *u32 = malloc((size_t)4 * n * sizeof *u32);
    float *rc = malloc((size_t)n * sizeof *rc);
    unsigned char *flag = malloc(n);
    build_stack st;
    build_stack_init(&st, sizeof(sw_task));
    int rc_ = BVH_OK;
    if (!mem || !u32 || !rc || !flag) {
        rc_ = bvh_seterr(err, errlen, BVH_ENOMEM,
                         "out of memory for a sweep build of %u triangles", n);
        goto out;
    }
    /* base (triangle order) -> three sorted copies; base then serves as tmp */
    build_ref *base = mem, *ord[3] = {mem + n, mem + 2 * (size_t)n, mem + 3 * (size_t)n};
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
            ord[a][i] = base[ids[i]];
    }
    build_ref *tmp = base;

    sw_task task;
    task.b = 0;
    task.e = n;
    task.parent = BVH_NONE;
    build_range_bounds(ord[0], 0, n, task.lo, task.hi, NULL, NULL);
    sw_task *slot = build_stack_push(&st);
    if (!slot) {
        rc_ = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for the build stack");
        goto out;
    }
    *slot = task;
    t->nnodes = 0;
    while (build_stack_pop(&st, &task)) {
        uint32_t ni = t->nnodes++;
        t->nodes[ni].parent = task.parent;
        if (task.parent == BVH_NONE)
            t->root = ni;
        else
            t->nodes[task.parent].right = ni;
        for (;;) {
            const uint32_t b = task.b, e = task.e, cnt = e - b;
            if (cnt <= BUILD_SMALL) {
                build_small(t, cfg, ord[0], b, e, ni, task.lo, task.hi);
                break;
            }
            bvh_node *nd = &t->nodes[ni];
            memcpy(nd->lo, task.lo, sizeof nd->lo);
            memcpy(nd->hi, task.hi, sizeof nd->hi);
            float ext = 0;
            for (int k = 0; k < 3; k++) {
                float d = task.hi[k] - task.lo[k];
                ext = d > ext ? d : ext;
            }
            const int norm = ext > 0 && isfinite(1.0f / ext);
            const float inv = norm ? 1.0f / ext : 1.0f;
            sw_task L, R;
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
                    float dx = (hi[0] - lo[0]) * inv, dy = (hi[1] - lo[1]) * inv,
                          dz = (hi[2] - lo[2]) * inv;
                    rc[i] = (dx * dy + dy * dz + dz * dx) * (float)(e - i);
                }
                build_empty4(lo, hi);
                for (uint32_t i = b; i + 1 < e; i++) {
                    build_grow4(lo, hi, o[i].lo, o[i].hi);
                    float dx = (hi[0] - lo[0]) * inv, dy = (hi[1] - lo[1]) * inv,
                          dz = (hi[2] - lo[2]) * inv;
                    float c = (dx * dy + dy * dz + dz * dx) * (float)(i - b + 1) + rc[i + 1];
                    if (c < best) {
                        best = c;
                        ba = a;
                        split = i + 1;
                        memcpy(L.lo, lo, sizeof L.lo);
                        memcpy(L.hi, hi, sizeof L.hi);
                    }
                }
            }
            double cost;
            if (best == INFINITY) {
                /* coincident centroids: halve (order 0 keeps triangle order) */
                build_range_bounds(ord[0], b, split, L.lo, L.hi, NULL, NULL);
                build_range_bounds(ord[0], split, e, R.lo, R.hi, NULL, NULL);
                cost = build_area(L.lo, L.hi) * (double)(split - b) +
                       build_area(R.lo, R.hi) * (double)(e - split);
            } else {
                build_range_bounds(ord[ba], split, e, R.lo, R.hi, NULL, NULL);
                cost = (double)best * (norm ? 2.0 * (double)ext * ext : 2.0);
            }
            if (build_want_leaf(cfg, cnt, build_area(task.lo, task.hi), cost)) {
                nd->left = b;
                nd->right = BVH_NONE;
                nd->count = cnt;
                /* leaf ranges index order 0, which becomes tris */
                break;
            }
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
            R.b = split;
            R.e = e;
            R.parent = ni;
            slot = build_stack_push(&st);
            if (!slot) {
                rc_ = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for the build stack");
                goto out;
            }
            *slot = R;
            uint32_t li = t->nnodes++;
            nd->left = li;
            nd->count = 0;
            t->nodes[li].parent = ni;
            ni = li;
            task.b = b;
            task.e = split;
            memcpy(task.lo, L.lo, sizeof task.lo);
            memcpy(task.hi, L.hi, sizeof task.hi);
        }
    }
    for (uint32_t i = 0; i < n; i++)
        t->tris[i] = build_ref_id(&ord[0][i]);
out:
    build_stack_free(&st);
    free(mem);
    free(u32);
    free(rc);
    free(flag);
    return rc_;
}
