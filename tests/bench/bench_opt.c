/* bench_opt.c - the optimizer side of the bench: insertion from spatial median
 * and from binned SAH with the defaults a user gets, the rotation and annealing
 * baselines, the selection variants, a fixed time budget, render statistics
 * of the trees before and after, and memory per triangle.
 *
 *   bench_opt FILE [--runs LIST] [--reps N] [--cap S] [--budget S] [--rays WxH]
 *             [--batches N]
 *
 * LIST (comma-separated, default all but scale): ins_median ins_binned
 * rot_binned ann_binned comb_plain area sum min random budget scale.
 *   ins_*       insertion, default parameters (opt_params_default), from the
 *               median / binned SAH tree; repeated --reps times (timing median)
 *   rot_/ann_   rotation hill climbing / simulated annealing from binned SAH,
 *               default stop conditions plus a time limit of 3x the median
 *               time of ins_binned (ins_binned must run first)
 *   comb_plain  comb selection without the stall remedy (no random picks, no
 *               tabu); area, sum, min, random: the other measures
 *   budget      insertion from binned SAH, no convergence stop, --budget s
 *   scale       insertion from binned SAH, defaults but exactly --batches N
 *               batches (no convergence stop, no time limit): a fixed amount
 *               of work for the scaling table, --reps times; the record adds
 *               t90, the seconds until the cost had made 90 % of the gain of
 *               the N batches (nan when the gain is below 1e-6 of the cost)
 *   scale_t2    the same once with threads = 2 (the scratch memory a second
 *               thread adds: extra_bytes against scale's)
 * --cap S adds a time limit to every run but scale (QUICK mode; 0 = none).
 *
 * Times: build_sec and cpu_sec are process CPU seconds (bvh_build, opt_run);
 * sec and the history are the optimizer's own wall seconds (its time limit is
 * wall time); t90 is wall seconds.
 * Records: opt (one per run), hist (history of the first run of each label),
 * render (before/after trees: robust and fast paths, --reps samples each,
 * alternating between the trees; a sample averages passes over >= 50 ms),
 * work (nodes and triangles per ray), mem (bytes of each structure). */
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

typedef struct cfg {
    const char *path;
    char scene[256];
    char runs[512];
    int reps;
    double cap, budget;
    int rw, rh, batches;
} cfg;

static int want(const cfg *c, const char *label)
{
    if (!c->runs[0])
        return strncmp(label, "scale", 5) != 0;
    size_t n = strlen(label);
    for (const char *p = c->runs; (p = strstr(p, label)); p += n)
        if ((p == c->runs || p[-1] == ',') && (p[n] == 0 || p[n] == ','))
            return 1;
    return 0;
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static double median(double *v, int n)
{
    qsort(v, (size_t)n, sizeof *v, cmp_d);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static void print_history(const cfg *c, const char *label, const opt_result *r)
{
    size_t step = r->nhistory > 1500 ? (r->nhistory + 1499) / 1500 : 1;
    for (size_t i = 0; i < r->nhistory; i++) {
        if (i % step && i != r->nhistory - 1)
            continue;
        const opt_progress *h = &r->history[i];
        bench_rec("hist", "scene=%s run=%s it=%llu cost=%.9g sec=%.9g moved=%llu", c->scene, label,
                  (unsigned long long)h->iteration, h->cost, h->seconds,
                  (unsigned long long)h->moved);
    }
}

static void work_record(const cfg *c, const trace_bvh *tb, const bench_rays *rs, const char *label,
                        const char *phase)
{
    bench_trace_res res;
    bench_trace_set(tb, rs, BENCH_ROBUST, 1, NULL, NULL, &res);
    double nr = (double)(res.prim.rays + res.shadow.rays);
    bench_rec("work",
              "scene=%s run=%s phase=%s nodes_per_ray=%.6g tris_per_ray=%.6g "
              "prim_nodes=%.6g prim_tris=%.6g",
              c->scene, label, phase, nr > 0 ? (double)(res.prim.nodes + res.shadow.nodes) / nr : 0,
              nr > 0 ? (double)(res.prim.tris + res.shadow.tris) / nr : 0,
              res.prim.rays ? (double)res.prim.nodes / (double)res.prim.rays : 0,
              res.prim.rays ? (double)res.prim.tris / (double)res.prim.rays : 0);
}

/* Render statistics of the trees before and after optimization on the bench
 * rays: the timing samples alternate between the two trees (and both paths),
 * so the noise of a shared machine falls on both alike; then one counting
 * pass of the robust path per tree. */
static void render_compare(const cfg *c, const trace_bvh *before, const trace_bvh *after,
                           const bench_rays *rs, const char *label)
{
    const trace_bvh *tbs[2] = {before, after};
    static const char *const phases[2] = {"before", "after"};
    for (int rep = 0; rep < c->reps; rep++)
        for (int ph = 0; ph < 2; ph++)
            for (int p = 0; p < 2; p++) {
                bench_trace_res res;
                bench_trace_timed(tbs[ph], rs, (bench_path)p, BENCH_MIN_SAMPLE, &res);
                bench_rec("render",
                          "scene=%s run=%s phase=%s path=%s rep=%d prim_sec=%.9g "
                          "shadow_sec=%.9g primary=%zu shadow=%zu loops=%d",
                          c->scene, label, phases[ph], bench_path_name((bench_path)p), rep,
                          res.prim_sec, res.shadow_sec, rs->nprimary, rs->n - rs->nprimary,
                          res.loops);
            }
    work_record(c, before, rs, label, "before");
    work_record(c, after, rs, label, "after");
}

typedef struct run_spec {
    const char *label;
    bvh_builder builder;
    opt_method method;
    opt_selection sel;
    int plain, budget, same_time, reps, render, scale;
    uint32_t threads; /* 0: 1 */
} run_spec;

/* Seconds (wall, the history's clock) until the cost had made 90 % of the
 * run's whole gain initial - final; NAN when the gain is below 1e-6 of the
 * initial cost. */
static double t90_of(const opt_result *r)
{
    double gain = r->initial_cost - r->cost;
    if (!(gain > 1e-6 * r->initial_cost))
        return NAN;
    double thr = r->initial_cost - 0.9 * gain;
    for (size_t i = 0; i < r->nhistory; i++)
        if (r->history[i].cost <= thr)
            return r->history[i].seconds;
    return r->seconds;
}

/* Runs one label: build, optimize (reps times), records; returns the median
 * optimization seconds through *med_sec. */
static int run_one(const cfg *c, const mesh_t *m, const run_spec *s, const bench_rays *rs,
                   double time_limit, double *med_sec)
{
    char err[512];
    bvh_build_opts bo;
    bvh_build_opts_default(&bo);
    bo.builder = s->builder;
    bo.max_leaf = 1;
    bo.cost = BVH_COST_DEFAULT;
    double secs[64];
    int reps = s->reps > 64 ? 64 : s->reps;
    for (int rep = 0; rep < reps; rep++) {
        bvh_t t;
        double t0 = bench_cpu_process();
        if (bvh_build(m, &bo, &t, err, sizeof err)) {
            fprintf(stderr, "bench_opt: %s: build: %s\n", c->path, err);
            return 1;
        }
        double build_sec = bench_cpu_process() - t0;
        trace_bvh tb_before;
        int have_before = 0;
        if (rep == 0 && s->render && rs) {
            if (trace_bvh_build(&tb_before, &t, m, err, sizeof err)) {
                fprintf(stderr, "bench_opt: %s: trace layout: %s\n", c->path, err);
                bvh_free(&t);
                return 1;
            }
            have_before = 1;
        }
        opt_params op;
        opt_params_default(&op);
        op.method = s->method;
        op.selection = s->sel;
        op.cost = BVH_COST_DEFAULT;
        if (s->plain) {
            op.random_mix = 0;
            op.stall_mix = 0;
            op.stall_batches = 0;
            op.tabu = 0;
        }
        if (s->budget || s->scale) {
            op.window = 0;
            op.epsilon = 0;
            op.max_iterations = s->scale ? (uint64_t)c->batches : 0;
        }
        if (time_limit > 0)
            op.time_limit_s = time_limit;
        op.threads = s->threads ? s->threads : 1;
        opt_result r;
        double c0 = bench_cpu_process();
        int rc = opt_run(&t, m, &op, &r, err, sizeof err);
        double cpu_sec = bench_cpu_process() - c0;
        if (rc) {
            fprintf(stderr, "bench_opt: %s: %s: %s\n", c->path, s->label, err);
            opt_result_free(&r);
            bvh_free(&t);
            if (have_before)
                trace_bvh_free(&tb_before);
            return 1;
        }
        secs[rep] = r.seconds;
        bench_rec("opt",
                  "scene=%s tris=%u run=%s builder=%s method=%s selection=%s rep=%d "
                  "build_sec=%.9g build_cost=%.9g sec=%.9g iterations=%llu initial=%.9g cost=%.9g "
                  "stop=%s best_it=%llu moved=%llu random_picks=%llu extra_bytes=%zu "
                  "time_limit=%.6g depth=%u t90=%.9g cpu_sec=%.9g threads=%u thread_bytes=%zu",
                  c->scene, m->ntris, s->label, bvh_builder_name(s->builder),
                  opt_method_name(s->method), opt_selection_name(s->sel), rep, build_sec,
                  r.initial_cost, r.seconds, (unsigned long long)r.iterations, r.initial_cost,
                  r.cost, r.stop_reason ? r.stop_reason : "none",
                  (unsigned long long)r.best_iteration, (unsigned long long)r.moved,
                  (unsigned long long)r.random_picks, r.extra_bytes, op.time_limit_s, bvh_depth(&t),
                  t90_of(&r), cpu_sec, op.threads, r.thread_bytes);
        if (rep == 0) {
            print_history(c, s->label, &r);
            size_t trace_bytes = 0;
            trace_bvh tb_after;
            if (trace_bvh_build(&tb_after, &t, m, err, sizeof err) == 0) {
                trace_bytes = trace_bvh_bytes(&tb_after);
                if (have_before)
                    render_compare(c, &tb_before, &tb_after, rs, s->label);
                trace_bvh_free(&tb_after);
            } else {
                fprintf(stderr, "bench_opt: %s: trace layout: %s\n", c->path, err);
            }
            if (s->builder == BVH_BUILD_SAH_BINNED && s->method == OPT_INSERTION && !s->plain &&
                s->sel == OPT_SEL_COMB && !s->budget && op.threads == 1)
                bench_rec("mem",
                          "scene=%s tris=%u mesh_bytes=%zu tree_bytes=%zu "
                          "trace_bytes=%zu opt_extra=%zu node_bytes=%zu",
                          c->scene, m->ntris, mesh_bytes(m), bvh_bytes(&t), trace_bytes,
                          r.extra_bytes, sizeof(bvh_node));
        }
        if (have_before)
            trace_bvh_free(&tb_before);
        opt_result_free(&r);
        bvh_free(&t);
    }
    *med_sec = median(secs, reps);
    return 0;
}

int main(int argc, char **argv)
{
    cfg c;
    memset(&c, 0, sizeof c);
    c.reps = 5;
    c.budget = 10;
    c.rw = 256;
    c.rh = 192;
    c.batches = 100;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (a[0] != '-') {
            c.path = a;
            continue;
        }
        if (!v) {
            fprintf(stderr, "bench_opt: %s needs a value\n", a);
            return 2;
        }
        i++;
        if (!strcmp(a, "--runs"))
            snprintf(c.runs, sizeof c.runs, "%s", v);
        else if (!strcmp(a, "--reps"))
            c.reps = atoi(v) > 0 ? atoi(v) : 1;
        else if (!strcmp(a, "--cap"))
            c.cap = atof(v);
        else if (!strcmp(a, "--budget"))
            c.budget = atof(v);
        else if (!strcmp(a, "--batches"))
            c.batches = atoi(v) > 0 ? atoi(v) : 1;
        else if (!strcmp(a, "--rays")) {
            if (sscanf(v, "%dx%d", &c.rw, &c.rh) != 2 || c.rw < 1 || c.rh < 1) {
                fprintf(stderr, "bench_opt: --rays WxH\n");
                return 2;
            }
        } else {
            fprintf(stderr, "bench_opt: unknown option %s\n", a);
            return 2;
        }
    }
    if (!c.path) {
        fprintf(stderr, "usage: bench_opt FILE [--runs LIST] [--reps N] [--cap S] [--budget S] "
                        "[--rays WxH] [--batches N]\n");
        return 2;
    }
    char err[512];
    mesh_t m;
    if (bench_load_mesh("bench_opt", c.path, &m, c.scene, sizeof c.scene))
        return 1;

    /* The render rays (camera + shadow rays of the binned SAH tree) for the
     * runs that compare renders before and after (ins_*). */
    bench_rays rs = {0};
    int have_rays = 0;
    if (want(&c, "ins_binned") || want(&c, "ins_median")) {
        have_rays = bench_make_rays_default(&m, c.rw, c.rh, &rs, err, sizeof err) == 0;
        if (!have_rays)
            fprintf(stderr, "bench_opt: %s: no render rays: %s\n", c.path, err);
    }

    const run_spec specs[] = {
        {"ins_median", BVH_BUILD_MEDIAN, OPT_INSERTION, OPT_SEL_COMB, 0, 0, 0, c.reps, 1, 0, 0},
        {"ins_binned", BVH_BUILD_SAH_BINNED, OPT_INSERTION, OPT_SEL_COMB, 0, 0, 0, c.reps, 1, 0, 0},
        {"rot_binned", BVH_BUILD_SAH_BINNED, OPT_ROTATION, OPT_SEL_COMB, 0, 0, 1, 1, 0, 0, 0},
        {"ann_binned", BVH_BUILD_SAH_BINNED, OPT_ANNEALING, OPT_SEL_COMB, 0, 0, 1, 1, 0, 0, 0},
        {"comb_plain", BVH_BUILD_SAH_BINNED, OPT_INSERTION, OPT_SEL_COMB, 1, 0, 0, 1, 0, 0, 0},
        {"area", BVH_BUILD_SAH_BINNED, OPT_INSERTION, OPT_SEL_AREA, 0, 0, 0, 1, 0, 0, 0},
        {"sum", BVH_BUILD_SAH_BINNED, OPT_INSERTION, OPT_SEL_SUM, 0, 0, 0, 1, 0, 0, 0},
        {"min", BVH_BUILD_SAH_BINNED, OPT_INSERTION, OPT_SEL_MIN, 0, 0, 0, 1, 0, 0, 0},
        {"random", BVH_BUILD_SAH_BINNED, OPT_INSERTION, OPT_SEL_RANDOM, 0, 0, 0, 1, 0, 0, 0},
        {"budget", BVH_BUILD_SAH_BINNED, OPT_INSERTION, OPT_SEL_COMB, 0, 1, 0, 1, 0, 0, 0},
        {"scale", BVH_BUILD_SAH_BINNED, OPT_INSERTION, OPT_SEL_COMB, 0, 0, 0, c.reps, 0, 1, 0},
        {"scale_t2", BVH_BUILD_SAH_BINNED, OPT_INSERTION, OPT_SEL_COMB, 0, 0, 0, 1, 0, 1, 2},
    };
    int status = 0;
    double ins_binned_sec = 0;
    for (size_t i = 0; i < sizeof specs / sizeof *specs && !status; i++) {
        const run_spec *s = &specs[i];
        if (!want(&c, s->label))
            continue;
        double limit = c.cap;
        if (s->same_time) {
            if (!(ins_binned_sec > 0)) {
                fprintf(stderr, "bench_opt: %s needs ins_binned first\n", s->label);
                continue;
            }
            limit = 3 * ins_binned_sec;
        }
        if (s->budget)
            limit = c.budget;
        if (s->scale)
            limit = 0;
        double med = 0;
        status = run_one(&c, &m, s, have_rays ? &rs : NULL, limit, &med);
        if (!strcmp(s->label, "ins_binned"))
            ins_binned_sec = med;
    }
    bench_rays_free(&rs);
    mesh_free(&m);
    return status;
}
