/* trace_tri.c - the out-of-line parts of the watertight ray/triangle test
 * (trace_tri.h): the double-precision edge functions, the rescaling of
 * extreme ray directions. */
#include <math.h>

#include "trace.h"
#include "trace_tri.h"

void trace_tri_edges_double(float ax, float ay, float bx, float by, float cx, float cy, float *u,
                            float *v, float *w)
{
    /* Products of two floats are exact in double, so the sign of each
     * difference is exact; rounding back to float keeps it (or gives 0 on
     * underflow, identically for both triangles sharing the edge). */
    double cxby = (double)cx * (double)by, cybx = (double)cy * (double)bx;
    double axcy = (double)ax * (double)cy, aycx = (double)ay * (double)cx;
    double bxay = (double)bx * (double)ay, byax = (double)by * (double)ax;
    *u = (float)(cxby - cybx);
    *v = (float)(axcy - aycx);
    *w = (float)(bxay - byax);
}

void trace_rs_rescale(trace_rs *s, float maxabs)
{
    /* Scale d by 2^-e so that max |d| lies in [0.5, 1): exact, and keeps 1/d
     * and the shear constants finite. A hit at internal t is at caller t * 2^-e. */
    int e;
    (void)frexpf(maxabs, &e);
    for (int k = 0; k < 3; k++)
        s->d[k] = ldexpf(s->d[k], -e);
    s->tmax = ldexpf(s->tmax, e);
    s->texp = -e;
}
