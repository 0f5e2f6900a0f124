/* png_out.c - PNG encoding through libpng (see png_out.h). */
#include "png_out.h"

#include <png.h>
#include <setjmp.h>
#include <string.h>

typedef struct png_err_ctx {
    char *err;
    size_t errlen;
} png_err_ctx;

static void on_error(png_structp png, png_const_charp msg)
{
    png_err_ctx *e = png_get_error_ptr(png);
    if (e->err && e->errlen)
        snprintf(e->err, e->errlen, "libpng: %s", msg);
    png_longjmp(png, 1);
}

static void on_warning(png_structp png, png_const_charp msg)
{
    (void)png, (void)msg;
}

int png_out_write(FILE *f, const image_rgb *img, char *err, size_t errlen)
{
    if (!img || !img->px || img->width == 0 || img->height == 0) {
        snprintf(err, errlen, "no image to write");
        return -1;
    }
    png_err_ctx ec = {err, errlen};
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &ec, on_error, on_warning);
    if (!png) {
        snprintf(err, errlen, "libpng: out of memory");
        return -1;
    }
    png_infop info = png_create_info_struct(png);
    if (!info) {
        png_destroy_write_struct(&png, NULL);
        snprintf(err, errlen, "libpng: out of memory");
        return -1;
    }
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        return -1;
    }
    png_init_io(png, f);
    png_set_compression_level(png, 3);
    png_set_IHDR(png, info, img->width, img->height, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (uint32_t y = 0; y < img->height; y++)
        png_write_row(png, img->px + (size_t)3 * img->width * y);
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &info);
    if (fflush(f)) {
        snprintf(err, errlen, "write failed");
        return -1;
    }
    return 0;
}
