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
                       image_rgb *img, image_rgb *heat, uint32_t heat_top, char *err,
                       size_t errlen)
{
    render_params rp = p->rp;
    rp.threads = p->opt.threads; /* the job's one thread count */
    rp.heat_top = heat_top;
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

    /* A render that cannot be made (nothing visible from any eye, a camera
     * inside out) is reported in the result; the job itself goes on. */
    int render = p->render;
    if (render) {
        rc = render_tree(m, &r->tree, p, &r->before, NULL,
                         p->want_heatmap ? &r->heatmap_before : NULL, 0, r->render_error,
                         sizeof r->render_error);
        if (rc == BVH_ENOMEM || rc == BVH_ECANCEL) {
            bvh_seterr(err, errlen, rc, "%s", r->render_error);
            goto fail;
        }
        if (rc)
            render = 0;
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

    if (render && !cancelled) {
        rc = render_tree(m, &r->tree, p, &r->after, p->want_image ? &r->image : NULL,
                         p->want_heatmap ? &r->heatmap : NULL, r->before.heat_max,
                         r->render_error, sizeof r->render_error);
        if (rc == BVH_ENOMEM) {
            bvh_seterr(err, errlen, rc, "%s", r->render_error);
            goto fail;
        }
    }
    if (render && !cancelled && !rc) {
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
    image_free(&r->heatmap_before);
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

/* A measured figure (a time, a rate, work per ray): float precision is
 * plenty, and keeps the per-view sections short. */
static void meas(json_out *j, const char *key, double v)
{
    json_key(j, key);
    isfinite(v) ? json_float(j, (float)v) : json_null(j);
}

static void write_kind_stats(json_out *j, const render_kind_stats *k, int brief)
{
    json_obj_begin(j);
    json_key(j, "rays"), json_uint(j, k->rays);
    json_key(j, "hits"), json_uint(j, k->hits);
    meas(j, "seconds", k->seconds);
    if (!brief)
        meas(j, "mrays_per_s", k->mrays_per_s);
    meas(j, "nodes_per_ray", k->nodes_per_ray);
    meas(j, "tris_per_ray", k->tris_per_ray);
    json_obj_end(j);
}

/* The walks of one render (all views, or one view, brief):
 * {"fast": {...}, "binary": {...}}. */
static void write_walks(json_out *j, const render_walk_stats *w, int brief)
{
    json_key(j, "walks");
    json_obj_begin(j);
    for (int i = 0; i < RENDER_WALKS; i++) {
        if (!w[i].timed)
            continue;
        json_key(j, render_tracer_name((render_tracer)i));
        json_obj_begin(j);
        if (!brief) {
            json_key(j, "tracer"), json_str(j, w[i].tracer ? w[i].tracer : "");
            json_key(j, "shadow_tracer"), json_str(j, w[i].shadow_tracer ? w[i].shadow_tracer : "");
        }
        meas(j, "seconds", w[i].seconds);
        if (!brief)
            meas(j, "mrays_per_s", w[i].mrays_per_s);
        meas(j, "nodes_per_ray", w[i].nodes_per_ray);
        meas(j, "tris_per_ray", w[i].tris_per_ray);
        for (int k = 0; k < RENDER_KINDS; k++) {
            json_key(j, render_kind_name((render_kind)k));
            write_kind_stats(j, &w[i].kind[k], brief);
        }
        json_obj_end(j);
    }
    json_obj_end(j);
}

static void write_render_stats(json_out *j, const char *key, const render_stats *s)
{
    const render_kind_stats *sel = s->walk[s->selected].kind,
                            *bin = s->walk[RENDER_TRACER_BINARY].kind;
    json_key(j, key);
    json_obj_begin(j);
    json_key(j, "primary_rays"), json_uint(j, s->primary_rays);
    json_key(j, "shadow_rays"), json_uint(j, s->shadow_rays);
    json_key(j, "diffuse_rays"), json_uint(j, s->diffuse_rays);
    json_key(j, "hits"), json_uint(j, s->primary_hits);
    json_key(j, "shadow_hits"), json_uint(j, s->shadow_hits);
    json_key(j, "diffuse_hits"), json_uint(j, s->diffuse_hits);
    json_key(j, "seconds"), json_num(j, s->seconds);
    json_key(j, "pass_seconds"), json_num(j, s->pass_seconds);
    json_key(j, "mrays_per_s"), json_num(j, s->mrays_per_s);
    json_key(j, "primary_mrays_per_s"), json_num(j, sel[RENDER_PRIMARY].mrays_per_s);
    json_key(j, "shadow_mrays_per_s"), json_num(j, sel[RENDER_SHADOW].mrays_per_s);
    json_key(j, "diffuse_mrays_per_s"), json_num(j, sel[RENDER_DIFFUSE].mrays_per_s);
    json_key(j, "nodes_per_ray"), json_num(j, s->nodes_per_ray);
    json_key(j, "tris_per_ray"), json_num(j, s->tris_per_ray);
    json_key(j, "primary_seconds"), json_num(j, sel[RENDER_PRIMARY].seconds);
    json_key(j, "shadow_seconds"), json_num(j, sel[RENDER_SHADOW].seconds);
    json_key(j, "diffuse_seconds"), json_num(j, sel[RENDER_DIFFUSE].seconds);
    json_key(j, "primary_nodes_per_ray"), json_num(j, bin[RENDER_PRIMARY].nodes_per_ray);
    json_key(j, "primary_tris_per_ray"), json_num(j, bin[RENDER_PRIMARY].tris_per_ray);
    json_key(j, "shadow_nodes_per_ray"), json_num(j, bin[RENDER_SHADOW].nodes_per_ray);
    json_key(j, "shadow_tris_per_ray"), json_num(j, bin[RENDER_SHADOW].tris_per_ray);
    json_key(j, "diffuse_nodes_per_ray"), json_num(j, bin[RENDER_DIFFUSE].nodes_per_ray);
    json_key(j, "diffuse_tris_per_ray"), json_num(j, bin[RENDER_DIFFUSE].tris_per_ray);
    json_key(j, "sah_cost"), json_num(j, s->sah_cost);
    json_key(j, "wide_cost"), json_num(j, s->wide_cost);
    json_key(j, "wide_width"), json_uint(j, s->wide_width);
    json_key(j, "tracer"), json_str(j, s->tracer ? s->tracer : "");
    json_key(j, "shadow_tracer"), json_str(j, s->shadow_tracer ? s->shadow_tracer : "");
    write_walks(j, s->walk, 0);
    json_key(j, "views");
    json_arr_begin(j);
    for (uint32_t v = 0; v < s->nviews; v++) {
        const render_view *vw = &s->views[v].view;
        json_obj_begin(j);
        vec3(j, "eye", vw->eye);
        vec3(j, "target", vw->target);
        vec3(j, "up", vw->up);
        meas(j, "fov", vw->fov_deg);
        vec3(j, "light", vw->light);
        json_key(j, "inside"), json_bool(j, vw->inside);
        meas(j, "front_fraction", vw->front);
        write_walks(j, s->views[v].walk, 1);
        json_obj_end(j);
    }
    json_arr_end(j);
    json_obj_end(j);
}

static void pct(json_out *j, const char *key, double before, double after)
{
    json_key(j, key);
    before > 0 ? json_float(j, (float)(100.0 * (after - before) / before)) : json_null(j);
}

/* Before -> after of one walk: the time gain (+ = faster) and the work
 * change (- = less), in total and per ray kind. */
static void write_walk_gain(json_out *j, const render_walk_stats *b, const render_walk_stats *a)
{
    json_obj_begin(j);
    json_key(j, "improvement_pct");
    b->seconds > 0 ? json_float(j, (float)(100.0 * (b->seconds - a->seconds) / b->seconds))
                   : json_null(j);
    pct(j, "nodes_per_ray_change_pct", b->nodes_per_ray, a->nodes_per_ray);
    pct(j, "tris_per_ray_change_pct", b->tris_per_ray, a->tris_per_ray);
    for (int k = 0; k < RENDER_KINDS; k++) {
        const render_kind_stats *kb = &b->kind[k], *ka = &a->kind[k];
        json_key(j, render_kind_name((render_kind)k));
        json_obj_begin(j);
        json_key(j, "improvement_pct");
        kb->seconds > 0
            ? json_float(j, (float)(100.0 * (kb->seconds - ka->seconds) / kb->seconds))
            : json_null(j);
        pct(j, "nodes_per_ray_change_pct", kb->nodes_per_ray, ka->nodes_per_ray);
        pct(j, "tris_per_ray_change_pct", kb->tris_per_ray, ka->tris_per_ray);
        json_obj_end(j);
    }
    json_obj_end(j);
}

/* render.gain: per walk the total, per kind and per view gains. */
static void write_gains(json_out *j, const render_stats *b, const render_stats *a)
{
    json_key(j, "gain");
    json_obj_begin(j);
    for (int w = 0; w < RENDER_WALKS; w++) {
        if (!b->walk[w].timed || !a->walk[w].timed)
            continue;
        json_key(j, render_tracer_name((render_tracer)w));
        json_obj_begin(j);
        json_key(j, "total");
        write_walk_gain(j, &b->walk[w], &a->walk[w]);
        json_key(j, "views");
        json_arr_begin(j);
        for (uint32_t v = 0; v < b->nviews && v < a->nviews; v++)
            write_walk_gain(j, &b->views[v].walk[w], &a->views[v].walk[w]);
        json_arr_end(j);
        json_obj_end(j);
    }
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
    json_key(j, "threads"), json_uint(j, o->threads ? o->threads : 1);
    json_key(j, "iterations"), json_uint(j, o->iterations);
    json_key(j, "seconds"), json_num(j, o->seconds);
    json_key(j, "cpu_seconds"), json_num(j, o->cpu_seconds);
    json_key(j, "span_seconds"), json_num(j, o->span_seconds);
    json_key(j, "initial_cost"), json_num(j, o->initial_cost);
    json_key(j, "cost"), json_num(j, o->cost);
    json_key(j, "reduction_pct"),
        json_num(j, o->initial_cost > 0 ? 100.0 * (o->initial_cost - o->cost) / o->initial_cost : 0);
    json_key(j, "moved"), json_uint(j, o->moved);
    json_key(j, "stop_reason"), json_str(j, o->stop_reason ? o->stop_reason : "none");
    json_key(j, "best_iteration"), json_uint(j, o->best_iteration);
    json_key(j, "random_picks"), json_uint(j, o->random_picks);
    json_key(j, "extra_bytes"), json_uint(j, o->extra_bytes);
    json_key(j, "thread_bytes"), json_uint(j, o->thread_bytes);
    json_key(j, "planned"), json_uint(j, o->planned);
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
        json_key(j, "views"), json_uint(j, p->rp.has_camera ? 1 : p->rp.views);
        json_key(j, "bounces"), json_uint(j, p->rp.bounces);
        write_render_stats(j, "before", &r->before);
        write_render_stats(j, "after", &r->after);
        json_key(j, "improvement_pct"), json_num(j, r->improvement_pct);
        json_key(j, "nodes_per_ray_change_pct"),
            json_num(j, pct_change(r->before.nodes_per_ray, r->after.nodes_per_ray));
        json_key(j, "tris_per_ray_change_pct"),
            json_num(j, pct_change(r->before.tris_per_ray, r->after.tris_per_ray));
        json_key(j, "wide_cost_change_pct"),
            json_num(j, pct_change(r->before.wide_cost, r->after.wide_cost));
        write_gains(j, &r->before, &r->after);
        json_obj_end(j);
    } else if (r->render_error[0]) {
        json_key(j, "render");
        json_obj_begin(j);
        json_key(j, "width"), json_uint(j, p->rp.width);
        json_key(j, "height"), json_uint(j, p->rp.height);
        json_key(j, "error"), json_str(j, r->render_error);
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
