/* jobstore.c - job rows in memory and the API's job object (see jobstore.h). */
#include "jobstore.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "json_util.h"
#include "running.h"
#include "service_limits.h"

void job_row_free(job_row *j)
{
    free(j->params);
    free(j->limits);
    free(j->clamped);
    free(j->result);
    free(j->error_code);
    free(j->error_message);
    memset(j, 0, sizeof *j);
}

static void add_time(cJSON *o, const char *key, int64_t ms)
{
    if (!ms) {
        cJSON_AddNullToObject(o, key);
        return;
    }
    char ts[32];
    util_iso8601(ms, ts, sizeof ts);
    cJSON_AddStringToObject(o, key, ts);
}

static void add_parsed(cJSON *o, const char *key, const char *text)
{
    cJSON *v = text ? json_parse_trusted(text) : NULL;
    if (v)
        cJSON_AddItemToObject(o, key, v);
    else
        cJSON_AddNullToObject(o, key);
}

static void add_link(cJSON *links, const char *key, const char *id, const char *suffix)
{
    char url[96];
    snprintf(url, sizeof url, "/v1/jobs/%s%s", id, suffix);
    cJSON_AddStringToObject(links, key, url);
}

cJSON *jobstore_json(srv_t *s, const job_row *j)
{
    cJSON *o = cJSON_CreateObject();
    if (!o)
        return NULL;
    cJSON_AddStringToObject(o, "id", j->id);
    cJSON_AddStringToObject(o, "status", j->status);
    cJSON_AddStringToObject(o, "mesh_id", j->mesh_id);
    if (j->batch_id[0])
        cJSON_AddStringToObject(o, "batch_id", j->batch_id);
    else
        cJSON_AddNullToObject(o, "batch_id");
    add_parsed(o, "params", j->params);
    add_parsed(o, "limits", j->limits);
    add_parsed(o, "clamped", j->clamped);

    opt_progress live;
    int have = 0;
    if (!strcmp(j->status, "running") && running_get_progress(s->running, j->id, &live))
        have = 1;
    if (have || j->has_progress) {
        cJSON *p = cJSON_AddObjectToObject(o, "progress");
        cJSON_AddNumberToObject(p, "iteration", have ? (double)live.iteration : (double)j->iteration);
        cJSON_AddNumberToObject(p, "cost", have ? live.cost : j->cost);
        cJSON_AddNumberToObject(p, "seconds", have ? live.seconds : j->seconds);
    } else {
        cJSON_AddNullToObject(o, "progress");
    }
    add_parsed(o, "result", j->result);
    if (j->error_code) {
        cJSON *e = cJSON_AddObjectToObject(o, "error");
        cJSON_AddStringToObject(e, "code", j->error_code);
        cJSON_AddStringToObject(e, "message", j->error_message ? j->error_message : "");
    } else {
        cJSON_AddNullToObject(o, "error");
    }
    add_time(o, "created", j->created);
    add_time(o, "started", j->started);
    add_time(o, "finished", j->finished);
    cJSON_AddBoolToObject(o, "cancel_requested", j->cancel_requested);
    cJSON_AddNumberToObject(o, "attempts", j->attempts);
    cJSON_AddNumberToObject(o, "max_attempts", j->max_attempts);

    cJSON *l = cJSON_AddObjectToObject(o, "links");
    add_link(l, "self", j->id, "");
    add_link(l, "history", j->id, "/history");
    if (j->bvh_file)
        add_link(l, "bvh", j->id, "/bvh");
    if (j->result && strstr(j->result, "\"render\""))
        add_link(l, "render", j->id, "/render");
    if (j->image_file)
        add_link(l, "image", j->id, "/image.png");
    if (j->heatmap_file)
        add_link(l, "heatmap", j->id, "/heatmap.png");
    if (j->heatmap0_file)
        add_link(l, "heatmap_before", j->id, "/heatmap_before.png");
    return o;
}

int store_is_final(const char *status) { return job_state_final(status); }
