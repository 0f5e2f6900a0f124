/* json_out.h - a small streaming JSON writer.
 *
 * Written by hand because core/ depends on libc only and because results such
 * as a serialized BVH must be streamed, not built as an in-memory tree (which
 * is what cJSON does). The writer tracks nesting and commas; strings are
 * escaped; non-finite numbers are written as null. */
#ifndef BVH_JSON_OUT_H
#define BVH_JSON_OUT_H

#include <stddef.h>
#include <stdint.h>

#include "sink.h"

#define JSON_MAX_DEPTH 32

typedef struct json_out {
    bvh_write_fn fn;
    void *ctx;
    int error;                       /* sticky: set when fn failed */
    int depth;
    unsigned char first[JSON_MAX_DEPTH]; /* no element written yet at this level */
    int after_key;
    int pretty;
    char buf[4096];
    size_t used;
} json_out;

void json_init(json_out *j, bvh_write_fn fn, void *ctx, int pretty);
void json_obj_begin(json_out *j);
void json_obj_end(json_out *j);
void json_arr_begin(json_out *j);
void json_arr_end(json_out *j);
void json_key(json_out *j, const char *key);
void json_str(json_out *j, const char *s);
void json_num(json_out *j, double v);   /* shortest form that reads back exactly */
void json_float(json_out *j, float v);  /* shortest form that reads back as the same float */
void json_int(json_out *j, int64_t v);
void json_uint(json_out *j, uint64_t v);
void json_bool(json_out *j, int v);
void json_null(json_out *j);
/* Flushes buffered output; returns 0 or non-zero if any write failed. */
int json_finish(json_out *j);

#endif
