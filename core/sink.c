/* sink.c - the growable memory buffer of sink.h. */
#include "sink.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

int membuf_append(membuf *b, const void *data, size_t len)
{
    if (b->failed)
        return -1;
    if (len > SIZE_MAX / 2 - b->len - 1 || (b->limit && b->len + len > b->limit)) {
        b->failed = 1;
        return -1;
    }
    size_t need = b->len + len + 1;
    if (need > b->cap) {
        size_t cap = b->cap ? b->cap : 1024;
        while (cap < need)
            cap *= 2;
        char *p = realloc(b->data, cap);
        if (!p) {
            b->failed = 1;
            return -1;
        }
        b->data = p;
        b->cap = cap;
    }
    if (len)
        memcpy(b->data + b->len, data, len);
    b->len += len;
    b->data[b->len] = 0;
    return 0;
}

int membuf_write_fn(void *ctx, const void *data, size_t len)
{
    return membuf_append(ctx, data, len);
}

const char *membuf_text(const membuf *b)
{
    return b->data ? b->data : "";
}

void membuf_free(membuf *b)
{
    free(b->data);
    b->data = NULL;
    b->len = b->cap = 0;
    b->failed = 0;
}
