/* optimize_select.c - choosing a batch of inner nodes for the insertion
 * optimizer: the inefficiency measures, an O(n) streaming top-k (quickselect
 * over a buffer of 2k entries, so O(k) memory), uniform random picks, and the
 * small hash set used to keep picks distinct and to skip tabu slots.
 *
 * Zero-area guard: before they divide, child areas are clamped from below at
 * area_floor (default 0.01) times the mean leaf box area of the scene, and
 * never below 1e-12 SA(root). A degenerate triangle's box has zero area and
 * would give M_min = M_sum = inf; a fixed tiny constant instead of zero still
 * gives ratios of 1e15 and more. Measured on the binned-SAH tree of oa_thor
 * (285 zero-area triangles, 0.7 %): of the 420 comb picks of a batch, 53 sat
 * over a zero-area child with a floor of 1e-12 SA(root), 29 with 1e-9, 15
 * with 1e-7 and 3 with 1e-5. The mean leaf area is about 2e-4 SA(root) there,
 * so the default floor is about 2e-6 SA(root) and leaves 4 such picks (about
 * their share of the nodes); being tied to the triangles' own scale it does
 * not clamp most leaves of a million-triangle scene, as a fixed fraction of
 * SA(root) large enough for oa_thor would.
 * smaller child. The root and its children are never candidates. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "optimize_internal.h"

/* ---- hash set ---- */

int opt_set_init(opt_set *s, size_t want)
{
    size_t cap = 16;
    while (cap < 2 * want + 2)
        cap *= 2;
    if (cap > s->cap) {
        uint32_t *k = realloc(s->keys, cap * sizeof *k);
        if (!k)
            return -1;
        s->keys = k;
        unsigned char *f = realloc(s->flag, cap);
        if (!f)
            return -1;
        s->flag = f;
        s->cap = cap;
    }
    opt_set_clear(s);
    return 0;
}

void opt_set_free(opt_set *s)
{
    free(s->keys);
    free(s->flag);
    memset(s, 0, sizeof *s);
}

void opt_set_clear(opt_set *s)
{
    if (s->keys)
        memset(s->keys, 0xFF, s->cap * sizeof *s->keys); /* BVH_NONE everywhere */
    s->n = 0;
}

static inline size_t set_hash(uint32_t key, size_t cap)
{
    return (size_t)(((uint64_t)key * 0x9E3779B97F4A7C15ull) >> 32) & (cap - 1);
}

size_t opt_set_put(opt_set *s, uint32_t key, int *added)
{
    *added = 0;
    if (!s->cap || 2 * (s->n + 1) > s->cap)
        return SIZE_MAX;
    size_t h = set_hash(key, s->cap);
    while (s->keys[h] != BVH_NONE) {
        if (s->keys[h] == key)
            return h;
        h = (h + 1) & (s->cap - 1);
    }
    s->keys[h] = key;
    s->flag[h] = 0;
    s->n++;
    *added = 1;
    return h;
}

size_t opt_set_find(const opt_set *s, uint32_t key)
{
    if (!s->cap)
        return SIZE_MAX;
    size_t h = set_hash(key, s->cap);
    while (s->keys[h] != BVH_NONE) {
        if (s->keys[h] == key)
            return h;
        h = (h + 1) & (s->cap - 1);
    }
    return SIZE_MAX;
}

/* ---- candidates and measures ---- */

static inline int is_candidate(const bvh_t *t, uint32_t i)
{
    const bvh_node *n = &t->nodes[i];
    return !bvh_is_leaf(n) && n->parent != BVH_NONE && n->parent != t->root;
}

uint32_t opt_candidates(const bvh_t *t)
{
    const bvh_node *r = &t->nodes[t->root];
    if (bvh_is_leaf(r))
        return 0;
    uint32_t inner = t->nnodes - t->ntris; /* one triangle per leaf */
    uint32_t n = inner - 1;
    n -= !bvh_is_leaf(&t->nodes[r->left]);
    n -= !bvh_is_leaf(&t->nodes[r->right]);
    return n;
}

static inline double measure(const bvh_t *t, uint32_t i, opt_selection sel, double floor_area)
{
    const bvh_node *n = &t->nodes[i];
    double a = opt_area(n);
    if (sel == OPT_SEL_AREA)
        return a;
    double al = opt_area(&t->nodes[n->left]), ar = opt_area(&t->nodes[n->right]);
    al = al > floor_area ? al : floor_area;
    ar = ar > floor_area ? ar : floor_area;
    double msum = a / (0.5 * (al + ar));
    double mmin = a / (al < ar ? al : ar);
    switch (sel) {
    case OPT_SEL_SUM:
        return msum;
    case OPT_SEL_MIN:
        return mmin;
    default:
        return msum * mmin * a;
    }
}

/* ---- deterministic top-k ---- */

typedef struct keyed {
    double key;
    uint32_t node;
} keyed;

/* Total order: larger key first, then smaller index. */
static inline int better(const keyed *a, const keyed *b)
{
    return a->key > b->key || (a->key == b->key && a->node < b->node);
}

static int cmp_keyed(const void *pa, const void *pb)
{
    const keyed *a = pa, *b = pb;
    return better(a, b) ? -1 : better(b, a) ? 1 : 0;
}

static inline void kswap(keyed *a, keyed *b)
{
    keyed t = *a;
    *a = *b;
    *b = t;
}

/* Reorders v[0..n) so that v[0..k) are the k best (in no order); k < n.
 * Quickselect with a median-of-three pivot; falls back to sorting a range
 * when it recurses too deep (never quadratic). */
static void select_top(keyed *v, size_t n, size_t k)
{
    size_t lo = 0, hi = n; /* the k-th boundary lies in [lo, hi) */
    int budget = 64;
    while (hi - lo > 16) {
        if (--budget < 0) {
            qsort(v + lo, hi - lo, sizeof *v, cmp_keyed);
            return;
        }
        size_t mid = lo + (hi - lo) / 2;
        if (better(&v[mid], &v[lo]))
            kswap(&v[mid], &v[lo]);
        if (better(&v[hi - 1], &v[lo]))
            kswap(&v[hi - 1], &v[lo]);
        if (better(&v[hi - 1], &v[mid]))
            kswap(&v[hi - 1], &v[mid]);
        /* v[lo] >= v[mid] >= v[hi-1]; partition around v[mid] */
        keyed piv = v[mid];
        kswap(&v[mid], &v[hi - 1]);
        size_t s = lo;
        for (size_t i = lo; i < hi - 1; i++)
            if (better(&v[i], &piv))
                kswap(&v[i], &v[s++]);
        kswap(&v[s], &v[hi - 1]);
        /* v[lo..s) better than pivot, v[s] pivot, v(s..hi) worse */
        if (s == k || s + 1 == k)
            return;
        if (k < s)
            hi = s;
        else
            lo = s + 1;
    }
    qsort(v + lo, hi - lo, sizeof *v, cmp_keyed);
}

static int ensure_sel(opt_ctx *c, size_t k)
{
    if (k <= c->capsel)
        return 0;
    size_t nc = k + k / 2 + 16;
    uint32_t *l = realloc(c->sel_list, nc * sizeof *l);
    if (!l)
        return -1;
    c->sel_list = l;
    double *kk = realloc(c->sel_key, nc * sizeof *kk);
    if (!kk)
        return -1;
    c->sel_key = kk;
    opt_account(c, (ptrdiff_t)((nc - c->capsel) * (sizeof *l + sizeof *kk)));
    c->capsel = nc;
    return 0;
}

/* ---- the measure scan (ranges of node slots, one per thread) ---- */

typedef struct scan_job {
    const opt_ctx *c;
    opt_selection sel;
    double floor_area;
    const opt_set *tabu;   /* slots left out (NULL: none) */
    const opt_set *picked; /* random picks of this batch (NULL: none) */
    size_t km;
    uint32_t nth;
    keyed *buf;            /* 2 km entries a thread */
    size_t nb[OPT_MAX_THREADS];
    uint32_t nblocks;      /* slot ranges, handed out in turn */
    atomic_uint next;
} scan_job;

/* Streams the candidates of slots [lo, hi) through buf (2 km entries, nb of
 * them in use: the best km of the slots streamed before, when nb = km);
 * returns how many it holds, the best km of all those slots among them. */
static size_t scan_range(const scan_job *j, uint32_t lo, uint32_t hi, keyed *buf, size_t nb)
{
    const bvh_t *t = j->c->t;
    size_t km = j->km, capb = 2 * km;
    int have_thr = 0;
    keyed thr = {0, 0};
    for (uint32_t i = lo; i < hi; i++) {
        if (!is_candidate(t, i))
            continue;
        keyed e = {measure(t, i, j->sel, j->floor_area), i};
        if (have_thr && !better(&e, &thr))
            continue;
        if (j->tabu && opt_set_find(j->tabu, i) != SIZE_MAX)
            continue;
        if (j->picked && opt_set_find(j->picked, i) != SIZE_MAX)
            continue;
        buf[nb++] = e;
        if (nb == capb) {
            select_top(buf, nb, km);
            nb = km;
            /* worst of the kept */
            thr = buf[0];
            for (size_t k = 1; k < km; k++)
                if (better(&thr, &buf[k]))
                    thr = buf[k];
            have_thr = 1;
        }
    }
    if (nb > km) {
        select_top(buf, nb, km);
        nb = km;
    }
    return nb;
}

static void scan_worker(void *arg, uint32_t tid)
{
    scan_job *j = arg;
    uint64_t n = j->c->t->nnodes;
    size_t nb = 0;
    for (;;) {
        uint32_t b = atomic_fetch_add(&j->next, 1);
        if (b >= j->nblocks)
            break;
        uint32_t lo = (uint32_t)(n * b / j->nblocks), hi = (uint32_t)(n * (b + 1) / j->nblocks);
        nb = scan_range(j, lo, hi, j->buf + 2 * j->km * tid, nb);
    }
    j->nb[tid] = nb;
}

size_t opt_select_batch(opt_ctx *c, size_t k, double random_frac)
{
    const bvh_t *t = c->t;
    uint32_t ncand = opt_candidates(t);
    if (k > ncand)
        k = ncand;
    if (k == 0)
        return 0;
    opt_selection sel = c->p->selection;
    size_t kr = sel == OPT_SEL_RANDOM ? k : (size_t)llround(random_frac * (double)k);
    if (kr > k)
        kr = k;
    size_t km = k - kr;
    size_t oldcap = c->sel.cap;
    if (ensure_sel(c, k) || opt_set_init(&c->sel, k))
        return SIZE_MAX;
    opt_account(c, (ptrdiff_t)((c->sel.cap - oldcap) * (sizeof(uint32_t) + 1)));

    /* random picks, stored at the tail of sel_list */
    size_t nr = 0;
    if (kr > 0) {
        uint32_t *out = c->sel_list + km;
        int added;
        if (kr * 4 <= ncand) {
            /* rejection sampling over node slots (about half are candidates) */
            while (nr < kr) {
                uint32_t i = (uint32_t)(opt_rand(c) % t->nnodes);
                if (!is_candidate(t, i))
                    continue;
                opt_set_put(&c->sel, i, &added);
                if (added)
                    out[nr++] = i;
            }
        } else {
            /* selection sampling (Knuth's algorithm S): exactly kr, in slot order */
            size_t left = ncand;
            for (uint32_t i = 0; i < t->nnodes && nr < kr; i++) {
                if (!is_candidate(t, i))
                    continue;
                if ((double)left * opt_randf(c) < (double)(kr - nr)) {
                    opt_set_put(&c->sel, i, &added);
                    out[nr++] = i;
                }
                left--;
            }
        }
        c->random_picks += nr;
    }

    /* measure picks: streaming top-km over a buffer of 2 km (per thread) */
    size_t nm = 0;
    if (km > 0) {
        scan_job job;
        const bvh_node *root = &t->nodes[t->root];
        double aroot = opt_area(root);
        double floor_area = c->p->area_floor * (t->ntris ? c->leaf / t->ntris : 0);
        if (!(floor_area > 1e-12 * aroot))
            floor_area = 1e-12 * aroot;
        if (!(floor_area > 0))
            floor_area = 1e-300;
        job.c = c;
        job.sel = sel;
        job.floor_area = floor_area;
        job.tabu = c->tabu.n ? &c->tabu : NULL;
        job.picked = nr ? &c->sel : NULL;
        job.km = km;
        job.nth = c->pool ? c->nthreads : 1;
        size_t capb = 2 * km * job.nth;
        keyed *buf = malloc(capb * sizeof *buf);
        if (!buf)
            return SIZE_MAX;
        opt_account(c, (ptrdiff_t)(capb * sizeof *buf));
        job.buf = buf;
        size_t nb;
        if (job.nth > 1) {
            for (uint32_t w = 0; w < job.nth; w++)
                job.nb[w] = 0; /* a thread that does not take part holds nothing */
            job.nblocks = 8 * job.nth;
            atomic_init(&job.next, 0);
            opt_pool_run(c->pool, scan_worker, &job);
            /* each thread's top km (exact for its range) hold the global top km */
            nb = 0;
            for (uint32_t w = 0; w < job.nth; w++) {
                memmove(buf + nb, buf + 2 * km * w, job.nb[w] * sizeof *buf);
                nb += job.nb[w];
            }
        } else {
            nb = scan_range(&job, 0, t->nnodes, buf, 0);
        }
        if (nb > km)
            select_top(buf, nb, km);
        nm = nb < km ? nb : km;
        qsort(buf, nm, sizeof *buf, cmp_keyed);
        /* the random picks sit at sel_list + km: move them next to the measure picks */
        if (nm < km && nr)
            memmove(c->sel_list + nm, c->sel_list + km, nr * sizeof *c->sel_list);
        int added;
        for (size_t j = 0; j < nm; j++) {
            c->sel_list[j] = buf[j].node;
            c->sel_key[j] = buf[j].key;
            opt_set_put(&c->sel, buf[j].node, &added);
        }
        free(buf);
        opt_account(c, -(ptrdiff_t)(capb * sizeof *buf));
    }
    for (size_t j = 0; j < nr; j++)
        c->sel_key[nm + j] = 0;
    return nm + nr;
}
