/* bench_report.c - writes the bench report from the raw records of one run.
 *
 *   bench_report RAW OUTDIR
 * reads RAW (records of every harness plus run.sh's "meta" lines), writes
 * OUTDIR/report.md and the SVG figures next to it, and prints the main table
 * (Table 1; Table 3 when the optimizer did not run) to stdout. Every number
 * in the report comes from RAW. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "report.h"

const char *fmt_num(char *buf, size_t len, double x, int prec)
{
    if (!isfinite(x))
        snprintf(buf, len, "-");
    else
        snprintf(buf, len, "%.*f", prec, x);
    return buf;
}

const char *fmt_stat(char *buf, size_t len, stat s, double scale, int prec)
{
    if (!s.n)
        snprintf(buf, len, "-");
    else if (s.n == 1)
        snprintf(buf, len, "%.*f", prec, s.med * scale);
    else
        snprintf(buf, len, "%.*f [%.*f, %.*f]", prec, s.med * scale, prec, s.min * scale, prec,
                 s.max * scale);
    return buf;
}

const char *fmt_ratio(char *buf, size_t len, double a, double b)
{
    if (!isfinite(a) || !isfinite(b) || b == 0)
        snprintf(buf, len, "-");
    else
        snprintf(buf, len, "%.2fx", a / b);
    return buf;
}

void rep_na(FILE *f, const db *d, const char *section)
{
    char key[64];
    snprintf(key, sizeof key, "skip_%s", section);
    fprintf(f, "_Not available in this run: %s._\n\n", db_meta(d, key, "no measurements recorded"));
}

size_t rep_section(FILE *f, const db *d, const char *title, const char *type, const char *skip,
                   const char **sc)
{
    size_t ns = db_distinct(d, type, "scene", sc, REP_MAXS);
    fprintf(f, "## %s\n\n", title);
    if (!ns)
        rep_na(f, d, skip);
    return ns;
}

static void header(FILE *f, const db *d)
{
    fprintf(f,
            "# bvhopt benchmark report\n\n"
            "Written by `make bench%s` (tests/bench/run.sh); every number below comes from the "
            "run that wrote this file (raw records: `raw.txt` next to it). The machine is "
            "shared and noisy: read medians, the [min, max] spread and the ratios, not single "
            "digits.\n\n",
            strcmp(db_meta(d, "quick", "0"), "0") ? " QUICK=1" : "");
    static const char *const keys[][2] = {
        {"date", "date"},
        {"commit", "commit"},
        {"cpu", "CPU"},
        {"cores", "cores"},
        {"kernel", "kernel"},
        {"cc", "C compiler"},
        {"cflags", "C flags (core and harnesses)"},
        {"cxx", "C++ compiler and flags (tinyobjloader harness)"},
        {"embree", "Embree"},
        {"tinyobj", "tinyobjloader"},
        {"simd", "our wide tracer"},
        {"mode", "mode"},
        {"sections", "sections"},
        {"threads", "threads"},
        {"cost_model", "cost model"},
        {"reps", "timing runs per measurement (builds, traces, Table 6)"},
        {"opt_reps", "runs of insertion per scene (Table 1; render sample pairs)"},
        {"load_reps", "load processes per loader and file"},
        {"rays", "bench view size (four default views, primary + bounce + shadow rays)"},
        {"opt_cap", "optimizer time cap (0 = none)"},
        {"budget", "fixed optimizer budget (Table 2), s"},
        {"gain_budget", "optimization of the traced trees (Table 4, render gain), s"},
        {"scale_batches", "batches of the fixed-work scaling runs (Table 6)"},
        {"scenes", "scenes"},
        {"predicted", "predicted duration"},
        {"section_times", "time per section"},
        {"elapsed", "bench wall time (harnesses, without the service section)"},
    };
    fprintf(f, "| | |\n|---|---|\n");
    for (size_t i = 0; i < sizeof keys / sizeof *keys; i++) {
        const char *v = db_meta(d, keys[i][0], NULL);
        if (v)
            fprintf(f, "| %s | %s |\n", keys[i][1], v);
    }
    fprintf(f, "\n");
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: bench_report RAW OUTDIR\n");
        return 2;
    }
    db d = {0};
    if (db_load(&d, argv[1])) {
        fprintf(stderr, "bench_report: cannot read %s\n", argv[1]);
        db_free(&d);
        return 1;
    }
    char path[4096];
    snprintf(path, sizeof path, "%s/report.md", argv[2]);
    FILE *f = fopen(path, "w");
    if (!f) {
        fprintf(stderr, "bench_report: cannot write %s\n", path);
        db_free(&d);
        return 1;
    }
    header(f, &d);
    rep_table1(f, &d);
    rep_figures(f, &d, argv[2]);
    rep_table2(f, &d);
    rep_table3(f, &d);
    rep_table4(f, &d);
    rep_gain(f, &d);
    rep_table5(f, &d);
    rep_table6(f, &d);
    rep_partable(f, &d);
    int rc = fclose(f) == 0 ? 0 : 1;
    if (db_first(&d, "opt", NULL))
        rep_table1(stdout, &d);
    else
        rep_table3(stdout, &d);
    db_free(&d);
    return rc;
}
