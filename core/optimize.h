/* optimize.h - in-place BVH optimizers: insertion-based reinsertion (Bittner,
 * Hapala, Havran 2013) and the tree-rotation baseline (Kensler 2008: greedy hill
 * climbing and simulated annealing), with stop conditions, cost history and
 * progress reporting.
 *
 * Costs are the SAH cost of bvh_cost() under params.cost. Every optimizer keeps
 * the best tree it has seen and returns that one. Runs are deterministic for a
 * given tree, mesh, parameters and seed (bit for bit: same tree, same history
 * costs), except where a time limit or cancellation decides where they end. */
#ifndef BVH_OPTIMIZE_H
#define BVH_OPTIMIZE_H

#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>

#include "bvh.h"
#include "mesh.h"

typedef enum { OPT_NONE, OPT_INSERTION, OPT_ROTATION, OPT_ANNEALING } opt_method;

#define OPT_MAX_THREADS 256 /* largest opt_params.threads */

/* Which inner nodes a batch of the insertion optimizer removes and reinserts.
 * With L, R the children of N (child areas clamped from below, see area_floor):
 *   area: SA(N)   sum: SA(N) / (SA(L)+SA(R))/2   min: SA(N) / min(SA(L), SA(R))
 *   comb: sum * min * area (default)             random: uniform picks. */
typedef enum { OPT_SEL_COMB, OPT_SEL_AREA, OPT_SEL_SUM, OPT_SEL_MIN, OPT_SEL_RANDOM } opt_selection;

/* One cost-history entry: after `iteration` batches (insertion) or sweeps
 * (rotation, annealing), the current tree cost, seconds since the run started
 * and the number of nodes moved in that batch / sweep. */
typedef struct opt_progress {
    uint64_t iteration;
    double cost;
    double seconds;
    uint64_t moved;
} opt_progress;

typedef struct opt_params {
    opt_method method;       /* default OPT_INSERTION */
    opt_selection selection; /* default OPT_SEL_COMB */
    double batch;            /* fraction of inner nodes per batch, (0, 1]; default 0.01 */

    /* Stop conditions; the run ends when any enabled one holds. */
    uint64_t max_iterations; /* batches / sweeps; 0 = no limit */
    double time_limit_s;     /* 0 = no limit; honoured inside a batch / sweep */
    double target_cost;      /* stop once the best cost <= this; 0 = off */
    uint32_t window;         /* convergence: the best cost improved by less than */
    double epsilon;          /* epsilon (relative) over the last `window` iterations; 0 = off */

    uint64_t seed;           /* random selection, stall remedy and annealing draw from it */
    uint32_t threads;        /* insertion: threads of the run's pool (0 and 1: none);
                                the same (seed, threads) gives the same result;
                                rotation and annealing run on one thread */
    int threads_exact;       /* insertion with threads > 1: 1 = the same trees as one
                                thread (slower); 0 (default) = moves planned on
                                the pool are applied at the places they found
                                (core/optimize_plan.c), other trees than one
                                thread's, the same for the same (seed, threads) */
    bvh_cost_model cost;

    const atomic_int *cancel; /* may be NULL; non-zero cancels, checked inside a batch */
    void (*progress)(void *ctx, const opt_progress *p); /* after each batch / sweep; may be NULL */
    void *progress_ctx;
    uint32_t check_every;    /* debug: full recount + bvh_validate every K batches, 0 = off */

    /* Insertion, beyond the paper (defaults measured, see optimize.c):
     * Stall remedy: a share of each measure-selected batch is drawn uniformly
     * at random, all of it once the best cost has not improved for a few
     * batches, and slots reused by the last batches are not measure-picked
     * (they win again by construction and the optimizer cycles otherwise).
     * Every `sweep_every` batches a bottom-up sweep restructures treelets
     * optimally (the 7-leaf generalization of a rotation); remove-and-
     * reinsert steps that raise the cost are kept (they let the search move
     * on; the best tree is kept apart). */
    double random_mix;       /* share of random picks in a measure batch; default 0.5 */
    double stall_mix;        /* share once stalled; default 1.0 */
    uint32_t stall_batches;  /* batches without a new best that count as stalled; 0 = never */
    uint32_t tabu;           /* reused slots of the last `tabu` batches skipped (<= 63); 2 */
    double area_floor;       /* child areas below area_floor * mean leaf area count as that; 0.01 */
    uint64_t search_limit;   /* max queue pops per insertion search; 0 = unbounded (exact) */
    int reject_worse;        /* undo a step that raises the cost; default 0 (measured worse) */
    uint32_t sweep_every;    /* treelet sweep after every K-th batch; 0 = off; default 20 */
    uint32_t treelet;        /* leaves per treelet in those sweeps, 3..10; default 7 */

    /* Annealing (Kensler 2008): temperature T_k = t0 * avg * alpha^k on sweep k,
     * avg = cost / inner nodes (a typical node's share of the cost); rotations
     * that raise the cost by d are taken with probability exp(-d / T_k). */
    double anneal_t0;        /* default 0.1 */
    double anneal_alpha;     /* per-sweep cooling factor in (0, 1); default 0.95 */
} opt_params;

/* Defaults a user gets without tuning: insertion, comb selection with the stall
 * remedy and treelet sweeps, batch 0.01, C_T = C_I = 1, one thread, seed 1, and
 * a finite termination: convergence (best cost gains < 1e-4 over 1000 batches)
 * or 5000 batches, whichever comes first; no time limit, no target. */
void opt_params_default(opt_params *p);

typedef struct opt_result {
    opt_progress *history;   /* history[0] is the input tree (iteration 0), then one
                                entry per batch / sweep; nhistory = iterations + 1 */
    size_t nhistory;
    double initial_cost;     /* full recount of the input tree */
    double cost;             /* full recount of the returned tree (the best seen) */
    double seconds;          /* wall time of the run */
    double cpu_seconds;      /* CPU time of the run, all its threads */
    double span_seconds;     /* its critical path: the caller's CPU time outside the
                                parallel phases plus each phase's longest thread (the
                                wall time with a free core per thread; optimize_pool.c);
                                = cpu_seconds on one thread */
    double balanced_seconds; /* the critical path if each phase's work (the CPU time
                                of all threads in it) were split evenly over the
                                threads: the caller's CPU time outside the phases plus
                                that work / threads; what a busy machine, whose
                                scheduling makes the threads take turns, does not
                                blur; = cpu_seconds on one thread */
    uint64_t iterations;     /* batches / sweeps run (a cut-short last one counts) */
    uint64_t moved;          /* nodes moved in total (removals or rotations applied) */
    const char *stop_reason; /* "max_iterations" | "time_limit" | "target_cost" |
                                "converged" | "cancelled" | "none" (OPT_NONE) */
    uint64_t best_iteration; /* the iteration whose tree is returned */
    double max_drift;        /* largest relative |incremental - recount| observed */
    uint64_t random_picks;   /* nodes of all batches chosen at random (stall remedy) */
    uint64_t best_copies;    /* times the best tree was copied out of the undo log
                                (a long wander without a new best, see optimize.c) */
    size_t extra_bytes;      /* peak scratch memory beyond the tree (undo log, queue,
                                batch sets, best-tree copy if one was made, history,
                                the worker threads' scratch) */
    uint32_t threads;        /* threads the run used (1 for rotations and annealing) */
    size_t thread_bytes;     /* peak scratch of the worker threads (in extra_bytes) */
    uint64_t planned;        /* moves applied from a plan made in parallel (the rest of
                                `moved` ran on the calling thread; optimize_plan.c) */
} opt_result;

/* Optimizes tree in place and returns the best tree seen: on return
 * bvh_cost(tree, p->cost) == r->cost exactly and no history entry is lower.
 * Insertion needs one triangle per leaf (BVH_EINVAL otherwise); rotations work
 * on any leaf size. p may be NULL (defaults). On error the tree is still valid
 * (the best one seen when possible) and *r is filled as far as the run got;
 * free r with opt_result_free in every case. */
int opt_run(bvh_t *tree, const mesh_t *m, const opt_params *p, opt_result *r, char *err,
            size_t errlen);
void opt_result_free(opt_result *r);

/* Checks ranges (names the parameter in the message). opt_run calls it. */
int opt_params_check(const opt_params *p, char *err, size_t errlen);

/* "none", "insertion", "rotation", "annealing"; "comb", "area", "sum", "min",
 * "random". parse returns 0, or -1 for an unknown name (out untouched). */
const char *opt_method_name(opt_method m);
int opt_method_parse(const char *name, opt_method *out);
const char *opt_selection_name(opt_selection s);
int opt_selection_parse(const char *name, opt_selection *out);

#endif
