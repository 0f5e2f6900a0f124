/* trace_tri.c - the out-of-line parts of the watertight ray/triangle test
 * (trace_tri.h): its double-precision fallback, the exponent that rescales
 * extreme ray directions. */
#include <math.h>

#include "trace.h"
#include "trace_tri.h"

int trace_tri_hit_double(const trace_rs *s, const float *r, float tlim, float *t, float *u,
                         float *w)
{
    /* The float inputs converted exactly; the differences of floats are
     * exact in double unless their exponents are 29 or more apart, and the
     * rest carries double's rounding, ~2^-29 of the float test's (trace_tri.h).
     * Each sheared vertex depends on the vertex and the ray only, and an edge
     * function in the triangle beside is the exact negation of this one's (the
     * same two products), as in float. */
    const float *px = r + 4 * (size_t)s->kx, *py = r + 4 * (size_t)s->ky,
                *pz = r + 4 * (size_t)s->kz;
    const double ox = s->o[s->kx], oy = s->o[s->ky], oz = s->o[s->kz];
    const double dz = s->d[s->kz], sx = s->d[s->kx] / dz, sy = s->d[s->ky] / dz;
    double x[3], y[3], z[3];
    for (int i = 0; i < 3; i++) {
        z[i] = (double)pz[i] - oz;
        x[i] = ((double)px[i] - ox) - sx * z[i];
        y[i] = ((double)py[i] - oy) - sy * z[i];
    }
    const double eu = x[2] * y[1] - y[2] * x[1];
    const double ev = x[0] * y[2] - y[0] * x[2];
    const double ew = x[1] * y[0] - y[1] * x[0];
    if (((eu < 0.0) | (ev < 0.0) | (ew < 0.0)) && ((eu > 0.0) | (ev > 0.0) | (ew > 0.0)))
        return 0;
    const double det = eu + ev + ew;
    if (det == 0.0 || !isfinite(det))
        return 0;
    /* t = sum_i e_i (p_z - o_z)_i / (det d_z): its sign in double, the
     * limit on the float t that is offered (the running best's tlim would
     * otherwise make the answer depend on the order of the tests) */
    const double tt = (eu * z[0] + ev * z[1] + ew * z[2]) / (det * dz);
    const float tf = (float)tt + 0.0f; /* -0 -> +0 */
    if (!(tt >= 0.0 && tf <= tlim))
        return 0;
    *t = tf;
    *u = (float)(ev / det);
    *w = (float)(ew / det);
    return 1;
}

int trace_rs_rescale_exp(float maxabs)
{
    int e;
    (void)frexpf(maxabs, &e);
    return e;
}
