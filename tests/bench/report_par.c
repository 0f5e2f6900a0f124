/* report_par.c - the "parallel optimizer" table: the insertion optimizer at
 * several thread counts (bench_par records par, parlong, parseed). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "report.h"

void rep_partable(FILE *f, const db *d)
{
    const char *sc[REP_MAXS];
    size_t ns = rep_section(f, d, "Parallel optimizer", "par", "paropt", sc);
    if (!ns)
        return;
    const rec *anyl = db_first(d, "parlong", NULL);
    double sh = anyl ? rec_num(anyl, "short") : NAN;
    fprintf(f,
            "Insertion from binned SAH with the defaults, `threads` = 1, 2, ... (the pool of "
            "core/optimize_par.c; with more than one thread the default fast mode of "
            "core/optimize_plan.c: moves planned on the pool on a tree a chunk or two of moves "
            "old and applied at the places they found, so the trees are not one thread's but "
            "the same for the same seed and thread count: *rerun* says whether a second run "
            "gave the same tree, *1 thread's tree* whether it is one thread's, which only the "
            "exact mode (`threads_exact`) promises). "
            "*Fixed work*: exactly *batches* batches, no convergence stop: wall ms per batch, the "
            "critical path per batch (the optimizer's span_seconds: CPU time of the calling "
            "thread outside parallel phases plus each phase's longest thread, i.e. the wall "
            "time with a free core per thread and free synchronization), the balanced path "
            "(balanced_seconds: the same with each phase's work split evenly over the threads, "
            "which a busy machine's scheduling does not blur), speed-ups against "
            "1 thread on all three, and the CPU overhead (all threads' CPU time over 1 "
            "thread's, their polls between phases included). "
            "*Planned*: moves applied at the places a plan found, in %% of all moves (the rest: "
            "picks searched again by the calling thread, and the treelet sweeps' "
            "restructurings). *Same wall time*: runs of "
            "*budget* seconds (no convergence stop), best cost at %g s and at the budget, and "
            "the wall time until the run reached 1 thread's best cost at the budget (and its "
            "ratio to the budget). The machine's cores are shared "
            "with other jobs (load average in the header), which depresses every wall-clock "
            "speed-up; the critical path is the figure less sensitive to that.\n\n",
            sh);
    fprintf(f, "| scene | triangles | threads | rerun | 1 thread's tree | batches | wall ms/batch | "
               "critical path ms/batch | balanced ms/batch | speed-up wall | speed-up critical "
               "path | speed-up balanced | CPU vs 1 thread | planned %% | budget s | cost at %g s | "
               "cost at budget | time to 1 thread's cost at budget |\n"
               "|---|---:|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
               "---:|\n",
               sh);
    char b[12][64];
    for (size_t i = 0; i < ns; i++) {
        size_t n;
        const rec **rs = db_select(d, &n, "par", "scene", sc[i], NULL);
        const rec *r1 = n ? rs[0] : NULL;
        for (size_t k = 0; k < n; k++) {
            const rec *r = rs[k];
            double nb = rec_num(r, "batches");
            const rec *l = db_first(d, "parlong", "scene", sc[i], "threads", rec_get(r, "threads"),
                                    NULL);
            double tt = l ? rec_num(l, "time_to_target") : NAN;
            double moved = rec_num(r, "moved");
            double lim = l ? rec_num(l, "limit") : NAN;
            char tts[96];
            if (l && isfinite(tt))
                snprintf(tts, sizeof tts, "%.1f s (%.2fx)", tt, tt / lim);
            else if (l)
                snprintf(tts, sizeof tts, "not within %g s", lim);
            else
                snprintf(tts, sizeof tts, "-");
            fprintf(f,
                    "| %s | %.0f | %s | %s | %s | %.0f | %s | %s | %s | %s | %s | %s | %s | %s | "
                    "%s | %s | %s | %s |\n",
                    sc[i], rec_num(r, "tris"), rec_get(r, "threads"),
                    k == 0 ? "-" : rec_num(r, "repeat") == 1 ? "same" : "**differs**",
                    k == 0 ? "-" : rec_num(r, "same_tree") == 1 ? "yes" : "no", nb,
                    fmt_num(b[0], 64, 1e3 * rec_num(r, "sec") / nb, 1),
                    fmt_num(b[1], 64, 1e3 * rec_num(r, "span_sec") / nb, 1),
                    fmt_num(b[9], 64, 1e3 * rec_num(r, "balanced_sec") / nb, 1),
                    fmt_ratio(b[2], 64, rec_num(r1, "sec"), rec_num(r, "sec")),
                    fmt_ratio(b[3], 64, rec_num(r1, "span_sec"), rec_num(r, "span_sec")),
                    fmt_ratio(b[10], 64, rec_num(r1, "balanced_sec"), rec_num(r, "balanced_sec")),
                    fmt_ratio(b[4], 64, rec_num(r, "cpu_sec"), rec_num(r1, "cpu_sec")),
                    fmt_num(b[5], 64, moved > 0 ? 100 * rec_num(r, "planned") / moved : NAN, 1),
                    fmt_num(b[8], 64, lim, 0), fmt_num(b[6], 64, l ? rec_num(l, "cost_short") : NAN, 3),
                    fmt_num(b[7], 64, l ? rec_num(l, "cost_long") : NAN, 3), tts);
        }
        free(rs);
    }
    /* the seed spread of 1 thread at the short budget */
    int have_seeds = 0;
    for (size_t i = 0; i < ns; i++) {
        size_t n;
        const rec **rs = db_select(d, &n, "parseed", "scene", sc[i], NULL);
        const rec *l = db_first(d, "parlong", "scene", sc[i], NULL);
        if (n && l) {
            if (!have_seeds)
                fprintf(f, "\nSeed spread: the best cost of 1 thread at %g s over seeds 1..%zu "
                           "(seed 1 is the row above):\n\n| scene | min | max |\n|---|---:|---:|\n",
                        sh, n + 1);
            have_seeds = 1;
            double lo = rec_num(l, "cost_short"), hi = lo;
            for (size_t k = 0; k < n; k++) {
                double c = rec_num(rs[k], "cost");
                lo = c < lo ? c : lo;
                hi = c > hi ? c : hi;
            }
            fprintf(f, "| %s | %s | %s |\n", sc[i], fmt_num(b[0], 64, lo, 3),
                    fmt_num(b[1], 64, hi, 3));
        }
        free(rs);
    }
    fprintf(f, "\n");
}
