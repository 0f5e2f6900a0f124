/* render.h - render statistics: ray-cast images of a mesh through a BVH.
 *
 * The rays: for each view, one primary ray per pixel (closest hit) from a
 * pinhole camera; with shadows on, one shadow ray (any hit, early exit) from
 * each primary hit to the view's point light; and `bounces` diffuse bounce
 * rays per primary hit (closest hit): a cosine-weighted direction about the
 * surface's viewer-side normal, then again from that ray's hit, up to
 * `bounces` deep. Bounce directions come from a fixed hash of (view, pixel,
 * bounce), so every render of a mesh casts exactly the same rays.
 *
 * Views (has_camera = 0): `views` (default RENDER_DEFAULT_VIEWS) views picked
 * by render_views_pick (render_views.h): inside views for enclosures (game
 * maps in their sky boxes), outside views for closed objects and open
 * scenes; view 0 of an outside scene is the camera.h default view with the
 * default light below. An explicit camera (has_camera) is the one view, lit
 * by `light` or the default light; an explicit light (has_light) lights
 * every view. Every view renders width x height pixels; the image and the
 * heat map are those of view 0.
 * Default light (has_light = 0): a point light at centre + r * (0.5, 2.5, 1.5),
 * r half the diagonal of the box: above and in front of the scene.
 *
 * Shadow and bounce rays start at the hit point computed from the barycentrics in the
 * mesh frame (so precision follows the mesh's size, not its distance from the
 * origin), offset along the geometric normal, towards the light's side (the
 * viewer's side for bounces), by
 * 2^-14 times the largest coordinate magnitude of the hit triangle's vertices
 * and the hit point (about 500 float ulps of the values the watertight test
 * subtracts: far above its rounding error, far below any feature size). The
 * shadow ray ends just before the light (t = 1 - 2^-13 of the way).
 *
 * Walks: the fast path (trace.h: 8-wide with AVX2, else 4-wide) and the
 * binary robust walk; all walks return identical hits. An untimed pass with
 * the binary walk counts its inner nodes and triangle tests per ray (the
 * quantities the SAH cost models) and makes the image and the heat map; with
 * tracer = fast an untimed pass counts the fast walk's wide nodes and
 * triangle tests too. Then `repeats` timed passes trace the same rays with
 * each walk the render built (tracer = fast: the fast walk and the binary
 * one, alternating; tracer = binary: the binary one), and the medians are
 * reported. Time is thread CPU time spent inside the walk's calls (ray
 * set-up and shading excluded), divided by the threads. Pixels are split into
 * 16x16 tiles handed out to `threads` threads. The traversal layout holds only
 * what these passes use (trace.h, TRACE_LAYOUT_*): the binary tree, plus the
 * fast path's wide tree with the fast tracer. */
#ifndef BVH_RENDER_H
#define BVH_RENDER_H

#include <stddef.h>
#include <stdint.h>

#include "bvh.h"
#include "image.h"
#include "mesh.h"
#include "render_views.h"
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
    uint32_t views;         /* automatic views (without has_camera); default 4, in [1, 64] */
    uint32_t bounces;       /* diffuse bounce depth per primary hit; default 1, in [0, 4] */
    uint32_t heat_top;      /* heat map: the node count at the top of its ramp, so that maps
                               of two trees share one scale; 0 (default): the map's largest */
} render_params;

#define RENDER_MAX_BOUNCES 4

void render_params_default(render_params *p);

/* "fast" (RENDER_TRACER_WIDE) and "binary" (RENDER_TRACER_BINARY); parse
 * returns 0, or -1 for an unknown name (out untouched). */
const char *render_tracer_name(render_tracer t);
int render_tracer_parse(const char *name, render_tracer *out);

/* Ray kinds, walks (indexed by render_tracer: 0 fast, 1 binary). */
typedef enum render_kind { RENDER_PRIMARY = 0, RENDER_SHADOW, RENDER_DIFFUSE, RENDER_KINDS } render_kind;
#define RENDER_WALKS 2

/* "primary", "shadow", "diffuse". */
const char *render_kind_name(render_kind k);

typedef struct render_kind_stats {
    uint64_t rays, hits;          /* hits: closest hits, or occluded shadow rays */
    double seconds;               /* median time in the walk (see above) */
    double mrays_per_s;           /* rays / seconds / 1e6 */
    double nodes_per_ray, tris_per_ray; /* this walk's node visits and triangle tests */
} render_kind_stats;

typedef struct render_walk_stats {
    int timed;                    /* 0: this walk was not run */
    const char *tracer;           /* the walk closest-hit rays got (trace_walk_kind) */
    const char *shadow_tracer;    /* the walk any-hit rays got */
    double seconds, mrays_per_s;  /* every kind: median of the summed walk time */
    double nodes_per_ray, tris_per_ray;
    render_kind_stats kind[RENDER_KINDS];
} render_walk_stats;

typedef struct render_view_stats {
    render_view view;
    render_walk_stats walk[RENDER_WALKS];
} render_view_stats;

typedef struct render_stats {
    /* Totals over every view, with the meaning these fields always had:
     * ray counts and hits, the selected tracer's time, the binary walk's
     * work per ray. Per ray kind, the same come from walk[selected] (time)
     * and walk[RENDER_TRACER_BINARY] (work). */
    uint64_t primary_rays, shadow_rays, diffuse_rays;
    uint64_t primary_hits, shadow_hits, diffuse_hits; /* shadow_hits: shadow rays occluded */
    render_tracer selected;             /* the walk the totals' times are of (params' tracer) */
    double seconds;                     /* selected tracer: median walk time of a pass */
    double mrays_per_s;                 /* all rays / seconds / 1e6 */
    double pass_seconds;                /* median wall time of a whole timed pass */
    double nodes_per_ray, tris_per_ray; /* binary inner nodes / triangle tests, all rays */
    double sah_cost;                    /* bvh_cost with C_T = C_I = 1 */
    double wide_cost;                   /* the fast walk's wide tree under its cost model
                                           (trace_bvh_wide_cost); NAN without the fast walk */
    uint32_t wide_width;                /* its width (8 or 4; 0 without) */
    uint32_t threads, repeats;
    size_t trace_bytes;                 /* traversal layout the render built (trace_bvh_bytes) */
    uint32_t heat_max;                  /* with a heat map: the largest node count in it */
    const char *tracer;                 /* the walk primary rays got (trace_walk_kind):
                                           "bvh8-avx2", "bvh4-sse2", "bvh4-portable",
                                           "bvh2" or "bvh2-stackless" */
    const char *shadow_tracer;          /* the walk shadow rays got, likewise */
    /* Per walk (fast, binary) totals, and per view. */
    render_walk_stats walk[RENDER_WALKS];
    uint32_t nviews;
    render_view_stats views[RENDER_MAX_VIEWS];
} render_stats;

/* Renders m through tree t. img and heat may be NULL; otherwise they receive
 * (allocated here, free with image_free) the shaded image and the heat map of
 * inner nodes visited per primary ray. Returns 0 or BVH_E* with a message. */
int render_run(const mesh_t *m, const bvh_t *t, const render_params *p, render_stats *st,
               image_rgb *img, image_rgb *heat, char *err, size_t errlen);

/* The default light described above, in the INPUT's frame. */
void render_default_light(const mesh_t *m, double light[3]);

/* The views render_run uses for p (the explicit camera, or render_views_pick's
 * over tb). Returns 0 or BVH_E* with a message. */
int render_pick_views(const mesh_t *m, const trace_bvh *tb, const render_params *p,
                      render_view *out, uint32_t *nout, char *err, size_t errlen);

/* Diffuse bounce ray from hit h of a ray with direction dir (mesh frame):
 * from the hit point offset to the viewer's side (as described above), in a
 * cosine-weighted direction about the viewer-side geometric normal chosen by
 * key (any 64-bit value; the same key gives the same ray), tmax = +inf. */
void render_bounce_ray(const mesh_t *m, const trace_hit *h, const float dir[3], uint64_t key,
                       trace_ray *out);

/* The key render_run gives bounce b (1-based) of pixel px of view v. */
uint64_t render_bounce_key(uint32_t v, uint64_t px, uint32_t b);

/* The shadow ray for hit h of a primary ray with direction dir (mesh frame)
 * towards light (mesh frame, double), as described above; also returns the
 * unit geometric normal facing the viewer and the unit direction to the light
 * (for shading). */
void render_shadow_ray(const mesh_t *m, const trace_hit *h, const float dir[3],
                       const double light[3], trace_ray *sr, double nview[3], double ldir[3]);

#endif
