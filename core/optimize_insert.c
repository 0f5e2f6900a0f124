/* optimize_insert.c - one batch of the insertion-based optimizer (Bittner,
 * Hapala, Havran 2013): for each selected inner node X with parent P, remove X
 * and P (X's sibling takes P's place, boxes refit up to the root), then
 * reinsert X's two children, the one of larger area first, each at the place
 * the branch-and-bound search finds best (among exact ties, one that keeps
 * runs of identical boxes balanced), reusing X and P as the new parents.
 *
 * Within a batch a selected node whose slot was already reused (as X or P) by
 * an earlier step now stands for a different node and is skipped; any other
 * selected node is re-checked (still inner, not the root or its child) before
 * it moves, so the tree stays valid whatever the order. Slots reused in the
 * last p->tabu batches are left out of the measure-based picks: without that
 * the freshly built parents (whose ratios are high by construction) win the
 * next batch again and the optimizer cycles. */
#include <math.h>
#include <stdlib.h>

#include "optimize_internal.h"

/* On a run of identical boxes the search walks down to a leaf (see
 * optimize_search.c), right for a single leaf I but not for a subtree: I's
 * leaves would end up as deep as the walk went plus I's own height. Moving the
 * place from n up to its parent P is an exact tie when box(n u I) = box(P)
 * (I is inside P; either way the new parent has P's box and nothing above
 * changes), so the place climbs back while that holds, as many levels as a
 * path from I down to a leaf is long: I then joins a part of the run about
 * its own height. The path takes a child by a hash of the node index (no
 * random draws, so runs without ties keep their random stream) and is only
 * followed when the first climb step is possible. */
static inline int tie_up(const bvh_node *nodes, uint32_t P, uint32_t n, uint32_t I)
{
    return P != BVH_NONE &&
           opt_union_is(&nodes[P], nodes[n].lo, nodes[n].hi, nodes[I].lo, nodes[I].hi);
}

static uint32_t climb_ties(const bvh_node *nodes, uint32_t n, uint32_t I)
{
    uint32_t P = nodes[n].parent;
    if (bvh_is_leaf(&nodes[I]) || !tie_up(nodes, P, n, I))
        return n;
    uint32_t h = 0;
    for (uint32_t m = I; !bvh_is_leaf(&nodes[m]); h++) {
        uint64_t z = (uint64_t)m * 0x9E3779B97F4A7C15ull;
        m = (z >> 32) & 1 ? nodes[m].right : nodes[m].left;
    }
    while (h-- && tie_up(nodes, P, n, I)) {
        n = P;
        P = nodes[n].parent;
    }
    return n;
}

/* Makes free node I and tree node N (found by the search) children of Q. */
static void insert_at(opt_ctx *c, uint32_t I, uint32_t Q)
{
    bvh_node *nodes = c->t->nodes;
    uint32_t N = climb_ties(nodes, opt_search(c, nodes[I].lo, nodes[I].hi), I);
    uint32_t pn = nodes[N].parent;
    opt_touch(c, Q);
    bvh_node *q = &nodes[Q];
    for (int k = 0; k < 3; k++) {
        q->lo[k] = nodes[N].lo[k] < nodes[I].lo[k] ? nodes[N].lo[k] : nodes[I].lo[k];
        q->hi[k] = nodes[N].hi[k] > nodes[I].hi[k] ? nodes[N].hi[k] : nodes[I].hi[k];
    }
    q->left = N;
    q->right = I;
    q->count = 0;
    q->parent = pn;
    opt_touch(c, N);
    nodes[N].parent = Q;
    opt_touch(c, I);
    nodes[I].parent = Q;
    opt_inner_add(c, opt_area(q));
    if (pn == BVH_NONE) {
        opt_set_root(c, Q);
    } else {
        opt_touch(c, pn);
        if (nodes[pn].left == N)
            nodes[pn].left = Q;
        else
            nodes[pn].right = Q;
        opt_refit_up(c, pn);
    }
}

/* Removes X and its parent and reinserts X's children; returns the parent's slot. */
static uint32_t move_node(opt_ctx *c, uint32_t x)
{
    bvh_node *nodes = c->t->nodes;
    uint32_t P = nodes[x].parent, G = nodes[P].parent;
    uint32_t S = nodes[P].left == x ? nodes[P].right : nodes[P].left;
    uint32_t L = nodes[x].left, R = nodes[x].right;

    opt_touch(c, G);
    if (nodes[G].left == P)
        nodes[G].left = S;
    else
        nodes[G].right = S;
    opt_touch(c, S);
    nodes[S].parent = G;
    opt_inner_add(c, -(opt_area(&nodes[x]) + opt_area(&nodes[P])));
    opt_refit_up(c, G);

    if (opt_area(&nodes[L]) < opt_area(&nodes[R])) {
        uint32_t tmp = L;
        L = R;
        R = tmp;
    }
    insert_at(c, L, x);
    insert_at(c, R, P);
    return P;
}

static int valid_candidate(const bvh_t *t, uint32_t i)
{
    const bvh_node *n = &t->nodes[i];
    return !bvh_is_leaf(n) && n->parent != BVH_NONE && n->parent != t->root;
}

static int tabu_record(opt_ctx *c, uint32_t seg, uint32_t slot)
{
    if (c->tabu_n[seg] == c->tabu_cap[seg]) {
        size_t nc = c->tabu_cap[seg] ? c->tabu_cap[seg] * 2 : 256;
        uint32_t *ns = realloc(c->tabu_seg[seg], nc * sizeof *ns);
        if (!ns)
            return -1;
        opt_account(c, (ptrdiff_t)((nc - c->tabu_cap[seg]) * sizeof *ns));
        c->tabu_seg[seg] = ns;
        c->tabu_cap[seg] = nc;
    }
    c->tabu_seg[seg][c->tabu_n[seg]++] = slot;
    return 0;
}

static int tabu_rebuild(opt_ctx *c)
{
    uint32_t T = c->p->tabu;
    size_t total = 0;
    for (uint32_t s = 0; s <= T; s++)
        total += c->tabu_n[s];
    size_t oldcap = c->tabu.cap;
    if (opt_set_init(&c->tabu, total))
        return -1;
    opt_account(c, (ptrdiff_t)((c->tabu.cap - oldcap) * (sizeof(uint32_t) + 1)));
    int added;
    for (uint32_t s = 0; s <= T; s++)
        for (size_t j = 0; j < c->tabu_n[s]; j++)
            opt_set_put(&c->tabu, c->tabu_seg[s][j], &added);
    return 0;
}

void opt_pick_moved(opt_ctx *c, uint32_t x, uint32_t P)
{
    size_t h = opt_set_find(&c->sel, P);
    if (h != SIZE_MAX)
        c->sel.flag[h] = 1;
    if (c->tabu_on && (tabu_record(c, c->tabu_cur, x) || tabu_record(c, c->tabu_cur, P)))
        c->oom = 1;
}

uint64_t opt_insert_batch(opt_ctx *c, uint64_t iteration)
{
    bvh_t *t = c->t;
    const opt_params *p = c->p;
    uint32_t ninner = t->nnodes - t->ntris;
    size_t k = (size_t)ceil(p->batch * (double)ninner);
    if (k < 1)
        k = 1;
    double mix = p->random_mix;
    if (p->stall_batches && c->since_best >= p->stall_batches)
        mix = p->stall_mix;

    uint32_t T = p->tabu, seg = 0;
    if (T && p->selection != OPT_SEL_RANDOM) {
        /* ring of T + 1 segments: this batch's replaces the one T + 1 back */
        seg = (uint32_t)(iteration % (T + 1));
        c->tabu_n[seg] = 0;
        if (tabu_rebuild(c)) {
            c->oom = 1;
            return 0;
        }
    } else {
        T = 0;
    }

    size_t ns = opt_select_batch(c, k, mix);
    if (ns == SIZE_MAX) {
        c->oom = 1;
        return 0;
    }
    if (c->pool && c->par_fast) {
        c->tabu_on = T != 0;
        c->tabu_cur = seg;
        return opt_fast_batch(c, ns);
    }
    uint64_t moved = 0;
    size_t chunk_end = 0, chunk = (size_t)opt_plan_chunk_size(c);
    int planned = 0; /* this chunk's picks have plans */
    for (size_t j = 0; j < ns; j++) {
        if (c->pool && j == chunk_end) { /* plan the next picks on the pool */
            chunk_end = j + chunk < ns ? j + chunk : ns;
            planned = opt_plan_chunk(c, j, chunk_end);
        }
        if (opt_check_stop(c))
            break;
        uint32_t x = c->sel_list[j];
        size_t h = opt_set_find(&c->sel, x);
        if (h != SIZE_MAX && c->sel.flag[h])
            continue; /* slot reused earlier in this batch */
        if (!valid_candidate(t, x))
            continue;
        size_t mark = c->nlog;
        double before = c->inner, cbefore = p->reject_worse ? opt_inc_cost(c) : 0;
        uint32_t P;
        if (!planned || !opt_plan_take(c, j, &P))
            P = move_node(c, x);
        if (p->reject_worse && opt_inc_cost(c) > cbefore && !c->oom) {
            opt_undo_to(c, mark); /* the tree and its sums exactly as before */
            c->inner = before;
            opt_step_done(c);
            continue;
        }
        if (planned)
            opt_plan_mark(c, mark); /* for the plans of later picks */
        h = opt_set_find(&c->sel, P);
        if (h != SIZE_MAX)
            c->sel.flag[h] = 1;
        if (T && (tabu_record(c, seg, x) || tabu_record(c, seg, P)))
            c->oom = 1;
        moved++;
        opt_step_done(c);
        if (c->oom)
            break;
    }
    return moved;
}

void opt_insert_free(opt_ctx *c)
{
    opt_set_free(&c->sel);
    opt_set_free(&c->tabu);
    free(c->sel_list);
    free(c->sel_key);
    c->sel_list = NULL;
    c->sel_key = NULL;
    c->capsel = 0;
    for (int s = 0; s < 64; s++) {
        free(c->tabu_seg[s]);
        c->tabu_seg[s] = NULL;
        c->tabu_n[s] = c->tabu_cap[s] = 0;
    }
}
