/* meshstore.h - mesh uploads before they are stored: the format is worked
 * out and the mesh parsed (under the triangle cap) from a memory map of the
 * temp file the body streamed to (upload.h); and the API's mesh object.
 * Storing is the back end's (store.h: mesh_put, job_submit). */
#ifndef BVHOPTD_MESHSTORE_H
#define BVHOPTD_MESHSTORE_H

#include <cJSON.h>

#include "srv.h"
#include "store.h"
#include "upload.h"

/* Finishes the upload (hash), works out the format (format_q from
 * `?format=` wins, then the Content-Type, then the file name, then the
 * content) and parses the mesh under the triangle cap. Fills mi (no id yet).
 * 0, or -1 with e: 415 unknown format, 413 too many triangles, 422 invalid
 * mesh (the loader's message), 500 storage. */
int meshstore_stage(srv_t *s, upload_t *u, const char *format_q, mesh_info *mi, store_err *e);

cJSON *meshstore_json(const mesh_info *mi);

/* Fills e (a 500 "storage" with errno ENOSPC / EDQUOT becomes 507
 * insufficient_storage); returns -1. */
int store_seterr(store_err *e, unsigned status, const char *code, const char *field,
                 const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;

#endif
