/* bench_rays.h - the bench's ray sets and the timed loops that cast them
 * through our tracer (trace.h).
 *
 * The rays are the renderer's default ones (render.h), made by the same
 * code: the views of render_pick_views with the default parameters (four
 * views: inside views for enclosures such as the game maps in their sky
 * boxes, outside views around closed objects), one primary ray per pixel of
 * each, and for each primary hit found by the robust tracer the renderer's
 * diffuse bounce ray (render_bounce_ray, the same keys) and shadow ray
 * (render_shadow_ray) towards the view's light. Every tracer in the bench
 * (ours and Embree) casts exactly these rays, stored as floats in the mesh
 * frame: camera rays, bounce rays (closest hit), then shadow rays (any hit). */
#ifndef BENCH_RAYS_H
#define BENCH_RAYS_H

#include "bench_util.h"
#include "mesh.h"
#include "trace.h"

/* Makes the rays above for w x h views (hits traced with trace_closest on
 * tb). Returns 0 or -1 (out of memory, or no geometry visible). */
int bench_make_rays(const mesh_t *m, const trace_bvh *tb, int w, int h, bench_rays *out);

/* The same rays for the tree every harness starts from: builds the default
 * binned SAH tree and its traversal layout, makes the rays, frees both.
 * Returns 0, or -1 with a message in err. */
int bench_make_rays_default(const mesh_t *m, int w, int h, bench_rays *out, char *err,
                            size_t errlen);

/* Which of our traversals a loop uses: the binary robust path
 * (trace_closest / trace_occluded), the fast wide path the CPU picks
 * (trace_closest4 / trace_occluded4: 8-wide AVX2 or 4-wide), and the 4-wide
 * path by name (trace_closest_bvh4 / trace_occluded_bvh4, what CPUs without
 * AVX2 run). */
typedef enum { BENCH_ROBUST = 0, BENCH_FAST = 1, BENCH_FAST4 = 2 } bench_path;

/* Record name of a path: "robust", "fast", "fast4". */
const char *bench_path_name(bench_path path);

typedef struct bench_trace_res {
    double cam_sec, diff_sec, shadow_sec; /* CPU seconds (this thread) of the camera,
                                             bounce and shadow loops */
    double prim_sec;                      /* cam_sec + diff_sec: every closest-hit ray */
    trace_counters cam, diff, shadow;     /* work counters of each loop */
    trace_counters prim;                  /* cam + diff */
    size_t cam_hits, diff_hits, hits, occluded; /* hits = cam_hits + diff_hits */
    int loops; /* bench_trace_timed: passes averaged */
} bench_trace_res;

/* Casts every ray of rs through tb (closest hit for the camera and bounce
 * rays, any hit for the shadow rays) on one thread and times each of the
 * three loops (thread CPU time). With count the work
 * counters are filled (time a run without them). tri/t may be NULL; otherwise
 * they get per ray the triangle (-1 miss; shadow rays 0 / -1) and t. */
void bench_trace_set(const trace_bvh *tb, const bench_rays *rs, bench_path path, int count,
                     int32_t *tri, float *t, bench_trace_res *out);

/* One timing sample: casts the whole set (no counters) again and again until
 * at least min_sec have passed, and reports the mean seconds of each loop
 * per pass, so a sample is long enough to rise above the noise of a shared
 * machine. */
void bench_trace_timed(const trace_bvh *tb, const bench_rays *rs, bench_path path, double min_sec,
                       bench_trace_res *out);

/* Shortest timing sample of the bench's tracing loops, seconds. */
#define BENCH_MIN_SAMPLE 0.05

#endif
