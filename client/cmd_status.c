/* cmd_status.c - `bvhopt status JOB...`, `bvhopt list` and `bvhopt cancel JOB...`. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli_args.h"
#include "commands.h"
#include "remote.h"
#include "remote_fetch.h"
#include "service_limits.h"

static const char *str_or(const cJSON *o, const char *path, const char *dflt)
{
    const char *s = rj_str(o, path);
    return s ? s : dflt;
}

/* Parses the command line shared by status and cancel: JOB... plus
 * connection options and (status) --json. Returns 0, -1 after --help, or an
 * exit status; the caller frees *ids. */
static int parse_jobs(int argc, char **argv, const char *cmd, void (*usage)(FILE *),
                      remote_opts *ro, int *as_json, const char ***ids, int *nids)
{
    *nids = 0;
    if (!(*ids = calloc((size_t)argc, sizeof **ids)))
        return EXIT_USAGE;
    remote_flag json = {"--json", as_json};
    remote_cmdline cl = {.cmd = cmd, .usage = usage, .flags = &json, .nflags = as_json ? 1 : 0};
    return remote_fetch_args(argc, argv, &cl, ro, *ids, nids);
}

/* ---- status ---- */

static void status_usage(FILE *f)
{
    fprintf(f, "usage: bvhopt status JOB... [--json]\n"
               "Shows each job: state, parameters, live progress, result summary, errors.\n"
               "  --json             print {\"jobs\": [job, ...]} (the server's job objects)\n");
    remote_usage(f);
}

static void print_job(const cJSON *j)
{
    const char *st = str_or(j, "status", "?");
    printf("job %s: %s%s\n", str_or(j, "id", "?"), st,
           rj_true(j, "cancel_requested") && !strcmp(st, "running") ? " (cancel requested)" : "");
    printf("  mesh      %s\n", str_or(j, "mesh_id", "?"));
    const cJSON *pr = rj_get(j, "params");
    char render[64] = "no render";
    if (cJSON_IsObject(rj_get(pr, "render")))
        snprintf(render, sizeof render, "render %.0fx%.0f", rj_num(pr, "render.width"),
                 rj_num(pr, "render.height"));
    printf("  params    %s, %s/%s batch %g, max %.0f iterations, time limit %g s, seed %.0f, "
           "%.0f thread(s), %s%s\n",
           str_or(pr, "builder", "?"), str_or(pr, "optimizer.method", "?"),
           str_or(pr, "optimizer.selection", "?"), rj_num(pr, "optimizer.batch"),
           rj_num(pr, "termination.max_iterations"), rj_num(pr, "termination.time_limit_s"),
           rj_num(pr, "seed"), rj_num(pr, "threads"), render,
           rj_true(pr, "collapse") ? ", collapse" : "");
    const cJSON *cl = rj_get(j, "clamped");
    if (cJSON_IsArray(cl) && cJSON_GetArraySize(cl) > 0) {
        printf("  clamped  ");
        const cJSON *it;
        cJSON_ArrayForEach(it, cl) printf(" %s", cJSON_IsString(it) ? it->valuestring : "?");
        printf(" (lowered to the server's caps)\n");
    }
    if (cJSON_IsObject(rj_get(j, "progress")))
        printf("  progress  iteration %.0f, cost %.6g, %.2f s\n", rj_num(j, "progress.iteration"),
               rj_num(j, "progress.cost"), rj_num(j, "progress.seconds"));
    const cJSON *res = rj_get(j, "result");
    if (cJSON_IsObject(res)) {
        double a = rj_num(res, "optimize.initial_cost"), b = rj_num(res, "final.cost");
        printf("  result    %.0f triangles: cost %.6g -> %.6g (%+.2f %%), %.0f iterations, "
               "%.2f s, stopped: %s\n",
               rj_num(res, "mesh.triangles"), a, b, a > 0 ? 100 * (b - a) / a : 0.0,
               rj_num(res, "optimize.iterations"), rj_num(res, "optimize.seconds"),
               str_or(res, "optimize.stop_reason", "?"));
        if (cJSON_IsObject(rj_get(res, "render")))
            printf("  render    before %.4f s, after %.4f s: %.1f %% faster\n",
                   rj_num(res, "render.before.seconds"), rj_num(res, "render.after.seconds"),
                   rj_num(res, "render.improvement_pct"));
    }
    if (cJSON_IsObject(rj_get(j, "error")))
        printf("  error     %s: %s\n", str_or(j, "error.code", "?"), str_or(j, "error.message", ""));
    printf("  created   %s", str_or(j, "created", "?"));
    if (rj_str(j, "started"))
        printf(", started %s", rj_str(j, "started"));
    if (rj_str(j, "finished"))
        printf(", finished %s", rj_str(j, "finished"));
    printf("\n");
}

int cmd_status(int argc, char **argv)
{
    remote_opts ro = {0};
    int as_json = 0, nids;
    const char **ids;
    int ex = parse_jobs(argc, argv, "status", status_usage, &ro, &as_json, &ids, &nids);
    if (ex) {
        free(ids);
        return ex < 0 ? 0 : ex;
    }
    remote r;
    if ((ex = remote_open(&r, &ro, "status"))) {
        free(ids);
        return ex;
    }
    cJSON *out = cJSON_CreateObject(), *arr = cJSON_AddArrayToObject(out, "jobs");
    for (int k = 0; k < nids; k++) {
        char path[64];
        snprintf(path, sizeof path, "/v1/jobs/%s", ids[k]);
        cJSON *job;
        int e = remote_json(&r, "GET", path, NULL, ids[k], NULL, &job);
        if (e) {
            if (!ex)
                ex = e;
            continue;
        }
        if (as_json)
            cJSON_AddItemToArray(arr, job);
        else {
            print_job(job);
            cJSON_Delete(job);
        }
    }
    if (as_json) {
        int e = remote_print_json(out);
        if (!ex)
            ex = e;
    }
    cJSON_Delete(out);
    remote_close(&r);
    free(ids);
    return ex;
}

/* ---- list ---- */

static void list_usage(FILE *f)
{
    fprintf(f, "usage: bvhopt list [--status S] [--mesh MESH_ID] [--limit N] [--json]\n"
               "Lists the server's jobs, oldest first (every page).\n"
               "  --status S         only queued | running | done | failed | cancelled | interrupted\n"
               "  --mesh MESH_ID     only the jobs of that mesh\n"
               "  --limit N          at most N jobs\n"
               "  --json             print {\"jobs\": [job, ...]} (the server's job objects)\n");
    remote_usage(f);
}

static void list_row(const cJSON *j)
{
    const cJSON *res = rj_get(j, "result");
    double a = rj_num(res, "optimize.initial_cost"), b = rj_num(res, "final.cost");
    double it = rj_num(j, "progress.iteration"), c = rj_num(j, "progress.cost");
    char cost[64] = "-", red[32] = "-", its[32] = "-";
    if (isfinite(b))
        snprintf(cost, sizeof cost, "%.6g", b);
    else if (isfinite(c))
        snprintf(cost, sizeof cost, "%.6g", c);
    if (isfinite(a) && isfinite(b) && a > 0)
        snprintf(red, sizeof red, "%+.2f", 100 * (b - a) / a);
    if (isfinite(it))
        snprintf(its, sizeof its, "%.0f", it);
    printf("%-22s  %-11s  %9s  %12s  %8s  %-22s  %s\n", str_or(j, "id", "?"),
           str_or(j, "status", "?"), its, cost, red, str_or(j, "mesh_id", "?"),
           str_or(j, "created", ""));
}

int cmd_list(int argc, char **argv)
{
    remote_opts ro = {0};
    const char *status = NULL, *mesh = NULL;
    uint64_t limit = 0;
    int as_json = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int rc = remote_option(argc, argv, &i, &ro);
        if (rc < 0)
            return EXIT_USAGE;
        if (rc > 0)
            continue;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            list_usage(stdout);
            return 0;
        } else if (!strcmp(a, "--json")) {
            as_json = 1;
        } else if (!strcmp(a, "--status")) {
            if (!(status = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
            if (!job_state_valid(status)) {
                char names[128];
                fprintf(stderr, "bvhopt list: --status: '%s' is not one of %s\n", status,
                        job_state_list(names, sizeof names));
                return EXIT_USAGE;
            }
        } else if (!strcmp(a, "--mesh")) {
            if (!(mesh = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
        } else if (!strcmp(a, "--limit")) {
            if (cli_u64(argc, argv, &i, 1, 1000000000, &limit))
                return EXIT_USAGE;
        } else {
            fprintf(stderr, "bvhopt list: unexpected argument '%s' (see bvhopt list --help)\n", a);
            return EXIT_USAGE;
        }
    }
    char mesh_q[200] = "";
    if (mesh) {
        char esc[160];
        if (hc_escape(mesh, esc, sizeof esc)) {
            fprintf(stderr, "bvhopt list: --mesh: '%s' is too long\n", mesh);
            return EXIT_USAGE;
        }
        snprintf(mesh_q, sizeof mesh_q, "&mesh_id=%s", esc);
    }
    remote r;
    int ex = remote_open(&r, &ro, "list");
    if (ex)
        return ex;
    cJSON *out = cJSON_CreateObject(), *arr = cJSON_AddArrayToObject(out, "jobs");
    char after[64] = "";
    uint64_t got = 0;
    for (int first = 1;; first = 0) {
        uint64_t page = 500;
        if (limit && limit - got < page)
            page = limit - got;
        char path[400];
        snprintf(path, sizeof path, "/v1/jobs?limit=%llu%s%s%s%s", (unsigned long long)page,
                 status ? "&status=" : "", status ? status : "", mesh_q,
                 after[0] ? "&after=" : "");
        if (after[0]) {
            size_t n = strlen(path);
            snprintf(path + n, sizeof path - n, "%s", after);
        }
        cJSON *pg;
        if ((ex = remote_json(&r, "GET", path, NULL, "listing jobs", NULL, &pg)))
            break;
        const cJSON *jobs = rj_get(pg, "jobs"), *it;
        if (first && !as_json)
            printf("%-22s  %-11s  %9s  %12s  %8s  %-22s  %s\n", "JOB", "STATUS", "ITER", "COST",
                   "CHANGE%", "MESH", "CREATED");
        cJSON_ArrayForEach(it, jobs) {
            if (as_json)
                cJSON_AddItemToArray(arr, cJSON_Duplicate(it, 1));
            else
                list_row(it);
            got++;
        }
        const char *next = rj_str(pg, "next");
        int more = next && remote_job_id_ok(next) && (!limit || got < limit) &&
                   cJSON_GetArraySize(jobs) > 0;
        if (more)
            snprintf(after, sizeof after, "%s", next);
        cJSON_Delete(pg);
        if (!more)
            break;
    }
    if (!ex && as_json)
        ex = remote_print_json(out);
    cJSON_Delete(out);
    remote_close(&r);
    return ex;
}

/* ---- cancel ---- */

static void cancel_usage(FILE *f)
{
    fprintf(f, "usage: bvhopt cancel JOB...\n"
               "Cancels queued jobs at once and asks running ones to stop (they keep their\n"
               "history). Prints each job's state afterwards. A job that already finished\n"
               "is an error (HTTP 409, exit 3).\n");
    remote_usage(f);
}

int cmd_cancel(int argc, char **argv)
{
    remote_opts ro = {0};
    int nids;
    const char **ids;
    int ex = parse_jobs(argc, argv, "cancel", cancel_usage, &ro, NULL, &ids, &nids);
    if (ex) {
        free(ids);
        return ex < 0 ? 0 : ex;
    }
    remote r;
    if ((ex = remote_open(&r, &ro, "cancel"))) {
        free(ids);
        return ex;
    }
    for (int k = 0; k < nids; k++) {
        char path[64];
        snprintf(path, sizeof path, "/v1/jobs/%s", ids[k]);
        cJSON *job;
        long code = 0;
        int e = remote_json(&r, "DELETE", path, NULL, ids[k], &code, &job);
        if (e) {
            if (!ex)
                ex = e;
            continue;
        }
        const char *st = str_or(job, "status", "?");
        if (code == 202)
            printf("%s: cancel requested; still stopping (status %s)\n", ids[k], st);
        else
            printf("%s: %s\n", ids[k], st);
        cJSON_Delete(job);
    }
    remote_close(&r);
    free(ids);
    return ex;
}
