/* optimize_plan.c - the insertion batch on the thread pool, in two modes.
 *
 * Plans. A batch's picks are taken in chunks (PLAN_CHUNK a thread). For a
 * chunk, the pool's threads plan every pick's whole move (remove, both
 * searches, both insertions, refits) on the tree as it stands, each through
 * its own view: the nodes a plan writes go to an overlay, and (exact mode)
 * every node it reads from the shared tree is recorded. Nobody writes the
 * tree while plans are made.
 *
 * Exact mode (opt_params.threads_exact): one thread's trees. The calling
 * thread walks the chunk in selection order, doing the one-thread loop's
 * checks; a pick whose plan read no node that an earlier move of the chunk
 * changed (nor the root index) gets its plan applied: the plan is a function
 * of what it read, so it is the move one thread would make now (same nodes
 * written with the same content, touched and logged as that move touches
 * them, the same inner-sum changes added in the same order). Any other pick
 * (a conflict, or a plan that could not be made: a move writing more than
 * OPT_PLAN_MAX_WRITES nodes, an allocation) is moved by the calling thread
 * with the one-thread code. Either way the nodes the move changed are marked
 * for the rest of the chunk. So the tree, the history and the random stream
 * are those of one thread whatever the number of threads; only the work done
 * twice (plans that conflict) and the time differ. Random draws: the
 * search's tie walk draws from the run's random state, which the moves
 * before a pick advance. A plan draws from an assumed state (the chunk's
 * start advanced by the draws the earlier picks' plans made: the picks that
 * draw are planned a second time once the first round has counted them) and
 * is applied only when the run's state is exactly the one it assumed.
 *
 * Fast mode (the default with threads > 1; not with reject_worse): a plan is
 * kept only as its places (the node each child of the removed pair goes
 * next to, and that node's parent), and nothing is searched twice while the
 * places still fit. The calling thread applies chunk k's moves, in selection
 * order and with the one-thread checks, to an overlay of its own over the
 * tree while the pool (the caller too once it is done) plans chunk k + 1 on
 * the tree without chunk k's moves; then the overlay is written into the tree
 * (logged and marked dirty like any edit) and the next chunk starts. A move
 * is applied at its plan's places when the pick still has the parent and
 * children the plan removed and each place is, when its insertion is made, a
 * tree node outside the moved subtrees with the parent the plan saw (checked
 * by walking to the root); else the caller moves that pick with searches on
 * the overlaid tree. Boxes and the inner-area sum are those of the tree as
 * it is (the refits run on it), so the cost stays exact; a place may be a
 * little worse than a search on the current tree would find (the tree it was
 * found on is up to two chunks of moves old). Every pick's tie walks draw
 * from a state of its own (the chunk's word from the run's stream, mixed
 * with the pick's index). So the result depends on the seed and the number
 * of threads (through the chunk size) only, not on which thread planned
 * what or when; it is not one thread's result.
 *
 * Chunk size: PLAN_CHUNK (exact) or FAST_CHUNK (fast) picks a thread. Plans
 * later in a chunk see more of its moves as conflicts; a smaller chunk costs
 * more pool round trips. */
#include <stdlib.h>
#include <string.h>

#include "optimize_internal.h"

#define PLAN_CHUNK 32 /* picks per thread and chunk (exact mode) */
#ifndef FAST_CHUNK
#define FAST_CHUNK 32 /* the same in the fast mode */
#endif

/* ---- views ---- */

static int view_init(opt_ctx *w)
{
    opt_view *v = calloc(1, sizeof *v);
    if (!v)
        return -1;
    w->view = v;
    v->hcap = 2 * OPT_PLAN_MAX_WRITES;
    v->slot = malloc(v->hcap * sizeof *v->slot);
    if (!v->slot)
        return -1;
    memset(v->slot, 0xFF, v->hcap * sizeof *v->slot);
    opt_account(w, (ptrdiff_t)(sizeof *v + v->hcap * sizeof *v->slot));
    return 0;
}

static void view_free(opt_view *v)
{
    if (!v)
        return;
    free(v->slot);
    free(v->idx);
    free(v->node);
    free(v->pos);
    free(v->rd);
    free(v);
}

void opt_view_read_grow(opt_view *v)
{
    size_t nc = v->caprd ? 2 * v->caprd : 16384;
    uint32_t *r = realloc(v->rd, nc * sizeof *r);
    if (!r)
        return;
    v->rd = r;
    v->caprd = nc; /* (accounted when the plans end: opt_plan_free) */
}

/* Room for one more plan's writes, so overlay pointers stay valid during it. */
static int view_reserve(opt_ctx *w)
{
    opt_view *v = w->view;
    size_t need = v->nov + OPT_PLAN_MAX_WRITES + 1;
    if (need <= v->capov)
        return 0;
    size_t nc = v->capov ? 2 * v->capov : 4096;
    while (nc < need)
        nc *= 2;
    uint32_t *i = realloc(v->idx, nc * sizeof *i);
    if (!i)
        return -1;
    v->idx = i;
    bvh_node *n = realloc(v->node, nc * sizeof *n);
    if (!n)
        return -1;
    v->node = n;
    uint32_t *p = realloc(v->pos, nc * sizeof *p);
    if (!p)
        return -1;
    v->pos = p;
    opt_account(w, (ptrdiff_t)((nc - v->capov) * (2 * sizeof *i + sizeof *n)));
    v->capov = nc;
    return 0;
}

/* A grown view's hash twice as large (its entries stay where they are). */
static int view_rehash(opt_view *v)
{
    size_t nc = 2 * v->hcap;
    uint32_t *sl = malloc(nc * sizeof *sl);
    if (!sl)
        return -1;
    memset(sl, 0xFF, nc * sizeof *sl);
    for (size_t k = 0; k < v->nov; k++) {
        uint32_t h = opt_view_hash(v->idx[k], nc);
        while (sl[h] != BVH_NONE)
            h = (h + 1) & (uint32_t)(nc - 1);
        sl[h] = (uint32_t)k;
        v->pos[k] = h;
    }
    free(v->slot);
    v->slot = sl;
    v->hcap = nc;
    return 0;
}

/* Node i for writing: copied into the overlay on first use. */
static bvh_node *vput(opt_ctx *w, uint32_t i)
{
    opt_view *v = w->view;
    bvh_node *o = opt_view_find(v, i);
    if (o)
        return o;
    const bvh_node *src = opt_vget(v, w->t->nodes, i);
    size_t k = v->nov;
    if (v->grow) {
        if (2 * (k + 1) > v->hcap && view_rehash(v))
            v->abort = 1; /* out of memory: the chunk's overlay is thrown away */
        if (k + 1 >= v->hcap || k + 1 >= v->capov) {
            v->abort = 1;
            v->node[v->capov] = *src; /* the spare entry */
            return &v->node[v->capov];
        }
    } else if (k - v->base >= OPT_PLAN_MAX_WRITES) {
        v->abort = 1;
        k = v->base + OPT_PLAN_MAX_WRITES; /* a spare entry (reserved), never applied */
        v->node[k] = *src;
        return &v->node[k];
    }
    v->nov++;
    v->idx[k] = i;
    v->node[k] = *src;
    uint32_t h = opt_view_hash(i, v->hcap);
    while (v->slot[h] != BVH_NONE)
        h = (h + 1) & (uint32_t)(v->hcap - 1);
    v->slot[h] = (uint32_t)k;
    v->pos[k] = h;
    return &v->node[k];
}

/* ---- the one-thread move (optimize_insert.c), through the view ---- */

static void p_refit_up(opt_ctx *w, uint32_t i)
{
    opt_view *v = w->view;
    const bvh_node *nodes = w->t->nodes;
    while (i != BVH_NONE && !v->abort) {
        const bvh_node *n = opt_vshape(v, nodes, i);
        const bvh_node *a = opt_vshape(v, nodes, n->left), *b = opt_vshape(v, nodes, n->right);
        float lo[3], hi[3];
        int same = 1;
        for (int k = 0; k < 3; k++) {
            lo[k] = a->lo[k] < b->lo[k] ? a->lo[k] : b->lo[k];
            hi[k] = a->hi[k] > b->hi[k] ? a->hi[k] : b->hi[k];
            same &= lo[k] == n->lo[k] && hi[k] == n->hi[k];
        }
        if (same)
            return;
        bvh_node *m = vput(w, i);
        opt_inner_add(w, aabb_area(lo, hi) - aabb_area(m->lo, m->hi));
        for (int k = 0; k < 3; k++) {
            m->lo[k] = lo[k];
            m->hi[k] = hi[k];
        }
        i = m->parent;
    }
}

static int p_tie_up(opt_ctx *w, uint32_t P, uint32_t n, uint32_t I)
{
    if (P == BVH_NONE)
        return 0;
    opt_view *v = w->view;
    const bvh_node *nodes = w->t->nodes;
    const bvh_node *pp = opt_vshape(v, nodes, P), *nn = opt_vshape(v, nodes, n);
    const bvh_node *ii = opt_vshape(v, nodes, I);
    return opt_union_is(pp, nn->lo, nn->hi, ii->lo, ii->hi);
}

static uint32_t p_climb_ties(opt_ctx *w, uint32_t n, uint32_t I)
{
    opt_view *v = w->view;
    const bvh_node *nodes = w->t->nodes;
    uint32_t P = opt_vget(v, nodes, n)->parent;
    if (bvh_is_leaf(opt_vshape(v, nodes, I)) || !p_tie_up(w, P, n, I))
        return n;
    uint32_t h = 0;
    for (uint32_t m = I;; h++) {
        const bvh_node *mm = opt_vshape(v, nodes, m);
        if (bvh_is_leaf(mm))
            break;
        uint64_t z = (uint64_t)m * 0x9E3779B97F4A7C15ull;
        m = (z >> 32) & 1 ? mm->right : mm->left;
    }
    while (h-- && p_tie_up(w, P, n, I)) {
        n = P;
        P = opt_vget(v, nodes, n)->parent;
    }
    return n;
}

/* Makes free node I and node N children of Q, in N's place. */
static void p_insert_next_to(opt_ctx *w, uint32_t I, uint32_t Q, uint32_t N)
{
    opt_view *v = w->view;
    const bvh_node *nodes = w->t->nodes;
    uint32_t pn = opt_vget(v, nodes, N)->parent;
    bvh_node *q = vput(w, Q);
    const bvh_node *nn = opt_vshape(v, nodes, N), *ii = opt_vshape(v, nodes, I);
    for (int k = 0; k < 3; k++) {
        q->lo[k] = nn->lo[k] < ii->lo[k] ? nn->lo[k] : ii->lo[k];
        q->hi[k] = nn->hi[k] > ii->hi[k] ? nn->hi[k] : ii->hi[k];
    }
    q->left = N;
    q->right = I;
    q->count = 0;
    q->parent = pn;
    if (v->ntg < 2) {
        v->tg[v->ntg] = N;
        v->tgp[v->ntg++] = pn;
    }
    vput(w, N)->parent = Q;
    vput(w, I)->parent = Q;
    opt_inner_add(w, opt_area(q));
    if (pn == BVH_NONE) {
        v->root = Q;
    } else {
        bvh_node *pp = vput(w, pn);
        if (pp->left == N)
            pp->left = Q;
        else
            pp->right = Q;
        p_refit_up(w, pn);
    }
}

static void p_insert_at(opt_ctx *w, uint32_t I, uint32_t Q)
{
    opt_view *v = w->view;
    const bvh_node *nodes = w->t->nodes;
    const bvh_node *iv = opt_vshape(v, nodes, I);
    float ilo[3], ihi[3];
    memcpy(ilo, iv->lo, sizeof ilo);
    memcpy(ihi, iv->hi, sizeof ihi);
    uint32_t s = opt_plan_search(w, ilo, ihi);
    if (v->abort)
        return;
    uint32_t N = p_climb_ties(w, s, I);
    if (v->places && v->ntg == 1) { /* the last place of a fast-mode plan: */
        v->tg[1] = N;                /* nothing reads the tree after it */
        v->tgp[1] = opt_vget(v, nodes, N)->parent;
        v->ntg = 2;
        return;
    }
    p_insert_next_to(w, I, Q, N);
}

/* Removes x and its parent P (x's sibling takes P's place); returns P. */
static uint32_t p_remove_pair(opt_ctx *w, uint32_t x)
{
    opt_view *v = w->view;
    const bvh_node *nodes = w->t->nodes;
    uint32_t P = opt_vget(v, nodes, x)->parent;
    const bvh_node *pv = opt_vget(v, nodes, P);
    uint32_t G = pv->parent;
    uint32_t S = pv->left == x ? pv->right : pv->left;
    bvh_node *g = vput(w, G);
    if (g->left == P)
        g->left = S;
    else
        g->right = S;
    vput(w, S)->parent = G;
    opt_inner_add(w, -(opt_area(opt_vshape(v, nodes, x)) + opt_area(opt_vshape(v, nodes, P))));
    p_refit_up(w, G);
    return P;
}

static uint32_t p_move_node(opt_ctx *w, uint32_t x)
{
    opt_view *v = w->view;
    const bvh_node *nodes = w->t->nodes;
    const bvh_node *xv = opt_vget(v, nodes, x);
    uint32_t L = xv->left, R = xv->right;
    uint32_t P = p_remove_pair(w, x);
    if (v->abort)
        return P;
    if (opt_area(opt_vshape(v, nodes, L)) < opt_area(opt_vshape(v, nodes, R))) {
        uint32_t tmp = L;
        L = R;
        R = tmp;
    }
    v->L = L;
    v->R = R;
    p_insert_at(w, L, x);
    if (v->abort)
        return P;
    p_insert_at(w, R, P);
    return P;
}

/* ---- chunks ---- */

typedef struct plan_job {
    opt_ctx *c;
    opt_plan *plans;    /* the chunk's plans */
    size_t a, n;        /* the chunk's first pick and its size */
    const uint32_t *redo; /* second round: these picks of the chunk only */
    size_t nredo;
    uint64_t rng;       /* first round: the random state every plan assumes;
                           fast mode: the chunk's, each pick's derived from it */
    int fast;
    atomic_size_t next;
} plan_job;

static int plannable(const opt_ctx *c, uint32_t x, int fast)
{
    size_t h = fast ? SIZE_MAX : opt_set_find(&c->sel, x);
    if (h != SIZE_MAX && c->sel.flag[h])
        return 0; /* reused earlier in the batch (the fast mode's caller is
                     writing those flags meanwhile: it checks them itself) */
    const bvh_node *n = &c->t->nodes[x];
    return !bvh_is_leaf(n) && n->parent != BVH_NONE && n->parent != c->t->root;
}

/* Pick k's own random state in the fast mode. */
static inline uint64_t pick_rng(uint64_t chunk, size_t k)
{
    return chunk ^ ((uint64_t)(k + 1) * 0xD1B54A32D192ED03ull);
}

static void plan_loop(plan_job *j, uint32_t tid)
{
    opt_ctx *c = j->c, *w = &c->wk[tid];
    opt_view *v = w->view;
    if (!j->redo) { /* the first round: buffers from scratch */
        v->nov = 0;
        v->nrd = 0;
        w->ndlog = 0;
    }
    for (;;) {
        size_t q = atomic_fetch_add(&j->next, 1);
        if (q >= (j->redo ? j->nredo : j->n))
            break;
        size_t k = j->redo ? j->redo[q] : q;
        opt_plan *pl = &j->plans[k];
        pl->ok = 0;
        uint64_t rng0 = j->fast ? pick_rng(j->rng, k) : j->redo ? c->redo_rng[q] : j->rng;
        uint32_t x = c->sel_list[j->a + k];
        if (j->fast) { /* only the places are kept: the buffers from scratch */
            v->nov = 0;
            v->nrd = 0;
            w->ndlog = 0;
        }
        if (!plannable(c, x, j->fast) || view_reserve(w))
            continue;
        v->base = v->nov;
        v->root = c->t->root;
        v->rng = rng0;
        v->draws = 0;
        v->abort = 0;
        v->norec = j->fast;
        v->places = j->fast;
        v->ntg = 0;
        w->oom = 0;
        size_t r0 = v->nrd, d0 = w->ndlog;
        uint32_t P = p_move_node(w, x);
        for (size_t e = v->base; e < v->nov; e++)
            v->slot[v->pos[e]] = BVH_NONE;
        if (v->abort || w->oom || v->ntg != 2) {
            v->nov = v->base;
            v->nrd = r0;
            w->ndlog = d0;
            w->oom = 0;
            continue;
        }
        *pl = (opt_plan){.ok = 1, .tid = tid, .P = P, .root = v->root, .draws = v->draws,
                         .rng0 = rng0, .rng1 = v->rng, .r0 = r0, .nr = v->nrd - r0,
                         .w0 = v->base, .nw = v->nov - v->base, .d0 = d0,
                         .nd = w->ndlog - d0, .L = v->L, .R = v->R, .N1 = v->tg[0],
                         .pn1 = v->tgp[0], .N2 = v->tg[1], .pn2 = v->tgp[1]};
    }
}

static void plan_worker(void *arg, uint32_t tid) { plan_loop(arg, tid); }

static void chg_clear(opt_ctx *c)
{
    for (size_t i = 0; i < c->nchg; i++) {
        c->chg[c->chg_list[i] >> 3] = 0;
        c->chg_shape[c->chg_list[i] >> 3] = 0;
    }
    c->nchg = 0;
    c->root_chg = 0;
}

uint32_t opt_plan_chunk_size(const opt_ctx *c) { return PLAN_CHUNK * c->nthreads; }

int opt_plan_chunk(opt_ctx *c, size_t a, size_t b)
{
    size_t n = b - a;
    c->chunk0 = a;
    if (c->plan_skip) {
        c->plan_skip--;
        return 0;
    }
    if (c->t->nnodes >= OPT_READ_SHAPE)
        goto none; /* node indices would not leave the read tag's bit */
    if (!c->chg) {
        size_t nb = ((size_t)c->t->nnodes + 7) / 8;
        c->chg = calloc(nb, 1);
        c->chg_shape = calloc(nb, 1);
        if (!c->chg || !c->chg_shape)
            goto none;
        opt_account(c, (ptrdiff_t)(2 * nb));
    }
    chg_clear(c);
    if (n > c->capplans) {
        opt_plan *np = realloc(c->plans, n * sizeof *np);
        if (!np)
            goto none;
        c->plans = np;
        uint32_t *nr = realloc(c->redo, n * sizeof *nr);
        if (!nr)
            goto none;
        c->redo = nr;
        uint64_t *ng = realloc(c->redo_rng, n * sizeof *ng);
        if (!ng)
            goto none;
        c->redo_rng = ng;
        opt_account(c, (ptrdiff_t)((n - c->capplans) * (sizeof *np + sizeof *nr + sizeof *ng)));
        c->capplans = n;
    }
    for (uint32_t i = 0; i < c->nthreads; i++)
        if (!c->wk[i].view && view_init(&c->wk[i]))
            goto none;
    plan_job j = {.c = c, .plans = c->plans, .a = a, .n = n, .rng = c->rng};
    atomic_init(&j.next, 0);
    opt_pool_run(c->pool, plan_worker, &j);
    c->plans_made += n;
    /* the picks that drew, after others that drew: again, from the state
     * the first round's draws lead to */
    uint64_t drawn = 0;
    size_t nredo = 0;
    for (size_t k = 0; k < n; k++) {
        const opt_plan *pl = &c->plans[k];
        if (!pl->ok || !pl->draws)
            continue;
        if (drawn) {
            c->redo[nredo] = (uint32_t)k;
            c->redo_rng[nredo++] = c->rng + drawn * OPT_RNG_STEP;
        }
        drawn += pl->draws;
    }
    if (nredo) {
        plan_job j2 = {.c = c, .plans = c->plans, .a = a, .n = n, .redo = c->redo,
                       .nredo = nredo};
        atomic_init(&j2.next, 0);
        opt_pool_run(c->pool, plan_worker, &j2);
        c->plans_made += nredo;
    }
    /* the other threads' share: when they made under an eighth of the plans
     * (not scheduled in time), the next chunks go without plans, a pause that
     * doubles up to 64 chunks while it lasts (results do not depend on it) */
    size_t helped = 0;
    for (size_t k = 0; k < n; k++)
        helped += c->plans[k].ok && c->plans[k].tid != 0;
    if (8 * helped < n && !c->p->check_every) { /* (debug runs always plan) */
        c->plan_backoff = c->plan_backoff ? 2 * c->plan_backoff : 1;
        if (c->plan_backoff > 64)
            c->plan_backoff = 64;
        c->plan_skip = c->plan_backoff;
    } else {
        c->plan_backoff = 0;
    }
    return 1;
none: /* no plans: every pick of the chunk is moved by the caller */
    return 0;
}

int opt_plan_take(opt_ctx *c, size_t j, uint32_t *P)
{
    if (c->root_chg || j - c->chunk0 >= c->capplans) {
        return 0;
    }
    const opt_plan *pl = &c->plans[j - c->chunk0];
    if (!pl->ok) {
        return 0;
    }
    if (pl->draws && pl->rng0 != c->rng) {
        return 0;
    }
    opt_ctx *w = &c->wk[pl->tid];
    const opt_view *v = w->view;
    const unsigned char *chg = c->chg, *chs = c->chg_shape;
    for (size_t r = pl->r0, e = pl->r0 + pl->nr; r < e; r++) {
        uint32_t i = v->rd[r];
        const unsigned char *bits = i & OPT_READ_SHAPE ? chs : chg;
        i &= ~OPT_READ_SHAPE;
        if ((bits[i >> 3] >> (i & 7)) & 1) {
            return 0;
        }
    }
    bvh_node *nodes = c->t->nodes;
    for (size_t k = pl->w0, e = pl->w0 + pl->nw; k < e; k++) {
        opt_touch(c, v->idx[k]);
        nodes[v->idx[k]] = v->node[k];
    }
    for (size_t d = pl->d0, e = pl->d0 + pl->nd; d < e; d++)
        opt_inner_add(c, w->dlog[d]);
    if (pl->root != c->t->root)
        opt_set_root(c, pl->root);
    if (pl->draws)
        c->rng = pl->rng1;
    *P = pl->P;
    c->plans_used++;
    return 1;
}

static void chg_set(opt_ctx *c, uint32_t i, int shape)
{
    unsigned char bit = (unsigned char)(1u << (i & 7));
    if (shape)
        c->chg_shape[i >> 3] |= bit;
    if (c->chg[i >> 3] & bit)
        return;
    if (c->nchg == c->capchg) {
        size_t nc = c->capchg ? 2 * c->capchg : 4096;
        uint32_t *l = realloc(c->chg_list, nc * sizeof *l);
        if (!l) {
            c->root_chg = 1; /* no record: nothing more is taken from plans */
            return;
        }
        opt_account(c, (ptrdiff_t)((nc - c->capchg) * sizeof *l));
        c->chg_list = l;
        c->capchg = nc;
    }
    c->chg[i >> 3] |= bit;
    c->chg_list[c->nchg++] = i;
}

void opt_plan_mark(opt_ctx *c, size_t mark)
{
    if (!c->chg)
        return;
    const bvh_node *nodes = c->t->nodes;
    for (size_t k = mark; k < c->nlog; k++) {
        const opt_undo *u = &c->log[k];
        if (u->idx == BVH_NONE) {
            if (u->old.left != c->t->root)
                c->root_chg = 1;
        } else {
            const bvh_node *a = &u->old, *b = &nodes[u->idx];
            int shape = memcmp(a->lo, b->lo, sizeof a->lo) || memcmp(a->hi, b->hi, sizeof a->hi) ||
                        a->left != b->left || a->right != b->right || a->count != b->count;
            if (shape || a->parent != b->parent)
                chg_set(c, u->idx, shape);
        }
    }
}

/* ---- the fast mode ---- */

/* The caller's context for applying a chunk: a view whose hash grows and
 * whose storage has an entry for every node of the tree (allocated, touched
 * only as far as a chunk's moves write), no recorded reads. */
static int apply_init(opt_ctx *c)
{
    opt_ctx *a = calloc(1, sizeof *a);
    if (!a)
        return -1;
    c->apc = a;
    a->t = c->t;
    a->m = c->m;
    a->p = c->p;
    a->nthreads = 1;
    opt_view *v = calloc(1, sizeof *v);
    if (!v)
        return -1;
    a->view = v;
    size_t cap = (size_t)c->t->nnodes + 1;
    v->idx = malloc(cap * sizeof *v->idx);
    v->node = malloc((cap + 1) * sizeof *v->node);
    v->pos = malloc(cap * sizeof *v->pos);
    v->hcap = 1u << 12;
    v->slot = malloc(v->hcap * sizeof *v->slot);
    if (!v->idx || !v->node || !v->pos || !v->slot)
        return -1;
    memset(v->slot, 0xFF, v->hcap * sizeof *v->slot);
    opt_account(a, (ptrdiff_t)(sizeof *a + sizeof *v + v->hcap * sizeof *v->slot));
    v->capov = cap;
    v->grow = 1;
    v->norec = 1;
    v->ntg = 2; /* places are not recorded */
    return 0;
}

/* 1 when node u's box is not inside box a: then u is not below the node
 * whose box a is, and neither is any ancestor of u (boxes contain their
 * children's boxes: opt_ctx.nested). */
static inline int outside(const bvh_node *u, const bvh_node *a)
{
    return u->lo[0] < a->lo[0] || u->lo[1] < a->lo[1] || u->lo[2] < a->lo[2] ||
           u->hi[0] > a->hi[0] || u->hi[1] > a->hi[1] || u->hi[2] > a->hi[2];
}

/* 1 when plan pl (made on an earlier tree) still fits x in the tree the view
 * shows: x has the plan's parent and children, and both places the plan found
 * are in the tree at the time each insertion is made (not x's removed pair
 * nor below it, nor below the child still to be inserted) with the parents
 * the plan saw there. All is decided before the move: L goes next to N1
 * under x, so N2's parent then is x for N1 and L, N1's parent for x, G for
 * x's sibling S (whose parent P goes), and its own otherwise. "Below x" is
 * decided by walking up from the place, with nested boxes only as far as the
 * first node whose box is not inside x's (nothing above it is below x): a
 * few levels instead of the path to the root. */
static int fits(opt_view *v, const bvh_node *nodes, uint32_t x, const opt_plan *pl, int nested)
{
    const bvh_node *xn = opt_vget(v, nodes, x);
    uint32_t P = xn->parent, L = pl->L, R = pl->R;
    if (P != pl->P || !((xn->left == L && xn->right == R) || (xn->left == R && xn->right == L)))
        return 0;
    const bvh_node *pv = opt_vget(v, nodes, P);
    uint32_t G = pv->parent, S = pv->left == x ? pv->right : pv->left;
    uint32_t N1 = pl->N1, N2 = pl->N2;
    if (N1 == x || N1 == P || (N1 == S ? G : opt_vget(v, nodes, N1)->parent) != pl->pn1)
        return 0;
    for (uint32_t u = N1; u != BVH_NONE;) {
        if (u == x)
            return 0; /* below x: removed with it */
        const bvh_node *un = opt_vget(v, nodes, u);
        if (nested && outside(un, xn))
            break;
        u = un->parent;
    }
    if (N2 == R || N2 == P)
        return 0;
    uint32_t p2 = N2 == N1 || N2 == L ? x
                  : N2 == x           ? pl->pn1
                  : N2 == S           ? G
                                      : opt_vget(v, nodes, N2)->parent;
    if (p2 != pl->pn2)
        return 0;
    const bvh_node *rn = opt_vget(v, nodes, R);
    for (uint32_t u = N2; u != BVH_NONE && u != x;) {
        if (u == R)
            return 0; /* below R: not in the tree while R is inserted */
        const bvh_node *un = opt_vget(v, nodes, u);
        if (nested && outside(un, rn))
            break;
        u = un->parent;
    }
    return 1;
}

/* Applies picks a .. a + n of the batch (plans[k] for pick a + k) through the
 * caller's overlay, in order, with the one-thread loop's checks; a pick whose
 * plan does not fit is moved with searches on the overlaid tree. */
static uint64_t apply_chunk(opt_ctx *c, size_t a, size_t n, const opt_plan *plans, uint64_t rng)
{
    opt_ctx *ap = c->apc;
    opt_view *v = ap->view;
    const bvh_node *nodes = c->t->nodes;
    uint64_t moved = 0;
    for (size_t k = 0; k < n && !v->abort && !ap->oom; k++) {
        if (opt_check_stop(c))
            break;
        uint32_t x = c->sel_list[a + k];
        size_t h = opt_set_find(&c->sel, x);
        if (h != SIZE_MAX && c->sel.flag[h])
            continue; /* slot reused earlier in this batch */
        const bvh_node *xn = opt_vget(v, nodes, x);
        if (bvh_is_leaf(xn) || xn->parent == BVH_NONE || xn->parent == v->root)
            continue;
        const opt_plan *pl = &plans[k];
        uint32_t P = xn->parent;
        v->rng = pick_rng(rng, k);
        if (pl->ok && fits(v, nodes, x, pl, c->nested)) {
            p_remove_pair(ap, x);
            p_insert_next_to(ap, pl->L, x, pl->N1);
            p_insert_next_to(ap, pl->R, P, pl->N2);
            c->plans_used++;
        } else {
            p_move_node(ap, x);
        }
        opt_pick_moved(c, x, P);
        moved++;
    }
    return moved;
}

/* Writes the overlay into the tree (logged and marked dirty as edits are). */
static void apply_flush(opt_ctx *c)
{
    opt_ctx *ap = c->apc;
    opt_view *v = ap->view;
    if (v->nov > v->hw) { /* the entries a chunk touched at most */
        opt_account(ap, (ptrdiff_t)((v->nov - v->hw) * (2 * sizeof *v->idx + sizeof *v->node)));
        v->hw = v->nov;
    }
    if (v->abort || ap->oom) { /* out of memory: the tree stays as it was */
        c->oom = 1;
    } else {
        bvh_node *nodes = c->t->nodes;
        for (size_t e = 0; e < v->nov; e++) {
#if defined(__GNUC__)
            if (e + 16 < v->nov) /* the tree's nodes are cache misses: ask early */
                __builtin_prefetch(&nodes[v->idx[e + 16]], 1);
#endif
            opt_touch(c, v->idx[e]);
            nodes[v->idx[e]] = v->node[e];
        }
        if (v->root != c->t->root)
            opt_set_root(c, v->root);
        c->inner = ap->inner;
    }
    for (size_t e = 0; e < v->nov; e++)
        v->slot[v->pos[e]] = BVH_NONE;
    v->nov = 0;
    opt_step_done(c);
}

typedef struct pipe_job {
    opt_ctx *c;
    size_t a, n;         /* the chunk to apply */
    const opt_plan *plans;
    uint64_t rng;
    uint64_t moved;
    plan_job next;       /* the chunk to plan meanwhile */
} pipe_job;

static void pipe_worker(void *arg, uint32_t tid)
{
    pipe_job *j = arg;
    if (tid == 0 && j->n)
        j->moved = apply_chunk(j->c, j->a, j->n, j->plans, j->rng);
    plan_loop(&j->next, tid);
}

uint64_t opt_fast_batch(opt_ctx *c, size_t ns)
{
    size_t C = (size_t)FAST_CHUNK * c->nthreads;
    if (ns == 0)
        return 0;
    if (2 * C > c->capplans) {
        opt_plan *np = realloc(c->plans, 2 * C * sizeof *np);
        if (!np) {
            c->oom = 1;
            return 0;
        }
        opt_account(c, (ptrdiff_t)((2 * C - c->capplans) * sizeof *np));
        c->plans = np;
        c->capplans = 2 * C;
    }
    for (uint32_t i = 0; i < c->nthreads; i++)
        if (!c->wk[i].view && view_init(&c->wk[i])) {
            c->oom = 1;
            return 0;
        }
    if (!c->apc && apply_init(c)) {
        c->oom = 1;
        return 0;
    }
    opt_ctx *ap = c->apc;
    opt_plan *buf[2] = {c->plans, c->plans + C};
    /* the first chunk is planned alone; then each chunk is applied by the
     * caller while the pool plans the next one on the tree before it */
    size_t a = 0, n = ns < C ? ns : C;
    uint64_t rng = opt_rand(c);
    pipe_job j0 = {.c = c, .next = {.c = c, .plans = buf[0], .a = 0, .n = n, .rng = rng,
                                    .fast = 1}};
    atomic_init(&j0.next.next, 0);
    opt_pool_run(c->pool, pipe_worker, &j0);
    c->plans_made += n;
    uint64_t moved = 0;
    for (size_t k = 0; a < ns; k++) {
        size_t a2 = a + n, n2 = a2 < ns ? (ns - a2 < C ? ns - a2 : C) : 0;
        uint64_t rng2 = n2 ? opt_rand(c) : 0;
        pipe_job j = {.c = c, .a = a, .n = n, .plans = buf[k & 1], .rng = rng,
                      .next = {.c = c, .plans = buf[(k + 1) & 1], .a = a2, .n = n2,
                               .rng = rng2, .fast = 1}};
        atomic_init(&j.next.next, 0);
        ap->view->root = c->t->root;
        ap->inner = c->inner;
        opt_pool_run(c->pool, pipe_worker, &j);
        c->plans_made += n2;
        moved += j.moved;
        apply_flush(c);
        if (c->stop || c->oom)
            break;
        a = a2;
        n = n2;
        rng = rng2;
    }
    return moved;
}

void opt_plan_free(opt_ctx *c)
{
    free(c->plans);
    free(c->redo);
    free(c->redo_rng);
    c->redo = NULL;
    c->redo_rng = NULL;
    free(c->chg);
    free(c->chg_shape);
    free(c->chg_list);
    c->plans = NULL;
    c->chg = NULL;
    c->chg_shape = NULL;
    c->chg_list = NULL;
    c->capplans = c->nchg = c->capchg = 0;
    if (c->apc) {
        if (c->wk) /* with the threads' scratch (opt_par_stop) */
            c->wk[0].peak_bytes += c->apc->peak_bytes;
        view_free(c->apc->view);
        opt_search_free(c->apc);
        free(c->apc);
        c->apc = NULL;
    }
    for (uint32_t i = 0; c->wk && i < c->nthreads; i++) {
        opt_view *v = c->wk[i].view;
        if (v)
            c->wk[i].peak_bytes += v->caprd * sizeof *v->rd;
        view_free(v);
        c->wk[i].view = NULL;
    }
}
