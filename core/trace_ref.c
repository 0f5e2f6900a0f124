/* trace_ref.c - the brute-force double-precision reference tracer that tests
 * and the bench compare the fast tracers with (Moller-Trumbore in double over
 * every triangle; degenerate ones skipped, as in the layout). */
#include <math.h>

#include "trace.h"

int trace_ref_tri(const mesh_t *m, uint32_t tri, const double o[3], const double d[3],
                  double *t, double b[3])
{
    const uint32_t *ix = m->idx + 3 * (size_t)tri;
    const float *p0 = m->pos + 3 * (size_t)ix[0], *p1 = m->pos + 3 * (size_t)ix[1],
                *p2 = m->pos + 3 * (size_t)ix[2];
    if (mesh_tri_degenerate(m, tri))
        return 0;
    double e1[3], e2[3], tv[3];
    for (int k = 0; k < 3; k++) {
        e1[k] = (double)p1[k] - p0[k];
        e2[k] = (double)p2[k] - p0[k];
        tv[k] = o[k] - p0[k];
    }
    double pv[3] = {d[1] * e2[2] - d[2] * e2[1], d[2] * e2[0] - d[0] * e2[2],
                    d[0] * e2[1] - d[1] * e2[0]};
    double det = e1[0] * pv[0] + e1[1] * pv[1] + e1[2] * pv[2];
    if (det == 0.0 || !isfinite(det))
        return 0;
    double inv = 1.0 / det;
    double u = (tv[0] * pv[0] + tv[1] * pv[1] + tv[2] * pv[2]) * inv;
    double qv[3] = {tv[1] * e1[2] - tv[2] * e1[1], tv[2] * e1[0] - tv[0] * e1[2],
                    tv[0] * e1[1] - tv[1] * e1[0]};
    double v = (d[0] * qv[0] + d[1] * qv[1] + d[2] * qv[2]) * inv;
    *t = (e2[0] * qv[0] + e2[1] * qv[1] + e2[2] * qv[2]) * inv;
    b[0] = 1.0 - u - v;
    b[1] = u;
    b[2] = v;
    return 1;
}

int trace_ref_closest(const mesh_t *m, const double o[3], const double d[3], double tmax,
                      trace_ref_hit *h)
{
    h->tri = UINT32_MAX;
    h->t = INFINITY;
    h->b[0] = h->b[1] = h->b[2] = 0.0;
    for (uint32_t i = 0; i < m->ntris; i++) {
        double t, b[3];
        if (!trace_ref_tri(m, i, o, d, &t, b))
            continue;
        if (!(t >= 0.0 && t <= tmax && b[0] >= 0.0 && b[1] >= 0.0 && b[2] >= 0.0))
            continue;
        if (t < h->t || (t == h->t && i < h->tri)) {
            h->tri = i;
            h->t = t;
            h->b[0] = b[0];
            h->b[1] = b[1];
            h->b[2] = b[2];
        }
    }
    return h->tri != UINT32_MAX;
}
