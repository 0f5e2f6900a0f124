/* render_views.c - automatic views and their lights (render_views.h). */
#include "render_views.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "camera.h"
#include "err.h"
#include "render.h"

#define RV_PI 3.14159265358979323846
#define COARSE_RAYS 64   /* probe rays of a grid candidate */
#define FINE_RAYS 256    /* probe rays of a short-listed candidate */
#define GRID_W 16        /* image grid of a candidate view direction */
#define LIGHT_TRIES 64   /* light candidates per inside view */
#define SEED 0x9e3779b97f4a7c15ull

typedef struct probe {
    const mesh_t *m;
    const trace_bvh *tb;
    double diag; /* box diagonal */
    int upax;    /* up axis of inside views: the box's shortest */
    int open;    /* the side of a face that looks into open space: 1 front, 2 back */
    unsigned char *seen; /* NULL, or a bit per triangle: hit by a grid probe */
    uint32_t nseen;
} probe;

/* A candidate eye inside the box (mesh frame). */
typedef struct cand {
    float o[3];
    double front; /* front-face fraction of its probe rays */
    double reach; /* median hit distance */
    double rank;
} cand;

static uint64_t mix64(uint64_t *s)
{
    uint64_t z = (*s += SEED);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

static double uniform01(uint64_t *s)
{
    return (double)(mix64(s) >> 11) * (1.0 / 9007199254740992.0);
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* Direction i of n spread evenly over the sphere (Fibonacci lattice). */
static void sphere_dir(uint32_t i, uint32_t n, double d[3])
{
    double y = 1.0 - 2.0 * ((double)i + 0.5) / (double)n, r = sqrt(fmax(0.0, 1.0 - y * y));
    double phi = (double)i * RV_PI * (3.0 - sqrt(5.0));
    d[0] = r * cos(phi);
    d[1] = y;
    d[2] = r * sin(phi);
}

/* Casts r: 0 miss, 1 front-face hit, 2 back-face hit; *dist the hit distance
 * (in units of |d|, so along the ray). "Front" is the side the winding faces;
 * callers compare with p->open. */
static int probe_ray(const probe *p, const trace_ray *r, trace_hit *h, double *dist)
{
    if (!trace_closest(p->tb, r, h, NULL))
        return 0;
    const uint32_t *ix = p->m->idx + 3 * (size_t)h->tri;
    const float *v0 = p->m->pos + 3 * (size_t)ix[0], *v1 = p->m->pos + 3 * (size_t)ix[1],
                *v2 = p->m->pos + 3 * (size_t)ix[2];
    double e1[3], e2[3], dl = 0;
    for (int k = 0; k < 3; k++) {
        e1[k] = (double)v1[k] - v0[k];
        e2[k] = (double)v2[k] - v0[k];
        dl += (double)r->d[k] * r->d[k];
    }
    double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                   e1[0] * e2[1] - e1[1] * e2[0]};
    *dist = (double)h->t * sqrt(dl);
    return n[0] * r->d[0] + n[1] * r->d[1] + n[2] * r->d[2] < 0 ? 1 : 2;
}

/* Rank of a candidate: open space first (front fraction, steeply), then how
 * far it sees. */
static double rank_of(double front, double reach, double diag, uint32_t distinct)
{
    double f2 = front * front, f4 = f2 * f2;
    return f4 * f4 * (double)distinct * log1p(reach / (0.01 * diag));
}

static int cmp_u32(const void *a, const void *b)
{
    uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
    return x < y ? -1 : x > y;
}

/* Distinct values among v[0, n) (sorts v). */
static uint32_t distinct_u32(uint32_t *v, uint32_t n)
{
    qsort(v, n, sizeof *v, cmp_u32);
    uint32_t d = 0;
    for (uint32_t i = 0; i < n; i++)
        d += i == 0 || v[i] != v[i - 1];
    return d;
}

/* Probes from o in nrays directions (rotated by the seed so grid points do
 * not share directions). */
static void probe_omni(const probe *p, cand *c, uint32_t nrays, uint64_t *seed)
{
    double *dist = malloc(nrays * sizeof *dist);
    uint32_t *tris = malloc(nrays * sizeof *tris);
    double ang = 2.0 * RV_PI * uniform01(seed), ca = cos(ang), sa = sin(ang);
    uint32_t front = 0, nd = 0;
    for (uint32_t i = 0; i < nrays; i++) {
        double d[3];
        sphere_dir(i, nrays, d);
        trace_ray r = {{c->o[0], c->o[1], c->o[2]},
                       {(float)(ca * d[0] - sa * d[2]), (float)d[1], (float)(sa * d[0] + ca * d[2])},
                       INFINITY};
        trace_hit h;
        double t;
        int k = probe_ray(p, &r, &h, &t);
        front += k == p->open;
        if (k == p->open && dist && tris)
            tris[nd] = h.tri, dist[nd++] = t;
    }
    c->front = (double)front / nrays;
    c->reach = 0;
    if (dist && nd) {
        qsort(dist, nd, sizeof *dist, cmp_double);
        c->reach = dist[nd / 2];
    }
    c->rank = rank_of(c->front, c->reach, p->diag, tris ? distinct_u32(tris, nd) : 1);
    free(dist);
    free(tris);
}

static int cmp_rank(const void *a, const void *b)
{
    double x = ((const cand *)a)->rank, y = ((const cand *)b)->rank;
    return x > y ? -1 : x < y;
}

/* The image grid of a view: front-face fraction, median hit distance and up
 * to cap front hits (with their rays) for the light choice. */
typedef struct grid_res {
    double front, reach;
    uint32_t anyhits; /* rays that hit a face of either side */
    uint32_t sides[3]; /* rays that missed, hit a front face, hit a back face */
    uint32_t nhits;   /* open-side hits kept below */
    uint32_t distinct; /* distinct triangles among them */
    trace_hit hit[GRID_W * GRID_W];
    float dir[GRID_W * GRID_W][3];
} grid_res;

static int grid_probe(probe *p, const double eye[3], const double target[3],
                      const double up[3], double fov, uint32_t w, uint32_t h, uint32_t gw,
                      grid_res *g)
{
    uint32_t gh = (uint32_t)lround((double)gw * h / (w ? w : 1));
    gh = gh < 1 ? 1 : gh > gw ? gw : gh;
    camera cam;
    if (camera_init(&cam, eye, target, up, fov, gw, gh, p->m->offset, NULL, 0))
        return -1;
    double dist[GRID_W * GRID_W];
    uint32_t tris[GRID_W * GRID_W];
    uint32_t front = 0, nd = 0;
    g->nhits = g->anyhits = 0;
    g->sides[0] = g->sides[1] = g->sides[2] = 0;
    for (uint32_t y = 0; y < gh; y++)
        for (uint32_t x = 0; x < gw; x++) {
            trace_ray r;
            trace_hit hh;
            double t;
            camera_ray(&cam, x, y, &r);
            int kind = probe_ray(p, &r, &hh, &t);
            g->anyhits += kind != 0;
            g->sides[kind]++;
            if (kind && p->seen && !(p->seen[hh.tri / 8] & (1u << (hh.tri % 8)))) {
                p->seen[hh.tri / 8] |= (unsigned char)(1u << (hh.tri % 8));
                p->nseen++;
            }
            if (kind == p->open) {
                front++;
                if (nd < GRID_W * GRID_W) {
                    tris[nd] = hh.tri;
                    dist[nd++] = t;
                    g->hit[g->nhits] = hh;
                    memcpy(g->dir[g->nhits++], r.d, sizeof r.d);
                }
            }
        }
    g->front = (double)front / (gw * gh);
    g->reach = 0;
    if (nd) {
        qsort(dist, nd, sizeof *dist, cmp_double);
        g->reach = dist[nd / 2];
    }
    g->distinct = distinct_u32(tris, nd);
    return 0;
}

/* Fraction of the grid's hits that a light at l (mesh frame) lights: on the
 * viewer's side of the surface and not occluded. */
static double lit_fraction(const probe *p, const grid_res *g, const double l[3])
{
    if (!g->nhits)
        return 0;
    uint32_t lit = 0;
    for (uint32_t i = 0; i < g->nhits; i++) {
        trace_ray sr;
        double nview[3], ldir[3];
        render_shadow_ray(p->m, &g->hit[i], g->dir[i], l, &sr, nview, ldir);
        if (nview[0] * ldir[0] + nview[1] * ldir[1] + nview[2] * ldir[2] > 0 &&
            !trace_occluded(p->tb, &sr, NULL, NULL))
            lit++;
    }
    return (double)lit / g->nhits;
}

static void to_input(const mesh_t *m, const float o[3], double out[3])
{
    for (int k = 0; k < 3; k++)
        out[k] = (double)o[k] + m->offset[k];
}

static double dist3(const float a[3], const float b[3])
{
    double s = 0;
    for (int k = 0; k < 3; k++)
        s += ((double)a[k] - b[k]) * ((double)a[k] - b[k]);
    return sqrt(s);
}

/* The inside view from eye candidate c: best of 26 directions, then its
 * light among the enclosed candidates cs[0, ncs). */
static void inside_view(probe *p, const cand *c, const cand *cs, uint32_t ncs, uint32_t w,
                        uint32_t h, render_view *v, grid_res *g, grid_res *gbest)
{
    const mesh_t *m = p->m;
    double eye[3], best = -1, bdir[3] = {0, 0, 1};
    to_input(m, c->o, eye);
    for (int i = 0; i < 27; i++) {
        double d[3] = {(double)(i % 3) - 1, (double)((i / 3) % 3) - 1, (double)(i / 9) - 1};
        if (i == 13)
            continue; /* zero */
        double l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        double tgt[3], up[3] = {0, 0, 0};
        up[fabs(d[p->upax] / l) > 0.999 ? (p->upax + 1) % 3 : p->upax] = 1;
        for (int k = 0; k < 3; k++)
            tgt[k] = eye[k] + d[k] / l;
        if (grid_probe(p, eye, tgt, up, RENDER_INSIDE_FOV, w, h, GRID_W, g))
            continue;
        double r = rank_of(g->front, g->reach, p->diag, g->distinct);
        if (r > best) {
            best = r;
            for (int k = 0; k < 3; k++)
                bdir[k] = d[k] / l;
            *gbest = *g;
        }
    }
    memset(v, 0, sizeof *v);
    double reach = gbest->reach > 0 ? gbest->reach : 0.1 * p->diag;
    for (int k = 0; k < 3; k++) {
        v->eye[k] = eye[k];
        v->target[k] = eye[k] + reach * bdir[k];
    }
    v->up[fabs(bdir[p->upax]) > 0.999 ? (p->upax + 1) % 3 : p->upax] = 1;
    v->fov_deg = RENDER_INSIDE_FOV;
    v->inside = 1;
    v->front = c->front;
    /* light: the enclosed candidate that lights most of what the grid hits */
    double lbest = 0, lmesh[3] = {c->o[0], c->o[1], c->o[2]};
    uint32_t tries = 0;
    for (uint32_t i = 0; i < ncs && tries < LIGHT_TRIES; i++) {
        if (dist3(cs[i].o, c->o) < 0.02 * p->diag)
            continue;
        tries++;
        double l[3] = {cs[i].o[0], cs[i].o[1], cs[i].o[2]};
        double f = lit_fraction(p, gbest, l);
        if (f > lbest) {
            lbest = f;
            memcpy(lmesh, l, sizeof l);
        }
    }
    if (lbest < 0.25) /* nothing lights a quarter of the view: a light at the eye */
        for (int k = 0; k < 3; k++)
            lmesh[k] = c->o[k];
    for (int k = 0; k < 3; k++)
        v->light[k] = lmesh[k] + m->offset[k];
}

/* Turns v about +y by angle a (radians). */
static void turn_y(const double v[3], double a, double out[3])
{
    double c = cos(a), s = sin(a);
    out[0] = c * v[0] + s * v[2];
    out[1] = v[1];
    out[2] = -s * v[0] + c * v[2];
}

/* Outside view k of n (see render_views.h). */
static void outside_view(probe *p, uint32_t k, uint32_t n, double fov, uint32_t w,
                         uint32_t h, render_view *v)
{
    static const double turns[8] = {0, 90, 180, 270, 45, 135, 225, 315};
    const double def[3] = CAMERA_DEFAULT_DIR;
    const mesh_t *m = p->m;
    double dir[3], ang;
    if (k < 8) {
        ang = turns[k] * RV_PI / 180.0;
        turn_y(def, ang, dir);
    } else {
        sphere_dir(k - 8, n - 8, dir);
        ang = atan2(dir[0], dir[2]) - atan2(def[0], def[2]);
    }
    memset(v, 0, sizeof *v);
    camera_fit_view(m, dir, fov, w, h, v->eye, v->target, v->up);
    v->fov_deg = fov;
    double l0[3], ctr[3], loff[3];
    render_default_light(m, l0);
    for (int j = 0; j < 3; j++) {
        ctr[j] = 0.5 * (m->lo[j] + m->hi[j]);
        loff[j] = l0[j] - ctr[j];
    }
    if (k == 0) {
        memcpy(v->light, l0, sizeof l0); /* the renderer's default, exactly */
    } else {
        double t[3];
        turn_y(loff, ang, t);
        for (int j = 0; j < 3; j++)
            v->light[j] = ctr[j] + t[j];
    }
}

/* The outside views (dropping those that see nothing); 0 when none sees anything. */
static uint32_t outside_views(probe *p, uint32_t n, double fov, uint32_t w, uint32_t h,
                              render_view *out, grid_res *g)
{
    uint32_t nv = 0;
    for (uint32_t k = 0; k < n; k++) {
        render_view v;
        outside_view(p, k, n, fov, w, h, &v);
        if (grid_probe(p, v.eye, v.target, v.up, v.fov_deg, w, h, GRID_W, g))
            continue;
        v.front = (double)g->sides[1] / (g->sides[0] + g->sides[1] + g->sides[2]);
        if (g->anyhits)
            out[nv++] = v;
    }
    return nv;
}

int render_views_pick(const mesh_t *m, const trace_bvh *tb, uint32_t n, double fov_deg,
                      uint32_t w, uint32_t h, render_view *out, uint32_t *nout, char *err,
                      size_t errlen)
{
    *nout = 0;
    if (n < 1 || n > RENDER_MAX_VIEWS)
        return bvh_seterr(err, errlen, BVH_EINVAL, "render: views must be in [1, %d]",
                          RENDER_MAX_VIEWS);
    probe p = {m, tb, 0, 0, 1, NULL, 0};
    double ext[3];
    for (int k = 0; k < 3; k++) {
        ext[k] = m->hi[k] - m->lo[k];
        p.diag += ext[k] * ext[k];
        if (ext[k] < ext[p.upax])
            p.upax = k;
    }
    p.diag = sqrt(p.diag) > 0 ? sqrt(p.diag) : 1.0;

    enum { G = RENDER_PROBE_GRID, NC = G * G * G };
    cand *cs = malloc(NC * sizeof *cs);
    grid_res *g = malloc(2 * sizeof *g);
    p.seen = calloc((size_t)m->ntris / 8 + 1, 1);
    if (!cs || !g || !p.seen) {
        free(cs);
        free(g);
        free(p.seen);
        return bvh_seterr(err, errlen, BVH_ENOMEM, "render: out of memory picking views");
    }
    /* 1. from outside, along the six axes: does the scene show a hull on
     * most sides, and which side of its faces does that hull show */
    uint64_t fronts = 0, backs = 0;
    uint32_t hulls = 0;
    size_t seenbytes = (size_t)m->ntris / 8 + 1;
    for (uint32_t k = 0; k < 6; k++) {
        render_view v;
        double dir[3] = {0, 0, 0};
        dir[k / 2] = k % 2 ? -1.0 : 1.0;
        memset(p.seen, 0, seenbytes);
        p.nseen = 0;
        camera_fit_view(m, dir, fov_deg, w, h, v.eye, v.target, v.up);
        if (grid_probe(&p, v.eye, v.target, v.up, fov_deg, w, h, RENDER_HULL_GRID, &g[0]))
            continue;
        uint32_t hits = g[0].sides[1] + g[0].sides[2];
        if (hits && (double)p.nseen <= RENDER_HULL_SHARE * hits) {
            hulls++;
            fronts += g[0].sides[1];
            backs += g[0].sides[2];
        }
    }
    int enclosure = hulls >= RENDER_HULL_SIDES;
    p.open = fronts >= backs ? 2 : 1; /* an enclosure's open space faces away from outside */
    free(p.seen);
    p.seen = NULL;

    /* 2. candidate eyes on a jittered grid inside the box */
    uint64_t seed = 12345;
    uint32_t nenc = 0;
    for (uint32_t i = 0; enclosure && i < NC; i++) {
        cand c;
        uint32_t ix[3] = {i % G, (i / G) % G, i / (G * G)};
        for (int k = 0; k < 3; k++) {
            double f = ((double)ix[k] + 0.25 + 0.5 * uniform01(&seed)) / G;
            c.o[k] = (float)(m->lo[k] + f * ext[k] - m->offset[k]);
        }
        probe_omni(&p, &c, COARSE_RAYS, &seed);
        if (c.front >= RENDER_ENCLOSED)
            cs[nenc++] = c;
    }
    /* 3. short list re-probed with more rays */
    qsort(cs, nenc, sizeof *cs, cmp_rank);
    uint32_t nfine = nenc < 8 * n ? nenc : 8 * n, nkeep = 0;
    for (uint32_t i = 0; i < nfine; i++) {
        probe_omni(&p, &cs[i], FINE_RAYS, &seed);
        if (cs[i].front >= RENDER_ENCLOSED)
            cs[nkeep++] = cs[i];
    }
    qsort(cs, nkeep, sizeof *cs, cmp_rank);
    uint32_t nv = 0;
    if (nkeep) {
        /* 4. inside views: spaced eyes, each its direction and light; the
         * other enclosed candidates (short list and grid) are light spots */
        unsigned char *used = calloc(nkeep, 1);
        for (double space = 0.2 * p.diag; used && nv < n && nv < nkeep; space *= 0.5) {
            for (uint32_t i = 0; i < nkeep && nv < n; i++) {
                int ok = !used[i];
                for (uint32_t j = 0; j < nkeep && ok; j++)
                    if (used[j] && dist3(cs[i].o, cs[j].o) < space)
                        ok = 0;
                if (!ok)
                    continue;
                used[i] = 1;
                inside_view(&p, &cs[i], cs, nenc > nkeep ? nenc : nkeep, w, h, &out[nv], &g[0],
                            &g[1]);
                nv++;
            }
        }
        free(used);
    } else {
        p.open = 1;
        nv = outside_views(&p, n, fov_deg, w, h, out, &g[0]);
    }
    free(cs);
    free(g);
    if (!nv)
        return bvh_seterr(err, errlen, BVH_EINVAL,
                          "render: no geometry is visible from any candidate eye "
                          "(%u of %u triangles are degenerate)",
                          m->degenerate, m->ntris);
    *nout = nv;
    return BVH_OK;
}
