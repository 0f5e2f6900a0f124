/* optimize_par.c - the insertion optimizer's phases on the run's thread pool
 * besides the moves (optimize_plan.c): the treelet sweep and the full
 * recount, each giving exactly what the one-thread phase gives (same tree,
 * same incremental sums added in the same order, the same cost to the bit).
 *
 * Worker contexts. Each pool thread has its own opt_ctx (wk[tid]) over the
 * shared tree: its own undo log (not kept: a worker's steps are never undone
 * one by one, see below), search queue, clock tick and scratch accounting. It
 * does not add to the inner-area sum but records every change in order
 * (dlog), and the caller adds them in the order one thread would have. Its
 * dirty-bit writes are atomic (bytes are shared by nodes of different
 * workers); a stop one worker sees (time, cancel) halts the others.
 *
 * Treelet sweep. The one-thread sweep visits inner nodes bottom-up; a treelet
 * at node r reads and rewrites only r's subtree and leaves r's box as it was
 * (r's box is the union of the treelet's leaves either way), so the sweeps of
 * disjoint subtrees commute and the sweep of the tree is: the sweeps of the
 * subtrees under a cut, then the nodes above it bottom-up. The cut is made by
 * splitting the largest box until there are 64 pieces a thread (at most 1024);
 * threads take pieces, largest first, from a shared counter; then the caller
 * walks the top of the tree in the one-thread order, adding each piece's
 * recorded sums where that order finishes the piece. A refit inside a piece
 * stops at the piece's root; the caller continues it there (a no-op when
 * boxes are exact unions of their children, as every builder and edit makes
 * them).
 *
 * Undo log. When the current tree must be kept as the way back to the best
 * one, each worker logs its pieces' edits and the caller appends the logs to
 * its own (the pieces are disjoint, so the order of the workers does not
 * matter for undoing); a log grown past its cap is then copied out as on one
 * thread (opt_step_done). A sweep that would log more than the cap (16 entries
 * per dirty node bound a treelet's edits) copies the best tree out first,
 * while the log is short. */
#include <stdlib.h>
#include <string.h>

#include "optimize_internal.h"

/* 1 when every inner node's box contains its children's boxes (the builders
 * make them exact unions; refits keep them so). */
static int boxes_nested(const bvh_t *t)
{
    const bvh_node *nodes = t->nodes;
    for (uint32_t i = 0; i < t->nnodes; i++) {
        const bvh_node *n = &nodes[i];
        if (bvh_is_leaf(n))
            continue;
        if (n->left >= t->nnodes || n->right >= t->nnodes)
            return 0;
        const bvh_node *a = &nodes[n->left], *b = &nodes[n->right];
        if (!aabb_contains(n->lo, n->hi, a->lo, a->hi) || !aabb_contains(n->lo, n->hi, b->lo, b->hi))
            return 0;
    }
    return 1;
}

void opt_par_start(opt_ctx *c, uint32_t threads)
{
    c->nthreads = 1;
    if (threads < 2 || c->p->method != OPT_INSERTION)
        return;
    opt_pool *pool;
    uint32_t n = opt_pool_start(&pool, threads);
    if (n < 2)
        return;
    c->wk = calloc(n, sizeof *c->wk);
    if (!c->wk) {
        opt_pool_stop(pool, NULL);
        return;
    }
    atomic_init(&c->halt_flag, 0);
    for (uint32_t i = 0; i < n; i++) {
        opt_ctx *w = &c->wk[i];
        w->t = c->t;
        w->m = c->m;
        w->p = c->p;
        w->leaf = c->leaf;
        w->avg_share = c->avg_share;
        w->t0 = c->t0;
        w->dirty = c->dirty;
        w->dirty_shared = 1;
        w->halt = &c->halt_flag;
        w->dlog_on = 1;
        w->nthreads = 1;
    }
    c->pool = pool;
    c->nthreads = n;
    c->par_fast = !c->p->threads_exact && !c->p->reject_worse;
    if (c->par_fast)
        c->nested = boxes_nested(c->t);
}

size_t opt_par_stop(opt_ctx *c, opt_pool_cpu *cpu)
{
    size_t bytes = 0;
    if (cpu)
        *cpu = (opt_pool_cpu){0, 0, 0, 0};
    opt_pool_stop(c->pool, cpu);
    opt_plan_free(c);
    free(c->cost_area);
    free(c->cost_n);
    c->cost_area = NULL;
    c->cost_n = NULL;
    c->pool = NULL;
    if (c->wk) {
        for (uint32_t i = 0; i < c->nthreads; i++) {
            opt_ctx *w = &c->wk[i];
            bytes += w->peak_bytes;
            free(w->log);
            free(w->dlog);
            opt_search_free(w);
        }
        bytes += c->nthreads * sizeof *c->wk;
        free(c->wk);
        c->wk = NULL;
    }
    c->nthreads = 1;
    return bytes;
}

void opt_par_take_stop(opt_ctx *c)
{
    int why = atomic_load(&c->halt_flag);
    if (why && !c->stop)
        c->stop = why;
    for (uint32_t i = 0; i < c->nthreads; i++)
        c->oom |= c->wk[i].oom;
}

/* ---- the full recount ---- */

#define COST_BLOCK 16384 /* node slots a block */

typedef struct cost_job {
    const bvh_t *t;
    double *area;        /* per block: its inner nodes' areas, in slot order */
    uint32_t *n;         /* per block: how many */
    uint32_t nblocks;
    atomic_uint next;
} cost_job;

static void cost_worker(void *arg, uint32_t tid)
{
    (void)tid;
    cost_job *j = arg;
    const bvh_node *nodes = j->t->nodes;
    for (;;) {
        uint32_t b = atomic_fetch_add(&j->next, 1);
        if (b >= j->nblocks)
            break;
        uint32_t lo = b * COST_BLOCK, hi = lo + COST_BLOCK;
        if (hi > j->t->nnodes)
            hi = j->t->nnodes;
        double *out = j->area + lo;
        uint32_t k = 0;
        for (uint32_t i = lo; i < hi; i++)
            if (!bvh_is_leaf(&nodes[i]))
                out[k++] = aabb_area(nodes[i].lo, nodes[i].hi);
        j->n[b] = k;
    }
}

double opt_par_cost(opt_ctx *c)
{
    const bvh_t *t = c->t;
    if (!t->nnodes || t->root == BVH_NONE)
        return 0.0;
    uint32_t nb = (t->nnodes + COST_BLOCK - 1) / COST_BLOCK;
    if (!c->cost_area) {
        c->cost_area = malloc((size_t)t->nnodes * sizeof *c->cost_area);
        c->cost_n = malloc(nb * sizeof *c->cost_n);
        if (!c->cost_area || !c->cost_n) {
            free(c->cost_area);
            free(c->cost_n);
            c->cost_area = NULL;
            c->cost_n = NULL;
            return bvh_cost(t, c->p->cost);
        }
        opt_account(c, (ptrdiff_t)((size_t)t->nnodes * sizeof *c->cost_area +
                                   nb * sizeof *c->cost_n));
    }
    cost_job j = {.t = t, .area = c->cost_area, .n = c->cost_n, .nblocks = nb};
    atomic_init(&j.next, 0);
    opt_pool_run(c->pool, cost_worker, &j);
    /* bvh_cost_sums' inner sum: the same terms added in the same order */
    double si = 0;
    for (uint32_t b = 0; b < nb; b++) {
        const double *a = c->cost_area + (size_t)b * COST_BLOCK;
        for (uint32_t k = 0; k < c->cost_n[b]; k++)
            si += a[k];
    }
    const bvh_node *r = &t->nodes[t->root];
    double ar = aabb_area(r->lo, r->hi);
    if (!(ar > 0))
        return c->p->cost.ci * t->ntris;
    return (c->p->cost.ct * si + c->p->cost.ci * c->leaf) / ar;
}

/* ---- treelet sweep ---- */

typedef struct piece {
    uint32_t node;
    uint32_t tid;        /* the worker that swept it */
    size_t d0, nd;       /* its inner-sum changes: wk[tid].dlog[d0 .. d0 + nd) */
    uint64_t moved;
    int done;            /* swept to its root */
} piece;

typedef struct sweep_job {
    opt_ctx *c;
    piece *pc;
    uint32_t *order;     /* pieces by falling box area */
    uint32_t npc;
    int n;
    atomic_uint next;
} sweep_job;

/* The one-thread sweep's walk, over the subtree of r only. */
static uint64_t sweep_subtree(opt_ctx *w, uint32_t r, int n, int *done)
{
    const bvh_node *nodes = w->t->nodes;
    uint32_t end = nodes[r].parent, cur = r, prev = end, visited = 0;
    uint64_t moved = 0;
    w->refit_stop1 = end + 1; /* 0 (no limit) when r is the root */
    while (cur != end) {
        const bvh_node *nd = &nodes[cur];
        if (prev == nd->parent && !bvh_is_leaf(nd)) {
            prev = cur;
            cur = nd->left;
            continue;
        }
        if (!bvh_is_leaf(nd) && prev == nd->left) {
            prev = cur;
            cur = nd->right;
            continue;
        }
        if (!bvh_is_leaf(nd)) {
            if ((++visited & 255) == 0 && opt_check_stop(w))
                return moved;
            moved += (uint64_t)opt_treelet_at(w, cur, n);
            opt_step_done(w);
            if (w->oom)
                return moved;
        }
        prev = cur;
        cur = nodes[cur].parent;
    }
    *done = 1;
    return moved;
}

static void sweep_worker(void *arg, uint32_t tid)
{
    sweep_job *j = arg;
    opt_ctx *w = &j->c->wk[tid];
    for (;;) {
        uint32_t k = atomic_fetch_add(&j->next, 1);
        if (k >= j->npc || opt_check_stop(w) || w->oom)
            break;
        piece *pc = &j->pc[j->order[k]];
        pc->tid = tid;
        pc->d0 = w->ndlog;
        pc->moved = sweep_subtree(w, pc->node, j->n, &pc->done);
        pc->nd = w->ndlog - pc->d0;
    }
}

/* Adds a piece's recorded changes, then continues refits stopped at its root. */
static void piece_merge(opt_ctx *c, const piece *pc)
{
    const double *d = c->wk[pc->tid].dlog + pc->d0;
    for (size_t i = 0; i < pc->nd; i++)
        c->inner += d[i];
    uint32_t up = c->t->nodes[pc->node].parent;
    if (up != BVH_NONE)
        opt_refit_up(c, up);
}

static int cmp_u32(const void *a, const void *b)
{
    uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
    return x < y ? -1 : x > y;
}

/* Index in pc (sorted by node) of node x, or -1. */
static long piece_of(const piece *pc, uint32_t npc, uint32_t x)
{
    size_t lo = 0, hi = npc;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (pc[mid].node < x)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo < npc && pc[lo].node == x ? (long)lo : -1;
}

/* Cut: split the largest inner box until `want` pieces (or only leaves). */
static uint32_t make_cut(const bvh_t *t, uint32_t *fr, uint32_t want)
{
    const bvh_node *nodes = t->nodes;
    uint32_t m = 0;
    fr[m++] = t->root;
    while (m < want) {
        long bi = -1;
        double ba = -1;
        for (uint32_t i = 0; i < m; i++) {
            const bvh_node *nd = &nodes[fr[i]];
            if (bvh_is_leaf(nd))
                continue;
            double a = opt_area(nd);
            if (a > ba) {
                ba = a;
                bi = (long)i;
            }
        }
        if (bi < 0)
            break;
        const bvh_node *nd = &nodes[fr[bi]];
        fr[bi] = nd->left;
        fr[m++] = nd->right;
    }
    /* only inner nodes are pieces */
    uint32_t k = 0;
    for (uint32_t i = 0; i < m; i++)
        if (!bvh_is_leaf(&nodes[fr[i]]))
            fr[k++] = fr[i];
    return k;
}

/* Appends the workers' logs of a sweep to the caller's (pieces are disjoint:
 * each node's entries are in one worker's log, in order, so any order of the
 * workers undoes it); returns -1 when the log cannot grow. */
static int logs_append(opt_ctx *c)
{
    for (uint32_t i = 0; i < c->nthreads; i++) {
        opt_ctx *w = &c->wk[i];
        while (c->caplog - c->nlog < w->nlog) {
            size_t cap = c->caplog;
            opt_log_grow(c);
            if (c->caplog == cap)
                return -1;
        }
        if (w->nlog)
            memcpy(c->log + c->nlog, w->log, w->nlog * sizeof *w->log);
        c->nlog += w->nlog;
        w->nlog = 0;
        w->log_keep = 0;
    }
    return 0;
}

/* Nodes marked dirty (edited since the last sweep): a bound on the sweep's
 * treelet roots. */
static size_t dirty_count(const opt_ctx *c)
{
    size_t nb = ((size_t)c->t->nnodes + 7) / 8, k = 0;
    for (size_t i = 0; i < nb; i++)
        k += (size_t)__builtin_popcount(c->dirty[i]);
    return k;
}

uint64_t opt_par_treelet_sweep(opt_ctx *c, int n)
{
    bvh_t *t = c->t;
    /* a sweep over much of the tree (the first one: all dirty) would log
     * past the cap anyway: the best tree is copied out before it, while the
     * log is short; else the sweep is logged (below) */
    if (c->log_keep && (!c->dirty || c->nlog + 16 * dirty_count(c) > c->cap_log) &&
        opt_materialize(c)) {
        c->oom = 1;
        return 0;
    }
    uint32_t want = 64 * c->nthreads;
    if (want > 1024)
        want = 1024;
    size_t bytes = want * (sizeof(uint32_t) * 2 + sizeof(piece));
    uint32_t *fr = malloc(want * sizeof *fr);
    uint32_t *order = malloc(want * sizeof *order);
    piece *pc = calloc(want, sizeof *pc);
    if (!fr || !order || !pc) {
        free(fr);
        free(order);
        free(pc);
        c->oom = 1;
        return 0;
    }
    opt_account(c, (ptrdiff_t)bytes);
    uint32_t npc = make_cut(t, fr, want);
    qsort(fr, npc, sizeof *fr, cmp_u32);
    for (uint32_t i = 0; i < npc; i++)
        pc[i].node = fr[i];
    /* schedule: largest area first (ties by node index); insertion sort is
     * enough for these few hundred */
    for (uint32_t i = 0; i < npc; i++) {
        double a = opt_area(&t->nodes[pc[i].node]);
        uint32_t k = i;
        while (k > 0 && opt_area(&t->nodes[pc[order[k - 1]].node]) < a) {
            order[k] = order[k - 1];
            k--;
        }
        order[k] = i;
    }
    for (uint32_t i = 0; i < c->nthreads; i++) {
        c->wk[i].ndlog = 0;
        c->wk[i].stop = 0;
        /* the way back to the best tree: the workers log their edits (never
         * copying the tree themselves), the caller takes the logs after */
        c->wk[i].nlog = 0;
        c->wk[i].log_keep = c->log_keep;
        c->wk[i].cap_log = SIZE_MAX;
    }
    sweep_job j = {.c = c, .pc = pc, .order = order, .npc = npc, .n = n};
    atomic_init(&j.next, 0);
    opt_pool_run(c->pool, sweep_worker, &j);
    for (uint32_t i = 0; i < c->nthreads; i++)
        c->wk[i].refit_stop1 = 0;
    opt_par_take_stop(c);
    if (c->log_keep && logs_append(c))
        c->oom = 1;
    opt_step_done(c); /* the tree is consistent: a long log is copied out */

    uint64_t moved = 0;
    int complete = !c->stop && !c->oom;
    for (uint32_t i = 0; i < npc; i++) {
        moved += pc[i].moved;
        complete &= pc[i].done;
    }
    if (!complete) {
        /* cut short: keep the sums right, in any order (such a run is not
         * reproducible anyway) */
        for (uint32_t i = 0; i < npc; i++)
            piece_merge(c, &pc[i]);
    } else {
        /* the top of the tree, bottom-up in the one-thread order */
        const bvh_node *nodes = t->nodes;
        uint32_t cur = t->root, prev = BVH_NONE;
        while (cur != BVH_NONE) {
            const bvh_node *nd = &nodes[cur];
            long k = piece_of(pc, npc, cur);
            if (k < 0 && !bvh_is_leaf(nd)) {
                if (prev == nd->parent) {
                    prev = cur;
                    cur = nd->left;
                    continue;
                }
                if (prev == nd->left) {
                    prev = cur;
                    cur = nd->right;
                    continue;
                }
                moved += (uint64_t)opt_treelet_at(c, cur, n);
                opt_step_done(c);
            } else if (k >= 0) {
                piece_merge(c, &pc[k]);
            }
            prev = cur;
            cur = nodes[cur].parent;
        }
        if (c->dirty && !c->oom) /* completed: every treelet is optimal now */
            memset(c->dirty, 0, ((size_t)t->nnodes + 7) / 8);
    }
    free(fr);
    free(order);
    free(pc);
    opt_account(c, -(ptrdiff_t)bytes);
    return moved;
}
