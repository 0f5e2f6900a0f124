/* mesh.c - the mesh type: building it from doubles (directly or through the
 * loaders' chunked accumulator), the mesh frame, degeneracy, small queries. */
#include "mesh.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/mman.h>

#include "err.h"
#include "mesh_internal.h"

/* ---- names ---------------------------------------------------------------- */

static const char *const mesh_fmt_names[] = {"auto", "obj", "ply", "stl", "off"};

int mesh_format_parse(const char *name, mesh_format *out)
{
    if (!name)
        return -1;
    for (int i = 0; i < 5; i++)
        if (strcasecmp(name, mesh_fmt_names[i]) == 0) {
            if (out)
                *out = (mesh_format)i;
            return 0;
        }
    return -1;
}

const char *mesh_format_name(mesh_format f)
{
    return (unsigned)f < 5u ? mesh_fmt_names[f] : "unknown";
}

/* ---- limits, frame, degeneracy ------------------------------------------- */

void mesh_limits_get(const mesh_limits *lim, uint64_t *max_v, uint64_t *max_t)
{
    uint64_t v = lim ? lim->max_vertices : 0, t = lim ? lim->max_triangles : 0;
    *max_v = v == 0 || v > MESH_HARD_LIMIT ? MESH_HARD_LIMIT : v;
    *max_t = t == 0 || t > MESH_HARD_LIMIT ? MESH_HARD_LIMIT : t;
}

const char *mesh_coord_problem(double x)
{
    if (isnan(x))
        return "is NaN";
    if (isinf(x))
        return "is infinite";
    return "exceeds the largest accepted magnitude 1e18";
}

void mesh_set_frame(mesh_t *out, const double lo[3], const double hi[3])
{
    for (int k = 0; k < 3; k++) {
        out->lo[k] = lo[k];
        out->hi[k] = hi[k];
        out->offset[k] = 0.5 * (lo[k] + hi[k]);
    }
}

int mesh_alloc(mesh_t *out, uint32_t nv, uint32_t nt)
{
    memset(out, 0, sizeof *out);
    out->pos = malloc((size_t)nv * 3 * sizeof(float) + 1);
    out->idx = malloc((size_t)nt * 3 * sizeof(uint32_t) + 1);
    if (!out->pos || !out->idx) {
        free(out->pos);
        free(out->idx);
        memset(out, 0, sizeof *out);
        return BVH_ENOMEM;
    }
    out->nverts = nv;
    out->ntris = nt;
    return 0;
}

/* a*b == c*d exactly (the products of doubles are compared with their
 * rounding errors, which fma gives exactly; only reached when the rounded
 * products agree, i.e. for (near-)degenerate triangles). */
static int mesh_same_product(double a, double b, double c, double d)
{
    double p = a * b, q = c * d;
    if (p != q)
        return 0;
    return fma(a, b, -p) == fma(c, d, -q);
}

/* Zero area: the cross product of the edges b-a and c-a is exactly zero.
 * The edges are taken in double from the stored floats (exact unless the
 * three floats' exponents differ by more than 29). */
static int mesh_zero_area(const float *a, const float *b, const float *c)
{
    double e1[3], e2[3];
    for (int k = 0; k < 3; k++) {
        e1[k] = (double)b[k] - (double)a[k];
        e2[k] = (double)c[k] - (double)a[k];
    }
    return mesh_same_product(e1[1], e2[2], e1[2], e2[1]) &&
           mesh_same_product(e1[2], e2[0], e1[0], e2[2]) &&
           mesh_same_product(e1[0], e2[1], e1[1], e2[0]);
}

int mesh_tri_degenerate(const mesh_t *m, uint32_t t)
{
    const uint32_t *i = m->idx + 3 * (size_t)t;
    if (i[0] == i[1] || i[1] == i[2] || i[0] == i[2])
        return 1;
    return mesh_zero_area(m->pos + 3 * (size_t)i[0], m->pos + 3 * (size_t)i[1],
                          m->pos + 3 * (size_t)i[2]);
}

void mesh_count_degenerate(mesh_t *m)
{
    const float *P = m->pos;
    const uint32_t *I = m->idx;
    uint32_t n = 0;
    for (size_t t = 0; t < m->ntris; t++) {
        uint32_t i0 = I[3 * t], i1 = I[3 * t + 1], i2 = I[3 * t + 2];
        if (i0 == i1 || i1 == i2 || i0 == i2) {
            n++;
            continue;
        }
        const float *a = P + 3 * (size_t)i0, *b = P + 3 * (size_t)i1, *c = P + 3 * (size_t)i2;
        double ax = a[0], ay = a[1], az = a[2];
        double ux = b[0] - ax, uy = b[1] - ay, uz = b[2] - az;
        double vx = c[0] - ax, vy = c[1] - ay, vz = c[2] - az;
        /* rounded products differ -> certainly not zero; else decide exactly */
        if (uy * vz == uz * vy && uz * vx == ux * vz && ux * vy == uy * vx)
            n += (uint32_t)mesh_zero_area(a, b, c);
    }
    m->degenerate = n;
}

void mesh_tri_bounds(const mesh_t *m, uint32_t t, float lo[3], float hi[3])
{
    const uint32_t *i = m->idx + 3 * (size_t)t;
    const float *a = m->pos + 3 * (size_t)i[0], *b = m->pos + 3 * (size_t)i[1],
                *c = m->pos + 3 * (size_t)i[2];
    for (int k = 0; k < 3; k++) {
        float l = a[k] < b[k] ? a[k] : b[k], h = a[k] > b[k] ? a[k] : b[k];
        lo[k] = c[k] < l ? c[k] : l;
        hi[k] = c[k] > h ? c[k] : h;
    }
}

size_t mesh_bytes(const mesh_t *m)
{
    return (size_t)m->nverts * 3 * sizeof(float) + (size_t)m->ntris * 3 * sizeof(uint32_t);
}

void mesh_free(mesh_t *m)
{
    if (!m)
        return;
    free(m->pos);
    free(m->idx);
    memset(m, 0, sizeof *m);
}

/* ---- from doubles ---------------------------------------------------------- */

int mesh_from_doubles(const double *v, uint32_t nverts, const uint32_t *idx, uint32_t ntris,
                      mesh_t *out, char *err, size_t errlen)
{
    if (!out)
        return bvh_seterr(err, errlen, BVH_EINVAL, "mesh_from_doubles: no output");
    memset(out, 0, sizeof *out);
    if (ntris == 0 || (ntris && !idx))
        return bvh_seterr(err, errlen, BVH_EINVAL, "mesh has no triangles");
    if (nverts == 0 || !v)
        return bvh_seterr(err, errlen, BVH_EINVAL, "mesh has no vertices");
    if (nverts > MESH_HARD_LIMIT || ntris > MESH_HARD_LIMIT)
        return bvh_seterr(err, errlen, BVH_ELIMIT,
                          "mesh has %u vertices and %u triangles; the limit is %llu", nverts,
                          ntris, MESH_HARD_LIMIT);
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (uint32_t i = 0; i < nverts; i++)
        for (int k = 0; k < 3; k++) {
            double x = v[3 * (size_t)i + k];
            if (!mesh_coord_ok(x))
                return bvh_seterr(err, errlen, BVH_EINVAL, "vertex %u: coordinate %c %s", i,
                                  "xyz"[k], mesh_coord_problem(x));
            lo[k] = x < lo[k] ? x : lo[k];
            hi[k] = x > hi[k] ? x : hi[k];
        }
    for (uint32_t t = 0; t < ntris; t++)
        for (int k = 0; k < 3; k++)
            if (idx[3 * (size_t)t + k] >= nverts)
                return bvh_seterr(err, errlen, BVH_EINVAL,
                                  "triangle %u: vertex index %u out of range (%u vertices)", t,
                                  idx[3 * (size_t)t + k], nverts);
    if (mesh_alloc(out, nverts, ntris))
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for %u vertices", nverts);
    mesh_set_frame(out, lo, hi);
    for (size_t i = 0; i < (size_t)nverts * 3; i++)
        out->pos[i] = (float)(v[i] - out->offset[i % 3]);
    memcpy(out->idx, idx, (size_t)ntris * 3 * sizeof(uint32_t));
    mesh_count_degenerate(out);
    return 0;
}

/* ---- the accumulator ------------------------------------------------------- */

#define MESH_ACC_MIN 256u /* smallest capacity, in vertices or triangles */
#define MESH_HUGE_MIN ((size_t)4 << 20) /* smallest buffer mesh_advise_huge advises */
#define MESH_HUGE_PAGE ((size_t)2 << 20)

void mesh_advise_huge(void *p, size_t bytes)
{
#if defined(MADV_HUGEPAGE)
    if (bytes < MESH_HUGE_MIN)
        return;
    uintptr_t a = ((uintptr_t)p + 4095) & ~(uintptr_t)4095;
    uintptr_t e = ((uintptr_t)p + bytes) & ~(uintptr_t)4095;
    if (e > a)
        (void)madvise((void *)a, e - a, MADV_HUGEPAGE);
#else
    (void)p;
    (void)bytes;
#endif
}

int mesh_acc_drop_due(const mesh_acc *a, size_t resident, size_t file_len)
{
    /* 24 bytes a vertex (doubles) and 12 a triangle, against 18 + 18 */
    size_t over = a->nv > a->nt ? 6 * (a->nv - a->nt) : 0;
    /* an array on huge pages may have faulted in up to a page past its end */
    if (a->vcap * 3 * sizeof(double) >= MESH_HUGE_MIN)
        over += MESH_HUGE_PAGE;
    if (a->tcap * 3 * sizeof(uint32_t) >= MESH_HUGE_MIN)
        over += MESH_HUGE_PAGE;
    return resident + over + MESH_DROP_SLACK > file_len;
}

void mesh_acc_init(mesh_acc *a, const mesh_limits *lim, uint64_t hint_v, uint64_t hint_t)
{
    memset(a, 0, sizeof *a);
    mesh_limits_get(lim, &a->max_v, &a->max_t);
    for (int k = 0; k < 3; k++) {
        a->lo[k] = INFINITY;
        a->hi[k] = -INFINITY;
    }
    a->hint_v = hint_v; /* the first grow reserves this much (clamped) */
    a->hint_t = hint_t;
}

void mesh_acc_free(mesh_acc *a)
{
    free(a->v);
    free(a->t);
    memset(a, 0, sizeof *a);
}

/* Grows *arr (elem bytes per item, 3 items per entry) from cap to a new
 * capacity: the hint on first use, else 1.5x; at most max. */
static int mesh_acc_grow(void **arr, size_t n, size_t *cap, uint64_t max, uint64_t hint,
                         size_t elem)
{
    if (n >= max)
        return BVH_ELIMIT;
    uint64_t want;
    if (!*arr)
        want = hint > MESH_ACC_MIN ? hint : MESH_ACC_MIN;
    else
        want = (uint64_t)*cap + *cap / 2 + MESH_ACC_MIN;
    if (want > max)
        want = max;
    if (want <= n)
        want = n + 1;
    void *p = realloc(*arr, (size_t)want * 3 * elem);
    if (!p) {
        /* A generous first reservation may be refused: retry small. */
        want = n + (n / 8) + MESH_ACC_MIN;
        if (want > max)
            want = max;
        p = realloc(*arr, (size_t)want * 3 * elem);
        if (!p)
            return BVH_ENOMEM;
    }
    mesh_advise_huge(p, (size_t)want * 3 * elem);
    *arr = p;
    *cap = (size_t)want;
    return 0;
}

int mesh_acc_vgrow(mesh_acc *a)
{
    void *p = a->v;
    int rc = mesh_acc_grow(&p, a->nv, &a->vcap, a->max_v, a->hint_v, sizeof(double));
    a->v = p;
    return rc;
}

int mesh_acc_tgrow(mesh_acc *a)
{
    void *p = a->t;
    int rc = mesh_acc_grow(&p, a->nt, &a->tcap, a->max_t, a->hint_t, sizeof(uint32_t));
    a->t = p;
    return rc;
}

int mesh_acc_finish(mesh_acc *a, mesh_t *out)
{
    memset(out, 0, sizeof *out);
    size_t nv = a->nv, nt = a->nt;
    mesh_set_frame(out, a->lo, a->hi);
    const double c0 = out->offset[0], c1 = out->offset[1], c2 = out->offset[2];
    /* In place: float i is written over bytes [12i, 12i+12) after double i at
     * [24i, 24i+24) has been read; for i >= 1 those bytes belong to doubles
     * below i, which are already converted. */
    const double *d = a->v;
    float *f = (float *)(void *)a->v;
    for (size_t i = 0; i < nv; i++) {
        double x = d[3 * i], y = d[3 * i + 1], z = d[3 * i + 2];
        f[3 * i] = (float)(x - c0);
        f[3 * i + 1] = (float)(y - c1);
        f[3 * i + 2] = (float)(z - c2);
    }
    float *pos = realloc(a->v, nv * 3 * sizeof(float) + 1);
    uint32_t *idx = realloc(a->t, nt * 3 * sizeof(uint32_t) + 1);
    out->pos = pos ? pos : f; /* a failed shrink keeps the larger block */
    out->idx = idx ? idx : a->t;
    out->nverts = (uint32_t)nv;
    out->ntris = (uint32_t)nt;
    a->v = NULL;
    a->t = NULL;
    mesh_acc_free(a);
    mesh_count_degenerate(out);
    return 0;
}
