/* cmd_batch.c - `bvhopt batch DIR|LIST [options]`: remote optimization of many
 * meshes with at most --parallel N jobs in flight (a mesh is uploaded when
 * its job is about to be submitted), the progress display while they run,
 * and a summary table at the end (text, --csv or --json). */
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>

#include "cli_args.h"
#include "cli_job.h"
#include "commands.h"
#include "remote.h"
#include "remote_params.h"
#include "remote_submit.h"
#include "remote_wait.h"

typedef struct scene {
    char *path;
    const char *name;    /* basename of path */
    double triangles;    /* from the upload answer, NAN before */
    char state[16];      /* "" pending, "rejected", "submitted" */
    char error[600];
} scene;

typedef struct scene_list {
    scene *s;
    size_t n, cap;
} scene_list;

static void batch_usage(FILE *f)
{
    fprintf(f,
            "usage: bvhopt [--server URL] [--token T] batch DIR|LIST [options]\n"
            "Optimizes many meshes on the server, one job each, and prints a summary table:\n"
            "scene, triangles, status, SAH cost before / after, reduction %%, build and\n"
            "optimization seconds, iterations, wall seconds (submit to end) and the render\n"
            "improvement %% (with --render).\n"
            "  DIR                every *.obj, *.ply, *.stl, *.off file in DIR, by name\n"
            "  LIST               a file naming one mesh per line (relative to the list's\n"
            "                     directory; blank lines and lines starting with # skipped);\n"
            "                     '-' reads the list from stdin\n"
            "  --parallel N       at most N jobs queued or running at a time (default 2)\n"
            "  --csv | --json     the summary as CSV or JSON instead of a table\n"
            "  --quiet            no progress display\n"
            "  --cancel-on-interrupt  Ctrl-C cancels the jobs in flight without asking\n"
            "  --format F         obj | ply | stl | off | auto: the meshes' format\n"
            "  --keep-heatmap     with --render: keep the heat maps on the server\n"
            "A mesh the server rejects is reported in the table and the batch goes on.\n"
            "Exit status 1 when any scene did not finish 'done'.\n");
    cli_job_usage(f);
    remote_usage(f);
}

static int is_mesh_name(const char *name)
{
    const char *dot = strrchr(name, '.');
    return dot && (!strcasecmp(dot, ".obj") || !strcasecmp(dot, ".ply") ||
                   !strcasecmp(dot, ".stl") || !strcasecmp(dot, ".off"));
}

static int add_scene(scene_list *l, const char *dir, const char *file)
{
    if (l->n == l->cap) {
        size_t cap = l->cap ? l->cap * 2 : 16;
        scene *s = realloc(l->s, cap * sizeof *s);
        if (!s)
            return -1;
        l->s = s;
        l->cap = cap;
    }
    size_t len = (dir ? strlen(dir) + 1 : 0) + strlen(file) + 1;
    char *p = malloc(len);
    if (!p)
        return -1;
    if (dir && file[0] != '/')
        snprintf(p, len, "%s/%s", dir, file);
    else
        snprintf(p, len, "%s", file);
    scene *s = &l->s[l->n++];
    memset(s, 0, sizeof *s);
    s->path = p;
    const char *slash = strrchr(p, '/');
    s->name = slash ? slash + 1 : p;
    s->triangles = NAN;
    return 0;
}

static int by_path(const void *a, const void *b)
{
    return strcmp(((const scene *)a)->path, ((const scene *)b)->path);
}

/* Fills l from a directory or a list file. 0, or EXIT_USAGE after a message. */
static int load_scenes(const char *src, scene_list *l)
{
    struct stat st;
    if (strcmp(src, "-") && stat(src, &st) != 0) {
        fprintf(stderr, "bvhopt batch: %s: %s\n", src, strerror(errno));
        return EXIT_USAGE;
    }
    if (strcmp(src, "-") && S_ISDIR(st.st_mode)) {
        DIR *d = opendir(src);
        if (!d) {
            fprintf(stderr, "bvhopt batch: %s: %s\n", src, strerror(errno));
            return EXIT_USAGE;
        }
        struct dirent *e;
        int bad = 0;
        while (!bad && (e = readdir(d)))
            if (e->d_name[0] != '.' && is_mesh_name(e->d_name))
                bad = add_scene(l, src, e->d_name);
        closedir(d);
        if (bad) {
            fprintf(stderr, "bvhopt batch: out of memory\n");
            return EXIT_USAGE;
        }
        qsort(l->s, l->n, sizeof *l->s, by_path);
        for (size_t k = 0; k < l->n; k++) { /* names point into the moved paths */
            const char *slash = strrchr(l->s[k].path, '/');
            l->s[k].name = slash ? slash + 1 : l->s[k].path;
        }
    } else {
        FILE *f = strcmp(src, "-") ? fopen(src, "r") : stdin;
        if (!f) {
            fprintf(stderr, "bvhopt batch: %s: %s\n", src, strerror(errno));
            return EXIT_USAGE;
        }
        char dir[4096] = "";
        const char *slash = strrchr(src, '/');
        if (slash && strcmp(src, "-"))
            snprintf(dir, sizeof dir, "%.*s", (int)(slash - src), src);
        char line[4096];
        int bad = 0;
        while (!bad && fgets(line, sizeof line, f)) {
            size_t n = strlen(line);
            while (n > 0 && (line[n - 1] == '\n' || line[n - 1] == '\r' || line[n - 1] == ' ' ||
                             line[n - 1] == '\t'))
                line[--n] = 0;
            char *p = line;
            while (*p == ' ' || *p == '\t')
                p++;
            if (*p && *p != '#')
                bad = add_scene(l, dir[0] ? dir : NULL, p);
        }
        if (f != stdin)
            fclose(f);
        if (bad) {
            fprintf(stderr, "bvhopt batch: out of memory\n");
            return EXIT_USAGE;
        }
    }
    if (l->n == 0) {
        fprintf(stderr, "bvhopt batch: %s: no meshes (*.obj, *.ply, *.stl, *.off)\n", src);
        return EXIT_USAGE;
    }
    return 0;
}

/* ---- the summary ---- */

typedef struct row {
    const char *status, *error;
    double tris, before, after, red, build_s, opt_s, iters, wall_s, render;
} row;

static row make_row(const scene *s, const rjob *j)
{
    row r;
    const cJSON *job = j->job;
    r.status = s->state[0] && strcmp(s->state, "submitted") ? s->state
               : j->job                                    ? rjob_status(j)
                                                           : "not_submitted";
    if (!r.status[0])
        r.status = "unknown";
    r.error = s->error[0] ? s->error : rj_str(job, "error.message");
    r.tris = rj_num(job, "result.mesh.triangles");
    if (!isfinite(r.tris))
        r.tris = s->triangles;
    r.before = rj_num(job, "result.optimize.initial_cost");
    r.after = rj_num(job, "result.final.cost");
    r.red = isfinite(r.before) && isfinite(r.after) && r.before > 0
                ? 100 * (r.before - r.after) / r.before
                : NAN;
    r.build_s = rj_num(job, "result.build.seconds");
    r.opt_s = rj_num(job, "result.optimize.seconds");
    r.iters = rj_num(job, "result.optimize.iterations");
    r.wall_s = j->final && j->t_submit > 0 ? j->t_final - j->t_submit : NAN;
    r.render = rj_num(job, "result.render.improvement_pct");
    return r;
}

static const char *cell(char *buf, size_t len, const char *fmt, double x)
{
    if (!isfinite(x))
        snprintf(buf, len, "-");
    else
        snprintf(buf, len, fmt, x);
    return buf;
}

static void print_text(const scene_list *l, const rjob *jobs)
{
    size_t w = 5;
    for (size_t k = 0; k < l->n; k++)
        if (strlen(l->s[k].name) > w)
            w = strlen(l->s[k].name);
    if (w > 40)
        w = 40;
    printf("%-*s  %9s  %-11s  %12s  %12s  %8s  %8s  %8s  %7s  %8s  %8s\n", (int)w, "SCENE",
           "TRIS", "STATUS", "COST BEFORE", "COST AFTER", "REDUCED%", "BUILD S", "OPT S", "ITERS",
           "WALL S", "RENDER%");
    size_t done = 0, nred = 0;
    double sum_red = 0;
    char c[11][48];
    for (size_t k = 0; k < l->n; k++) {
        row r = make_row(&l->s[k], &jobs[k]);
        printf("%-*.*s  %9s  %-11s  %12s  %12s  %8s  %8s  %8s  %7s  %8s  %8s\n", (int)w, (int)w,
               l->s[k].name, cell(c[0], 48, "%.0f", r.tris), r.status,
               cell(c[1], 48, "%.6g", r.before), cell(c[2], 48, "%.6g", r.after),
               cell(c[3], 48, "%.2f", r.red), cell(c[4], 48, "%.3f", r.build_s),
               cell(c[5], 48, "%.3f", r.opt_s), cell(c[6], 48, "%.0f", r.iters),
               cell(c[7], 48, "%.2f", r.wall_s), cell(c[8], 48, "%+.1f", r.render));
        done += !strcmp(r.status, "done");
        if (!strcmp(r.status, "done") && isfinite(r.red)) {
            sum_red += r.red;
            nred++;
        }
    }
    printf("%zu scene(s): %zu done, %zu not done", l->n, done, l->n - done);
    if (nred)
        printf("; mean cost reduction %.2f %%", sum_red / (double)nred);
    printf("\n");
    for (size_t k = 0; k < l->n; k++) {
        row r = make_row(&l->s[k], &jobs[k]);
        if (r.error && strcmp(r.status, "done"))
            printf("  %s: %s\n", l->s[k].name, r.error);
    }
}

static void csv_str(const char *s)
{
    if (!s)
        return;
    if (!strpbrk(s, ",\"\n\r")) {
        fputs(s, stdout);
        return;
    }
    putchar('"');
    for (; *s; s++) {
        if (*s == '"')
            putchar('"');
        putchar(*s);
    }
    putchar('"');
}

static void csv_num(double x, int last)
{
    char b[40];
    if (isfinite(x))
        fputs(remote_fmt_num(b, sizeof b, x), stdout);
    putchar(last ? '\n' : ',');
}

static void print_csv(const scene_list *l, const rjob *jobs)
{
    printf("scene,path,job_id,status,triangles,cost_before,cost_after,reduction_pct,"
           "build_seconds,optimize_seconds,iterations,wall_seconds,render_improvement_pct,error\n");
    for (size_t k = 0; k < l->n; k++) {
        row r = make_row(&l->s[k], &jobs[k]);
        csv_str(l->s[k].name);
        putchar(',');
        csv_str(l->s[k].path);
        printf(",%s,%s,", jobs[k].id, r.status);
        csv_num(r.tris, 0);
        csv_num(r.before, 0);
        csv_num(r.after, 0);
        csv_num(r.red, 0);
        csv_num(r.build_s, 0);
        csv_num(r.opt_s, 0);
        csv_num(r.iters, 0);
        csv_num(r.wall_s, 0);
        csv_num(r.render, 0);
        csv_str(r.error);
        putchar('\n');
    }
}

static void sum_num(cJSON *o, const char *key, double x)
{
    if (isfinite(x))
        cJSON_AddNumberToObject(o, key, x);
    else
        cJSON_AddNullToObject(o, key);
}

static int print_json(const scene_list *l, const rjob *jobs, double wall)
{
    cJSON *o = cJSON_CreateObject(), *arr = cJSON_AddArrayToObject(o, "scenes");
    size_t done = 0, nred = 0;
    double sum_red = 0;
    for (size_t k = 0; arr && k < l->n; k++) {
        row r = make_row(&l->s[k], &jobs[k]);
        cJSON *s = cJSON_CreateObject();
        cJSON_AddStringToObject(s, "scene", l->s[k].name);
        cJSON_AddStringToObject(s, "path", l->s[k].path);
        if (jobs[k].id[0])
            cJSON_AddStringToObject(s, "job_id", jobs[k].id);
        else
            cJSON_AddNullToObject(s, "job_id");
        cJSON_AddStringToObject(s, "status", r.status);
        sum_num(s, "triangles", r.tris);
        sum_num(s, "cost_before", r.before);
        sum_num(s, "cost_after", r.after);
        sum_num(s, "reduction_pct", r.red);
        sum_num(s, "build_seconds", r.build_s);
        sum_num(s, "optimize_seconds", r.opt_s);
        sum_num(s, "iterations", r.iters);
        sum_num(s, "wall_seconds", r.wall_s);
        sum_num(s, "render_improvement_pct", r.render);
        if (r.error)
            cJSON_AddStringToObject(s, "error", r.error);
        else
            cJSON_AddNullToObject(s, "error");
        cJSON_AddItemToArray(arr, s);
        done += !strcmp(r.status, "done");
        if (!strcmp(r.status, "done") && isfinite(r.red)) {
            sum_red += r.red;
            nred++;
        }
    }
    cJSON *sum = cJSON_AddObjectToObject(o, "summary");
    cJSON_AddNumberToObject(sum, "scenes", (double)l->n);
    cJSON_AddNumberToObject(sum, "done", (double)done);
    cJSON_AddNumberToObject(sum, "not_done", (double)(l->n - done));
    sum_num(sum, "mean_reduction_pct", nred ? sum_red / (double)nred : NAN);
    cJSON_AddNumberToObject(sum, "wall_seconds", wall);
    int ex = remote_print_json(o);
    cJSON_Delete(o);
    return ex;
}

/* ---- the run ---- */

typedef struct batch_opts {
    uint64_t parallel;
    const char *format;
    int quiet, cancel_int;
    int noted; /* a job was submitted: notes on the caps were printed */
} batch_opts;

/* Uploads scene k and submits its job. 0 (also when the server rejected the
 * mesh: recorded in the scene), or the exit status that ends the batch. */
static int start_scene(remote *r, rwatch *w, const cJSON *request, batch_opts *o,
                       scene *s, rjob *j)
{
    cJSON *mesh;
    rwatch_clear(w);
    int ex = remote_upload(r, s->path, o->format, &mesh, s->error, sizeof s->error);
    if (ex == EXIT_USAGE) {
        snprintf(s->state, sizeof s->state, "rejected");
        return 0;
    }
    if (ex)
        return ex;
    s->triangles = rj_num(mesh, "triangles");
    cJSON *job;
    /* the caps are the same for every job: their note once */
    ex = remote_submit(r, request, rj_str(mesh, "id"), s->path, o->quiet || o->noted, &job);
    cJSON_Delete(mesh);
    if (ex)
        return ex;
    snprintf(s->state, sizeof s->state, "submitted");
    o->noted = 1;
    j->t_submit = remote_now();
    rjob_set(j, job);
    return 0;
}

static int run_batch(remote *r, scene_list *l, rjob *jobs, const cJSON *request,
                     batch_opts *o)
{
    rwatch w;
    rwatch_begin(&w, r, o->cancel_int, o->quiet);
    size_t next = 0;
    int ex = 0;
    for (;;) {
        size_t inflight = 0, finished = 0;
        for (size_t k = 0; k < next; k++) {
            inflight += jobs[k].id[0] && !jobs[k].final;
            finished += !jobs[k].id[0] || jobs[k].final;
        }
        while (!ex && inflight < o->parallel && next < l->n) {
            ex = start_scene(r, &w, request, o, &l->s[next], &jobs[next]);
            if (!ex && jobs[next].id[0])
                inflight++;
            else if (!ex)
                finished++;
            next++;
        }
        if (ex)
            break;
        if ((ex = rwatch_poll(&w, jobs, next)))
            break;
        inflight = finished = 0;
        for (size_t k = 0; k < next; k++) {
            inflight += jobs[k].id[0] && !jobs[k].final;
            finished += !jobs[k].id[0] || jobs[k].final;
        }
        char header[160];
        snprintf(header, sizeof header, "batch: %zu of %zu finished, %zu in flight, %zu waiting",
                 finished, l->n, inflight, l->n - next);
        rwatch_draw(&w, jobs, next, header);
        if (next == l->n && inflight == 0)
            break;
        if (inflight >= o->parallel || next == l->n)
            rwatch_sleep(&w);
        if ((ex = rwatch_interrupted(&w, jobs, next)))
            break;
    }
    rwatch_end(&w);
    if (ex && ex != 130) {
        size_t open = 0;
        for (size_t k = 0; k < next; k++)
            open += jobs[k].id[0] && !jobs[k].final;
        if (open)
            fprintf(stderr, "bvhopt batch: stopped; %zu job(s) may still run on the server\n",
                    open);
    }
    return ex;
}

int cmd_batch(int argc, char **argv)
{
    job_params p;
    job_params_default(&p);
    remote_opts ro = {0};
    batch_opts bo = {2, NULL, 0, 0, 0};
    const char *src = NULL;
    int csv = 0, json = 0, heatmap = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int rc = cli_job_option(argc, argv, &i, &p);
        if (rc == 0)
            rc = remote_option(argc, argv, &i, &ro);
        if (rc < 0)
            return EXIT_USAGE;
        if (rc > 0)
            continue;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            batch_usage(stdout);
            return 0;
        } else if (!strcmp(a, "--parallel")) {
            if (cli_u64(argc, argv, &i, 1, 1000, &bo.parallel))
                return EXIT_USAGE;
        } else if (!strcmp(a, "--csv")) {
            csv = 1;
        } else if (!strcmp(a, "--json")) {
            json = 1;
        } else if (!strcmp(a, "--quiet")) {
            bo.quiet = 1;
        } else if (!strcmp(a, "--cancel-on-interrupt")) {
            bo.cancel_int = 1;
        } else if (!strcmp(a, "--keep-heatmap")) {
            heatmap = p.want_heatmap = 1;
        } else if (!strcmp(a, "--format")) {
            mesh_format mf;
            if (!(bo.format = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
            if (mesh_format_parse(bo.format, &mf)) {
                fprintf(stderr, "bvhopt batch: --format: unknown mesh format '%s'\n", bo.format);
                return EXIT_USAGE;
            }
        } else if (a[0] == '-' && a[1]) {
            fprintf(stderr, "bvhopt batch: unknown option '%s' (see bvhopt batch --help)\n", a);
            return EXIT_USAGE;
        } else if (src) {
            fprintf(stderr, "bvhopt batch: one DIR or LIST ('%s' and '%s')\n", src, a);
            return EXIT_USAGE;
        } else {
            src = a;
        }
    }
    if (!src) {
        batch_usage(stderr);
        return EXIT_USAGE;
    }
    if (csv && json) {
        fprintf(stderr, "bvhopt batch: --csv and --json exclude each other\n");
        return EXIT_USAGE;
    }
    if (heatmap && !p.render) {
        fprintf(stderr, "bvhopt batch: --keep-heatmap needs --render WxH\n");
        return EXIT_USAGE;
    }
    char err[512];
    if (job_params_check(&p, err, sizeof err)) {
        fprintf(stderr, "bvhopt batch: %s\n", err);
        return EXIT_USAGE;
    }
    cJSON *request = remote_job_request(&p, NULL, err, sizeof err);
    if (!request) {
        fprintf(stderr, "bvhopt batch: %s\n", err);
        return EXIT_USAGE;
    }
    scene_list l = {0};
    int ex = load_scenes(src, &l);
    rjob *jobs = ex ? NULL : calloc(l.n, sizeof *jobs);
    if (!ex && !jobs)
        ex = EXIT_USAGE;
    remote r;
    int opened = 0;
    if (!ex && !(ex = remote_open(&r, &ro, "batch")))
        opened = 1;
    if (opened) {
        for (size_t k = 0; k < l.n; k++)
            rjob_init(&jobs[k], l.s[k].name);
        double t0 = remote_now();
        ex = run_batch(&r, &l, jobs, request, &bo);
        double wall = remote_now() - t0;
        if (csv)
            print_csv(&l, jobs);
        else if (json) {
            int jx = print_json(&l, jobs, wall);
            if (!ex)
                ex = jx;
        } else
            print_text(&l, jobs);
        if (fflush(stdout) != 0 && !ex)
            ex = EXIT_SERVER;
        if (!ex)
            for (size_t k = 0; k < l.n; k++)
                if (!rjob_done(&jobs[k]))
                    ex = EXIT_JOB_FAILED;
        remote_close(&r);
    }
    for (size_t k = 0; k < l.n; k++) {
        if (jobs)
            rjob_free(&jobs[k]);
        free(l.s[k].path);
    }
    free(jobs);
    free(l.s);
    cJSON_Delete(request);
    return ex;
}
