/* sha256.h - SHA-256 (FIPS 180-4), incremental, for content-addressed mesh
 * deduplication: a thin wrapper over nettle (<nettle/sha2.h>, Debian
 * nettle-dev; libnettle is already loaded by libmicrohttpd's gnutls), so the
 * digest comes from a well-kept crypto library and the callers see hex. */
#ifndef BVHOPTD_SHA256_H
#define BVHOPTD_SHA256_H

#include <nettle/sha2.h>
#include <stddef.h>

typedef struct srv_sha256 {
    struct sha256_ctx ctx; /* nettle's state; a plain struct, so it may be copied */
} srv_sha256;

void srv_sha256_init(srv_sha256 *c);
void srv_sha256_update(srv_sha256 *c, const void *data, size_t len);
/* Writes the digest as 64 lowercase hex characters and a NUL. The context is
 * consumed (nettle resets it); copy it first to keep hashing. */
void srv_sha256_final_hex(srv_sha256 *c, char out[65]);

#endif
