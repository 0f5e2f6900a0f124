/* report_core.c - report tables 3 (builders vs Embree), 4 (tracing vs Embree,
 * mismatches against the brute-force reference) and 5 (loading vs
 * tinyobjloader). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "report.h"

void rep_table3(FILE *f, const db *d)
{
    const char *sc[REP_MAXS];
    size_t ns = rep_section(f, d, "Table 3: builders against Embree 3", "build", "build", sc);
    if (!ns)
        return;
    fprintf(f,
            "One thread, leaf size 1, C_T = 1, C_I = 1. Times in ms of process CPU time (user + "
            "system; a shared machine inflates wall time, not this): median [min, max] of %s "
            "runs. Embree: device `threads=1` in its own process; *commit* is "
            "`rtcCommitScene` (quality MEDIUM, its own BVH4 with its own leaves), *BuildBVH* is "
            "`rtcBuildBVH` (MEDIUM, binary, leaf size 1) into user nodes, whose SAH cost is "
            "evaluated with our definition. Mtris/s = triangles / median time. Ratios are ours / "
            "Embree's (below 1 = ours faster).\n\n",
            db_meta(d, "reps", "?"));
    fprintf(f, "| scene | triangles | median ms | binned ms | sweep ms | Embree commit ms | Embree "
               "BuildBVH ms | binned Mtris/s | Embree commit Mtris/s | binned / commit time | "
               "binned / BuildBVH time | sweep / binned time |\n"
               "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    char b[10][96];
    for (size_t i = 0; i < ns; i++) {
        const rec *r0 = db_first(d, "build", "scene", sc[i], NULL);
        double tris = rec_num(r0, "tris");
        stat sm = db_stat(d, "sec", "build", "scene", sc[i], "builder", "median", NULL);
        stat sb = db_stat(d, "sec", "build", "scene", sc[i], "builder", "sah_binned", NULL);
        stat ss = db_stat(d, "sec", "build", "scene", sc[i], "builder", "sah_sweep", NULL);
        stat ec = db_stat(d, "sec", "embree_commit", "scene", sc[i], NULL);
        stat eb = db_stat(d, "sec", "embree_bvh", "scene", sc[i], NULL);
        fprintf(f, "| %s | %.0f | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n", sc[i], tris,
                fmt_stat(b[0], 96, sm, 1e3, 1), fmt_stat(b[1], 96, sb, 1e3, 1),
                fmt_stat(b[2], 96, ss, 1e3, 1), fmt_stat(b[3], 96, ec, 1e3, 1),
                fmt_stat(b[4], 96, eb, 1e3, 1), fmt_num(b[5], 96, tris / sb.med / 1e6, 2),
                fmt_num(b[6], 96, tris / ec.med / 1e6, 2), fmt_ratio(b[7], 96, sb.med, ec.med),
                fmt_ratio(b[9], 96, sb.med, eb.med), fmt_ratio(b[8], 96, ss.med, sb.med));
    }
    fprintf(f,
            "\nSAH cost of the trees (C_T = 1, C_I = 1, leaf size 1). *check*: every tree passed "
            "`bvh_validate` and the bench's own recount of the cost (boxes refitted to the "
            "triangles) equals `bvh_cost` to 1e-9.\n\n"
            "| scene | median | binned | sweep | Embree BuildBVH | binned / Embree | sweep / "
            "Embree | check |\n|---|---:|---:|---:|---:|---:|---:|---|\n");
    for (size_t i = 0; i < ns; i++) {
        double cm =
            rec_num(db_first(d, "build", "scene", sc[i], "builder", "median", NULL), "cost");
        double cb =
            rec_num(db_first(d, "build", "scene", sc[i], "builder", "sah_binned", NULL), "cost");
        double cs =
            rec_num(db_first(d, "build", "scene", sc[i], "builder", "sah_sweep", NULL), "cost");
        const rec *e = db_first(d, "embree_bvh", "scene", sc[i], NULL);
        double ce = e ? rec_num(e, "cost") : NAN;
        size_t nc = 0;
        const rec **chk = db_select(d, &nc, "build_check", "scene", sc[i], NULL);
        int ok = nc > 0;
        for (size_t k = 0; k < nc; k++) {
            double c = rec_num(chk[k], "cost"), rc = rec_num(chk[k], "recount");
            if (rec_num(chk[k], "valid") != 1 || !(fabs(c - rc) <= 1e-9 * fabs(rc)))
                ok = 0;
        }
        free(chk);
        fprintf(f, "| %s | %s | %s | %s | %s | %s | %s | %s |\n", sc[i], fmt_num(b[0], 96, cm, 3),
                fmt_num(b[1], 96, cb, 3), fmt_num(b[2], 96, cs, 3), fmt_num(b[3], 96, ce, 3),
                fmt_ratio(b[4], 96, cb, ce), fmt_ratio(b[5], 96, cs, ce),
                nc ? (ok ? "ok" : "**FAILED**") : "-");
    }
    fprintf(f, "\n");
}

/* Mrays/s of a loop: rays / median seconds. */
static double mrays(const db *d, const char *type, const char *scene, const char *tree,
                    const char *path, const char *count_key, const char *sec_key)
{
    stat s = tree ? db_stat(d, sec_key, type, "scene", scene, "tree", tree, "path", path, NULL)
                  : db_stat(d, sec_key, type, "scene", scene, NULL);
    const rec *r = tree ? db_first(d, type, "scene", scene, "tree", tree, "path", path, NULL)
                        : db_first(d, type, "scene", scene, NULL);
    return r ? rec_num(r, count_key) / s.med / 1e6 : NAN;
}

void rep_table4(FILE *f, const db *d)
{
    const char *sc[REP_MAXS];
    size_t ns = rep_section(f, d, "Table 4: tracing against Embree 3", "trace", "trace", sc);
    if (!ns)
        return;
    const rec *w = db_first(d, "trace_work", "path", "fast", NULL);
    fprintf(f,
            "One thread, the same rays for every tracer: the renderer's default rays "
            "(`tests/bench/bench_rays.h`: the four default views of `core/render_views.h` at %s, "
            "inside views for enclosures such as the game maps in their sky boxes, outside views "
            "around closed objects; per camera hit one diffuse bounce ray and one shadow ray). "
            "*closest* = camera and bounce rays (closest hit), *shadow* = shadow rays (any hit). "
            "Mrays/s = rays / median of %s timing samples (each the mean of passes over >= 50 "
            "ms of CPU time of the tracing thread; Embree timed the same way). Ours: *robust* = "
            "binary BVH (`trace_closest` / "
            "`trace_occluded`: 64-byte nodes holding both child boxes, watertight triangles, Ize "
            "boxes); *fast* = the wide BVH collapsed from the binary one: 8-wide AVX2 when the CPU "
            "has it, else 4-wide SSE2 (`trace_closest4` / "
            "`trace_occluded4`, implementation `%s`). Trees: *leaf1* = binned SAH with one "
            "triangle per leaf, *c4* = the same collapsed to leaves of up to 4 triangles where "
            "SAH says so, *optimized* = leaf1 optimized by insertion with the default parameters "
            "for %s s. Embree: `rtcIntersect1` / `rtcOccluded1` on its own BVH (commit "
            "quality MEDIUM, default scene flags, i.e. not `RTC_SCENE_FLAG_ROBUST`).\n\n",
            db_meta(d, "rays", "?"), db_meta(d, "reps", "?"), w ? rec_get(w, "kind") : "?",
            db_meta(d, "gain_budget", "?"));
    fprintf(f, "| scene | triangles | kind | Embree | robust leaf1 | fast leaf1 | robust c4 | fast "
               "c4 | fast optimized | best fast / Embree | robust leaf1 / Embree | optimized fast / Embree |\n"
               "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    char b[10][64];
    static const char *kinds[2][3] = {{"closest", "prim_sec", "primary"},
                                      {"shadow", "shadow_sec", "shadow"}};
    for (size_t i = 0; i < ns; i++) {
        const rec *r0 = db_first(d, "trace", "scene", sc[i], NULL);
        const rec *rv = db_first(d, "rays", "scene", sc[i], NULL);
        const char *view = rv ? rec_get(rv, "view") : NULL;
        int inside = view && !strcmp(view, "inside");
        for (int k = 0; k < 2; k++) {
            const char *cnt = kinds[k][2], *sec = kinds[k][1];
            double e = mrays(d, "embree_trace", sc[i], NULL, NULL, cnt, sec);
            double rl = mrays(d, "trace", sc[i], "binned_leaf1", "robust", cnt, sec);
            double fl = mrays(d, "trace", sc[i], "binned_leaf1", "fast", cnt, sec);
            double rc = mrays(d, "trace", sc[i], "binned_collapse4", "robust", cnt, sec);
            double fc = mrays(d, "trace", sc[i], "binned_collapse4", "fast", cnt, sec);
            double fo = mrays(d, "trace", sc[i], "optimized", "fast", cnt, sec);
            double best = fl > fc || isnan(fc) ? fl : fc;
            fprintf(f, "| %s | %.0f | %s%s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n", sc[i],
                    rec_num(r0, "tris"), kinds[k][0], inside ? " (inside views)" : "",
                    fmt_num(b[0], 64, e, 2),
                    fmt_num(b[1], 64, rl, 2), fmt_num(b[2], 64, fl, 2), fmt_num(b[3], 64, rc, 2),
                    fmt_num(b[4], 64, fc, 2), fmt_num(b[7], 64, fo, 2), fmt_ratio(b[5], 64, best, e),
                    fmt_ratio(b[6], 64, rl, e), fmt_ratio(b[8], 64, fo, e));
        }
    }
    fprintf(f, "\nWork per ray (robust path: inner nodes whose child boxes were tested, triangles "
               "tested; fast path: wide nodes visited).\n\n"
               "| scene | tree | SAH cost | closest nodes (robust) | closest tris | shadow nodes "
               "| shadow tris | closest nodes (fast) |\n|---|---|---:|---:|---:|---:|---:|---:|\n");
    static const char *trees[3] = {"binned_leaf1", "binned_collapse4", "optimized"};
    for (size_t i = 0; i < ns; i++)
        for (int t = 0; t < 3; t++) {
            const rec *r =
                db_first(d, "trace_work", "scene", sc[i], "tree", trees[t], "path", "robust", NULL);
            const rec *q =
                db_first(d, "trace_work", "scene", sc[i], "tree", trees[t], "path", "fast", NULL);
            if (!r)
                continue;
            fprintf(f, "| %s | %s | %s | %s | %s | %s | %s | %s |\n", sc[i], trees[t],
                    fmt_num(b[0], 64, rec_num(r, "sah"), 3),
                    fmt_num(b[1], 64, rec_num(r, "prim_nodes"), 2),
                    fmt_num(b[2], 64, rec_num(r, "prim_tris"), 2),
                    fmt_num(b[3], 64, rec_num(r, "shadow_nodes"), 2),
                    fmt_num(b[4], 64, rec_num(r, "shadow_tris"), 2),
                    fmt_num(b[5], 64, q ? rec_num(q, "prim_nodes") : NAN, 2));
        }
    fprintf(f, "\nSpeed against error: on a sample of the same rays (evenly strided over primary "
               "and shadow rays), each tracer against a brute-force reference over every triangle "
               "in double (`bench_brute_ray`, Moller-Trumbore, edges inclusive; independent of "
               "the tracer's code). *hit/miss* = rays where one says hit and the other miss "
               "(closest-hit and any-hit alike); *t* = closest hits whose distance differs by more "
               "than 1e-4 relative; *ties* = same t on another triangle (a shared edge; not an "
               "error).\n\n| scene | sample | tracer | hit/miss | t | ties |\n"
               "|---|---:|---|---:|---:|---:|\n");
    for (size_t i = 0; i < ns; i++) {
        size_t n = 0;
        const rec **m = db_select(d, &n, "mismatch", "scene", sc[i], NULL);
        for (size_t k = 0; k < n; k++)
            fprintf(f, "| %s | %.0f | %s | %.0f | %.0f | %.0f |\n", sc[i], rec_num(m[k], "sample"),
                    rec_get(m[k], "tracer"), rec_num(m[k], "hitmiss"), rec_num(m[k], "tdiff"),
                    rec_num(m[k], "ties"));
        free(m);
    }
    fprintf(f, "\n");
}

void rep_table5(FILE *f, const db *d)
{
    const char *sc[REP_MAXS];
    size_t ns = rep_section(f, d, "Table 5: loading OBJ against tinyobjloader", "load", "load", sc);
    if (!ns)
        return;
    fprintf(
        f,
        "One load per process (so each peak RSS is that load's), %s processes per loader "
        "and file; MB/s = file bytes / 1e6 / process CPU seconds (user + system, so reading "
        "the file and faulting in fresh memory count), median [min, max]. Ours: "
        "`mesh_load_file` (OBJ read in blocks of at most 128 KB into a reused buffer, positions "
        "as float in the mesh frame + 32-bit indices). tinyobjloader: `tinyobj::LoadObj` "
        "(triangulate on) from Debian's `libtinyobjloader-dev`, linked as Debian ships it. "
        "Peak RSS = `ru_maxrss` after the load; *+load* = that peak minus the resident set "
        "just before the load, taken after a one-triangle warm-up load in the same process "
        "(both loaders), which is what the limit is checked against. *limit* = file size + "
        "1.5 x the stored mesh (the loader's memory budget).\n\n",
        db_meta(d, "load_reps", "?"));
    fprintf(f, "| scene | MB | ours MB/s | tinyobj MB/s | ours / tinyobj | ours peak MB (+load) | "
               "tinyobj peak MB (+load) | mesh MB | limit MB | ours +load within limit |\n"
               "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|\n");
    char b[12][96];
    for (size_t i = 0; i < ns; i++) {
        const rec *r0 = db_first(d, "load", "scene", sc[i], "loader", "ours", NULL);
        const rec *t0 = db_first(d, "load", "scene", sc[i], "loader", "tinyobj", NULL);
        double bytes = rec_num(r0 ? r0 : t0, "bytes");
        stat so = db_stat(d, "sec", "load", "scene", sc[i], "loader", "ours", NULL);
        stat st = db_stat(d, "sec", "load", "scene", sc[i], "loader", "tinyobj", NULL);
        stat ro = db_stat(d, "rss", "load", "scene", sc[i], "loader", "ours", NULL);
        stat rt = db_stat(d, "rss", "load", "scene", sc[i], "loader", "tinyobj", NULL);
        stat ro0 = db_stat(d, "rss0", "load", "scene", sc[i], "loader", "ours", NULL);
        stat rt0 = db_stat(d, "rss0", "load", "scene", sc[i], "loader", "tinyobj", NULL);
        double mb = bytes / 1e6;
        stat tpo = {mb / so.med, mb / so.max, mb / so.min, so.n};
        stat tpt = {mb / st.med, mb / st.max, mb / st.min, st.n};
        double mesh = r0 ? rec_num(r0, "mesh_bytes") : NAN;
        double limit = bytes + 1.5 * mesh, grow_o = ro.med - ro0.med, grow_t = rt.med - rt0.med;
        snprintf(b[8], 96, "%s (+%s)", fmt_num(b[3], 48, ro.med / 1e6, 1),
                 fmt_num(b[4], 48, grow_o / 1e6, 1));
        snprintf(b[9], 96, "%s (+%s)", fmt_num(b[3], 48, rt.med / 1e6, 1),
                 fmt_num(b[4], 48, grow_t / 1e6, 1));
        fprintf(f, "| %s | %.1f | %s | %s | %s | %s | %s | %s | %s | %s |\n", sc[i], mb,
                fmt_stat(b[0], 96, tpo, 1, 1), fmt_stat(b[1], 96, tpt, 1, 1),
                fmt_ratio(b[2], 96, tpo.med, tpt.med), b[8], b[9], fmt_num(b[5], 96, mesh / 1e6, 1),
                fmt_num(b[6], 96, limit / 1e6, 1),
                isnan(mesh) ? "-" : (grow_o <= limit ? "yes" : "**no**"));
    }
    fprintf(f, "\n");
}
