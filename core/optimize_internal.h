/* optimize_internal.h - state shared by the optimizer's files: the run context
 * (tree, incremental cost, undo log, search queue, random state, stop checks),
 * the tree edits every optimizer makes through it, and the per-method entry
 * points. Not a public header. */
#ifndef BVH_OPTIMIZE_INTERNAL_H
#define BVH_OPTIMIZE_INTERNAL_H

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
    if (c->dirty)
        c->dirty[i >> 3] |= (unsigned char)(1u << (i & 7));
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
/* Call after every complete step (the tree is consistent): drops the step's
 * log when it need not be kept, or bounds the kept log by materializing the
 * best tree. Sets c->oom when that copy cannot be allocated. */
void opt_step_done(opt_ctx *c);
/* Undoes the log back to position mark (restores nodes and root). */
void opt_undo_to(opt_ctx *c, size_t mark);

/* Recomputes boxes from node i up to the root, stopping where a box does not
 * change; adds the area changes to c->inner. */
static inline void opt_refit_up(opt_ctx *c, uint32_t i)
{
    bvh_node *nodes = c->t->nodes;
    while (i != BVH_NONE) {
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
        c->inner += aabb_area(lo, hi) - aabb_area(n->lo, n->hi);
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
void opt_search_free(opt_ctx *c);

/* --- optimize_insert.c --- */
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
