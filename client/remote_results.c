/* remote_results.c - a finished job's results: `bvhopt bvh JOB -o FILE`,
 * `bvhopt render JOB` and `bvhopt image JOB -o out.png`. Downloads stream
 * to FILE.part, renamed to FILE once complete. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cli_args.h"
#include "commands.h"
#include "remote.h"

/* Parses JOB plus the connection options and the given extra flags:
 * -o FILE (out != NULL), --format F (fmt != NULL), --json / --heatmap (flag
 * != NULL, flag_name). Returns 0, -1 after --help, or an exit status. */
static int parse(int argc, char **argv, const char *cmd, void (*usage)(FILE *), remote_opts *ro,
                 const char **id, const char **out, const char **fmt, const char *flag_name,
                 int *flag)
{
    *id = NULL;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int rc = remote_option(argc, argv, &i, ro);
        if (rc < 0)
            return EXIT_USAGE;
        if (rc > 0)
            continue;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return -1;
        } else if (out && (!strcmp(a, "-o") || !strcmp(a, "--output"))) {
            if (!(*out = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
        } else if (fmt && !strcmp(a, "--format")) {
            if (!(*fmt = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
            if (strcmp(*fmt, "json") && strcmp(*fmt, "binary")) {
                fprintf(stderr, "bvhopt %s: --format: '%s' is not json or binary\n", cmd, *fmt);
                return EXIT_USAGE;
            }
        } else if (flag && !strcmp(a, flag_name)) {
            *flag = 1;
        } else if (a[0] == '-' && a[1]) {
            fprintf(stderr, "bvhopt %s: unknown option '%s' (see bvhopt %s --help)\n", cmd, a, cmd);
            return EXIT_USAGE;
        } else if (*id) {
            fprintf(stderr, "bvhopt %s: one job at a time ('%s' and '%s')\n", cmd, *id, a);
            return EXIT_USAGE;
        } else if (!remote_check_job_id(cmd, a)) {
            return EXIT_USAGE;
        } else {
            *id = a;
        }
    }
    if (!*id || (out && !*out)) {
        if (*id)
            fprintf(stderr, "bvhopt %s: -o FILE is required\n", cmd);
        else
            usage(stderr);
        return EXIT_USAGE;
    }
    return 0;
}

/* GET path into the file out. 0 or an exit status. */
static int download(const char *cmd, const remote_opts *ro, const char *id, const char *path,
                    const char *out)
{
    remote r;
    int ex = remote_open(&r, ro, cmd);
    if (ex)
        return ex;
    remote_out o;
    if (remote_out_open(&o, cmd, out)) {
        remote_close(&r);
        return EXIT_USAGE;
    }
    hc_resp resp;
    int rc = hc_download(&r.http, path, o.f, &resp);
    int ok = rc == 0 && resp.status >= 200 && resp.status < 300;
    if (!ok)
        ex = remote_report(&r, &resp, id);
    if (remote_out_close(&o, cmd, ok) && ok)
        ex = EXIT_USAGE;
    hc_resp_free(&resp);
    remote_close(&r);
    return ex;
}

static void bvh_usage(FILE *f)
{
    fprintf(f, "usage: bvhopt bvh JOB -o FILE [--format json|binary]\n"
               "Downloads the job's final BVH (the format of 'bvhopt run --bvh-out'; '-o -'\n"
               "writes to stdout).\n"
               "  --format F         json (default) or binary\n");
    remote_usage(f);
}

int cmd_bvh(int argc, char **argv)
{
    remote_opts ro = {0};
    const char *id, *out = NULL, *fmt = "json";
    int ex = parse(argc, argv, "bvh", bvh_usage, &ro, &id, &out, &fmt, NULL, NULL);
    if (ex)
        return ex < 0 ? 0 : ex;
    char path[96];
    snprintf(path, sizeof path, "/v1/jobs/%s/bvh?format=%s", id, fmt);
    return download("bvh", &ro, id, path, out);
}

static void image_usage(FILE *f)
{
    fprintf(f, "usage: bvhopt image JOB -o out.png [--heatmap]\n"
               "Downloads the shaded image of the job's final render (jobs submitted with\n"
               "--render WxH).\n"
               "  --heatmap          the nodes-visited heat map instead (submitted with\n"
               "                     --keep-heatmap)\n");
    remote_usage(f);
}

int cmd_image(int argc, char **argv)
{
    remote_opts ro = {0};
    const char *id, *out = NULL;
    int heat = 0;
    int ex = parse(argc, argv, "image", image_usage, &ro, &id, &out, NULL, "--heatmap", &heat);
    if (ex)
        return ex < 0 ? 0 : ex;
    char path[96];
    snprintf(path, sizeof path, "/v1/jobs/%s/%s.png", id, heat ? "heatmap" : "image");
    return download("image", &ro, id, path, out);
}

static void render_usage(FILE *f)
{
    fprintf(f, "usage: bvhopt render JOB [--json]\n"
               "Shows the render statistics of the job's tree before and after optimization\n"
               "(jobs submitted with --render WxH).\n"
               "  --json             print the server's object {\"job_id\", \"status\", \"render\"}\n");
    remote_usage(f);
}

static void stats_row(const char *name, const cJSON *s)
{
    printf("  %-7s %10.4f  %9.2f  %10.2f  %9.3f  %12.6g  %10.0f\n", name, rj_num(s, "seconds"),
           rj_num(s, "mrays_per_s"), rj_num(s, "nodes_per_ray"), rj_num(s, "tris_per_ray"),
           rj_num(s, "sah_cost"), rj_num(s, "primary_rays") + rj_num(s, "shadow_rays"));
}

int cmd_render(int argc, char **argv)
{
    remote_opts ro = {0};
    const char *id;
    int json = 0;
    int ex = parse(argc, argv, "render", render_usage, &ro, &id, NULL, NULL, "--json", &json);
    if (ex)
        return ex < 0 ? 0 : ex;
    remote r;
    if ((ex = remote_open(&r, &ro, "render")))
        return ex;
    char path[96];
    snprintf(path, sizeof path, "/v1/jobs/%s/render", id);
    cJSON *o;
    ex = remote_json(&r, "GET", path, NULL, id, NULL, &o);
    remote_close(&r);
    if (ex)
        return ex;
    if (json) {
        ex = remote_print_json(o);
    } else {
        const cJSON *rd = rj_get(o, "render");
        printf("job %s (%s): render %.0fx%.0f%s, %.0f repeat(s), %.0f thread(s)\n", id,
               rj_str(o, "status") ? rj_str(o, "status") : "?", rj_num(rd, "width"),
               rj_num(rd, "height"), rj_true(rd, "shadows") ? " + shadows" : "",
               rj_num(rd, "repeats"), rj_num(rd, "threads"));
        printf("  %-7s %10s  %9s  %10s  %9s  %12s  %10s\n", "", "seconds", "Mrays/s", "nodes/ray",
               "tris/ray", "SAH cost", "rays");
        stats_row("before", rj_get(rd, "before"));
        stats_row("after", rj_get(rd, "after"));
        double imp = rj_num(rd, "improvement_pct"), dn = rj_num(rd, "nodes_per_ray_change_pct"),
               dt = rj_num(rd, "tris_per_ray_change_pct");
        printf("  improvement: %.1f %% faster", imp);
        if (isfinite(dn) && isfinite(dt))
            printf(" (nodes/ray %+.1f %%, tris/ray %+.1f %%)", dn, dt);
        printf("\n");
        if (fflush(stdout) != 0)
            ex = EXIT_SERVER;
    }
    cJSON_Delete(o);
    return ex;
}
