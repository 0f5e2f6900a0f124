/* cmd_submit.c - `bvhopt submit MESH... [job options] [--wait]`: uploads each
 * mesh file once, submits one job per mesh, prints the job ids, and with
 * --wait follows the jobs to their end. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "cli_args.h"
#include "cli_job.h"
#include "commands.h"
#include "remote.h"
#include "remote_params.h"
#include "remote_submit.h"
#include "remote_wait.h"

static void submit_usage(FILE *f)
{
    fprintf(f,
            "usage: bvhopt [--server URL] [--token T] submit MESH... [options]\n"
            "Uploads each mesh (OBJ, PLY, STL, OFF; once each - the server stores a content\n"
            "once), submits one job per mesh with the job options (as for 'bvhopt run'),\n"
            "and prints the job ids, one per line.\n"
            "  --wait             follow the jobs to their end: a live progress display on a\n"
            "                     terminal (stderr), plain periodic lines otherwise, a line per\n"
            "                     finished job; exit 0 only if every job finished 'done'\n"
            "  --cancel-on-interrupt  Ctrl-C while waiting cancels the unfinished jobs\n"
            "                     (default: ask on the terminal; without one leave them running)\n"
            "  --json             print {\"jobs\": [job, ...]} (the server's job objects; the\n"
            "                     final ones with --wait) instead of the ids\n"
            "  --quiet            no progress display and no notes\n"
            "  --format F         obj | ply | stl | off | auto: the mesh format (default: from\n"
            "                     the file name, else the content)\n"
            "  --keep-heatmap     with --render: also keep the nodes-visited heat map\n"
            "                     (bvhopt image JOB --heatmap)\n");
    cli_job_usage(f);
    remote_usage(f);
}

typedef struct mesh_arg {
    const char *path;
    dev_t dev;
    ino_t ino;
} mesh_arg;

/* Drops repeated mentions of the same file (same device and inode).
 * Returns the number left, or 0 after a message naming a file that cannot
 * be read. */
static size_t distinct_meshes(mesh_arg *m, size_t n, int quiet)
{
    size_t out = 0;
    for (size_t k = 0; k < n; k++) {
        struct stat st;
        FILE *f = fopen(m[k].path, "rb");
        if (!f || stat(m[k].path, &st) != 0 || S_ISDIR(st.st_mode)) {
            fprintf(stderr, "bvhopt submit: cannot read %s: %s\n", m[k].path,
                    f ? "is a directory" : strerror(errno));
            if (f)
                fclose(f);
            return 0;
        }
        fclose(f);
        m[k].dev = st.st_dev;
        m[k].ino = st.st_ino;
        size_t d = 0;
        while (d < out && !(m[d].ino == st.st_ino && m[d].dev == st.st_dev))
            d++;
        if (d < out) {
            if (!quiet)
                fprintf(stderr, "bvhopt submit: note: %s is %s again; one job for it\n",
                        m[k].path, m[d].path);
            continue;
        }
        m[out++] = m[k];
    }
    return out;
}

static int print_jobs_json(rjob *jobs, size_t n)
{
    cJSON *o = cJSON_CreateObject(), *arr = cJSON_AddArrayToObject(o, "jobs");
    if (!arr) {
        cJSON_Delete(o);
        return EXIT_SERVER;
    }
    for (size_t k = 0; k < n; k++)
        if (jobs[k].job)
            cJSON_AddItemToArray(arr, cJSON_Duplicate(jobs[k].job, 1));
    int ex = remote_print_json(o);
    cJSON_Delete(o);
    return ex;
}

static int wait_all(remote *r, rjob *jobs, size_t n, int cancel_on_interrupt, int quiet)
{
    rwatch w;
    rwatch_begin(&w, r, cancel_on_interrupt, quiet);
    int ex = 0;
    for (;;) {
        if ((ex = rwatch_poll(&w, jobs, n)))
            break;
        rwatch_draw(&w, jobs, n, NULL);
        size_t open = 0;
        for (size_t k = 0; k < n; k++)
            open += !jobs[k].final;
        if (!open)
            break;
        rwatch_sleep(&w);
        if ((ex = rwatch_interrupted(&w, jobs, n)))
            break;
    }
    rwatch_end(&w);
    if (!ex)
        for (size_t k = 0; k < n; k++)
            if (!rjob_done(&jobs[k]))
                ex = EXIT_JOB_FAILED;
    return ex;
}

int cmd_submit(int argc, char **argv)
{
    job_params p;
    job_params_default(&p);
    remote_opts ro = {0};
    const char *format = NULL;
    int wait = 0, as_json = 0, quiet = 0, cancel_int = 0, heatmap = 0;
    mesh_arg *meshes = calloc((size_t)argc, sizeof *meshes);
    size_t nm = 0;
    if (!meshes)
        return EXIT_USAGE;
    int ex = 0;
    for (int i = 1; i < argc && !ex; i++) {
        const char *a = argv[i];
        int rc = cli_job_option(argc, argv, &i, &p);
        if (rc == 0)
            rc = remote_option(argc, argv, &i, &ro);
        if (rc < 0) {
            ex = EXIT_USAGE;
        } else if (rc > 0) {
            continue;
        } else if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            submit_usage(stdout);
            free(meshes);
            return 0;
        } else if (!strcmp(a, "--wait")) {
            wait = 1;
        } else if (!strcmp(a, "--json")) {
            as_json = 1;
        } else if (!strcmp(a, "--quiet")) {
            quiet = 1;
        } else if (!strcmp(a, "--cancel-on-interrupt")) {
            cancel_int = 1;
        } else if (!strcmp(a, "--keep-heatmap")) {
            heatmap = p.want_heatmap = 1;
        } else if (!strcmp(a, "--format")) {
            mesh_format mf;
            if (!(format = cli_value(argc, argv, &i))) {
                ex = EXIT_USAGE;
            } else if (mesh_format_parse(format, &mf)) {
                fprintf(stderr, "bvhopt submit: --format: unknown mesh format '%s'\n", format);
                ex = EXIT_USAGE;
            }
        } else if (a[0] == '-' && a[1]) {
            fprintf(stderr, "bvhopt submit: unknown option '%s' (see bvhopt submit --help)\n", a);
            ex = EXIT_USAGE;
        } else {
            meshes[nm++].path = a;
        }
    }
    if (!ex && nm == 0) {
        submit_usage(stderr);
        ex = EXIT_USAGE;
    }
    if (!ex && heatmap && !p.render) {
        fprintf(stderr, "bvhopt submit: --keep-heatmap needs --render WxH\n");
        ex = EXIT_USAGE;
    }
    char err[512];
    if (!ex && job_params_check(&p, err, sizeof err)) {
        fprintf(stderr, "bvhopt submit: %s\n", err);
        ex = EXIT_USAGE;
    }
    cJSON *request = ex ? NULL : remote_job_request(&p, NULL, err, sizeof err);
    if (!ex && !request) {
        fprintf(stderr, "bvhopt submit: %s\n", err);
        ex = EXIT_USAGE;
    }
    if (ex) {
        free(meshes);
        return ex;
    }
    if (!(nm = distinct_meshes(meshes, nm, quiet))) {
        free(meshes);
        cJSON_Delete(request);
        return EXIT_USAGE;
    }

    remote r;
    rjob *jobs = calloc(nm, sizeof *jobs);
    char **mesh_ids = calloc(nm, sizeof *mesh_ids);
    if (!jobs || !mesh_ids)
        ex = EXIT_SERVER;
    if (!ex)
        ex = remote_open(&r, &ro, "submit");
    int opened = !ex;
    /* every upload first: a rejected mesh stops the command before any job runs */
    for (size_t k = 0; k < nm && !ex; k++) {
        rjob_init(&jobs[k], meshes[k].path);
        cJSON *mesh;
        if ((ex = remote_upload(&r, meshes[k].path, format, &mesh, NULL, 0)))
            break;
        mesh_ids[k] = strdup(rj_str(mesh, "id"));
        cJSON_Delete(mesh);
        if (!mesh_ids[k])
            ex = EXIT_SERVER;
    }
    size_t submitted = 0;
    for (size_t k = 0; k < nm && !ex; k++) {
        cJSON *job;
        if ((ex = remote_submit(&r, request, mesh_ids[k], meshes[k].path, quiet, &job)))
            break;
        jobs[k].t_submit = remote_now();
        rjob_set(&jobs[k], job);
        submitted++;
        if (!as_json) {
            printf("%s\n", jobs[k].id);
            fflush(stdout);
        }
    }
    if (!ex && wait)
        ex = wait_all(&r, jobs, nm, cancel_int, quiet);
    if (as_json && submitted) {
        int jx = print_jobs_json(jobs, submitted);
        if (!ex)
            ex = jx;
    }
    if (opened)
        remote_close(&r);
    for (size_t k = 0; jobs && mesh_ids && k < nm; k++) {
        rjob_free(&jobs[k]);
        free(mesh_ids[k]);
    }
    free(jobs);
    free(mesh_ids);
    free(meshes);
    cJSON_Delete(request);
    return ex;
}
