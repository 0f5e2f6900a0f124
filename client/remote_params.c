/* remote_params.c - job_params -> the JSON job request (see remote_params.h).
 * Field names: server/job_params.c and schema/job_request.schema.json. */
#include "remote_params.h"

#include <stdio.h>

#define MAX_JSON_INT 9007199254740991ull /* 2^53 - 1: exact in a JSON number */

static cJSON *vec3(cJSON *parent, const char *key, const double v[3])
{
    cJSON *a = cJSON_CreateDoubleArray(v, 3);
    if (a && !cJSON_AddItemToObject(parent, key, a)) {
        cJSON_Delete(a);
        return NULL;
    }
    return a;
}

cJSON *remote_job_request(const job_params *p, const char *mesh_id, int heatmap, char *err,
                          size_t errlen)
{
    if (p->opt.seed > MAX_JSON_INT) {
        snprintf(err, errlen, "--seed: the server accepts seeds up to 2^53-1 (%llu)",
                 (unsigned long long)MAX_JSON_INT);
        return NULL;
    }
    if (p->opt.epsilon >= 1) {
        snprintf(err, errlen, "--converge: the server accepts EPS below 1");
        return NULL;
    }
    cJSON *o = cJSON_CreateObject(), *x, *t, *cv;
    int ok = o != NULL;
    if (ok && mesh_id)
        ok = cJSON_AddStringToObject(o, "mesh_id", mesh_id) != NULL;
    ok = ok && cJSON_AddStringToObject(o, "builder", bvh_builder_name(p->build.builder));
    ok = ok && cJSON_AddNumberToObject(o, "leaf_size", p->build.max_leaf);
    ok = ok && (x = cJSON_AddObjectToObject(o, "optimizer")) &&
         cJSON_AddStringToObject(x, "method", opt_method_name(p->opt.method)) &&
         cJSON_AddStringToObject(x, "selection", opt_selection_name(p->opt.selection)) &&
         cJSON_AddNumberToObject(x, "batch", p->opt.batch);
    /* "no time limit" (0, the default) is left out: the daemon then applies
     * its cap without listing the field as lowered (it would, were 0 given) */
    ok = ok && (t = cJSON_AddObjectToObject(o, "termination")) &&
         cJSON_AddNumberToObject(t, "max_iterations", (double)p->opt.max_iterations);
    if (ok && p->opt.time_limit_s > 0)
        ok = cJSON_AddNumberToObject(t, "time_limit_s", p->opt.time_limit_s) != NULL;
    ok = ok && cJSON_AddNumberToObject(t, "target_cost", p->opt.target_cost) &&
         (cv = cJSON_AddObjectToObject(t, "converge")) &&
         cJSON_AddNumberToObject(cv, "window", p->opt.window) &&
         cJSON_AddNumberToObject(cv, "epsilon", p->opt.epsilon);
    ok = ok && (x = cJSON_AddObjectToObject(o, "cost_model")) &&
         cJSON_AddNumberToObject(x, "ct", p->build.cost.ct) &&
         cJSON_AddNumberToObject(x, "ci", p->build.cost.ci);
    ok = ok && cJSON_AddBoolToObject(o, "collapse", p->collapse) &&
         cJSON_AddNumberToObject(o, "collapse_leaf", p->collapse_leaf);
    if (ok && p->render) {
        const render_params *rp = &p->rp;
        ok = (x = cJSON_AddObjectToObject(o, "render")) &&
             cJSON_AddNumberToObject(x, "width", rp->width) &&
             cJSON_AddNumberToObject(x, "height", rp->height) &&
             cJSON_AddBoolToObject(x, "shadows", rp->shadows) &&
             cJSON_AddStringToObject(x, "tracer", render_tracer_name(rp->tracer)) &&
             cJSON_AddNumberToObject(x, "repeats", rp->repeats) &&
             cJSON_AddNumberToObject(x, "fov", rp->fov_deg) &&
             cJSON_AddBoolToObject(x, "image", 1) && cJSON_AddBoolToObject(x, "heatmap", heatmap);
        if (ok && rp->has_camera) /* all three: the ones not given keep the defaults, as in run */
            ok = vec3(x, "eye", rp->eye) && vec3(x, "target", rp->target) && vec3(x, "up", rp->up);
        if (ok && rp->has_light)
            ok = vec3(x, "light", rp->light) != NULL;
    } else if (ok) {
        ok = cJSON_AddNullToObject(o, "render") != NULL;
    }
    ok = ok && cJSON_AddNumberToObject(o, "seed", (double)p->opt.seed) &&
         cJSON_AddNumberToObject(o, "threads", p->opt.threads);
    if (!ok) {
        cJSON_Delete(o);
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    return o;
}
