/* job.h - one optimization job, end to end: build a BVH over a mesh, render it,
 * optimize it, optionally collapse leaves, render again, and describe the
 * result as JSON. The CLI's `run` and the daemon's workers both run jobs
 * through this module, so a job gives the same result wherever it runs. */
#ifndef BVH_JOB_H
#define BVH_JOB_H

#include <stdatomic.h>

#include "build.h"
#include "bvh.h"
#include "image.h"
#include "json_out.h"
#include "mesh.h"
#include "optimize.h"
#include "render.h"

/* The parameters a user sets are the rows of params_table.h (params.h reads
 * them); the rest of the sub-structs keep their module defaults. One value
 * per decision: job_run takes the optimizer's cost model from build.cost and
 * the render threads from opt.threads (opt.cost and rp.threads are not read). */
typedef struct job_params {
    bvh_build_opts build;   /* builder, leaf size, the job's cost model */
    opt_params opt;         /* optimizer, termination, seed, the job's threads */
    int collapse;           /* merge leaves after optimization where SAH says so */
    uint32_t collapse_leaf; /* largest leaf collapse may make (default 8) */
    int render;             /* render before and after (default off) */
    render_params rp;
    int want_image;         /* keep a shaded image of the final render */
    int want_heatmap;       /* keep nodes-visited heat maps of the first and the final
                               render, on the first one's scale */
} job_params;

/* Defaults a user gets without tuning: the table's (binned SAH, leaf 1,
 * insertion with default termination, no collapse, no render). */
void job_params_default(job_params *p);

/* Checks every table row's range and the combinations; returns 0, or the
 * param_id (params.h) of the offending parameter with a message naming it. */
int job_params_check(const job_params *p, char *err, size_t errlen);

typedef struct job_result {
    double build_seconds, build_cost;
    uint32_t build_nodes, build_depth;
    opt_result opt;          /* history, costs, stop reason */
    int collapsed;
    double collapse_seconds, collapse_cost;
    uint32_t collapse_nodes, collapse_leaves;
    int rendered;
    char render_error[256];  /* why the job could not render (rendered = 0), or "" */
    render_stats before, after;
    double improvement_pct;  /* wall time of the same rays, before vs after */
    size_t trace_bytes;      /* traversal layout of the final tree (0 unless rendered) */
    uint32_t final_depth;
    double final_cost;
    bvh_t tree;              /* the final tree */
    image_rgb image;          /* shaded: the same for every tree (the hits are) */
    image_rgb heatmap;        /* the final tree's heat map */
    image_rgb heatmap_before; /* the built tree's, on the same scale (render.h heat_top) */
} job_result;

/* Runs the job. Progress callbacks and the cancel flag come from p->opt.
 * On success *r holds the result (free with job_result_free); on failure a
 * BVH_E* code and a message. */
int job_run(const mesh_t *m, const job_params *p, job_result *r, char *err, size_t errlen);
void job_result_free(job_result *r);

/* Writes the job summary object: mesh, cost_model, build, optimize (with the
 * history when with_history), collapse, render, memory. */
void job_write_json(json_out *j, const mesh_t *m, const job_params *p, const job_result *r,
                    int with_history);

#endif
