/* batchstore.c - batch rows in memory, the API's batch object and the
 * evaluation table (see batchstore.h). */
#include "batchstore.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "json_util.h"
#include "service_limits.h"
#include "util.h"

void batch_row_free(batch_row *b)
{
    free(b->request);
    free(b->limits);
    memset(b, 0, sizeof *b);
}

static int64_t finals(const batch_row *b)
{
    int64_t n = 0;
    for (int i = 0; i < JOB_STATE_COUNT; i++)
        if (job_state_final(job_state_name(i)))
            n += b->counts[i];
    return n;
}

static int64_t count_of(const batch_row *b, const char *state)
{
    for (int i = 0; i < JOB_STATE_COUNT; i++)
        if (!strcmp(job_state_name(i), state))
            return b->counts[i];
    return 0;
}

int batch_final(const batch_row *b) { return finals(b) >= b->total; }

const char *batch_status(const batch_row *b)
{
    int64_t fin = finals(b);
    if (fin >= b->total)
        return count_of(b, "done") == b->total ? "done"
               : b->cancel_requested           ? "cancelled"
                                               : "failed";
    if (fin > 0 || count_of(b, "running") > 0)
        return "running";
    return "queued";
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

static void add_num(cJSON *o, const char *key, double x)
{
    if (isfinite(x))
        cJSON_AddNumberToObject(o, key, x);
    else
        cJSON_AddNullToObject(o, key);
}

static void add_link(cJSON *l, const char *key, const char *id, const char *suffix)
{
    char url[96];
    snprintf(url, sizeof url, "/v1/batches/%s%s", id, suffix);
    cJSON_AddStringToObject(l, key, url);
}

cJSON *batch_json(const batch_row *b, cJSON *job_ids, int64_t now_ms)
{
    cJSON *o = cJSON_CreateObject();
    if (!o) {
        cJSON_Delete(job_ids);
        return NULL;
    }
    cJSON_AddStringToObject(o, "id", b->id);
    cJSON_AddStringToObject(o, "status", batch_status(b));
    cJSON_AddNumberToObject(o, "total", (double)b->total);
    cJSON *c = cJSON_AddObjectToObject(o, "counts");
    for (int i = 0; c && i < JOB_STATE_COUNT; i++)
        cJSON_AddNumberToObject(c, job_state_name(i), (double)b->counts[i]);
    int64_t fin = finals(b), left = b->total - fin;
    add_num(o, "progress", b->total ? (double)fin / (double)b->total : 1.0);
    /* ETA: the rate at which this batch's own jobs finished since its first
     * one started (so the daemons' parallelism is in it), over what is left */
    double eta = NAN;
    if (left <= 0)
        eta = 0;
    else if (b->ran > 0 && b->first_started > 0 && now_ms > b->first_started)
        eta = (double)left * ((double)(now_ms - b->first_started) / 1000.0) / (double)b->ran;
    add_num(o, "eta_s", eta);
    add_num(o, "mean_job_seconds", b->ran > 0 ? b->run_seconds / (double)b->ran : NAN);
    cJSON *req = b->request ? json_parse_trusted(b->request) : NULL;
    const char *keys[] = {"params", "overrides", "skip_done"};
    for (int k = 0; k < 3; k++) {
        cJSON *v = req ? cJSON_DetachItemFromObjectCaseSensitive(req, keys[k]) : NULL;
        if (v)
            cJSON_AddItemToObject(o, keys[k], v);
        else if (k == 2)
            cJSON_AddFalseToObject(o, keys[k]);
        else
            cJSON_AddObjectToObject(o, keys[k]);
    }
    cJSON_Delete(req);
    cJSON *lim = b->limits ? json_parse_trusted(b->limits) : NULL;
    if (lim)
        cJSON_AddItemToObject(o, "limits", lim);
    else
        cJSON_AddObjectToObject(o, "limits");
    add_time(o, "created", b->created);
    add_time(o, "started", b->first_started);
    add_time(o, "finished", left <= 0 ? b->last_finished : 0);
    cJSON_AddBoolToObject(o, "cancel_requested", b->cancel_requested);
    if (job_ids)
        cJSON_AddItemToObject(o, "jobs", job_ids);
    cJSON *l = cJSON_AddObjectToObject(o, "links");
    add_link(l, "self", b->id, "");
    add_link(l, "table", b->id, "/table");
    add_link(l, "table_csv", b->id, "/table?format=csv");
    return o;
}

/* ---- the table ---- */

const char *const batch_table_columns[] = {
    "scene", "mesh_id", "job_id", "status", "triangles", "cost_before", "cost_after",
    "change_pct", "build_seconds", "optimize_seconds", "iterations", "stop_reason",
    "render_gain_fast_pct", "render_gain_binary_pct", "nodes_per_ray_fast_before",
    "nodes_per_ray_fast_after", "nodes_per_ray_binary_before", "nodes_per_ray_binary_after",
    NULL};

/* result member at a dotted path, as a number (NAN when absent / null). */
static double num_at(const cJSON *o, const char *path)
{
    char key[64];
    while (o && *path) {
        size_t n = strcspn(path, ".");
        snprintf(key, sizeof key, "%.*s", (int)n, path);
        o = cJSON_GetObjectItemCaseSensitive(o, key);
        path += n + (path[n] == '.');
    }
    return o && cJSON_IsNumber(o) ? o->valuedouble : NAN;
}

static const char *str_at(const cJSON *o, const char *a, const char *b)
{
    o = o ? cJSON_GetObjectItemCaseSensitive(o, a) : NULL;
    o = o ? cJSON_GetObjectItemCaseSensitive(o, b) : NULL;
    return o && cJSON_IsString(o) ? o->valuestring : NULL;
}

/* the copy keeps the job's double exactly (cJSON prints it round-trip) */
static void add_copy(cJSON *row, const char *key, const cJSON *res, const char *path)
{
    add_num(row, key, num_at(res, path));
}

cJSON *batch_table_row(const job_row *j, const char *mesh_name)
{
    cJSON *row = cJSON_CreateObject();
    if (!row)
        return NULL;
    cJSON_AddStringToObject(row, "scene", mesh_name && mesh_name[0] ? mesh_name : j->mesh_id);
    cJSON_AddStringToObject(row, "mesh_id", j->mesh_id);
    cJSON_AddStringToObject(row, "job_id", j->id);
    cJSON_AddStringToObject(row, "status", j->status);
    cJSON *res = j->result ? json_parse_trusted(j->result) : NULL;
    add_copy(row, "triangles", res, "mesh.triangles");
    double before = num_at(res, "build.cost"), after = num_at(res, "final.cost");
    add_num(row, "cost_before", before);
    add_num(row, "cost_after", after);
    add_num(row, "change_pct", before > 0 ? 100.0 * (after - before) / before : NAN);
    add_copy(row, "build_seconds", res, "build.seconds");
    add_copy(row, "optimize_seconds", res, "optimize.seconds");
    add_copy(row, "iterations", res, "optimize.iterations");
    const char *stop = str_at(res, "optimize", "stop_reason");
    if (stop)
        cJSON_AddStringToObject(row, "stop_reason", stop);
    else
        cJSON_AddNullToObject(row, "stop_reason");
    add_copy(row, "render_gain_fast_pct", res, "render.gain.fast.total.improvement_pct");
    add_copy(row, "render_gain_binary_pct", res, "render.gain.binary.total.improvement_pct");
    add_copy(row, "nodes_per_ray_fast_before", res, "render.before.walks.fast.nodes_per_ray");
    add_copy(row, "nodes_per_ray_fast_after", res, "render.after.walks.fast.nodes_per_ray");
    add_copy(row, "nodes_per_ray_binary_before", res,
             "render.before.walks.binary.nodes_per_ray");
    add_copy(row, "nodes_per_ray_binary_after", res, "render.after.walks.binary.nodes_per_ray");
    cJSON_Delete(res);
    return row;
}

static int put(char **buf, size_t *len, size_t *cap, const char *s, size_t n)
{
    if (*len + n + 1 > *cap) {
        size_t c = *cap ? *cap : 4096;
        while (*len + n + 1 > c)
            c *= 2;
        char *p = realloc(*buf, c);
        if (!p)
            return -1;
        *buf = p;
        *cap = c;
    }
    memcpy(*buf + *len, s, n);
    *len += n;
    (*buf)[*len] = 0;
    return 0;
}

int batch_table_csv_row(const cJSON *row, char **buf, size_t *len, size_t *cap)
{
    int rc = 0;
    for (int k = 0; batch_table_columns[k] && !rc; k++) {
        if (k)
            rc = put(buf, len, cap, ",", 1);
        const cJSON *v = cJSON_GetObjectItemCaseSensitive(row, batch_table_columns[k]);
        if (cJSON_IsNumber(v)) { /* printed as the JSON answers print it: the same text */
            char *t = cJSON_PrintUnformatted(v);
            rc = rc || !t || put(buf, len, cap, t, strlen(t));
            free(t);
        } else if (cJSON_IsString(v)) {
            const char *s = v->valuestring;
            if (!strpbrk(s, ",\"\r\n")) {
                rc = rc || put(buf, len, cap, s, strlen(s));
                continue;
            }
            rc = rc || put(buf, len, cap, "\"", 1);
            for (; *s && !rc; s++)
                rc = *s == '"' ? put(buf, len, cap, "\"\"", 2) : put(buf, len, cap, s, 1);
            rc = rc || put(buf, len, cap, "\"", 1);
        }
    }
    return rc || put(buf, len, cap, "\n", 1);
}
