/* bench_util.h - what the benchmark harnesses share: a monotonic clock, peak
 * memory, the record format every harness prints, the bench's ray files, and a
 * double-precision brute-force ray/triangle reference.
 *
 * Record format (one line per measurement, read by bench_report):
 *   TYPE key=value key=value ...
 * Values never contain spaces. Harnesses print raw samples (one record per
 * run); bench_report computes medians, minima and maxima. */
#ifndef BENCH_UTIL_H
#define BENCH_UTIL_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Seconds on CLOCK_MONOTONIC (wall time). */
double bench_now(void);

/* CPU seconds of the calling thread (CLOCK_THREAD_CPUTIME_ID) and of the
 * whole process (CLOCK_PROCESS_CPUTIME_ID). On a shared machine these leave
 * out the time other processes held the core, which wall time does not; the
 * bench times single-threaded loops with the thread clock and builds (which
 * a library might hand to helper threads) with the process clock. */
double bench_cpu_now(void);
double bench_cpu_process(void);

/* Peak resident set size of this process so far, in bytes (getrusage). */
size_t bench_peak_rss(void);

/* Resident set size now, in bytes (/proc/self/statm); where that cannot be
 * read, the peak so far (bench_peak_rss). */
size_t bench_rss_now(void);

/* Size of a file in bytes, 0 if it cannot be read. */
size_t bench_file_size(const char *path);

/* Scene name from a path: basename without extension. Returns buf. */
const char *bench_scene_name(const char *path, char *buf, size_t len);

/* One timing sample of a pass made of two timed loops (the primary and the
 * shadow rays): calls pass(ctx, &a, &b), which returns the seconds of each
 * loop, until the summed seconds reach min_sec (at least once, at most a
 * million times). *a and *b get the mean seconds per pass; returns the
 * number of passes. */
int bench_repeat(void (*pass)(void *ctx, double *a, double *b), void *ctx, double min_sec,
                 double *a, double *b);

/* Prints a record: bench_rec("build", "scene=%s sec=%.9g", ...). */
void bench_rec(const char *type, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* A set of rays in the mesh frame (float, as every tracer sees the mesh):
 * ox oy oz dx dy dz tmax per ray. The first nprimary rays are closest-hit
 * rays: the camera rays, then (the last ndiffuse of them) the diffuse bounce
 * rays; the rest are shadow rays (any hit). */
typedef struct bench_rays {
    float *r; /* 7 floats per ray */
    size_t n, nprimary, ndiffuse;
    uint32_t nviews, ninside; /* views the rays come from, and how many are inside views */
    int interior;             /* view 0 is an inside view */
} bench_rays;

/* File: "BRAYS002", u64 n, nprimary, ndiffuse, nviews, ninside, then n * 7
 * float32 (host order; the file never leaves the machine that wrote it). */
int bench_rays_write(const char *path, const bench_rays *rs);
int bench_rays_read(const char *path, bench_rays *rs);
void bench_rays_free(bench_rays *rs);

/* Hit results: one int32 triangle (-1 miss; for any-hit rays 0/-1) and one
 * float t (+inf miss) per ray. "BHITS001", u64 n, then the arrays. */
int bench_hits_write(const char *path, size_t n, const int32_t *tri, const float *t);
int bench_hits_read(const char *path, size_t *n, int32_t **tri, float **t);

/* Brute-force closest hit of ray i against every triangle, in double
 * (Moller-Trumbore on the float data converted to double, edges inclusive,
 * 0 < t <= tmax; triangles whose double cross product is zero never hit).
 * It is independent of the tracer's code on purpose. Returns the triangle or -1;
 * *t gets the distance (+inf for a miss). With any_hit, stops at the first. */
int32_t bench_brute_ray(const float *pos, const uint32_t *idx, uint32_t ntris, const float ray[7],
                        int any_hit, double *t);

#ifdef __cplusplus
}
#endif

#endif
