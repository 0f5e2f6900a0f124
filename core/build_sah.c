/* build_sah.c - binned SAH builder (Wald 2007).
 *
 * A node's centroids are binned on all three axes (bin index by one
 * multiply) and the best of the 3 * (bins - 1) planes is taken; the
 * references are partitioned in place without branches, the children's boxes
 * come from the bins and their centroid bounds from one pass. Subtrees of at
 * most BUILD_SMALL triangles are finished by the exact sweep build_small
 * (cheaper than binning there, and never worse). Coincident centroids are
 * split in half in their current order. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "build_internal.h"
#include "err.h"

#define MAX_BINS 1024

typedef struct sah_bin {
    float lo[4], hi[4];
} sah_bin;

typedef struct sah_ctx {
    const build_cfg *cfg;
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
static void bin_refs(sah_ctx *x, const build_task *t, const float off[3], const float scale[3])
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
    const uint32_t b = t->b, e = t->e; /* locals: the cnt stores could alias *t */
    for (uint32_t i = b; i < e; i++) {
        const build_ref *r = &refs[i];
        uint32_t k0 = bin_of(r->lo[0] + r->hi[0], o0, s0, maxf);
        uint32_t k1 = nb + bin_of(r->lo[1] + r->hi[1], o1, s1, maxf);
        uint32_t k2 = 2 * nb + bin_of(r->lo[2] + r->hi[2], o2, s2, maxf);
        float lo[4], hi[4]; /* loaded once for the three bins */
        memcpy(lo, r->lo, sizeof lo);
        memcpy(hi, r->hi, sizeof hi);
        build_grow4(bins[k0].lo, bins[k0].hi, lo, hi);
        build_grow4(bins[k1].lo, bins[k1].hi, lo, hi);
        build_grow4(bins[k2].lo, bins[k2].hi, lo, hi);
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
    return *c ? build_half_area(lo, hi, inv) * (float)*c : 0.0f;
}

/* Bins refs[b, e) on all three axes and returns the best plane's
 * unnormalized child cost SA_L n_L + SA_R n_R with its axis and first right
 * bin, or INFINITY when no plane has triangles on both sides. The three
 * axes are swept side by side (independent chains); an axis without
 * centroid extent has every triangle in bin 0 and so offers no plane. */
static double bin_split(sah_ctx *x, const build_task *t, float off[3], float scale[3], int *axis,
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
    double unscale;
    const float inv = build_cost_scale(t->lo, t->hi, &unscale);
    /* restrict: the scratch arrays are separate allocations (and each axis
     * its own part of them) */
    const sah_bin *restrict b0 = x->bins, *restrict b1 = b0 + nb, *restrict b2 = b1 + nb;
    const uint32_t *restrict n0 = x->cnt, *restrict n1 = n0 + nb, *restrict n2 = n1 + nb;
    float *restrict lc0 = x->lcost, *restrict lc1 = lc0 + nb, *restrict lc2 = lc1 + nb;
    uint32_t *restrict ln0 = x->lcnt, *restrict ln1 = ln0 + nb, *restrict ln2 = ln1 + nb;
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
    /* 2 best ext^2 rounded once: unscale = 2 ext^2 is exact in double */
    return best == INFINITY ? INFINITY : (double)best * unscale;
}

/* Partitions refs[b, e) by bin < split on axis a, branch-free (each element
 * is swapped with the first right-side one); returns the first right index. */
static uint32_t partition_bins(sah_ctx *x, const build_task *t, int a, float off, float scale,
                               uint32_t split)
{
    const float maxf = (float)(x->nb - 1);
    build_ref *refs = x->refs;
    const uint32_t e = t->e;
    uint32_t j = t->b;
    for (uint32_t i = t->b; i < e; i++) {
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
static double split_large(sah_ctx *x, const build_task *t, build_task *L, build_task *R)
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
    build_task_split(x->refs, t->b, t->b + (t->e - t->b) / 2, t->e, 1, L, R);
    return build_child_cost(L, R);
}

/* build_split_fn: the split above, or a leaf where SAH prefers one. */
static int sah_split(void *ctx, const build_task *task, build_task *L, build_task *R)
{
    sah_ctx *x = ctx;
    double cost = split_large(x, task, L, R);
    return !build_want_leaf(x->cfg, task->e - task->b, aabb_area(task->lo, task->hi), cost);
}

int build_sah_binned(const mesh_t *m, const build_cfg *cfg, bvh_t *t, char *err, size_t errlen)
{
    uint32_t n = m->ntris;
    sah_ctx x;
    memset(&x, 0, sizeof x);
    x.cfg = cfg;
    x.nb = cfg->bins < MAX_BINS ? cfg->bins : MAX_BINS;
    x.refs = build_big_alloc((size_t)n * sizeof *x.refs);
    x.bins = malloc((size_t)3 * x.nb * sizeof *x.bins);
    x.cnt = malloc((size_t)3 * x.nb * sizeof *x.cnt);
    x.lcost = malloc((size_t)3 * x.nb * sizeof *x.lcost);
    x.lcnt = malloc((size_t)3 * x.nb * sizeof *x.lcnt);
    int rc;
    if (!x.refs || !x.bins || !x.cnt || !x.lcost || !x.lcnt) {
        rc = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for %u triangle references", n);
    } else {
        build_refs_init(m, x.refs);
        build_driver d = {t, cfg, x.refs, 1, 1, sah_split, &x};
        rc = build_drive(&d, err, errlen);
    }
    free(x.refs);
    free(x.bins);
    free(x.cnt);
    free(x.lcost);
    free(x.lcnt);
    return rc;
}
