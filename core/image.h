/* image.h - an RGB8 image buffer, the renderer's shading and its heat-map
 * colour ramp. No file formats here (core/ is libc-only): the CLI writes PNG
 * through client/png_write.h. */
#ifndef BVH_IMAGE_H
#define BVH_IMAGE_H

#include <stddef.h>
#include <stdint.h>

typedef struct image_rgb {
    uint32_t width, height;
    uint8_t *px; /* 3 * width * height bytes, rows top to bottom, R G B */
} image_rgb;

/* Allocates a black image (w, h >= 1). Returns 0 or BVH_E* with *img zeroed. */
int image_init(image_rgb *img, uint32_t w, uint32_t h, char *err, size_t errlen);

/* Frees the pixels; safe on a zeroed image. */
void image_free(image_rgb *img);

static inline void image_put(image_rgb *img, uint32_t x, uint32_t y, const uint8_t rgb[3])
{
    uint8_t *p = img->px + 3 * ((size_t)y * img->width + x);
    p[0] = rgb[0];
    p[1] = rgb[1];
    p[2] = rgb[2];
}

/* Background colour of pixels whose primary ray missed. */
void image_background(uint8_t rgb[3]);

/* Diffuse shading: a light grey material lit by ambient light plus a point
 * light with cosine `lambert` (clamped to [0, 1]) when `lit` (not in shadow). */
void image_shade(double lambert, int lit, uint8_t rgb[3]);

/* Heat-map ramp for v in [0, 1] (clamped): dark blue, cyan, green, yellow,
 * red, white. */
void image_heat_color(double v, uint8_t rgb[3]);

/* Fills img (allocated here, w x h) from per-pixel counts, scaled so that
 * `top` maps to the top of the ramp (larger counts clamp there); top 0 means
 * the largest count. */
int image_heatmap(image_rgb *img, const uint32_t *counts, uint32_t w, uint32_t h, uint32_t top,
                  char *err, size_t errlen);

#endif
