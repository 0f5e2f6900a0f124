/* job.c - running a job (build, render, optimize, collapse, render) and its
 * JSON summary. See job.h. */
#include "job.h"

#include <math.h>
#include <string.h>
#include <time.h>

#include "err.h"

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int render_tree(const mesh_t *m, const bvh_t *t, const job_params *p, render_stats *st,
                       image_rgb *img, image_rgb *heat, char *err, size_t errlen)
{
    render_params rp = p->rp;
    rp.threads = p->opt.threads; /* the job's one thread count */
    int rc = render_run(m, t, &rp, st, img, heat, err, errlen);
    if (rc == 0)
        st->sah_cost = bvh_cost(t, p->build.cost); /* under the job's own cost model */
    return rc;
}

int job_run(const mesh_t *m, const job_params *p, job_result *r, char *err, size_t errlen)
{
    memset(r, 0, sizeof *r);
    if (job_params_check(p, err, errlen))
        return BVH_EINVAL;
    int rc;

    double t0 = now_s();
    rc = bvh_build(m, &p->build, &r->tree, err, errlen);
    if (rc)
        return rc;
    r->build_seconds = now_s() - t0;
    r->build_cost = bvh_cost(&r->tree, p->build.cost);
    r->build_nodes = r->tree.nnodes;
    r->build_depth = bvh_depth(&r->tree);

    if (p->render) {
        rc = render_tree(m, &r->tree, p, &r->before, NULL, NULL, err, errlen);
        if (rc)
            goto fail;
    }

    opt_params op = p->opt;
    op.cost = p->build.cost; /* the job's one cost model */
    rc = opt_run(&r->tree, m, &op, &r->opt, err, errlen);
    if (rc)
        goto fail;

    /* A cancelled job keeps what it has (the tree and history so far) and skips
     * the remaining steps, so it ends within a fraction of a second. */
    int cancelled = p->opt.cancel && atomic_load(p->opt.cancel);
    if (p->collapse && !cancelled) {
        t0 = now_s();
        rc = bvh_collapse(&r->tree, m, p->build.cost, p->collapse_leaf, err, errlen);
        if (rc)
            goto fail;
        r->collapsed = 1;
        r->collapse_seconds = now_s() - t0;
        r->collapse_cost = bvh_cost(&r->tree, p->build.cost);
        r->collapse_nodes = r->tree.nnodes;
        r->collapse_leaves = bvh_leaves(&r->tree);
    }
    r->final_cost = bvh_cost(&r->tree, p->build.cost);
    r->final_depth = bvh_depth(&r->tree);

    if (p->render && !cancelled) {
        rc = render_tree(m, &r->tree, p, &r->after, p->want_image ? &r->image : NULL,
                         p->want_heatmap ? &r->heatmap : NULL, err, errlen);
        if (rc)
            goto fail;
        r->rendered = 1;
        if (r->before.seconds > 0)
            r->improvement_pct = 100.0 * (r->before.seconds - r->after.seconds) / r->before.seconds;
    }
    /* The layout's size comes from the final render, which built it anyway;
     * without a render it is not measured (building it only to count its bytes
     * would raise the job's peak memory by more than the tree itself). */
    if (r->rendered)
        r->trace_bytes = r->after.trace_bytes;
    return BVH_OK;
fail:
    job_result_free(r);
    return rc;
}

void job_result_free(job_result *r)
{
    opt_result_free(&r->opt);
    bvh_free(&r->tree);
    image_free(&r->image);
    image_free(&r->heatmap);
    memset(r, 0, sizeof *r);
}

static void vec3(json_out *j, const char *key, const double v[3])
{
    json_key(j, key);
    json_arr_begin(j);
    for (int k = 0; k < 3; k++)
        json_num(j, v[k]);
    json_arr_end(j);
}

static double pct_change(double before, double after)
{
    return before != 0 ? 100.0 * (after - before) / before : 0.0;
}

static void write_render_stats(json_out *j, const char *key, const render_stats *s)
{
    json_key(j, key);
    json_obj_begin(j);
    json_key(j, "primary_rays"), json_uint(j, s->primary_rays);
    json_key(j, "shadow_rays"), json_uint(j, s->shadow_rays);
    json_key(j, "hits"), json_uint(j, s->primary_hits);
    json_key(j, "shadow_hits"), json_uint(j, s->shadow_hits);
    json_key(j, "seconds"), json_num(j, s->seconds);
    json_key(j, "mrays_per_s"), json_num(j, s->mrays_per_s);
    json_key(j, "primary_mrays_per_s"), json_num(j, s->primary_mrays_per_s);
    json_key(j, "shadow_mrays_per_s"), json_num(j, s->shadow_mrays_per_s);
    json_key(j, "nodes_per_ray"), json_num(j, s->nodes_per_ray);
    json_key(j, "tris_per_ray"), json_num(j, s->tris_per_ray);
    json_key(j, "primary_seconds"), json_num(j, s->primary_seconds);
    json_key(j, "shadow_seconds"), json_num(j, s->shadow_seconds);
    json_key(j, "primary_nodes_per_ray"), json_num(j, s->primary_nodes_per_ray);
    json_key(j, "primary_tris_per_ray"), json_num(j, s->primary_tris_per_ray);
    json_key(j, "shadow_nodes_per_ray"), json_num(j, s->shadow_nodes_per_ray);
    json_key(j, "shadow_tris_per_ray"), json_num(j, s->shadow_tris_per_ray);
    json_key(j, "sah_cost"), json_num(j, s->sah_cost);
    json_key(j, "tracer"), json_str(j, s->tracer ? s->tracer : "");
    json_key(j, "shadow_tracer"), json_str(j, s->shadow_tracer ? s->shadow_tracer : "");
    json_obj_end(j);
}

static void write_history(json_out *j, const opt_result *o)
{
    json_key(j, "history");
    json_arr_begin(j);
    for (size_t i = 0; i < o->nhistory; i++) {
        const opt_progress *h = &o->history[i];
        json_obj_begin(j);
        json_key(j, "iteration"), json_uint(j, h->iteration);
        json_key(j, "cost"), json_num(j, h->cost);
        json_key(j, "seconds"), json_num(j, h->seconds);
        json_key(j, "moved"), json_uint(j, h->moved);
        json_obj_end(j);
    }
    json_arr_end(j);
}

void job_write_json(json_out *j, const mesh_t *m, const job_params *p, const job_result *r,
                    int with_history)
{
    double nt = m->ntris ? (double)m->ntris : 1.0;
    json_obj_begin(j);

    json_key(j, "mesh");
    json_obj_begin(j);
    json_key(j, "triangles"), json_uint(j, m->ntris);
    json_key(j, "vertices"), json_uint(j, m->nverts);
    json_key(j, "degenerate"), json_uint(j, m->degenerate);
    json_key(j, "bounds");
    json_obj_begin(j);
    vec3(j, "lo", m->lo);
    vec3(j, "hi", m->hi);
    json_obj_end(j);
    vec3(j, "offset", m->offset);
    json_key(j, "bytes"), json_uint(j, mesh_bytes(m));
    json_obj_end(j);

    json_key(j, "cost_model");
    json_obj_begin(j);
    json_key(j, "ct"), json_num(j, p->build.cost.ct);
    json_key(j, "ci"), json_num(j, p->build.cost.ci);
    json_obj_end(j);

    json_key(j, "build");
    json_obj_begin(j);
    json_key(j, "builder"), json_str(j, bvh_builder_name(p->build.builder));
    json_key(j, "leaf_size"), json_uint(j, p->build.max_leaf);
    json_key(j, "seconds"), json_num(j, r->build_seconds);
    json_key(j, "cost"), json_num(j, r->build_cost);
    json_key(j, "nodes"), json_uint(j, r->build_nodes);
    json_key(j, "depth"), json_uint(j, r->build_depth);
    json_obj_end(j);

    const opt_result *o = &r->opt;
    json_key(j, "optimize");
    json_obj_begin(j);
    json_key(j, "method"), json_str(j, opt_method_name(p->opt.method));
    if (p->opt.method == OPT_INSERTION) {
        json_key(j, "selection"), json_str(j, opt_selection_name(p->opt.selection));
        json_key(j, "batch"), json_num(j, p->opt.batch);
    }
    json_key(j, "seed"), json_uint(j, p->opt.seed);
    json_key(j, "threads"), json_uint(j, p->opt.threads);
    json_key(j, "iterations"), json_uint(j, o->iterations);
    json_key(j, "seconds"), json_num(j, o->seconds);
    json_key(j, "initial_cost"), json_num(j, o->initial_cost);
    json_key(j, "cost"), json_num(j, o->cost);
    json_key(j, "reduction_pct"),
        json_num(j, o->initial_cost > 0 ? 100.0 * (o->initial_cost - o->cost) / o->initial_cost : 0);
    json_key(j, "moved"), json_uint(j, o->moved);
    json_key(j, "stop_reason"), json_str(j, o->stop_reason ? o->stop_reason : "none");
    json_key(j, "best_iteration"), json_uint(j, o->best_iteration);
    json_key(j, "random_picks"), json_uint(j, o->random_picks);
    json_key(j, "extra_bytes"), json_uint(j, o->extra_bytes);
    if (with_history)
        write_history(j, o);
    json_obj_end(j);

    if (r->collapsed) {
        json_key(j, "collapse");
        json_obj_begin(j);
        json_key(j, "max_leaf"), json_uint(j, p->collapse_leaf);
        json_key(j, "seconds"), json_num(j, r->collapse_seconds);
        json_key(j, "cost"), json_num(j, r->collapse_cost);
        json_key(j, "nodes"), json_uint(j, r->collapse_nodes);
        json_key(j, "leaves"), json_uint(j, r->collapse_leaves);
        json_obj_end(j);
    }

    json_key(j, "final");
    json_obj_begin(j);
    json_key(j, "cost"), json_num(j, r->final_cost);
    json_key(j, "nodes"), json_uint(j, r->tree.nnodes);
    json_key(j, "depth"), json_uint(j, r->final_depth);
    json_obj_end(j);

    if (r->rendered) {
        json_key(j, "render");
        json_obj_begin(j);
        json_key(j, "width"), json_uint(j, p->rp.width);
        json_key(j, "height"), json_uint(j, p->rp.height);
        json_key(j, "shadows"), json_bool(j, p->rp.shadows);
        json_key(j, "tracer"), json_str(j, render_tracer_name(p->rp.tracer));
        json_key(j, "threads"), json_uint(j, p->opt.threads);
        json_key(j, "repeats"), json_uint(j, p->rp.repeats);
        write_render_stats(j, "before", &r->before);
        write_render_stats(j, "after", &r->after);
        json_key(j, "improvement_pct"), json_num(j, r->improvement_pct);
        json_key(j, "nodes_per_ray_change_pct"),
            json_num(j, pct_change(r->before.nodes_per_ray, r->after.nodes_per_ray));
        json_key(j, "tris_per_ray_change_pct"),
            json_num(j, pct_change(r->before.tris_per_ray, r->after.tris_per_ray));
        json_obj_end(j);
    }

    json_key(j, "memory");
    json_obj_begin(j);
    json_key(j, "mesh_bytes_per_triangle"), json_num(j, (double)mesh_bytes(m) / nt);
    json_key(j, "tree_bytes_per_node"), json_num(j, (double)sizeof(bvh_node));
    json_key(j, "tree_bytes_per_triangle"), json_num(j, (double)bvh_bytes(&r->tree) / nt);
    json_key(j, "trace_bytes_per_triangle");
    if (r->trace_bytes)
        json_num(j, (double)r->trace_bytes / nt);
    else
        json_null(j); /* not measured: the job did not render */
    json_obj_end(j);

    json_obj_end(j);
}
