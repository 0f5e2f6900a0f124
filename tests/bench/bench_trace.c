/* bench_trace.c - our tracer on the bench's rays, next to Embree's results on
 * the same rays, and both against a double-precision brute-force reference.
 *
 *   bench_trace rays FILE W H OUT.rays
 *     writes the bench ray set (bench_rays.h: the renderer's default views at
 *     W x H, their camera rays, and the bounce and shadow rays of their hits)
 *     for FILE.
 *   bench_trace run FILE RAYS REPS WORK BUDGET EMBREE_HITS|-
 *     times our robust (binary) and fast (8-wide AVX2 when the CPU has it,
 *     else 4-wide; `kind` in trace_work says which) paths on three trees: the
 *     binned SAH tree with one triangle per leaf (what the optimizer works on),
 *     the same tree collapsed to leaves of up to 4 triangles where SAH says
 *     so, and the binned tree optimized by insertion with the default
 *     parameters for BUDGET seconds (the render gain: binned -> optimized).
 *     When the fast path is the 8-wide one, the 4-wide SSE2 path (what CPUs
 *     without AVX2 run) is timed too, as path=fast4. Every repetition times
 *     every tree and path in turn, so the gain compares samples taken side by
 *     side. Then checks a sample of rays (evenly strided over all rays; as
 *     many as WORK brute-force ray/triangle tests allow, at least 50) against
 *     bench_brute_ray, for each of our paths and trees and for Embree's hits
 *     file. Timings are CPU seconds of the tracing thread.
 *
 *   bench_trace pass FILE RAYS [robust]
 *     casts each ray once through the fast path (or the binary robust one)
 *     on the binned tree (for instruction counts under callgrind, see
 *     cmd_pass).
 *
 *   bench_trace check FILE RAYS WORK
 *     run's check against the reference alone, on the binned tree (leaf 1),
 *     every path; BENCH_CHECK_VERBOSE=1 lists the disagreeing rays.
 *
 * Records: trace (REPS timing samples per tree and path, each the mean of
 * passes over at least BENCH_MIN_SAMPLE seconds, per ray kind), gain (per
 * repetition and path: the time gain binned -> optimized in %, all rays and
 * per kind), gain_tree (the optimization), trace_work (nodes and triangles
 * per ray, per kind), mismatch (per tracer: sample size, rays whose hit/miss
 * differs from the reference, closest hits whose t differs by more than 1e-4
 * relative, and hits on another triangle at the same t: ties, not errors). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bench_mesh.h"
#include "bench_rays.h"
#include "bench_util.h"
#include "build.h"
#include "bvh.h"
#include "mesh.h"
#include "optimize.h"
#include "trace.h"

static int cmd_rays(const char *path, int w, int h, const char *out)
{
    char err[512], name[256];
    mesh_t m;
    bench_rays rs;
    if (bench_load_mesh("bench_trace", path, &m, name, sizeof name))
        return 1;
    int rc = bench_make_rays_default(&m, w, h, &rs, err, sizeof err) ? 1 : 0;
    if (!rc) {
        bench_rec("rays", "scene=%s primary=%zu camera=%zu diffuse=%zu shadow=%zu views=%u "
                  "inside=%u view=%s", name, rs.nprimary, rs.nprimary - rs.ndiffuse, rs.ndiffuse,
                  rs.n - rs.nprimary, rs.nviews, rs.ninside, rs.interior ? "inside" : "outside");
        rc = bench_rays_write(out, &rs) ? 1 : 0;
        if (rc)
            snprintf(err, sizeof err, "cannot write %s", out);
        bench_rays_free(&rs);
    }
    if (rc)
        fprintf(stderr, "bench_trace: %s: %s\n", path, err);
    mesh_free(&m);
    return rc;
}

typedef struct ref_sample {
    size_t n;
    size_t *ray;
    int32_t *tri;
    double *t;
} ref_sample;

/* The reference on an evenly strided sample of rs: as many rays as `work`
 * brute-force ray/triangle tests allow, at least 50. Returns -1 when out of
 * memory. */
static int ref_sample_make(ref_sample *s, const mesh_t *m, const bench_rays *rs, double work,
                           const char *name)
{
    size_t sample = (size_t)(work / (m->ntris ? m->ntris : 1));
    if (sample < 50)
        sample = 50;
    if (sample > rs->n)
        sample = rs->n;
    s->n = 0;
    s->ray = malloc((sample ? sample : 1) * sizeof *s->ray);
    s->tri = malloc((sample ? sample : 1) * sizeof *s->tri);
    s->t = malloc((sample ? sample : 1) * sizeof *s->t);
    if (!s->ray || !s->tri || !s->t)
        return -1;
    double t0 = bench_now();
    for (size_t k = 0; k < sample; k++) {
        size_t i = (size_t)((double)k * (double)rs->n / (double)sample);
        s->ray[k] = i;
        s->tri[k] = bench_brute_ray(m->pos, m->idx, m->ntris, rs->r + 7 * i, i >= rs->nprimary,
                                    &s->t[k]);
    }
    s->n = sample;
    bench_rec("reference", "scene=%s sample=%zu sec=%.6g", name, sample, bench_now() - t0);
    return 0;
}

static void ref_sample_free(ref_sample *s)
{
    free(s->ray);
    free(s->tri);
    free(s->t);
    memset(s, 0, sizeof *s);
}

/* Counts the sample's disagreements with the reference (see the top of this
 * file); with verbose, also lists each disagreeing ray. */
static void check(const char *scene, const char *who, const ref_sample *s, const bench_rays *rs,
                  const int32_t *tri, const float *t, int verbose)
{
    size_t hitmiss = 0, tdiff = 0, ties = 0;
    for (size_t k = 0; k < s->n; k++) {
        size_t i = s->ray[k];
        int ref_hit = s->tri[k] >= 0, got = tri[i] >= 0;
        const char *bad = NULL;
        if (ref_hit != got) {
            hitmiss++;
            bad = "hitmiss";
        } else if (i < rs->nprimary && got) {
            double tr = s->t[k], tg = t[i];
            if (fabs(tg - tr) > 1e-4 * fabs(tr)) {
                tdiff++;
                bad = "tdiff";
            } else if (tri[i] != s->tri[k]) {
                ties++;
            }
        }
        if (bad && verbose)
            bench_rec("mismatch_ray", "scene=%s tracer=%s ray=%zu kind=%s what=%s ref_tri=%d "
                      "ref_t=%.9g tri=%d t=%.9g", scene, who, i,
                      i < rs->nprimary ? "closest" : "shadow", bad, (int)s->tri[k], s->t[k],
                      (int)tri[i], (double)t[i]);
    }
    bench_rec("mismatch", "scene=%s tracer=%s sample=%zu hitmiss=%zu tdiff=%zu ties=%zu", scene,
              who, s->n, hitmiss, tdiff, ties);
}

/* The work per ray of one loop. */
static double per_ray(uint64_t x, uint64_t rays)
{
    return rays ? (double)x / (double)rays : 0.0;
}

#define NTREES 3

static int cmd_run(const char *path, const char *rays_path, int reps, double work, double budget,
                   const char *embree_hits)
{
    char err[512], name[256];
    mesh_t m;
    bench_rays rs;
    if (bench_load_scene("bench_trace", path, rays_path, &m, &rs, name, sizeof name))
        return 1;

    ref_sample s = {0};
    int32_t *tri = malloc((rs.n ? rs.n : 1) * sizeof *tri);
    float *tt = malloc((rs.n ? rs.n : 1) * sizeof *tt);
    int status = 1;
    bvh_t trees[NTREES];
    trace_bvh tbs[NTREES];
    memset(trees, 0, sizeof trees);
    memset(tbs, 0, sizeof tbs);
    opt_result orr;
    memset(&orr, 0, sizeof orr);
    if (ref_sample_make(&s, &m, &rs, work, name) || !tri || !tt)
        goto out;

    /* binned SAH, leaf 1; the same collapsed to leaves of up to 4; the same
     * optimized with the default insertion parameters for `budget` seconds */
    bvh_build_opts bo;
    bvh_build_opts_default(&bo);
    bo.max_leaf = 1;
    opt_params op;
    opt_params_default(&op);
    op.time_limit_s = budget;
    if (bvh_build(&m, &bo, &trees[0], err, sizeof err) ||
        bvh_copy(&trees[1], &trees[0], err, sizeof err) ||
        bvh_collapse(&trees[1], &m, BVH_COST_DEFAULT, 4, err, sizeof err) ||
        bvh_copy(&trees[2], &trees[0], err, sizeof err) ||
        opt_run(&trees[2], &m, &op, &orr, err, sizeof err)) {
        fprintf(stderr, "bench_trace: %s: %s\n", path, err);
        goto out;
    }
    static const char *tree_names[NTREES] = {"binned_leaf1", "binned_collapse4", "optimized"};
    for (int ti = 0; ti < NTREES; ti++)
        if (trace_bvh_build(&tbs[ti], &trees[ti], &m, err, sizeof err)) {
            fprintf(stderr, "bench_trace: %s: %s\n", path, err);
            goto out;
        }
    /* the wide trees' own cost: the default (DP) collapse, and the greedy one */
    int width = tbs[0].n8 ? 8 : 4;
    double greedy[NTREES];
    for (int ti = 0; ti < NTREES; ti += 2) {
        trace_bvh g;
        if (trace_bvh_build_layout(&g, &trees[ti], &m, TRACE_LAYOUT_ALL | TRACE_LAYOUT_GREEDY, err,
                                   sizeof err)) {
            fprintf(stderr, "bench_trace: %s: %s\n", path, err);
            goto out;
        }
        greedy[ti] = trace_bvh_wide_cost(&g, width);
        trace_bvh_free(&g);
    }
    bench_rec("gain_tree", "scene=%s tris=%u budget=%.3g iterations=%llu opt_sec=%.6g "
              "sah_binned=%.9g sah_opt=%.9g stop=%s width=%d wide_binned=%.9g wide_opt=%.9g "
              "greedy_binned=%.9g greedy_opt=%.9g", name, m.ntris, budget,
              (unsigned long long)orr.iterations, orr.seconds, bvh_cost(&trees[0], BVH_COST_DEFAULT),
              bvh_cost(&trees[2], BVH_COST_DEFAULT), orr.stop_reason ? orr.stop_reason : "none",
              width, trace_bvh_wide_cost(&tbs[0], width), trace_bvh_wide_cost(&tbs[2], width),
              greedy[0], greedy[2]);
    int npaths = tbs[0].n8 ? 3 : 2; /* fast4: the 4-wide path when the fast one is 8-wide */
    /* Timing samples: every tree and path in turn within each repetition, so
     * the gain binned -> optimized compares samples taken side by side. */
    for (int r = 0; r < reps; r++) {
        bench_trace_res res[NTREES][3];
        for (int ti = 0; ti < NTREES; ti++)
            for (int p = 0; p < npaths; p++) {
                bench_trace_res *q = &res[ti][p];
                bench_trace_timed(&tbs[ti], &rs, (bench_path)p, BENCH_MIN_SAMPLE, q);
                bench_rec("trace",
                          "scene=%s tris=%u tree=%s path=%s rep=%d primary=%zu diffuse=%zu "
                          "shadow=%zu prim_sec=%.9g cam_sec=%.9g diff_sec=%.9g shadow_sec=%.9g "
                          "hits=%zu occluded=%zu loops=%d",
                          name, m.ntris, tree_names[ti], bench_path_name((bench_path)p), r,
                          rs.nprimary, rs.ndiffuse, rs.n - rs.nprimary, q->prim_sec, q->cam_sec,
                          q->diff_sec, q->shadow_sec, q->hits, q->occluded, q->loops);
            }
        for (int p = 0; p < npaths; p++) {
            const bench_trace_res *b = &res[0][p], *a = &res[2][p];
            double tb_ = b->prim_sec + b->shadow_sec, ta = a->prim_sec + a->shadow_sec;
            bench_rec("gain", "scene=%s path=%s rep=%d all=%.6g camera=%.6g diffuse=%.6g "
                      "shadow=%.6g", name, bench_path_name((bench_path)p), r,
                      100.0 * (tb_ - ta) / tb_, 100.0 * (b->cam_sec - a->cam_sec) / b->cam_sec,
                      b->diff_sec > 0 ? 100.0 * (b->diff_sec - a->diff_sec) / b->diff_sec : 0.0,
                      b->shadow_sec > 0 ? 100.0 * (b->shadow_sec - a->shadow_sec) / b->shadow_sec
                                        : 0.0);
        }
    }
    for (int ti = 0; ti < NTREES; ti++) {
        const trace_bvh *tb = &tbs[ti];
        for (int p = 0; p < npaths; p++) {
            const char *pname = bench_path_name((bench_path)p);
            bench_trace_res res;
            bench_trace_set(tb, &rs, (bench_path)p, 0, tri, tt, &res);
            char who[64];
            snprintf(who, sizeof who, "%s/%s", pname, tree_names[ti]);
            check(name, who, &s, &rs, tri, tt, 0);
            bench_trace_set(tb, &rs, (bench_path)p, 1, NULL, NULL, &res);
            uint64_t all = res.prim.rays + res.shadow.rays;
            bench_rec("trace_work",
                      "scene=%s tree=%s path=%s prim_nodes=%.6g prim_tris=%.6g "
                      "cam_nodes=%.6g cam_tris=%.6g diff_nodes=%.6g diff_tris=%.6g "
                      "shadow_nodes=%.6g shadow_tris=%.6g all_nodes=%.6g all_tris=%.6g "
                      "sah=%.9g leaves=%u kind=%s",
                      name, tree_names[ti], pname, per_ray(res.prim.nodes, res.prim.rays),
                      per_ray(res.prim.tris, res.prim.rays), per_ray(res.cam.nodes, res.cam.rays),
                      per_ray(res.cam.tris, res.cam.rays), per_ray(res.diff.nodes, res.diff.rays),
                      per_ray(res.diff.tris, res.diff.rays),
                      per_ray(res.shadow.nodes, res.shadow.rays),
                      per_ray(res.shadow.tris, res.shadow.rays),
                      per_ray(res.prim.nodes + res.shadow.nodes, all),
                      per_ray(res.prim.tris + res.shadow.tris, all),
                      bvh_cost(&trees[ti], BVH_COST_DEFAULT), bvh_leaves(&trees[ti]),
                      p == 2 ? trace_wide4_kind()
                      : p    ? trace_wide_kind()
                             : "bvh2");
        }
    }
    if (strcmp(embree_hits, "-")) {
        size_t n = 0;
        int32_t *etri = NULL;
        float *et = NULL;
        if (bench_hits_read(embree_hits, &n, &etri, &et) || n != rs.n)
            fprintf(stderr, "bench_trace: %s: unusable Embree hits %s\n", path, embree_hits);
        else
            check(name, "embree", &s, &rs, etri, et, 0);
        free(etri);
        free(et);
    }
    status = 0;
out:
    for (int ti = 0; ti < NTREES; ti++) {
        trace_bvh_free(&tbs[ti]);
        bvh_free(&trees[ti]);
    }
    opt_result_free(&orr);
    ref_sample_free(&s);
    free(tri);
    free(tt);
    bench_rays_free(&rs);
    mesh_free(&m);
    return status;
}

/* ---- wide collapse: greedy vs cost-optimal, the cost model's fit ---- */

/* The trees the wide modes compare: binned SAH (leaf 1) and the same tree
 * optimized (insertion, `iters` batches, seed 1, no time limit: the same
 * tree on every run). */
enum { WT_BINNED, WT_OPT, WT_COUNT };
static const char *wt_names[WT_COUNT] = {"binned", "optimized"};

static int wide_trees(const mesh_t *m, uint64_t iters, bvh_t *trees, char *err, size_t errlen)
{
    bvh_build_opts bo;
    bvh_build_opts_default(&bo);
    bo.max_leaf = 1;
    if (bvh_build(m, &bo, &trees[WT_BINNED], err, errlen) ||
        bvh_copy(&trees[WT_OPT], &trees[WT_BINNED], err, errlen))
        return -1;
    opt_params op;
    opt_params_default(&op);
    op.max_iterations = iters;
    op.time_limit_s = 0;
    op.seed = 1;
    opt_result r;
    if (opt_run(&trees[WT_OPT], m, &op, &r, err, errlen))
        return -1;
    opt_result_free(&r);
    return 0;
}

/* The fit's other collapses: the DP under these pack costs (node = 1, tri =
 * 0) with leaves of one or four packs, giving wide trees of other shapes. */
static const double fit_pack[] = {0.3, 0.6, 1.0, 1.6, 2.5, 4.0};
#define FIT_MODELS (2 * (int)(sizeof fit_pack / sizeof fit_pack[0]))

/* One traced variant: a tree's layout with one collapse. */
typedef struct wide_var {
    trace_bvh tb;
    const char *tree, *collapse;
    double sah, best_prim, best_shadow, best_bin_prim, best_bin_shadow;
    bench_trace_res work, bin_work;
} wide_var;

/* bench_trace wide FILE RAYS REPS ITERS [fit]: for the binned and the
 * optimized tree, the DP and the greedy collapse: wide cost, bytes per
 * triangle, work per ray and CPU seconds (fast and binary walk, the variants
 * interleaved REPS times, best sample). With fit: also the DP under other
 * models (fit_pack), and a least-squares fit of the fast walk's nanoseconds
 * per ray on (1, nodes, packs) per ray over all variants, per ray kind; the
 * ratio pack/node is the model's PACK (trace.h). */
static int cmd_wide(const char *path, const char *rays_path, int reps, uint64_t iters, int fit)
{
    char err[512], name[256];
    mesh_t m;
    bench_rays rs;
    if (bench_load_scene("bench_trace", path, rays_path, &m, &rs, name, sizeof name))
        return 1;
    int nv = 0, status = 1, per_tree = 2 + (fit ? FIT_MODELS : 0);
    bvh_t trees[WT_COUNT];
    wide_var v[WT_COUNT * (2 + FIT_MODELS)];
    char labels[WT_COUNT * (2 + FIT_MODELS)][32];
    memset(trees, 0, sizeof trees);
    memset(v, 0, sizeof v);
    double t0 = bench_cpu_process();
    if (wide_trees(&m, iters, trees, err, sizeof err)) {
        fprintf(stderr, "bench_trace: %s: %s\n", path, err);
        goto out;
    }
    bench_rec("wide_trees", "scene=%s iters=%llu sec=%.3f", name, (unsigned long long)iters,
              bench_cpu_process() - t0);
    for (int ti = 0; ti < WT_COUNT; ti++)
        for (int g = 0; g < per_tree; g++) {
            wide_var *w = &v[nv];
            unsigned lay = TRACE_LAYOUT_FAST | (g == 1 ? TRACE_LAYOUT_GREEDY : 0);
            trace_wide_model wm = {1.0, 0.0, 0.0, 1};
            if (g >= 2) {
                wm.pack = fit_pack[(g - 2) / 2];
                wm.max_packs = (g - 2) % 2 ? 4 : 1;
                snprintf(labels[nv], sizeof labels[nv], "dp_p%.2g_m%u", wm.pack, wm.max_packs);
            } else {
                snprintf(labels[nv], sizeof labels[nv], "%s", g ? "greedy" : "dp");
            }
            if (trace_bvh_build_model(&w->tb, &trees[ti], &m, lay, g >= 2 ? &wm : NULL,
                                      g >= 2 ? &wm : NULL, err, sizeof err)) {
                fprintf(stderr, "bench_trace: %s: %s\n", path, err);
                goto out;
            }
            nv++;
            w->tree = wt_names[ti];
            w->collapse = labels[nv - 1];
            w->sah = bvh_cost(&trees[ti], BVH_COST_DEFAULT);
            w->best_prim = w->best_shadow = w->best_bin_prim = w->best_bin_shadow = INFINITY;
            bench_trace_set(&w->tb, &rs, BENCH_FAST, 1, NULL, NULL, &w->work);
            bench_trace_set(&w->tb, &rs, BENCH_ROBUST, 1, NULL, NULL, &w->bin_work);
        }
    for (int r = 0; r < reps; r++)
        for (int i = 0; i < nv; i++) {
            bench_trace_res res;
            bench_trace_timed(&v[i].tb, &rs, BENCH_FAST, BENCH_MIN_SAMPLE, &res);
            v[i].best_prim = fmin(v[i].best_prim, res.prim_sec);
            v[i].best_shadow = fmin(v[i].best_shadow, res.shadow_sec);
            if (!fit) {
                bench_trace_timed(&v[i].tb, &rs, BENCH_ROBUST, BENCH_MIN_SAMPLE, &res);
                v[i].best_bin_prim = fmin(v[i].best_bin_prim, res.prim_sec);
                v[i].best_bin_shadow = fmin(v[i].best_bin_shadow, res.shadow_sec);
            }
        }
    size_t np = rs.nprimary, ns = rs.n - rs.nprimary;
    for (int i = 0; i < nv; i++) {
        const wide_var *w = &v[i];
        const trace_counters *p = &w->work.prim, *q = &w->work.shadow;
        int width = w->tb.n8 ? 8 : 4;
        bench_rec("wide",
                  "scene=%s tree=%s collapse=%s sah=%.6g wide_cost=%.6g width=%d bytes_per_tri=%.1f "
                  "wide_nodes=%u packs=%u prim_nodes=%.4g prim_packs=%.4g prim_tris=%.4g "
                  "shadow_nodes=%.4g shadow_packs=%.4g shadow_tris=%.4g prim_mrays=%.4g "
                  "shadow_mrays=%.4g bin_prim_mrays=%.4g bin_shadow_mrays=%.4g "
                  "bin_prim_nodes=%.4g bin_shadow_nodes=%.4g",
                  name, w->tree, w->collapse, w->sah, trace_bvh_wide_cost(&w->tb, width), width,
                  (double)trace_bvh_bytes(&w->tb) / (double)(m.ntris ? m.ntris : 1),
                  width == 8 ? w->tb.n8count : w->tb.n4count,
                  width == 8 ? w->tb.p8count : w->tb.p4count, per_ray(p->nodes, p->rays),
                  per_ray(p->packs, p->rays), per_ray(p->tris, p->rays),
                  per_ray(q->nodes, q->rays), per_ray(q->packs, q->rays),
                  per_ray(q->tris, q->rays), (double)np / w->best_prim * 1e-6,
                  (double)ns / w->best_shadow * 1e-6, (double)np / w->best_bin_prim * 1e-6,
                  (double)ns / w->best_bin_shadow * 1e-6,
                  per_ray(w->bin_work.prim.nodes, w->bin_work.prim.rays),
                  per_ray(w->bin_work.shadow.nodes, w->bin_work.shadow.rays));
    }
    if (fit) {
        /* per ray kind: rows (1, nodes, packs) -> ns per ray (the lanes'
         * share cannot be told from the packs': tris ~ packs x fill) */
        for (int kind = 0; kind < 2; kind++) {
            double a[3][4] = {{0}};
            for (int i = 0; i < nv; i++) {
                const trace_counters *c = kind ? &v[i].work.shadow : &v[i].work.prim;
                double x[3] = {1.0, per_ray(c->nodes, c->rays), per_ray(c->packs, c->rays)};
                double y = (kind ? v[i].best_shadow : v[i].best_prim) /
                           (double)(c->rays ? c->rays : 1) * 1e9;
                for (int r = 0; r < 3; r++) {
                    for (int k = 0; k < 3; k++)
                        a[r][k] += x[r] * x[k];
                    a[r][3] += x[r] * y;
                }
            }
            for (int c = 0; c < 3; c++) { /* Gauss-Jordan, partial pivoting */
                int piv = c;
                for (int r = c + 1; r < 3; r++)
                    if (fabs(a[r][c]) > fabs(a[piv][c]))
                        piv = r;
                for (int k = 0; k < 4; k++) {
                    double tmp = a[c][k];
                    a[c][k] = a[piv][k];
                    a[piv][k] = tmp;
                }
                if (a[c][c] == 0.0)
                    continue;
                for (int r = 0; r < 3; r++) {
                    if (r == c)
                        continue;
                    double f = a[r][c] / a[c][c];
                    for (int k = c; k < 4; k++)
                        a[r][k] -= f * a[c][k];
                }
            }
            double b[3];
            for (int c = 0; c < 3; c++)
                b[c] = a[c][c] != 0.0 ? a[c][3] / a[c][c] : 0.0;
            bench_rec("wide_fit",
                      "scene=%s rays=%s variants=%d ns_ray=%.4g ns_node=%.4g ns_pack=%.4g "
                      "pack_per_node=%.4g",
                      name, kind ? "shadow" : "primary", nv, b[0], b[1], b[2],
                      b[1] > 0 ? b[2] / b[1] : 0.0);
        }
    }
    status = 0;
out:
    for (int i = 0; i < nv; i++)
        trace_bvh_free(&v[i].tb);
    for (int i = 0; i < WT_COUNT; i++)
        bvh_free(&trees[i]);
    bench_rays_free(&rs);
    mesh_free(&m);
    return status;
}

/* The binned SAH tree with one triangle per leaf and its traversal layouts
 * (`layouts`, trace_bvh_build_layout). Returns -1 with the reason printed. */
static int binned_layout(const char *path, const mesh_t *m, unsigned layouts, bvh_t *t,
                         trace_bvh *tb)
{
    char err[512];
    bvh_build_opts bo;
    bvh_build_opts_default(&bo);
    bo.max_leaf = 1;
    if (bvh_build(m, &bo, t, err, sizeof err)) {
        fprintf(stderr, "bench_trace: %s: %s\n", path, err);
        return -1;
    }
    if (trace_bvh_build_layout(tb, t, m, layouts, err, sizeof err)) {
        fprintf(stderr, "bench_trace: %s: %s\n", path, err);
        bvh_free(t);
        return -1;
    }
    return 0;
}

/* One pass of the fast path (trace_closest4 / trace_occluded4; with
 * `robust`, the binary walk: trace_closest / trace_occluded) over the rays
 * of RAYS on the binned SAH tree with one triangle per leaf, each ray once:
 * the work callgrind counts against bench_embree trace's (README),
 *   valgrind --tool=callgrind --toggle-collect=trace_closest4 \
 *       --toggle-collect=trace_occluded4 build/bench/bench_trace pass FILE RAYS */
static int cmd_pass(const char *path, const char *rays_path, int robust)
{
    char name[256];
    mesh_t m;
    bench_rays rs;
    if (bench_load_scene("bench_trace", path, rays_path, &m, &rs, name, sizeof name))
        return 1;
    bvh_t t;
    trace_bvh tb;
    int rc = 1;
    if (binned_layout(path, &m, robust ? TRACE_LAYOUT_BINARY : TRACE_LAYOUT_FAST, &t, &tb))
        goto out;
    size_t hits = 0, occl = 0;
    for (size_t i = 0; i < rs.n; i++) {
        const float *q = rs.r + 7 * i;
        trace_ray r = {{q[0], q[1], q[2]}, {q[3], q[4], q[5]}, q[6]};
        trace_hit h;
        if (i < rs.nprimary)
            hits += (size_t)(robust ? trace_closest(&tb, &r, &h, NULL)
                                    : trace_closest4(&tb, &r, &h, NULL));
        else
            occl += (size_t)(robust ? trace_occluded(&tb, &r, NULL, NULL)
                                    : trace_occluded4(&tb, &r, NULL, NULL));
    }
    bench_rec("pass", "scene=%s kind=%s rays=%zu primary=%zu hits=%zu occluded=%zu", name,
              robust ? "bvh2" : trace_walk_kind(&tb, 1, 0), rs.n, rs.nprimary, hits, occl);
    trace_bvh_free(&tb);
    bvh_free(&t);
    rc = 0;
out:
    bench_rays_free(&rs);
    mesh_free(&m);
    return rc;
}

/* bench_trace check FILE RAYS WORK: cmd_run's check against the reference
 * alone (no timing, no optimization): the same sample (WORK as there) against
 * every path on the binned SAH tree with one triangle per leaf. With
 * BENCH_CHECK_VERBOSE=1 in the environment, also each disagreeing ray. */
static int cmd_check(const char *path, const char *rays_path, double work)
{
    char name[256];
    mesh_t m;
    bench_rays rs;
    if (bench_load_scene("bench_trace", path, rays_path, &m, &rs, name, sizeof name))
        return 1;
    const char *v = getenv("BENCH_CHECK_VERBOSE");
    int verbose = v && strcmp(v, "0"), rc = 1;
    ref_sample s = {0};
    int32_t *tri = malloc((rs.n ? rs.n : 1) * sizeof *tri);
    float *tt = malloc((rs.n ? rs.n : 1) * sizeof *tt);
    bvh_t t;
    trace_bvh tb;
    if (!tri || !tt || ref_sample_make(&s, &m, &rs, work, name) ||
        binned_layout(path, &m, TRACE_LAYOUT_ALL, &t, &tb))
        goto out;
    int npaths = tb.n8 ? 3 : 2;
    for (int p = 0; p < npaths; p++) {
        bench_trace_res res;
        bench_trace_set(&tb, &rs, (bench_path)p, 0, tri, tt, &res);
        char who[64];
        snprintf(who, sizeof who, "%s/binned_leaf1", bench_path_name((bench_path)p));
        check(name, who, &s, &rs, tri, tt, verbose);
    }
    trace_bvh_free(&tb);
    bvh_free(&t);
    rc = 0;
out:
    ref_sample_free(&s);
    free(tri);
    free(tt);
    bench_rays_free(&rs);
    mesh_free(&m);
    return rc;
}

int main(int argc, char **argv)
{
    if ((argc == 6 || argc == 7) && !strcmp(argv[1], "wide"))
        return cmd_wide(argv[2], argv[3], atoi(argv[4]) > 0 ? atoi(argv[4]) : 3,
                        strtoull(argv[5], NULL, 10), argc == 7 && !strcmp(argv[6], "fit"));
    if (argc == 6 && !strcmp(argv[1], "rays"))
        return cmd_rays(argv[2], atoi(argv[3]), atoi(argv[4]), argv[5]);
    if (argc == 8 && !strcmp(argv[1], "run"))
        return cmd_run(argv[2], argv[3], atoi(argv[4]) > 0 ? atoi(argv[4]) : 5,
                       strtod(argv[5], NULL), strtod(argv[6], NULL), argv[7]);
    if ((argc == 4 || (argc == 5 && !strcmp(argv[4], "robust"))) && !strcmp(argv[1], "pass"))
        return cmd_pass(argv[2], argv[3], argc == 5);
    if (argc == 5 && !strcmp(argv[1], "check"))
        return cmd_check(argv[2], argv[3], strtod(argv[4], NULL));
    fprintf(stderr, "usage: bench_trace rays FILE W H OUT.rays\n"
                    "       bench_trace run FILE RAYS REPS WORK BUDGET EMBREE_HITS|-\n"
                    "       bench_trace wide FILE RAYS REPS ITERS [fit]\n"
                    "       bench_trace pass FILE RAYS [robust]\n"
                    "       bench_trace check FILE RAYS WORK\n");
    return 2;
}
