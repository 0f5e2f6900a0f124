/* optimize_internal.h - state shared by the optimizer's files: the run context
 * (tree, incremental cost, undo log, search queue, random state, stop checks),
 * the tree edits every optimizer makes through it, and the per-method entry
 * points. Not a public header. */
#ifndef BVH_OPTIMIZE_INTERNAL_H
#define BVH_OPTIMIZE_INTERNAL_H

#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>

#include "aabb.h"
#include "bvh.h"
#include "optimize.h"

/* One undo-log record: the node's content before an edit. idx == BVH_NONE
 * records a root change, the old root being kept in old.left. */
typedef struct opt_undo {
    uint32_t idx;
    bvh_node old;
} opt_undo;

typedef struct opt_heap_item {
    double cost;         /* lower bound of placing I at the node or below it */
    double ind;          /* induced cost of the node's children: the area the
                            node and its ancestors gain if I goes below it */
    uint32_t node;
} opt_heap_item;

/* Open-addressing set of node indices with one flag byte per key, O(batch). */
typedef struct opt_set {
    uint32_t *keys;      /* BVH_NONE = empty slot */
    unsigned char *flag;
    size_t cap, n;       /* cap is a power of two */
} opt_set;

enum { OPT_STOP_NONE = 0, OPT_STOP_TIME, OPT_STOP_CANCEL };

typedef struct opt_pool opt_pool;

/* A worker's view of the tree while it plans insertion moves (optimize_plan.c):
 * the nodes the plan has written (an overlay over the shared tree, which
 * nobody writes meanwhile) and every node it read from the shared tree. */
typedef struct opt_view {
    uint32_t *idx;       /* overlay entries of this worker's plans in the chunk */
    bvh_node *node;
    uint32_t *pos;       /* hash slot of each entry (to clear the hash) */
    size_t nov, capov, base; /* entries; the current plan's start at base */
    uint32_t *slot;      /* hash of the current plan's entries: entry or BVH_NONE */
    size_t hcap;         /* power of two, 2 x OPT_PLAN_MAX_WRITES */
    uint32_t *rd;        /* nodes read from the shared tree, in order */
    size_t nrd, caprd;
    uint32_t root;       /* the plan's root */
    uint64_t rng;        /* the plan's random state (tie walks), assumed at its start */
    uint32_t draws;      /* random words it drew */
    int abort;           /* the plan cannot be made (the caller moves the node itself) */
    int norec;           /* reads are not recorded (the fast mode) */
    int places;          /* a fast-mode plan: the second insertion is not made */
    int grow;            /* the fast mode's chunk overlay: no write cap, the hash grows */
    size_t hw;           /* (grow) the most entries a chunk used */
    uint32_t ntg, tg[2], tgp[2]; /* the places found (node, its parent) */
    uint32_t L, R;       /* the removed node's children, in insertion order */
} opt_view;

/* One planned move (optimize_plan.c). */
typedef struct opt_plan {
    int ok;              /* made; else the committing thread moves the node itself */
    uint32_t tid;        /* the worker whose buffers hold it */
    uint32_t P, root;    /* the slot move_node returns; the root after the move */
    uint32_t draws;      /* random words drawn (tie walks) */
    uint64_t rng0, rng1; /* the random state it assumed at its start, and at its end */
    size_t r0, nr, w0, nw, d0, nd; /* reads, writes, inner-sum changes in wk[tid] */
    uint32_t L, R;       /* the children moved, in insertion order */
    uint32_t N1, pn1, N2, pn2; /* the places found for L and R, and their parents */
} opt_plan;

#define OPT_PLAN_MAX_WRITES 1024 /* a plan writing more nodes is not made */

typedef struct opt_ctx {
    bvh_t *t;
    const mesh_t *m;
    const opt_params *p;

    double inner;        /* incremental sum of SA over inner nodes */
    double leaf;         /* sum of SA * count over leaves (constant) */
    double avg_share;    /* initial cost / inner nodes: a typical node's share */

    opt_undo *log;       /* edits since the log base (see optimize.c) */
    size_t nlog, caplog;
    int log_keep;        /* 1: entries before the current step must be kept */

    opt_heap_item *heap; /* branch-and-bound queue, grows on demand */
    size_t capheap;
    uint64_t search_pops;/* statistics: queue pops over the run */

    uint64_t rng;        /* splitmix64 state */
    double t0;           /* run start, seconds on the monotonic clock */
    uint32_t clock_tick; /* counts stop checks between clock reads */
    int stop;            /* OPT_STOP_* once a check inside a batch fired */
    int oom;             /* an allocation inside a step failed (step still completed) */

    size_t bytes, peak_bytes; /* scratch accounting */

    /* threads (optimize_pool.c, optimize_par.c); all zero / NULL on one thread */
    opt_pool *pool;      /* the run's persistent pool, NULL on one thread */
    uint32_t nthreads;   /* threads of the pool, the caller included; 1 without */
    struct opt_ctx *wk;  /* one worker context per pool thread (nthreads) */
    atomic_int *halt;    /* workers: the first stop reason any of them saw */
    atomic_int halt_flag;/* the caller's: what wk[].halt points to */
    int dirty_shared;    /* workers: dirty bytes are shared, set bits atomically */
    uint32_t refit_stop1;/* workers: 1 + the node refits end below; 0 = none */
    double *dlog;        /* workers: inner-sum changes recorded in order (so the
                            caller can add them exactly as one thread would) */
    size_t ndlog, capdlog;
    int dlog_on;
    opt_view *view;      /* workers planning moves: reads and writes go through it */

    /* planned batches (the caller's; optimize_plan.c) */
    opt_plan *plans;     /* plans of the current chunk of picks */
    uint32_t *redo;      /* picks planned again with another assumed random state */
    uint64_t *redo_rng;
    size_t capplans, chunk0;
    unsigned char *chg;  /* one bit per node: changed by a move of this chunk */
    unsigned char *chg_shape; /* the same for changes of the shape (not the parent) */
    uint32_t *chg_list;  /* the nodes whose bit is set */
    size_t nchg, capchg;
    int root_chg;        /* the root moved in this chunk */
    int par_fast;        /* plans are applied as places (see optimize_plan.c) */
    int nested;          /* fast mode: every box contains its children's (checked at
                            the start; every edit keeps it), see optimize_plan.c */
    double *cost_area;   /* opt_par_cost's buffers (NULL until used) */
    uint32_t *cost_n;
    struct opt_ctx *apc; /* fast mode: the caller's context applying a chunk's moves
                            through an overlay while the pool plans the next chunk */
    int tabu_on;         /* this batch records reused slots in tabu_seg[tabu_cur] */
    uint32_t tabu_cur;
    uint32_t plan_skip, plan_backoff; /* chunks left without plans; the next pause */
    uint64_t plans_made, plans_used; /* statistics */

    /* insertion state that lives across batches */
    opt_set sel;         /* this batch's selected nodes, flag = reused in this batch */
    opt_set tabu;        /* slots reused by the last p->tabu batches */
    uint32_t *sel_list;  /* processing order */
    double *sel_key;
    size_t capsel;
    uint32_t *tabu_seg[64]; /* slots reused by recent batches, ring of p->tabu */
    size_t tabu_n[64], tabu_cap[64];
    uint32_t since_best; /* batches since the last new best */
    uint64_t random_picks;

    unsigned char *dirty; /* one bit per node: edited since the last full treelet
                             sweep (NULL when sweeps are off) */

    /* best tree kept so far (optimize.c) */
    bvh_node *best_nodes;/* materialized best, valid when best_have */
    uint32_t best_root;
    int best_have;
    uint64_t best_copies;/* times materialized (opt_result.best_copies) */
    size_t cap_log;      /* materialize the best once the kept log is longer */
} opt_ctx;

/* --- optimize.c: shared machinery --- */
double opt_now(void);
uint64_t opt_rand(opt_ctx *c);
/* The same generator on any state: each draw adds OPT_RNG_STEP to it, so the
 * state after k draws from s is s + k * OPT_RNG_STEP. */
#define OPT_RNG_STEP 0x9E3779B97F4A7C15ull
uint64_t opt_rand_state(uint64_t *state);
double opt_randf(opt_ctx *c); /* uniform in [0, 1) */
/* Cheap check for use inside batches: reads the cancel flag every call and the
 * clock every few calls; returns non-zero (and sets c->stop) when the run must end. */
int opt_check_stop(opt_ctx *c);
/* Current cost from the incremental sums. */
double opt_inc_cost(const opt_ctx *c);
/* Tracks scratch allocations (for opt_result.extra_bytes). */
void opt_account(opt_ctx *c, ptrdiff_t delta);

/* Records node i's content before it is edited (always call before writing). */
void opt_log_grow(opt_ctx *c);
static inline void opt_touch(opt_ctx *c, uint32_t i)
{
    if (c->dirty) {
        unsigned char bit = (unsigned char)(1u << (i & 7));
        if (c->dirty_shared)
            __atomic_fetch_or(&c->dirty[i >> 3], bit, __ATOMIC_RELAXED);
        else
            c->dirty[i >> 3] |= bit;
    }
    if (c->nlog == c->caplog) {
        opt_log_grow(c);
        if (c->nlog == c->caplog)
            return; /* out of memory: c->oom is set, the edit goes unlogged */
    }
    c->log[c->nlog].idx = i;
    c->log[c->nlog].old = c->t->nodes[i];
    c->nlog++;
}
void opt_set_root(opt_ctx *c, uint32_t r);

/* Node i's bit of the dirty set (atomic read when the bytes are shared). */
static inline int opt_dirty_get(const opt_ctx *c, uint32_t i)
{
    unsigned char b = c->dirty_shared ? __atomic_load_n(&c->dirty[i >> 3], __ATOMIC_RELAXED)
                                      : c->dirty[i >> 3];
    return (b >> (i & 7)) & 1;
}

/* Adds d to the incremental inner-area sum, or records it (workers). */
void opt_dlog_grow(opt_ctx *c);
static inline void opt_inner_add(opt_ctx *c, double d)
{
    if (!c->dlog_on) {
        c->inner += d;
        return;
    }
    if (c->ndlog == c->capdlog) {
        opt_dlog_grow(c);
        if (c->ndlog == c->capdlog)
            return; /* out of memory: c->oom is set */
    }
    c->dlog[c->ndlog++] = d;
}
/* Call after every complete step (the tree is consistent): drops the step's
 * log when it need not be kept, or bounds the kept log by materializing the
 * best tree. Sets c->oom when that copy cannot be allocated. */
void opt_step_done(opt_ctx *c);
/* Undoes the log back to position mark (restores nodes and root). */
void opt_undo_to(opt_ctx *c, size_t mark);

/* Recomputes boxes from node i up to the root (or below c->refit_stop1 - 1), stopping
 * where a box does not change; adds the area changes to c->inner. */
static inline void opt_refit_up(opt_ctx *c, uint32_t i)
{
    bvh_node *nodes = c->t->nodes;
    uint32_t end = c->refit_stop1 ? c->refit_stop1 - 1 : BVH_NONE;
    while (i != end && i != BVH_NONE) {
        bvh_node *n = &nodes[i];
        const bvh_node *a = &nodes[n->left], *b = &nodes[n->right];
        float lo[3], hi[3];
        int same = 1;
        for (int k = 0; k < 3; k++) {
            lo[k] = a->lo[k] < b->lo[k] ? a->lo[k] : b->lo[k];
            hi[k] = a->hi[k] > b->hi[k] ? a->hi[k] : b->hi[k];
            same &= lo[k] == n->lo[k] && hi[k] == n->hi[k];
        }
        if (same)
            return;
        opt_touch(c, i);
        opt_inner_add(c, aabb_area(lo, hi) - aabb_area(n->lo, n->hi));
        for (int k = 0; k < 3; k++) {
            n->lo[k] = lo[k];
            n->hi[k] = hi[k];
        }
        i = n->parent;
    }
}

static inline double opt_area(const bvh_node *n) { return aabb_area(n->lo, n->hi); }

/* 1 if the union of boxes a and b is exactly n's box (every bound compared
 * in float): placing one next to the other inside n then changes no box. */
static inline int opt_union_is(const bvh_node *n, const float alo[3], const float ahi[3],
                               const float blo[3], const float bhi[3])
{
    for (int k = 0; k < 3; k++) {
        float l = alo[k] < blo[k] ? alo[k] : blo[k];
        float h = ahi[k] > bhi[k] ? ahi[k] : bhi[k];
        if (l != n->lo[k] || h != n->hi[k])
            return 0;
    }
    return 1;
}

/* Copies the best tree out of the log (see optimize.c); BVH_ENOMEM. */
int opt_materialize(opt_ctx *c);

/* --- optimize_pool.c --- */
/* CPU seconds of a pool's run (optimize_pool.c): its worker threads' whole
 * lives, the sum of each phase's longest thread, the caller's share of them. */
typedef struct opt_pool_cpu {
    double workers, span, caller_in, work; /* work: all threads' CPU in phases */
} opt_pool_cpu;
double opt_thread_cpu(void); /* CPU seconds of the calling thread */
/* Starts n - 1 threads (the caller is the n-th); returns the pool's size,
 * which is smaller when threads could not be created, and 1 (*out NULL)
 * when there is no pool. */
uint32_t opt_pool_start(opt_pool **out, uint32_t n);
/* Runs fn(arg, tid) on every thread of the pool, tid 0 the caller; returns
 * when all have returned. */
void opt_pool_run(opt_pool *p, void (*fn)(void *arg, uint32_t tid), void *arg);
/* Joins the threads and fills *cpu (may be NULL); p may be NULL. */
void opt_pool_stop(opt_pool *p, opt_pool_cpu *cpu);

/* --- optimize_par.c: the parallel phases --- */
/* Starts the pool and the worker contexts when p->threads > 1 (c->pool stays
 * NULL when a pool cannot be had: the run goes on one thread, with the same
 * results). */
void opt_par_start(opt_ctx *c, uint32_t threads);
/* Joins the pool, frees the workers; returns their peak scratch bytes and
 * fills *cpu (may be NULL; zeros without a pool). */
size_t opt_par_stop(opt_ctx *c, opt_pool_cpu *cpu);
/* opt_treelet_sweep on the pool: disjoint subtrees in parallel, then the top
 * of the tree; the same tree and incremental sums as opt_treelet_sweep. */
uint64_t opt_par_treelet_sweep(opt_ctx *c, int n);
/* bvh_cost(c->t, c->p->cost) counted on the pool, the same value to the bit:
 * the threads compute the inner nodes' areas, the caller adds them in slot
 * order as bvh_cost_sums does, with the leaves' sum (constant: leaves are
 * never edited) taken from c->leaf. */
double opt_par_cost(opt_ctx *c);
/* Copies a worker's stop reason to c->stop after a parallel phase. */
void opt_par_take_stop(opt_ctx *c);

/* --- optimize_plan.c: insertion moves planned in parallel --- */
/* The overlay lookups: node i as the plan sees it (recorded as read when it
 * comes from the shared tree), and node i for writing (copied into the
 * overlay first). */
void opt_view_read_grow(opt_view *v);
static inline uint32_t opt_view_hash(uint32_t i, size_t hcap)
{
    return (uint32_t)(((uint64_t)i * 0x9E3779B97F4A7C15ull) >> 40) & (uint32_t)(hcap - 1);
}
static inline bvh_node *opt_view_find(opt_view *v, uint32_t i)
{
    for (uint32_t h = opt_view_hash(i, v->hcap);; h = (h + 1) & (uint32_t)(v->hcap - 1)) {
        uint32_t k = v->slot[h];
        if (k == BVH_NONE)
            return NULL;
        if (v->idx[k] == i)
            return &v->node[k];
    }
}
/* A read recorded with this bit uses only a node's shape (box, children,
 * count), not its parent: only a change of those conflicts with it. Leaves'
 * shapes never change (a leaf is one triangle's box), so such reads of a
 * leaf are not recorded. */
#define OPT_READ_SHAPE 0x80000000u
static inline const bvh_node *opt_vread(opt_view *v, const bvh_node *nodes, uint32_t i,
                                        uint32_t tag)
{
    bvh_node *o = opt_view_find(v, i);
    if (o)
        return o;
    if (v->norec || (tag && bvh_is_leaf(&nodes[i])))
        return &nodes[i];
    if (v->nrd == v->caprd) {
        opt_view_read_grow(v);
        if (v->nrd == v->caprd) {
            v->abort = 1;
            return &nodes[i];
        }
    }
    v->rd[v->nrd++] = i | tag;
    return &nodes[i];
}
/* Node i, any field of it used. */
static inline const bvh_node *opt_vget(opt_view *v, const bvh_node *nodes, uint32_t i)
{
    return opt_vread(v, nodes, i, 0);
}
/* Node i, only its shape used. */
static inline const bvh_node *opt_vshape(opt_view *v, const bvh_node *nodes, uint32_t i)
{
    return opt_vread(v, nodes, i, OPT_READ_SHAPE);
}
/* Plans moves for picks c->sel_list[a .. b) on the pool, all against the tree
 * as it is now, and returns 1; or returns 0 (no plans: the caller moves every
 * pick of the chunk itself) while the pool's other threads have not been
 * taking part (a busy machine), so that planning is not paid for nothing;
 * runs with p->check_every (debug checks) always plan. */
int opt_plan_chunk(opt_ctx *c, size_t a, size_t b);
/* Picks per chunk. */
uint32_t opt_plan_chunk_size(const opt_ctx *c);
/* Pick j of the chunk (its slot checks passed): when its plan exists and read
 * nothing this chunk's moves changed, applies it as the one-thread move would
 * (same edits, log, dirty bits, inner-sum changes in the same order), sets *P
 * and returns 1; else 0 and the caller moves the node itself. */
int opt_plan_take(opt_ctx *c, size_t j, uint32_t *P);
/* The fast mode's batch (c->par_fast): moves all ns picks of c->sel_list and
 * returns how many moved (see optimize_plan.c). */
uint64_t opt_fast_batch(opt_ctx *c, size_t ns);
/* After a move of the chunk (planned or not): marks the nodes whose content
 * it changed, from the log entries since mark. */
void opt_plan_mark(opt_ctx *c, size_t mark);
void opt_plan_free(opt_ctx *c);

/* --- optimize_select.c --- */
int opt_set_init(opt_set *s, size_t want);          /* sized for `want` keys */
void opt_set_free(opt_set *s);
void opt_set_clear(opt_set *s);
/* Returns the slot of key (inserting it with flag 0 when absent), or SIZE_MAX
 * when full. *added says whether it was new. */
size_t opt_set_put(opt_set *s, uint32_t key, int *added);
size_t opt_set_find(const opt_set *s, uint32_t key); /* SIZE_MAX when absent */

/* Fills c->sel_list / c->sel_key with this batch's nodes (measure picks in
 * falling measure order, then random picks) and c->sel with the same keys.
 * Returns the count, or SIZE_MAX on allocation failure. */
size_t opt_select_batch(opt_ctx *c, size_t k, double random_frac);
/* Inner nodes that may be selected (not the root nor its children) of a tree
 * with one triangle per leaf. */
uint32_t opt_candidates(const bvh_t *t);

/* --- optimize_search.c --- */
/* Node N of the tree minimizing SA(N u I) + sum over ancestors A of N of
 * [SA(A u I) - SA(A)] for a box I not in the tree (branch and bound). */
uint32_t opt_search(opt_ctx *c, const float lo[3], const float hi[3]);
/* The same search through a worker's view (c->view), drawing random words
 * from the view's state; sets view->abort where its queue cannot grow. */
uint32_t opt_plan_search(opt_ctx *c, const float lo[3], const float hi[3]);
void opt_search_free(opt_ctx *c);

/* --- optimize_insert.c --- */
/* After pick x moved (parent slot P): flags P as reused in this batch and
 * records both slots for the tabu (sets c->oom when that cannot grow). */
void opt_pick_moved(opt_ctx *c, uint32_t x, uint32_t P);
/* One batch of removals and reinsertions; returns nodes moved. */
uint64_t opt_insert_batch(opt_ctx *c, uint64_t iteration);
void opt_insert_free(opt_ctx *c);

/* --- optimize_rotate.c --- */
/* One sweep over the tree; temperature <= 0 = greedy hill climbing.
 * Returns rotations applied. */
uint64_t opt_rotate_sweep(opt_ctx *c, double temperature);
int opt_treelet_at(opt_ctx *c, uint32_t r, int n);
uint64_t opt_treelet_sweep(opt_ctx *c, int n);

#endif
