/* report_opt.c - report table 1 (the slides' table), the figures (iterations
 * x cost, iterations x time per iteration, time x cost), table 2 (speed
 * against error, selection variants, fixed time budgets). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "report.h"
#include "svg.h"

static const char *const ins_runs[2] = {"ins_median", "ins_binned"};

/* Render-time improvement in %: the samples of the tree before and after
 * optimization are taken in pairs (the same rep, one right after the other),
 * so each pair's (before - after) / before sees the same machine load; the
 * median over the pairs is reported. */
static stat improvement(const db *d, const char *scene, const char *run, const char *path)
{
    size_t nb = 0, na = 0;
    const rec **bs = db_select(d, &nb, "render", "scene", scene, "run", run, "phase", "before",
                               "path", path, NULL);
    const rec **as = db_select(d, &na, "render", "scene", scene, "run", run, "phase", "after",
                               "path", path, NULL);
    double *v = malloc((nb ? nb : 1) * sizeof *v);
    stat s = {NAN, NAN, NAN, 0};
    size_t n = 0;
    if (bs && as && v) {
        for (size_t i = 0; i < nb; i++)
            for (size_t j = 0; j < na; j++) {
                const char *ri = rec_get(bs[i], "rep"), *rj = rec_get(as[j], "rep");
                if (!ri || !rj || strcmp(ri, rj))
                    continue;
                double tb = rec_num(bs[i], "prim_sec") + rec_num(bs[i], "shadow_sec");
                double ta = rec_num(as[j], "prim_sec") + rec_num(as[j], "shadow_sec");
                v[n++] = 100.0 * (tb - ta) / tb;
                break;
            }
        s = stat_of(v, n);
    }
    free(v);
    free(bs);
    free(as);
    return s;
}

void rep_table1(FILE *f, const db *d)
{
    const char *sc[REP_MAXS];
    size_t ns = rep_section(f, d, "Table 1: insertion-based optimization (the slides' table)",
                            "opt", "opt", sc);
    if (!ns)
        return;
    char cap[128] = "";
    if (strcmp(db_meta(d, "opt_cap", "0"), "0"))
        snprintf(cap, sizeof cap,
                 ", **plus a time limit of %s s on every run** (the cap of the "
                 "header)",
                 db_meta(d, "opt_cap", "?"));
    if (atoi(db_meta(d, "opt_reps", "5")) < 5)
        fprintf(f,
                "**This run times %s runs of each insertion row, fewer than the 5 of the full "
                "run (QUICK); the spread [min, max] is over those.**\n\n",
                db_meta(d, "opt_reps", "?"));
    fprintf(f,
            "SAH cost with **C_T = 1, C_I = 1**, leaf size 1, one thread, optimizer defaults "
            "(`opt_params_default`: insertion, comb selection with the stall remedy, batch "
            "0.01, convergence window and iteration cap)%s. Build seconds (process CPU time) and "
            "optimization seconds (the optimizer's wall time, which its time limit uses): "
            "median [min, max] of the runs counted in *n*. Render-time improvement = (before - "
            "after) / before of the CPU time of the tracing thread over the bench rays (primary "
            "+ shadow) on the tree before and after optimization, median [min, max] over %s "
            "sample pairs taken back to back (each sample the mean of passes over >= 50 ms), "
            "robust (binary) / fast (8-wide AVX2, else 4-wide) "
            "path; "
            "nodes and triangles per ray from the robust path (noise-free).\n\n",
            cap, db_meta(d, "opt_reps", db_meta(d, "reps", "?")));
    fprintf(f, "| scene | triangles | initial builder | cost before (C_T=1, C_I=1) | cost after | "
               "change %% | "
               "build s | optimization s | n | iterations | stop | render-time improvement %% "
               "(robust / fast) | nodes/ray before -> after | tris/ray before -> after |\n"
               "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|\n");
    char b[12][96];
    for (size_t i = 0; i < ns; i++)
        for (int k = 0; k < 2; k++) {
            const rec *r = db_first(d, "opt", "scene", sc[i], "run", ins_runs[k], NULL);
            if (!r)
                continue;
            double c0 = rec_num(r, "initial"), c1 = rec_num(r, "cost");
            stat bs = db_stat(d, "build_sec", "opt", "scene", sc[i], "run", ins_runs[k], NULL);
            stat os = db_stat(d, "sec", "opt", "scene", sc[i], "run", ins_runs[k], NULL);
            const rec *wb =
                db_first(d, "work", "scene", sc[i], "run", ins_runs[k], "phase", "before", NULL);
            const rec *wa =
                db_first(d, "work", "scene", sc[i], "run", ins_runs[k], "phase", "after", NULL);
            snprintf(b[6], 96, "%s / %s",
                     fmt_stat(b[4], 48, improvement(d, sc[i], ins_runs[k], "robust"), 1, 1),
                     fmt_stat(b[5], 48, improvement(d, sc[i], ins_runs[k], "fast"), 1, 1));
            snprintf(b[9], 96, "%s -> %s",
                     fmt_num(b[7], 48, wb ? rec_num(wb, "nodes_per_ray") : NAN, 2),
                     fmt_num(b[8], 48, wa ? rec_num(wa, "nodes_per_ray") : NAN, 2));
            snprintf(b[11], 96, "%s -> %s",
                     fmt_num(b[7], 48, wb ? rec_num(wb, "tris_per_ray") : NAN, 2),
                     fmt_num(b[8], 48, wa ? rec_num(wa, "tris_per_ray") : NAN, 2));
            fprintf(f,
                    "| %s | %.0f | %s | %s | %s | %s | %s | %s | %d | %.0f | %s | %s | %s | %s |\n",
                    sc[i], rec_num(r, "tris"), rec_get(r, "builder"), fmt_num(b[0], 96, c0, 3),
                    fmt_num(b[1], 96, c1, 3), fmt_num(b[2], 96, 100.0 * (c1 - c0) / c0, 1),
                    fmt_stat(b[3], 96, bs, 1, 3), fmt_stat(b[10], 96, os, 1, 2), os.n,
                    rec_num(r, "iterations"), rec_get(r, "stop"), b[6], b[9], b[11]);
        }
    fprintf(f, "\n");
}

/* The history of one run as arrays (iteration, cost, seconds). */
typedef struct hist {
    double *it, *cost, *sec;
    size_t n;
} hist;

static hist get_hist(const db *d, const char *scene, const char *run)
{
    hist h = {0};
    size_t n = 0;
    const rec **rs = db_select(d, &n, "hist", "scene", scene, "run", run, NULL);
    h.it = malloc((n ? n : 1) * sizeof *h.it);
    h.cost = malloc((n ? n : 1) * sizeof *h.cost);
    h.sec = malloc((n ? n : 1) * sizeof *h.sec);
    if (rs && h.it && h.cost && h.sec) {
        for (size_t i = 0; i < n; i++) {
            h.it[i] = rec_num(rs[i], "it");
            h.cost[i] = rec_num(rs[i], "cost");
            h.sec[i] = rec_num(rs[i], "sec");
        }
        h.n = n;
    }
    free(rs);
    return h;
}

static void hist_free(hist *h)
{
    free(h->it);
    free(h->cost);
    free(h->sec);
    memset(h, 0, sizeof *h);
}

double hist_best_at(const db *d, const char *scene, const char *run, double t)
{
    hist h = get_hist(d, scene, run);
    double best = NAN;
    for (size_t i = 0; i < h.n; i++)
        if (h.sec[i] <= t && !(h.cost[i] >= best))
            best = h.cost[i];
    hist_free(&h);
    return best;
}

static const char *label_of(const char *run)
{
    static const char *const map[][2] = {{"ins_median", "insertion from median"},
                                         {"ins_binned", "insertion from binned SAH"},
                                         {"rot_binned", "rotation (hill climbing)"},
                                         {"ann_binned", "annealing"},
                                         {"comb_plain", "comb, no stall remedy"},
                                         {"random", "random selection"},
                                         {"area", "area selection"},
                                         {"sum", "sum selection"},
                                         {"min", "min selection"},
                                         {"budget", "insertion, fixed budget"}};
    for (size_t i = 0; i < sizeof map / sizeof *map; i++)
        if (!strcmp(map[i][0], run))
            return map[i][1];
    return run;
}

static int plot(const db *d, const char *scene, const char *outdir, const char *file,
                const char *title, const char *xl, const char *yl, int kind, int logx,
                const char *const *runs, size_t nr)
{
    svg_series s[8];
    hist h[8];
    double *dt[8] = {0};
    size_t k = 0;
    for (size_t i = 0; i < nr && k < 8; i++) {
        h[k] = get_hist(d, scene, runs[i]);
        if (h[k].n < 2) {
            hist_free(&h[k]);
            continue;
        }
        s[k].name = label_of(runs[i]);
        s[k].n = h[k].n;
        if (kind == 0) { /* iterations x cost */
            s[k].x = h[k].it;
            s[k].y = h[k].cost;
        } else if (kind == 1) { /* iterations x seconds per iteration */
            dt[k] = malloc(h[k].n * sizeof *dt[k]);
            if (!dt[k]) {
                hist_free(&h[k]);
                continue;
            }
            dt[k][0] = NAN;
            for (size_t j = 1; j < h[k].n; j++) {
                double di = h[k].it[j] - h[k].it[j - 1];
                dt[k][j] = di > 0 ? 1e3 * (h[k].sec[j] - h[k].sec[j - 1]) / di : NAN;
            }
            s[k].x = h[k].it;
            s[k].y = dt[k];
        } else { /* seconds x cost */
            s[k].x = h[k].sec;
            s[k].y = h[k].cost;
        }
        k++;
    }
    char path[1024], t[256];
    snprintf(path, sizeof path, "%s/%s", outdir, file);
    snprintf(t, sizeof t, "%s: %s", scene, title);
    svg_plot p = {t, xl, yl, "SAH cost with C_T = 1, C_I = 1; one thread", logx, 0};
    int rc = k ? svg_line_plot(path, &p, s, k) : -1;
    for (size_t i = 0; i < k; i++) {
        hist_free(&h[i]);
        free(dt[i]);
    }
    return rc;
}

void rep_figures(FILE *f, const db *d, const char *outdir)
{
    const char *sc[REP_MAXS];
    size_t ns = rep_section(f, d, "Figures 1-3: cost history", "hist", "opt", sc);
    if (!ns)
        return;
    fprintf(f,
            "Per scene: Figure 1 iterations (batches; sweeps for rotations) x SAH cost, Figure "
            "2 iterations x milliseconds per iteration, Figure 3 seconds x SAH cost for "
            "insertion against the rotation baselines (first run of each; C_T = 1, C_I = 1).\n\n");
    static const char *const f12[] = {"ins_median", "ins_binned", "comb_plain", "random"};
    static const char *const f3[] = {"ins_median", "ins_binned", "rot_binned", "ann_binned"};
    for (size_t i = 0; i < ns; i++) {
        char n1[300], n2[300], n3[300];
        snprintf(n1, sizeof n1, "fig1_%s.svg", sc[i]);
        snprintf(n2, sizeof n2, "fig2_%s.svg", sc[i]);
        snprintf(n3, sizeof n3, "fig3_%s.svg", sc[i]);
        int ok1 = plot(d, sc[i], outdir, n1, "iterations x cost", "iteration", "SAH cost", 0, 0,
                       f12, 4) == 0;
        int ok2 = plot(d, sc[i], outdir, n2, "iterations x time per iteration", "iteration",
                       "ms per iteration", 1, 0, f12, 4) == 0;
        int ok3 =
            plot(d, sc[i], outdir, n3, "time x cost", "seconds", "SAH cost", 2, 1, f3, 4) == 0;
        fprintf(f, "**%s**: ", sc[i]);
        if (ok1)
            fprintf(f, "[Figure 1](%s) ", n1);
        if (ok2)
            fprintf(f, "[Figure 2](%s) ", n2);
        if (ok3)
            fprintf(f, "[Figure 3](%s)", n3);
        fprintf(f, "\n\n");
        if (ok1)
            fprintf(f, "![%s: iterations x cost](%s)\n", sc[i], n1);
        if (ok3)
            fprintf(f, "![%s: time x cost](%s)\n", sc[i], n3);
        fprintf(f, "\n");
    }
}

/* Reference targets of the optimizer (final SAH cost at most, within seconds);
 * shown next to the measured costs, labelled as targets. */
static const struct {
    const char *scene;
    double cost, within;
} targets[] = {{"oa_thor", 28.2, 10},    {"oacmpctf3", 33.5, 10},      {"cyberparcour01", 17.6, 10},
               {"ons_reborn", 46.5, 20}, {"city_composite", 53.5, 60}, {"armadillo", 26.8, 10}};

static double target_of(const char *scene, double *within)
{
    for (size_t i = 0; i < sizeof targets / sizeof *targets; i++)
        if (!strcmp(targets[i].scene, scene)) {
            *within = targets[i].within;
            return targets[i].cost;
        }
    *within = NAN;
    return NAN;
}

void rep_table2(FILE *f, const db *d)
{
    const char *sc[REP_MAXS];
    size_t ns = rep_section(f, d, "Table 2: speed against error", "hist", "opt", sc);
    if (!ns)
        return;
    static const double pct[] = {1, 3, 10, 30, 100, 300};
    fprintf(f, "T = the time insertion from binned SAH took to stop (its first run; defaults). "
               "Each cell: the best cost a run had reached after that share of T, as the gap to "
               "that converged insertion cost, in %% (negative = better). Rotation and annealing "
               "run from the same binned SAH tree with a time limit of 3 T (and their own "
               "convergence stop). C_T = 1, C_I = 1.\n\n");
    fprintf(f, "| scene | T s | method | 1%% | 3%% | 10%% | 30%% | 100%% | 300%% | final cost | "
               "its time s | stop |\n|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|\n");
    char b[8][64];
    static const char *const rows[] = {"ins_binned", "ins_median", "rot_binned", "ann_binned"};
    for (size_t i = 0; i < ns; i++) {
        const rec *ref = db_first(d, "opt", "scene", sc[i], "run", "ins_binned", "rep", "0", NULL);
        if (!ref)
            continue;
        double T = rec_num(ref, "sec"), cstar = rec_num(ref, "cost");
        for (size_t r = 0; r < 4; r++) {
            const rec *o = db_first(d, "opt", "scene", sc[i], "run", rows[r], "rep", "0", NULL);
            if (!o)
                continue;
            fprintf(f, "| %s | %s | %s |", sc[i], fmt_num(b[0], 64, T, 2), label_of(rows[r]));
            for (size_t p = 0; p < 6; p++) {
                double c = hist_best_at(d, sc[i], rows[r], pct[p] / 100.0 * T);
                fprintf(f, " %s |", fmt_num(b[1], 64, 100.0 * (c - cstar) / cstar, 2));
            }
            fprintf(f, " %s | %s | %s |\n", fmt_num(b[2], 64, rec_num(o, "cost"), 3),
                    fmt_num(b[3], 64, rec_num(o, "sec"), 2), rec_get(o, "stop"));
        }
    }

    fprintf(f,
            "\nSelection variants (insertion from binned SAH, one run each; *comb* is the "
            "default with the stall remedy: %s). The remedy helps on a scene when *comb* ends "
            "lower than *comb, no stall remedy*.\n\n",
            "a share of random picks per batch, raised after batches without a new best, and a "
            "short tabu list");
    fprintf(f,
            "| scene | selection | final cost | change %% | iterations | seconds | stop | random "
            "picks |\n|---|---|---:|---:|---:|---:|---|---:|\n");
    static const char *const vars[] = {"ins_binned", "comb_plain", "area", "sum", "min", "random"};
    for (size_t i = 0; i < ns; i++)
        for (size_t v = 0; v < 6; v++) {
            const rec *o = db_first(d, "opt", "scene", sc[i], "run", vars[v], "rep", "0", NULL);
            if (!o || (v == 0 && !db_first(d, "opt", "scene", sc[i], "run", "comb_plain", NULL)))
                continue;
            double c0 = rec_num(o, "initial"), c1 = rec_num(o, "cost");
            fprintf(f, "| %s | %s | %s | %s | %.0f | %s | %s | %.0f |\n", sc[i],
                    v == 0 ? "comb (default)" : label_of(vars[v]), fmt_num(b[0], 64, c1, 3),
                    fmt_num(b[1], 64, 100.0 * (c1 - c0) / c0, 2), rec_num(o, "iterations"),
                    fmt_num(b[2], 64, rec_num(o, "sec"), 2), rec_get(o, "stop"),
                    rec_num(o, "random_picks"));
        }

    fprintf(f,
            "\nFixed time budgets (insertion from binned SAH, defaults but no convergence stop "
            "and no iteration cap, time limit %s s): best cost reached after 1 s, 3 s and 10 s. "
            "*target*: the reference final cost set for the optimizer (a reference number, not "
            "measured here) and its time.\n\n",
            db_meta(d, "budget", "?"));
    fprintf(f, "| scene | triangles | initial | 1 s | 3 s | 10 s | iterations | target "
               "|\n|---|---:|---:|---:|---:|---:|---:|---|\n");
    for (size_t i = 0; i < ns; i++) {
        const rec *o = db_first(d, "opt", "scene", sc[i], "run", "budget", NULL);
        if (!o)
            continue;
        double lim = rec_num(o, "time_limit"), within;
        double tc = target_of(sc[i], &within);
        fprintf(f, "| %s | %.0f | %s |", sc[i], rec_num(o, "tris"),
                fmt_num(b[0], 64, rec_num(o, "initial"), 3));
        static const double at[3] = {1, 3, 10};
        for (int k = 0; k < 3; k++)
            fprintf(f, " %s |",
                    at[k] <= lim + 1e-9
                        ? fmt_num(b[1], 64, hist_best_at(d, sc[i], "budget", at[k]), 3)
                        : "-");
        snprintf(b[3], 64, "%s within %s s", fmt_num(b[4], 32, tc, 1),
                 fmt_num(b[5], 32, within, 0));
        fprintf(f, " %.0f | %s |\n", rec_num(o, "iterations"), isnan(tc) ? "-" : b[3]);
    }
    fprintf(f, "\n");
}
