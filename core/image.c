/* image.c - RGB8 image buffer, diffuse shading and the heat-map ramp (image.h). */
#include "image.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "err.h"

int image_init(image_rgb *img, uint32_t w, uint32_t h, char *err, size_t errlen)
{
    memset(img, 0, sizeof *img);
    if (w < 1 || h < 1)
        return bvh_seterr(err, errlen, BVH_EINVAL, "image size %ux%u is empty", w, h);
    img->px = calloc((size_t)w * h, 3);
    if (!img->px)
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for a %ux%u image", w, h);
    img->width = w;
    img->height = h;
    return BVH_OK;
}

void image_free(image_rgb *img)
{
    free(img->px);
    memset(img, 0, sizeof *img);
}

static uint8_t to8(double c)
{
    c = c < 0 ? 0 : c > 1 ? 1 : c;
    return (uint8_t)(sqrt(c) * 255.0 + 0.5); /* roughly gamma 2 */
}

void image_background(uint8_t rgb[3])
{
    rgb[0] = 28;
    rgb[1] = 32;
    rgb[2] = 40;
}

void image_shade(double lambert, int lit, uint8_t rgb[3])
{
    static const double base[3] = {0.86, 0.82, 0.74};
    double l = lambert < 0 ? 0 : lambert > 1 ? 1 : lambert;
    double k = 0.12 + 0.88 * (lit ? l : 0.0);
    for (int i = 0; i < 3; i++)
        rgb[i] = to8(base[i] * k);
}

void image_heat_color(double v, uint8_t rgb[3])
{
    static const double stops[6][3] = {{0.02, 0.02, 0.25}, {0.0, 0.75, 0.85}, {0.1, 0.8, 0.2},
                                       {0.95, 0.9, 0.1},   {0.9, 0.1, 0.05}, {1.0, 1.0, 1.0}};
    if (!(v > 0))
        v = 0;
    if (v > 1)
        v = 1;
    double x = v * 5.0;
    int i = (int)x;
    if (i > 4)
        i = 4;
    double f = x - i;
    for (int c = 0; c < 3; c++) {
        double a = stops[i][c] + (stops[i + 1][c] - stops[i][c]) * f;
        rgb[c] = (uint8_t)(a * 255.0 + 0.5);
    }
}

int image_heatmap(image_rgb *img, const uint32_t *counts, uint32_t w, uint32_t h, uint32_t top,
                  char *err, size_t errlen)
{
    int rc = image_init(img, w, h, err, errlen);
    if (rc)
        return rc;
    uint32_t mx = 0;
    size_t n = (size_t)w * h;
    for (size_t i = 0; i < n; i++)
        mx = counts[i] > mx ? counts[i] : mx;
    if (top)
        mx = top;
    for (size_t i = 0; i < n; i++) {
        uint8_t c[3];
        image_heat_color(mx ? (double)counts[i] / mx : 0.0, c);
        memcpy(img->px + 3 * i, c, 3);
    }
    return BVH_OK;
}
