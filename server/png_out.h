/* png_out.h - RGB8 images to PNG on an open FILE (libpng), for the daemon's
 * result files (written to a temp file, fsynced, renamed by results.c). */
#ifndef BVHOPTD_PNG_OUT_H
#define BVHOPTD_PNG_OUT_H

#include <stddef.h>
#include <stdio.h>

#include "image.h"

/* Writes img as an 8-bit RGB PNG to f. 0, or -1 with a message. */
int png_out_write(FILE *f, const image_rgb *img, char *err, size_t errlen);

#endif
