/* render_views.h - where the renderer looks from when no camera is given:
 * several views placed automatically in free space that sees geometry, each
 * with a light that lights what its eye sees.
 *
 * The scene is first seen from outside along the six axes, each view on a
 * grid RENDER_HULL_GRID rays wide. A view *sees a hull* when the distinct
 * triangles it hits are at most RENDER_HULL_SHARE of its hits (each triangle
 * seen is hit by 20 rays or more): from outside, an enclosure (a game map
 * inside its sky box, a closed room) shows only its few, large hull
 * triangles, where an object or a city shows its detail. When at least
 * RENDER_HULL_SIDES views see a hull (a map whose sky box lacks a side, such
 * as a terrain map seen from below, still counts) the scene may be an
 * enclosure. The side of the faces those views see most is then the hull's
 * outer side, and the other side (by winding: front or back) is the one that
 * faces the open space inside (maps come with either
 * winding). It is then probed from inside its box: a jittered grid of
 * RENDER_PROBE_GRID^3 candidate eyes, each casting rays in all directions.
 * A candidate is *enclosed* when at least RENDER_ENCLOSED of its rays hit
 * that open side: it sits in the open space, not inside solid geometry or
 * the void between rooms (there rays hit the other side) and not beside an
 * object (there rays miss). When some candidate is enclosed every view is an
 * inside view:
 *  - eyes: the enclosed candidates ranked by open-side fraction (steeply),
 *    times the distinct triangles their rays hit (detail, not a bare wall),
 *    times the log of how far they see; at least a fifth of the box diagonal
 *    apart (the spacing halves until enough are found);
 *  - direction: of 26 directions (axes, edge and corner diagonals), the one
 *    whose image grid ranks best the same way; field of
 *    view RENDER_INSIDE_FOV, up = the box's shortest axis (game maps are
 *    flatter than wide; the next axis when looking along it);
 *  - light: of the enclosed candidates (and points near the eye), the one
 *    that sees the most of the points the view's grid hits, at least 2 % of
 *    the diagonal from the eye; the eye itself when none sees a quarter.
 * Otherwise (closed objects, open scenes such as a city on its ground) every
 * view is an outside view: view 0 is the renderer's default view and light
 * (camera.h, render.h), and view k looks from the default direction turned
 * about +y (by 90, 180, 270, then 45, 135, 225, 315 degrees; views beyond 8
 * spread over the sphere), its light turned with it, at the fov given.
 * Views whose image grid hits nothing are dropped (unless every view would
 * be). The choice depends only on the mesh and on which triangles rays hit,
 * which is the same for every tree and walk (trace.h), so the same views
 * come out before and after optimization. Deterministic: fixed seeds. */
#ifndef BVH_RENDER_VIEWS_H
#define BVH_RENDER_VIEWS_H

#include <stddef.h>
#include <stdint.h>

#include "mesh.h"
#include "trace.h"

#define RENDER_MAX_VIEWS 64
#define RENDER_DEFAULT_VIEWS 4
#define RENDER_PROBE_GRID 8
#define RENDER_ENCLOSED 0.9
#define RENDER_INSIDE_FOV 90.0
#define RENDER_HULL_SIDES 4
#define RENDER_HULL_GRID 64
#define RENDER_HULL_SHARE 0.05

typedef struct render_view {
    double eye[3], target[3], up[3]; /* input frame */
    double fov_deg;
    double light[3];                 /* input frame */
    int inside;                      /* 1: an inside view of an enclosure */
    double front;                    /* fraction of the probe rays (all directions for an
                                        inside eye, its image grid for an outside one)
                                        that hit a face on its open side (inside) or a
                                        front face (outside) */
} render_view;

/* Picks up to n (1..RENDER_MAX_VIEWS) views of m as described above, with
 * tb the traversal layout of any tree over m (its binary walk is used), fov_deg
 * the outside views' field of view and w x h the image size (for the outside
 * fit). Writes *nout >= 1 views. Fails (BVH_EINVAL) when no candidate eye
 * sees any geometry (e.g. every triangle degenerate). */
int render_views_pick(const mesh_t *m, const trace_bvh *tb, uint32_t n, double fov_deg,
                      uint32_t w, uint32_t h, render_view *out, uint32_t *nout, char *err,
                      size_t errlen);

#endif
