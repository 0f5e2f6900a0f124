/* cmd_trace.c - `bvhopt trace MESH --rays FILE --out FILE [job options] [--any-hit]`:
 * casts the rays of a binary file through the (optionally optimized) tree and
 * writes one result per ray, so any other tracer can be compared with ours.
 *
 * Rays: records of 7 little-endian float32 (ox oy oz dx dy dz tmax) in the input
 * file's coordinates. Results: records of little-endian int32 triangle (input
 * order after fan triangulation, -1 for a miss; with --any-hit 0 or -1) and
 * float32 t (+inf for a miss). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli_args.h"
#include "cli_job.h"
#include "commands.h"
#include "trace.h"

static void trace_usage(FILE *f)
{
    fprintf(f, "usage: bvhopt trace MESH --rays FILE --out FILE [--any-hit] [job options]\n"
               "  --rays FILE   rays: records of 7 little-endian float32 ox oy oz dx dy dz tmax\n"
               "  --out FILE    results: records of little-endian int32 triangle, float32 t\n"
               "  --any-hit     occlusion only: triangle is 0 (hit) or -1 (miss)\n"
               "  --format F    mesh format override (obj | ply | stl | off | auto)\n"
               "The tree is built and optimized as by 'bvhopt run' (default optimizer: none).\n");
    cli_job_usage(f);
}

static float get_f32le(const unsigned char *p)
{
    uint32_t u = (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
    float f;
    memcpy(&f, &u, 4);
    return f;
}

static void put_u32le(unsigned char *p, uint32_t u)
{
    p[0] = (unsigned char)u;
    p[1] = (unsigned char)(u >> 8);
    p[2] = (unsigned char)(u >> 16);
    p[3] = (unsigned char)(u >> 24);
}

static int read_rays(const char *path, float **rays, size_t *n)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        fprintf(stderr, "bvhopt trace: cannot open %s: %s\n", path, strerror(errno));
        return -1;
    }
    size_t cap = 0, len = 0;
    unsigned char *buf = NULL;
    for (;;) {
        if (len == cap) {
            cap = cap ? cap * 2 : 1 << 16;
            unsigned char *nb = realloc(buf, cap);
            if (!nb) {
                free(buf);
                fclose(f);
                fprintf(stderr, "bvhopt trace: out of memory reading %s\n", path);
                return -1;
            }
            buf = nb;
        }
        size_t got = fread(buf + len, 1, cap - len, f);
        len += got;
        if (got == 0)
            break;
    }
    int bad = ferror(f);
    fclose(f);
    if (bad || len % 28) {
        fprintf(stderr, "bvhopt trace: %s: %s\n", path,
                bad ? "read error" : "size is not a multiple of 28 bytes (7 float32 per ray)");
        free(buf);
        return -1;
    }
    *n = len / 28;
    *rays = malloc((*n ? *n : 1) * 7 * sizeof(float));
    if (!*rays) {
        free(buf);
        fprintf(stderr, "bvhopt trace: out of memory\n");
        return -1;
    }
    for (size_t i = 0; i < *n * 7; i++)
        (*rays)[i] = get_f32le(buf + 4 * i);
    free(buf);
    return 0;
}

int cmd_trace(int argc, char **argv)
{
    job_params p;
    job_params_default(&p);
    p.opt.method = OPT_NONE;
    const char *path = NULL, *rays_path = NULL, *out_path = NULL;
    mesh_format fmt = MESH_FMT_AUTO;
    int any_hit = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int r = cli_job_option(argc, argv, &i, &p);
        if (r < 0)
            return EXIT_USAGE;
        if (r > 0)
            continue;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            trace_usage(stdout);
            return 0;
        } else if (!strcmp(a, "--rays")) {
            if (!(rays_path = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
        } else if (!strcmp(a, "--out")) {
            if (!(out_path = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
        } else if (!strcmp(a, "--any-hit")) {
            any_hit = 1;
        } else if (!strcmp(a, "--format")) {
            const char *v = cli_value(argc, argv, &i);
            if (!v || mesh_format_parse(v, &fmt)) {
                if (v)
                    fprintf(stderr, "bvhopt trace: --format: unknown mesh format '%s'\n", v);
                return EXIT_USAGE;
            }
        } else if (a[0] == '-' && a[1]) {
            fprintf(stderr, "bvhopt trace: unknown option '%s' (see bvhopt trace --help)\n", a);
            return EXIT_USAGE;
        } else if (!path) {
            path = a;
        } else {
            fprintf(stderr, "bvhopt trace: unexpected argument '%s'\n", a);
            return EXIT_USAGE;
        }
    }
    if (!path || !rays_path || !out_path) {
        trace_usage(stderr);
        return EXIT_USAGE;
    }
    p.render = 0;
    char err[512];
    if (job_params_check(&p, err, sizeof err)) {
        fprintf(stderr, "bvhopt trace: %s\n", err);
        return EXIT_USAGE;
    }
    float *rays = NULL;
    size_t n = 0;
    if (read_rays(rays_path, &rays, &n))
        return EXIT_USAGE;
    mesh_t m;
    if (mesh_load_file(path, fmt, NULL, &m, err, sizeof err)) {
        fprintf(stderr, "bvhopt trace: %s: %s\n", path, err);
        free(rays);
        return EXIT_USAGE;
    }
    int status = EXIT_JOB_FAILED;
    job_result r;
    trace_bvh tb;
    memset(&tb, 0, sizeof tb);
    int32_t *tri = malloc((n ? n : 1) * sizeof *tri);
    float *t = malloc((n ? n : 1) * sizeof *t);
    unsigned char *rec = malloc((n ? n : 1) * 8);
    FILE *f = NULL;
    if (!tri || !t || !rec) {
        fprintf(stderr, "bvhopt trace: out of memory\n");
        goto out_nojob;
    }
    if (job_run(&m, &p, &r, err, sizeof err)) {
        fprintf(stderr, "bvhopt trace: %s: %s\n", path, err);
        goto out_nojob;
    }
    if (trace_bvh_build(&tb, &r.tree, &m, err, sizeof err) ||
        trace_world_rays(&tb, &m, rays, n, any_hit, tri, t, err, sizeof err)) {
        fprintf(stderr, "bvhopt trace: %s\n", err);
        goto out;
    }
    for (size_t i = 0; i < n; i++) {
        uint32_t tu;
        memcpy(&tu, &t[i], 4);
        put_u32le(rec + 8 * i, (uint32_t)tri[i]);
        put_u32le(rec + 8 * i + 4, tu);
    }
    f = fopen(out_path, "wb");
    if (!f || fwrite(rec, 8, n, f) != n || fclose(f) != 0) {
        fprintf(stderr, "bvhopt trace: writing %s: %s\n", out_path, strerror(errno));
        f = NULL;
        remove(out_path);
        goto out;
    }
    f = NULL;
    status = 0;
out:
    trace_bvh_free(&tb);
    job_result_free(&r);
out_nojob:
    if (f)
        fclose(f);
    free(tri);
    free(t);
    free(rec);
    free(rays);
    mesh_free(&m);
    return status;
}
