/* build_median.c - top-down spatial-median builder: split the longest axis
 * of the centroid bounds at its middle; when every centroid falls on one side
 * split at the object median along that axis, and when all centroids coincide
 * split the range in half in its current order. Iterative (explicit stack),
 * depth-first node order, leaves of at most max_leaf triangles. */
#include <stdlib.h>
#include <string.h>

#include "build_internal.h"
#include "err.h"

typedef struct med_task {
    uint32_t b, e, parent;
    float lo[3], hi[3];   /* box of refs [b, e) */
    float clo[3], chi[3]; /* bounds of their lo + hi */
} med_task;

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

int build_median(const mesh_t *m, const build_cfg *cfg, bvh_t *t, char *err, size_t errlen)
{
    const uint32_t n = m->ntris;
    build_ref *refs = build_big_alloc((size_t)n * sizeof *refs);
    build_stack st;
    build_stack_init(&st, sizeof(med_task));
    int rc = BVH_OK;
    if (!refs) {
        rc = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for %u triangle references", n);
        goto out;
    }
    build_refs_init(m, refs);
    med_task task;
    task.b = 0;
    task.e = n;
    task.parent = BVH_NONE;
    build_range_bounds(refs, 0, n, task.lo, task.hi, task.clo, task.chi);
    med_task *slot = build_stack_push(&st);
    if (!slot) {
        rc = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for the build stack");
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
            bvh_node *nd = &t->nodes[ni];
            memcpy(nd->lo, task.lo, sizeof nd->lo);
            memcpy(nd->hi, task.hi, sizeof nd->hi);
            const uint32_t b = task.b, e = task.e, cnt = e - b;
            if (cnt <= cfg->max_leaf) {
                nd->left = b;
                nd->right = BVH_NONE;
                nd->count = cnt;
                break;
            }
            int a = 0;
            float ext[3];
            for (int k = 0; k < 3; k++)
                ext[k] = task.chi[k] - task.clo[k];
            if (ext[1] > ext[a])
                a = 1;
            if (ext[2] > ext[a])
                a = 2;
            uint32_t split;
            if (ext[a] > 0) {
                split = partition_mid(refs, b, e, a, 0.5f * task.clo[a] + 0.5f * task.chi[a]);
                if (split == b || split == e) {
                    split = b + cnt / 2;
                    select_kth(refs, b, e, split, a);
                }
            } else {
                split = b + cnt / 2; /* all centroids coincide */
            }
            med_task L, R;
            build_range_bounds(refs, b, split, L.lo, L.hi, L.clo, L.chi);
            build_range_bounds(refs, split, e, R.lo, R.hi, R.clo, R.chi);
            L.b = b;
            L.e = R.b = split;
            R.e = e;
            R.parent = ni;
            slot = build_stack_push(&st);
            if (!slot) {
                rc = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for the build stack");
                goto out;
            }
            *slot = R;
            uint32_t li = t->nnodes++;
            nd->left = li;
            nd->count = 0;
            t->nodes[li].parent = ni;
            ni = li;
            task = L;
        }
    }
    for (uint32_t i = 0; i < n; i++)
        t->tris[i] = build_ref_id(&refs[i]);
out:
    build_stack_free(&st);
    free(refs);
    return rc;
}
