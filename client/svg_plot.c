/* svg_plot.c - the SVG line-plot writer (see svg_plot.h). */
#include "svg_plot.h"

#include <math.h>
#include <string.h>

#define DEFAULT_MAX_POINTS 4000

typedef struct axis {
    double lo, hi, step; /* range extended to whole ticks */
} axis;

typedef struct frame {
    double left, right, top, bottom; /* plot area in SVG coordinates */
} frame;

static void xml_text(FILE *f, const char *s)
{
    for (; s && *s; s++) {
        switch (*s) {
        case '&': fputs("&amp;", f); break;
        case '<': fputs("&lt;", f); break;
        case '>': fputs("&gt;", f); break;
        case '"': fputs("&quot;", f); break;
        case '\'': fputs("&apos;", f); break;
        default:
            if ((unsigned char)*s >= 0x20 || *s == '\t' || *s == '\n')
                fputc(*s, f);
        }
    }
}

static double nice_step(double span, int ticks)
{
    double raw = span / (ticks > 1 ? ticks - 1 : 1);
    if (!(raw > 0) || !isfinite(raw))
        return 1;
    double e = pow(10, floor(log10(raw))), m = raw / e;
    return (m < 1.5 ? 1 : m < 3 ? 2 : m < 7 ? 5 : 10) * e;
}

/* A range covering [lo, hi] with about `ticks` whole ticks. */
static axis make_axis(double lo, double hi, int ticks)
{
    axis a;
    if (!isfinite(lo) || !isfinite(hi)) {
        lo = 0;
        hi = 1;
    }
    if (hi - lo <= fabs(hi) * 1e-12) { /* flat series: a small band around it */
        double d = fabs(hi) > 0 ? fabs(hi) * 0.05 : 0.5;
        lo -= d;
        hi += d;
    }
    a.step = nice_step(hi - lo, ticks);
    a.lo = floor(lo / a.step) * a.step;
    a.hi = ceil(hi / a.step) * a.step;
    if (a.hi <= a.lo)
        a.hi = a.lo + a.step;
    return a;
}

static void tick_label(char *buf, size_t len, double v, double step)
{
    if (fabs(v) < step * 1e-9)
        v = 0;
    if (fabs(v) >= 1e6 || (fabs(v) > 0 && fabs(v) < 1e-4)) {
        snprintf(buf, len, "%g", v);
        return;
    }
    int dec = step >= 1 ? 0 : (int)ceil(-log10(step) - 1e-9);
    if (dec > 8)
        dec = 8;
    snprintf(buf, len, "%.*f", dec, v);
}

static double map(double v, double lo, double hi, double a, double b)
{
    return a + (v - lo) / (hi - lo) * (b - a);
}

size_t svg_plot_points(size_t n, size_t max_points)
{
    if (max_points == 0)
        max_points = DEFAULT_MAX_POINTS;
    if (max_points < 4)
        max_points = 4;
    if (n <= max_points)
        return n;
    size_t buckets = max_points / 2, out = 0;
    for (size_t b = 0; b < buckets; b++) {
        size_t s = n * b / buckets, e = n * (b + 1) / buckets;
        out += e - s >= 2 ? 2 : e - s;
    }
    return out;
}

static void emit_point(FILE *f, const svg_plot *p, size_t i, const double *y, const axis *ax,
                       const axis *ay, const frame *fr, size_t *count)
{
    if (!isfinite(p->x[i]) || !isfinite(y[i]))
        return;
    fprintf(f, "%s%.2f,%.2f", *count ? " " : "", map(p->x[i], ax->lo, ax->hi, fr->left, fr->right),
            map(y[i], ay->lo, ay->hi, fr->bottom, fr->top));
    (*count)++;
}

/* Writes the points attribute's content; returns the number of points. */
static size_t emit_points(FILE *f, const svg_plot *p, const double *y, const axis *ax,
                          const axis *ay, const frame *fr)
{
    size_t maxp = p->max_points ? p->max_points : DEFAULT_MAX_POINTS, count = 0;
    if (maxp < 4)
        maxp = 4;
    if (p->n <= maxp) {
        for (size_t i = 0; i < p->n; i++)
            emit_point(f, p, i, y, ax, ay, fr, &count);
        return count;
    }
    size_t buckets = maxp / 2;
    for (size_t b = 0; b < buckets; b++) {
        size_t s = p->n * b / buckets, e = p->n * (b + 1) / buckets;
        if (e <= s)
            continue;
        size_t lo = s, hi = s;
        for (size_t i = s; i < e; i++) {
            if (y[i] < y[lo])
                lo = i;
            if (y[i] > y[hi])
                hi = i;
        }
        if (e - s == 1) {
            emit_point(f, p, s, y, ax, ay, fr, &count);
            continue;
        }
        if (lo == hi)
            hi = lo == s ? e - 1 : s;
        size_t a = lo < hi ? lo : hi, c = lo < hi ? hi : lo;
        emit_point(f, p, a, y, ax, ay, fr, &count);
        emit_point(f, p, c, y, ax, ay, fr, &count);
    }
    return count;
}

static void series_id(char *buf, size_t len, const char *name)
{
    size_t n = 0;
    for (; name && *name && n + 1 < len; name++) {
        char c = *name;
        int ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                 c == '_' || c == '-';
        buf[n++] = ok ? c : '-';
    }
    buf[n] = 0;
}

static void range_of(const svg_plot *p, int right, double *lo, double *hi)
{
    *lo = INFINITY;
    *hi = -INFINITY;
    for (size_t s = 0; s < p->nseries; s++) {
        if (!!p->series[s].right_axis != right)
            continue;
        for (size_t i = 0; i < p->n; i++) {
            double v = p->series[s].y[i];
            if (isfinite(v)) {
                *lo = v < *lo ? v : *lo;
                *hi = v > *hi ? v : *hi;
            }
        }
    }
}

static void y_ticks(FILE *f, const axis *a, const frame *fr, int right)
{
    char lab[48];
    int k0 = (int)llround(a->lo / a->step), k1 = (int)llround(a->hi / a->step);
    for (int k = k0; k <= k1 && k - k0 <= 40; k++) {
        double v = k * a->step, y = map(v, a->lo, a->hi, fr->bottom, fr->top);
        tick_label(lab, sizeof lab, v, a->step);
        if (!right)
            fprintf(f, "<line class=\"grid\" x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\" "
                       "stroke=\"#e0e0e0\"/>\n",
                    fr->left, y, fr->right, y);
        double x = right ? fr->right : fr->left;
        fprintf(f, "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\" stroke=\"black\"/>\n", x,
                y, right ? x + 5 : x - 5, y);
        fprintf(f, "<text x=\"%.2f\" y=\"%.2f\" text-anchor=\"%s\">%s</text>\n",
                right ? x + 8 : x - 8, y + 4, right ? "start" : "end", lab);
    }
}

int svg_plot_write(FILE *f, const svg_plot *p)
{
    if (!p || p->n == 0 || p->nseries == 0 || p->nseries > 4 || !p->x)
        return -1;
    double W = p->width > 0 ? p->width : 800, H = p->height > 0 ? p->height : 480;
    int has_right = 0;
    for (size_t s = 0; s < p->nseries; s++)
        has_right |= p->series[s].right_axis != 0;
    frame fr = {80, W - (has_right ? 80 : 30), 60, H - 60};

    double xlo = INFINITY, xhi = -INFINITY, lo, hi;
    for (size_t i = 0; i < p->n; i++)
        if (isfinite(p->x[i])) {
            xlo = p->x[i] < xlo ? p->x[i] : xlo;
            xhi = p->x[i] > xhi ? p->x[i] : xhi;
        }
    axis ax = make_axis(xlo, xhi, 8);
    range_of(p, 0, &lo, &hi);
    axis ay = make_axis(lo, hi, 6);
    range_of(p, 1, &lo, &hi);
    axis ay2 = make_axis(lo, hi, 6);

    fprintf(f, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
               "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" "
               "viewBox=\"0 0 %.0f %.0f\" font-family=\"sans-serif\" font-size=\"12\">\n",
            W, H, W, H);
    fprintf(f, "<title>");
    xml_text(f, p->title);
    fprintf(f, "</title>\n<rect x=\"0\" y=\"0\" width=\"%.0f\" height=\"%.0f\" fill=\"white\"/>\n",
            W, H);
    fprintf(f, "<text class=\"title\" x=\"%.2f\" y=\"22\" text-anchor=\"middle\" "
               "font-size=\"15\">",
            (fr.left + fr.right) / 2);
    xml_text(f, p->title);
    fprintf(f, "</text>\n<g class=\"axes\">\n");

    /* x ticks and vertical grid */
    char lab[48];
    long k0 = llround(ax.lo / ax.step), k1 = llround(ax.hi / ax.step);
    for (long k = k0; k <= k1 && k - k0 <= 40; k++) {
        double v = k * ax.step, x = map(v, ax.lo, ax.hi, fr.left, fr.right);
        tick_label(lab, sizeof lab, v, ax.step);
        fprintf(f, "<line class=\"grid\" x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\" "
                   "stroke=\"#e0e0e0\"/>\n",
                x, fr.top, x, fr.bottom);
        fprintf(f, "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\" stroke=\"black\"/>\n", x,
                fr.bottom, x, fr.bottom + 5);
        fprintf(f, "<text x=\"%.2f\" y=\"%.2f\" text-anchor=\"middle\">%s</text>\n", x,
                fr.bottom + 18, lab);
    }
    y_ticks(f, &ay, &fr, 0);
    if (has_right)
        y_ticks(f, &ay2, &fr, 1);
    fprintf(f, "<rect x=\"%.2f\" y=\"%.2f\" width=\"%.2f\" height=\"%.2f\" fill=\"none\" "
               "stroke=\"black\"/>\n",
            fr.left, fr.top, fr.right - fr.left, fr.bottom - fr.top);
    fprintf(f, "<text class=\"x-label\" x=\"%.2f\" y=\"%.2f\" text-anchor=\"middle\">",
            (fr.left + fr.right) / 2, H - 18);
    xml_text(f, p->x_label);
    double cy = (fr.top + fr.bottom) / 2;
    fprintf(f, "</text>\n<text class=\"y-label\" x=\"18\" y=\"%.2f\" text-anchor=\"middle\" "
               "transform=\"rotate(-90 18 %.2f)\">",
            cy, cy);
    xml_text(f, p->y_label);
    fprintf(f, "</text>\n");
    if (has_right) {
        fprintf(f, "<text class=\"y2-label\" x=\"%.2f\" y=\"%.2f\" text-anchor=\"middle\" "
                   "transform=\"rotate(90 %.2f %.2f)\">",
                W - 18, cy, W - 18, cy);
        xml_text(f, p->y2_label);
        fprintf(f, "</text>\n");
    }
    fprintf(f, "</g>\n");

    for (size_t s = 0; s < p->nseries; s++) {
        const svg_series *sr = &p->series[s];
        char id[64];
        series_id(id, sizeof id, sr->name);
        /* data-points follows the points: the count is exact without a second pass */
        fprintf(f, "<polyline class=\"series\" id=\"series-%s\" fill=\"none\" stroke=\"%s\" "
                   "stroke-width=\"1.5\"%s points=\"",
                id, sr->color ? sr->color : "black",
                sr->dashed ? " stroke-dasharray=\"6 3\"" : "");
        size_t cnt = emit_points(f, p, sr->y, &ax, sr->right_axis ? &ay2 : &ay, &fr);
        fprintf(f, "\" data-points=\"%zu\"/>\n", cnt);
    }

    /* legend: one row between the title and the plot area, centred */
    double total = 0;
    for (size_t s = 0; s < p->nseries; s++)
        total += 40 + 7.0 * (double)(strlen(p->series[s].name ? p->series[s].name : "") +
                                     (p->series[s].right_axis ? 8 : 0));
    double lx = (fr.left + fr.right - total) / 2, ly = fr.top - 12;
    fprintf(f, "<g class=\"legend\">\n");
    for (size_t s = 0; s < p->nseries; s++) {
        const svg_series *sr = &p->series[s];
        fprintf(f, "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\" stroke=\"%s\" "
                   "stroke-width=\"2\"%s/>\n",
                lx, ly - 4, lx + 24, ly - 4, sr->color ? sr->color : "black",
                sr->dashed ? " stroke-dasharray=\"6 3\"" : "");
        fprintf(f, "<text x=\"%.2f\" y=\"%.2f\">", lx + 30, ly);
        xml_text(f, sr->name);
        fprintf(f, "%s</text>\n", sr->right_axis ? " (right)" : "");
        lx += 40 + 7.0 * (double)(strlen(sr->name ? sr->name : "") + (sr->right_axis ? 8 : 0));
    }
    fprintf(f, "</g>\n</svg>\n");
    return ferror(f) ? -1 : 0;
}
