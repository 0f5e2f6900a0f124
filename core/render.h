/* render.h - render statistics: a ray-cast image of a mesh through a BVH.
 *
 * One primary ray per pixel (closest hit) from a pinhole camera and, with
 * shadows on, one shadow ray (any hit, early exit) from each primary hit to a
 * point light.
 *
 * Default camera (has_camera = 0): looks at the centre of the mesh's bounding
 * box from the direction (0.45, 0.35, 1.0) (normalized): in front (+z),
 * a little to the right (+x) and above (+y); up = +y; vertical field of view
 * fov_deg (default 45); from the nearest distance at which every vertex of
 * the triangles projects inside the central 95% of the image (the geometry,
 * not its box, fills the frame), and at least 1.05 times the radius of the
 * sphere around the centre that holds them.
 * Default light (has_light = 0): a point light at centre + r * (0.5, 2.5, 1.5),
 * r half the diagonal of the box: above and in front of the scene.
 *
 * Shadow rays start at the hit point computed from the barycentrics in the
 * mesh frame (so precision follows the mesh's size, not its distance from the
 * origin), offset along the geometric normal, towards the light's side, by
 * 2^-14 times the largest coordinate magnitude of the hit triangle's vertices
 * and the hit point (about 500 float ulps of the values the watertight test
 * subtracts: far above its rounding error, far below any feature size). The
 * shadow ray ends just before the light (t = 1 - 2^-13 of the way).
 *
 * Timing: an untimed first pass traces every ray with the binary robust
 * tracer, counting inner nodes and triangle tests (the quantities the SAH
 * cost models) and producing the image and the heat map; then `repeats`
 * timed passes trace the same rays with the selected tracer (default the
 * fast path, trace.h: 8-wide with AVX2, else 4-wide; all tracers return
 * identical hits) and the median is reported. Pixels are split into 16x16
 * tiles handed out to `threads` threads. The traversal layout holds only
 * what these passes use (trace.h, TRACE_LAYOUT_*): the binary tree, plus the
 * fast path's wide tree with the wide tracer. */
#ifndef BVH_RENDER_H
#define BVH_RENDER_H

#include <stddef.h>
#include <stdint.h>

#include "bvh.h"
#include "image.h"
#include "mesh.h"
#include "trace.h"

typedef enum render_tracer {
    RENDER_TRACER_WIDE = 0, /* trace_closest4 / trace_occluded4 (default) */
    RENDER_TRACER_BINARY    /* trace_closest / trace_occluded */
} render_tracer;

typedef struct render_params {
    uint32_t width, height; /* default 640 x 480 */
    int shadows;            /* default 1 */
    uint32_t threads;       /* default 1 (0 means 1) */
    uint32_t repeats;       /* timed passes, median reported; default 3 (0 means 1) */
    int has_camera;         /* 0: the default camera above */
    double eye[3], target[3], up[3]; /* input frame; up defaults to +y */
    double fov_deg;         /* vertical, default 45 */
    int has_light;          /* 0: the default light above */
    double light[3];        /* input frame */
    render_tracer tracer;   /* tracer for the timed passes */
} render_params;

void render_params_default(render_params *p);

/* "fast" (RENDER_TRACER_WIDE) and "binary" (RENDER_TRACER_BINARY); parse
 * returns 0, or -1 for an unknown name (out untouched). */
const char *render_tracer_name(render_tracer t);
int render_tracer_parse(const char *name, render_tracer *out);

typedef struct render_stats {
    uint64_t primary_rays, shadow_rays;
    uint64_t primary_hits, shadow_hits; /* shadow_hits: shadow rays occluded */
    double seconds;                     /* median wall time of one timed pass */
    double mrays_per_s;                 /* (primary + shadow) / seconds / 1e6 */
    double primary_seconds, shadow_seconds; /* median time spent tracing each kind
                                               (thread time / threads) */
    double primary_mrays_per_s, shadow_mrays_per_s;
    double nodes_per_ray, tris_per_ray; /* binary inner nodes / triangle tests, all rays */
    double primary_nodes_per_ray, primary_tris_per_ray;
    double shadow_nodes_per_ray, shadow_tris_per_ray;
    double sah_cost;                    /* bvh_cost with C_T = C_I = 1 */
    uint32_t threads, repeats;
    size_t trace_bytes;                 /* traversal layout the render built (trace_bvh_bytes) */
    const char *tracer;                 /* the walk primary rays got (trace_walk_kind):
                                           "bvh8-avx2", "bvh4-sse2", "bvh4-portable",
                                           "bvh2" or "bvh2-stackless" */
    const char *shadow_tracer;          /* the walk shadow rays got, likewise */
} render_stats;

/* Renders m through tree t. img and heat may be NULL; otherwise they receive
 * (allocated here, free with image_free) the shaded image and the heat map of
 * inner nodes visited per primary ray. Returns 0 or BVH_E* with a message. */
int render_run(const mesh_t *m, const bvh_t *t, const render_params *p, render_stats *st,
               image_rgb *img, image_rgb *heat, char *err, size_t errlen);

/* The default light described above, in the INPUT's frame. */
void render_default_light(const mesh_t *m, double light[3]);

/* The shadow ray for hit h of a primary ray with direction dir (mesh frame)
 * towards light (mesh frame, double), as described above; also returns the
 * unit geometric normal facing the viewer and the unit direction to the light
 * (for shading). */
void render_shadow_ray(const mesh_t *m, const trace_hit *h, const float dir[3],
                       const double light[3], trace_ray *sr, double nview[3], double ldir[3]);

#endif
