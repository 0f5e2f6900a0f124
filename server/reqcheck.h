/* reqcheck.h - strict checks of a request's framing, made before any route
 * runs: what libmicrohttpd 0.9.75 lets through (it takes the first of two
 * Content-Length or Host fields, ignores Content-Length next to
 * Transfer-Encoding, keeps whitespace before a colon in the field name, cuts
 * the request target at a raw NUL byte, accepts spaces and control bytes in
 * it). Every failure is a 400 whose answer closes the connection: once the
 * framing is in doubt, so is where the next request starts.
 *
 * Both functions fill `field` (the header's name, or "path") and `msg`
 * (one sentence) and return -1 on the first problem, 0 when all is well. */
#ifndef BVHOPTD_REQCHECK_H
#define BVHOPTD_REQCHECK_H

#include <microhttpd.h>
#include <stddef.h>

/* The request target as it was on the wire: raw (up to the first NUL byte;
 * copied by the URI-log callback before libmicrohttpd decodes it) and
 * wire_len, the length it really had (the distance from the target to the
 * HTTP version; 0 when unknown). Refuses a NUL byte (strlen(raw) !=
 * wire_len), bytes below 0x21 or above 0x7e, a malformed %-escape, and a
 * target that is neither an absolute path ("/...") nor an absolute URI
 * ("http://host/..."). */
int reqcheck_target(const char *raw, size_t wire_len, char *field, size_t flen, char *msg,
                    size_t mlen);

/* The header fields: every name a token (RFC 9110 §5.6.2: no whitespace
 * before the colon, no control bytes), every value free of NUL and control
 * bytes except tab (a NUL is found from where the values sit in
 * libmicrohttpd's buffer of the request head, which starts at head - the
 * method the access handler gets - and holds version; NULL: not checked; a
 * folded value is refused the same way); exactly one Host (HTTP/1.1; at most one for HTTP/1.0)
 * whose value is a valid host[:port]; at most one Content-Length, all
 * digits; Transfer-Encoding at most once, only "chunked", never with a
 * Content-Length (RFC 9112 §6.3). http11: the request is HTTP/1.1. */
int reqcheck_headers(struct MHD_Connection *c, int http11, const char *head, const char *version,
                     char *field, size_t flen, char *msg, size_t mlen);

/* RFC 9112 §3.2.2: a server must accept the absolute form of a target
 * ("http://host:8080/v1/jobs?x=1"). reqcheck_authority: the length of its
 * "scheme://authority" part (http or https, any case), 0 for any other
 * target. reqcheck_origin_form: rewrites such a target in place to its path
 * and query ("/v1/jobs?x=1"; "/" when it has no path); other targets stay. */
size_t reqcheck_authority(const char *raw);
void reqcheck_origin_form(char *raw);

/* Percent-decodes one path segment of len bytes into out (outlen > 0, always
 * NUL-terminated). Returns the decoded length, or -1 when the segment holds a
 * malformed escape, decodes to a NUL or '/' byte, or does not fit. */
int reqcheck_segment(const char *seg, size_t len, char *out, size_t outlen);

#endif
