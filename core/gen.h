/* gen.h - generated scenes, so tests, the demo and benchmarks need no outside data.
 *
 * Kinds: "sphere" (closed cube-sphere), "cube" (closed subdivided cube), "grid"
 * (flat heightfield-like grid with gentle relief), "soup" (random triangles in a
 * cube), and the hard cases of DESIGN.md section 5: "far_offset" (small
 * triangles 1e7 from the origin), "degenerate_mix" (zero-area triangles of
 * several kinds among normal ones), "slivers" (long thin diagonal triangles),
 * "coplanar" (everything in z = 0), "duplicates" (one triangle repeated
 * thousands of times plus a few others), "multiscale" (sizes 1e-6 .. 1e3),
 * and "room" (closed objects inside an inward-wound box: an enclosure, as a
 * game map inside its sky box).
 * Coordinates are doubles so the far-offset case can be written exactly. */
#ifndef BVH_GEN_H
#define BVH_GEN_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "mesh.h"

typedef struct gen_mesh {
    double *v;     /* 3 * nverts */
    uint32_t *idx; /* 3 * ntris */
    uint32_t nverts, ntris;
} gen_mesh;

/* Fills *out with about `tris` triangles (exact for soup; nearest feasible
 * for structured kinds) of the given kind, deterministically from seed.
 * Returns 0, or BVH_EINVAL for an unknown kind / bad count. */
int gen_scene(const char *kind, uint32_t tris, uint64_t seed, gen_mesh *out, char *err,
              size_t errlen);

/* A soup of exactly `tris` triangles with their own vertices, for tests:
 * centres uniform in [lo, lo + width)^3, each vertex coordinate the centre's
 * plus size * (u - 0.5), u uniform in [0, 1); flat: every z is 0 (and no
 * number is drawn for it). Deterministic in seed (splitmix64: per triangle
 * three centre draws, then the vertex draws in order). */
int gen_soup_box(uint32_t tris, uint64_t seed, double lo, double width, double size, int flat,
                 gen_mesh *out, char *err, size_t errlen);

/* Space-separated list of the kind names, for --help. */
const char *gen_kinds(void);

/* Writes Wavefront OBJ (v / f lines, 17 significant digits) to f. */
int gen_write_obj(const gen_mesh *g, FILE *f, char *err, size_t errlen);

/* Converts to a mesh via mesh_from_doubles. */
int gen_to_mesh(const gen_mesh *g, mesh_t *out, char *err, size_t errlen);

void gen_free(gen_mesh *g);

#endif
