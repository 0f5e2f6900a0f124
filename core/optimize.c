/* optimize.c - the optimizer driver: parameters and their defaults, names,
 * the run loop shared by all methods (stop conditions, cost history, progress,
 * debug checks), and keeping the best tree seen.
 *
 * Best tree: every edit is recorded in an undo log (node index + old content).
 * While the best tree is the state at the start of the log, nothing is copied:
 * a new best clears the log, and at the end the log is undone if the last tree
 * is worse. Only when the log grows past a cap (the run wandered for a long
 * time without a new best) is the best tree materialized: the current nodes are
 * copied and the log is undone on the copy, after which edits are no longer
 * kept until the next best. Memory stays at the cap plus, at worst, one copy of
 * the node array.
 *
 * Cost: the inner-node area sum is kept incrementally (area changes along the
 * refitted paths, in double). A batch whose incremental cost beats the best is
 * recounted in full (bvh_cost), so the best cost and the returned tree's cost
 * are exact full recounts, and every history entry is >= the best.
 *
 * Threads: with threads > 1 the insertion optimizer starts a pool for the
 * run. The measure scan (optimize_select.c), the treelet sweep and the
 * recount (optimize_par.c) give exactly what one thread gives; the moves
 * (optimize_plan.c) do in the exact mode (threads_exact: the same trees and
 * history as one thread), while the default fast mode applies moves planned
 * on a slightly older tree, so its result depends on the seed and the
 * number of threads, and is the same for the same pair. Rotations and
 * annealing run on one thread. */
#include "optimize.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>

#include "err.h"
#include "optimize_internal.h"

/* Defaults of the insertion optimizer, each measured: core/README.md. */
#define DEF_RANDOM_MIX 0.5
#define DEF_STALL_MIX 1.0
#define DEF_STALL_BATCHES 5
#define DEF_TABU 2
#define DEF_AREA_FLOOR 0.01
#define DEF_SWEEP_EVERY 20
#define DEF_TREELET 7
#define DEF_WINDOW 1000
#define DEF_EPSILON 1e-4
#define DEF_MAX_ITERS 5000

void opt_params_default(opt_params *p)
{
    memset(p, 0, sizeof *p);
    p->method = OPT_INSERTION;
    p->selection = OPT_SEL_COMB;
    p->batch = 0.01;
    p->max_iterations = DEF_MAX_ITERS;
    p->time_limit_s = 0;
    p->target_cost = 0;
    p->window = DEF_WINDOW;
    p->epsilon = DEF_EPSILON;
    p->seed = 1;
    p->threads = 1;
    p->cost = BVH_COST_DEFAULT;
    p->cancel = NULL;
    p->progress = NULL;
    p->progress_ctx = NULL;
    p->check_every = 0;
    p->random_mix = DEF_RANDOM_MIX;
    p->stall_mix = DEF_STALL_MIX;
    p->stall_batches = DEF_STALL_BATCHES;
    p->tabu = DEF_TABU;
    p->area_floor = DEF_AREA_FLOOR;
    p->search_limit = 0;
    p->reject_worse = 0;
    p->sweep_every = DEF_SWEEP_EVERY;
    p->treelet = DEF_TREELET;
    p->anneal_t0 = 0.1;
    p->anneal_alpha = 0.95;
}

static const char *const method_names[] = {"none", "insertion", "rotation", "annealing"};
static const char *const sel_names[] = {"comb", "area", "sum", "min", "random"};

const char *opt_method_name(opt_method m)
{
    return (unsigned)m < 4 ? method_names[m] : "unknown";
}

int opt_method_parse(const char *name, opt_method *out)
{
    for (int i = 0; name && i < 4; i++)
        if (!strcasecmp(name, method_names[i])) {
            *out = (opt_method)i;
            return 0;
        }
    return -1;
}

const char *opt_selection_name(opt_selection s)
{
    return (unsigned)s < 5 ? sel_names[s] : "unknown";
}

int opt_selection_parse(const char *name, opt_selection *out)
{
    for (int i = 0; name && i < 5; i++)
        if (!strcasecmp(name, sel_names[i])) {
            *out = (opt_selection)i;
            return 0;
        }
    return -1;
}

static int frac_ok(double x) { return isfinite(x) && x >= 0 && x <= 1; }

int opt_params_check(const opt_params *p, char *err, size_t errlen)
{
    if ((unsigned)p->method > OPT_ANNEALING)
        return bvh_seterr(err, errlen, BVH_EINVAL, "optimizer: unknown method %d", (int)p->method);
    if ((unsigned)p->selection > OPT_SEL_RANDOM)
        return bvh_seterr(err, errlen, BVH_EINVAL, "selection: unknown measure %d",
                          (int)p->selection);
    if (!(isfinite(p->batch) && p->batch > 0 && p->batch <= 1))
        return bvh_seterr(err, errlen, BVH_EINVAL, "batch must be in (0, 1], got %g", p->batch);
    if (!(isfinite(p->time_limit_s) && p->time_limit_s >= 0))
        return bvh_seterr(err, errlen, BVH_EINVAL, "time_limit must be >= 0 seconds");
    if (!(isfinite(p->target_cost) && p->target_cost >= 0))
        return bvh_seterr(err, errlen, BVH_EINVAL, "target_cost must be >= 0");
    if (!(isfinite(p->epsilon) && p->epsilon >= 0 && p->epsilon < 1))
        return bvh_seterr(err, errlen, BVH_EINVAL, "convergence epsilon must be in [0, 1)");
    if (p->epsilon > 0 && p->window < 1)
        return bvh_seterr(err, errlen, BVH_EINVAL, "convergence window must be >= 1");
    if (!(isfinite(p->cost.ct) && p->cost.ct > 0 && isfinite(p->cost.ci) && p->cost.ci >= 0))
        return bvh_seterr(err, errlen, BVH_EINVAL, "cost model needs C_T > 0 and C_I >= 0");
    if (!frac_ok(p->random_mix) || !frac_ok(p->stall_mix))
        return bvh_seterr(err, errlen, BVH_EINVAL, "random_mix and stall_mix must be in [0, 1]");
    if (!(isfinite(p->area_floor) && p->area_floor > 0 && p->area_floor <= 1))
        return bvh_seterr(err, errlen, BVH_EINVAL, "area_floor must be in (0, 1]");
    if (p->sweep_every && (p->treelet < 3 || p->treelet > 10))
        return bvh_seterr(err, errlen, BVH_EINVAL, "treelet must be in [3, 10] leaves");
    if (p->threads > OPT_MAX_THREADS)
        return bvh_seterr(err, errlen, BVH_EINVAL, "threads must be at most %d", OPT_MAX_THREADS);
    if (p->tabu > 63)
        return bvh_seterr(err, errlen, BVH_EINVAL, "tabu must be at most 63 batches");
    if (p->method == OPT_ANNEALING &&
        !(isfinite(p->anneal_t0) && p->anneal_t0 > 0 && isfinite(p->anneal_alpha) &&
          p->anneal_alpha > 0 && p->anneal_alpha < 1))
        return bvh_seterr(err, errlen, BVH_EINVAL, "annealing needs t0 > 0 and alpha in (0, 1)");
    return BVH_OK;
}

/* ---- shared machinery ---- */

double opt_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

uint64_t opt_rand_state(uint64_t *state)
{
    uint64_t z = (*state += OPT_RNG_STEP);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

uint64_t opt_rand(opt_ctx *c) { return opt_rand_state(&c->rng); }

double opt_randf(opt_ctx *c) { return (double)(opt_rand(c) >> 11) * (1.0 / 9007199254740992.0); }

static int stop_now(opt_ctx *c, int why)
{
    c->stop = why;
    if (c->halt) { /* a worker: the others stop too, the first reason wins */
        int none = 0;
        atomic_compare_exchange_strong(c->halt, &none, why);
    }
    return 1;
}

int opt_check_stop(opt_ctx *c)
{
    if (c->stop)
        return 1;
    if (c->halt) {
        int why = atomic_load_explicit(c->halt, memory_order_relaxed);
        if (why) {
            c->stop = why;
            return 1;
        }
    }
    if (c->p->cancel && atomic_load(c->p->cancel))
        return stop_now(c, OPT_STOP_CANCEL);
    if (c->p->time_limit_s > 0 && ++c->clock_tick >= 8) {
        c->clock_tick = 0;
        if (opt_now() - c->t0 >= c->p->time_limit_s)
            return stop_now(c, OPT_STOP_TIME);
    }
    return 0;
}

double opt_inc_cost(const opt_ctx *c)
{
    const bvh_node *r = &c->t->nodes[c->t->root];
    double ar = opt_area(r);
    if (!(ar > 0))
        return c->p->cost.ci * c->t->ntris;
    return (c->p->cost.ct * c->inner + c->p->cost.ci * c->leaf) / ar;
}

void opt_account(opt_ctx *c, ptrdiff_t delta)
{
    c->bytes = (size_t)((ptrdiff_t)c->bytes + delta);
    if (c->bytes > c->peak_bytes)
        c->peak_bytes = c->bytes;
}

void opt_dlog_grow(opt_ctx *c)
{
    size_t nc = c->capdlog ? c->capdlog * 2 : 4096;
    double *nd = realloc(c->dlog, nc * sizeof *nd);
    if (!nd) {
        c->oom = 1;
        return;
    }
    opt_account(c, (ptrdiff_t)((nc - c->capdlog) * sizeof *nd));
    c->dlog = nd;
    c->capdlog = nc;
}

void opt_log_grow(opt_ctx *c)
{
    size_t nc = c->caplog ? c->caplog * 2 : 4096;
    opt_undo *nl = realloc(c->log, nc * sizeof *nl);
    if (!nl) {
        c->oom = 1;
        return;
    }
    opt_account(c, (ptrdiff_t)((nc - c->caplog) * sizeof *nl));
    c->log = nl;
    c->caplog = nc;
}

void opt_set_root(opt_ctx *c, uint32_t r)
{
    if (c->nlog == c->caplog)
        opt_log_grow(c);
    if (c->nlog < c->caplog) {
        c->log[c->nlog].idx = BVH_NONE;
        c->log[c->nlog].old.left = c->t->root;
        c->nlog++;
    }
    c->t->root = r;
}

static void undo_apply(const opt_undo *log, size_t from, size_t to, bvh_node *nodes,
                       uint32_t *root)
{
    for (size_t k = to; k-- > from;) {
        if (log[k].idx == BVH_NONE)
            *root = log[k].old.left;
        else
            nodes[log[k].idx] = log[k].old;
    }
}

void opt_undo_to(opt_ctx *c, size_t mark)
{
    undo_apply(c->log, mark, c->nlog, c->t->nodes, &c->t->root);
    c->nlog = mark;
}

/* ---- the run loop ---- */

/* Copies the current tree and undoes the whole log on the copy. */
int opt_materialize(opt_ctx *c)
{
    bvh_t *t = c->t;
    if (!c->best_nodes) {
        c->best_nodes = malloc((size_t)t->nnodes * sizeof *c->best_nodes);
        if (!c->best_nodes)
            return BVH_ENOMEM;
        opt_account(c, (ptrdiff_t)((size_t)t->nnodes * sizeof *c->best_nodes));
    }
    memcpy(c->best_nodes, t->nodes, (size_t)t->nnodes * sizeof *t->nodes);
    c->best_root = t->root;
    undo_apply(c->log, 0, c->nlog, c->best_nodes, &c->best_root);
    c->best_have = 1;
    c->best_copies++;
    c->nlog = 0;
    c->log_keep = 0;
    return BVH_OK;
}

void opt_step_done(opt_ctx *c)
{
    if (!c->log_keep)
        c->nlog = 0;
    else if (c->nlog > c->cap_log && opt_materialize(c))
        c->oom = 1;
}

static int push_history(opt_result *r, size_t *cap, double **bests, opt_progress e, double best)
{
    if (r->nhistory == *cap) {
        size_t nc = *cap ? *cap * 2 : 64;
        opt_progress *nh = realloc(r->history, nc * sizeof *nh);
        if (!nh)
            return BVH_ENOMEM;
        r->history = nh;
        double *nb = realloc(*bests, nc * sizeof *nb);
        if (!nb)
            return BVH_ENOMEM;
        *bests = nb;
        *cap = nc;
    }
    r->history[r->nhistory] = e;
    (*bests)[r->nhistory] = best;
    r->nhistory++;
    return BVH_OK;
}

static void ctx_free(opt_ctx *c)
{
    free(c->log);
    free(c->best_nodes);
    free(c->dirty);
    opt_search_free(c);
    opt_insert_free(c);
}

/* Everything the loop needs besides the context. */
typedef struct run_state {
    double best_cost;
    uint64_t best_it;
    double *bests;       /* best cost after each history entry (convergence test) */
    size_t caph;
    double temperature;  /* annealing */
    double t_floor;      /* below it annealing finishes with greedy sweeps */
    int greedy_tail;
} run_state;

/* Stop conditions checked between iterations; NULL when none holds. */
static const char *stop_between(const opt_ctx *c, const run_state *s, uint64_t it)
{
    const opt_params *p = c->p;
    if (p->max_iterations && it >= p->max_iterations)
        return "max_iterations";
    if (p->target_cost > 0 && s->best_cost <= p->target_cost)
        return "target_cost";
    if (p->epsilon > 0 && it >= p->window) {
        double old = s->bests[it - p->window];
        if (old - s->best_cost <= p->epsilon * old)
            return "converged";
    }
    if (p->cancel && atomic_load(p->cancel))
        return "cancelled";
    if (p->time_limit_s > 0 && opt_now() - c->t0 >= p->time_limit_s)
        return "time_limit";
    return NULL;
}

/* After an iteration: the cost to record, and a new best when it is one. The
 * best is decided on a full recount so that it is exact. */
static double account_iteration(opt_ctx *c, run_state *s, opt_result *r, uint64_t it)
{
    double cost = opt_inc_cost(c);
    c->since_best++;
    if (!(cost < s->best_cost))
        return cost;
    cost = c->pool ? opt_par_cost(c) : bvh_cost(c->t, c->p->cost);
    double d = fabs(opt_inc_cost(c) - cost) / (cost > 0 ? cost : 1);
    if (d > r->max_drift)
        r->max_drift = d;
    if (cost < s->best_cost) {
        s->best_cost = cost;
        s->best_it = it;
        c->best_have = 0; /* the current tree is the best: log from here */
        c->nlog = 0;
        c->log_keep = 1;
        c->since_best = 0;
    }
    return cost;
}

static int debug_check(opt_ctx *c, opt_result *r, uint64_t it, char *err, size_t errlen)
{
    double full = bvh_cost(c->t, c->p->cost);
    double d = fabs(opt_inc_cost(c) - full) / (full > 0 ? full : 1);
    if (d > r->max_drift)
        r->max_drift = d;
    char verr[256];
    if (bvh_validate(c->t, c->m, verr, sizeof verr))
        return bvh_seterr(err, errlen, BVH_EINVAL, "optimizer check after iteration %llu: %s",
                          (unsigned long long)it, verr);
    return BVH_OK;
}

/* One iteration of the chosen method; returns nodes moved. Sets *done to a
 * stop reason when the method itself has nothing left to do. */
static uint64_t iterate(opt_ctx *c, run_state *s, uint64_t it, const char **done)
{
    const opt_params *p = c->p;
    uint64_t moved;
    if (p->method == OPT_INSERTION) {
        if (opt_candidates(c->t) == 0) {
            *done = "converged"; /* too small: nothing may be moved */
            return 0;
        }
        moved = opt_insert_batch(c, it);
        if (p->sweep_every && it % p->sweep_every == 0 && !c->stop && !c->oom)
            moved += c->pool ? opt_par_treelet_sweep(c, (int)p->treelet)
                             : opt_treelet_sweep(c, (int)p->treelet);
        return moved;
    }
    int anneal = p->method == OPT_ANNEALING && !s->greedy_tail;
    moved = opt_rotate_sweep(c, anneal ? s->temperature : 0);
    if (c->stop)
        return moved;
    if (p->method == OPT_ROTATION || s->greedy_tail) {
        if (moved == 0)
            *done = "converged"; /* a local minimum: no rotation lowers the cost */
    } else {
        s->temperature *= p->anneal_alpha;
        if (s->temperature < s->t_floor)
            s->greedy_tail = 1; /* frozen: finish with greedy sweeps */
    }
    return moved;
}

int opt_run(bvh_t *t, const mesh_t *m, const opt_params *pin, opt_result *r, char *err,
            size_t errlen)
{
    memset(r, 0, sizeof *r);
    r->stop_reason = "none";
    r->threads = 1;
    opt_params pd;
    if (!pin) {
        opt_params_default(&pd);
        pin = &pd;
    }
    const opt_params p = *pin;
    int rc = opt_params_check(&p, err, errlen);
    if (rc)
        return rc;
    if (!t || !t->nodes || t->nnodes == 0 || t->root >= t->nnodes)
        return bvh_seterr(err, errlen, BVH_EINVAL, "optimizer: empty tree");
    if (p.method == OPT_INSERTION) {
        for (uint32_t i = 0; i < t->nnodes; i++)
            if (t->nodes[i].count > 1)
                return bvh_seterr(err, errlen, BVH_EINVAL,
                                  "insertion optimizer needs one triangle per leaf "
                                  "(leaf %u has %u)", i, t->nodes[i].count);
    }

    run_state s;
    memset(&s, 0, sizeof s);
    opt_ctx c;
    memset(&c, 0, sizeof c);
    c.t0 = opt_now();
    double cpu0 = opt_thread_cpu();
    r->initial_cost = bvh_cost(t, p.cost);
    r->cost = r->initial_cost;
    s.best_cost = r->initial_cost;
    rc = push_history(r, &s.caph, &s.bests, (opt_progress){0, r->initial_cost, 0.0, 0},
                      r->initial_cost);
    if (rc) {
        free(s.bests);
        return bvh_seterr(err, errlen, rc, "out of memory for the cost history");
    }
    if (p.method == OPT_NONE) {
        free(s.bests);
        r->seconds = opt_now() - c.t0;
        return BVH_OK;
    }

    c.t = t;
    c.m = m;
    c.p = &p;
    c.rng = p.seed ^ 0x6F70745F72756E31ull; /* "opt_run1" */
    bvh_cost_sums(t, &c.inner, &c.leaf);
    c.log_keep = 1;
    uint32_t ninner = t->nnodes - bvh_leaves(t);
    /* the log must hold a batch (a step logs a few dozen nodes) so that an
     * improving run never copies the tree; rotations log a sweep, O(n) anyway */
    if (p.method == OPT_INSERTION)
        c.cap_log = 64 * (size_t)ceil(p.batch * ninner) + 4096;
    else
        c.cap_log = (size_t)t->nnodes / 8 + 4096;
    c.avg_share = ninner ? r->initial_cost / ninner : 0;
    if (p.method == OPT_INSERTION && p.sweep_every) {
        size_t nb = ((size_t)t->nnodes + 7) / 8;
        c.dirty = malloc(nb);
        if (!c.dirty) {
            free(s.bests);
            opt_result_free(r);
            return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for the optimizer");
        }
        memset(c.dirty, 0xFF, nb); /* nothing has been swept yet */
        opt_account(&c, (ptrdiff_t)nb);
    }
    s.temperature = p.anneal_t0 * c.avg_share;
    s.t_floor = 1e-4 * s.temperature;
    opt_par_start(&c, p.threads);

    const char *reason = NULL;
    uint64_t it = 0;
    while (!(reason = stop_between(&c, &s, it))) {
        const char *done = NULL;
        uint64_t moved = iterate(&c, &s, it + 1, &done);
        if (done && moved == 0 && p.method == OPT_INSERTION) {
            reason = done; /* nothing was run: not an iteration */
            break;
        }
        it++;
        if (c.oom) {
            rc = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory while optimizing");
            break;
        }
        r->moved += moved;
        opt_progress e = {it, account_iteration(&c, &s, r, it), opt_now() - c.t0, moved};
        rc = push_history(r, &s.caph, &s.bests, e, s.best_cost);
        if (rc) {
            bvh_seterr(err, errlen, rc, "out of memory for the cost history");
            break;
        }
        if (p.progress)
            p.progress(p.progress_ctx, &e);
        if (p.check_every && it % p.check_every == 0 && (rc = debug_check(&c, r, it, err, errlen)))
            break;
        if (c.stop) {
            reason = c.stop == OPT_STOP_CANCEL ? "cancelled" : "time_limit";
            break;
        }
        if (done) {
            reason = done;
            break;
        }
    }

    /* drift of the last state, then back to the best tree */
    {
        double full = bvh_cost(t, p.cost);
        double d = fabs(opt_inc_cost(&c) - full) / (full > 0 ? full : 1);
        if (d > r->max_drift)
            r->max_drift = d;
    }
    if (c.best_have) {
        memcpy(t->nodes, c.best_nodes, (size_t)t->nnodes * sizeof *t->nodes);
        t->root = c.best_root;
    } else if (c.log_keep && !c.oom) {
        opt_undo_to(&c, 0);
    } /* else: an allocation failure lost the way back; the current tree is valid */
    r->threads = c.nthreads;
    r->planned = c.plans_used;
    opt_pool_cpu pc;
    size_t worker_bytes = opt_par_stop(&c, &pc);
    r->thread_bytes = worker_bytes;
    double main_cpu = opt_thread_cpu() - cpu0;
    r->cpu_seconds = main_cpu + pc.workers;
    r->span_seconds = main_cpu - pc.caller_in + pc.span;
    r->balanced_seconds = main_cpu - pc.caller_in + pc.work / r->threads;
    r->cost = bvh_cost(t, p.cost);
    r->iterations = it;
    r->best_iteration = s.best_it;
    r->stop_reason = reason ? reason : "none";
    r->random_picks = c.random_picks;
    r->best_copies = c.best_copies;
    r->extra_bytes = c.peak_bytes + worker_bytes + s.caph * (sizeof(opt_progress) + sizeof(double));
    r->seconds = opt_now() - c.t0;
    free(s.bests);
    ctx_free(&c);
    return rc;
}

void opt_result_free(opt_result *r)
{
    free(r->history);
    memset(r, 0, sizeof *r);
    r->stop_reason = "none";
}
