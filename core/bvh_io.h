/* bvh_io.h - BVH serialization: a streamed JSON form and a compact binary form.
 *
 * JSON (written as a stream, constant extra memory):
 *   {"format":"bvhopt-bvh","version":1,
 *    "offset":[x,y,z],            add to every box coordinate for the input's frame
 *    "triangles":N, "root":R, "node_count":M,
 *    "nodes":[ {"lo":[..],"hi":[..],"children":[a,b]} |
 *              {"lo":[..],"hi":[..],"first":f,"count":c}, ...],
 *    "tris":[t0,t1,...]}          leaf ranges index this; values are mesh triangle ids
 * Floats are printed with enough digits to read back bit-identically.
 * Node i of the tree is entry i of "nodes"; the writer uses no white space
 * and ends with a newline. The reader accepts white space between tokens and
 * keys in any order, and rejects unknown or missing keys.
 *
 * Binary (all integers and floats little-endian):
 *   header 64 bytes: magic "BVHOPTB\0", u32 version (1), u32 endian tag 0x01020304,
 *   u32 node_count, u32 tri_count, u32 root, u32 reserved, f64 offset[3],
 *   8 reserved bytes (bytes 56..63); reserved fields are written as 0 and
 *   must be 0 on reading;
 *   then node_count records of 6 f32 (lo, hi) + u32 a + u32 b + u32 count
 *   (inner: a, b children, count 0; leaf: a = first, b = 0xFFFFFFFF, count),
 *   then tri_count u32 triangle ids; the file ends there (length checked). */
#ifndef BVH_BVH_IO_H
#define BVH_BVH_IO_H

#include <stddef.h>
#include <stdio.h>

#include "bvh.h"
#include "sink.h"

/* A bvh_write_fn over a FILE* (ctx is the FILE*). */
int bvh_write_file_fn(void *ctx, const void *data, size_t len);

/* Writes the JSON form; offset may be NULL (zeros). Both writers return
 * BVH_EINVAL for an empty tree or a non-finite box or offset, and BVH_EIO
 * when the sink fails. */
int bvh_write_json(const bvh_t *t, const double offset[3], bvh_write_fn fn, void *ctx,
                   char *err, size_t errlen);

/* Writes the binary form. */
int bvh_write_binary(const bvh_t *t, const double offset[3], bvh_write_fn fn, void *ctx,
                     char *err, size_t errlen);

/* Reads either form back (detected from the first bytes). The tree is
 * checked structurally (links, ranges, counts; parent links are rebuilt;
 * every node reachable exactly once; tris a permutation; boxes finite and
 * containing their children's); offset may be NULL. On failure the message
 * names the byte offset or node, and *out is left empty (nothing to free). */
int bvh_read(const void *data, size_t len, bvh_t *out, double offset[3], char *err,
             size_t errlen);

#endif
