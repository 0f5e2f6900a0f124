/* report.h - the sections of the bench report (report.md) and the cell
 * formatting they share. Each section reads the raw records (report_db.h) and
 * writes Markdown; a section without data says so and why (the reason comes
 * from a "meta skip_SECTION ..." record written by run.sh). */
#ifndef BENCH_REPORT_H
#define BENCH_REPORT_H

#include <stdio.h>

#include "report_db.h"

/* Cells: a number with prec decimals ("-" for NaN); a statistic as
 * "median [min, max]" after multiplying by scale; a ratio "1.23x". */
const char *fmt_num(char *buf, size_t len, double x, int prec);
const char *fmt_stat(char *buf, size_t len, stat s, double scale, int prec);
const char *fmt_ratio(char *buf, size_t len, double a, double b);

/* "_Not available in this run: REASON._" */
void rep_na(FILE *f, const db *d, const char *section);

/* Most scenes a section lists. */
#define REP_MAXS 256

/* Opens a section: prints "## TITLE", puts the scenes of the records of
 * `type` (in order of first appearance, at most REP_MAXS) into sc and
 * returns their count; with none, prints rep_na(skip) and returns 0. */
size_t rep_section(FILE *f, const db *d, const char *title, const char *type, const char *skip,
                   const char **sc);

/* Best (lowest) cost of a history (hist records of scene/run) up to time t;
 * NAN without a history. */
double hist_best_at(const db *d, const char *scene, const char *run, double t);

/* report_opt.c */
void rep_table1(FILE *f, const db *d); /* the slides' table */
void rep_figures(FILE *f, const db *d, const char *outdir);
void rep_table2(FILE *f, const db *d); /* speed against error */

/* report_scale.c */
void rep_table6(FILE *f, const db *d); /* scaling */

/* report_core.c */
void rep_table3(FILE *f, const db *d); /* builders vs Embree */
void rep_table4(FILE *f, const db *d); /* tracing vs Embree */
void rep_table5(FILE *f, const db *d); /* loading vs tinyobjloader */

/* report_par.c */
void rep_partable(FILE *f, const db *d); /* the parallel optimizer */

/* report_gain.c */
void rep_gain(FILE *f, const db *d); /* render gain on the default rays */

#endif
