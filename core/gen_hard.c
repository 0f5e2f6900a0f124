/* gen_hard.c - the hard scene kinds of DESIGN.md section 5, modelled on the
 * hard_*.obj scenes of ../shared/scenes (see its README) and scaled to the
 * requested triangle count: far_offset, degenerate_mix, slivers, coplanar,
 * duplicates, multiscale. Helpers come from gen.c. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "err.h"
#include "gen.h"

#include "gen_internal.h"

/* round(x * share) for a share of the requested count. */
static uint32_t part(uint32_t tris, double share) { return (uint32_t)floor(tris * share + 0.5); }

static double uniform(uint64_t *s, double a, double b) { return a + (b - a) * gen_randf(s); }

/* 10^uniform(lo, hi): log-uniform sizes. */
static double log_uniform(uint64_t *s, double lo_exp, double hi_exp)
{
    return pow(10.0, uniform(s, lo_exp, hi_exp));
}

/* Appends a triangle with its own three vertices: centre c, vertices at
 * c + size * (uniform in [-1,1]^3), each coordinate passed through q. */
static void random_tri(gen_mesh *g, const double c[3], double size, uint64_t *s,
                       double (*q)(double))
{
    uint32_t v[3];
    for (int i = 0; i < 3; i++) {
        double p[3];
        for (int k = 0; k < 3; k++)
            p[k] = q(c[k] + size * uniform(s, -1, 1));
        v[i] = gen_vert(g, p[0], p[1], p[2]);
    }
    gen_tri(g, v[0], v[1], v[2]);
}

static double as_is(double x) { return x; }

/* Multiples of 2^-20: with |x| < 2^10 such a value plus an integer offset
 * below 2^24 is exact in double. */
static double q20(double x) { return floor(x * 1048576.0 + 0.5) / 1048576.0; }

/* Six decimals, as in hard_diagonal_slivers.obj. */
static double q6(double x) { return floor(x * 1e6 + 0.5) / 1e6; }

/* Shuffles the triangle order (Fisher-Yates). */
static void shuffle_tris(gen_mesh *g, uint64_t *s)
{
    for (uint32_t i = g->ntris; i > 1; i--) {
        uint32_t j = (uint32_t)(gen_rand(s) % i);
        uint32_t *a = g->idx + 3 * (size_t)(i - 1), *b = g->idx + 3 * (size_t)j, t[3];
        memcpy(t, a, sizeof t);
        memcpy(a, b, sizeof t);
        memcpy(b, t, sizeof t);
    }
}

/* ---- far_offset ---- */

/* Like hard_far_offset.obj: 8 closed cube-spheres (standing in for the bunny
 * copies; diameters 0.5, 1, 2 .. 64) with ~79 % of the triangles, plus small
 * random triangles (edge 0.01 .. 1, log-uniform) in a 200-unit cube, all
 * offset by (1e7, -1e7, 1e7). Local coordinates are multiples of 2^-20, so
 * every coordinate is exact in double (and in the OBJ text); in float, whose
 * spacing at 1e7 is 1, almost all detail would be lost without a mesh frame. */
int gen_far_offset(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen)
{
    static const double off[3] = {1e7, -1e7, 1e7};
    uint32_t inst_tris = part(tris, 29392.0 / 37392.0);
    uint32_t ninst = inst_tris / 12 < 8 ? inst_tris / 12 : 8;
    /* Rounded down, so the instances never take more than their share. */
    uint32_t n = ninst ? (uint32_t)floor(sqrt(inst_tris / ninst / 12.0)) : 1;
    if (n < 1)
        n = 1;
    uint64_t in_inst = (uint64_t)ninst * 12 * n * n;
    uint32_t nrand = in_inst < tris ? tris - (uint32_t)in_inst : 0;
    int rc = gen_alloc(g, ninst * gen_closed_verts(n) + 3ull * nrand, in_inst + nrand, err,
                       errlen);
    if (rc)
        return rc;
    for (uint32_t i = 0; i < ninst; i++) {
        double size = 0.5 * (double)(1u << i), c[3];
        for (int k = 0; k < 3; k++)
            c[k] = uniform(&seed, -100 + size, 100 - size);
        uint32_t first = g->nverts;
        gen_closed_box(g, n, 1, c, size, &seed);
        for (uint32_t v = first; v < g->nverts; v++)
            for (int k = 0; k < 3; k++)
                g->v[3 * (size_t)v + k] = q20(g->v[3 * (size_t)v + k]);
    }
    for (uint32_t t = 0; t < nrand; t++) {
        double c[3], edge = log_uniform(&seed, -2, 0);
        for (int k = 0; k < 3; k++)
            c[k] = uniform(&seed, -100, 100);
        random_tri(g, c, 0.5 * edge, &seed, q20);
    }
    for (uint32_t v = 0; v < g->nverts; v++)
        for (int k = 0; k < 3; k++)
            g->v[3 * (size_t)v + k] += off[k];
    return 0;
}

/* ---- degenerate_mix ---- */

/* A random point on the 1/2048 grid with |x|, |y| <= 48, |z| <= 1. */
static void grid_point(uint64_t *s, double p[3])
{
    p[0] = (double)((int64_t)(gen_rand(s) % (96 * 2048 + 1)) - 48 * 2048) / 2048.0;
    p[1] = (double)((int64_t)(gen_rand(s) % (96 * 2048 + 1)) - 48 * 2048) / 2048.0;
    p[2] = (double)((int64_t)(gen_rand(s) % (2 * 2048 + 1)) - 2048) / 2048.0;
}

/* A non-zero step on the 1/1024 grid, |components| <= 2. */
static void grid_step(uint64_t *s, double d[3])
{
    do {
        for (int k = 0; k < 3; k++)
            d[k] = (double)((int64_t)(gen_rand(s) % 4097) - 2048) / 1024.0;
    } while (d[0] == 0 && d[1] == 0 && d[2] == 0);
}

/* Like hard_degenerate_mix.obj: a heightfield of good triangles (62.5 %),
 * zero-area triangles (34.4 %: repeated index a a b 3/11, a a a 1/11,
 * distinct vertices at one position 2/11, two coincident vertices 1/11,
 * three distinct collinear points 3/11, an edge's midpoint 1/11) and
 * near-degenerate needles (the rest, ~3 %: apex lifted by 2^-14 off a
 * segment of length ~1..3), in shuffled order. 32000 requested gives exactly
 * the file's 20000 / 11000 / 1000. Every coordinate is a multiple of 2^-14
 * with magnitude < 64, so after mesh_from_doubles (centre subtracted, then
 * float) all of them stay exact: the zero-area triangles are exactly the
 * 11/32 and nothing else has zero area. */
int gen_degenerate_mix(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen)
{
    uint32_t good_want = part(tris, 20000.0 / 32000.0);
    uint32_t nx = (uint32_t)floor(sqrt(good_want / 2.0) + 0.5);
    if (nx < 1)
        nx = 1;
    uint32_t ny = (uint32_t)floor(good_want / 2.0 / nx + 0.5);
    if (ny < 1)
        ny = 1;
    uint64_t good = 2ull * nx * ny;
    uint32_t zero = part(tris, 11000.0 / 32000.0);
    uint32_t k_aab = part(zero, 3.0 / 11), k_aaa = part(zero, 1.0 / 11),
             k_same = part(zero, 2.0 / 11), k_two = part(zero, 1.0 / 11),
             k_col = part(zero, 3.0 / 11);
    if (k_aab + k_aaa + k_same + k_two + k_col > zero) /* rounding: trim the largest */
        k_col = zero - k_aab - k_aaa - k_same - k_two;
    uint32_t k_mid = zero - k_aab - k_aaa - k_same - k_two - k_col;
    uint32_t near = good + zero < tris ? tris - (uint32_t)good - zero : 0;
    uint64_t nv = (uint64_t)(nx + 1) * (ny + 1) + 3ull * (k_same + k_two + k_col + k_mid + near);
    int rc = gen_alloc(g, nv, good + zero + near, err, errlen);
    if (rc)
        return rc;

    /* Heightfield over [-50, 50]^2, cell corners and heights on the 1/2048
     * grid (heights in [-1, 1], so no cell is flat in its projection). */
    for (uint32_t j = 0; j <= ny; j++)
        for (uint32_t i = 0; i <= nx; i++) {
            double x = -50.0 + floor((double)i * 100.0 * 2048.0 / nx) / 2048.0;
            double y = -50.0 + floor((double)j * 100.0 * 2048.0 / ny) / 2048.0;
            double z = (double)((int64_t)(gen_rand(&seed) % 4097) - 2048) / 2048.0;
            gen_vert(g, x, y, z);
        }
    for (uint32_t j = 0; j < ny; j++)
        for (uint32_t i = 0; i < nx; i++) {
            uint32_t a = j * (nx + 1) + i, b = a + 1, c = a + nx + 2, d = a + nx + 1;
            gen_tri(g, a, b, c);
            gen_tri(g, a, c, d);
        }
    uint32_t ngrid = (nx + 1) * (ny + 1);
    for (uint32_t t = 0; t < k_aab; t++) {
        uint32_t a = (uint32_t)(gen_rand(&seed) % ngrid), b = (uint32_t)(gen_rand(&seed) % ngrid);
        switch (t % 3) {
        case 0: gen_tri(g, a, a, b); break;
        case 1: gen_tri(g, a, b, a); break;
        default: gen_tri(g, b, a, a); break;
        }
    }
    for (uint32_t t = 0; t < k_aaa; t++) {
        uint32_t a = (uint32_t)(gen_rand(&seed) % ngrid);
        gen_tri(g, a, a, a);
    }
    for (uint32_t t = 0; t < k_same; t++) {
        double p[3];
        grid_point(&seed, p);
        uint32_t a = gen_vert(g, p[0], p[1], p[2]);
        uint32_t b = gen_vert(g, p[0], p[1], p[2]);
        uint32_t c = gen_vert(g, p[0], p[1], p[2]);
        gen_tri(g, a, b, c);
    }
    for (uint32_t t = 0; t < k_two; t++) {
        double p[3], d[3];
        grid_point(&seed, p);
        grid_step(&seed, d);
        uint32_t a = gen_vert(g, p[0], p[1], p[2]);
        uint32_t b = gen_vert(g, p[0], p[1], p[2]);
        uint32_t c = gen_vert(g, p[0] + d[0], p[1] + d[1], p[2] + d[2]);
        if (t % 2)
            gen_tri(g, a, c, b);
        else
            gen_tri(g, a, b, c);
    }
    for (uint32_t t = 0; t < k_col; t++) {
        static const double mult[3] = {2.0, 3.0, -1.0};
        double p[3], d[3], m = mult[t % 3];
        grid_point(&seed, p);
        grid_step(&seed, d);
        uint32_t a = gen_vert(g, p[0], p[1], p[2]);
        uint32_t b = gen_vert(g, p[0] + d[0], p[1] + d[1], p[2] + d[2]);
        uint32_t c = gen_vert(g, p[0] + m * d[0], p[1] + m * d[1], p[2] + m * d[2]);
        gen_tri(g, a, b, c);
    }
    for (uint32_t t = 0; t < k_mid; t++) {
        double p[3], d[3];
        grid_point(&seed, p);
        grid_step(&seed, d);
        uint32_t a = gen_vert(g, p[0], p[1], p[2]);
        uint32_t b = gen_vert(g, p[0] + d[0], p[1] + d[1], p[2] + d[2]);
        uint32_t m = gen_vert(g, p[0] + 0.5 * d[0], p[1] + 0.5 * d[1], p[2] + 0.5 * d[2]);
        gen_tri(g, a, m, b);
    }
    for (uint32_t t = 0; t < near; t++) {
        double p[3], d[3];
        grid_point(&seed, p);
        do /* a horizontal segment, so a vertical lift leaves the line */
            grid_step(&seed, d);
        while (d[0] == 0 && d[1] == 0);
        uint32_t a = gen_vert(g, p[0], p[1], p[2]);
        uint32_t b = gen_vert(g, p[0] + d[0], p[1] + d[1], p[2]);
        uint32_t c = gen_vert(g, p[0] + 0.5 * d[0], p[1] + 0.5 * d[1], p[2] + 0x1p-14);
        gen_tri(g, a, b, c);
    }
    shuffle_tris(g, &seed);
    return 0;
}

/* ---- slivers ---- */

/* Like hard_diagonal_slivers.obj: long thin triangles that start in a corner
 * region of the cube [0,100]^3 and run along one of its 4 main diagonals
 * (either way, with noise): length 60..175, apex 1e-4..1e-1 off the axis
 * (log-uniform), so each has a huge, almost empty box. Six decimals. */
int gen_slivers(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen)
{
    int rc = gen_alloc(g, 3ull * tris, tris, err, errlen);
    if (rc)
        return rc;
    for (uint32_t t = 0; t < tris; t++) {
        unsigned corner = (unsigned)(gen_rand(&seed) % 8);
        double a[3], dir[3], len2 = 0;
        for (int k = 0; k < 3; k++) {
            int hi = (corner >> k) & 1;
            a[k] = hi ? 100 - uniform(&seed, 0, 20) : uniform(&seed, 0, 20);
            dir[k] = (hi ? -1.0 : 1.0) + uniform(&seed, -0.15, 0.15);
            len2 += dir[k] * dir[k];
        }
        double len = uniform(&seed, 60, 175), inv = 1.0 / sqrt(len2);
        for (int k = 0; k < 3; k++)
            dir[k] *= inv;
        /* A unit vector perpendicular to dir: dir x (random), normalized. */
        double r[3], perp[3], pl = 0;
        do {
            for (int k = 0; k < 3; k++)
                r[k] = uniform(&seed, -1, 1);
            perp[0] = dir[1] * r[2] - dir[2] * r[1];
            perp[1] = dir[2] * r[0] - dir[0] * r[2];
            perp[2] = dir[0] * r[1] - dir[1] * r[0];
            pl = sqrt(perp[0] * perp[0] + perp[1] * perp[1] + perp[2] * perp[2]);
        } while (pl < 1e-3);
        double w = log_uniform(&seed, -4, -1), at = uniform(&seed, 0.05, 0.95);
        uint32_t v0 = gen_vert(g, q6(a[0]), q6(a[1]), q6(a[2]));
        uint32_t v1 = gen_vert(g, q6(a[0] + len * dir[0]), q6(a[1] + len * dir[1]),
                               q6(a[2] + len * dir[2]));
        double c[3];
        for (int k = 0; k < 3; k++)
            c[k] = q6(a[k] + at * len * dir[k] + w * perp[k] / pl);
        uint32_t v2 = gen_vert(g, c[0], c[1], c[2]);
        gen_tri(g, v0, v1, v2);
    }
    return 0;
}

/* ---- coplanar ---- */

/* Like hard_coplanar_z0.obj: everything exactly in z = 0; a grid over
 * [0,100]^2 with shared vertices (~77 %) plus random triangles overlapping it
 * (vertices within +-(0.05..40, log-uniform) of a centre in [0,100]^2). */
int gen_coplanar(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen)
{
    uint32_t grid_want = part(tris, 20000.0 / 26000.0);
    uint32_t n = (uint32_t)floor(sqrt(grid_want / 2.0) + 0.5);
    uint64_t ngrid = n ? 2ull * n * n : 0;
    uint32_t nrand = ngrid < tris ? tris - (uint32_t)ngrid : 0;
    int rc = gen_alloc(g, (n ? (uint64_t)(n + 1) * (n + 1) : 0) + 3ull * nrand, ngrid + nrand,
                       err, errlen);
    if (rc)
        return rc;
    if (n) {
        for (uint32_t j = 0; j <= n; j++)
            for (uint32_t i = 0; i <= n; i++)
                gen_vert(g, 100.0 * i / n, 100.0 * j / n, 0.0);
        for (uint32_t j = 0; j < n; j++)
            for (uint32_t i = 0; i < n; i++) {
                uint32_t a = j * (n + 1) + i, b = a + 1, c = a + n + 2, d = a + n + 1;
                gen_tri(g, a, b, c);
                gen_tri(g, a, c, d);
            }
    }
    for (uint32_t t = 0; t < nrand; t++) {
        double cx = uniform(&seed, 0, 100), cy = uniform(&seed, 0, 100);
        double r = log_uniform(&seed, log10(0.05), log10(40.0));
        uint32_t v[3];
        for (int i = 0; i < 3; i++)
            v[i] = gen_vert(g, cx + r * uniform(&seed, -1, 1), cy + r * uniform(&seed, -1, 1), 0.0);
        gen_tri(g, v[0], v[1], v[2]);
    }
    return 0;
}

/* ---- duplicates ---- */

/* Like hard_duplicate_10k.obj: T1 = (0,0,0),(1,0,0),(0,1,0) written once and
 * referenced by ~90.5 % of the triangles (the same indices each time); T2
 * repeated ~9 % of the time with its own identical vertices each time; the
 * rest (~0.5 %, at least one) random triangles nearby. */
int gen_duplicates(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen)
{
    uint32_t n2 = part(tris, 1000.0 / 11050.0), n3 = part(tris, 50.0 / 11050.0);
    if (n3 < 1 && tris >= 2)
        n3 = 1;
    if (n2 + n3 >= tris)
        n2 = tris - n3 > 0 ? tris - n3 - 1 : 0;
    uint32_t n1 = tris - n2 - n3;
    int rc = gen_alloc(g, 3 + 3ull * n2 + 3ull * n3, tris, err, errlen);
    if (rc)
        return rc;
    uint32_t a = gen_vert(g, 0, 0, 0), b = gen_vert(g, 1, 0, 0), c = gen_vert(g, 0, 1, 0);
    for (uint32_t t = 0; t < n1; t++)
        gen_tri(g, a, b, c);
    for (uint32_t t = 0; t < n2; t++) {
        uint32_t x = gen_vert(g, 0.25, 0.5, 0.75);
        uint32_t y = gen_vert(g, 2, 0.5, 0.75);
        uint32_t z = gen_vert(g, 0.25, 2.5, 1.5);
        gen_tri(g, x, y, z);
    }
    for (uint32_t t = 0; t < n3; t++) {
        double ctr[3];
        for (int k = 0; k < 3; k++)
            ctr[k] = uniform(&seed, -2, 4);
        random_tri(g, ctr, uniform(&seed, 0.05, 1.0), &seed, as_is);
    }
    return 0;
}

/* ---- multiscale ---- */

/* Like hard_multiscale.obj: sizes 1e-6 .. 1e3 in one scene. ~75 %
 * 'clustered' triangles of size s = m * 10^e (m in [1,10), e in -6..2)
 * within ~4 s of the origin; ~25 % 'dust' of size 1e-6..1e-2 scattered over
 * [-1000,1000]^3; ~0.1 % (at least one for 3+ triangles) huge triangles with
 * every coordinate within +-(1000..2000). */
int gen_multiscale(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen)
{
    uint32_t huge = part(tris, 12.0 / 12012.0), dust = part(tris, 3000.0 / 12012.0);
    if (huge < 1 && tris >= 3)
        huge = 1;
    if (huge + dust > tris)
        dust = tris - huge;
    uint32_t clustered = tris - huge - dust;
    int rc = gen_alloc(g, 3ull * tris, tris, err, errlen);
    if (rc)
        return rc;
    for (uint32_t t = 0; t < clustered; t++) {
        double s = uniform(&seed, 1, 10) * pow(10.0, (double)((int)(gen_rand(&seed) % 9) - 6));
        double c[3];
        for (int k = 0; k < 3; k++)
            c[k] = uniform(&seed, -4 * s, 4 * s);
        random_tri(g, c, 0.5 * s, &seed, as_is);
    }
    for (uint32_t t = 0; t < dust; t++) {
        double s = log_uniform(&seed, -6, -2), c[3];
        for (int k = 0; k < 3; k++)
            c[k] = uniform(&seed, -1000, 1000);
        random_tri(g, c, 0.5 * s, &seed, as_is);
    }
    for (uint32_t t = 0; t < huge; t++) {
        uint32_t v[3];
        for (int i = 0; i < 3; i++) {
            double p[3];
            for (int k = 0; k < 3; k++)
                p[k] = (gen_rand(&seed) & 1 ? 1 : -1) * uniform(&seed, 1000, 2000);
            v[i] = gen_vert(g, p[0], p[1], p[2]);
        }
        gen_tri(g, v[0], v[1], v[2]);
    }
    return 0;
}
