/* render.c - render statistics (render.h): primary and shadow rays through a
 * BVH, tiles shared by threads, an untimed counting pass and timed repeats. */
#include "render.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "camera.h"
#include "err.h"
#include "trace.h"

#define TILE 16
#define SHADOW_OFFSET (1.0 / 16384.0) /* 2^-14, see render.h */
#define SHADOW_TMAX (1.0f - 1.0f / 8192.0f)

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

typedef struct rctx {
    const trace_bvh *tb;
    const mesh_t *m;
    camera cam;
    double light[3]; /* mesh frame */
    int shadows;
    int counting;    /* counting pass: binary tracer with counters, image, heat */
    render_tracer tracer;
    uint32_t tiles_x, ntiles;
    atomic_uint next;
    image_rgb *img;
    uint32_t *heat;
} rctx;

typedef struct rworker {
    rctx *c;
    pthread_t th;
    uint64_t prim, shad, phits, shits;
    trace_counters pc, sc;
    double tp, ts;
} rworker;

void render_shadow_ray(const mesh_t *m, const trace_hit *h, const float dir[3],
                       const double light[3], trace_ray *sr, double nview[3], double ldir[3])
{
    const uint32_t *ix = m->idx + 3 * (size_t)h->tri;
    const float *v[3] = {m->pos + 3 * (size_t)ix[0], m->pos + 3 * (size_t)ix[1],
                         m->pos + 3 * (size_t)ix[2]};
    double w[3] = {1.0 - (double)h->u - (double)h->v, h->u, h->v};
    double p[3], e1[3], e2[3], n[3], l[3];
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
    double nl = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    double ll = 0, nd = 0, nlight = 0;
    for (int k = 0; k < 3; k++) {
        n[k] = nl > 0 ? n[k] / nl : 0.0;
        l[k] = light[k] - p[k];
        ll += l[k] * l[k];
        nd += n[k] * dir[k];
        nlight += n[k] * l[k];
    }
    ll = sqrt(ll);
    double sv = nd > 0 ? -1.0 : 1.0, sl = nlight < 0 ? -1.0 : 1.0;
    double delta = fmax(mag, 1e-30) * SHADOW_OFFSET;
    for (int k = 0; k < 3; k++) {
        nview[k] = sv * n[k];
        ldir[k] = ll > 0 ? l[k] / ll : 0.0;
        sr->o[k] = (float)(p[k] + sl * n[k] * delta);
    }
    for (int k = 0; k < 3; k++)
        sr->d[k] = (float)(light[k] - (double)sr->o[k]);
    sr->tmax = SHADOW_TMAX;
}

static void do_tile(rctx *c, rworker *w, uint32_t tile)
{
    trace_ray rays[TILE * TILE], srays[TILE * TILE];
    trace_hit hits[TILE * TILE];
    double nview[TILE * TILE][3], ldir[TILE * TILE][3];
    unsigned char occl[TILE * TILE];
    uint32_t x0 = (tile % c->tiles_x) * TILE, y0 = (tile / c->tiles_x) * TILE;
    uint32_t x1 = x0 + TILE < c->cam.width ? x0 + TILE : c->cam.width;
    uint32_t y1 = y0 + TILE < c->cam.height ? y0 + TILE : c->cam.height;
    int n = 0;
    for (uint32_t y = y0; y < y1; y++)
        for (uint32_t x = x0; x < x1; x++)
            camera_ray(&c->cam, x, y, &rays[n++]);
    const trace_bvh *tb = c->tb;
    int wide = c->tracer == RENDER_TRACER_WIDE;
    double t0 = now_s();
    if (c->counting) {
        for (int i = 0; i < n; i++) {
            uint64_t before = w->pc.nodes;
            trace_closest(tb, &rays[i], &hits[i], &w->pc);
            if (c->heat) {
                uint32_t x = x0 + (uint32_t)i % (x1 - x0), y = y0 + (uint32_t)i / (x1 - x0);
                uint64_t d = w->pc.nodes - before;
                c->heat[(size_t)y * c->cam.width + x] = d > UINT32_MAX ? UINT32_MAX : (uint32_t)d;
            }
        }
    } else if (wide) {
        for (int i = 0; i < n; i++)
            trace_closest4(tb, &rays[i], &hits[i], NULL);
    } else {
        for (int i = 0; i < n; i++)
            trace_closest(tb, &rays[i], &hits[i], NULL);
    }
    double t1 = now_s();
    w->tp += t1 - t0;
    w->prim += (uint64_t)n;
    int ns = 0;
    int sidx[TILE * TILE];
    for (int i = 0; i < n; i++) {
        occl[i] = 0;
        if (hits[i].tri == UINT32_MAX)
            continue;
        w->phits++;
        render_shadow_ray(c->m, &hits[i], rays[i].d, c->light, &srays[ns], nview[i], ldir[i]);
        sidx[ns++] = i;
    }
    if (c->shadows) {
        t0 = now_s();
        if (c->counting) {
            for (int j = 0; j < ns; j++)
                occl[sidx[j]] = (unsigned char)trace_occluded(tb, &srays[j], NULL, &w->sc);
        } else if (wide) {
            for (int j = 0; j < ns; j++)
                occl[sidx[j]] = (unsigned char)trace_occluded4(tb, &srays[j], NULL, NULL);
        } else {
            for (int j = 0; j < ns; j++)
                occl[sidx[j]] = (unsigned char)trace_occluded(tb, &srays[j], NULL, NULL);
        }
        w->ts += now_s() - t0;
        w->shad += (uint64_t)ns;
        for (int j = 0; j < ns; j++)
            w->shits += occl[sidx[j]];
    }
    if (c->img) {
        for (int i = 0; i < n; i++) {
            uint32_t x = x0 + (uint32_t)i % (x1 - x0), y = y0 + (uint32_t)i / (x1 - x0);
            uint8_t rgb[3];
            if (hits[i].tri == UINT32_MAX) {
                image_background(rgb);
            } else {
                double lam = nview[i][0] * ldir[i][0] + nview[i][1] * ldir[i][1] +
                             nview[i][2] * ldir[i][2];
                image_shade(lam, !occl[i], rgb);
            }
            image_put(c->img, x, y, rgb);
        }
    }
}

static void *worker_main(void *arg)
{
    rworker *w = arg;
    rctx *c = w->c;
    for (;;) {
        unsigned t = atomic_fetch_add(&c->next, 1u);
        if (t >= c->ntiles)
            break;
        do_tile(c, w, t);
    }
    return NULL;
}

/* One pass over all tiles on nthreads threads (the caller is worker 0). */
static void run_pass(rctx *c, rworker *ws, uint32_t nthreads)
{
    atomic_store(&c->next, 0u);
    int started[256] = {0};
    for (uint32_t i = 1; i < nthreads; i++)
        started[i] = pthread_create(&ws[i].th, NULL, worker_main, &ws[i]) == 0;
    worker_main(&ws[0]);
    for (uint32_t i = 1; i < nthreads; i++)
        if (started[i])
            pthread_join(ws[i].th, NULL);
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
    if (p->width < 1 || p->height < 1 || p->width > 16384 || p->height > 16384)
        return bvh_seterr(err, errlen, BVH_EINVAL, "render: size %ux%u is not in [1, 16384]",
                          p->width, p->height);
    uint32_t nthreads = p->threads ? p->threads : 1, repeats = p->repeats ? p->repeats : 1;
    if (nthreads > 256 || repeats > 1000)
        return bvh_seterr(err, errlen, BVH_EINVAL, "render: threads must be <= 256, repeats <= 1000");

    rctx *c = calloc(1, sizeof *c);
    rworker *ws = calloc(nthreads, sizeof *ws);
    double *walls = calloc(3 * (size_t)repeats, sizeof *walls);
    trace_bvh tb;
    memset(&tb, 0, sizeof tb);
    int rc = BVH_OK;
    if (!c || !ws || !walls) {
        rc = bvh_seterr(err, errlen, BVH_ENOMEM, "render: out of memory");
        goto out;
    }
    double eye[3], target[3], up[3], light[3];
    double fov = p->fov_deg > 0 ? p->fov_deg : 45.0;
    if (p->has_camera) {
        memcpy(eye, p->eye, sizeof eye);
        memcpy(target, p->target, sizeof target);
        memcpy(up, p->up, sizeof up);
    } else {
        camera_default_view(m, fov, p->width, p->height, eye, target, up);
    }
    if ((rc = camera_init(&c->cam, eye, target, up, fov, p->width, p->height, m->offset, err,
                          errlen)))
        goto out;
    if (p->has_light)
        memcpy(light, p->light, sizeof light);
    else
        render_default_light(m, light);
    for (int k = 0; k < 3; k++) {
        if (!isfinite(light[k])) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL, "render: light position must be finite");
            goto out;
        }
        c->light[k] = light[k] - m->offset[k];
    }
    /* Only what the passes use: the binary walk (counting pass, and the
     * timed passes with the binary tracer) and the fast path's wide tree. */
    unsigned layouts = TRACE_LAYOUT_BINARY |
                       (p->tracer == RENDER_TRACER_WIDE ? TRACE_LAYOUT_FAST : 0u);
    if ((rc = trace_bvh_build_layout(&tb, t, m, layouts, err, errlen)))
        goto out;
    st->trace_bytes = trace_bvh_bytes(&tb);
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
    c->shadows = p->shadows;
    c->tracer = p->tracer;
    c->tiles_x = (p->width + TILE - 1) / TILE;
    c->ntiles = c->tiles_x * ((p->height + TILE - 1) / TILE);
    for (uint32_t i = 0; i < nthreads; i++)
        ws[i].c = c;

    /* Counting pass: binary tracer, counters, image and heat map. */
    c->counting = 1;
    c->img = img;
    run_pass(c, ws, nthreads);
    for (uint32_t i = 0; i < nthreads; i++) {
        st->primary_rays += ws[i].prim;
        st->shadow_rays += ws[i].shad;
        st->primary_hits += ws[i].phits;
        st->shadow_hits += ws[i].shits;
        st->primary_nodes_per_ray += (double)ws[i].pc.nodes;
        st->primary_tris_per_ray += (double)ws[i].pc.tris;
        st->shadow_nodes_per_ray += (double)ws[i].sc.nodes;
        st->shadow_tris_per_ray += (double)ws[i].sc.tris;
    }
    {
        double np = st->primary_nodes_per_ray + st->shadow_nodes_per_ray;
        double tp = st->primary_tris_per_ray + st->shadow_tris_per_ray;
        double nr = (double)(st->primary_rays + st->shadow_rays);
        st->nodes_per_ray = nr > 0 ? np / nr : 0;
        st->tris_per_ray = nr > 0 ? tp / nr : 0;
        double pr = (double)st->primary_rays, sr = (double)st->shadow_rays;
        st->primary_nodes_per_ray = pr > 0 ? st->primary_nodes_per_ray / pr : 0;
        st->primary_tris_per_ray = pr > 0 ? st->primary_tris_per_ray / pr : 0;
        st->shadow_nodes_per_ray = sr > 0 ? st->shadow_nodes_per_ray / sr : 0;
        st->shadow_tris_per_ray = sr > 0 ? st->shadow_tris_per_ray / sr : 0;
    }
    if (heat && (rc = image_heatmap(heat, c->heat, p->width, p->height, err, errlen)))
        goto out;

    /* Timed passes. */
    c->counting = 0;
    c->img = NULL;
    for (uint32_t r = 0; r < repeats; r++) {
        for (uint32_t i = 0; i < nthreads; i++) {
            rworker *w = &ws[i];
            w->prim = w->shad = w->phits = w->shits = 0;
            w->tp = w->ts = 0;
        }
        double t0 = now_s();
        run_pass(c, ws, nthreads);
        walls[r] = now_s() - t0;
        double tp = 0, ts = 0;
        for (uint32_t i = 0; i < nthreads; i++) {
            tp += ws[i].tp;
            ts += ws[i].ts;
        }
        walls[repeats + r] = tp / nthreads;
        walls[2 * repeats + r] = ts / nthreads;
    }
    st->seconds = median(walls, repeats);
    st->primary_seconds = median(walls + repeats, repeats);
    st->shadow_seconds = median(walls + 2 * repeats, repeats);
    if (st->seconds > 0)
        st->mrays_per_s = (double)(st->primary_rays + st->shadow_rays) / st->seconds / 1e6;
    if (st->primary_seconds > 0)
        st->primary_mrays_per_s = (double)st->primary_rays / st->primary_seconds / 1e6;
    if (st->shadow_seconds > 0)
        st->shadow_mrays_per_s = (double)st->shadow_rays / st->shadow_seconds / 1e6;
    st->sah_cost = bvh_cost(t, BVH_COST_DEFAULT);
    st->threads = nthreads;
    st->repeats = repeats;
    /* the walk the primary rays got (a deep tree can fall back to a narrower
     * or stackless one, trace.h) */
    st->tracer = trace_walk_kind(&tb, p->tracer == RENDER_TRACER_WIDE, 0);
    st->shadow_tracer = trace_walk_kind(&tb, p->tracer == RENDER_TRACER_WIDE, 1);
out:
    if (rc) {
        if (img)
            image_free(img);
        if (heat)
            image_free(heat);
    }
    trace_bvh_free(&tb);
    if (c)
        free(c->heat);
    free(c);
    free(ws);
    free(walls);
    return rc;
}
