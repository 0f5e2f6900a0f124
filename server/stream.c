/* stream.c - pull-style streamed responses (see stream.h). */
#include "stream.h"

#include <stdlib.h>
#include <string.h>

int pstream_write(void *ctx, const void *data, size_t len)
{
    pstream *ps = ctx;
    if (ps->n + len > ps->cap) {
        size_t cap = ps->cap ? ps->cap : PSTREAM_CHUNK * 2;
        while (cap < ps->n + len)
            cap *= 2;
        char *b = realloc(ps->buf, cap);
        if (!b)
            return -1;
        ps->buf = b;
        ps->cap = cap;
    }
    memcpy(ps->buf + ps->n, data, len);
    ps->n += len;
    return 0;
}

pstream *pstream_new(pstream_produce fn, void *state, void (*state_free)(void *))
{
    pstream *ps = calloc(1, sizeof *ps);
    if (!ps) {
        if (state_free)
            state_free(state);
        return NULL;
    }
    ps->produce = fn;
    ps->state = state;
    ps->state_free = state_free;
    json_init(&ps->j, pstream_write, ps, 0);
    return ps;
}

static ssize_t reader(void *cls, uint64_t pos, char *out, size_t max)
{
    (void)pos;
    pstream *ps = cls;
    while (ps->off == ps->n) {
        if (ps->done)
            return MHD_CONTENT_READER_END_OF_STREAM;
        ps->off = ps->n = 0;
        int rc = ps->produce(ps);
        if (json_finish(&ps->j)) /* flush: non-pretty, so nothing is added */
            rc = -1;
        if (rc < 0)
            return MHD_CONTENT_READER_END_WITH_ERROR;
        if (rc > 0)
            ps->done = 1;
    }
    size_t n = ps->n - ps->off < max ? ps->n - ps->off : max;
    memcpy(out, ps->buf + ps->off, n);
    ps->off += n;
    return (ssize_t)n;
}

static void release(void *cls)
{
    pstream *ps = cls;
    if (ps->state_free)
        ps->state_free(ps->state);
    free(ps->buf);
    free(ps);
}

struct MHD_Response *pstream_response(pstream *ps, const char *content_type)
{
    if (!ps)
        return NULL;
    struct MHD_Response *r =
        MHD_create_response_from_callback(MHD_SIZE_UNKNOWN, 32 * 1024, reader, ps, release);
    if (!r) {
        release(ps);
        return NULL;
    }
    MHD_add_response_header(r, "Content-Type", content_type);
    return r;
}
