/* build.h - top-down BVH builders: spatial median, binned SAH, full-sweep SAH. */
#ifndef BVH_BUILD_H
#define BVH_BUILD_H

#include "bvh.h"
#include "mesh.h"

typedef enum bvh_builder {
    BVH_BUILD_MEDIAN = 0,  /* longest axis of the centroid bounds, split at its middle */
    BVH_BUILD_SAH_BINNED,  /* Wald 2007 binning */
    BVH_BUILD_SAH_SWEEP    /* exact sweep over sorted centroids on all three axes */
} bvh_builder;

typedef struct bvh_build_opts {
    bvh_builder builder;
    uint32_t max_leaf;   /* largest leaf; 1 (default) builds one triangle per leaf */
    bvh_cost_model cost; /* for the SAH builders' split and leaf decisions */
    uint32_t bins;       /* binned SAH only; default 32 */
} bvh_build_opts;

void bvh_build_opts_default(bvh_build_opts *o);

/* "median", "sah_binned", "sah_sweep"; parse returns -1 for an unknown name. */
const char *bvh_builder_name(bvh_builder b);
int bvh_builder_parse(const char *name, bvh_builder *out);

/* Builds a BVH over every triangle of m (degenerate ones included: each
 * triangle is referenced exactly once). The result passes bvh_validate.
 * Handles coincident centroids, flat scenes, one and two triangles.
 * Returns 0, or an error with *out zeroed. */
int bvh_build(const mesh_t *m, const bvh_build_opts *o, bvh_t *out, char *err, size_t errlen);

#endif
