/* optimize_search.c - the insertion optimizer's search for the best place of a
 * free subtree I: branch and bound from the root over a growable binary
 * min-heap of lower bounds.
 *
 * For node N with induced cost c_N (the area N's ancestors gain if I goes
 * below them) the cost of making N and I siblings is t_N = c_N + SA(N u I);
 * N's children inherit c_N + SA(N u I) - SA(N). A node is costed when its
 * parent is expanded (so leaves are costed but never queued), and it is queued
 * with the lower bound of everything below it: a descendant D costs at least
 * t_N - SA(N) + SA(I), because the areas gained on the way down are >= 0 and
 * SA(D u I) >= SA(I). When SA(N) <= SA(I) that bound is >= t_N, so nothing
 * below N beats N itself and N is not queued at all (a large I never
 * descends). The queue pops in increasing bound, and the search ends at the
 * first pop whose bound is >= the best cost found: the result is the exact
 * minimum (tests/test_optimize.c compares it with brute force). This gives the
 * same answer as the paper's queue keyed on the induced cost (bound c + SA(I))
 * up to ties, with fewer queue entries, and children are prefetched when
 * their parent is queued: on large trees the search is bound by cache misses
 * on nodes (measured: core/README.md).
 *
 * The queue has no fixed capacity (many identical boxes make it wide); if it
 * cannot grow, the search keeps the best place found so far, which is still a
 * valid place.
 *
 * Ties. Among places of equal cost the queue keeps the first one found, which
 * for a run of identical boxes is the top of the run (a node whose area equals
 * SA(I) is costed but never queued). Putting I there stacks every reinsertion
 * on top of the same run (core/README.md: hard_duplicate_10k). So when the place found is an inner node N and
 * the box of (child u I) equals N's box for BOTH children, the search walks
 * down, taking a child by a coin flip from the run's random state, while that
 * holds, and returns the node where it stops. Such a step is an exact tie: I
 * lies inside N, so next to N or next to the child, the new parent has N's box
 * and no ancestor's box changes; the tree gains one inner node of the same
 * area either way (same boxes, not merely equal computed costs). A fair coin
 * ends at a leaf at depth d below N with probability 2^-d, so shallow leaves
 * are the likely targets and a run filled one leaf at a time stays within a
 * few levels of log2 of its size (tests/test_optimize_ties.c; for a subtree I
 * the insertion move climbs back up, see optimize_insert.c). The walk costs
 * one box comparison per level and no queue pops, and happens only when such
 * ties exist; it draws one random word per 64 levels, so runs stay
 * reproducible for a seed. */
#include <math.h>
#include <stdlib.h>

#include "optimize_internal.h"

static int heap_reserve(opt_ctx *c, size_t need)
{
    if (need <= c->capheap)
        return 0;
    size_t nc = c->capheap ? c->capheap * 2 : 1024;
    while (nc < need)
        nc *= 2;
    opt_heap_item *h = realloc(c->heap, nc * sizeof *h);
    if (!h) {
        c->oom = 1;
        return -1;
    }
    opt_account(c, (ptrdiff_t)((nc - c->capheap) * sizeof *h));
    c->heap = h;
    c->capheap = nc;
    return 0;
}

/* The children of a queued node are read when it is popped; on large trees
 * those reads are cache misses that dominate the search. */
static inline void prefetch(const void *p)
{
#if defined(__GNUC__)
    __builtin_prefetch(p);
#else
    (void)p;
#endif
}

/* Lower bound of the cost of placing I at inner node N or below it, given
 * tot = induced(N) + SA(N u I): a descendant D costs at least
 * tot - SA(N) + SA(I) (N's box grows by tot - induced - SA(N), D's own union
 * is at least SA(I)), N itself costs tot. */
static inline double bound(double tot, double san, double sai)
{
    return san > sai ? tot - san + sai : tot;
}

static inline void heap_push(opt_heap_item *h, size_t *n, double cost, double ind, uint32_t node)
{
    size_t i = (*n)++;
    while (i > 0) {
        size_t up = (i - 1) / 2;
        if (h[up].cost <= cost)
            break;
        h[i] = h[up];
        i = up;
    }
    h[i].cost = cost;
    h[i].ind = ind;
    h[i].node = node;
}

static inline opt_heap_item heap_pop(opt_heap_item *h, size_t *n)
{
    opt_heap_item top = h[0];
    opt_heap_item last = h[--(*n)];
    size_t i = 0, m = *n;
    for (;;) {
        size_t l = 2 * i + 1;
        if (l >= m)
            break;
        size_t s = l;
        if (l + 1 < m && h[l + 1].cost < h[l].cost)
            s = l + 1;
        if (h[s].cost >= last.cost)
            break;
        h[i] = h[s];
        i = s;
    }
    if (m)
        h[i] = last;
    return top;
}

/* The tie walk described at the top: from n down while both children of the
 * current node are exact ties, one coin flip per level. */
static uint32_t tie_walk(opt_ctx *c, uint32_t n, const float lo[3], const float hi[3])
{
    const bvh_node *nodes = c->t->nodes;
    uint64_t bits = 0;
    int left = 0;
    while (!bvh_is_leaf(&nodes[n])) {
        const bvh_node *nd = &nodes[n];
        if (!opt_union_is(nd, nodes[nd->left].lo, nodes[nd->left].hi, lo, hi) ||
            !opt_union_is(nd, nodes[nd->right].lo, nodes[nd->right].hi, lo, hi))
            break;
        if (!left) {
            bits = opt_rand(c);
            left = 64;
        }
        n = bits & 1 ? nd->right : nd->left;
        bits >>= 1;
        left--;
    }
    return n;
}

uint32_t opt_search(opt_ctx *c, const float lo[3], const float hi[3])
{
    const bvh_node *nodes = c->t->nodes;
    uint32_t root = c->t->root;
    double sai = aabb_area(lo, hi);
    if (heap_reserve(c, 16))
        return root;
    /* tot = induced + SA(N u I), the cost of placing I next to N; it is
     * evaluated when N is reached, so leaves are never queued */
    double best = aabb_union_area(nodes[root].lo, nodes[root].hi, lo, hi);
    uint32_t bestn = root;
    if (bvh_is_leaf(&nodes[root]))
        return root;
    size_t n = 0;
    double sar = opt_area(&nodes[root]);
    heap_push(c->heap, &n, bound(best, sar, sai), best - sar, root);
    uint64_t limit = c->p->search_limit, pops = 0;
    while (n) {
        opt_heap_item it = heap_pop(c->heap, &n);
        if (it.cost >= best)
            break;
        pops++;
        const bvh_node *nd = &nodes[it.node];
        double ind = it.ind;
        uint32_t ch[2] = {nd->left, nd->right};
        for (int j = 0; j < 2; j++) {
            const bvh_node *e = &nodes[ch[j]];
            double tot = ind + aabb_union_area(e->lo, e->hi, lo, hi);
            if (tot < best) {
                best = tot;
                bestn = ch[j];
            }
            if (bvh_is_leaf(e))
                continue;
            double sae = opt_area(e);
            double lb = bound(tot, sae, sai);
            if (lb < best) {
                if (n + 1 > c->capheap && heap_reserve(c, n + 1))
                    goto out;
                heap_push(c->heap, &n, lb, tot - sae, ch[j]);
                prefetch(&nodes[e->left]);
                prefetch(&nodes[e->right]);
            }
        }
        if (limit && pops >= limit)
            break;
    }
out:
    c->search_pops += pops;
    return tie_walk(c, bestn, lo, hi);
}

/* ---- the same through a worker's view (optimize_plan.c) ---- */

/* tie_walk through the view, with the view's random state. */
static uint32_t plan_tie_walk(opt_ctx *c, uint32_t n, const float lo[3], const float hi[3])
{
    opt_view *v = c->view;
    const bvh_node *nodes = c->t->nodes;
    uint64_t bits = 0;
    int left = 0;
    for (;;) {
        const bvh_node *nd = opt_vshape(v, nodes, n);
        if (bvh_is_leaf(nd))
            break;
        const bvh_node *l = opt_vshape(v, nodes, nd->left), *r = opt_vshape(v, nodes, nd->right);
        if (!opt_union_is(nd, l->lo, l->hi, lo, hi) || !opt_union_is(nd, r->lo, r->hi, lo, hi))
            break;
        if (!left) {
            bits = opt_rand_state(&v->rng);
            v->draws++;
            left = 64;
        }
        n = bits & 1 ? nd->right : nd->left;
        bits >>= 1;
        left--;
    }
    return n;
}

uint32_t opt_plan_search(opt_ctx *c, const float lo[3], const float hi[3])
{
    opt_view *v = c->view;
    const bvh_node *nodes = c->t->nodes;
    uint32_t root = v->root;
    double sai = aabb_area(lo, hi);
    if (heap_reserve(c, 16)) {
        v->abort = 1;
        return root;
    }
    const bvh_node *rn = opt_vshape(v, nodes, root);
    double best = aabb_union_area(rn->lo, rn->hi, lo, hi);
    uint32_t bestn = root;
    if (bvh_is_leaf(rn))
        return root;
    size_t n = 0;
    double sar = opt_area(rn);
    heap_push(c->heap, &n, bound(best, sar, sai), best - sar, root);
    uint64_t limit = c->p->search_limit, pops = 0;
    while (n) {
        opt_heap_item it = heap_pop(c->heap, &n);
        if (it.cost >= best)
            break;
        pops++;
        /* a queued node was read (and recorded) when its parent was expanded */
        const bvh_node *nd = opt_view_find(v, it.node);
        if (!nd)
            nd = &nodes[it.node];
        uint32_t ch[2] = {nd->left, nd->right};
        for (int j = 0; j < 2; j++) {
            const bvh_node *e = opt_vshape(v, nodes, ch[j]);
            double tot = it.ind + aabb_union_area(e->lo, e->hi, lo, hi);
            if (tot < best) {
                best = tot;
                bestn = ch[j];
            }
            if (bvh_is_leaf(e))
                continue;
            double sae = opt_area(e);
            double lb = bound(tot, sae, sai);
            if (lb < best) {
                if (n + 1 > c->capheap && heap_reserve(c, n + 1)) {
                    v->abort = 1;
                    return bestn;
                }
                heap_push(c->heap, &n, lb, tot - sae, ch[j]);
                prefetch(&nodes[e->left]);
                prefetch(&nodes[e->right]);
            }
        }
        if (limit && pops >= limit)
            break;
    }
    c->search_pops += pops;
    return plan_tie_walk(c, bestn, lo, hi);
}

void opt_search_free(opt_ctx *c)
{
    free(c->heap);
    c->heap = NULL;
    c->capheap = 0;
}
