/* sha256.c - SHA-256 through nettle, digest as hex (see sha256.h). */
#include "sha256.h"

#include <stdint.h>

void srv_sha256_init(srv_sha256 *c) { sha256_init(&c->ctx); }

void srv_sha256_update(srv_sha256 *c, const void *data, size_t len)
{
    /* nettle takes a size_t length; feed in pieces anyway so no length type
     * of any nettle version can overflow */
    const uint8_t *p = data;
    while (len) {
        size_t n = len > ((size_t)1 << 30) ? (size_t)1 << 30 : len;
        sha256_update(&c->ctx, n, p);
        p += n;
        len -= n;
    }
}

void srv_sha256_final_hex(srv_sha256 *c, char out[65])
{
    uint8_t d[SHA256_DIGEST_SIZE];
    sha256_digest(&c->ctx, sizeof d, d);
    static const char hex[] = "0123456789abcdef";
    for (int i = 0; i < SHA256_DIGEST_SIZE; i++) {
        out[2 * i] = hex[d[i] >> 4];
        out[2 * i + 1] = hex[d[i] & 15];
    }
    out[2 * SHA256_DIGEST_SIZE] = 0;
}
