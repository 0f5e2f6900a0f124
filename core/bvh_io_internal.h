/* bvh_io_internal.h - the pieces of bvh_read shared by its source files. */
#ifndef BVH_BVH_IO_INTERNAL_H
#define BVH_BVH_IO_INTERNAL_H

#include "bvh.h"
#include "bvh_io.h"

int bvh_io_read_binary(const unsigned char *p, size_t len, bvh_t *out, double offset[3],
                       char *err, size_t errlen);
int bvh_io_read_json(const unsigned char *p, size_t len, bvh_t *out, double offset[3],
                     char *err, size_t errlen);
/* The writers' argument check: a tree with a root and its arrays, a sink and
 * a finite offset (*offset NULL -> zeros). 0, or the error code with err set
 * (the message names the writer, who). */
int bvh_io_check_write(const bvh_t *t, const double **offset, bvh_write_fn fn, const char *who,
                       char *err, size_t errlen);

/* Structural check of a tree just read: ranges, links (parents rebuilt),
 * reachability, tris a permutation, finite boxes containing their children. */
int bvh_io_check(bvh_t *t, char *err, size_t errlen);

#endif
