/* cmd_batch.c - `bvhopt batch DIR|LIST [options]`: remote optimization of many
 * meshes as one server-side batch (POST /v1/batches: the meshes are uploaded,
 * then one request queues a job for each), the batch's progress while it
 * runs, and its evaluation table at the end (text, --csv or --json);
 * `bvhopt batch --resume ID` reattaches to a batch. */
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#include "cli_args.h"
#include "cli_job.h"
#include "commands.h"
#include "remote.h"
#include "remote_params.h"
#include "remote_submit.h"
#include "remote_batch.h"

typedef struct scene {
    char *path;
    const char *name;    /* basename of path */
    char mesh_id[32];    /* from the upload answer, "" before */
    char state[16];      /* "" pending, "rejected", "duplicate", "uploaded" */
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
            "       bvhopt [--server URL] [--token T] batch --resume BATCH_ID [--csv | --json]\n"
            "Optimizes many meshes on the server as one batch (POST /v1/batches): uploads\n"
            "them, queues one job per mesh with the same options, shows the batch's progress\n"
            "and prints its evaluation table: scene, triangles, status, SAH cost before /\n"
            "after, change %%, build and optimization seconds, iterations, stop reason, render\n"
            "gain %% of the fast and the binary walk, nodes per ray before -> after (with\n"
            "--render). The server's queue shares its workers fairly between batches and\n"
            "single jobs.\n"
            "  DIR                every *.obj, *.ply, *.stl, *.off file in DIR, by name\n"
            "  LIST               a file naming one mesh per line (relative to the list's\n"
            "                     directory; blank lines and lines starting with # skipped);\n"
            "                     '-' reads the list from stdin\n"
            "  --resume BATCH_ID  reattach to a batch submitted before (after Ctrl-C, a lost\n"
            "                     connection, from another machine): follow it, print its table\n"
            "  --skip-done        meshes (same content, by SHA-256) that already have a done job\n"
            "                     with exactly the same parameters are not run again: the batch\n"
            "                     reuses those jobs (rerun an interrupted batch command with it)\n"
            "  --csv | --json     the table as the server's CSV or JSON instead of text\n"
            "  --quiet            no progress display\n"
            "  --cancel-on-interrupt  Ctrl-C cancels the batch without asking\n"
            "  --format F         obj | ply | stl | off | auto: the meshes' format\n"
            "  --keep-heatmap     with --render: keep the heat maps on the server\n"
            "A mesh the server rejects is reported on stderr and the batch goes on without it;\n"
            "files with the same content run once. The batch id is printed on stderr when it\n"
            "is submitted. Exit status 1 when a mesh was rejected or a job did not finish\n"
            "'done'; 130 after Ctrl-C (the batch keeps running unless cancelled).\n");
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

/* ---- the run ---- */

typedef struct batch_opts {
    const char *format, *resume;
    int quiet, cancel_int, skip_done, table; /* table: RB_TEXT, RB_CSV, RB_JSON */
} batch_opts;

/* Uploads every scene; fills mesh ids, marks rejected ones and files with the
 * same content as an earlier one. The number uploaded, or -(exit status). */
static long upload_all(remote *r, scene_list *l, const batch_opts *o)
{
    long ok = 0;
    int tty = !o->quiet && isatty(STDERR_FILENO);
    for (size_t k = 0; k < l->n; k++) {
        scene *s = &l->s[k];
        if (tty) {
            fprintf(stderr, "\r\033[Kuploading %zu of %zu: %s", k + 1, l->n, s->name);
            fflush(stderr);
        }
        cJSON *mesh = NULL;
        int ex = remote_upload(r, s->path, o->format, &mesh, s->error, sizeof s->error);
        if (ex == EXIT_USAGE) { /* rejected (its message is on stderr): the batch goes on */
            snprintf(s->state, sizeof s->state, "rejected");
            continue;
        }
        if (ex) {
            if (tty)
                fprintf(stderr, "\n");
            return -ex;
        }
        snprintf(s->mesh_id, sizeof s->mesh_id, "%s", rj_str(mesh, "id"));
        cJSON_Delete(mesh);
        snprintf(s->state, sizeof s->state, "uploaded");
        for (size_t e = 0; e < k; e++)
            if (!strcmp(l->s[e].mesh_id, s->mesh_id)) {
                snprintf(s->state, sizeof s->state, "duplicate");
                snprintf(s->error, sizeof s->error, "same content as %s (run once)",
                         l->s[e].path);
                break;
            }
        ok += !strcmp(s->state, "uploaded");
    }
    if (tty)
        fprintf(stderr, "\r\033[K");
    return ok;
}

/* The body of POST /v1/batches; NULL when out of memory. */
static cJSON *batch_body(const scene_list *l, const cJSON *request, int skip_done)
{
    cJSON *b = cJSON_CreateObject(), *ids = cJSON_AddArrayToObject(b, "mesh_ids");
    for (size_t k = 0; ids && k < l->n; k++)
        if (!strcmp(l->s[k].state, "uploaded"))
            cJSON_AddItemToArray(ids, cJSON_CreateString(l->s[k].mesh_id));
    cJSON *p = cJSON_Duplicate(request, 1);
    if (!ids || !p || !cJSON_AddItemToObject(b, "params", p) ||
        !cJSON_AddBoolToObject(b, "skip_done", skip_done)) {
        cJSON_Delete(b);
        return NULL;
    }
    return b;
}

/* Follows batch id and prints its table; the exit status. */
static int follow_and_print(remote *r, const char *id, const batch_opts *o)
{
    cJSON *fin = NULL;
    int ex = rbatch_follow(r, id, o->cancel_int, o->quiet, &fin);
    if (ex) {
        cJSON_Delete(fin);
        return ex;
    }
    const char *st = rj_str(fin, "status");
    int done = st && !strcmp(st, "done");
    cJSON_Delete(fin);
    ex = rbatch_print_table(r, id, o->table);
    if (!ex && fflush(stdout) != 0)
        ex = EXIT_SERVER;
    return ex ? ex : done ? 0 : EXIT_JOB_FAILED;
}

static int run_new(remote *r, scene_list *l, const cJSON *request, const batch_opts *o)
{
    long up = upload_all(r, l, o);
    if (up < 0)
        return (int)-up;
    int noted = 0;
    for (size_t k = 0; k < l->n; k++)
        if (!strcmp(l->s[k].state, "duplicate")) {
            fprintf(stderr, "bvhopt batch: %s: %s\n", l->s[k].path, l->s[k].error);
        } else if (!strcmp(l->s[k].state, "rejected")) {
            noted = 1;
        }
    if (up == 0) {
        fprintf(stderr, "bvhopt batch: no mesh was accepted; nothing to run\n");
        return EXIT_JOB_FAILED;
    }
    cJSON *body = batch_body(l, request, o->skip_done), *batch = NULL;
    if (!body) {
        fprintf(stderr, "bvhopt batch: out of memory\n");
        return EXIT_SERVER;
    }
    int ex = rbatch_submit(r, body, &batch);
    cJSON_Delete(body);
    if (ex)
        return ex;
    char id[32];
    snprintf(id, sizeof id, "%s", rj_str(batch, "id"));
    if (!o->quiet)
        fprintf(stderr, "bvhopt batch: batch %s: %.0f job(s) (reattach: bvhopt batch --resume %s)\n",
                id, rj_num(batch, "total"), id);
    cJSON_Delete(batch);
    ex = follow_and_print(r, id, o);
    if (noted) {
        fprintf(stderr, "bvhopt batch: rejected by the server (not in the batch):\n");
        for (size_t k = 0; k < l->n; k++)
            if (!strcmp(l->s[k].state, "rejected"))
                fprintf(stderr, "  %s: %s\n", l->s[k].name, l->s[k].error);
        if (!ex)
            ex = EXIT_JOB_FAILED;
    }
    return ex;
}

int cmd_batch(int argc, char **argv)
{
    job_params p;
    job_params_default(&p);
    remote_opts ro = {0};
    batch_opts bo = {NULL, NULL, 0, 0, 0, RB_TEXT};
    const char *src = NULL;
    int csv = 0, json = 0, heatmap = 0, job_opts = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int rc = cli_job_option(argc, argv, &i, &p);
        if (rc > 0)
            job_opts = 1;
        if (rc == 0)
            rc = remote_option(argc, argv, &i, &ro);
        if (rc < 0)
            return EXIT_USAGE;
        if (rc > 0)
            continue;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            batch_usage(stdout);
            return 0;
        } else if (!strcmp(a, "--resume")) {
            if (!(bo.resume = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
            if (!rbatch_id_ok(bo.resume)) {
                fprintf(stderr, "bvhopt batch: --resume: '%s' is not a batch id (b_...); to "
                                "skip meshes already done, rerun with --skip-done\n",
                        bo.resume);
                return EXIT_USAGE;
            }
        } else if (!strcmp(a, "--skip-done")) {
            bo.skip_done = 1;
        } else if (!strcmp(a, "--parallel")) {
            fprintf(stderr, "bvhopt batch: --parallel is gone: a batch is one request, and the "
                            "server's queue shares its workers fairly\n");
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
            job_opts = 1;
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
    if (bo.resume && (src || job_opts || bo.skip_done || bo.format)) {
        fprintf(stderr, "bvhopt batch: --resume follows a batch as it was submitted: no DIR, "
                        "job options, --skip-done or --format with it\n");
        return EXIT_USAGE;
    }
    if (!src && !bo.resume) {
        batch_usage(stderr);
        return EXIT_USAGE;
    }
    if (csv && json) {
        fprintf(stderr, "bvhopt batch: --csv and --json exclude each other\n");
        return EXIT_USAGE;
    }
    bo.table = csv ? RB_CSV : json ? RB_JSON : RB_TEXT;
    if (heatmap && !p.render) {
        fprintf(stderr, "bvhopt batch: --keep-heatmap needs --render WxH\n");
        return EXIT_USAGE;
    }
    char err[512];
    if (job_params_check(&p, err, sizeof err)) {
        fprintf(stderr, "bvhopt batch: %s\n", err);
        return EXIT_USAGE;
    }
    remote r;
    if (bo.resume) {
        int ex = remote_open(&r, &ro, "batch");
        if (ex)
            return ex;
        ex = follow_and_print(&r, bo.resume, &bo);
        remote_close(&r);
        return ex;
    }
    cJSON *request = remote_job_request(&p, NULL, err, sizeof err);
    if (!request) {
        fprintf(stderr, "bvhopt batch: %s\n", err);
        return EXIT_USAGE;
    }
    scene_list l = {0};
    int ex = load_scenes(src, &l);
    if (!ex && !(ex = remote_open(&r, &ro, "batch"))) {
        ex = run_new(&r, &l, request, &bo);
        remote_close(&r);
    }
    for (size_t k = 0; k < l.n; k++)
        free(l.s[k].path);
    free(l.s);
    cJSON_Delete(request);
    return ex;
}
