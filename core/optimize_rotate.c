/* optimize_rotate.c - the tree-rotation baseline (Kensler 2008) on the same
 * cost model: at an inner node N with children L and R, a rotation swaps a
 * child with a grandchild on the other side (L <-> R.l, L <-> R.r, R <-> L.l,
 * R <-> L.r) or two grandchildren (L.l <-> R.l, L.l <-> R.r; the other two
 * pairings give the same partition). N's box never changes, so a rotation only
 * changes the area of L and/or R: its cost change is local and exact.
 *
 * One sweep visits every inner node bottom-up (post-order, walked with parent
 * links, no stack), so a node is processed after the rotations below it.
 * Hill climbing (temperature 0) applies the best rotation at each node when it
 * lowers the cost. Annealing proposes one valid rotation uniformly at random
 * and takes it when it lowers the cost, or otherwise with probability
 * exp(-d / T), d the cost increase; the driver (optimize.c) lowers T
 * geometrically between sweeps.
 *
 * The same file holds the generalization the insertion optimizer uses between
 * batches: optimal restructuring of treelets of up to 10 leaves (a rotation
 * is the 3- and 4-leaf case), applied in the same bottom-up sweep. */
#include <math.h>
#include <string.h>

#include "optimize_internal.h"

typedef struct rot {
    double dsa;        /* change of the inner-node area sum */
    uint32_t u, v;     /* parents whose children are exchanged */
    int ui, vi;        /* which child of each: 0 left, 1 right */
} rot;

static inline uint32_t child(const bvh_node *n, int side) { return side ? n->right : n->left; }

static inline double uarea(const bvh_node *a, const bvh_node *b)
{
    return aabb_union_area(a->lo, a->hi, b->lo, b->hi);
}

/* Lists the valid rotations at inner node N with their area change. */
static int rotations(const bvh_t *t, uint32_t N, rot out[6])
{
    const bvh_node *nodes = t->nodes, *n = &nodes[N];
    const bvh_node *L = &nodes[n->left], *R = &nodes[n->right];
    int k = 0;
    double aL = opt_area(L), aR = opt_area(R);
    if (!bvh_is_leaf(R)) {
        const bvh_node *rl = &nodes[R->left], *rr = &nodes[R->right];
        out[k++] = (rot){uarea(L, rr) - aR, N, n->right, 0, 0}; /* L <-> R.l */
        out[k++] = (rot){uarea(L, rl) - aR, N, n->right, 0, 1}; /* L <-> R.r */
    }
    if (!bvh_is_leaf(L)) {
        const bvh_node *ll = &nodes[L->left], *lr = &nodes[L->right];
        out[k++] = (rot){uarea(R, lr) - aL, N, n->left, 1, 0}; /* R <-> L.l */
        out[k++] = (rot){uarea(R, ll) - aL, N, n->left, 1, 1}; /* R <-> L.r */
        if (!bvh_is_leaf(R)) {
            const bvh_node *rl = &nodes[R->left], *rr = &nodes[R->right];
            /* L.l <-> R.l: L = {R.l, L.r}, R = {L.l, R.r} */
            out[k++] = (rot){uarea(rl, lr) + uarea(ll, rr) - aL - aR, n->left, n->right, 0, 0};
            /* L.l <-> R.r: L = {R.r, L.r}, R = {R.l, L.l} */
            out[k++] = (rot){uarea(rr, lr) + uarea(rl, ll) - aL - aR, n->left, n->right, 0, 1};
        }
    }
    return k;
}

static void set_child(bvh_node *n, int side, uint32_t c)
{
    if (side)
        n->right = c;
    else
        n->left = c;
}

/* Exchanges child ui of u with child vi of v and refits what changed. */
static void apply(opt_ctx *c, const rot *r)
{
    bvh_node *nodes = c->t->nodes;
    uint32_t a = child(&nodes[r->u], r->ui), b = child(&nodes[r->v], r->vi);
    opt_touch(c, r->u);
    opt_touch(c, r->v);
    opt_touch(c, a);
    opt_touch(c, b);
    set_child(&nodes[r->u], r->ui, b);
    set_child(&nodes[r->v], r->vi, a);
    nodes[a].parent = r->v;
    nodes[b].parent = r->u;
    /* v (and u when both are children of N) lie below N: refit them first */
    opt_refit_up(c, r->v);
    opt_refit_up(c, r->u);
}

static void rotate_at(opt_ctx *c, uint32_t N, double temperature, double scale, uint64_t *moved)
{
    rot rs[6];
    int k = rotations(c->t, N, rs);
    if (!k)
        return;
    if (temperature <= 0) {
        int best = 0;
        for (int i = 1; i < k; i++)
            if (rs[i].dsa < rs[best].dsa)
                best = i;
        if (rs[best].dsa < 0) {
            apply(c, &rs[best]);
            ++*moved;
        }
        return;
    }
    const rot *r = &rs[opt_rand(c) % (uint64_t)k];
    if (r->dsa == 0)
        return; /* neutral: nothing to gain from moving */
    double d = r->dsa * scale; /* in cost units */
    if (d < 0 || opt_randf(c) < exp(-d / temperature)) {
        apply(c, r);
        ++*moved;
    }
}

uint64_t opt_rotate_sweep(opt_ctx *c, double temperature)
{
    bvh_t *t = c->t;
    const bvh_node *nodes = t->nodes;
    double ar = opt_area(&nodes[t->root]);
    double scale = ar > 0 ? c->p->cost.ct / ar : 0;
    uint64_t moved = 0;
    uint32_t cur = t->root, prev = BVH_NONE, visited = 0;
    while (cur != BVH_NONE) {
        const bvh_node *n = &nodes[cur];
        if (prev == n->parent && !bvh_is_leaf(n)) {
            prev = cur;
            cur = n->left;
            continue;
        }
        if (!bvh_is_leaf(n) && prev == n->left) {
            prev = cur;
            cur = n->right;
            continue;
        }
        if (!bvh_is_leaf(n)) {
            if ((++visited & 255) == 0 && opt_check_stop(c))
                break;
            rotate_at(c, cur, temperature, scale, &moved);
            opt_step_done(c);
            if (c->oom)
                break;
        }
        prev = cur;
        cur = nodes[cur].parent;
    }
    if (cur == BVH_NONE && c->dirty) /* completed: every treelet is optimal now */
        memset(c->dirty, 0, ((size_t)t->nnodes + 7) / 8);
    return moved;
}

/* ---- treelet restructuring ---- */

#define TL_MAX 10

/* Re-chooses the splits part[] of a solved treelet program (cost[] over the
 * subsets of `full`, singletons 0) so that of splits of exactly equal cost the
 * one giving the lower tree wins. The program tries first the split of one
 * leaf against the rest, so keeping its first minimum turns every run of
 * identical boxes into a chain. The minimum of each subset is the same value
 * whichever split attains it, so cost[] stands. It runs outside the
 * program's hot loop, only for treelets that are applied and can have ties. */
static void treelet_retie(int full, const double *cost, uint16_t *part)
{
    unsigned char ht[1 << TL_MAX]; /* height of the chosen tree over a subset */
    for (int m = 1; m <= full; m++) {
        int low = m & -m;
        if (m == low) {
            ht[m] = 0;
            continue;
        }
        int rest = m ^ low;
        double best = INFINITY;
        int bp = part[m], bh = 255;
        for (int sub = (rest - 1) & rest;; sub = (sub - 1) & rest) {
            int a = sub | low;
            double v = cost[a] + cost[m ^ a];
            int h = ht[a] > ht[m ^ a] ? ht[a] : ht[m ^ a];
            if (v < best || (v == best && h < bh)) {
                best = v;
                bp = a;
                bh = h;
            }
            if (!sub)
                break;
        }
        part[m] = (uint16_t)bp;
        ht[m] = (unsigned char)(bh + 1);
    }
}

/* Treelet under r: starting from r's two children, the treelet leaf of largest
 * area is replaced by its children until there are n (Karras & Aila 2013).
 * A dynamic program over the 2^n leaf subsets finds the binary tree over these
 * leaves with the least sum of inner areas (each subset's box area plus the
 * best split of it; of equal sums the lowest tree, see treelet_retie); when
 * that beats the present shape by more than rounding, the treelet's inner
 * slots are rewired to it. Returns 1 when applied. */
int opt_treelet_at(opt_ctx *c, uint32_t r, int n)
{
    bvh_node *nodes = c->t->nodes;
    if (bvh_is_leaf(&nodes[r]))
        return 0;
    if (n > TL_MAX)
        n = TL_MAX;
    uint32_t tl[TL_MAX], in[TL_MAX];
    int k = 2, ni = 1;
    tl[0] = nodes[r].left;
    tl[1] = nodes[r].right;
    in[0] = r;
    while (k < n) {
        int bi = -1;
        double ba = -1;
        for (int i = 0; i < k; i++) {
            if (bvh_is_leaf(&nodes[tl[i]]))
                continue;
            double a = opt_area(&nodes[tl[i]]);
            if (a > ba) {
                ba = a;
                bi = i;
            }
        }
        if (bi < 0)
            break;
        uint32_t e = tl[bi];
        in[ni++] = e;
        tl[bi] = nodes[e].left;
        tl[k++] = nodes[e].right;
    }
    if (k < 3)
        return 0;
    if (c->dirty) {
        /* unchanged since the last full sweep: it was optimal then */
        int any = 0;
        for (int i = 0; i < ni && !any; i++)
            any = opt_dirty_get(c, in[i]);
        for (int i = 0; i < k && !any; i++)
            any = opt_dirty_get(c, tl[i]);
        if (!any)
            return 0;
    }
    int full = (1 << k) - 1;
    float blo[1 << TL_MAX][3], bhi[1 << TL_MAX][3];
    double area[1 << TL_MAX], cost[1 << TL_MAX];
    uint16_t part[1 << TL_MAX];
    for (int m = 1; m <= full; m++) {
        int low = m & -m;
        int bit = 0;
        while ((1 << bit) != low)
            bit++;
        const bvh_node *e = &nodes[tl[bit]];
        if (m == low) {
            for (int d = 0; d < 3; d++) {
                blo[m][d] = e->lo[d];
                bhi[m][d] = e->hi[d];
            }
            area[m] = 0;
            cost[m] = 0;
            continue;
        }
        int rest = m ^ low;
        for (int d = 0; d < 3; d++) {
            blo[m][d] = blo[rest][d] < e->lo[d] ? blo[rest][d] : e->lo[d];
            bhi[m][d] = bhi[rest][d] > e->hi[d] ? bhi[rest][d] : e->hi[d];
        }
        area[m] = aabb_area(blo[m], bhi[m]);
        /* partitions m = a | (m ^ a), a = low | (a proper subset of rest) */
        double best = INFINITY;
        int bp = low;
        for (int sub = (rest - 1) & rest;; sub = (sub - 1) & rest) {
            int a = sub | low;
            double v = cost[a] + cost[m ^ a];
            if (v < best) {
                best = v;
                bp = a;
            }
            if (!sub)
                break;
        }
        cost[m] = area[m] + best;
        part[m] = (uint16_t)bp;
    }
    double old = 0;
    for (int i = 0; i < ni; i++)
        old += opt_area(&nodes[in[i]]);
    if (!(cost[full] < old - 1e-12 * old))
        return 0;
    /* exact ties need coinciding areas; in practice they come from a leaf box
     * inside another (identical boxes above all), so only then re-tie */
    for (int i = 0, done = 0; i < k && !done; i++)
        for (int j = i + 1; j < k && !done; j++) {
            const bvh_node *a = &nodes[tl[i]], *b = &nodes[tl[j]];
            if (aabb_contains(a->lo, a->hi, b->lo, b->hi) ||
                aabb_contains(b->lo, b->hi, a->lo, a->hi)) {
                treelet_retie(full, cost, part);
                done = 1;
            }
        }
    /* rebuild: masks with two or more leaves get the internal slots in order */
    int stack[TL_MAX * 2], sp = 0;
    uint32_t slot_of[TL_MAX * 2];
    int next = 1;
    stack[sp] = full;
    slot_of[sp] = r;
    sp++;
    for (int i = 1; i < ni; i++)
        opt_inner_add(c, -opt_area(&nodes[in[i]]));
    while (sp) {
        sp--;
        int m = stack[sp];
        uint32_t s = slot_of[sp];
        int sub[2] = {part[m], m ^ part[m]};
        uint32_t ch[2];
        for (int j = 0; j < 2; j++) {
            int q = sub[j];
            if ((q & (q - 1)) == 0) {
                int bit = 0;
                while ((1 << bit) != q)
                    bit++;
                ch[j] = tl[bit];
            } else {
                ch[j] = in[next++];
                opt_touch(c, ch[j]);
                bvh_node *nn = &nodes[ch[j]];
                for (int d = 0; d < 3; d++) {
                    nn->lo[d] = blo[q][d];
                    nn->hi[d] = bhi[q][d];
                }
                nn->count = 0;
                nn->parent = s;
                opt_inner_add(c, area[q]);
                stack[sp] = q;
                slot_of[sp] = ch[j];
                sp++;
            }
            if ((q & (q - 1)) == 0) {
                opt_touch(c, ch[j]);
                nodes[ch[j]].parent = s;
            }
        }
        opt_touch(c, s);
        nodes[s].left = ch[0];
        nodes[s].right = ch[1];
        nodes[ch[0]].parent = s;
        nodes[ch[1]].parent = s;
    }
    opt_refit_up(c, r);
    return 1;
}

uint64_t opt_treelet_sweep(opt_ctx *c, int n)
{
    bvh_t *t = c->t;
    const bvh_node *nodes = t->nodes;
    uint64_t moved = 0;
    uint32_t cur = t->root, prev = BVH_NONE, visited = 0;
    while (cur != BVH_NONE) {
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
            if ((++visited & 255) == 0 && opt_check_stop(c))
                break;
            moved += (uint64_t)opt_treelet_at(c, cur, n);
            opt_step_done(c);
            if (c->oom)
                break;
        }
        prev = cur;
        cur = nodes[cur].parent;
    }
    if (cur == BVH_NONE && c->dirty) /* completed: every treelet is optimal now */
        memset(c->dirty, 0, ((size_t)t->nnodes + 7) / 8);
    return moved;
}
