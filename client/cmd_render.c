/* cmd_render.c - `bvhopt render JOB [--json]`: a job's render statistics,
 * before and after optimization. */
#include <math.h>
#include <stdio.h>

#include "commands.h"
#include "remote_fetch.h"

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
    remote_flag flags[] = {{"--json", &json}};
    remote_cmdline cl = {.cmd = "render", .usage = render_usage, .flags = flags, .nflags = 1};
    int ex = remote_fetch_args(argc, argv, &cl, &ro, &id, NULL);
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
