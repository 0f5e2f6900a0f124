/* svg.h - line plots as standalone SVG files, for the bench report's figures:
 * axes with "nice" (1-2-5) ticks and tick labels, axis labels, a title, one
 * polyline per series and a legend. Plain SVG 1.1, no scripts, no fonts
 * beyond the generic sans-serif. */
#ifndef BENCH_SVG_H
#define BENCH_SVG_H

#include <stddef.h>

typedef struct svg_series {
    const char *name;        /* legend entry */
    const double *x, *y;     /* n points; non-finite points are skipped */
    size_t n;
} svg_series;

typedef struct svg_plot {
    const char *title;
    const char *xlabel, *ylabel;
    const char *note;        /* small text under the title (e.g. "C_T = 1, C_I = 1"); may be NULL */
    int logx, logy;          /* logarithmic axis (points <= 0 are skipped) */
} svg_plot;

/* Writes the plot to path. Returns 0, or -1 when the file cannot be written
 * or no series has a drawable point. */
int svg_line_plot(const char *path, const svg_plot *p, const svg_series *s, size_t ns);

#endif
