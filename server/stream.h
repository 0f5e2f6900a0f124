/* stream.h - pull-style streamed responses (chunked, no Content-Length).
 *
 * libmicrohttpd asks for the next bytes of a callback response; a producer
 * function generates the next piece of the document (a page of history rows,
 * a few hundred BVH nodes) into a staging buffer, through a json_out writer
 * kept across calls (so JSON is written incrementally, never built as a tree
 * in memory), and the reader hands it out. */
#ifndef BVHOPTD_STREAM_H
#define BVHOPTD_STREAM_H

#include <microhttpd.h>
#include <stddef.h>

#include "json_out.h"

typedef struct pstream pstream;

/* Appends the next piece; returns 0 (more to come), 1 (that was the last
 * piece) or -1 (error: the response is cut off). */
typedef int (*pstream_produce)(pstream *ps);

struct pstream {
    char *buf;
    size_t n, off, cap;
    json_out j;          /* writes into buf */
    pstream_produce produce;
    void *state;
    void (*state_free)(void *state);
    int done;
};

/* The staging size a producer should stop at (it may overshoot a little). */
#define PSTREAM_CHUNK 65536

/* Takes ownership of state (freed with state_free when the response ends). */
pstream *pstream_new(pstream_produce fn, void *state, void (*state_free)(void *));

/* bvh_write_fn appending to the staging buffer (ctx is the pstream). */
int pstream_write(void *ctx, const void *data, size_t len);

/* The MHD response reading from ps (which it then owns). NULL on failure
 * (ps is freed). */
struct MHD_Response *pstream_response(pstream *ps, const char *content_type);

#endif
