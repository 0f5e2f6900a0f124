/* bench_trace.c - our tracer on the bench's rays, next to Embree's results on
 * the same rays, and both against a double-precision brute-force reference.
 *
 *   bench_trace rays FILE W H OUT.rays
 *     writes the bench ray set (bench_rays.h: camera rays of a W x H image
 *     and the shadow rays of their hits) for FILE.
 *   bench_trace run FILE RAYS REPS WORK EMBREE_HITS|-
 *     times our robust (binary) and fast (8-wide AVX2 when the CPU has it,
 *     else 4-wide; `kind` in trace_work says which) paths on two trees: the
 *     binned SAH tree with one triangle per leaf (what the optimizer works on)
 *     and the same tree collapsed to leaves of up to 4 triangles where SAH
 *     says so. When the fast path is the 8-wide one, the 4-wide SSE2 path
 *     (what CPUs without AVX2 run) is timed too, as path=fast4. Then checks
 *     a sample of rays (evenly strided over all rays; as many as WORK
 *     brute-force ray/triangle tests allow, at least 50) against
 *     bench_brute_ray, for each of our paths and for Embree's hits file.
 *     Timings are CPU seconds of the tracing thread.
 *
 * Records: trace (REPS timing samples per tree and path, each the mean of
 * passes over at least BENCH_MIN_SAMPLE seconds), trace_work (nodes and
 * triangles per ray), mismatch (per tracer: sample size, rays whose hit/miss
 * differs from the reference, closest hits whose t differs by more than 1e-4
 * relative, and hits on another triangle at the same t: ties, not errors). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bench_mesh.h"
#include "bench_rays.h"
#include "bench_util.h"
#include "build.h"
#include "bvh.h"
#include "mesh.h"
#include "trace.h"

static int cmd_rays(const char *path, int w, int h, const char *out)
{
    char err[512], name[256];
    mesh_t m;
    bench_rays rs;
    if (bench_load_mesh("bench_trace", path, &m, name, sizeof name))
        return 1;
    int rc = bench_make_rays_default(&m, w, h, &rs, err, sizeof err) ? 1 : 0;
    if (!rc) {
        bench_rec("rays", "scene=%s primary=%zu shadow=%zu view=%s", name, rs.nprimary,
                  rs.n - rs.nprimary, rs.interior ? "inside" : "outside");
        rc = bench_rays_write(out, &rs) ? 1 : 0;
        if (rc)
            snprintf(err, sizeof err, "cannot write %s", out);
        bench_rays_free(&rs);
    }
    if (rc)
        fprintf(stderr, "bench_trace: %s: %s\n", path, err);
    mesh_free(&m);
    return rc;
}

typedef struct ref_sample {
    size_t n;
    size_t *ray;
    int32_t *tri;
    double *t;
} ref_sample;

static void check(const char *scene, const char *who, const ref_sample *s, const bench_rays *rs,
                  const int32_t *tri, const float *t)
{
    size_t hitmiss = 0, tdiff = 0, ties = 0;
    for (size_t k = 0; k < s->n; k++) {
        size_t i = s->ray[k];
        int ref_hit = s->tri[k] >= 0, got = tri[i] >= 0;
        if (ref_hit != got) {
            hitmiss++;
            continue;
        }
        if (i >= rs->nprimary || !got)
            continue;
        double tr = s->t[k], tg = t[i];
        if (fabs(tg - tr) > 1e-4 * fabs(tr))
            tdiff++;
        else if (tri[i] != s->tri[k])
            ties++;
    }
    bench_rec("mismatch", "scene=%s tracer=%s sample=%zu hitmiss=%zu tdiff=%zu ties=%zu", scene,
              who, s->n, hitmiss, tdiff, ties);
}

static int cmd_run(const char *path, const char *rays_path, int reps, double work,
                   const char *embree_hits)
{
    char err[512], name[256];
    mesh_t m;
    bench_rays rs;
    if (bench_load_mesh("bench_trace", path, &m, name, sizeof name))
        return 1;
    if (bench_rays_read(rays_path, &rs)) {
        fprintf(stderr, "bench_trace: cannot read %s\n", rays_path);
        mesh_free(&m);
        return 1;
    }

    /* Reference on an evenly strided sample. */
    ref_sample s = {0};
    size_t sample = (size_t)(work / (m.ntris ? m.ntris : 1));
    if (sample < 50)
        sample = 50;
    if (sample > rs.n)
        sample = rs.n;
    s.ray = malloc((sample ? sample : 1) * sizeof *s.ray);
    s.tri = malloc((sample ? sample : 1) * sizeof *s.tri);
    s.t = malloc((sample ? sample : 1) * sizeof *s.t);
    int32_t *tri = malloc((rs.n ? rs.n : 1) * sizeof *tri);
    float *tt = malloc((rs.n ? rs.n : 1) * sizeof *tt);
    int status = 1;
    bvh_t trees[2];
    memset(trees, 0, sizeof trees);
    if (!s.ray || !s.tri || !s.t || !tri || !tt)
        goto out;
    double t0 = bench_now();
    for (size_t k = 0; k < sample; k++) {
        size_t i = (size_t)((double)k * (double)rs.n / (double)sample);
        s.ray[k] = i;
        s.tri[k] = bench_brute_ray(m.pos, m.idx, m.ntris, rs.r + 7 * i, i >= rs.nprimary, &s.t[k]);
    }
    s.n = sample;
    bench_rec("reference", "scene=%s sample=%zu sec=%.6g", name, sample, bench_now() - t0);

    bvh_build_opts bo;
    bvh_build_opts_default(&bo);
    bo.max_leaf = 1;
    if (bvh_build(&m, &bo, &trees[0], err, sizeof err) ||
        bvh_copy(&trees[1], &trees[0], err, sizeof err) ||
        bvh_collapse(&trees[1], &m, BVH_COST_DEFAULT, 4, err, sizeof err)) {
        fprintf(stderr, "bench_trace: %s: %s\n", path, err);
        goto out;
    }
    static const char *tree_names[2] = {"binned_leaf1", "binned_collapse4"};
    for (int ti = 0; ti < 2; ti++) {
        trace_bvh tb;
        if (trace_bvh_build(&tb, &trees[ti], &m, err, sizeof err)) {
            fprintf(stderr, "bench_trace: %s: %s\n", path, err);
            goto out;
        }
        int npaths = tb.n8 ? 3 : 2; /* fast4: the 4-wide path when the fast one is 8-wide */
        for (int p = 0; p < npaths; p++) {
            const char *pname = bench_path_name((bench_path)p);
            bench_trace_res res;
            for (int r = 0; r < reps; r++) {
                bench_trace_timed(&tb, &rs, (bench_path)p, BENCH_MIN_SAMPLE, &res);
                bench_rec("trace",
                          "scene=%s tris=%u tree=%s path=%s rep=%d primary=%zu "
                          "shadow=%zu prim_sec=%.9g shadow_sec=%.9g hits=%zu occluded=%zu "
                          "loops=%d",
                          name, m.ntris, tree_names[ti], pname, r, rs.nprimary, rs.n - rs.nprimary,
                          res.prim_sec, res.shadow_sec, res.hits, res.occluded, res.loops);
            }
            bench_trace_set(&tb, &rs, (bench_path)p, 0, tri, tt, &res);
            char who[64];
            snprintf(who, sizeof who, "%s/%s", pname, tree_names[ti]);
            check(name, who, &s, &rs, tri, tt);
            bench_trace_set(&tb, &rs, (bench_path)p, 1, NULL, NULL, &res);
            bench_rec("trace_work",
                      "scene=%s tree=%s path=%s prim_nodes=%.6g prim_tris=%.6g "
                      "shadow_nodes=%.6g shadow_tris=%.6g sah=%.9g leaves=%u kind=%s",
                      name, tree_names[ti], pname,
                      res.prim.rays ? (double)res.prim.nodes / (double)res.prim.rays : 0,
                      res.prim.rays ? (double)res.prim.tris / (double)res.prim.rays : 0,
                      res.shadow.rays ? (double)res.shadow.nodes / (double)res.shadow.rays : 0,
                      res.shadow.rays ? (double)res.shadow.tris / (double)res.shadow.rays : 0,
                      bvh_cost(&trees[ti], BVH_COST_DEFAULT), bvh_leaves(&trees[ti]),
                      p == 2 ? trace_wide4_kind()
                      : p    ? trace_wide_kind()
                             : "bvh2");
        }
        trace_bvh_free(&tb);
    }
    if (strcmp(embree_hits, "-")) {
        size_t n = 0;
        int32_t *etri = NULL;
        float *et = NULL;
        if (bench_hits_read(embree_hits, &n, &etri, &et) || n != rs.n)
            fprintf(stderr, "bench_trace: %s: unusable Embree hits %s\n", path, embree_hits);
        else
            check(name, "embree", &s, &rs, etri, et);
        free(etri);
        free(et);
    }
    status = 0;
out:
    bvh_free(&trees[0]);
    bvh_free(&trees[1]);
    free(s.ray);
    free(s.tri);
    free(s.t);
    free(tri);
    free(tt);
    bench_rays_free(&rs);
    mesh_free(&m);
    return status;
}

int main(int argc, char **argv)
{
    if (argc == 6 && !strcmp(argv[1], "rays"))
        return cmd_rays(argv[2], atoi(argv[3]), atoi(argv[4]), argv[5]);
    if (argc == 7 && !strcmp(argv[1], "run"))
        return cmd_run(argv[2], argv[3], atoi(argv[4]) > 0 ? atoi(argv[4]) : 5,
                       strtod(argv[5], NULL), argv[6]);
    fprintf(stderr, "usage: bench_trace rays FILE W H OUT.rays\n"
                    "       bench_trace run FILE RAYS REPS WORK EMBREE_HITS|-\n");
    return 2;
}
