/* build_median.c - top-down spatial-median builder: split the longest axis
 * of the centroid bounds at its middle; when every centroid falls on one side
 * split at the object median along that axis, and when all centroids coincide
 * split the range in half in its current order. Leaves of at most max_leaf
 * triangles; the tree itself is built by build_drive. */
#include <stdlib.h>
#include <string.h>

#include "build_internal.h"
#include "err.h"

/* Total order along axis a: centroid, then triangle index. */
static inline int ref_less(const build_ref *p, const build_ref *q, int a)
{
    float kp = p->lo[a] + p->hi[a], kq = q->lo[a] + q->hi[a];
    return kp < kq || (kp == kq && build_ref_id(p) < build_ref_id(q));
}

static inline void ref_swap(build_ref *r, uint32_t i, uint32_t j)
{
    build_ref t = r[i];
    r[i] = r[j];
    r[j] = t;
}

/* Rearranges r[b..e) so that r[k] has rank k - b under ref_less, smaller
 * ones before it and larger ones after (quickselect, median-of-three pivot;
 * all keys are distinct). */
static void select_kth(build_ref *r, uint32_t b, uint32_t e, uint32_t k, int a)
{
    uint32_t lo = b, hi = e - 1;
    while (hi > lo) {
        uint32_t mid = lo + (hi - lo) / 2;
        if (ref_less(&r[mid], &r[lo], a))
            ref_swap(r, mid, lo);
        if (ref_less(&r[hi], &r[mid], a)) {
            ref_swap(r, mid, hi);
            if (ref_less(&r[mid], &r[lo], a))
                ref_swap(r, mid, lo);
        }
        const build_ref pivot = r[mid];
        uint32_t i = lo, j = hi;
        while (i <= j) {
            while (ref_less(&r[i], &pivot, a))
                i++;
            while (ref_less(&pivot, &r[j], a))
                j--;
            if (i <= j) {
                ref_swap(r, i, j);
                i++;
                if (j == 0)
                    break;
                j--;
            }
        }
        /* now [lo, j] <= pivot <= [i, hi] with j < i */
        if (k <= j)
            hi = j;
        else if (k >= i)
            lo = i;
        else
            return;
    }
}

/* Partitions r[b, e) by lo[a] + hi[a] < mid without branches; returns the
 * first right index. */
static uint32_t partition_mid(build_ref *r, uint32_t b, uint32_t e, int a, float mid)
{
    uint32_t j = b;
    for (uint32_t i = b; i < e; i++) {
        build_ref v = r[i];
        uint32_t left = v.lo[a] + v.hi[a] < mid;
        r[i] = r[j];
        r[j] = v;
        j += left;
    }
    return j;
}

typedef struct med_ctx {
    const build_cfg *cfg;
    build_ref *refs;
} med_ctx;

/* build_split_fn: a leaf at max_leaf refs or fewer, else the split above. */
static int med_split(void *ctx, const build_task *task, build_task *L, build_task *R)
{
    const med_ctx *x = ctx;
    build_ref *refs = x->refs;
    const uint32_t b = task->b, e = task->e, cnt = e - b;
    if (cnt <= x->cfg->max_leaf)
        return 0;
    int a = 0;
    float ext[3];
    for (int k = 0; k < 3; k++)
        ext[k] = task->chi[k] - task->clo[k];
    if (ext[1] > ext[a])
        a = 1;
    if (ext[2] > ext[a])
        a = 2;
    uint32_t split;
    if (ext[a] > 0) {
        split = partition_mid(refs, b, e, a, 0.5f * task->clo[a] + 0.5f * task->chi[a]);
        if (split == b || split == e) {
            split = b + cnt / 2;
            select_kth(refs, b, e, split, a);
        }
    } else {
        split = b + cnt / 2; /* all centroids coincide */
    }
    build_task_split(refs, b, split, e, 1, L, R);
    return 1;
}

int build_median(const mesh_t *m, const build_cfg *cfg, bvh_t *t, char *err, size_t errlen)
{
    const uint32_t n = m->ntris;
    med_ctx x;
    x.cfg = cfg;
    x.refs = build_big_alloc((size_t)n * sizeof *x.refs);
    if (!x.refs)
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for %u triangle references", n);
    build_refs_init(m, x.refs);
    build_driver d = {t, cfg, x.refs, 0, 1, med_split, &x};
    int rc = build_drive(&d, err, errlen);
    free(x.refs);
    return rc;
}
