/* aabb.h - axis-aligned boxes stored as float lo/hi triples.
 *
 * Surface area is evaluated in double from the float extents so that every
 * module (builders, cost, optimizer) gets bit-identical areas for the same box. */
#ifndef BVH_AABB_H
#define BVH_AABB_H

#include <float.h>

/* An empty box: lo = +FLT_MAX, hi = -FLT_MAX (grows correctly under union). */
static inline void aabb_empty(float lo[3], float hi[3])
{
    lo[0] = lo[1] = lo[2] = FLT_MAX;
    hi[0] = hi[1] = hi[2] = -FLT_MAX;
}

/* Grows lo/hi to contain the box a_lo/a_hi. */
static inline void aabb_grow(float lo[3], float hi[3], const float a_lo[3], const float a_hi[3])
{
    for (int k = 0; k < 3; k++) {
        lo[k] = a_lo[k] < lo[k] ? a_lo[k] : lo[k];
        hi[k] = a_hi[k] > hi[k] ? a_hi[k] : hi[k];
    }
}

/* Grows lo/hi to contain the point p. */
static inline void aabb_grow_pt(float lo[3], float hi[3], const float p[3])
{
    for (int k = 0; k < 3; k++) {
        lo[k] = p[k] < lo[k] ? p[k] : lo[k];
        hi[k] = p[k] > hi[k] ? p[k] : hi[k];
    }
}

/* Surface area 2(dx*dy + dy*dz + dz*dx); 0 for an empty box or a point.
 * Flat boxes keep their non-zero area. */
static inline double aabb_area(const float lo[3], const float hi[3])
{
    double dx = (double)hi[0] - (double)lo[0];
    double dy = (double)hi[1] - (double)lo[1];
    double dz = (double)hi[2] - (double)lo[2];
    if (dx < 0 || dy < 0 || dz < 0)
        return 0.0;
    return 2.0 * (dx * dy + dy * dz + dz * dx);
}

/* Area of the union of two boxes, without storing it. */
static inline double aabb_union_area(const float alo[3], const float ahi[3],
                                     const float blo[3], const float bhi[3])
{
    float lo[3], hi[3];
    for (int k = 0; k < 3; k++) {
        lo[k] = alo[k] < blo[k] ? alo[k] : blo[k];
        hi[k] = ahi[k] > bhi[k] ? ahi[k] : bhi[k];
    }
    return aabb_area(lo, hi);
}

/* 1 if box a contains box b (closed boxes), else 0. */
static inline int aabb_contains(const float alo[3], const float ahi[3],
                                const float blo[3], const float bhi[3])
{
    for (int k = 0; k < 3; k++)
        if (!(alo[k] <= blo[k] && bhi[k] <= ahi[k]))
            return 0;
    return 1;
}

#endif
