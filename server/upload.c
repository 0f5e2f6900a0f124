/* upload.c - request bodies streamed to a temp file (see upload.h). */
#include "upload.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "util.h"
#include "faultpt.h"

void upload_init(upload_t *u, uint64_t cap)
{
    memset(u, 0, sizeof *u);
    u->fd = -1;
    u->cap = cap;
    srv_sha256_init(&u->sha);
}

static int open_tmp(upload_t *u, const char *tmpdir)
{
    if (snprintf(u->path, sizeof u->path, "%s/up-XXXXXX", tmpdir) >= (int)sizeof u->path)
        return -1;
    u->fd = mkostemp(u->path, O_CLOEXEC);
    if (u->fd < 0) {
        u->path[0] = 0;
        return -1;
    }
    return 0;
}

int upload_write(upload_t *u, const char *tmpdir, const void *data, size_t len)
{
    u->started = 1;
    if (u->state != UP_OK)
        return u->state;
    /* On failure the temp file goes at once, not when the request ends: the
     * rest of the body may still be read and dropped for a while, and a
     * disk that just filled up should get its space back now. */
    if (len > u->cap - u->bytes) {
        u->state = UP_OVER;
        upload_discard(u);
        return u->state;
    }
    if (u->fd < 0 && open_tmp(u, tmpdir)) {
        u->err = errno;
        u->state = UP_IOERR;
        return u->state;
    }
    if (util_write_all(u->fd, data, len)) {
        u->err = errno;
        u->state = UP_IOERR;
        upload_discard(u);
        return u->state;
    }
    srv_sha256_update(&u->sha, data, len);
    u->bytes += len;
    faultpt("upload_chunk");
    return UP_OK;
}

int upload_finish(upload_t *u, const char *tmpdir, char hex[65])
{
    if (u->state != UP_OK) {
        errno = u->err ? u->err : EIO;
        return -1;
    }
    if (u->fd < 0 && open_tmp(u, tmpdir)) {
        u->err = errno;
        return -1;
    }
    srv_sha256 c = u->sha;
    srv_sha256_final_hex(&c, hex);
    return 0;
}

void upload_discard(upload_t *u)
{
    if (u->fd >= 0)
        close(u->fd);
    u->fd = -1;
    if (u->path[0])
        unlink(u->path);
    u->path[0] = 0;
}

void upload_release(upload_t *u)
{
    if (u->fd >= 0)
        close(u->fd);
    u->fd = -1;
    u->path[0] = 0;
}
