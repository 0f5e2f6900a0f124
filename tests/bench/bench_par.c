/* bench_par.c - the parallel optimizer: insertion from binned SAH with the
 * defaults at several thread counts, on one scene.
 *
 *   bench_par FILE [--threads LIST] [--batches N] [--long S] [--short S]
 *             [--seeds K] [--exact]
 *
 * LIST: comma-separated thread counts (default 1,2; the first is the
 * reference). For each count:
 *   fixed  exactly N batches (default 40; no convergence stop, no time
 *          limit): wall, process CPU and critical-path seconds (opt_result's
 *          span_seconds), planned moves, scratch bytes; whether the tree is
 *          1 thread's (same_tree: so in the exact mode, --exact) and whether a
 *          second run with the same seed and threads gives the same tree
 *          (repeat: it must).
 *   long   S seconds of wall time (default 20; no convergence stop, no
 *          iteration cap), seed 1: the best cost at --short (default 5) and at
 *          S seconds, and the wall time until the run's best cost reached the
 *          reference count's best at S seconds.
 * --seeds K adds long runs of the reference count with seeds 2..K cut at
 * --short seconds (the spread of the cost at the short budget over seeds).
 *
 * Records: par (fixed runs), parlong (long runs), parseed (seed runs). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bench_mesh.h"
#include "bench_util.h"
#include "build.h"
#include "bvh.h"
#include "mesh.h"
#include "optimize.h"

/* Best cost of a history up to wall time t (NAN before its first entry). */
static double best_at(const opt_result *r, double t)
{
    double best = NAN;
    for (size_t i = 0; i < r->nhistory; i++)
        if (r->history[i].seconds <= t && !(r->history[i].cost >= best))
            best = r->history[i].cost;
    return best;
}

/* Wall time at which the history's cost first reached target (NAN: never). */
static double time_to(const opt_result *r, double target)
{
    for (size_t i = 0; i < r->nhistory; i++)
        if (r->history[i].cost <= target)
            return r->history[i].seconds;
    return NAN;
}

static int g_exact; /* --exact: opt_params.threads_exact */

static int run(const bvh_t *base, const mesh_t *m, uint32_t threads, uint64_t seed,
               uint64_t batches, double limit, opt_result *r, bvh_t *out, double *cpu)
{
    char err[512];
    if (bvh_copy(out, base, err, sizeof err)) {
        fprintf(stderr, "bench_par: %s\n", err);
        return 1;
    }
    opt_params p;
    opt_params_default(&p);
    p.threads = threads;
    p.seed = seed;
    p.window = 0;
    p.epsilon = 0;
    p.max_iterations = batches;
    p.time_limit_s = limit;
    p.threads_exact = g_exact;
    double c0 = bench_cpu_process();
    int rc = opt_run(out, m, &p, r, err, sizeof err);
    *cpu = bench_cpu_process() - c0;
    if (rc)
        fprintf(stderr, "bench_par: opt_run: %s\n", err);
    return rc;
}

int main(int argc, char **argv)
{
    const char *path = NULL;
    char list[256] = "1,2";
    uint64_t batches = 40;
    double lim_long = 20, lim_short = 5;
    int seeds = 1;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (a[0] != '-') {
            path = a;
            continue;
        }
        if (!strcmp(a, "--exact")) {
            g_exact = 1;
            continue;
        }
        if (!v) {
            fprintf(stderr, "bench_par: %s needs a value\n", a);
            return 2;
        }
        i++;
        if (!strcmp(a, "--threads"))
            snprintf(list, sizeof list, "%s", v);
        else if (!strcmp(a, "--batches"))
            batches = strtoull(v, NULL, 10);
        else if (!strcmp(a, "--long"))
            lim_long = atof(v);
        else if (!strcmp(a, "--short"))
            lim_short = atof(v);
        else if (!strcmp(a, "--seeds"))
            seeds = atoi(v);
        else {
            fprintf(stderr, "bench_par: unknown option %s\n", a);
            return 2;
        }
    }
    uint32_t th[16];
    int nth = 0;
    for (char *s = strtok(list, ","); s && nth < 16; s = strtok(NULL, ","))
        if (atoi(s) > 0)
            th[nth++] = (uint32_t)atoi(s);
    if (!path || !nth || batches < 1 || !(lim_long > 0) || !(lim_short > 0)) {
        fprintf(stderr, "usage: bench_par FILE [--threads LIST] [--batches N] [--long S] "
                        "[--short S] [--seeds K]\n");
        return 2;
    }
    char scene[256], err[512];
    mesh_t m;
    if (bench_load_mesh("bench_par", path, &m, scene, sizeof scene))
        return 1;
    bvh_build_opts bo;
    bvh_build_opts_default(&bo);
    bo.builder = BVH_BUILD_SAH_BINNED;
    bo.max_leaf = 1;
    bvh_t base;
    if (bvh_build(&m, &bo, &base, err, sizeof err)) {
        fprintf(stderr, "bench_par: %s: build: %s\n", path, err);
        mesh_free(&m);
        return 1;
    }
    int status = 0;

    /* fixed work */
    bvh_t ref;
    int have_ref = 0;
    for (int k = 0; k < nth && !status; k++) {
        opt_result r;
        bvh_t t;
        double cpu;
        if ((status = run(&base, &m, th[k], 1, batches, 0, &r, &t, &cpu)))
            break;
        int same = 1, repeat = 1;
        if (!have_ref) {
            ref = t;
            have_ref = 1;
        } else {
            same = t.root == ref.root && !memcmp(t.nodes, ref.nodes, t.nnodes * sizeof *t.nodes);
        }
        if (th[k] > 1) { /* the same (seed, threads) again: the same tree */
            opt_result r2;
            bvh_t t2;
            double cpu2;
            if ((status = run(&base, &m, th[k], 1, batches, 0, &r2, &t2, &cpu2))) {
                opt_result_free(&r);
                if (k > 0)
                    bvh_free(&t);
                break;
            }
            repeat = t2.root == t.root && !memcmp(t2.nodes, t.nodes, t.nnodes * sizeof *t.nodes) &&
                     r2.cost == r.cost;
            opt_result_free(&r2);
            bvh_free(&t2);
        }
        bench_rec("par",
                  "scene=%s tris=%u threads=%u used=%u batches=%llu sec=%.9g cpu_sec=%.9g "
                  "proc_cpu_sec=%.9g span_sec=%.9g balanced_sec=%.9g cost=%.9g moved=%llu planned=%llu "
                  "extra_bytes=%zu thread_bytes=%zu same_tree=%d repeat=%d exact=%d",
                  scene, m.ntris, th[k], r.threads, (unsigned long long)r.iterations, r.seconds,
                  r.cpu_seconds, cpu, r.span_seconds, r.balanced_seconds, r.cost,
                  (unsigned long long)r.moved,
                  (unsigned long long)r.planned, r.extra_bytes, r.thread_bytes, same, repeat,
                  g_exact);
        if (have_ref && k > 0)
            bvh_free(&t);
        opt_result_free(&r);
    }
    if (have_ref)
        bvh_free(&ref);

    /* the same wall time */
    double target = NAN;
    for (int k = 0; k < nth && !status; k++) {
        opt_result r;
        bvh_t t;
        double cpu;
        if ((status = run(&base, &m, th[k], 1, 0, lim_long, &r, &t, &cpu)))
            break;
        if (k == 0)
            target = best_at(&r, lim_long);
        bench_rec("parlong",
                  "scene=%s tris=%u threads=%u limit=%.6g short=%.6g sec=%.9g cpu_sec=%.9g "
                  "span_sec=%.9g iterations=%llu cost_short=%.9g cost_long=%.9g target=%.9g "
                  "time_to_target=%.9g",
                  scene, m.ntris, th[k], lim_long, lim_short, r.seconds, r.cpu_seconds,
                  r.span_seconds, (unsigned long long)r.iterations, best_at(&r, lim_short),
                  best_at(&r, lim_long), target, time_to(&r, target));
        opt_result_free(&r);
        bvh_free(&t);
    }
    for (int s = 2; s <= seeds && !status; s++) {
        opt_result r;
        bvh_t t;
        double cpu;
        if ((status = run(&base, &m, th[0], (uint64_t)s, 0, lim_short, &r, &t, &cpu)))
            break;
        bench_rec("parseed", "scene=%s threads=%u seed=%d limit=%.6g cost=%.9g", scene, th[0], s,
                  lim_short, best_at(&r, lim_short));
        opt_result_free(&r);
        bvh_free(&t);
    }
    bvh_free(&base);
    mesh_free(&m);
    return status;
}
