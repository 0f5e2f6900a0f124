/* png_write.h - writes an image_rgb as an 8-bit RGB PNG file. */
#ifndef BVH_PNG_WRITE_H
#define BVH_PNG_WRITE_H

#include <stddef.h>

#include "image.h"

/* Writes img to path (replacing it). Returns 0, or BVH_EINVAL for an empty
 * image / BVH_EIO when the file cannot be written (the partial file is
 * removed), with a message. */
int png_write_rgb(const char *path, const image_rgb *img, char *err, size_t errlen);

#endif
