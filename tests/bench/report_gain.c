/* report_gain.c - the "render gain" section: what the optimizer's lower
 * SAH cost gives the rays users trace (the renderer's default views and ray
 * kinds), for the binary walk and the default fast walk, next to Embree on
 * the same rays. Records from bench_trace run: gain, gain_tree, trace,
 * trace_work, rays; embree_trace from bench_embree. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "report.h"

/* Work change binned -> optimized of one field of trace_work, in %. */
static double work_change(const db *d, const char *scene, const char *path, const char *field)
{
    const rec *b = db_first(d, "trace_work", "scene", scene, "tree", "binned_leaf1", "path", path,
                            NULL);
    const rec *a = db_first(d, "trace_work", "scene", scene, "tree", "optimized", "path", path,
                            NULL);
    if (!a || !b || !(rec_num(b, field) > 0))
        return NAN;
    return 100.0 * (rec_num(a, field) - rec_num(b, field)) / rec_num(b, field);
}

static const char *fmt_pct(char *buf, size_t len, double x)
{
    if (isnan(x))
        return "-";
    snprintf(buf, len, "%+.1f", x);
    return buf;
}

/* "median [min, max]" of the per-repetition gains, signed. */
static const char *fmt_gain(char *buf, size_t len, stat s)
{
    if (!s.n || isnan(s.med))
        return "-";
    snprintf(buf, len, "%+.1f [%+.1f, %+.1f]", s.med, s.min, s.max);
    return buf;
}

/* Median seconds of all rays of a trace-type record set (closest + any). */
static double all_sec(const db *d, const char *type, const char *scene, const char *tree,
                      const char *path)
{
    stat p = tree ? db_stat(d, "prim_sec", type, "scene", scene, "tree", tree, "path", path, NULL)
                  : db_stat(d, "prim_sec", type, "scene", scene, NULL);
    stat s = tree ? db_stat(d, "shadow_sec", type, "scene", scene, "tree", tree, "path", path,
                            NULL)
                  : db_stat(d, "shadow_sec", type, "scene", scene, NULL);
    return p.med + s.med;
}

void rep_gain(FILE *f, const db *d)
{
    const char *sc[REP_MAXS];
    size_t ns = rep_section(f, d, "Render gain: the optimized tree on the default rays", "gain",
                            "trace", sc);
    if (!ns)
        return;
    const rec *w = db_first(d, "trace_work", "path", "fast", NULL);
    fprintf(f,
            "The renderer's default rays (`core/render_views.h`, `tests/bench/bench_rays.h`): "
            "four views at %s (inside views for enclosures such as the game maps in their sky "
            "boxes, outside views around closed objects), one camera ray per pixel, and for "
            "each camera hit one diffuse bounce ray (cosine-weighted, seeded) and one shadow "
            "ray to the view's light. Trees: binned SAH with one triangle per leaf, and the "
            "same tree optimized by insertion with the default parameters for %s s (wall "
            "time; C_T = C_I = 1). *wide cost*: the fast walk's tree under its cost model "
            "(`core/trace.h`, TRACE_WIDE8_COST_*), collapsed by the dynamic program (the "
            "default) and, in brackets, greedily. *gain* = time binned -> optimized in %% (+ = faster), "
            "median [min, max] over %s repetitions, each repetition timing both trees side by "
            "side (CPU time of the tracing thread). Work per ray: *robust* = inner nodes "
            "whose child boxes were tested, *fast* = wide nodes visited (`%s`); tris = "
            "triangle tests. *target*: fast gain >= 0.8 x binary gain - 2 points, "
            "and positive wherever the binary nodes/ray fall by 10 %% or more. Embree: "
            "`rtcIntersect1` / `rtcOccluded1` on the same rays (its own BVH, quality MEDIUM).\n\n",
            db_meta(d, "rays", "?"), db_meta(d, "gain_budget", "?"), db_meta(d, "reps", "?"),
            w ? rec_get(w, "kind") : "?");
    fprintf(f, "| scene | triangles | views (inside) | rays | SAH binned -> optimized | wide "
               "cost binned -> optimized (greedy collapse) | "
               "robust gain %% | robust nodes/ray | fast gain %% | fast nodes/ray | fast "
               "tris/ray | target | Embree Mrays/s | optimized fast / Embree |\n"
               "|---|---:|---|---:|---|---|---:|---:|---:|---:|---:|---|---:|---:|\n");
    char b[12][96];
    for (size_t i = 0; i < ns; i++) {
        const rec *gt = db_first(d, "gain_tree", "scene", sc[i], NULL);
        const rec *rv = db_first(d, "rays", "scene", sc[i], NULL);
        const rec *tr = db_first(d, "trace", "scene", sc[i], NULL);
        stat gr = db_stat(d, "all", "gain", "scene", sc[i], "path", "robust", NULL);
        stat gf = db_stat(d, "all", "gain", "scene", sc[i], "path", "fast", NULL);
        double rn = work_change(d, sc[i], "robust", "all_nodes");
        double fnod = work_change(d, sc[i], "fast", "all_nodes");
        double ftri = work_change(d, sc[i], "fast", "all_tris");
        double nrays = tr ? rec_num(tr, "primary") + rec_num(tr, "shadow") : NAN;
        double e = all_sec(d, "embree_trace", sc[i], NULL, NULL);
        double of = all_sec(d, "trace", sc[i], "optimized", "fast");
        int met = gf.med >= 0.8 * gr.med - 2.0 && (!(rn <= -10.0) || gf.med > 0);
        double s0 = gt ? rec_num(gt, "sah_binned") : NAN, s1 = gt ? rec_num(gt, "sah_opt") : NAN;
        snprintf(b[0], 96, "%.2f -> %.2f (%+.1f %%)", s0, s1, 100.0 * (s1 - s0) / s0);
        double w0 = gt ? rec_num(gt, "wide_binned") : NAN, w1 = gt ? rec_num(gt, "wide_opt") : NAN;
        char wc[96];
        snprintf(wc, sizeof wc, "%.2f -> %.2f (%+.1f %%) (%.2f -> %.2f)", w0, w1,
                 100.0 * (w1 - w0) / w0, gt ? rec_num(gt, "greedy_binned") : NAN,
                 gt ? rec_num(gt, "greedy_opt") : NAN);
        snprintf(b[1], 96, "%.0f (%.0f)", rv ? rec_num(rv, "views") : NAN,
                 rv ? rec_num(rv, "inside") : NAN);
        fprintf(f, "| %s | %.0f | %s | %.0f | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n",
                sc[i], tr ? rec_num(tr, "tris") : NAN, b[1], nrays, b[0], wc, fmt_gain(b[2], 96, gr),
                fmt_pct(b[3], 96, rn), fmt_gain(b[4], 96, gf), fmt_pct(b[5], 96, fnod),
                fmt_pct(b[6], 96, ftri), gr.n && gf.n ? (met ? "met" : "**missed**") : "-",
                fmt_num(b[7], 96, nrays / e / 1e6, 2), fmt_ratio(b[8], 96, e, of));
    }
    fprintf(f, "\nPer ray kind (gain %% median [min, max]; work change in %%, binned -> "
               "optimized).\n\n| scene | kind | robust gain %% | robust nodes/ray | robust "
               "tris/ray | fast gain %% | fast nodes/ray | fast tris/ray |\n"
               "|---|---|---:|---:|---:|---:|---:|---:|\n");
    static const char *kinds[3][3] = {{"camera", "cam_nodes", "cam_tris"},
                                      {"diffuse", "diff_nodes", "diff_tris"},
                                      {"shadow", "shadow_nodes", "shadow_tris"}};
    for (size_t i = 0; i < ns; i++)
        for (int k = 0; k < 3; k++) {
            stat gr = db_stat(d, kinds[k][0], "gain", "scene", sc[i], "path", "robust", NULL);
            stat gf = db_stat(d, kinds[k][0], "gain", "scene", sc[i], "path", "fast", NULL);
            fprintf(f, "| %s | %s | %s | %s | %s | %s | %s | %s |\n", sc[i], kinds[k][0],
                    fmt_gain(b[0], 96, gr), fmt_pct(b[1], 96, work_change(d, sc[i], "robust", kinds[k][1])),
                    fmt_pct(b[2], 96, work_change(d, sc[i], "robust", kinds[k][2])),
                    fmt_gain(b[3], 96, gf), fmt_pct(b[4], 96, work_change(d, sc[i], "fast", kinds[k][1])),
                    fmt_pct(b[5], 96, work_change(d, sc[i], "fast", kinds[k][2])));
        }
    fprintf(f, "\n");
}
