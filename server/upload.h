/* upload.h - a request body streamed to a temporary file under the data
 * directory's tmp/, hashed (SHA-256) on the way, with a byte cap. The body is
 * never held in memory: each chunk libmicrohttpd hands over is written and
 * forgotten. The file is unlinked by upload_discard unless it was renamed
 * into place (upload_release). */
#ifndef BVHOPTD_UPLOAD_H
#define BVHOPTD_UPLOAD_H

#include <stddef.h>
#include <stdint.h>

#include "sha256.h"
#include "srv.h"

enum { UP_OK = 0, UP_OVER = 1, UP_IOERR = 2 };

typedef struct upload {
    int fd;                 /* -1 until the first byte */
    char path[SRV_PATH_MAX];
    uint64_t bytes, cap;
    srv_sha256 sha;
    int state;              /* UP_OK, UP_OVER, UP_IOERR (sticky) */
    int err;                /* UP_IOERR: the errno (ENOSPC: disk full) */
    char filename[256];     /* multipart: the part's filename (display only) */
    char ctype[128];        /* raw: Content-Type; multipart: the part's type */
    int started;            /* a body (or part) was seen, possibly empty */
} upload_t;

void upload_init(upload_t *u, uint64_t cap);

/* Appends data; returns the (sticky) state. Creates the temp file first; on
 * failure (over the cap, write error) removes it at once. */
int upload_write(upload_t *u, const char *tmpdir, const void *data, size_t len);

/* Makes sure the file exists (an empty body still gets one) and writes the
 * hex digest; 0 or -1 (errno). (The fsync comes later, only for an upload
 * that is kept: meshstore_commit.) */
int upload_finish(upload_t *u, const char *tmpdir, char hex[65]);

/* Closes and unlinks the temp file if it still exists. */
void upload_discard(upload_t *u);

/* Forgets the file without unlinking it (it was renamed into storage). */
void upload_release(upload_t *u);

#endif
