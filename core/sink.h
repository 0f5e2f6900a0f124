/* sink.h - where streamed output goes: the write callback every writer in
 * core takes (JSON, binary BVH), and a growable memory buffer that is one.
 * The buffer always holds a terminating NUL after its `len` bytes, so its
 * text can be handed to a parser as a C string. */
#ifndef BVH_SINK_H
#define BVH_SINK_H

#include <stddef.h>

/* Writes len bytes; returns 0, or non-zero to stop the writer. */
typedef int (*bvh_write_fn)(void *ctx, const void *data, size_t len);

typedef struct membuf {
    char *data;   /* NULL until the first append; NUL-terminated after it */
    size_t len;   /* bytes held, not counting the NUL */
    size_t cap;   /* bytes allocated */
    size_t limit; /* 0 = none; an append that would pass it fails */
    int failed;   /* sticky: an append ran out of memory or past limit */
} membuf;

/* Appends len bytes (growing by doubling); 0, or -1 (failed set, contents kept). */
int membuf_append(membuf *b, const void *data, size_t len);

/* A bvh_write_fn appending to the membuf ctx. */
int membuf_write_fn(void *ctx, const void *data, size_t len);

/* The text held ("" when empty; never NULL). */
const char *membuf_text(const membuf *b);

/* Frees the memory and empties b (limit kept). */
void membuf_free(membuf *b);

#endif
