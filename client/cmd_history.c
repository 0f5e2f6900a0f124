/* cmd_history.c - `bvhopt history JOB [--csv|--json] [--plot out.svg]`: a
 * job's cost history (every page of /v1/jobs/{id}/history) as a table, CSV
 * or JSON, and its plot (cost and elapsed time over iterations) as SVG. */
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "commands.h"
#include "remote.h"
#include "remote_fetch.h"
#include "svg_plot.h"

#define PAGE_ROWS 100000

typedef struct hist {
    double *iter, *cost, *sec, *moved;
    size_t n, cap;
    char status[16];
} hist;

static void history_usage(FILE *f)
{
    fprintf(f,
            "usage: bvhopt history JOB [--csv | --json] [--plot out.svg]\n"
            "Prints the job's cost history: one row per iteration (0 = the built tree) with\n"
            "the SAH cost, the seconds since the optimization started and the nodes moved.\n"
            "  --csv              CSV with the header iteration,cost,seconds,moved\n"
            "  --json             {\"job_id\", \"status\", \"since\", \"history\": [...], \"next_since\"}\n"
            "  --plot FILE.svg    write an SVG plot: cost (left axis) and elapsed time (right\n"
            "                     axis) over the iterations, one point per row (histories over\n"
            "                     4000 rows: the lowest and highest row of each of 2000 buckets);\n"
            "                     without --csv / --json nothing else is printed\n");
    remote_usage(f);
}

static int hist_push(hist *h, double it, double c, double s, double m)
{
    if (h->n == h->cap) {
        size_t cap = h->cap ? h->cap * 2 : 1024;
        double *a = realloc(h->iter, cap * sizeof *a);
        if (a)
            h->iter = a;
        double *b = a ? realloc(h->cost, cap * sizeof *b) : NULL;
        if (b)
            h->cost = b;
        double *c2 = b ? realloc(h->sec, cap * sizeof *c2) : NULL;
        if (c2)
            h->sec = c2;
        double *d = c2 ? realloc(h->moved, cap * sizeof *d) : NULL;
        if (!d)
            return -1;
        h->moved = d;
        h->cap = cap;
    }
    h->iter[h->n] = it;
    h->cost[h->n] = c;
    h->sec[h->n] = s;
    h->moved[h->n] = m;
    h->n++;
    return 0;
}

static void hist_free(hist *h)
{
    free(h->iter);
    free(h->cost);
    free(h->sec);
    free(h->moved);
}

static int fetch(remote *r, const char *id, hist *h)
{
    uint64_t since = 0;
    for (;;) {
        char path[128];
        snprintf(path, sizeof path, "/v1/jobs/%s/history?since=%llu&limit=%d", id,
                 (unsigned long long)since, PAGE_ROWS);
        cJSON *pg;
        int ex = remote_json(r, "GET", path, NULL, id, NULL, &pg);
        if (ex)
            return ex;
        if (!h->status[0] && rj_str(pg, "status"))
            snprintf(h->status, sizeof h->status, "%s", rj_str(pg, "status"));
        const cJSON *rows = rj_get(pg, "history"), *it;
        size_t got = 0;
        cJSON_ArrayForEach(it, rows) {
            if (hist_push(h, rj_num(it, "iteration"), rj_num(it, "cost"), rj_num(it, "seconds"),
                          rj_num(it, "moved"))) {
                cJSON_Delete(pg);
                fprintf(stderr, "bvhopt history: out of memory\n");
                return EXIT_SERVER;
            }
            got++;
        }
        double next = rj_num(pg, "next_since");
        cJSON_Delete(pg);
        if (got < PAGE_ROWS || !(next > (double)since))
            return 0;
        since = (uint64_t)next;
    }
}

static int write_plot(const char *path, const char *id, const hist *h)
{
    remote_out o;
    if (remote_out_open(&o, "history", path))
        return EXIT_USAGE;
    svg_series s[2] = {{"SAH cost", "#1f77b4", h->cost, 0, 0},
                       {"elapsed time", "#d62728", h->sec, 1, 1}};
    char title[96];
    snprintf(title, sizeof title, "job %s: cost and elapsed time per iteration", id);
    svg_plot p = {title, "iteration", "SAH cost", "elapsed time (s)", h->iter, h->n, s, 2,
                  0, 0, 0};
    int bad = svg_plot_write(o.f, &p);
    if (bad)
        fprintf(stderr, "bvhopt history: writing %s: %s\n", path, strerror(errno));
    return remote_out_close(&o, "history", !bad) ? EXIT_USAGE : 0;
}

int cmd_history(int argc, char **argv)
{
    remote_opts ro = {0};
    const char *id = NULL, *plot = NULL;
    int csv = 0, json = 0;
    remote_flag flags[] = {{"--csv", &csv}, {"--json", &json}};
    remote_value values[] = {{"--plot", &plot}};
    remote_cmdline cl = {.cmd = "history", .usage = history_usage, .flags = flags, .nflags = 2,
                         .values = values, .nvalues = 1};
    int ex = remote_fetch_args(argc, argv, &cl, &ro, &id, NULL);
    if (ex)
        return ex < 0 ? 0 : ex;
    if (csv && json) {
        fprintf(stderr, "bvhopt history: --csv and --json exclude each other\n");
        return EXIT_USAGE;
    }
    remote r;
    if ((ex = remote_open(&r, &ro, "history")))
        return ex;
    hist h = {0};
    ex = fetch(&r, id, &h);
    remote_close(&r);
    char b1[40], b2[40];
    if (!ex && csv) {
        printf("iteration,cost,seconds,moved\n");
        for (size_t k = 0; k < h.n; k++)
            printf("%.0f,%s,%s,%.0f\n", h.iter[k], remote_fmt_num(b1, sizeof b1, h.cost[k]),
                   remote_fmt_num(b2, sizeof b2, h.sec[k]), h.moved[k]);
    } else if (!ex && json) {
        cJSON *o = cJSON_CreateObject(), *arr;
        cJSON_AddStringToObject(o, "job_id", id);
        cJSON_AddStringToObject(o, "status", h.status);
        cJSON_AddNumberToObject(o, "since", 0);
        arr = cJSON_AddArrayToObject(o, "history");
        for (size_t k = 0; arr && k < h.n; k++) {
            cJSON *row = cJSON_CreateObject();
            cJSON_AddNumberToObject(row, "iteration", h.iter[k]);
            cJSON_AddNumberToObject(row, "cost", h.cost[k]);
            cJSON_AddNumberToObject(row, "seconds", h.sec[k]);
            cJSON_AddNumberToObject(row, "moved", h.moved[k]);
            cJSON_AddItemToArray(arr, row);
        }
        cJSON_AddNumberToObject(o, "next_since", h.n ? h.iter[h.n - 1] + 1 : 0);
        ex = remote_print_json(o);
        cJSON_Delete(o);
    } else if (!ex && !plot) {
        printf("job %s (%s): %zu rows\n", id, h.status, h.n);
        printf("%10s  %16s  %10s  %8s\n", "ITERATION", "COST", "SECONDS", "MOVED");
        for (size_t k = 0; k < h.n; k++)
            printf("%10.0f  %16.8g  %10.4f  %8.0f\n", h.iter[k], h.cost[k], h.sec[k], h.moved[k]);
    }
    if (!ex && fflush(stdout) != 0) {
        fprintf(stderr, "bvhopt history: writing to stdout: %s\n", strerror(errno));
        ex = EXIT_SERVER;
    }
    if (!ex && plot) {
        if (h.n == 0) {
            fprintf(stderr, "bvhopt history: job %s has no history yet; no plot written\n", id);
            ex = EXIT_JOB_FAILED;
        } else {
            ex = write_plot(plot, id, &h);
        }
    }
    hist_free(&h);
    return ex;
}
