/* test_optimize.c - the optimizers (optimize.h): validity after every batch on
 * random soups, hard cases and tiny trees, best-tree and history invariants,
 * incremental-cost drift, determinism, each stop condition, cancellation from
 * another thread, rotations / annealing, and the pieces (top-k selection,
 * branch-and-bound search) against brute force.
 *
 * Every case that runs the optimizer runs twice, with threads = 1 and (the
 * "_t2" cases) threads = 2 (the default fast mode); the threads_* cases
 * compare thread counts and reruns (threads_same_tree: the exact mode gives
 * one thread's trees; threads_fast: the fast mode repeats itself). */
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "build.h"
#include "bvh.h"
#include "err.h"
#include "mesh.h"
#include "optimize.h"
#include "optimize_internal.h"
#include "test_opt_util.h"
#include "testlib.h"

/* ---- scenes ---- */

typedef struct scene {
    double *v;
    uint32_t *idx;
    uint32_t nv, nt;
} scene;

static void sc_init(scene *s, uint32_t nt)
{
    s->v = malloc((size_t)nt * 9 * sizeof *s->v);
    s->idx = malloc((size_t)nt * 3 * sizeof *s->idx);
    s->nv = s->nt = 0;
}

static void sc_tri(scene *s, const double a[3], const double b[3], const double c[3])
{
    const double *p[3] = {a, b, c};
    for (int k = 0; k < 3; k++) {
        memcpy(&s->v[3 * s->nv], p[k], 3 * sizeof(double));
        s->idx[3 * s->nt + (uint32_t)k] = s->nv++;
    }
    s->nt++;
}

static int sc_mesh(scene *s, mesh_t *m)
{
    char err[256];
    int rc = mesh_from_doubles(s->v, s->nv, s->idx, s->nt, m, err, sizeof err);
    free(s->v);
    free(s->idx);
    if (rc)
        fprintf(stderr, "mesh_from_doubles: %s\n", err);
    return rc;
}

/* The hard cases of DESIGN.md section 5, small. */
static int make_hard(mesh_t *m, const char *kind, uint64_t seed)
{
    scene s;
    uint32_t n = 1500;
    sc_init(&s, n);
    uint64_t st = seed;
    for (uint32_t i = 0; i < n; i++) {
        double c[3] = {test_randf(&st), test_randf(&st), test_randf(&st)};
        double a[3], b[3], d[3];
        for (int k = 0; k < 3; k++) {
            a[k] = c[k] + 0.02 * test_randf(&st);
            b[k] = c[k] + 0.02 * test_randf(&st);
            d[k] = c[k] + 0.02 * test_randf(&st);
        }
        if (!strcmp(kind, "duplicates")) {
            if (i % 10) { /* 90 % the very same triangle */
                double t0[3] = {0, 0, 0}, t1[3] = {1, 0, 0}, t2[3] = {0, 1, 0};
                sc_tri(&s, t0, t1, t2);
                continue;
            }
        } else if (!strcmp(kind, "coplanar")) {
            a[2] = b[2] = d[2] = 0;
        } else if (!strcmp(kind, "slivers")) {
            double len = 0.5 + test_randf(&st);
            for (int k = 0; k < 3; k++) {
                b[k] = a[k] + len;
                d[k] = a[k] + len * 0.5 + 1e-4 * test_randf(&st);
            }
        } else if (!strcmp(kind, "degenerate")) {
            switch (i % 4) {
            case 0: /* a point */
                memcpy(b, a, sizeof b);
                memcpy(d, a, sizeof d);
                break;
            case 1: /* collinear */
                for (int k = 0; k < 3; k++)
                    d[k] = 0.5 * (a[k] + b[k]);
                break;
            case 2: /* two vertices equal */
                memcpy(d, b, sizeof d);
                break;
            default:
                break;
            }
        } else if (!strcmp(kind, "far")) {
            for (int k = 0; k < 3; k++) {
                a[k] += 1e7;
                b[k] += 1e7;
                d[k] += 1e7;
            }
        } else if (!strcmp(kind, "multiscale")) {
            double sc = pow(10.0, -6 + 9 * test_randf(&st));
            for (int k = 0; k < 3; k++) {
                b[k] = a[k] + sc * test_randf(&st);
                d[k] = a[k] + sc * test_randf(&st);
            }
        }
        sc_tri(&s, a, b, d);
    }
    return sc_mesh(&s, m);
}

static int build(const mesh_t *m, bvh_builder b, uint32_t max_leaf, bvh_t *t)
{
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    o.builder = b;
    o.max_leaf = max_leaf;
    char err[256];
    int rc = bvh_build(m, &o, t, err, sizeof err);
    if (rc)
        fprintf(stderr, "bvh_build: %s\n", err);
    return rc;
}

/* Parameters with every stop condition off but an iteration cap. */
static opt_params quiet(opt_method meth, uint64_t iters)
{
    opt_params p;
    opt_params_default(&p);
    p.method = meth;
    p.max_iterations = iters;
    p.threads = g_threads;
    p.time_limit_s = 0;
    p.target_cost = 0;
    p.epsilon = 0;
    return p;
}

/* The best-tree contract: exact recount, history[0] = input, nothing lower. */
static int check_result(const bvh_t *t, const mesh_t *m, const opt_params *p, const opt_result *r,
                        char *why, size_t n)
{
    char err[256];
    if (bvh_validate(t, m, err, sizeof err)) {
        snprintf(why, n, "invalid tree: %s", err);
        return 0;
    }
    double full = bvh_cost(t, p->cost);
    if (full != r->cost) {
        snprintf(why, n, "recount %.17g != reported %.17g", full, r->cost);
        return 0;
    }
    if (r->nhistory != r->iterations + 1 || r->history[0].cost != r->initial_cost) {
        snprintf(why, n, "history: %zu entries for %llu iterations", r->nhistory,
                 (unsigned long long)r->iterations);
        return 0;
    }
    for (size_t i = 0; i < r->nhistory; i++)
        if (r->history[i].cost < r->cost) {
            snprintf(why, n, "history[%zu] = %.17g below the returned %.17g", i,
                     r->history[i].cost, r->cost);
            return 0;
        }
    if (r->cost > r->initial_cost) {
        snprintf(why, n, "returned %.17g worse than input %.17g", r->cost, r->initial_cost);
        return 0;
    }
    if (!(r->max_drift < 1e-9)) {
        snprintf(why, n, "incremental cost drift %g", r->max_drift);
        return 0;
    }
    return 1;
}

#define CHECK_RESULT(t, m, p, r)                                                                   \
    do {                                                                                           \
        char why_[300];                                                                            \
        CHECKF(check_result(t, m, p, r, why_, sizeof why_), "%s", why_);                           \
    } while (0)

/* Runs p on a fresh tree of mesh m built with builder b; checks the contract. */
static int run_checked(const mesh_t *m, bvh_builder b, const opt_params *p, opt_result *r,
                       bvh_t *t, char *why, size_t n)
{
    if (build(m, b, 1, t)) {
        snprintf(why, n, "build failed");
        return 0;
    }
    char err[256];
    int rc = opt_run(t, m, p, r, err, sizeof err);
    if (rc) {
        snprintf(why, n, "opt_run: %s", err);
        return 0;
    }
    return check_result(t, m, p, r, why, n);
}

/* ---- names, defaults, parameters ---- */

static void test_names(void)
{
    const char *mn[] = {"none", "insertion", "rotation", "annealing"};
    for (int i = 0; i < 4; i++) {
        opt_method m = OPT_NONE;
        CHECK(!strcmp(opt_method_name((opt_method)i), mn[i]));
        CHECK(opt_method_parse(mn[i], &m) == 0 && (int)m == i);
    }
    const char *sn[] = {"comb", "area", "sum", "min", "random"};
    for (int i = 0; i < 5; i++) {
        opt_selection s = OPT_SEL_COMB;
        CHECK(!strcmp(opt_selection_name((opt_selection)i), sn[i]));
        CHECK(opt_selection_parse(sn[i], &s) == 0 && (int)s == i);
    }
    opt_method m = OPT_ROTATION;
    CHECK(opt_method_parse("bogus", &m) == -1 && m == OPT_ROTATION);
    opt_selection s = OPT_SEL_MIN;
    CHECK(opt_selection_parse("", &s) == -1 && s == OPT_SEL_MIN);
    CHECK(opt_method_parse(NULL, &m) == -1);
}

static void test_defaults(void)
{
    opt_params p;
    opt_params_default(&p);
    CHECK(p.method == OPT_INSERTION && p.selection == OPT_SEL_COMB);
    CHECK(p.batch == 0.01 && p.threads == 1);
    CHECK(p.cost.ct == 1.0 && p.cost.ci == 1.0);
    CHECK(p.cancel == NULL && p.progress == NULL && p.check_every == 0);
    /* finite termination without a time limit */
    CHECK(p.max_iterations > 0 || (p.epsilon > 0 && p.window > 0));
    char err[128];
    CHECK(opt_params_check(&p, err, sizeof err) == 0);
}

static void test_params_rejected(void)
{
    opt_params p;
    char err[128];
    double bad_batch[] = {0, -0.1, 1.5, NAN};
    for (int i = 0; i < 4; i++) {
        opt_params_default(&p);
        p.batch = bad_batch[i];
        CHECK(opt_params_check(&p, err, sizeof err) == BVH_EINVAL);
        CHECK(strstr(err, "batch"));
    }
    opt_params_default(&p);
    p.time_limit_s = -1;
    CHECK(opt_params_check(&p, err, sizeof err) == BVH_EINVAL);
    opt_params_default(&p);
    p.epsilon = 0.5;
    p.window = 0;
    CHECK(opt_params_check(&p, err, sizeof err) == BVH_EINVAL);
    opt_params_default(&p);
    p.cost.ct = 0;
    CHECK(opt_params_check(&p, err, sizeof err) == BVH_EINVAL);
    opt_params_default(&p);
    p.area_floor = 0;
    CHECK(opt_params_check(&p, err, sizeof err) == BVH_EINVAL);
    opt_params_default(&p);
    p.method = (opt_method)7;
    CHECK(opt_params_check(&p, err, sizeof err) == BVH_EINVAL);
}

static void test_insertion_needs_leaf_size_one(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 300, 5, 0.05) == 0);
    bvh_t t;
    CHECK(build(&m, BVH_BUILD_SAH_BINNED, 8, &t) == 0);
    int fat = 0;
    for (uint32_t i = 0; i < t.nnodes; i++)
        fat |= t.nodes[i].count > 1;
    opt_params p = quiet(OPT_INSERTION, 5);
    opt_result r;
    char err[256];
    int rc = opt_run(&t, &m, &p, &r, err, sizeof err);
    if (fat)
        CHECK(rc == BVH_EINVAL && strstr(err, "leaf"));
    opt_result_free(&r);
    /* rotations accept any leaf size */
    p = quiet(OPT_ROTATION, 20);
    p.check_every = 1;
    CHECK(opt_run(&t, &m, &p, &r, err, sizeof err) == 0);
    CHECK_RESULT(&t, &m, &p, &r);
    opt_result_free(&r);
    bvh_free(&t);
    mesh_free(&m);
}

static void test_none(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 200, 9, 0.05) == 0);
    bvh_t t, copy;
    CHECK(build(&m, BVH_BUILD_MEDIAN, 1, &t) == 0);
    char err[256];
    CHECK(bvh_copy(&copy, &t, err, sizeof err) == 0);
    opt_params p = quiet(OPT_NONE, 10);
    opt_result r;
    CHECK(opt_run(&t, &m, &p, &r, err, sizeof err) == 0);
    CHECK(!strcmp(r.stop_reason, "none") && r.nhistory == 1 && r.iterations == 0);
    CHECK(r.cost == r.initial_cost);
    CHECK(!memcmp(t.nodes, copy.nodes, t.nnodes * sizeof *t.nodes) && t.root == copy.root);
    opt_result_free(&r);
    bvh_free(&copy);
    bvh_free(&t);
    mesh_free(&m);
}

/* ---- validity ---- */

static void test_tiny_trees(void)
{
    for (uint32_t n = 1; n <= 4; n++) {
        mesh_t m;
        CHECK(test_soup(&m, n, 100 + n, 0.2) == 0);
        for (int meth = OPT_INSERTION; meth <= OPT_ANNEALING; meth++) {
            for (int b = 0; b < 2; b++) {
                opt_params p = quiet((opt_method)meth, 20);
                p.check_every = 1;
                p.batch = 1.0;
                opt_result r;
                bvh_t t;
                char why[300];
                int ok = run_checked(&m, b ? BVH_BUILD_SAH_BINNED : BVH_BUILD_MEDIAN, &p, &r, &t,
                                     why, sizeof why);
                opt_result_free(&r);
                bvh_free(&t);
                CHECKF(ok, "%u triangles, method %d: %s", n, meth, why);
            }
        }
        mesh_free(&m);
    }
}

static void test_soups_every_selection(void)
{
    for (uint64_t seed = 1; seed <= 2; seed++) {
        mesh_t m;
        CHECK(test_soup(&m, 1200, seed, 0.06) == 0);
        for (int sel = OPT_SEL_COMB; sel <= OPT_SEL_RANDOM; sel++) {
            for (int variant = 0; variant < 2; variant++) {
                opt_params p = quiet(OPT_INSERTION, 30);
                p.selection = (opt_selection)sel;
                p.check_every = 1;
                p.seed = seed;
                p.batch = 0.05;
                p.sweep_every = 7;
                if (variant) { /* the other knobs */
                    p.reject_worse = 1;
                    p.tabu = 0;
                    p.random_mix = 0;
                    p.stall_batches = 0;
                    p.sweep_every = 0;
                }
                opt_result r;
                bvh_t t;
                char why[300];
                int ok = run_checked(&m, seed == 1 ? BVH_BUILD_MEDIAN : BVH_BUILD_SAH_BINNED, &p,
                                     &r, &t, why, sizeof why);
                int moved = r.moved > 0;
                opt_result_free(&r);
                bvh_free(&t);
                CHECKF(ok, "seed %llu, selection %s, variant %d: %s", (unsigned long long)seed,
                       opt_selection_name((opt_selection)sel), variant, why);
                CHECK(moved);
            }
        }
        mesh_free(&m);
    }
}

static void test_hard_cases(void)
{
    const char *kinds[] = {"duplicates", "coplanar", "slivers", "degenerate", "far", "multiscale"};
    for (int k = 0; k < 6; k++) {
        mesh_t m;
        CHECKF(make_hard(&m, kinds[k], 77 + (uint64_t)k) == 0, "%s", kinds[k]);
        for (int meth = OPT_INSERTION; meth <= OPT_ANNEALING; meth++) {
            opt_params p = quiet((opt_method)meth, meth == OPT_INSERTION ? 25 : 12);
            p.check_every = 1;
            p.batch = 0.03;
            p.sweep_every = 10;
            opt_result r;
            bvh_t t;
            char why[300];
            int ok = run_checked(&m, BVH_BUILD_SAH_BINNED, &p, &r, &t, why, sizeof why);
            opt_result_free(&r);
            bvh_free(&t);
            CHECKF(ok, "%s, method %s: %s", kinds[k], opt_method_name((opt_method)meth), why);
        }
        /* the default measure on this scene, with random mixing off */
        opt_params p = quiet(OPT_INSERTION, 15);
        p.check_every = 1;
        p.random_mix = 0;
        p.stall_batches = 0;
        opt_result r;
        bvh_t t;
        char why[300];
        int ok = run_checked(&m, BVH_BUILD_MEDIAN, &p, &r, &t, why, sizeof why);
        opt_result_free(&r);
        bvh_free(&t);
        CHECKF(ok, "%s, comb from median: %s", kinds[k], why);
        mesh_free(&m);
    }
}

/* ---- best tree, drift, determinism ---- */

static void test_drift_many_moves(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 3000, 11, 0.05) == 0);
    opt_params p = quiet(OPT_INSERTION, 200);
    p.selection = OPT_SEL_RANDOM;
    p.check_every = 20;
    p.sweep_every = 0;
    opt_result r;
    bvh_t t;
    char why[300];
    int ok = run_checked(&m, BVH_BUILD_SAH_BINNED, &p, &r, &t, why, sizeof why);
    uint64_t moved = r.moved;
    double drift = r.max_drift;
    opt_result_free(&r);
    bvh_free(&t);
    mesh_free(&m);
    CHECKF(ok, "%s", why);
    CHECKF(moved >= 5000, "only %llu moves", (unsigned long long)moved);
    CHECKF(drift < 1e-9, "drift %g", drift);
}

static void test_returns_best_when_worse(void)
{
    /* accepting every step makes later batches worse than earlier ones */
    mesh_t m;
    CHECK(test_soup(&m, 2000, 21, 0.08) == 0);
    opt_params p = quiet(OPT_INSERTION, 120);
    p.selection = OPT_SEL_RANDOM;
    p.batch = 0.05;
    p.sweep_every = 0;
    opt_result r;
    bvh_t t;
    char why[300];
    int ok = run_checked(&m, BVH_BUILD_SAH_BINNED, &p, &r, &t, why, sizeof why);
    int worse_later = 0;
    for (size_t i = 1; i < r.nhistory; i++)
        worse_later |= r.history[i].cost > r.cost && i > r.best_iteration;
    int best_entry = r.history[r.best_iteration].cost == r.cost;
    opt_result_free(&r);
    bvh_free(&t);
    mesh_free(&m);
    CHECKF(ok, "%s", why);
    CHECK(best_entry);
    CHECK(worse_later); /* so the test really exercised going back */
}

static void test_best_copy_path(void)
{
    /* a tiny log cap is not settable; a long wander without a new best forces
     * the log past its cap on a small tree: 4096 entries + n/8 */
    mesh_t m;
    CHECK(test_soup(&m, 400, 23, 0.1) == 0);
    opt_params p = quiet(OPT_INSERTION, 400);
    p.selection = OPT_SEL_RANDOM;
    p.batch = 0.5;
    p.sweep_every = 0;
    p.check_every = 50;
    opt_result r;
    bvh_t t;
    char why[300];
    int ok = run_checked(&m, BVH_BUILD_SAH_SWEEP, &p, &r, &t, why, sizeof why);
    uint64_t copies = r.best_copies;
    /* the run ended worse than its best, so the returned tree is the copy */
    int went_back = r.nhistory > 1 && r.history[r.nhistory - 1].cost > r.cost;
    opt_result_free(&r);
    bvh_free(&t);
    mesh_free(&m);
    CHECKF(ok, "%s", why);
    CHECKF(copies > 0, "the best tree was never copied out of the log");
    CHECK(went_back);
}

static void test_determinism(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 1500, 31, 0.06) == 0);
    for (int meth = OPT_INSERTION; meth <= OPT_ANNEALING; meth++) {
        bvh_t t[3];
        opt_result r[3];
        uint64_t seeds[3] = {5, 5, 6};
        for (int i = 0; i < 3; i++) {
            opt_params p = quiet((opt_method)meth, 40);
            p.seed = seeds[i];
            p.sweep_every = 10;
            char why[300];
            int ok = run_checked(&m, BVH_BUILD_SAH_BINNED, &p, &r[i], &t[i], why, sizeof why);
            CHECKF(ok, "%s", why);
        }
        CHECK(t[0].root == t[1].root && t[0].nnodes == t[1].nnodes);
        CHECK(!memcmp(t[0].nodes, t[1].nodes, t[0].nnodes * sizeof *t[0].nodes));
        CHECK(r[0].nhistory == r[1].nhistory);
        for (size_t i = 0; i < r[0].nhistory; i++)
            CHECK(r[0].history[i].cost == r[1].history[i].cost &&
                  r[0].history[i].moved == r[1].history[i].moved);
        if (meth != OPT_ROTATION) /* greedy rotations do not draw random numbers */
            CHECK(memcmp(t[0].nodes, t[2].nodes, t[0].nnodes * sizeof *t[0].nodes) ||
                  r[0].cost != r[2].cost);
        for (int i = 0; i < 3; i++) {
            opt_result_free(&r[i]);
            bvh_free(&t[i]);
        }
    }
    mesh_free(&m);
}

/* ---- stop conditions ---- */

typedef struct counter {
    uint64_t calls, last;
    int monotone;
} counter;

static void on_progress(void *ctx, const opt_progress *e)
{
    counter *c = ctx;
    c->calls++;
    if (e->iteration != c->last + 1)
        c->monotone = 0;
    c->last = e->iteration;
}

static void test_stop_max_iterations(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 800, 41, 0.05) == 0);
    opt_params p = quiet(OPT_INSERTION, 7);
    counter cnt = {0, 0, 1};
    p.progress = on_progress;
    p.progress_ctx = &cnt;
    opt_result r;
    bvh_t t;
    char why[300];
    int ok = run_checked(&m, BVH_BUILD_MEDIAN, &p, &r, &t, why, sizeof why);
    CHECKF(ok, "%s", why);
    CHECK(!strcmp(r.stop_reason, "max_iterations") && r.iterations == 7);
    CHECK(cnt.calls == 7 && cnt.monotone);
    opt_result_free(&r);
    bvh_free(&t);
    mesh_free(&m);
}

static void test_stop_target_cost(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 1500, 43, 0.05) == 0);
    bvh_t t;
    CHECK(build(&m, BVH_BUILD_MEDIAN, 1, &t) == 0);
    double c0 = bvh_cost(&t, BVH_COST_DEFAULT);
    bvh_free(&t);
    opt_params p = quiet(OPT_INSERTION, 0);
    p.target_cost = 0.97 * c0;
    opt_result r;
    char why[300];
    int ok = run_checked(&m, BVH_BUILD_MEDIAN, &p, &r, &t, why, sizeof why);
    CHECKF(ok, "%s", why);
    CHECK(!strcmp(r.stop_reason, "target_cost") && r.cost <= p.target_cost);
    opt_result_free(&r);
    bvh_free(&t);
    mesh_free(&m);
}

static void test_stop_converged(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 800, 47, 0.05) == 0);
    opt_params p = quiet(OPT_INSERTION, 0);
    p.window = 4;
    p.epsilon = 0.5; /* no window of 4 batches gains 50 % */
    opt_result r;
    bvh_t t;
    char why[300];
    int ok = run_checked(&m, BVH_BUILD_SAH_BINNED, &p, &r, &t, why, sizeof why);
    CHECKF(ok, "%s", why);
    CHECK(!strcmp(r.stop_reason, "converged") && r.iterations == 4);
    opt_result_free(&r);
    bvh_free(&t);
    /* hill climbing ends at its local minimum by itself */
    p = quiet(OPT_ROTATION, 0);
    ok = run_checked(&m, BVH_BUILD_MEDIAN, &p, &r, &t, why, sizeof why);
    CHECKF(ok, "%s", why);
    CHECK(!strcmp(r.stop_reason, "converged") && r.history[r.nhistory - 1].moved == 0);
    opt_result_free(&r);
    bvh_free(&t);
    mesh_free(&m);
}

static void test_stop_time_limit(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 2000, 53, 0.05) == 0);
    for (int meth = OPT_INSERTION; meth <= OPT_ANNEALING; meth++) {
        opt_params p = quiet((opt_method)meth, 0);
        p.time_limit_s = 0.05;
        if (meth == OPT_ANNEALING)
            p.anneal_alpha = 0.999999; /* never freezes within the limit */
        if (meth == OPT_ROTATION)
            break; /* converges by itself; covered by the annealing case */
        opt_result r;
        bvh_t t;
        char why[300];
        int ok = run_checked(&m, BVH_BUILD_MEDIAN, &p, &r, &t, why, sizeof why);
        CHECKF(ok, "%s", why);
        CHECKF(!strcmp(r.stop_reason, "time_limit"), "method %d: %s", meth, r.stop_reason);
        opt_result_free(&r);
        bvh_free(&t);
    }
    mesh_free(&m);
}

static void test_stop_cancel_before(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 500, 59, 0.05) == 0);
    atomic_int flag = 1;
    opt_params p = quiet(OPT_INSERTION, 0);
    p.cancel = &flag;
    opt_result r;
    bvh_t t;
    char why[300];
    int ok = run_checked(&m, BVH_BUILD_MEDIAN, &p, &r, &t, why, sizeof why);
    CHECKF(ok, "%s", why);
    CHECK(!strcmp(r.stop_reason, "cancelled") && r.iterations == 0 && r.cost == r.initial_cost);
    opt_result_free(&r);
    bvh_free(&t);
    mesh_free(&m);
}

typedef struct canceller {
    atomic_int *flag;
    atomic_int *started;
    long delay_ns; /* after the first batch, before cancelling */
} canceller;

static void *cancel_thread(void *arg)
{
    canceller *c = arg;
    while (!atomic_load(c->started)) {
        struct timespec ts = {0, 100000};
        nanosleep(&ts, NULL);
    }
    struct timespec ts = {0, c->delay_ns};
    if (c->delay_ns)
        nanosleep(&ts, NULL);
    atomic_store(c->flag, 1);
    return NULL;
}

static void mark_started(void *ctx, const opt_progress *e)
{
    (void)e;
    atomic_store((atomic_int *)ctx, 1);
}

static void test_cancel_from_thread(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 3000, 61, 0.05) == 0);
    for (int meth = OPT_INSERTION; meth <= OPT_ANNEALING; meth += 2) {
        atomic_int flag = 0, started = 0;
        canceller cc = {&flag, &started, 20000000};
        opt_params p = quiet((opt_method)meth, 0);
        p.cancel = &flag;
        p.progress = mark_started;
        p.progress_ctx = &started;
        p.anneal_alpha = 0.999999;
        pthread_t th;
        CHECK(pthread_create(&th, NULL, cancel_thread, &cc) == 0);
        opt_result r;
        bvh_t t;
        char why[300];
        int ok = run_checked(&m, BVH_BUILD_MEDIAN, &p, &r, &t, why, sizeof why);
        atomic_store(&started, 1); /* lets the thread finish even if the run failed */
        pthread_join(th, NULL);
        CHECKF(ok, "%s", why);
        CHECKF(!strcmp(r.stop_reason, "cancelled"), "method %d: %s", meth, r.stop_reason);
        CHECK(r.iterations >= 1);
        opt_result_free(&r);
        bvh_free(&t);
    }
    mesh_free(&m);
}

static void test_time_limit_inside_batch(void)
{
    /* One batch of every inner node takes far longer than a few ms: the limit
     * must cut it short rather than wait for its end. The limit counts from
     * the start of opt_run, so a process descheduled before its first batch
     * stops with 0 iterations; such attempts are retried with a longer limit
     * (each attempt must still stop by the limit, with at most one batch). */
    mesh_t m;
    CHECK(test_soup(&m, 6000, 57, 0.05) == 0);
    int cut = 0;
    for (int attempt = 0; attempt < 6 && !cut; attempt++) {
        opt_params p = quiet(OPT_INSERTION, 0);
        p.batch = 1.0;
        p.time_limit_s = 0.002 * (double)(attempt + 1); /* 2 .. 12 ms, all below one batch */
        opt_result r;
        bvh_t t;
        char why[300];
        int ok = run_checked(&m, BVH_BUILD_MEDIAN, &p, &r, &t, why, sizeof why);
        CHECKF(ok, "%s", why);
        CHECKF(!strcmp(r.stop_reason, "time_limit") && r.iterations <= 1, "%s after %llu",
               r.stop_reason, (unsigned long long)r.iterations);
        if (r.iterations == 1) {
            CHECKF(r.history[1].moved < opt_candidates(&t), "moved %llu",
                   (unsigned long long)r.history[1].moved);
            cut = 1;
        }
        opt_result_free(&r);
        bvh_free(&t);
    }
    CHECKF(cut, "no attempt ran a batch before its time limit");
    mesh_free(&m);
}

/* A caterpillar: every inner node has a leaf child, depth = n. */
static void test_deep_chain_tree(void)
{
    uint32_t n = 3000;
    mesh_t m;
    CHECK(test_soup(&m, n, 63, 0.02) == 0);
    bvh_t t;
    char err[256];
    CHECK(test_chain_tree(&t, &m, 1, err, sizeof err) == 0);
    CHECK(bvh_validate(&t, &m, err, sizeof err) == 0);
    CHECK(bvh_depth(&t) == n);
    for (int meth = OPT_INSERTION; meth <= OPT_ANNEALING; meth++) {
        bvh_t w;
        CHECK(bvh_copy(&w, &t, err, sizeof err) == 0);
        opt_params p = quiet((opt_method)meth, 5);
        p.check_every = 1;
        p.sweep_every = 2;
        opt_result r;
        int rc = opt_run(&w, &m, &p, &r, err, sizeof err);
        CHECKF(rc == 0, "%s", err);
        CHECK_RESULT(&w, &m, &p, &r);
        CHECK(r.cost < r.initial_cost);
        opt_result_free(&r);
        bvh_free(&w);
    }
    bvh_free(&t);
    mesh_free(&m);
}

/* ---- threads ---- */

/* Runs p from builder b's tree of m with threads = 1, 2, 3 and 4 and
 * threads_exact (a tree check and a recount after every batch): the same tree
 * and the same history each time (the exact mode's parallel phases give
 * exactly the one-thread result). */
static int same_for_threads(const mesh_t *m, bvh_builder b, opt_params p, char *why, size_t n)
{
    bvh_t t0;
    opt_result r0;
    p.threads = 1;
    p.check_every = 1;
    p.threads_exact = 1;
    if (!run_checked(m, b, &p, &r0, &t0, why, n))
        return 0;
    int ok = 1;
    for (uint32_t th = 2; th <= 4 && ok; th++) {
        bvh_t t;
        opt_result r;
        p.threads = th;
        ok = run_checked(m, b, &p, &r, &t, why, n);
        if (ok && (t.root != t0.root || memcmp(t.nodes, t0.nodes, t.nnodes * sizeof *t.nodes))) {
            snprintf(why, n, "threads %u: another tree than one thread's", th);
            ok = 0;
        }
        if (ok && (r.nhistory != r0.nhistory || r.cost != r0.cost || r.moved != r0.moved)) {
            snprintf(why, n, "threads %u: %zu entries, cost %.17g, moved %llu; one thread %zu, "
                     "%.17g, %llu", th, r.nhistory, r.cost, (unsigned long long)r.moved,
                     r0.nhistory, r0.cost, (unsigned long long)r0.moved);
            ok = 0;
        }
        for (size_t i = 0; ok && i < r.nhistory; i++)
            if (r.history[i].cost != r0.history[i].cost || r.history[i].moved != r0.history[i].moved) {
                snprintf(why, n, "threads %u: history[%zu] %.17g / %llu, one thread %.17g / %llu",
                         th, i, r.history[i].cost, (unsigned long long)r.history[i].moved,
                         r0.history[i].cost, (unsigned long long)r0.history[i].moved);
                ok = 0;
            }
        if (ok && r.threads != th) {
            snprintf(why, n, "threads %u: the result says %u", th, r.threads);
            ok = 0;
        }
        opt_result_free(&r);
        bvh_free(&t);
    }
    opt_result_free(&r0);
    bvh_free(&t0);
    return ok;
}

/* The insertion settings the thread tests run (variant 0-3): the defaults,
 * reject_worse without tabu, random selection with treelet 10, area
 * selection with large batches. */
static opt_params threads_variant(uint64_t seed, int variant)
{
    opt_params p = quiet(OPT_INSERTION, 24);
    p.seed = seed;
    p.batch = 0.03;
    p.sweep_every = 3;
    if (variant == 1) {
        p.reject_worse = 1;
        p.tabu = 0;
    } else if (variant == 2) {
        p.selection = OPT_SEL_RANDOM;
        p.treelet = 10;
    } else if (variant == 3) {
        p.selection = OPT_SEL_AREA;
        p.random_mix = 0;
        p.stall_batches = 0;
        p.batch = 0.2;
    }
    return p;
}

static void test_threads_same_tree(void)
{
    char why[300];
    mesh_t m;
    for (uint64_t seed = 1; seed <= 2; seed++) {
        CHECK(test_soup(&m, 4000, 200 + seed, 0.05) == 0);
        for (int variant = 0; variant < 4; variant++) {
            opt_params p = threads_variant(seed, variant);
            int ok = same_for_threads(&m, seed == 1 ? BVH_BUILD_SAH_BINNED : BVH_BUILD_MEDIAN, p,
                                      why, sizeof why);
            CHECKF(ok, "soup seed %llu, variant %d: %s", (unsigned long long)seed, variant, why);
        }
        mesh_free(&m);
    }
    const char *kinds[] = {"duplicates", "coplanar", "slivers", "degenerate", "far", "multiscale"};
    for (int k = 0; k < 6; k++) {
        CHECK(make_hard(&m, kinds[k], 300 + (uint64_t)k) == 0);
        opt_params p = quiet(OPT_INSERTION, 16);
        p.batch = 0.05;
        p.sweep_every = 2;
        int ok = same_for_threads(&m, BVH_BUILD_SAH_BINNED, p, why, sizeof why);
        mesh_free(&m);
        CHECKF(ok, "%s: %s", kinds[k], why);
    }
    /* tiny trees: fewer pieces than threads, or none */
    for (uint32_t n = 1; n <= 9; n += 4) {
        CHECK(test_soup(&m, n, 400 + n, 0.2) == 0);
        opt_params p = quiet(OPT_INSERTION, 6);
        p.batch = 1.0;
        p.sweep_every = 1;
        int ok = same_for_threads(&m, BVH_BUILD_MEDIAN, p, why, sizeof why);
        mesh_free(&m);
        CHECKF(ok, "%u triangles: %s", n, why);
    }
}

/* The default (fast) mode: two runs of p at each of threads = 2, 3 and 4 (a
 * tree check and a recount after every batch) give the same tree and history,
 * and a final cost within tol (relative) of one thread's. */
static int fast_repeatable(const mesh_t *m, bvh_builder b, opt_params p, double tol, char *why,
                           size_t n)
{
    bvh_t t0;
    opt_result r0;
    p.threads = 1;
    p.check_every = 1;
    if (!run_checked(m, b, &p, &r0, &t0, why, n))
        return 0;
    int ok = 1;
    for (uint32_t th = 2; th <= 4 && ok; th++) {
        bvh_t t[2];
        opt_result r[2];
        p.threads = th;
        int have = 0;
        for (; have < 2 && ok; have++)
            ok = run_checked(m, b, &p, &r[have], &t[have], why, n);
        if (!ok)
            have--;
        if (ok && (t[1].root != t[0].root ||
                   memcmp(t[1].nodes, t[0].nodes, t[0].nnodes * sizeof *t[0].nodes))) {
            snprintf(why, n, "threads %u: two runs, two trees", th);
            ok = 0;
        }
        if (ok && (r[1].nhistory != r[0].nhistory || r[1].moved != r[0].moved ||
                   r[1].planned != r[0].planned)) {
            snprintf(why, n, "threads %u: two runs, %zu / %zu entries, %llu / %llu planned", th,
                     r[0].nhistory, r[1].nhistory, (unsigned long long)r[0].planned,
                     (unsigned long long)r[1].planned);
            ok = 0;
        }
        for (size_t i = 0; ok && i < r[0].nhistory; i++)
            if (r[1].history[i].cost != r[0].history[i].cost ||
                r[1].history[i].moved != r[0].history[i].moved) {
                snprintf(why, n, "threads %u: two runs differ at history[%zu]", th, i);
                ok = 0;
            }
        if (ok && r[0].threads != th) {
            snprintf(why, n, "threads %u: the result says %u", th, r[0].threads);
            ok = 0;
        }
        if (ok && r[0].cost > r0.cost * (1 + tol)) {
            snprintf(why, n, "threads %u: cost %.9g, one thread %.9g", th, r[0].cost, r0.cost);
            ok = 0;
        }
        for (int k = 0; k < have; k++) {
            opt_result_free(&r[k]);
            bvh_free(&t[k]);
        }
    }
    opt_result_free(&r0);
    bvh_free(&t0);
    return ok;
}

static void test_threads_fast(void)
{
    char why[300];
    mesh_t m;
    for (uint64_t seed = 1; seed <= 2; seed++) {
        CHECK(test_soup(&m, 4000, 200 + seed, 0.05) == 0);
        for (int variant = 0; variant < 4; variant++) {
            opt_params p = threads_variant(seed, variant);
            int ok = fast_repeatable(&m, seed == 1 ? BVH_BUILD_SAH_BINNED : BVH_BUILD_MEDIAN, p,
                                     0.01, why, sizeof why);
            CHECKF(ok, "soup seed %llu, variant %d: %s", (unsigned long long)seed, variant, why);
        }
        mesh_free(&m);
    }
    const char *kinds[] = {"duplicates", "coplanar", "slivers", "degenerate", "far", "multiscale"};
    for (int k = 0; k < 6; k++) {
        CHECK(make_hard(&m, kinds[k], 300 + (uint64_t)k) == 0);
        opt_params p = quiet(OPT_INSERTION, 16);
        p.batch = 0.05;
        p.sweep_every = 2;
        int ok = fast_repeatable(&m, BVH_BUILD_SAH_BINNED, p, 0.05, why, sizeof why);
        mesh_free(&m);
        CHECKF(ok, "%s: %s", kinds[k], why);
    }
    for (uint32_t n = 1; n <= 9; n += 4) {
        CHECK(test_soup(&m, n, 400 + n, 0.2) == 0);
        opt_params p = quiet(OPT_INSERTION, 6);
        p.batch = 1.0;
        p.sweep_every = 1;
        int ok = fast_repeatable(&m, BVH_BUILD_MEDIAN, p, 0.05, why, sizeof why);
        mesh_free(&m);
        CHECKF(ok, "%u triangles: %s", n, why);
    }
}

/* Five runs of a fixed number of batches at threads = 2 give one tree. */
static void test_threads_repeatable(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 6000, 211, 0.05) == 0);
    bvh_t first;
    opt_result r0;
    opt_params p = quiet(OPT_INSERTION, 30);
    p.threads = 2;
    p.sweep_every = 4;
    char why[300];
    CHECKF(run_checked(&m, BVH_BUILD_SAH_BINNED, &p, &r0, &first, why, sizeof why), "%s", why);
    for (int rep = 1; rep < 5; rep++) {
        bvh_t t;
        opt_result r;
        CHECKF(run_checked(&m, BVH_BUILD_SAH_BINNED, &p, &r, &t, why, sizeof why), "%s", why);
        int same = t.root == first.root &&
                   !memcmp(t.nodes, first.nodes, t.nnodes * sizeof *t.nodes) &&
                   r.nhistory == r0.nhistory && r.cost == r0.cost;
        for (size_t i = 0; same && i < r.nhistory; i++)
            same = r.history[i].cost == r0.history[i].cost;
        opt_result_free(&r);
        bvh_free(&t);
        CHECKF(same, "rerun %d differs from the first", rep);
    }
    opt_result_free(&r0);
    bvh_free(&first);
    mesh_free(&m);
}

/* A cancel arriving from another thread while a batch runs cuts that batch
 * short: every batch moves every candidate, the canceller fires as soon as
 * the first batch has been reported. A batch that ends before the flag is
 * seen is retried (the check is that the stop lands inside a batch, not when). */
static void test_cancel_inside_batch(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 8000, 213, 0.05) == 0);
    int cut = 0;
    for (int attempt = 0; attempt < 6 && !cut; attempt++) {
        atomic_int flag = 0, started = 0;
        canceller cc = {&flag, &started, 0};
        opt_params p = quiet(OPT_INSERTION, 0);
        p.batch = 1.0;
        p.sweep_every = 1;
        p.cancel = &flag;
        p.progress = mark_started;
        p.progress_ctx = &started;
        pthread_t th;
        CHECK(pthread_create(&th, NULL, cancel_thread, &cc) == 0);
        opt_result r;
        bvh_t t;
        char why[300];
        int ok = run_checked(&m, BVH_BUILD_MEDIAN, &p, &r, &t, why, sizeof why);
        atomic_store(&started, 1);
        pthread_join(th, NULL);
        CHECKF(ok, "%s", why);
        CHECKF(!strcmp(r.stop_reason, "cancelled"), "%s", r.stop_reason);
        CHECK(r.iterations >= 1);
        uint64_t last = r.history[r.nhistory - 1].moved;
        if (r.iterations >= 2 && last < opt_candidates(&t))
            cut = 1;
        opt_result_free(&r);
        bvh_free(&t);
    }
    CHECKF(cut, "no cancel landed inside a batch");
    mesh_free(&m);
}

/* ---- quality ---- */

/* Clusters of small triangles plus a few long ones: a spatial median tree
 * splits them badly. */
static int make_clustered(mesh_t *m, uint32_t n, uint64_t seed)
{
    scene s;
    sc_init(&s, n);
    uint64_t st = seed;
    double centres[8][3];
    for (int c = 0; c < 8; c++)
        for (int k = 0; k < 3; k++)
            centres[c][k] = test_randf(&st) * (k ? 1 : 10);
    for (uint32_t i = 0; i < n; i++) {
        double p[3][3];
        const double *c = centres[test_rand(&st) % 8];
        double size = i % 50 == 0 ? 2.0 : 0.01;
        double base[3];
        for (int k = 0; k < 3; k++)
            base[k] = c[k] + 0.3 * (test_randf(&st) - 0.5);
        for (int j = 0; j < 3; j++)
            for (int k = 0; k < 3; k++)
                p[j][k] = base[k] + size * (test_randf(&st) - 0.5);
        sc_tri(&s, p[0], p[1], p[2]);
    }
    return sc_mesh(&s, m);
}

static void test_insertion_from_median_gains(void)
{
    mesh_t m;
    CHECK(make_clustered(&m, 4000, 71) == 0);
    bvh_t t;
    CHECK(build(&m, BVH_BUILD_SAH_BINNED, 1, &t) == 0);
    double sah = bvh_cost(&t, BVH_COST_DEFAULT);
    bvh_free(&t);
    opt_params p = quiet(OPT_INSERTION, 150);
    opt_result r;
    char why[300];
    int ok = run_checked(&m, BVH_BUILD_MEDIAN, &p, &r, &t, why, sizeof why);
    CHECKF(ok, "%s", why);
    double gain = 1 - r.cost / r.initial_cost;
    CHECKF(gain > 0.25 && r.cost < sah, "median %.3f -> %.3f (%.1f %%), binned SAH %.3f",
           r.initial_cost, r.cost, 100 * gain, sah);
    opt_result_free(&r);
    bvh_free(&t);
    mesh_free(&m);
}

static void test_rotation_and_annealing(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 1500, 73, 0.05) == 0);
    for (int meth = OPT_ROTATION; meth <= OPT_ANNEALING; meth++) {
        for (int b = 0; b < 2; b++) {
            opt_params p = quiet((opt_method)meth, 60);
            p.check_every = 1;
            p.anneal_alpha = 0.9;
            opt_result r;
            bvh_t t;
            char why[300];
            int ok = run_checked(&m, b ? BVH_BUILD_SAH_BINNED : BVH_BUILD_MEDIAN, &p, &r, &t, why,
                                 sizeof why);
            CHECKF(ok, "%s: %s", opt_method_name((opt_method)meth), why);
            if (!b)
                CHECKF(r.cost < 0.97 * r.initial_cost, "%s from median: %.3f -> %.3f",
                       opt_method_name((opt_method)meth), r.initial_cost, r.cost);
            opt_result_free(&r);
            bvh_free(&t);
        }
    }
    mesh_free(&m);
}

/* ---- the pieces against brute force ---- */

/* Brute force over every node of the tree (leaves included). The search prunes
 * with two bounds (a queued node's own cost, and its induced cost plus SA(I)
 * for what lies below), so the boxes range from far smaller to far larger
 * than the tree's nodes, and the trees include many identical boxes. */
static void search_vs_brute(const char *what, const bvh_t *t, uint64_t seed)
{
    opt_params p = quiet(OPT_INSERTION, 1);
    opt_ctx c;
    memset(&c, 0, sizeof c);
    c.t = (bvh_t *)t;
    c.p = &p;
    const bvh_node *root = &t->nodes[t->root];
    uint64_t st = seed;
    for (int trial = 0; trial < 80; trial++) {
        float lo[3], hi[3];
        double wscale = trial % 4 == 0 ? 2.0 : trial % 4 == 1 ? 1e-3 : 0.3;
        for (int k = 0; k < 3; k++) {
            double ext = (double)root->hi[k] - root->lo[k];
            float a = (float)(root->lo[k] + ext * test_randf(&st));
            float w = (float)(wscale * ext * test_randf(&st) * test_randf(&st));
            lo[k] = a;
            hi[k] = trial % 8 == 7 ? a : a + w; /* some flat boxes */
        }
        uint32_t got = opt_search(&c, lo, hi);
        double best = INFINITY, gotc = 0;
        for (uint32_t n = 0; n < t->nnodes; n++) {
            double cost = aabb_union_area(t->nodes[n].lo, t->nodes[n].hi, lo, hi);
            for (uint32_t a = t->nodes[n].parent; a != BVH_NONE; a = t->nodes[a].parent)
                cost += aabb_union_area(t->nodes[a].lo, t->nodes[a].hi, lo, hi) -
                        aabb_area(t->nodes[a].lo, t->nodes[a].hi);
            if (cost < best)
                best = cost;
            if (n == got)
                gotc = cost;
        }
        CHECKF(gotc <= best * (1 + 1e-12), "%s trial %d: search %.17g, brute force %.17g", what,
               trial, gotc, best);
    }
    opt_search_free(&c);
}

static void test_search_is_exact(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 600, 81, 0.1) == 0);
    bvh_t t;
    CHECK(build(&m, BVH_BUILD_MEDIAN, 1, &t) == 0);
    search_vs_brute("soup", &t, 5);
    bvh_free(&t);
    mesh_free(&m);
    const char *kinds[] = {"duplicates", "multiscale", "slivers", "degenerate"};
    for (int i = 0; i < 4; i++) {
        CHECK(make_hard(&m, kinds[i], 83 + (uint64_t)i) == 0);
        CHECK(build(&m, BVH_BUILD_SAH_BINNED, 1, &t) == 0);
        search_vs_brute(kinds[i], &t, 7 + (uint64_t)i);
        bvh_free(&t);
        mesh_free(&m);
    }
}

static int cmp_desc(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x > y ? -1 : x < y ? 1 : 0;
}

static void test_topk_selection(void)
{
    mesh_t m;
    CHECK(make_hard(&m, "degenerate", 91) == 0);
    bvh_t t;
    CHECK(build(&m, BVH_BUILD_MEDIAN, 1, &t) == 0);
    for (int sel = OPT_SEL_COMB; sel <= OPT_SEL_MIN; sel++) {
        opt_params p = quiet(OPT_INSERTION, 1);
        p.selection = (opt_selection)sel;
        p.tabu = 0;
        opt_ctx c;
        memset(&c, 0, sizeof c);
        c.t = &t;
        c.p = &p;
        double inner;
        bvh_cost_sums(&t, &inner, &c.leaf);
        opt_par_start(&c, g_threads); /* the per-thread top-k, merged */
        CHECK(c.nthreads == g_threads);
        size_t k = 37;
        size_t n = opt_select_batch(&c, k, 0.0);
        opt_par_stop(&c, NULL);
        CHECK(n == k);
        /* brute force: every candidate's measure (recomputed), sorted */
        double *all = malloc(t.nnodes * sizeof *all);
        size_t na = 0;
        double sl = 0;
        for (uint32_t i = 0; i < t.nnodes; i++)
            if (bvh_is_leaf(&t.nodes[i]))
                sl += aabb_area(t.nodes[i].lo, t.nodes[i].hi);
        double fl = fmax(p.area_floor * (sl / t.ntris),
                         1e-12 * aabb_area(t.nodes[t.root].lo, t.nodes[t.root].hi));
        for (uint32_t i = 0; i < t.nnodes; i++) {
            const bvh_node *nd = &t.nodes[i];
            if (bvh_is_leaf(nd) || nd->parent == BVH_NONE || nd->parent == t.root)
                continue;
            double a = aabb_area(nd->lo, nd->hi);
            double al = fmax(aabb_area(t.nodes[nd->left].lo, t.nodes[nd->left].hi), fl);
            double ar = fmax(aabb_area(t.nodes[nd->right].lo, t.nodes[nd->right].hi), fl);
            double v = sel == OPT_SEL_AREA ? a
                       : sel == OPT_SEL_SUM ? a / (0.5 * (al + ar))
                       : sel == OPT_SEL_MIN ? a / fmin(al, ar)
                                            : a / (0.5 * (al + ar)) * (a / fmin(al, ar)) * a;
            CHECK(isfinite(v));
            all[na++] = v;
        }
        qsort(all, na, sizeof *all, cmp_desc);
        for (size_t j = 0; j < k; j++) {
            CHECKF(c.sel_key[j] == all[j], "selection %d, rank %zu: %g vs %g", sel, j, c.sel_key[j],
                   all[j]);
            uint32_t x = c.sel_list[j];
            CHECK(x != t.root && t.nodes[x].parent != t.root && !bvh_is_leaf(&t.nodes[x]));
        }
        free(all);
        opt_insert_free(&c);
    }
    bvh_free(&t);
    mesh_free(&m);
}

static void test_random_picks_distinct(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 500, 93, 0.05) == 0);
    bvh_t t;
    CHECK(build(&m, BVH_BUILD_SAH_BINNED, 1, &t) == 0);
    uint32_t cand = opt_candidates(&t);
    size_t ks[3] = {10, cand / 2, cand}; /* rejection sampling and selection sampling */
    for (int i = 0; i < 3; i++) {
        opt_params p = quiet(OPT_INSERTION, 1);
        p.selection = OPT_SEL_RANDOM;
        opt_ctx c;
        memset(&c, 0, sizeof c);
        c.t = &t;
        c.p = &p;
        c.rng = 3;
        size_t n = opt_select_batch(&c, ks[i], 0);
        CHECK(n == ks[i]);
        unsigned char *seen = calloc(t.nnodes, 1);
        for (size_t j = 0; j < n; j++) {
            uint32_t x = c.sel_list[j];
            CHECK(!seen[x]);
            seen[x] = 1;
            CHECK(x != t.root && t.nodes[x].parent != t.root && !bvh_is_leaf(&t.nodes[x]));
        }
        free(seen);
        opt_insert_free(&c);
    }
    bvh_free(&t);
    mesh_free(&m);
}

/* the cases that run the optimizer, once per thread count */
BOTH(test_insertion_needs_leaf_size_one)
BOTH(test_none)
BOTH(test_tiny_trees)
BOTH(test_soups_every_selection)
BOTH(test_hard_cases)
BOTH(test_drift_many_moves)
BOTH(test_returns_best_when_worse)
BOTH(test_best_copy_path)
BOTH(test_determinism)
BOTH(test_stop_max_iterations)
BOTH(test_stop_target_cost)
BOTH(test_stop_converged)
BOTH(test_stop_time_limit)
BOTH(test_stop_cancel_before)
BOTH(test_cancel_from_thread)
BOTH(test_time_limit_inside_batch)
BOTH(test_cancel_inside_batch)
BOTH(test_deep_chain_tree)
BOTH(test_insertion_from_median_gains)
BOTH(test_rotation_and_annealing)
BOTH(test_topk_selection)

static const test_case cases[] = {
    {"names", test_names},
    {"defaults", test_defaults},
    {"params_rejected", test_params_rejected},
    {"insertion_needs_leaf_size_one", test_insertion_needs_leaf_size_one_t1},
    {"insertion_needs_leaf_size_one_t2", test_insertion_needs_leaf_size_one_t2},
    {"none", test_none_t1},
    {"none_t2", test_none_t2},
    {"tiny_trees", test_tiny_trees_t1},
    {"tiny_trees_t2", test_tiny_trees_t2},
    {"soups_every_selection", test_soups_every_selection_t1},
    {"soups_every_selection_t2", test_soups_every_selection_t2},
    {"hard_cases", test_hard_cases_t1},
    {"hard_cases_t2", test_hard_cases_t2},
    {"drift_many_moves", test_drift_many_moves_t1},
    {"drift_many_moves_t2", test_drift_many_moves_t2},
    {"returns_best_when_worse", test_returns_best_when_worse_t1},
    {"returns_best_when_worse_t2", test_returns_best_when_worse_t2},
    {"best_copy_path", test_best_copy_path_t1},
    {"best_copy_path_t2", test_best_copy_path_t2},
    {"determinism", test_determinism_t1},
    {"determinism_t2", test_determinism_t2},
    {"threads_same_tree", test_threads_same_tree},
    {"threads_repeatable", test_threads_repeatable},
    {"threads_fast", test_threads_fast},
    {"stop_max_iterations", test_stop_max_iterations_t1},
    {"stop_max_iterations_t2", test_stop_max_iterations_t2},
    {"stop_target_cost", test_stop_target_cost_t1},
    {"stop_target_cost_t2", test_stop_target_cost_t2},
    {"stop_converged", test_stop_converged_t1},
    {"stop_converged_t2", test_stop_converged_t2},
    {"stop_time_limit", test_stop_time_limit_t1},
    {"stop_time_limit_t2", test_stop_time_limit_t2},
    {"stop_cancel_before", test_stop_cancel_before_t1},
    {"stop_cancel_before_t2", test_stop_cancel_before_t2},
    {"cancel_from_thread", test_cancel_from_thread_t1},
    {"cancel_from_thread_t2", test_cancel_from_thread_t2},
    {"time_limit_inside_batch", test_time_limit_inside_batch_t1},
    {"time_limit_inside_batch_t2", test_time_limit_inside_batch_t2},
    {"cancel_inside_batch", test_cancel_inside_batch_t1},
    {"cancel_inside_batch_t2", test_cancel_inside_batch_t2},
    {"deep_chain_tree", test_deep_chain_tree_t1},
    {"deep_chain_tree_t2", test_deep_chain_tree_t2},
    {"insertion_from_median_gains", test_insertion_from_median_gains_t1},
    {"insertion_from_median_gains_t2", test_insertion_from_median_gains_t2},
    {"rotation_and_annealing", test_rotation_and_annealing_t1},
    {"rotation_and_annealing_t2", test_rotation_and_annealing_t2},
    {"search_is_exact", test_search_is_exact},
    {"topk_selection", test_topk_selection_t1},
    {"topk_selection_t2", test_topk_selection_t2},
    {"random_picks_distinct", test_random_picks_distinct},
    {NULL, NULL},
};

TEST_MAIN(cases)
