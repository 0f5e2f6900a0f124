/* gen_internal.h - helpers shared by the generators in gen.c and gen_hard.c. */
#ifndef BVH_GEN_INTERNAL_H
#define BVH_GEN_INTERNAL_H

#include "gen.h"

uint64_t gen_rand(uint64_t *s);          /* splitmix64 step */
double gen_randf(uint64_t *s);           /* uniform in [0, 1) */
/* Allocates room for nverts / ntris (counts start at 0). */
int gen_alloc(gen_mesh *g, uint64_t nverts, uint64_t ntris, char *err, size_t errlen);
uint32_t gen_vert(gen_mesh *g, double x, double y, double z); /* appends, returns its index */
void gen_tri(gen_mesh *g, uint32_t a, uint32_t b, uint32_t c);  /* appends a triangle */
uint32_t gen_closed_grid_size(uint64_t tris);
uint64_t gen_closed_verts(uint32_t n);
/* Appends a closed, outward-wound subdivided cube (n x n quads a face), or,
 * with sphere set, the same grid projected onto a sphere. */
void gen_closed_box(gen_mesh *g, uint32_t n, int sphere, const double centre[3], double size,
                    uint64_t *rng);

/* The hard kinds (gen_hard.c). */
int gen_far_offset(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen);
int gen_degenerate_mix(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen);
int gen_slivers(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen);
int gen_coplanar(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen);
int gen_duplicates(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen);
int gen_multiscale(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen);

#endif
