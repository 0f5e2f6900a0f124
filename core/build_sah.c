/* build_sah.c - binned SAH builder (Wald 2007).
 *
 * A node's centroids are binned on all three axes (bin index by one
 * multiply) and the best of the 3 * (bins - 1) planes is taken; the
 * references are partitioned in place without branches, the children's boxes
 * come from the bins and their centroid bounds from one pass. Subtrees of at
 * most BUILD_SMALL triangles are finished by the exact sweep build_small
 * (cheaper than binning there, and never worse). Coincident centroids are
 * split in half in their current order. */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "build_internal.h"
#include "err.h"

#define MAX_BINS 1024

typedef struct sah_task {
    uint32_t b, e, parent;
    float lo[3], hi[3];   /* box of refs [b, e) */
    float clo[3], chi[3]; /* bounds of lo + hi (ranges over BUILD_SMALL only) */
} sah_task;

typedef struct sah_bin {
    float lo[4], hi[4];
} sah_bin;

typedef struct sah_ctx {
    const build_cfg *cfg;
    bvh_t *t;
    build_ref *refs;
    uint32_t nb;
    sah_bin *bins;  /* 3 axes * nb */
    uint32_t *cnt;  /* as bins */
    float *lcost;   /* 3 * nb: cost left of each plane */
    uint32_t *lcnt; /* 3 * nb: count left of each plane */
} sah_ctx;

/* Bin of centroid value c on an axis with offset off and scale s (the same
 * expression in binning and partitioning, so both agree exactly). */
static inline uint32_t bin_of(float c, float off, float s, float maxf)
{
    float f = (c - off) * s;
    f = f < maxf ? f : maxf;
    return (uint32_t)f;
}

/* Adds refs[b, e) to the bins (bins/cnt: 3 axes of nb bins each). */
static void bin_refs(sah_ctx *x, const sah_task *t, const float off[3], const float scale[3])
{
    const uint32_t nb = x->nb;
    const float maxf = (float)(nb - 1);
    sah_bin *bins = x->bins;
    uint32_t *cnt = x->cnt;
    for (uint32_t i = 0; i < 3 * nb; i++) {
        build_empty4(bins[i].lo, bins[i].hi);
        cnt[i] = 0;
    }
    const build_ref *refs = x->refs;
    const float o0 = off[0], o1 = off[1], o2 = off[2];
    const float s0 = scale[0], s1 = scale[1], s2 = scale[2];
    for (uint32_t i = t->b; i < t->e; i++) {
        const build_ref *r = &refs[i];
        uint32_t k0 = bin_of(r->lo[0] + r->hi[0], o0, s0, maxf);
        uint32_t k1 = nb + bin_of(r->lo[1] + r->hi[1], o1, s1, maxf);
        uint32_t k2 = 2 * nb + bin_of(r->lo[2] + r->hi[2], o2, s2, maxf);
        build_grow4(bins[k0].lo, bins[k0].hi, r->lo, r->hi);
        build_grow4(bins[k1].lo, bins[k1].hi, r->lo, r->hi);
        build_grow4(bins[k2].lo, bins[k2].hi, r->lo, r->hi);
        cnt[k0]++;
        cnt[k1]++;
        cnt[k2]++;
    }
}

/* One step of a sweep over the bins of one axis: grows the box by bin k and
 * returns the normalized half-area times the count so far. */
static inline float sweep_step(float lo[4], float hi[4], uint32_t *c, const sah_bin *bin,
                               uint32_t n, float inv)
{
    build_grow4(lo, hi, bin->lo, bin->hi);
    *c += n;
    float dx = (hi[0] - lo[0]) * inv, dy = (hi[1] - lo[1]) * inv, dz = (hi[2] - lo[2]) * inv;
    return *c ? (dx * dy + dy * dz + dz * dx) * (float)*c : 0.0f;
}

/* Bins refs[b, e) on all three axes and returns the best plane's
 * unnormalized child cost SA_L n_L + SA_R n_R with its axis and first right
 * bin, or INFINITY when no plane has triangles on both sides. The three
 * axes are swept side by side (independent chains); an axis without
 * centroid extent has every triangle in bin 0 and so offers no plane. */
static double bin_split(sah_ctx *x, const sah_task *t, float off[3], float scale[3], int *axis,
                        uint32_t *split)
{
    const uint32_t nb = x->nb;
    for (int a = 0; a < 3; a++) {
        float ext = t->chi[a] - t->clo[a];
        float s = (float)nb / ext;
        off[a] = t->clo[a];
        scale[a] = ext > 0 && isfinite(s) ? s : 0.0f;
    }
    bin_refs(x, t, off, scale);
    /* Costs in float on extents normalized by the node's largest extent
     * (no overflow for any coordinate range; areas are at most 3 * n). */
    float ext = 0;
    for (int k = 0; k < 3; k++) {
        float d = t->hi[k] - t->lo[k];
        ext = d > ext ? d : ext;
    }
    const int norm = ext > 0 && isfinite(1.0f / ext);
    const float inv = norm ? 1.0f / ext : 1.0f;
    const sah_bin *b0 = x->bins, *b1 = b0 + nb, *b2 = b1 + nb;
    const uint32_t *n0 = x->cnt, *n1 = n0 + nb, *n2 = n1 + nb;
    float *lc0 = x->lcost, *lc1 = lc0 + nb, *lc2 = lc1 + nb;
    uint32_t *ln0 = x->lcnt, *ln1 = ln0 + nb, *ln2 = ln1 + nb;
    float lo0[4], hi0[4], lo1[4], hi1[4], lo2[4], hi2[4];
    uint32_t c0 = 0, c1 = 0, c2 = 0;
    build_empty4(lo0, hi0);
    build_empty4(lo1, hi1);
    build_empty4(lo2, hi2);
    for (uint32_t i = 0; i + 1 < nb; i++) {
        lc0[i] = sweep_step(lo0, hi0, &c0, &b0[i], n0[i], inv);
        lc1[i] = sweep_step(lo1, hi1, &c1, &b1[i], n1[i], inv);
        lc2[i] = sweep_step(lo2, hi2, &c2, &b2[i], n2[i], inv);
        ln0[i] = c0;
        ln1[i] = c1;
        ln2[i] = c2;
    }
    build_empty4(lo0, hi0);
    build_empty4(lo1, hi1);
    build_empty4(lo2, hi2);
    c0 = c1 = c2 = 0;
    float best = INFINITY;
    for (uint32_t i = nb - 1; i > 0; i--) {
        float r0 = sweep_step(lo0, hi0, &c0, &b0[i], n0[i], inv);
        float r1 = sweep_step(lo1, hi1, &c1, &b1[i], n1[i], inv);
        float r2 = sweep_step(lo2, hi2, &c2, &b2[i], n2[i], inv);
        float s0 = c0 && ln0[i - 1] ? r0 + lc0[i - 1] : INFINITY;
        float s1 = c1 && ln1[i - 1] ? r1 + lc1[i - 1] : INFINITY;
        float s2 = c2 && ln2[i - 1] ? r2 + lc2[i - 1] : INFINITY;
        /* ties: lower axis, then (as the sweep goes down) the lower plane */
        if (s0 <= best && s0 <= s1 && s0 <= s2 && s0 < INFINITY) {
            best = s0;
            *axis = 0;
            *split = i;
        } else if (s1 <= best && s1 <= s2 && s1 < INFINITY) {
            best = s1;
            *axis = 1;
            *split = i;
        } else if (s2 <= best && s2 < INFINITY) {
            best = s2;
            *axis = 2;
            *split = i;
        }
    }
    if (best == INFINITY)
        return INFINITY;
    double e = norm ? (double)ext : 1.0;
    return 2.0 * (double)best * e * e;
}

/* Partitions refs[b, e) by bin < split on axis a, branch-free (each element
 * is swapped with the first right-side one); returns the first right index. */
static uint32_t partition_bins(sah_ctx *x, const sah_task *t, int a, float off, float scale,
                               uint32_t split)
{
    const float maxf = (float)(x->nb - 1);
    build_ref *refs = x->refs;
    uint32_t j = t->b;
    for (uint32_t i = t->b; i < t->e; i++) {
        build_ref r = refs[i];
        uint32_t left = bin_of(r.lo[a] + r.hi[a], off, scale, maxf) < split;
        refs[i] = refs[j];
        refs[j] = r;
        j += left;
    }
    return j;
}

/* Splits a large range (more than BUILD_SMALL refs): binned, or in half when the
 * centroids coincide or no plane separates. Fills L and R (with centroid
 * bounds) and returns the unnormalized child cost. */
static double split_large(sah_ctx *x, const sah_task *t, sah_task *L, sah_task *R)
{
    int same = t->clo[0] == t->chi[0] && t->clo[1] == t->chi[1] && t->clo[2] == t->chi[2];
    if (!same) {
        float off[3], scale[3];
        int a = 0;
        uint32_t sb = 0;
        double cost = bin_split(x, t, off, scale, &a, &sb);
        if (cost < INFINITY) {
            uint32_t mid = partition_bins(x, t, a, off[a], scale[a], sb);
            build_cent_bounds(x->refs, t->b, mid, L->clo, L->chi);
            build_cent_bounds(x->refs, mid, t->e, R->clo, R->chi);
            const sah_bin *ab = x->bins + (size_t)a * x->nb;
            float llo[4], lhi[4], rlo[4], rhi[4];
            build_empty4(llo, lhi);
            build_empty4(rlo, rhi);
            for (uint32_t i = 0; i < sb; i++)
                build_grow4(llo, lhi, ab[i].lo, ab[i].hi);
            for (uint32_t i = sb; i < x->nb; i++)
                build_grow4(rlo, rhi, ab[i].lo, ab[i].hi);
            memcpy(L->lo, llo, sizeof L->lo);
            memcpy(L->hi, lhi, sizeof L->hi);
            memcpy(R->lo, rlo, sizeof R->lo);
            memcpy(R->hi, rhi, sizeof R->hi);
            L->b = t->b;
            L->e = R->b = mid;
            R->e = t->e;
            return cost;
        }
    }
    uint32_t mid = t->b + (t->e - t->b) / 2;
    build_range_bounds(x->refs, t->b, mid, L->lo, L->hi, L->clo, L->chi);
    build_range_bounds(x->refs, mid, t->e, R->lo, R->hi, R->clo, R->chi);
    L->b = t->b;
    L->e = R->b = mid;
    R->e = t->e;
    return build_area(L->lo, L->hi) * (double)(mid - t->b) +
           build_area(R->lo, R->hi) * (double)(t->e - mid);
}

int build_sah_binned(const mesh_t *m, const build_cfg *cfg, bvh_t *t, char *err, size_t errlen)
{
    uint32_t n = m->ntris;
    sah_ctx x;
    memset(&x, 0, sizeof x);
    x.cfg = cfg;
    x.t = t;
    x.nb = cfg->bins < MAX_BINS ? cfg->bins : MAX_BINS;
    x.refs = build_big_alloc((size_t)n * sizeof *x.refs);
    x.bins = malloc((size_t)3 * x.nb * sizeof *x.bins);
    x.cnt = malloc((size_t)3 * x.nb * sizeof *x.cnt);
    x.lcost = malloc((size_t)3 * x.nb * sizeof *x.lcost);
    x.lcnt = malloc((size_t)3 * x.nb * sizeof *x.lcnt);
    build_stack st;
    build_stack_init(&st, sizeof(sah_task));
    int rc = BVH_OK;
    if (!x.refs || !x.bins || !x.cnt || !x.lcost || !x.lcnt) {
        rc = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for %u triangle references", n);
        goto out;
    }
    build_refs_init(m, x.refs);
    sah_task task;
    build_range_bounds(x.refs, 0, n, task.lo, task.hi, task.clo, task.chi);
    task.b = 0;
    task.e = n;
    task.parent = BVH_NONE;
    sah_task *slot = build_stack_push(&st);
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
            uint32_t cnt = task.e - task.b;
            if (cnt <= BUILD_SMALL) {
                build_small(t, cfg, x.refs, task.b, task.e, ni, task.lo, task.hi);
                break;
            }
            bvh_node *nd = &t->nodes[ni];
            memcpy(nd->lo, task.lo, sizeof nd->lo);
            memcpy(nd->hi, task.hi, sizeof nd->hi);
            sah_task L, R;
            double cost = split_large(&x, &task, &L, &R);
            if (build_want_leaf(cfg, cnt, build_area(task.lo, task.hi), cost)) {
                nd->left = task.b;
                nd->right = BVH_NONE;
                nd->count = cnt;
                break;
            }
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
        t->tris[i] = build_ref_id(&x.refs[i]);
out:
    build_stack_free(&st);
    free(x.refs);
    free(x.bins);
    free(x.cnt);
    free(x.lcost);
    free(x.lcnt);
    return rc;
}

