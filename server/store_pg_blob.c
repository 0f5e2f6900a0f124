/* store_pg_blob.c - blobs as rows of PG_CHUNK bytes (bytea, sent and read
 * in binary): written and read one chunk at a time, so a 70 MB BVH or a
 * 250 MB mesh never sits whole in memory (see store_pg.h). */
#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "store_pg.h"
#include "util.h"

static const char SQL_NEW[] = "INSERT INTO blobs (bytes) VALUES (0) RETURNING id";
static const char SQL_CHUNK[] = "INSERT INTO blob_chunks (blob_id, n, data) VALUES ($1, $2, $3)";
static const char SQL_SIZE[] = "UPDATE blobs SET bytes = $2 WHERE id = $1";
static const char SQL_READ[] = "SELECT data FROM blob_chunks WHERE blob_id = $1 AND n = $2";

int pg_blob_begin(pg_blob_writer *w, pg_conn *c)
{
    memset(w, 0, sizeof *w);
    w->c = c;
    w->buf = malloc(PG_CHUNK);
    if (!w->buf) {
        pg_fail(SF_OTHER, "out of memory");
        return -1;
    }
    PGresult *r = pg_exec(c, SQL_NEW, 0, NULL, NULL, NULL, 0);
    if (!r) {
        pg_blob_abort(w);
        return -1;
    }
    w->id = strtoll(PQgetvalue(r, 0, 0), NULL, 10);
    PQclear(r);
    return 0;
}

static int flush_chunk(pg_blob_writer *w)
{
    if (!w->used)
        return 0;
    char a[24], b[24];
    const char *vals[3] = {pg_i64(a, w->id), pg_i64(b, w->n), (const char *)w->buf};
    int lens[3] = {0, 0, (int)w->used}, fmts[3] = {0, 0, 1};
    PGresult *r = pg_exec(w->c, SQL_CHUNK, 3, vals, lens, fmts, 0);
    if (!r)
        return -1;
    PQclear(r);
    w->n++;
    w->used = 0;
    return 0;
}

int pg_blob_write(void *ctx, const void *data, size_t len)
{
    pg_blob_writer *w = ctx;
    const unsigned char *p = data;
    if (w->failed)
        return -1;
    while (len) {
        size_t k = PG_CHUNK - w->used < len ? PG_CHUNK - w->used : len;
        memcpy(w->buf + w->used, p, k);
        w->used += k;
        w->bytes += k;
        p += k;
        len -= k;
        if (w->used == PG_CHUNK && flush_chunk(w)) {
            w->failed = 1;
            return -1;
        }
    }
    return 0;
}

int pg_blob_end(pg_blob_writer *w)
{
    int rc = w->failed || flush_chunk(w) ? -1 : 0;
    if (!rc) {
        char a[24], b[24];
        const char *vals[2] = {pg_i64(a, w->id), pg_i64(b, (long long)w->bytes)};
        rc = pg_cmd(w->c, SQL_SIZE, 2, vals) == 1 ? 0 : -1;
    }
    free(w->buf);
    w->buf = NULL;
    return rc;
}

void pg_blob_abort(pg_blob_writer *w)
{
    free(w->buf);
    w->buf = NULL;
    w->failed = 1;
}

static ssize_t cookie_write(void *cookie, const char *data, size_t len)
{
    return pg_blob_write(cookie, data, len) ? -1 : (ssize_t)len;
}

FILE *pg_blob_file(pg_blob_writer *w)
{
    cookie_io_functions_t io = {NULL, cookie_write, NULL, NULL};
    return fopencookie(w, "w", io);
}

long long pg_blob_from_fd(pg_conn *c, int fd)
{
    pg_blob_writer w;
    if (pg_blob_begin(&w, c))
        return -1;
    off_t off = 0;
    for (;;) {
        ssize_t n = pread(fd, w.buf + w.used, PG_CHUNK - w.used, off);
        if (n < 0 && errno == EINTR)
            continue;
        if (n < 0) {
            pg_fail(SF_IO, "reading the upload failed");
            pg_blob_abort(&w);
            return -1;
        }
        if (n == 0)
            break;
        off += n;
        w.used += (size_t)n;
        w.bytes += (uint64_t)n;
        if (w.used == PG_CHUNK && flush_chunk(&w)) {
            pg_blob_abort(&w);
            return -1;
        }
    }
    long long id = w.id;
    return pg_blob_end(&w) ? -1 : id;
}

/* Chunk n of blob id into a result (binary); NULL at the end or on error
 * (*end tells which). */
static PGresult *read_chunk(pg_conn *c, long long id, int n, int *end)
{
    char a[24], b[24];
    const char *vals[2] = {pg_i64(a, id), pg_i64(b, n)};
    PGresult *r = pg_exec(c, SQL_READ, 2, vals, NULL, NULL, 1);
    *end = 0;
    if (r && PQntuples(r) == 0) {
        PQclear(r);
        *end = 1;
        return NULL;
    }
    return r;
}

int pg_blob_to_file(srv_t *s, long long id, FILE *f, char *err, size_t errlen)
{
    pg_conn *c = pg_get(s);
    if (!c) {
        snprintf(err, errlen, "the database cannot be reached");
        return -1;
    }
    for (int n = 0;; n++) {
        int end;
        PGresult *r = read_chunk(c, id, n, &end);
        if (end)
            return 0;
        if (!r) {
            snprintf(err, errlen, "reading stored bytes failed");
            return -1;
        }
        size_t len = (size_t)PQgetlength(r, 0, 0);
        int bad = fwrite(PQgetvalue(r, 0, 0), 1, len, f) != len;
        PQclear(r);
        if (bad) {
            snprintf(err, errlen, "writing a temp file: %s", strerror(errno));
            return -1;
        }
    }
}

/* Streaming reader: one chunk held at a time. */
typedef struct pg_blob_rd {
    store_blob b;
    srv_t *s;
    long long id;
    int n;          /* next chunk to fetch */
    PGresult *cur;  /* the chunk being handed out */
    size_t off, len;
    int end;
} pg_blob_rd;

static ssize_t rd_read(store_blob *b, void *buf, size_t len)
{
    pg_blob_rd *r = (pg_blob_rd *)b;
    while (r->off == r->len) {
        PQclear(r->cur);
        r->cur = NULL;
        r->off = r->len = 0;
        if (r->end)
            return 0;
        pg_conn *c = pg_get(r->s); /* this thread's: HTTP threads read in turns */
        if (!c)
            return -1;
        int end;
        r->cur = read_chunk(c, r->id, r->n, &end);
        if (end) {
            r->end = 1;
            return 0;
        }
        if (!r->cur)
            return -1;
        r->n++;
        r->len = (size_t)PQgetlength(r->cur, 0, 0);
    }
    size_t k = r->len - r->off < len ? r->len - r->off : len;
    memcpy(buf, PQgetvalue(r->cur, 0, 0) + r->off, k);
    r->off += k;
    return (ssize_t)k;
}

static void rd_close(store_blob *b)
{
    pg_blob_rd *r = (pg_blob_rd *)b;
    PQclear(r->cur);
    free(r);
}

store_blob *pg_blob_reader(srv_t *s, long long id, uint64_t size)
{
    pg_blob_rd *r = calloc(1, sizeof *r);
    if (!r)
        return NULL;
    r->b.size = size;
    r->b.read = rd_read;
    r->b.close = rd_close;
    r->s = s;
    r->id = id;
    return &r->b;
}
