/* trace_tri.c - the out-of-line parts of the watertight ray/triangle test
 * (trace_tri.h): the double-precision edge functions, the exponent that
 * rescales extreme ray directions. */
#include <math.h>

#include "trace.h"
#include "trace_tri.h"

trace_edges trace_tri_edges_double(float ax, float ay, float bx, float by, float cx, float cy)
{
    /* Products of two floats are exact in double, so the sign of each
     * difference is exact; rounding back to float keeps it (or gives 0 on
     * underflow, identically for both triangles sharing the edge). */
    double cxby = (double)cx * (double)by, cybx = (double)cy * (double)bx;
    double axcy = (double)ax * (double)cy, aycx = (double)ay * (double)cx;
    double bxay = (double)bx * (double)ay, byax = (double)by * (double)ax;
    trace_edges e;
    e.u = (float)(cxby - cybx);
    e.v = (float)(axcy - aycx);
    e.w = (float)(bxay - byax);
    return e;
}

int trace_rs_rescale_exp(float maxabs)
{
    int e;
    (void)frexpf(maxabs, &e);
    return e;
}
