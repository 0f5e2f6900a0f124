/* meshstore.h - stored meshes: validation of an upload, content-addressed
 * deduplication, files and rows.
 *
 * Storage choice: files, not BLOBs. A mesh upload streams to tmp/ (upload.h),
 * is parsed from a memory map of that file, fsynced, and renamed to
 * meshes/<id>.<format> (then the directory is fsynced) before its row is
 * committed. Files because uploads can be hundreds of MB: streaming into a
 * BLOB would hold the write lock for the whole upload (or need the
 * incremental BLOB API with a pre-sized row), the database and its WAL would
 * grow by the mesh size twice, and workers can memory-map a file. A row
 * therefore never points at a missing file; a file without a row (a crash
 * between rename and commit) is removed at start (meshstore_gc). */
#ifndef BVHOPTD_MESHSTORE_H
#define BVHOPTD_MESHSTORE_H

#include <cJSON.h>
#include <stdint.h>

#include "db.h"
#include "srv.h"
#include "upload.h"
#include "util.h"

typedef struct mesh_info {
    char id[ID_BUF];
    char sha256[65];
    char format[8];   /* "obj", "ply", "stl", "off" */
    char name[256];   /* multipart file name or "" */
    uint64_t bytes;
    uint32_t triangles, vertices, degenerate;
    double lo[3], hi[3];
    int64_t created;
} mesh_info;

typedef struct store_err {
    unsigned status;
    char code[40];
    char field[40];
    char msg[400];
} store_err;

/* Finishes the upload (fsync, hash), works out the format (format_q from
 * `?format=` wins, then the Content-Type, then the file name, then the
 * content) and parses the mesh under the triangle cap. Fills mi (no id yet).
 * 0, or -1 with e: 415 unknown format, 413 too many triangles, 422 invalid
 * mesh (the loader's message), 500 storage. */
int meshstore_stage(srv_t *s, upload_t *u, const char *format_q, mesh_info *mi, store_err *e);

/* Inside the caller's transaction: if a mesh with the same content exists,
 * fills mi from it and sets *existed (the upload is discarded); otherwise
 * gives mi a new id, renames the upload into place and inserts the row
 * (*existed = 0; the caller unlinks the file with meshstore_unlink if it
 * then rolls back). 0 or -1 with e. */
int meshstore_commit(srv_t *s, db_conn *c, upload_t *u, mesh_info *mi, int *existed,
                     store_err *e);

/* Row lookup by (validated) id: 1 found, 0 not found, -1 error. */
int meshstore_get(db_conn *c, const char *id, mesh_info *mi);

/* The row's seq (insertion order) for a pagination cursor: >0, 0 unknown, -1 error. */
int64_t meshstore_seq(db_conn *c, const char *id);

/* Appends up to limit meshes with seq > after_seq to arr (oldest first);
 * *more = 1 when more follow.
 * 0 or -1. */
int meshstore_list(db_conn *c, int64_t after_seq, int limit, cJSON *arr, int *more);

/* Deletes the row (inside the caller's transaction). 0 or -1. */
int meshstore_delete_row(db_conn *c, const char *id);

/* The file of a stored mesh. 0 or -1 (too long). */
int meshstore_path(const srv_t *s, const char *id, const char *format, char *buf, size_t len);
void meshstore_unlink(const srv_t *s, const mesh_info *mi);

cJSON *meshstore_json(const mesh_info *mi);

/* Removes tmp/ leftovers and mesh files that have no row. */
void meshstore_gc(srv_t *s, db_conn *c);

#endif
