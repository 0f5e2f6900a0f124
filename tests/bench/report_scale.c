/* report_scale.c - report table 6: optimization time and memory per
 * structure against triangle count on the generated scenes, with fitted
 * exponents. The times come from the fixed-work runs (bench_opt --runs scale:
 * exactly N batches, no convergence stop, no time limit), so QUICK and full
 * runs fit the same quantity; the time to converge of the Table 1 runs is
 * added when those runs exist and all stopped by convergence. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "report.h"

/* Generated scenes are named KIND_SIZE (sphere_10k); the kind is the part
 * before the last '_' when SIZE is digits followed by k or m. When run.sh
 * listed the generated scenes ("meta generated"), only those count, so a real
 * scene named like one (hard_duplicate_10k) does not. */
static int gen_kind(const db *d, const char *scene, char *kind, size_t len)
{
    const char *list = db_meta(d, "generated", NULL);
    if (list) {
        size_t n = strlen(scene);
        const char *p = list;
        while ((p = strstr(p, scene)) && !((p == list || p[-1] == ' ') && (!p[n] || p[n] == ' ')))
            p += n;
        if (!p)
            return 0;
    }
    const char *u = strrchr(scene, '_');
    if (!u || !u[1])
        return 0;
    const char *p = u + 1;
    while (*p >= '0' && *p <= '9')
        p++;
    if (p == u + 1 || !((*p == 'k' || *p == 'm') && !p[1]))
        return 0;
    snprintf(kind, len, "%.*s", (int)(u - scene), scene);
    return 1;
}

/* Least-squares slope of log(y) against log(x) over the finite positive
 * pairs; NAN with fewer than two. */
static double fit_exponent(const double *x, const double *y, size_t n)
{
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    size_t m = 0;
    for (size_t i = 0; i < n; i++) {
        if (!(x[i] > 0 && y[i] > 0) || !isfinite(y[i]))
            continue;
        double lx = log(x[i]), ly = log(y[i]);
        sx += lx, sy += ly, sxx += lx * lx, sxy += lx * ly;
        m++;
    }
    if (m < 2)
        return NAN;
    double den = (double)m * sxx - sx * sx;
    return den != 0 ? ((double)m * sxy - sx * sy) / den : NAN;
}

/* The generated scenes that have records of `run`, grouped by kind: fills
 * kinds (names in kbuf) and returns their count. */
static size_t kinds_of(const db *d, const char *run, char kbuf[][64], size_t max)
{
    const char *sc[REP_MAXS];
    size_t ns = db_distinct(d, "opt", "scene", sc, REP_MAXS), nk = 0;
    for (size_t i = 0; i < ns; i++) {
        char k[64];
        if (!gen_kind(d, sc[i], k, sizeof k) || !db_first(d, "opt", "scene", sc[i], "run", run, NULL))
            continue;
        size_t j = 0;
        while (j < nk && strcmp(kbuf[j], k))
            j++;
        if (j == nk && nk < max)
            snprintf(kbuf[nk++], 64, "%s", k);
    }
    return nk;
}

static double tris_of(const db *d, const char *scene)
{
    return rec_num(db_first(d, "opt", "scene", scene, NULL), "tris");
}

/* Scenes of one kind with records of `run`, by triangle count. */
static size_t scenes_of(const db *d, const char *run, const char *kind, const char **out)
{
    const char *sc[REP_MAXS];
    size_t ns = db_distinct(d, "opt", "scene", sc, REP_MAXS), m = 0;
    for (size_t i = 0; i < ns; i++) {
        char k[64];
        if (gen_kind(d, sc[i], k, sizeof k) && !strcmp(k, kind) &&
            db_first(d, "opt", "scene", sc[i], "run", run, NULL))
            out[m++] = sc[i];
    }
    for (size_t i = 1; i < m; i++) /* by triangle count (insertion sort) */
        for (size_t j = i; j > 0 && tris_of(d, out[j]) < tris_of(d, out[j - 1]); j--) {
            const char *t = out[j];
            out[j] = out[j - 1];
            out[j - 1] = t;
        }
    return m;
}

static double per_tri(const rec *mem, const char *field, double n)
{
    return mem ? rec_num(mem, field) / n : NAN;
}

/* t90 in CPU seconds per run: the run's CPU seconds x (t90 / its wall
 * seconds), i.e. the history's wall clock rescaled to the run's CPU time. */
static stat t90_cpu(const db *d, const char *scene)
{
    size_t n = 0;
    const rec **rs = db_select(d, &n, "opt", "scene", scene, "run", "scale", NULL);
    double *v = malloc((n ? n : 1) * sizeof *v);
    stat s = {NAN, NAN, NAN, 0};
    if (rs && v) {
        for (size_t i = 0; i < n; i++)
            v[i] = rec_num(rs[i], "cpu_sec") * rec_num(rs[i], "t90") / rec_num(rs[i], "sec");
        s = stat_of(v, n);
    }
    free(v);
    free(rs);
    return s;
}

static void converge_table(FILE *f, const db *d)
{
    char kinds[32][64];
    size_t nk = kinds_of(d, "ins_binned", kinds, 32);
    if (!nk)
        return;
    fprintf(f,
            "\nTime to converge: the insertion-from-binned-SAH runs of Table 1 (defaults: "
            "convergence stop or iteration cap%s), median [min, max]. Their exponent is "
            "fitted only when every size of the kind stopped by convergence (a run cut by the "
            "time limit says nothing about the time to converge).\n\n"
            "| kind | triangles | wall s | iterations | stop |\n|---|---:|---:|---:|---|\n",
            strcmp(db_meta(d, "opt_cap", "0"), "0") ? ", plus the time cap of the header" : "");
    char b[2][64];
    for (size_t k = 0; k < nk; k++) {
        const char *sc[REP_MAXS];
        size_t m = scenes_of(d, "ins_binned", kinds[k], sc);
        double xs[REP_MAXS], ys[REP_MAXS];
        int all_conv = 1;
        for (size_t i = 0; i < m; i++) {
            const rec *o = db_first(d, "opt", "scene", sc[i], "run", "ins_binned", NULL);
            stat os = db_stat(d, "sec", "opt", "scene", sc[i], "run", "ins_binned", NULL);
            const char *stop = rec_get(o, "stop");
            all_conv &= stop && !strcmp(stop, "converged");
            xs[i] = rec_num(o, "tris");
            ys[i] = os.med;
            fprintf(f, "| %s | %.0f | %s | %.0f | %s |\n", kinds[k], xs[i],
                    fmt_stat(b[0], 64, os, 1, 2), rec_num(o, "iterations"), stop ? stop : "-");
        }
        if (m < 2)
            snprintf(b[1], 64, "- (one size)");
        else if (!all_conv)
            snprintf(b[1], 64, "n/a (not every run converged)");
        else
            fmt_num(b[1], 64, fit_exponent(xs, ys, m), 2);
        fprintf(f, "| **%s: fitted exponent b** | | %s | | |\n", kinds[k], b[1]);
    }
}

void rep_table6(FILE *f, const db *d)
{
    char kinds[32][64];
    size_t nk = kinds_of(d, "scale", kinds, 32);
    fprintf(f, "## Table 6: scaling with triangle count\n\n");
    if (!nk) {
        rep_na(f, d, "scaling");
        return;
    }
    const char *nb = db_meta(d, "scale_batches", "?");
    fprintf(f,
            "Generated scenes (`bvhopt gen KIND --tris N --seed 1`). Fixed work: insertion "
            "from binned SAH with the defaults but exactly **%s batches** (no convergence "
            "stop, no time limit), %s runs per scene at threads = 1; seconds are process CPU "
            "seconds, median [min, max]. A batch "
            "is 1%% of the nodes, so the %s batches are the same relative amount of work at "
            "every size. *gain* = cost reduction after the %s batches; *t90* = seconds until "
            "the cost first came within 10%% of that gain (median over the runs; the history's "
            "wall clock rescaled by the run's CPU / wall ratio; a quality criterion fixed "
            "relative to each run's own gain). The exponent b fits time = a "
            "n^b by least squares on log-log over the sizes of one kind, for the binned SAH "
            "build (timed inside these runs), the %s batches, and t90. Bytes per triangle of "
            "each structure: the mesh (float positions + 32-bit indices), the editable tree "
            "(%s-byte nodes, allocated capacity), the traversal layout (binary + wide nodes + "
            "triangle copies), the optimizer's peak scratch memory (undo log, queue, batch "
            "sets, best-tree copy, history) and what a second thread adds to it (the same "
            "%s batches with threads = 2, which give the same trees: the peak scratch "
            "difference, i.e. the worker contexts' logs, queues, plan views and the batch's "
            "change bitmaps).\n\n",
            nb, db_meta(d, "reps", "?"), nb, nb, nb, db_meta(d, "node_bytes", "40"), nb);
    fprintf(f,
            "| kind | triangles | binned build s | %s batches s | ms per batch | gain %% | t90 "
            "s | mesh B/tri | tree B/tri | trace B/tri | optimizer scratch B/tri | per extra "
            "thread B/tri |\n"
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
            nb);
    char b[11][64];
    for (size_t k = 0; k < nk; k++) {
        const char *sc[REP_MAXS];
        size_t m = scenes_of(d, "scale", kinds[k], sc);
        double xs[REP_MAXS], ys[REP_MAXS], bs[REP_MAXS], t9[REP_MAXS];
        int all_t90 = 1;
        for (size_t i = 0; i < m; i++) {
            const rec *o = db_first(d, "opt", "scene", sc[i], "run", "scale", NULL);
            stat os = db_stat(d, "cpu_sec", "opt", "scene", sc[i], "run", "scale", NULL);
            stat bld = db_stat(d, "build_sec", "opt", "scene", sc[i], "run", "scale", NULL);
            stat t90 = t90_cpu(d, sc[i]);
            const rec *mem = db_first(d, "mem", "scene", sc[i], NULL);
            double n = rec_num(o, "tris"), it = rec_num(o, "iterations");
            double c0 = rec_num(o, "initial"), c1 = rec_num(o, "cost");
            xs[i] = n;
            ys[i] = os.med;
            bs[i] = bld.med;
            t9[i] = t90.med;
            all_t90 &= isfinite(t90.med);
            const rec *o2 = db_first(d, "opt", "scene", sc[i], "run", "scale_t2", NULL);
            double extra2 = o2 ? (rec_num(o2, "extra_bytes") - rec_num(o, "extra_bytes")) / n : NAN;
            fprintf(f, "| %s | %.0f | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n",
                    kinds[k], n,
                    fmt_stat(b[0], 64, bld, 1, 3), fmt_stat(b[1], 64, os, 1, 3),
                    fmt_num(b[2], 64, it > 0 ? 1e3 * os.med / it : NAN, 2),
                    fmt_num(b[3], 64, 100.0 * (c0 - c1) / c0, 2), fmt_num(b[4], 64, t90.med, 3),
                    fmt_num(b[5], 64, per_tri(mem, "mesh_bytes", n), 1),
                    fmt_num(b[6], 64, per_tri(mem, "tree_bytes", n), 1),
                    fmt_num(b[7], 64, per_tri(mem, "trace_bytes", n), 1),
                    fmt_num(b[8], 64, per_tri(mem, "opt_extra", n), 1), fmt_num(b[9], 64, extra2, 1));
        }
        if (all_t90)
            fmt_num(b[2], 64, fit_exponent(xs, t9, m), 2);
        else
            snprintf(b[2], 64, "n/a (no gain at some sizes)");
        fprintf(f, "| **%s: fitted exponent b** | | %s | %s | | | %s | | | | | |\n", kinds[k],
                fmt_num(b[0], 64, fit_exponent(xs, bs, m), 2),
                fmt_num(b[1], 64, fit_exponent(xs, ys, m), 2), b[2]);
    }
    converge_table(f, d);
    fprintf(f, "\n");
}
