/* cmd_run.c - `bvhopt run MESH [options]`: the whole job in-process. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "bvh_io.h"
#include "cli_args.h"
#include "cli_job.h"
#include "commands.h"
#include "json_out.h"
#include "png_write.h"

static void run_usage(FILE *f)
{
    fprintf(f, "usage: bvhopt run MESH [options]\n"
               "Loads MESH (OBJ, PLY, STL, OFF), builds a BVH, optimizes it and prints a summary.\n"
               "Input:\n"
               "  --format F         obj | ply | stl | off | auto (default auto: from the content)\n"
               "Output:\n"
               "  --json             one JSON object on stdout (with the cost history)\n"
               "  --bvh-out FILE     write the final BVH\n"
               "  --bvh-format F     json | binary (default json)\n"
               "  --image FILE.png   shaded image of the final render (needs --render)\n"
               "  --heatmap FILE.png nodes visited per pixel of the final render (needs --render)\n"
               "  --heatmap-before FILE.png  the same for the built tree, before optimization;\n"
               "                     both maps share its scale (the image is the same for both)\n");
    cli_job_usage(f);
    fprintf(f, "Exit status: 0 success, 1 job failed, 2 bad usage or input.\n");
}

typedef struct progress_ctx {
    int tty;
} progress_ctx;

static void on_progress(void *ctx, const opt_progress *p)
{
    progress_ctx *pc = ctx;
    if (pc->tty)
        fprintf(stderr, "\riteration %llu  cost %.6g  elapsed %.2f s   ",
                (unsigned long long)p->iteration, p->cost, p->seconds);
}

static int write_bvh(const char *path, const char *fmt, const job_result *r, const mesh_t *m)
{
    char tmp[4096], err[256];
    if (snprintf(tmp, sizeof tmp, "%s.tmp", path) >= (int)sizeof tmp) {
        fprintf(stderr, "bvhopt run: --bvh-out path too long\n");
        return -1;
    }
    FILE *f = fopen(tmp, "wb");
    if (!f) {
        fprintf(stderr, "bvhopt run: cannot write %s: %s\n", tmp, strerror(errno));
        return -1;
    }
    int rc = !strcmp(fmt, "binary")
                 ? bvh_write_binary(&r->tree, m->offset, bvh_write_file_fn, f, err, sizeof err)
                 : bvh_write_json(&r->tree, m->offset, bvh_write_file_fn, f, err, sizeof err);
    if (fclose(f) != 0 && !rc)
        rc = snprintf(err, sizeof err, "%s", strerror(errno)) > 0;
    if (!rc && rename(tmp, path) != 0)
        rc = snprintf(err, sizeof err, "rename: %s", strerror(errno)) > 0;
    if (rc) {
        remove(tmp);
        fprintf(stderr, "bvhopt run: writing %s: %s\n", path, err);
        return -1;
    }
    return 0;
}

static void print_summary(const mesh_t *m, const job_params *p, const job_result *r)
{
    printf("mesh: %u triangles, %u vertices, %u degenerate\n", m->ntris, m->nverts,
           m->degenerate);
    printf("cost model: C_T = %g, C_I = %g\n", p->build.cost.ct, p->build.cost.ci);
    printf("build: %s, leaf size %u: cost %.4f, %u nodes, depth %u, %.3f s\n",
           bvh_builder_name(p->build.builder), p->build.max_leaf, r->build_cost, r->build_nodes,
           r->build_depth, r->build_seconds);
    const opt_result *o = &r->opt;
    if (p->opt.method != OPT_NONE) {
        double red = o->initial_cost > 0 ? 100.0 * (o->initial_cost - o->cost) / o->initial_cost : 0;
        printf("optimize: %s: cost %.4f -> %.4f (%.2f %% lower), %llu iterations, %.3f s, "
               "stopped: %s\n",
               opt_method_name(p->opt.method), o->initial_cost, o->cost, red,
               (unsigned long long)o->iterations, o->seconds, o->stop_reason);
    }
    if (r->collapsed)
        printf("collapse: leaves up to %u: cost %.4f, %u nodes, %u leaves\n", p->collapse_leaf,
               r->collapse_cost, r->collapse_nodes, r->collapse_leaves);
    if (r->rendered) {
        const render_stats *b = &r->before, *a = &r->after;
        printf("render %ux%u%s: before %.4f s (%.2f Mrays/s, %.1f nodes/ray, %.2f tris/ray)\n",
               p->rp.width, p->rp.height, p->rp.shadows ? " + shadows" : "", b->seconds,
               b->mrays_per_s, b->nodes_per_ray, b->tris_per_ray);
        printf("render %ux%u%s: after  %.4f s (%.2f Mrays/s, %.1f nodes/ray, %.2f tris/ray): "
               "%.1f %% faster\n",
               p->rp.width, p->rp.height, p->rp.shadows ? " + shadows" : "", a->seconds,
               a->mrays_per_s, a->nodes_per_ray, a->tris_per_ray, r->improvement_pct);
        uint32_t inside = 0;
        for (uint32_t v = 0; v < a->nviews; v++)
            inside += a->views[v].view.inside;
        printf("render rays: %u view(s) (%u inside), %llu primary, %llu shadow, %llu diffuse\n",
               a->nviews, inside, (unsigned long long)a->primary_rays,
               (unsigned long long)a->shadow_rays, (unsigned long long)a->diffuse_rays);
        for (int w = 0; w < RENDER_WALKS; w++) {
            const render_walk_stats *wb = &b->walk[w], *wa = &a->walk[w];
            if (!wb->timed || !wa->timed)
                continue;
            printf("  %-6s walk (%s): %+.1f %% faster, nodes/ray %.1f -> %.1f, tris/ray %.2f -> %.2f;",
                   render_tracer_name((render_tracer)w), wa->tracer ? wa->tracer : "?",
                   wb->seconds > 0 ? 100.0 * (wb->seconds - wa->seconds) / wb->seconds : 0.0,
                   wb->nodes_per_ray, wa->nodes_per_ray, wb->tris_per_ray, wa->tris_per_ray);
            for (int k = 0; k < RENDER_KINDS; k++) {
                double sb = wb->kind[k].seconds, sa = wa->kind[k].seconds;
                if (wb->kind[k].rays)
                    printf(" %s %+.1f %%", render_kind_name((render_kind)k),
                           sb > 0 ? 100.0 * (sb - sa) / sb : 0.0);
            }
            printf("\n");
        }
    } else if (r->render_error[0]) {
        printf("render: not made: %s\n", r->render_error);
    }
}

static int stdout_fn(void *ctx, const void *data, size_t len)
{
    return fwrite(data, 1, len, (FILE *)ctx) == len ? 0 : -1;
}

int cmd_run(int argc, char **argv)
{
    job_params p;
    job_params_default(&p);
    const char *path = NULL, *bvh_out = NULL, *bvh_fmt = "json", *image = NULL, *heat = NULL,
               *heat0 = NULL;
    mesh_format fmt = MESH_FMT_AUTO;
    int as_json = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int r = cli_job_option(argc, argv, &i, &p);
        if (r < 0)
            return EXIT_USAGE;
        if (r > 0)
            continue;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            run_usage(stdout);
            return 0;
        } else if (!strcmp(a, "--json")) {
            as_json = 1;
        } else if (!strcmp(a, "--format")) {
            const char *v = cli_value(argc, argv, &i);
            if (!v)
                return EXIT_USAGE;
            if (mesh_format_parse(v, &fmt)) {
                fprintf(stderr, "bvhopt run: --format: unknown mesh format '%s'\n", v);
                return EXIT_USAGE;
            }
        } else if (!strcmp(a, "--bvh-out")) {
            if (!(bvh_out = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
        } else if (!strcmp(a, "--bvh-format")) {
            if (!(bvh_fmt = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
            if (strcmp(bvh_fmt, "json") && strcmp(bvh_fmt, "binary")) {
                fprintf(stderr, "bvhopt run: --bvh-format: '%s' is not json or binary\n", bvh_fmt);
                return EXIT_USAGE;
            }
        } else if (!strcmp(a, "--image")) {
            if (!(image = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
        } else if (!strcmp(a, "--heatmap")) {
            if (!(heat = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
        } else if (!strcmp(a, "--heatmap-before")) {
            if (!(heat0 = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
        } else if (a[0] == '-' && a[1]) {
            fprintf(stderr, "bvhopt run: unknown option '%s' (see bvhopt run --help)\n", a);
            return EXIT_USAGE;
        } else if (!path) {
            path = a;
        } else {
            fprintf(stderr, "bvhopt run: unexpected argument '%s'\n", a);
            return EXIT_USAGE;
        }
    }
    if (!path) {
        run_usage(stderr);
        return EXIT_USAGE;
    }
    if ((image || heat || heat0) && !p.render) {
        fprintf(stderr, "bvhopt run: --image, --heatmap and --heatmap-before need --render WxH\n");
        return EXIT_USAGE;
    }
    p.want_image = image != NULL; /* run keeps only the images it writes */
    p.want_heatmap = heat || heat0;

    char err[512];
    if (job_params_check(&p, err, sizeof err)) {
        fprintf(stderr, "bvhopt run: %s\n", err);
        return EXIT_USAGE;
    }
    mesh_t m;
    if (mesh_load_file(path, fmt, NULL, &m, err, sizeof err)) {
        fprintf(stderr, "bvhopt run: %s: %s\n", path, err);
        return EXIT_USAGE;
    }
    progress_ctx pc = {isatty(2)};
    p.opt.progress = on_progress;
    p.opt.progress_ctx = &pc;
    job_result r;
    int rc = job_run(&m, &p, &r, err, sizeof err);
    if (pc.tty && p.opt.method != OPT_NONE)
        fprintf(stderr, "\n");
    if (rc) {
        fprintf(stderr, "bvhopt run: %s: %s\n", path, err);
        mesh_free(&m);
        return EXIT_JOB_FAILED;
    }
    int status = 0;
    if (bvh_out && write_bvh(bvh_out, bvh_fmt, &r, &m))
        status = EXIT_JOB_FAILED;
    if (image && png_write_rgb(image, &r.image, err, sizeof err)) {
        fprintf(stderr, "bvhopt run: %s: %s\n", image, err);
        status = EXIT_JOB_FAILED;
    }
    if (heat && png_write_rgb(heat, &r.heatmap, err, sizeof err)) {
        fprintf(stderr, "bvhopt run: %s: %s\n", heat, err);
        status = EXIT_JOB_FAILED;
    }
    if (heat0 && png_write_rgb(heat0, &r.heatmap_before, err, sizeof err)) {
        fprintf(stderr, "bvhopt run: %s: %s\n", heat0, err);
        status = EXIT_JOB_FAILED;
    }
    if (as_json) {
        json_out j;
        json_init(&j, stdout_fn, stdout, 1);
        job_write_json(&j, &m, &p, &r, 1);
        if (json_finish(&j))
            status = EXIT_JOB_FAILED;
    } else {
        print_summary(&m, &p, &r);
    }
    job_result_free(&r);
    mesh_free(&m);
    return status;
}
