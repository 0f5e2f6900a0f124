/* render.c - render statistics (render.h): primary, shadow and diffuse
 * bounce rays of several views through a BVH, tiles shared by threads,
 * untimed counting passes and timed repeats of each walk. */
#include "render.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "camera.h"
#include "err.h"
#include "service_limits.h"
#include "trace.h"

#define TILE 16
#define TPIX (TILE * TILE)
#define SHADOW_OFFSET (1.0 / 16384.0) /* 2^-14, see render.h */
#define SHADOW_TMAX (1.0f - 1.0f / 8192.0f)
#define R_PI 3.14159265358979323846

void render_params_default(render_params *p)
{
    memset(p, 0, sizeof *p);
    p->width = 640;
    p->height = 480;
    p->shadows = 1;
    p->threads = 1;
    p->repeats = 3;
    p->up[1] = 1.0;
    p->fov_deg = 45.0;
    p->tracer = RENDER_TRACER_WIDE;
    p->views = RENDER_DEFAULT_VIEWS;
    p->bounces = 1;
}

const char *render_tracer_name(render_tracer t)
{
    return t == RENDER_TRACER_BINARY ? "binary" : "fast";
}

int render_tracer_parse(const char *name, render_tracer *out)
{
    if (!strcmp(name, "fast"))
        *out = RENDER_TRACER_WIDE;
    else if (!strcmp(name, "binary"))
        *out = RENDER_TRACER_BINARY;
    else
        return -1;
    return 0;
}

const char *render_kind_name(render_kind k)
{
    return k == RENDER_PRIMARY ? "primary" : k == RENDER_SHADOW ? "shadow" : "diffuse";
}

void render_default_light(const mesh_t *m, double light[3])
{
    double r2 = 0;
    for (int k = 0; k < 3; k++) {
        double e = 0.5 * (m->hi[k] - m->lo[k]);
        r2 += e * e;
    }
    double r = sqrt(r2) > 0 ? sqrt(r2) : 1.0;
    const double dir[3] = {0.5, 2.5, 1.5};
    for (int k = 0; k < 3; k++)
        light[k] = 0.5 * (m->lo[k] + m->hi[k]) + r * dir[k];
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* CPU time of the calling thread: a walk's time is what it computed, not
 * what the scheduler gave to others while it waited. */
static double thread_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The hit point of h (mesh frame, double), the unit geometric normal n (by
 * winding), the same normal facing the side dir came from, and the offset
 * distance of render.h. */
static void hit_frame(const mesh_t *m, const trace_hit *h, const float dir[3], double p[3],
                      double n[3], double nview[3], double *delta)
{
    const uint32_t *ix = m->idx + 3 * (size_t)h->tri;
    const float *v[3] = {m->pos + 3 * (size_t)ix[0], m->pos + 3 * (size_t)ix[1],
                         m->pos + 3 * (size_t)ix[2]};
    double w[3] = {1.0 - (double)h->u - (double)h->v, h->u, h->v};
    double e1[3], e2[3];
    double mag = 0;
    for (int k = 0; k < 3; k++) {
        p[k] = w[0] * v[0][k] + w[1] * v[1][k] + w[2] * v[2][k];
        e1[k] = (double)v[1][k] - v[0][k];
        e2[k] = (double)v[2][k] - v[0][k];
        for (int j = 0; j < 3; j++)
            mag = fmax(mag, fabs((double)v[j][k]));
        mag = fmax(mag, fabs(p[k]));
    }
    n[0] = e1[1] * e2[2] - e1[2] * e2[1];
    n[1] = e1[2] * e2[0] - e1[0] * e2[2];
    n[2] = e1[0] * e2[1] - e1[1] * e2[0];
    double nl = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]), nd = 0;
    for (int k = 0; k < 3; k++) {
        n[k] = nl > 0 ? n[k] / nl : 0.0;
        nd += n[k] * dir[k];
    }
    double sv = nd > 0 ? -1.0 : 1.0;
    for (int k = 0; k < 3; k++)
        nview[k] = sv * n[k];
    *delta = fmax(mag, 1e-30) * SHADOW_OFFSET;
}

void render_shadow_ray(const mesh_t *m, const trace_hit *h, const float dir[3],
                       const double light[3], trace_ray *sr, double nview[3], double ldir[3])
{
    double p[3], n[3], l[3], delta, ll = 0, nlight = 0;
    hit_frame(m, h, dir, p, n, nview, &delta);
    for (int k = 0; k < 3; k++) {
        l[k] = light[k] - p[k];
        ll += l[k] * l[k];
        nlight += n[k] * l[k];
    }
    ll = sqrt(ll);
    /* the origin moves to the light's side */
    double sl = nlight < 0 ? -1.0 : 1.0;
    for (int k = 0; k < 3; k++) {
        ldir[k] = ll > 0 ? l[k] / ll : 0.0;
        sr->o[k] = (float)(p[k] + sl * n[k] * delta);
    }
    for (int k = 0; k < 3; k++)
        sr->d[k] = (float)(light[k] - (double)sr->o[k]);
    sr->tmax = SHADOW_TMAX;
}

static uint64_t hash64(uint64_t z)
{
    z += 0x9e3779b97f4a7c15ull;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

uint64_t render_bounce_key(uint32_t v, uint64_t px, uint32_t b)
{
    return hash64(((uint64_t)v << 56) ^ (px << 3) ^ (uint64_t)b ^ 0x5eedb0b5ull);
}

void render_bounce_ray(const mesh_t *m, const trace_hit *h, const float dir[3], uint64_t key,
                       trace_ray *out)
{
    double p[3], n0[3], n[3], delta;
    hit_frame(m, h, dir, p, n0, n, &delta);
    uint64_t a = hash64(key), b = hash64(a);
    double u1 = (double)(a >> 11) * (1.0 / 9007199254740992.0);
    double u2 = (double)(b >> 11) * (1.0 / 9007199254740992.0);
    /* orthonormal basis about n (Frisvad's construction, sign-safe form) */
    double s = n[2] >= 0 ? 1.0 : -1.0, q = -1.0 / (s + n[2]), bxy = n[0] * n[1] * q;
    double t1[3] = {1.0 + s * n[0] * n[0] * q, s * bxy, -s * n[0]};
    double t2[3] = {bxy, s + n[1] * n[1] * q, -n[1]};
    double r = sqrt(u1), phi = 2.0 * R_PI * u2, x = r * cos(phi), y = r * sin(phi),
           z = sqrt(fmax(0.0, 1.0 - u1));
    for (int k = 0; k < 3; k++) {
        out->o[k] = (float)(p[k] + n[k] * delta);
        out->d[k] = (float)(x * t1[k] + y * t2[k] + z * n[k]);
    }
    out->tmax = (float)INFINITY;
}

int render_pick_views(const mesh_t *m, const trace_bvh *tb, const render_params *p,
                      render_view *out, uint32_t *nout, char *err, size_t errlen)
{
    double fov = p->fov_deg > 0 ? p->fov_deg : 45.0;
    if (p->has_camera) {
        memset(out, 0, sizeof *out);
        memcpy(out->eye, p->eye, sizeof out->eye);
        memcpy(out->target, p->target, sizeof out->target);
        memcpy(out->up, p->up, sizeof out->up);
        out->fov_deg = fov;
        render_default_light(m, out->light);
        *nout = 1;
    } else {
        uint32_t n = p->views ? p->views : RENDER_DEFAULT_VIEWS;
        int rc = render_views_pick(m, tb, n, fov, p->width, p->height, out, nout, err, errlen);
        if (rc)
            return rc;
    }
    if (p->has_light)
        for (uint32_t v = 0; v < *nout; v++)
            memcpy(out[v].light, p->light, sizeof out[v].light);
    return BVH_OK;
}

/* What a pass does: count with the binary walk (and make the image), count
 * with the fast walk, or time one of them. */
typedef enum { PASS_COUNT_BINARY, PASS_COUNT_FAST, PASS_TIME_FAST, PASS_TIME_BINARY } pass_kind;

typedef struct rview {
    camera cam;
    double light[3]; /* mesh frame */
} rview;

typedef struct rctx {
    const trace_bvh *tb;
    const mesh_t *m;
    rview *views;
    uint32_t nviews;
    int shadows;
    uint32_t bounces;
    pass_kind pass;
    uint32_t tiles_x, tiles_per_view, ntiles;
    atomic_uint next;
    image_rgb *img;  /* view 0, counting pass */
    uint32_t *heat;
} rctx;

/* Per (view, kind) accumulators of one worker. */
typedef struct racc {
    uint64_t rays, hits;
    trace_counters cnt;
    double sec;
} racc;

typedef struct rworker {
    rctx *c;
    pthread_t th;
    racc *acc; /* nviews * RENDER_KINDS */
} rworker;

/* Traces n rays closest-hit with the pass's walk; returns the hits. With
 * heat_row (binary counting pass, view 0) the nodes of each ray go there. */
/* The walk of a pass, and whether it counts (a NULL counter when timed). */
typedef int (*walk_fn)(const trace_bvh *, const trace_ray *, trace_hit *, trace_counters *);

static int pass_is_fast(pass_kind k) { return k == PASS_COUNT_FAST || k == PASS_TIME_FAST; }

static trace_counters *pass_counter(pass_kind k, racc *a)
{
    return k == PASS_COUNT_BINARY || k == PASS_COUNT_FAST ? &a->cnt : NULL;
}

static uint64_t trace_batch(const rctx *c, const trace_ray *rays, trace_hit *hits, int n,
                            racc *a, uint32_t *heat_row, uint32_t x0, uint32_t tw)
{
    const trace_bvh *tb = c->tb;
    walk_fn walk = pass_is_fast(c->pass) ? trace_closest4 : trace_closest;
    trace_counters *cnt = pass_counter(c->pass, a);
    uint64_t hit = 0;
    double t0 = thread_s();
    for (int i = 0; i < n; i++) {
        uint64_t before = cnt ? cnt->nodes : 0;
        hit += (uint64_t)walk(tb, &rays[i], &hits[i], cnt);
        if (heat_row) { /* only on the binary counting pass (see tile_run) */
            uint64_t d = cnt->nodes - before;
            heat_row[(size_t)((uint32_t)i / tw) * c->views[0].cam.width + x0 + (uint32_t)i % tw] =
                d > UINT32_MAX ? UINT32_MAX : (uint32_t)d;
        }
    }
    a->sec += thread_s() - t0;
    a->rays += (uint64_t)n;
    a->hits += hit;
    return hit;
}

static void occl_batch(const rctx *c, const trace_ray *rays, unsigned char *occl, int n, racc *a)
{
    const trace_bvh *tb = c->tb;
    walk_fn walk = pass_is_fast(c->pass) ? trace_occluded4 : trace_occluded;
    trace_counters *cnt = pass_counter(c->pass, a);
    double t0 = thread_s();
    for (int i = 0; i < n; i++)
        occl[i] = (unsigned char)walk(tb, &rays[i], NULL, cnt);
    a->sec += thread_s() - t0;
    a->rays += (uint64_t)n;
    for (int i = 0; i < n; i++)
        a->hits += occl[i];
}

/* Scratch of one tile (kept off the thread's stack: it is large). */
typedef struct tile_buf {
    trace_ray rays[TPIX], srays[TPIX], brays[TPIX];
    trace_hit hits[TPIX], bhits[TPIX];
    double nview[TPIX][3], ldir[TPIX][3];
    unsigned char occl[TPIX], socc[TPIX];
    int sidx[TPIX], bidx[TPIX], bnext[TPIX];
} tile_buf;

static void do_tile(rctx *c, rworker *w, tile_buf *b, uint32_t tile)
{
    uint32_t v = tile / c->tiles_per_view, vt = tile % c->tiles_per_view;
    const rview *rv = &c->views[v];
    racc *acc = w->acc + (size_t)v * RENDER_KINDS;
    uint32_t x0 = (vt % c->tiles_x) * TILE, y0 = (vt / c->tiles_x) * TILE;
    uint32_t x1 = x0 + TILE < rv->cam.width ? x0 + TILE : rv->cam.width;
    uint32_t y1 = y0 + TILE < rv->cam.height ? y0 + TILE : rv->cam.height;
    uint32_t tw = x1 - x0;
    int n = 0;
    for (uint32_t y = y0; y < y1; y++)
        for (uint32_t x = x0; x < x1; x++)
            camera_ray(&rv->cam, x, y, &b->rays[n++]);
    uint32_t *heat = c->heat && v == 0 && c->pass == PASS_COUNT_BINARY
                         ? c->heat + (size_t)y0 * rv->cam.width
                         : NULL;
    trace_batch(c, b->rays, b->hits, n, &acc[RENDER_PRIMARY], heat, x0, tw);

    int ns = 0;
    for (int i = 0; i < n; i++) {
        b->occl[i] = 0;
        if (b->hits[i].tri == UINT32_MAX)
            continue;
        render_shadow_ray(c->m, &b->hits[i], b->rays[i].d, rv->light, &b->srays[ns], b->nview[i],
                          b->ldir[i]);
        b->sidx[ns++] = i;
    }
    if (c->shadows && ns) {
        occl_batch(c, b->srays, b->socc, ns, &acc[RENDER_SHADOW]);
        for (int j = 0; j < ns; j++)
            b->occl[b->sidx[j]] = b->socc[j];
    }

    /* bounces: b->bidx[j] is the pixel (in the tile) of bounce ray j */
    int nb = 0;
    for (int i = 0; i < n && c->bounces; i++) {
        if (b->hits[i].tri == UINT32_MAX)
            continue;
        uint64_t px = (uint64_t)(y0 + (uint32_t)i / tw) * rv->cam.width + x0 + (uint32_t)i % tw;
        render_bounce_ray(c->m, &b->hits[i], b->rays[i].d, render_bounce_key(v, px, 1),
                          &b->brays[nb]);
        b->bidx[nb++] = i;
    }
    for (uint32_t depth = 1; nb; depth++) {
        trace_batch(c, b->brays, b->bhits, nb, &acc[RENDER_DIFFUSE], NULL, 0, 1);
        if (depth == c->bounces)
            break;
        int nn = 0;
        for (int j = 0; j < nb; j++) {
            if (b->bhits[j].tri == UINT32_MAX)
                continue;
            int i = b->bidx[j];
            uint64_t px =
                (uint64_t)(y0 + (uint32_t)i / tw) * rv->cam.width + x0 + (uint32_t)i % tw;
            b->bnext[nn] = i;
            render_bounce_ray(c->m, &b->bhits[j], b->brays[j].d,
                              render_bounce_key(v, px, depth + 1), &b->srays[nn++]);
        }
        /* srays is free by now: it held the next depth's rays */
        memcpy(b->brays, b->srays, (size_t)nn * sizeof *b->brays);
        memcpy(b->bidx, b->bnext, (size_t)nn * sizeof *b->bidx);
        nb = nn;
    }

    if (c->img && v == 0) {
        for (int i = 0; i < n; i++) {
            uint32_t x = x0 + (uint32_t)i % tw, y = y0 + (uint32_t)i / tw;
            uint8_t rgb[3];
            if (b->hits[i].tri == UINT32_MAX) {
                image_background(rgb);
            } else {
                double lam = b->nview[i][0] * b->ldir[i][0] + b->nview[i][1] * b->ldir[i][1] +
                             b->nview[i][2] * b->ldir[i][2];
                image_shade(lam, !b->occl[i], rgb);
            }
            image_put(c->img, x, y, rgb);
        }
    }
}

static void *worker_main(void *arg)
{
    rworker *w = arg;
    rctx *c = w->c;
    tile_buf *b = malloc(sizeof *b);
    if (!b)
        return NULL; /* the caller sees the missing rays (render_run checks) */
    for (;;) {
        unsigned t = atomic_fetch_add(&c->next, 1u);
        if (t >= c->ntiles)
            break;
        do_tile(c, w, b, t);
    }
    free(b);
    return NULL;
}

/* One pass over all tiles on nthreads threads (the caller is worker 0);
 * the accumulators start from zero. */
static void run_pass(rctx *c, rworker *ws, uint32_t nthreads, pass_kind pass)
{
    c->pass = pass;
    for (uint32_t i = 0; i < nthreads; i++)
        memset(ws[i].acc, 0, (size_t)c->nviews * RENDER_KINDS * sizeof *ws[i].acc);
    atomic_store(&c->next, 0u);
    int started[256] = {0};
    for (uint32_t i = 1; i < nthreads; i++)
        started[i] = pthread_create(&ws[i].th, NULL, worker_main, &ws[i]) == 0;
    worker_main(&ws[0]);
    for (uint32_t i = 1; i < nthreads; i++)
        if (started[i])
            pthread_join(ws[i].th, NULL);
}

/* Sum over workers of (view, kind). */
static racc acc_sum(const rworker *ws, uint32_t nthreads, uint32_t v, int k)
{
    racc s;
    memset(&s, 0, sizeof s);
    for (uint32_t i = 0; i < nthreads; i++) {
        const racc *a = &ws[i].acc[(size_t)v * RENDER_KINDS + (size_t)k];
        s.rays += a->rays;
        s.hits += a->hits;
        s.cnt.nodes += a->cnt.nodes;
        s.cnt.tris += a->cnt.tris;
        s.sec += a->sec;
    }
    return s;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static double median(double *v, uint32_t n)
{
    qsort(v, n, sizeof *v, cmp_double);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/* Work per ray of a counting pass into the walk's stats (per view and total). */
static void take_counts(render_stats *st, int walk, const rworker *ws, uint32_t nthreads)
{
    render_walk_stats *tot = &st->walk[walk];
    double nodes = 0, tris = 0, rays = 0;
    double kn[RENDER_KINDS] = {0}, kt[RENDER_KINDS] = {0}, kr[RENDER_KINDS] = {0};
    for (uint32_t v = 0; v < st->nviews; v++) {
        render_walk_stats *vw = &st->views[v].walk[walk];
        double vn = 0, vtr = 0, vr = 0;
        for (int k = 0; k < RENDER_KINDS; k++) {
            racc a = acc_sum(ws, nthreads, v, k);
            render_kind_stats *ks = &vw->kind[k];
            ks->rays = a.rays;
            ks->hits = a.hits;
            ks->nodes_per_ray = a.rays ? (double)a.cnt.nodes / (double)a.rays : 0;
            ks->tris_per_ray = a.rays ? (double)a.cnt.tris / (double)a.rays : 0;
            vn += (double)a.cnt.nodes, vtr += (double)a.cnt.tris, vr += (double)a.rays;
            kn[k] += (double)a.cnt.nodes, kt[k] += (double)a.cnt.tris, kr[k] += (double)a.rays;
            tot->kind[k].rays += a.rays;
            tot->kind[k].hits += a.hits;
        }
        vw->nodes_per_ray = vr > 0 ? vn / vr : 0;
        vw->tris_per_ray = vr > 0 ? vtr / vr : 0;
        nodes += vn, tris += vtr, rays += vr;
    }
    for (int k = 0; k < RENDER_KINDS; k++) {
        tot->kind[k].nodes_per_ray = kr[k] > 0 ? kn[k] / kr[k] : 0;
        tot->kind[k].tris_per_ray = kr[k] > 0 ? kt[k] / kr[k] : 0;
    }
    tot->nodes_per_ray = rays > 0 ? nodes / rays : 0;
    tot->tris_per_ray = rays > 0 ? tris / rays : 0;
}

static void set_rate(double *mrays, uint64_t rays, double sec)
{
    *mrays = sec > 0 ? (double)rays / sec / 1e6 : 0;
}

/* Medians of the timed samples into the stats of walk `walk` (samples: per
 * repeat, `per` values: pass wall, walk total, per kind, per view x kind). */
static void take_times(render_stats *st, int walk, int selected, const double *samples,
                       uint32_t repeats, size_t per, double *col)
{
    render_walk_stats *w = &st->walk[walk];
    for (size_t f = 0; f < per; f++) {
        for (uint32_t r = 0; r < repeats; r++)
            col[r] = samples[(size_t)r * per + f];
        double med = median(col, repeats);
        if (f == 0) {
            if (selected)
                st->pass_seconds = med;
        } else if (f == 1) {
            w->seconds = med;
        } else if (f < 2 + RENDER_KINDS) {
            w->kind[f - 2].seconds = med;
        } else {
            size_t vk = f - 2 - RENDER_KINDS;
            st->views[vk / RENDER_KINDS].walk[walk].kind[vk % RENDER_KINDS].seconds = med;
        }
    }
    w->timed = 1;
    uint64_t all = 0;
    for (int k = 0; k < RENDER_KINDS; k++) {
        all += w->kind[k].rays;
        set_rate(&w->kind[k].mrays_per_s, w->kind[k].rays, w->kind[k].seconds);
    }
    set_rate(&w->mrays_per_s, all, w->seconds);
    for (uint32_t v = 0; v < st->nviews; v++) {
        render_walk_stats *vw = &st->views[v].walk[walk];
        uint64_t vall = 0;
        vw->seconds = 0;
        vw->timed = 1;
        vw->tracer = w->tracer;
        vw->shadow_tracer = w->shadow_tracer;
        for (int k = 0; k < RENDER_KINDS; k++) {
            vw->seconds += vw->kind[k].seconds;
            vall += vw->kind[k].rays;
            set_rate(&vw->kind[k].mrays_per_s, vw->kind[k].rays, vw->kind[k].seconds);
        }
        set_rate(&vw->mrays_per_s, vall, vw->seconds);
    }
}

int render_run(const mesh_t *m, const bvh_t *t, const render_params *p, render_stats *st,
               image_rgb *img, image_rgb *heat, char *err, size_t errlen)
{
    memset(st, 0, sizeof *st);
    if (img)
        memset(img, 0, sizeof *img);
    if (heat)
        memset(heat, 0, sizeof *heat);
    if (!m || !t || !p)
        return bvh_seterr(err, errlen, BVH_EINVAL, "render: missing argument");
    if (p->width < 1 || p->height < 1 || p->width > RENDER_MAX_SIDE || p->height > RENDER_MAX_SIDE)
        return bvh_seterr(err, errlen, BVH_EINVAL, "render: size %ux%u is not in [1, %d]",
                          p->width, p->height, RENDER_MAX_SIDE);
    uint32_t nthreads = p->threads ? p->threads : 1, repeats = p->repeats ? p->repeats : 1;
    if (nthreads > 256 || repeats > 1000)
        return bvh_seterr(err, errlen, BVH_EINVAL, "render: threads must be <= 256, repeats <= 1000");
    if (p->views > RENDER_MAX_VIEWS)
        return bvh_seterr(err, errlen, BVH_EINVAL, "render: views must be in [1, %d]",
                          RENDER_MAX_VIEWS);
    if (p->bounces > RENDER_MAX_BOUNCES)
        return bvh_seterr(err, errlen, BVH_EINVAL, "render: bounces must be in [0, %d]",
                          RENDER_MAX_BOUNCES);

    int fast = p->tracer == RENDER_TRACER_WIDE;
    int nwalks = fast ? 2 : 1; /* timed: fast then binary, or binary */
    rctx *c = calloc(1, sizeof *c);
    rworker *ws = calloc(nthreads, sizeof *ws);
    render_view *views = calloc(RENDER_MAX_VIEWS, sizeof *views);
    trace_bvh tb;
    memset(&tb, 0, sizeof tb);
    double *samples = NULL, *col = NULL;
    int rc = BVH_OK;
    if (!c || !ws || !views) {
        rc = bvh_seterr(err, errlen, BVH_ENOMEM, "render: out of memory");
        goto out;
    }
    /* Only what the passes use: the binary walk (counting pass, and the
     * timed passes of the binary walk) and the fast path's wide tree. */
    unsigned layouts = TRACE_LAYOUT_BINARY | (fast ? TRACE_LAYOUT_FAST : 0u);
    if ((rc = trace_bvh_build_layout(&tb, t, m, layouts, err, errlen)))
        goto out;
    st->trace_bytes = trace_bvh_bytes(&tb);
    st->wide_width = !fast ? 0 : tb.n8 ? 8 : tb.n4 ? 4 : 0;
    st->wide_cost = st->wide_width ? trace_bvh_wide_cost(&tb, (int)st->wide_width) : NAN;
    uint32_t nv = 0;
    if ((rc = render_pick_views(m, &tb, p, views, &nv, err, errlen)))
        goto out;
    c->views = calloc(nv, sizeof *c->views);
    int acc_ok = c->views != NULL;
    for (uint32_t i = 0; acc_ok && i < nthreads; i++)
        acc_ok = (ws[i].acc = calloc((size_t)nv * RENDER_KINDS, sizeof *ws[i].acc)) != NULL;
    /* per repeat and walk: pass wall, walk total, per kind, per view x kind */
    size_t per = 2 + RENDER_KINDS + (size_t)nv * RENDER_KINDS;
    samples = calloc((size_t)repeats * (size_t)nwalks * per, sizeof *samples);
    col = calloc(repeats, sizeof *col);
    if (!acc_ok || !samples || !col) {
        rc = bvh_seterr(err, errlen, BVH_ENOMEM, "render: out of memory");
        goto out;
    }
    for (uint32_t v = 0; v < nv; v++) {
        const render_view *vw = &views[v];
        if ((rc = camera_init(&c->views[v].cam, vw->eye, vw->target, vw->up, vw->fov_deg,
                              p->width, p->height, m->offset, err, errlen)))
            goto out;
        for (int k = 0; k < 3; k++) {
            if (!isfinite(vw->light[k])) {
                rc = bvh_seterr(err, errlen, BVH_EINVAL, "render: light position must be finite");
                goto out;
            }
            c->views[v].light[k] = vw->light[k] - m->offset[k];
        }
        st->views[v].view = *vw;
    }
    st->nviews = nv;
    if (img && (rc = image_init(img, p->width, p->height, err, errlen)))
        goto out;
    if (heat) {
        c->heat = calloc((size_t)p->width * p->height, sizeof *c->heat);
        if (!c->heat) {
            rc = bvh_seterr(err, errlen, BVH_ENOMEM, "render: out of memory for the heat map");
            goto out;
        }
    }
    c->tb = &tb;
    c->m = m;
    c->nviews = nv;
    c->shadows = p->shadows;
    c->bounces = p->bounces;
    c->tiles_x = (p->width + TILE - 1) / TILE;
    c->tiles_per_view = c->tiles_x * ((p->height + TILE - 1) / TILE);
    c->ntiles = c->tiles_per_view * nv;
    for (uint32_t i = 0; i < nthreads; i++)
        ws[i].c = c;

    /* Counting passes: the binary walk (image, heat map), then the fast one. */
    c->img = img;
    run_pass(c, ws, nthreads, PASS_COUNT_BINARY);
    take_counts(st, RENDER_TRACER_BINARY, ws, nthreads);
    c->img = NULL;
    const render_walk_stats *bw = &st->walk[RENDER_TRACER_BINARY];
    if (bw->kind[RENDER_PRIMARY].rays != (uint64_t)p->width * p->height * nv) {
        rc = bvh_seterr(err, errlen, BVH_ENOMEM, "render: out of memory for tile scratch");
        goto out;
    }
    st->primary_rays = bw->kind[RENDER_PRIMARY].rays;
    st->shadow_rays = bw->kind[RENDER_SHADOW].rays;
    st->diffuse_rays = bw->kind[RENDER_DIFFUSE].rays;
    st->primary_hits = bw->kind[RENDER_PRIMARY].hits;
    st->shadow_hits = bw->kind[RENDER_SHADOW].hits;
    st->diffuse_hits = bw->kind[RENDER_DIFFUSE].hits;
    st->nodes_per_ray = bw->nodes_per_ray;
    st->tris_per_ray = bw->tris_per_ray;
    if (heat) {
        for (size_t i = 0; i < (size_t)p->width * p->height; i++)
            st->heat_max = c->heat[i] > st->heat_max ? c->heat[i] : st->heat_max;
        if ((rc = image_heatmap(heat, c->heat, p->width, p->height, p->heat_top, err, errlen)))
            goto out;
    }
    if (fast) {
        run_pass(c, ws, nthreads, PASS_COUNT_FAST);
        take_counts(st, RENDER_TRACER_WIDE, ws, nthreads);
    }

    /* Timed passes: the walks alternate within each repeat, so both see the
     * same machine. */
    for (uint32_t r = 0; r < repeats; r++) {
        for (int wi = 0; wi < nwalks; wi++) {
            int walk = fast ? wi : RENDER_TRACER_BINARY;
            double *s = samples + ((size_t)wi * repeats + r) * per;
            double t0 = now_s();
            run_pass(c, ws, nthreads,
                     walk == RENDER_TRACER_WIDE ? PASS_TIME_FAST : PASS_TIME_BINARY);
            s[0] = now_s() - t0;
            for (uint32_t v = 0; v < nv; v++)
                for (int k = 0; k < RENDER_KINDS; k++) {
                    double sec = acc_sum(ws, nthreads, v, k).sec / nthreads;
                    s[2 + RENDER_KINDS + (size_t)v * RENDER_KINDS + (size_t)k] = sec;
                    s[2 + k] += sec;
                    s[1] += sec;
                }
        }
    }
    for (int wi = 0; wi < nwalks; wi++) {
        int walk = fast ? wi : RENDER_TRACER_BINARY;
        st->walk[walk].tracer = trace_walk_kind(&tb, walk == RENDER_TRACER_WIDE, 0);
        st->walk[walk].shadow_tracer = trace_walk_kind(&tb, walk == RENDER_TRACER_WIDE, 1);
        take_times(st, walk, walk == (int)p->tracer, samples + (size_t)wi * repeats * per,
                   repeats, per, col);
    }
    const render_walk_stats *sel = &st->walk[p->tracer];
    st->selected = p->tracer;
    st->seconds = sel->seconds;
    st->mrays_per_s = sel->mrays_per_s;
    st->tracer = sel->tracer;
    st->shadow_tracer = sel->shadow_tracer;
    st->sah_cost = bvh_cost(t, BVH_COST_DEFAULT);
    st->threads = nthreads;
    st->repeats = repeats;
out:
    if (rc) {
        if (img)
            image_free(img);
        if (heat)
            image_free(heat);
    }
    trace_bvh_free(&tb);
    if (c) {
        free(c->heat);
        free(c->views);
    }
    for (uint32_t i = 0; ws && i < nthreads; i++)
        free(ws[i].acc);
    free(c);
    free(ws);
    free(views);
    free(samples);
    free(col);
    return rc;
}
