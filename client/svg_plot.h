/* svg_plot.h - a small SVG line-plot writer: one x series shared by up to
 * four y series, each on the left or the right y axis, with axes, "nice"
 * ticks, grid, axis labels, title and legend. Every series is one
 * <polyline class="series" id="series-NAME" data-points="K" points="x,y ...">,
 * one point per finite sample (series longer than max_points are reduced to
 * the lowest and highest sample of each of max_points/2 buckets). */
#ifndef BVHOPT_SVG_PLOT_H
#define BVHOPT_SVG_PLOT_H

#include <stddef.h>
#include <stdio.h>

typedef struct svg_series {
    const char *name;   /* legend text; the id uses it with non [A-Za-z0-9_-] as '-' */
    const char *color;  /* SVG color, e.g. "#1f77b4" */
    const double *y;    /* n values (the plot's n) */
    int right_axis;     /* 0: left y axis, 1: right y axis */
    int dashed;
} svg_series;

typedef struct svg_plot {
    const char *title;
    const char *x_label, *y_label, *y2_label; /* y2_label: right axis (may be NULL) */
    const double *x;
    size_t n;
    const svg_series *series;
    size_t nseries;      /* 1..4 */
    int width, height;   /* 0: 800 x 480 */
    size_t max_points;   /* 0: 4000 */
} svg_plot;

/* Writes the plot as a complete SVG document to f. 0, or -1 when p is not
 * valid (no series, n == 0) or writing fails. */
int svg_plot_write(FILE *f, const svg_plot *p);

/* Points the polyline of a series of n samples gets (before dropping
 * non-finite ones), for max_points (0 = default). */
size_t svg_plot_points(size_t n, size_t max_points);

#endif
