/* test_trace_util.h - meshes, trees and the reference comparison shared by
 * the tracer tests (included by tests/test_trace*.c; static functions only). */
#ifndef TEST_TRACE_UTIL_H
#define TEST_TRACE_UTIL_H

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "build.h"
#include "bvh.h"
#include "err.h"
#include "mesh.h"
#include "testlib.h"
#include "trace.h"

/* ---- meshes ---------------------------------------------------------------- */

/* Flips triangles of a convex mesh around centre c so all face outwards. */
static inline void orient_outward(const double *v, uint32_t *idx, uint32_t nt, const double c[3])
{
    for (uint32_t t = 0; t < nt; t++) {
        const double *a = v + 3 * idx[3 * t], *b = v + 3 * idx[3 * t + 1], *d = v + 3 * idx[3 * t + 2];
        double e1[3], e2[3], n[3], g = 0;
        for (int k = 0; k < 3; k++) {
            e1[k] = b[k] - a[k];
            e2[k] = d[k] - a[k];
        }
        n[0] = e1[1] * e2[2] - e1[2] * e2[1];
        n[1] = e1[2] * e2[0] - e1[0] * e2[2];
        n[2] = e1[0] * e2[1] - e1[1] * e2[0];
        for (int k = 0; k < 3; k++)
            g += n[k] * ((a[k] + b[k] + d[k]) / 3 - c[k]);
        if (g < 0) {
            uint32_t tmp = idx[3 * t + 1];
            idx[3 * t + 1] = idx[3 * t + 2];
            idx[3 * t + 2] = tmp;
        }
    }
}

/* Closed UV sphere: nu segments, nv rings, shared vertices. */
static inline int mk_sphere(mesh_t *m, int nu, int nv, const double c[3], double r)
{
    uint32_t nverts = (uint32_t)(nu * (nv - 1) + 2), nt = (uint32_t)(2 * nu * (nv - 1));
    double *v = malloc(3 * sizeof *v * nverts);
    uint32_t *idx = malloc(3 * sizeof *idx * nt);
    uint32_t n = 0, t = 0;
    v[0] = c[0], v[1] = c[1], v[2] = c[2] + r;
    n = 1;
    for (int i = 1; i < nv; i++) {
        double th = 3.14159265358979323846 * i / nv;
        for (int j = 0; j < nu; j++) {
            double ph = 2 * 3.14159265358979323846 * j / nu;
            v[3 * n] = c[0] + r * sin(th) * cos(ph);
            v[3 * n + 1] = c[1] + r * sin(th) * sin(ph);
            v[3 * n + 2] = c[2] + r * cos(th);
            n++;
        }
    }
    uint32_t south = n++;
    v[3 * south] = c[0], v[3 * south + 1] = c[1], v[3 * south + 2] = c[2] - r;
#define RING(i, j) (1u + (uint32_t)((i) - 1) * (uint32_t)nu + (uint32_t)((j) % nu))
    for (int j = 0; j < nu; j++) {
        idx[3 * t] = 0, idx[3 * t + 1] = RING(1, j), idx[3 * t + 2] = RING(1, j + 1), t++;
        idx[3 * t] = south, idx[3 * t + 1] = RING(nv - 1, j + 1), idx[3 * t + 2] = RING(nv - 1, j), t++;
    }
    for (int i = 1; i < nv - 1; i++)
        for (int j = 0; j < nu; j++) {
            idx[3 * t] = RING(i, j), idx[3 * t + 1] = RING(i + 1, j), idx[3 * t + 2] = RING(i + 1, j + 1), t++;
            idx[3 * t] = RING(i, j), idx[3 * t + 1] = RING(i + 1, j + 1), idx[3 * t + 2] = RING(i, j + 1), t++;
        }
#undef RING
    orient_outward(v, idx, t, c);
    char err[256];
    int rc = mesh_from_doubles(v, n, idx, t, m, err, sizeof err);
    if (rc)
        fprintf(stderr, "mk_sphere: %s\n", err);
    free(v);
    free(idx);
    return rc;
}

/* Closed cube [c-h, c+h]^3, each face an n x n grid of quads, shared vertices. */
static inline int mk_cube(mesh_t *m, int n, const double c[3], double h)
{
    size_t side = (size_t)n + 1, nl = side * side * side;
    uint32_t *map = malloc(nl * sizeof *map);
    double *v = malloc(3 * sizeof *v * nl);
    uint32_t *idx = malloc(3 * sizeof *idx * (size_t)12 * n * n);
    uint32_t nv = 0, nt = 0;
    for (size_t i = 0; i < nl; i++)
        map[i] = UINT32_MAX;
    for (int face = 0; face < 6; face++) {
        int ax = face / 2, a1 = (ax + 1) % 3, a2 = (ax + 2) % 3, fixed = face % 2 ? n : 0;
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                uint32_t q[4];
                for (int k = 0; k < 4; k++) {
                    int g[3];
                    g[ax] = fixed;
                    g[a1] = i + (k == 1 || k == 2);
                    g[a2] = j + (k >= 2);
                    size_t li = ((size_t)g[0] * side + (size_t)g[1]) * side + (size_t)g[2];
                    if (map[li] == UINT32_MAX) {
                        for (int e = 0; e < 3; e++)
                            v[3 * nv + e] = c[e] - h + 2.0 * h * g[e] / n;
                        map[li] = nv++;
                    }
                    q[k] = map[li];
                }
                idx[3 * nt] = q[0], idx[3 * nt + 1] = q[1], idx[3 * nt + 2] = q[2], nt++;
                idx[3 * nt] = q[0], idx[3 * nt + 1] = q[2], idx[3 * nt + 2] = q[3], nt++;
            }
    }
    orient_outward(v, idx, nt, c);
    char err[256];
    int rc = mesh_from_doubles(v, nv, idx, nt, m, err, sizeof err);
    if (rc)
        fprintf(stderr, "mk_cube: %s\n", err);
    free(map);
    free(v);
    free(idx);
    return rc;
}

/* n random triangles of size ~sz in [-1, 1]^3 (own vertices each). */
static inline int mk_soup(mesh_t *m, uint32_t n, uint64_t seed, double sz)
{
    return test_soup_in(m, n, seed, -1, 2, sz, 0);
}

/* Open heightfield grid over [-1, 1]^2 with gentle relief, n x n quads. */
static inline int mk_grid(mesh_t *m, int n)
{
    uint32_t side = (uint32_t)n + 1, nv = side * side, nt = 2u * (uint32_t)n * (uint32_t)n, t = 0;
    double *v = malloc(3 * sizeof *v * nv);
    uint32_t *idx = malloc(3 * sizeof *idx * nt);
    for (uint32_t i = 0; i < side; i++)
        for (uint32_t j = 0; j < side; j++) {
            double x = -1 + 2.0 * i / n, y = -1 + 2.0 * j / n;
            v[3 * (i * side + j)] = x;
            v[3 * (i * side + j) + 1] = y;
            v[3 * (i * side + j) + 2] = 0.1 * sin(3 * x) * cos(2 * y);
        }
    for (uint32_t i = 0; i < (uint32_t)n; i++)
        for (uint32_t j = 0; j < (uint32_t)n; j++) {
            uint32_t a = i * side + j, b = a + side, c = b + 1, d = a + 1;
            idx[3 * t] = a, idx[3 * t + 1] = b, idx[3 * t + 2] = c, t++;
            idx[3 * t] = a, idx[3 * t + 1] = c, idx[3 * t + 2] = d, t++;
        }
    char err[256];
    int rc = mesh_from_doubles(v, nv, idx, nt, m, err, sizeof err);
    free(v);
    free(idx);
    return rc;
}

static inline int mk_tree(const mesh_t *m, bvh_builder b, uint32_t max_leaf, bvh_t *t, trace_bvh *tb)
{
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    o.builder = b;
    o.max_leaf = max_leaf;
    char err[256];
    if (bvh_build(m, &o, t, err, sizeof err)) {
        fprintf(stderr, "bvh_build: %s\n", err);
        return -1;
    }
    if (trace_bvh_build(tb, t, m, err, sizeof err)) {
        fprintf(stderr, "trace_bvh_build: %s\n", err);
        bvh_free(t);
        return -1;
    }
    return 0;
}

/* The edge-case cube of the tracer tests: [-1, 1]^3 with 4 x 4 quads per
 * face, and its binned SAH tree (leaf 1) with the traversal layouts.
 * Returns 0, or -1 with nothing allocated. */
static inline int mk_cube_tree(mesh_t *m, bvh_t *t, trace_bvh *tb)
{
    const double c[3] = {0, 0, 0};
    if (mk_cube(m, 4, c, 1.0))
        return -1;
    if (mk_tree(m, BVH_BUILD_SAH_BINNED, 1, t, tb)) {
        mesh_free(m);
        return -1;
    }
    return 0;
}

/* Half the largest extent of the mesh (mesh frame is centred). */
/* A spine of k >= 1 nodes each with two inner children (the spine's next
 * node and a pair of leaves; the last holds two pairs) over 2k + 2 random
 * soup triangles drawn from seed: the binary walks push at every spine node,
 * so its stack bound is exactly k. mirror: the spine's next node is the left
 * child (else the pair is). Node layout: spine i at 4i (i < k), its pair at
 * 4i + 1 with leaves 4i + 2, 4i + 3; the last spine node's second pair at 4k
 * with leaves 4k + 1, 4k + 2. Returns 0, or -1 with a message in err. */
static inline int mk_spine(uint32_t k, int mirror, uint64_t seed, mesh_t *m, bvh_t *t, char *err,
                           size_t errlen)
{
    uint32_t nt = 2 * k + 2;
    double *v = malloc(9 * sizeof *v * nt);
    uint32_t *idx = malloc(3 * sizeof *idx * nt);
    if (!v || !idx) {
        free(v);
        free(idx);
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory"), -1;
    }
    for (uint32_t i = 0; i < 9 * nt; i++)
        v[i] = (test_randf(&seed) - 0.5) * 4;
    for (uint32_t i = 0; i < 3 * nt; i++)
        idx[i] = i;
    int rc = mesh_from_doubles(v, 3 * nt, idx, nt, m, err, errlen);
    free(v);
    free(idx);
    if (rc)
        return -1;
    if (bvh_init(t, 2 * nt - 1, nt, err, errlen)) {
        mesh_free(m);
        return -1;
    }
    for (uint32_t i = 0; i < nt; i++)
        t->tris[i] = i;
    for (uint32_t i = 0; i <= k; i++) {
        uint32_t pair = i < k ? 4 * i + 1 : 4 * k, par = i < k ? 4 * i : 4 * (k - 1);
        if (i < k) {
            bvh_node *sp = &t->nodes[4 * i];
            sp->parent = i ? 4 * (i - 1) : BVH_NONE;
            uint32_t next = i + 1 < k ? 4 * (i + 1) : 4 * k;
            sp->left = mirror ? next : pair;
            sp->right = mirror ? pair : next;
            sp->count = 0;
        }
        bvh_node *pn = &t->nodes[pair];
        pn->parent = par;
        pn->left = pair + 1;
        pn->right = pair + 2;
        pn->count = 0;
        for (uint32_t j = 0; j < 2; j++) {
            bvh_node *lf = &t->nodes[pair + 1 + j];
            lf->parent = pair;
            lf->left = 2 * i + j;
            lf->right = BVH_NONE;
            lf->count = 1;
        }
    }
    t->nnodes = 2 * nt - 1;
    t->root = 0;
    bvh_refit_all(t, m);
    if (bvh_validate(t, m, err, errlen)) {
        bvh_free(t);
        mesh_free(m);
        return -1;
    }
    return 0;
}

static inline double mesh_scale(const mesh_t *m)
{
    double s = 0;
    for (int k = 0; k < 3; k++)
        s = fmax(s, 0.5 * (m->hi[k] - m->lo[k]));
    return s > 0 ? s : 1;
}

static inline const float *tri_vert(const mesh_t *m, uint32_t tri, int j)
{
    return m->pos + 3 * (size_t)m->idx[3 * (size_t)tri + (size_t)j];
}

/* ---- comparing the tracers ------------------------------------------------- */

typedef struct cmp_stats {
    uint64_t rays, hits, ref_hits, ties, grazes;
    char msg[512];
} cmp_stats;

static inline int same_hit(const trace_hit *a, const trace_hit *b)
{
    return a->tri == b->tri && memcmp(&a->t, &b->t, sizeof a->t) == 0 && a->u == b->u &&
           a->v == b->v;
}

/* The reference on one triangle, with tolerances that follow the
 * conditioning. Float rounding moves the triangle relative to the ray by up
 * to about eps = 2^-19 * (largest coordinate involved). Seen along the ray
 * (vertices projected onto the plane perpendicular to d, heights h_j of the
 * projected triangle), that moves the crossing point by eps, so a barycentric
 * b_j by eps / h_j and t by eps * sum_j |z_j - t| / h_j (z_j: the vertices'
 * t along the ray). margin = min_j b_j h_j / eps (>= -1: inside to within
 * eps; <= 1: within eps of the boundary); tolt = 1e-5 t + 2 eps (1/|d| +
 * sum_j |z_j - t| / h_j). Returns 0 when degenerate or parallel. */
static inline int ref_tri_tol(const mesh_t *m, uint32_t tri, const double o[3], const double d[3],
                       double *t, double *margin, double *tolt)
{
    double b[3];
    if (!trace_ref_tri(m, tri, o, d, t, b))
        return 0;
    double mag = 0, dd = 0, q[3][3], z[3];
    for (int k = 0; k < 3; k++) {
        mag = fmax(mag, fmax(fabs(o[k]), fabs(o[k] + *t * d[k])));
        dd += d[k] * d[k];
    }
    for (int j = 0; j < 3; j++) {
        const float *v = m->pos + 3 * (size_t)m->idx[3 * (size_t)tri + (size_t)j];
        double w[3], wd = 0;
        for (int k = 0; k < 3; k++) {
            mag = fmax(mag, fabs((double)v[k]));
            w[k] = (double)v[k] - o[k];
            wd += w[k] * d[k];
        }
        z[j] = wd / dd;
        for (int k = 0; k < 3; k++)
            q[j][k] = w[k] - z[j] * d[k];
    }
    double e1[3], e2[3], n[3];
    for (int k = 0; k < 3; k++) {
        e1[k] = q[1][k] - q[0][k];
        e2[k] = q[2][k] - q[0][k];
    }
    n[0] = e1[1] * e2[2] - e1[2] * e2[1];
    n[1] = e1[2] * e2[0] - e1[0] * e2[2];
    n[2] = e1[0] * e2[1] - e1[1] * e2[0];
    double a2 = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]); /* twice the projected area */
    double eps = ldexp(mag, -19), cond = 0;
    *margin = INFINITY;
    for (int j = 0; j < 3; j++) {
        const double *qa = q[(j + 1) % 3], *qb = q[(j + 2) % 3];
        double el = sqrt((qa[0] - qb[0]) * (qa[0] - qb[0]) + (qa[1] - qb[1]) * (qa[1] - qb[1]) +
                         (qa[2] - qb[2]) * (qa[2] - qb[2]));
        double h = el > 0 ? a2 / el : 0;
        double mj = b[j] * h / eps;
        *margin = mj < *margin ? mj : *margin;
        cond += h > 0 ? fabs(z[j] - *t) / h : INFINITY;
    }
    *tolt = 1e-5 * fabs(*t) + 2 * eps * (1 / sqrt(dd) + cond);
    return 1;
}

/* Checks one ray: all tracers bit-identical, any-hit consistent, and the hit
 * matching the brute-force double reference within tolerance. Returns 0, or
 * -1 with cs->msg. */
static inline int check_ray(const mesh_t *m, const trace_bvh *tb, const trace_ray *r, double scale,
                     cmp_stats *cs)
{
    (void)scale;
    trace_hit h2, h4, h8, hf, hs, o2, o4, o8, os;
    int r2 = trace_closest(tb, r, &h2, NULL);
    int r4 = trace_closest_bvh4(tb, r, &h4, NULL);
    int r8 = trace_closest_bvh8(tb, r, &h8, NULL); /* the 4-wide again without AVX2 */
    int rf = trace_closest4(tb, r, &hf, NULL);     /* the fast path: one of the two */
    int rs = trace_closest_stackless(tb, r, &hs, NULL);
    int a2 = trace_occluded(tb, r, &o2, NULL);
    int a4 = trace_occluded_bvh4(tb, r, &o4, NULL);
    int a8 = trace_occluded_bvh8(tb, r, &o8, NULL);
    int af = trace_occluded4(tb, r, NULL, NULL);
    int as = trace_occluded_stackless(tb, r, &os, NULL);
    cs->rays++;
    if (!same_hit(&h2, &h4) || !same_hit(&h2, &h8) || !same_hit(&h2, &hf) ||
        !same_hit(&h2, &hs) || r2 != r4 || r2 != r8 || r2 != rf || r2 != rs) {
        snprintf(cs->msg, sizeof cs->msg,
                 "tracers differ: binary %u t=%.9g, 4-wide %u t=%.9g, 8-wide %u t=%.9g, "
                 "stackless %u t=%.9g", h2.tri, h2.t, h4.tri, h4.t, h8.tri, h8.t, hs.tri, hs.t);
        return -1;
    }
    if (a2 != r2 || a4 != r2 || a8 != r2 || af != r2 || as != r2) {
        snprintf(cs->msg, sizeof cs->msg, "any-hit %d/%d/%d/%d/%d but closest %d", a2, a4, a8,
                 af, as, r2);
        return -1;
    }
    if (r2 != (h2.tri != UINT32_MAX) || (!r2 && !isinf(h2.t))) {
        snprintf(cs->msg, sizeof cs->msg, "inconsistent miss record");
        return -1;
    }
    double o[3], d[3], dl = 0;
    for (int k = 0; k < 3; k++) {
        o[k] = r->o[k];
        d[k] = r->d[k];
        dl += d[k] * d[k];
    }
    int valid = dl > 0 && isfinite(dl) && r->tmax >= 0;
    for (int k = 0; k < 3; k++)
        valid = valid && isfinite(o[k]);
    if (!valid) {
        if (r2) {
            snprintf(cs->msg, sizeof cs->msg, "invalid ray hit triangle %u", h2.tri);
            return -1;
        }
        return 0;
    }
    trace_ref_hit ref;
    int rr = trace_ref_closest(m, o, d, r->tmax, &ref);
    cs->hits += (uint64_t)r2;
    cs->ref_hits += (uint64_t)rr;
    double tx = 0, mx = 0, tolx = 0, tr = 0, mr = INFINITY, tolr = 0;
    if (r2 && (!ref_tri_tol(m, h2.tri, o, d, &tx, &mx, &tolx) || mx < -1 ||
               fabs(tx - h2.t) > tolx)) {
        snprintf(cs->msg, sizeof cs->msg,
                 "hit triangle %u at t=%.9g (u %g v %g) that the reference does not cross there "
                 "(t %.9g margin %.3g tol %.3g)",
                 h2.tri, h2.t, h2.u, h2.v, tx, mx, tolx);
        return -1;
    }
    if (r2 && h2.t > r->tmax) {
        snprintf(cs->msg, sizeof cs->msg, "hit at t=%.9g beyond tmax %.9g", h2.t, r->tmax);
        return -1;
    }
    if (rr)
        ref_tri_tol(m, ref.tri, o, d, &tr, &mr, &tolr);
    int ref_edge = rr && mr <= 1; /* the reference's hit is within eps of a boundary */
    if (rr && !r2) {
        if (ref_edge) { /* an open boundary: float and double may disagree */
            cs->grazes++;
            return 0;
        }
        snprintf(cs->msg, sizeof cs->msg,
                 "miss where the reference hits triangle %u at t=%.9g (b %.3g %.3g %.3g, margin %.3g)",
                 ref.tri, ref.t, ref.b[0], ref.b[1], ref.b[2], mr);
        return -1;
    }
    if (!rr || !r2) {
        cs->grazes += (uint64_t)r2; /* a boundary hit the reference rounded away */
        return 0;
    }
    if (h2.tri != ref.tri)
        cs->ties++;
    if (h2.t > ref.t + fmax(tolx, tolr) && !ref_edge) {
        snprintf(cs->msg, sizeof cs->msg, "hit triangle %u at t=%.9g, reference %u at t=%.9g",
                 h2.tri, h2.t, ref.tri, ref.t);
        return -1;
    }
    return 0;
}

/* A random unit vector. */
static inline void rand_dir(uint64_t *s, double d[3])
{
    for (;;) {
        double l = 0;
        for (int k = 0; k < 3; k++) {
            d[k] = 2 * test_randf(s) - 1;
            l += d[k] * d[k];
        }
        if (l > 1e-4 && l <= 1) {
            l = sqrt(l);
            for (int k = 0; k < 3; k++)
                d[k] /= l;
            return;
        }
    }
}

/* Mixed random rays for a mesh of half-extent sc (mesh frame): free rays,
 * rays aimed at points inside triangles, at vertices and at edge points, some
 * with a finite tmax. */
static inline void rand_ray(const mesh_t *m, uint64_t *s, double sc, trace_ray *r)
{
    int kind = (int)(test_rand(s) % 4);
    double dir[3];
    if (kind == 0) {
        rand_dir(s, dir);
        for (int k = 0; k < 3; k++) {
            r->o[k] = (float)(sc * (4 * test_randf(s) - 2));
            r->d[k] = (float)dir[k];
        }
        r->tmax = INFINITY;
        return;
    }
    uint32_t tri = (uint32_t)(test_rand(s) % m->ntris);
    const float *a = tri_vert(m, tri, 0), *b = tri_vert(m, tri, 1), *c = tri_vert(m, tri, 2);
    float p[3];
    double u = test_randf(s), v = test_randf(s);
    if (u + v > 1)
        u = 1 - u, v = 1 - v;
    if (kind == 2)
        u = v = 0; /* a vertex */
    if (kind == 3)
        v = 0;     /* a point on an edge */
    for (int k = 0; k < 3; k++)
        p[k] = kind == 2 ? a[k] : (float)(a[k] + u * (b[k] - a[k]) + v * (c[k] - a[k]));
    rand_dir(s, dir);
    for (int k = 0; k < 3; k++) {
        r->o[k] = (float)(p[k] - 3 * sc * dir[k]);
        r->d[k] = p[k] - r->o[k];
    }
    r->tmax = test_rand(s) % 4 == 0 ? (float)(2 * test_randf(s)) : INFINITY;
}

/* check_ray on n random rays (rand_ray from seed) through tb; stops at the
 * first disagreement and returns non-zero with cs->msg filled. */
static inline int check_rand_rays(const mesh_t *m, const trace_bvh *tb, uint64_t seed, uint32_t n,
                                  cmp_stats *cs)
{
    double sc = mesh_scale(m);
    for (uint32_t i = 0; i < n; i++) {
        trace_ray r;
        rand_ray(m, &seed, sc, &r);
        if (check_ray(m, tb, &r, sc, cs))
            return 1;
    }
    return 0;
}

#endif
