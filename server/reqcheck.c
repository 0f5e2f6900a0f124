/* reqcheck.c - strict request framing checks (see reqcheck.h). */
#include "reqcheck.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>

static int fail(char *field, size_t flen, const char *f, char *msg, size_t mlen,
                const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 6, 7)))
#endif
    ;

static int fail(char *field, size_t flen, const char *f, char *msg, size_t mlen,
                const char *fmt, ...)
{
    snprintf(field, flen, "%s", f);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, mlen, fmt, ap);
    va_end(ap);
    return -1;
}

static int hexval(char c)
{
    return c >= '0' && c <= '9'   ? c - '0'
           : c >= 'a' && c <= 'f' ? c - 'a' + 10
           : c >= 'A' && c <= 'F' ? c - 'A' + 10
                                  : -1;
}

int reqcheck_target(const char *raw, size_t wire_len, char *field, size_t flen, char *msg,
                    size_t mlen)
{
    size_t n = strlen(raw);
    if (wire_len && n != wire_len)
        return fail(field, flen, "path", msg, mlen,
                    "the request target holds a NUL byte (at byte %zu)", n);
    size_t a = reqcheck_authority(raw);
    if (raw[a] != '/' && !(a && (raw[a] == '?' || raw[a] == 0)))
        return fail(field, flen, "path", msg, mlen,
                    "the request target must be an absolute path starting with '/' "
                    "(or an absolute URI)");
    for (size_t i = 0; i < n; i++) {
        unsigned char b = (unsigned char)raw[i];
        if (b < 0x21 || b > 0x7e)
            return fail(field, flen, "path", msg, mlen,
                        "the request target holds byte 0x%02x at byte %zu (send it %%-escaped)",
                        b, i);
        if (b == '%' && (hexval(raw[i + 1]) < 0 || hexval(raw[i + 2]) < 0))
            return fail(field, flen, "path", msg, mlen,
                        "malformed %%-escape at byte %zu of the request target", i);
    }
    return 0;
}

size_t reqcheck_authority(const char *raw)
{
    size_t n = !strncasecmp(raw, "http://", 7) ? 7 : !strncasecmp(raw, "https://", 8) ? 8 : 0;
    return n ? n + strcspn(raw + n, "/?") : 0;
}

void reqcheck_origin_form(char *raw)
{
    size_t a = reqcheck_authority(raw);
    if (!a)
        return;
    size_t n = strlen(raw + a);
    if (raw[a] == '/') {
        memmove(raw, raw + a, n + 1);
    } else { /* "http://host" or "http://host?q": the path is "/" */
        memmove(raw + 1, raw + a, n + 1);
        raw[0] = '/';
    }
}

int reqcheck_segment(const char *seg, size_t len, char *out, size_t outlen)
{
    size_t w = 0;
    for (size_t i = 0; i < len; i++) {
        char c = seg[i];
        if (c == '%') {
            if (i + 2 >= len)
                return -1;
            int h = hexval(seg[i + 1]), l = hexval(seg[i + 2]);
            if (h < 0 || l < 0)
                return -1;
            c = (char)(h * 16 + l);
            i += 2;
            if (c == 0 || c == '/')
                return -1;
        }
        if (w + 1 >= outlen)
            return -1;
        out[w++] = c;
    }
    out[w] = 0;
    return (int)w;
}

/* RFC 9110 §5.6.2 tchar */
static int is_tchar(unsigned char c)
{
    return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') ||
           (c && strchr("!#$%&'*+-.^_`|~", c));
}

/* host [":" port], host a reg-name (unreserved / pct-encoded / sub-delims),
 * an IPv4 address or an IP literal in brackets; empty is valid (RFC 9112
 * §3.2: a target without authority). */
static int host_valid(const char *v, size_t n)
{
    size_t i = 0;
    if (n && v[0] == '[') {
        while (i < n && v[i] != ']') {
            unsigned char c = (unsigned char)v[i];
            if (i && !(hexval((char)c) >= 0 || c == ':' || c == '.'))
                return 0;
            i++;
        }
        if (i == n)
            return 0;
        i++;
    } else {
        for (; i < n && v[i] != ':'; i++) {
            unsigned char c = (unsigned char)v[i];
            if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') ||
                  strchr("-._~!$&'()*+,;=%", c)))
                return 0;
        }
    }
    if (i < n) {
        if (v[i] != ':')
            return 0;
        for (i++; i < n; i++)
            if (v[i] < '0' || v[i] > '9')
                return 0;
    }
    return 1;
}

typedef struct hscan {
    int http11;
    const char *prev_end;  /* where the previous line's text ended (version, value) */
    const char *prev_name;
    size_t prev_name_len;
    const char *head_end;  /* the end of the header block in libmicrohttpd's buffer */
    int hosts, lengths, encodings;
    const char *te;
    size_t te_len;
    char *field, *msg;
    size_t flen, mlen;
    int bad;
} hscan;

/* libmicrohttpd keeps the request head in one buffer, each line's end (CR
 * LF or LF) and each colon overwritten with NUL bytes, and measures a value
 * with strlen: "X: a<NUL>b" is seen as "a". So between the end of one line's
 * text (the version, a value) and the start of the next field name there
 * may be NUL bytes (and the value's trailing whitespace) only; text there
 * was cut off by a NUL byte in the previous line. A folded value (obs-fold,
 * RFC 9112 §5.2), copied elsewhere by libmicrohttpd, shows up the same way
 * and is refused with it. next: the next name, or the end of the head. */
static int gap_has_text(hscan *h, const char *next)
{
    if (!h->prev_end || next < h->prev_end || !h->head_end || next > h->head_end)
        return 0; /* not in the buffer as described: nothing to say */
    for (const char *p = h->prev_end; p < next; p++)
        if (*p && *p != ' ' && *p != '\t') {
            h->bad = 1;
            if (h->prev_name) {
                char name[64];
                snprintf(name, sizeof name, "%.*s",
                         (int)(h->prev_name_len < 60 ? h->prev_name_len : 60), h->prev_name);
                fail(h->field, h->flen, name, h->msg, h->mlen,
                     "the value of header %s holds a NUL byte (or is folded over lines)", name);
            } else {
                fail(h->field, h->flen, "", h->msg, h->mlen,
                     "the request line holds a NUL byte");
            }
            return 1;
        }
    return 0;
}

static enum MHD_Result scan(void *cls, enum MHD_ValueKind kind, const char *key,
                            size_t key_size, const char *value, size_t value_size)
{
    (void)kind;
    hscan *h = cls;
    if (gap_has_text(h, key))
        return MHD_NO;
    if (h->prev_end) {
        h->prev_end = value + value_size;
        h->prev_name = key;
        h->prev_name_len = key_size;
    }
    char name[64];
    size_t kn = key_size;
    while (kn && (key[kn - 1] == ' ' || key[kn - 1] == '\t'))
        kn--;
    snprintf(name, sizeof name, "%.*s", (int)(kn < 60 ? kn : 60), key);
    for (size_t i = 0; i < sizeof name && name[i]; i++)
        if ((unsigned char)name[i] < 0x20 || (unsigned char)name[i] > 0x7e)
            name[i] = '?';
    if (key_size == 0) {
        h->bad = 1;
        fail(h->field, h->flen, "", h->msg, h->mlen, "a header field without a name");
        return MHD_NO;
    }
    for (size_t i = 0; i < key_size; i++)
        if (!is_tchar((unsigned char)key[i])) {
            h->bad = 1;
            fail(h->field, h->flen, name, h->msg, h->mlen,
                 (key[i] == ' ' || key[i] == '\t')
                     ? "whitespace between the header field name and its colon"
                     : "the header field name holds byte 0x%02x",
                 (unsigned char)key[i]);
            return MHD_NO;
        }
    for (size_t i = 0; i < value_size; i++) {
        unsigned char c = (unsigned char)value[i];
        if ((c < 0x20 && c != '\t') || c == 0x7f) {
            h->bad = 1;
            fail(h->field, h->flen, name, h->msg, h->mlen,
                 "the value of header %s holds byte 0x%02x", name, c);
            return MHD_NO;
        }
    }
    while (value_size && (value[value_size - 1] == ' ' || value[value_size - 1] == '\t'))
        value_size--; /* trailing whitespace is not part of the value (RFC 9110 §5.5) */
    if (key_size == 4 && !strncasecmp(key, "Host", 4)) {
        if (++h->hosts > 1 || !host_valid(value, value_size)) {
            h->bad = 1;
            fail(h->field, h->flen, "Host", h->msg, h->mlen,
                 h->hosts > 1 ? "more than one Host header" : "the Host header is not a valid "
                                                               "host[:port]");
            return MHD_NO;
        }
    } else if (key_size == 14 && !strncasecmp(key, "Content-Length", 14)) {
        int digits = value_size > 0;
        for (size_t i = 0; i < value_size; i++)
            digits &= value[i] >= '0' && value[i] <= '9';
        if (++h->lengths > 1 || !digits) {
            h->bad = 1;
            fail(h->field, h->flen, "Content-Length", h->msg, h->mlen,
                 h->lengths > 1 ? "more than one Content-Length header"
                                : "Content-Length must be a non-negative decimal integer");
            return MHD_NO;
        }
    } else if (key_size == 17 && !strncasecmp(key, "Transfer-Encoding", 17)) {
        h->encodings++;
        h->te = value;
        h->te_len = value_size;
    }
    return MHD_YES;
}

int reqcheck_headers(struct MHD_Connection *c, int http11, const char *head, const char *version,
                     char *field, size_t flen, char *msg, size_t mlen)
{
    hscan h = {http11, NULL, NULL, 0, NULL, 0, 0, 0, NULL, 0, field, msg, flen, mlen, 0};
    const union MHD_ConnectionInfo *hs =
        head ? MHD_get_connection_info(c, MHD_CONNECTION_INFO_REQUEST_HEADER_SIZE) : NULL;
    if (hs && version && version > head && (size_t)(version - head) < hs->header_size) {
        h.prev_end = version + strlen(version);
        h.head_end = head + hs->header_size;
    }
    MHD_get_connection_values_n(c, MHD_HEADER_KIND, scan, &h);
    if (h.bad)
        return -1;
    if (h.prev_end && gap_has_text(&h, h.head_end))
        return -1;
    if (http11 && h.hosts == 0)
        return fail(field, flen, "Host", msg, mlen, "an HTTP/1.1 request needs a Host header");
    if (h.encodings > 1 || (h.encodings && (h.te_len != 7 || strncasecmp(h.te, "chunked", 7))))
        return fail(field, flen, "Transfer-Encoding", msg, mlen,
                    "the only transfer coding accepted is a single \"chunked\"");
    if (h.encodings && h.lengths)
        return fail(field, flen, "Transfer-Encoding", msg, mlen,
                    "a request may not carry both Transfer-Encoding and Content-Length");
    return 0;
}
