/* png_write.c - PNG output through Debian's libpng (png_write.h).
 *
 * Why libpng rather than zlib plus a hand-written chunk writer: it is the
 * reference PNG implementation, maintained and security-patched by Debian,
 * already a dependency of the build (make deps installs libpng-dev), and it
 * gets the format details (CRCs, filtering, compression) right without code
 * of ours to test. It lives in client/ because core/ is libc-only.
 * libpng reports errors by longjmp; the handler below records the message. */
#include "png_write.h"

#include <errno.h>
#include <png.h>
#include <setjmp.h>
#include <stdio.h>
#include <string.h>

#include "err.h"

typedef struct png_err_ctx {
    char msg[256];
} png_err_ctx;

static void on_error(png_structp png, png_const_charp msg)
{
    png_err_ctx *e = png_get_error_ptr(png);
    if (e)
        snprintf(e->msg, sizeof e->msg, "%s", msg ? msg : "libpng error");
    png_longjmp(png, 1);
}

static void on_warning(png_structp png, png_const_charp msg)
{
    (void)png;
    (void)msg;
}

int png_write_rgb(const char *path, const image_rgb *img, char *err, size_t errlen)
{
    if (!path || !img || !img->px || img->width < 1 || img->height < 1)
        return bvh_seterr(err, errlen, BVH_EINVAL, "png: no image to write");
    FILE *f = fopen(path, "wb");
    if (!f)
        return bvh_seterr(err, errlen, BVH_EIO, "png: cannot open %s: %s", path, strerror(errno));
    png_err_ctx ectx = {""};
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &ectx, on_error, on_warning);
    png_infop info = png ? png_create_info_struct(png) : NULL;
    if (!png || !info) {
        png_destroy_write_struct(&png, &info);
        fclose(f);
        remove(path);
        return bvh_seterr(err, errlen, BVH_ENOMEM, "png: out of memory");
    }
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        fclose(f);
        remove(path);
        return bvh_seterr(err, errlen, BVH_EIO, "png: writing %s: %s", path, ectx.msg);
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, img->width, img->height, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (uint32_t y = 0; y < img->height; y++)
        png_write_row(png, img->px + (size_t)y * img->width * 3);
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &info);
    if (fclose(f) != 0) {
        remove(path);
        return bvh_seterr(err, errlen, BVH_EIO, "png: closing %s: %s", path, strerror(errno));
    }
    return BVH_OK;
}
