/* optimize_search.c - the insertion optimizer's search for the best place of a
 * free subtree I: branch and bound from the root over a growable binary
 * min-heap keyed on the induced cost (the area the ancestors of a node would
 * gain if I were inserted below them).
 *
 * For node N with induced cost c_N the cost of making N and I siblings is
 * c_N + SA(N u I); its children inherit c_N + SA(N u I) - SA(N). Because
 * SA(X u I) >= SA(I) for any X, no node whose induced cost satisfies
 * c + SA(I) >= best can do better, and the queue pops in increasing c, so the
 * search ends at the first such pop. The queue has no fixed capacity (many
 * identical boxes make it wide); if it cannot grow, the search keeps the best
 * place found so far, which is still a valid place. */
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

static inline void heap_push(opt_heap_item *h, size_t *n, double cost, uint32_t node)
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

uint32_t opt_search(opt_ctx *c, const float lo[3], const float hi[3])
{
    const bvh_node *nodes = c->t->nodes;
    uint32_t root = c->t->root;
    double sai = aabb_area(lo, hi);
    if (heap_reserve(c, 16))
        return root;
    size_t n = 0;
    heap_push(c->heap, &n, 0.0, root);
    double best = INFINITY;
    uint32_t bestn = root;
    uint64_t limit = c->p->search_limit, pops = 0;
    while (n) {
        opt_heap_item it = heap_pop(c->heap, &n);
        if (it.cost + sai >= best)
            break;
        pops++;
        const bvh_node *nd = &nodes[it.node];
        double direct = aabb_union_area(nd->lo, nd->hi, lo, hi);
        double tot = it.cost + direct;
        if (tot < best) {
            best = tot;
            bestn = it.node;
        }
        if (!bvh_is_leaf(nd)) {
            double ind = tot - opt_area(nd);
            if (ind + sai < best) {
                if (n + 2 > c->capheap && heap_reserve(c, n + 2))
                    break;
                heap_push(c->heap, &n, ind, nd->left);
                heap_push(c->heap, &n, ind, nd->right);
            }
        }
        if (limit && pops >= limit)
            break;
    }
    c->search_pops += pops;
    return bestn;
}

void opt_search_free(opt_ctx *c)
{
    free(c->heap);
    c->heap = NULL;
    c->capheap = 0;
}
