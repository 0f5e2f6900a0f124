/* svg.c - SVG line plots for the bench report. See svg.h. */
#include "svg.h"

#include <math.h>
#include <stdio.h>

#define W 820.0
#define H 460.0
#define ML 84.0  /* margins: left, right (legend), top, bottom */
#define MR 240.0
#define MT 62.0
#define MB 58.0

static const char *const colors[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e",
                                     "#9467bd", "#8c564b", "#e377c2", "#17becf"};

static void xml_text(FILE *f, const char *s)
{
    for (; s && *s; s++) {
        if (*s == '&')
            fputs("&amp;", f);
        else if (*s == '<')
            fputs("&lt;", f);
        else if (*s == '>')
            fputs("&gt;", f);
        else
            fputc(*s, f);
    }
}

static int usable(double v, int logscale) { return isfinite(v) && (!logscale || v > 0); }

typedef struct axis {
    double lo, hi;  /* data range mapped to the axis (log10 values when log) */
    double step;    /* linear tick step */
    int log;
} axis;

static double nice_step(double range)
{
    if (!(range > 0))
        return 1;
    double raw = range / 5, mag = pow(10, floor(log10(raw))), r = raw / mag;
    return mag * (r < 1.5 ? 1 : r < 3.5 ? 2 : r < 7.5 ? 5 : 10);
}

static void axis_fit(axis *a, double lo, double hi, int logscale)
{
    a->log = logscale;
    if (logscale) {
        lo = log10(lo);
        hi = log10(hi);
        a->lo = floor(lo);
        a->hi = ceil(hi);
        if (a->hi <= a->lo)
            a->hi = a->lo + 1;
        a->step = 1;
        return;
    }
    if (hi <= lo) {
        double d = lo != 0 ? fabs(lo) * 0.05 : 1;
        lo -= d;
        hi += d;
    }
    a->step = nice_step(hi - lo);
    a->lo = floor(lo / a->step) * a->step;
    a->hi = ceil(hi / a->step) * a->step;
}

static double axis_pos(const axis *a, double v)
{
    double t = a->log ? log10(v) : v;
    return (t - a->lo) / (a->hi - a->lo);
}

static void tick_label(char *buf, size_t len, const axis *a, double t)
{
    if (a->log) {
        snprintf(buf, len, "%g", pow(10, t));
        return;
    }
    int dec = a->step >= 1 ? 0 : (int)ceil(-log10(a->step) - 1e-9);
    if (fabs(t) < a->step * 1e-6)
        t = 0;
    snprintf(buf, len, "%.*f", dec, t);
}

int svg_line_plot(const char *path, const svg_plot *p, const svg_series *s, size_t ns)
{
    double xlo = INFINITY, xhi = -INFINITY, ylo = INFINITY, yhi = -INFINITY;
    size_t points = 0;
    for (size_t k = 0; k < ns; k++)
        for (size_t i = 0; i < s[k].n; i++) {
            double x = s[k].x[i], y = s[k].y[i];
            if (!usable(x, p->logx) || !usable(y, p->logy))
                continue;
            xlo = x < xlo ? x : xlo;
            xhi = x > xhi ? x : xhi;
            ylo = y < ylo ? y : ylo;
            yhi = y > yhi ? y : yhi;
            points++;
        }
    if (!points)
        return -1;
    axis ax, ay;
    axis_fit(&ax, xlo, xhi, p->logx);
    axis_fit(&ay, ylo, yhi, p->logy);
    FILE *f = fopen(path, "w");
    if (!f)
        return -1;
    const double pw = W - ML - MR, ph = H - MT - MB;
    fprintf(f, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
               "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" "
               "viewBox=\"0 0 %.0f %.0f\" font-family=\"sans-serif\">\n"
               "<rect width=\"100%%\" height=\"100%%\" fill=\"white\"/>\n", W, H, W, H);
    fprintf(f, "<text x=\"%.1f\" y=\"24\" font-size=\"16\" text-anchor=\"middle\">", ML + pw / 2);
    xml_text(f, p->title);
    fprintf(f, "</text>\n");
    if (p->note) {
        fprintf(f, "<text x=\"%.1f\" y=\"42\" font-size=\"11\" fill=\"#555\" "
                   "text-anchor=\"middle\">", ML + pw / 2);
        xml_text(f, p->note);
        fprintf(f, "</text>\n");
    }
    /* Grid, ticks and tick labels. */
    char buf[64];
    for (int pass = 0; pass < 2; pass++) {
        const axis *a = pass ? &ay : &ax;
        for (double t = a->lo; t <= a->hi + a->step * 1e-6; t += a->step) {
            double u = (t - a->lo) / (a->hi - a->lo);
            tick_label(buf, sizeof buf, a, t);
            if (!pass) {
                double x = ML + u * pw;
                fprintf(f, "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#ddd\"/>\n"
                           "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"black\"/>\n"
                           "<text x=\"%.1f\" y=\"%.1f\" font-size=\"11\" text-anchor=\"middle\">%s</text>\n",
                        x, MT, x, MT + ph, x, MT + ph, x, MT + ph + 5, x, MT + ph + 18, buf);
            } else {
                double y = MT + ph - u * ph;
                fprintf(f, "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#ddd\"/>\n"
                           "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"black\"/>\n"
                           "<text x=\"%.1f\" y=\"%.1f\" font-size=\"11\" text-anchor=\"end\">%s</text>\n",
                        ML, y, ML + pw, y, ML - 5, y, ML, y, ML - 8, y + 4, buf);
            }
        }
    }
    fprintf(f, "<rect x=\"%.1f\" y=\"%.1f\" width=\"%.1f\" height=\"%.1f\" fill=\"none\" "
               "stroke=\"black\"/>\n", ML, MT, pw, ph);
    fprintf(f, "<text x=\"%.1f\" y=\"%.1f\" font-size=\"13\" text-anchor=\"middle\">", ML + pw / 2,
            H - 16);
    xml_text(f, p->xlabel);
    fprintf(f, "%s</text>\n", p->logx ? " (log scale)" : "");
    fprintf(f, "<text x=\"18\" y=\"%.1f\" font-size=\"13\" text-anchor=\"middle\" "
               "transform=\"rotate(-90 18 %.1f)\">", MT + ph / 2, MT + ph / 2);
    xml_text(f, p->ylabel);
    fprintf(f, "%s</text>\n", p->logy ? " (log scale)" : "");
    /* Series and legend. */
    for (size_t k = 0; k < ns; k++) {
        const char *col = colors[k % (sizeof colors / sizeof *colors)];
        size_t drawn = 0;
        fprintf(f, "<polyline fill=\"none\" stroke=\"%s\" stroke-width=\"1.6\" points=\"", col);
        for (size_t i = 0; i < s[k].n; i++) {
            double x = s[k].x[i], y = s[k].y[i];
            if (!usable(x, p->logx) || !usable(y, p->logy))
                continue;
            fprintf(f, "%s%.2f,%.2f", drawn ? " " : "", ML + axis_pos(&ax, x) * pw,
                    MT + ph - axis_pos(&ay, y) * ph);
            drawn++;
        }
        fprintf(f, "\"/>\n");
        if (drawn == 1) { /* a single point: draw a dot so it is visible */
            for (size_t i = 0; i < s[k].n; i++)
                if (usable(s[k].x[i], p->logx) && usable(s[k].y[i], p->logy))
                    fprintf(f, "<circle cx=\"%.2f\" cy=\"%.2f\" r=\"3\" fill=\"%s\"/>\n",
                            ML + axis_pos(&ax, s[k].x[i]) * pw,
                            MT + ph - axis_pos(&ay, s[k].y[i]) * ph, col);
        }
        double ly = MT + 14 + 20.0 * (double)k;
        fprintf(f, "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"%s\" "
                   "stroke-width=\"3\"/>\n<text x=\"%.1f\" y=\"%.1f\" font-size=\"12\">",
                ML + pw + 14, ly, ML + pw + 38, ly, col, ML + pw + 44, ly + 4);
        xml_text(f, s[k].name);
        fprintf(f, "</text>\n");
    }
    fprintf(f, "</svg>\n");
    return fclose(f) == 0 ? 0 : -1;
}
