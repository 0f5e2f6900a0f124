/* mhd_errors.c - JSON in place of libmicrohttpd's own error answers (see
 * mhd_errors.h). */
#include "mhd_errors.h"

#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>

#include "http.h"

typedef struct conn_ent {
    struct MHD_Connection *c;
    int in_handler; /* the access handler has run for the current request */
} conn_ent;

/* This pool thread's connections (each connection lives on one thread). */
static _Thread_local struct {
    conn_ent *v;
    size_t n, cap;
    size_t untracked; /* connections not in v (out of memory): nothing is certain */
} T;

static atomic_ulong n_replaced, n_left;

static conn_ent *find(struct MHD_Connection *c)
{
    for (size_t i = 0; i < T.n; i++)
        if (T.v[i].c == c)
            return &T.v[i];
    return NULL;
}

void mhderr_conn_started(struct MHD_Connection *c)
{
    if (T.n == T.cap) {
        size_t cap = T.cap ? 2 * T.cap : 16;
        conn_ent *v = realloc(T.v, cap * sizeof *v);
        if (!v) {
            T.untracked++;
            return;
        }
        T.v = v, T.cap = cap;
    }
    T.v[T.n++] = (conn_ent){c, 0};
}

void mhderr_conn_closed(struct MHD_Connection *c)
{
    conn_ent *e = find(c);
    if (!e) {
        if (T.untracked)
            T.untracked--;
        return;
    }
    *e = T.v[--T.n];
    if (T.n == 0) { /* nothing left: the thread may end without a leak */
        free(T.v);
        T.v = NULL;
        T.cap = 0;
    }
}

void mhderr_request_begun(struct MHD_Connection *c)
{
    conn_ent *e = find(c);
    if (e)
        e->in_handler = 1;
}

void mhderr_request_ended(struct MHD_Connection *c)
{
    conn_ent *e = find(c);
    if (e)
        e->in_handler = 0;
}

static const char *reason(unsigned st)
{
    switch (st) {
    case 400: return "Bad Request";
    case 413: return "Content Too Large";
    case 414: return "URI Too Long";
    case 431: return "Request Header Fields Too Large";
    case 505: return "HTTP Version Not Supported";
    default: return "Error";
    }
}

/* The project's error for libmicrohttpd's status and HTML text. */
static void describe(unsigned st, const char *html, const char **code, const char **field,
                     const char **msg)
{
    int cl = html && strstr(html, "Content-Length");
    *field = cl ? "Content-Length" : NULL;
    switch (st) {
    case 400:
        *code = "bad_request";
        *msg = cl ? "Content-Length must be a single non-negative decimal integer"
               : html && strstr(html, "chunk")
                   ? "malformed chunked transfer coding"
                   : "malformed HTTP request (request line or header line)";
        break;
    case 413:
        *code = "payload_too_large";
        *msg = "Content-Length is too large";
        break;
    case 414:
        *code = "uri_too_long";
        *msg = "the request target is too long";
        break;
    case 431:
        *code = "headers_too_large";
        *msg = "the request's header fields are too large (128 KiB per connection)";
        break;
    case 505:
        *code = "http_version_not_supported";
        *msg = "only HTTP/1.0 and HTTP/1.1 are served";
        break;
    default:
        *code = "bad_request";
        *msg = "the request was refused by the HTTP layer";
    }
}

/* The connection the log line is about, or NULL when it cannot be told. */
static struct MHD_Connection *which(int after_headers)
{
    if (T.untracked)
        return NULL;
    if (T.n == 1)
        return T.v[0].c;
    if (!after_headers)
        return NULL;
    struct MHD_Connection *hit = NULL;
    for (size_t i = 0; i < T.n; i++) {
        if (T.v[i].in_handler ||
            !MHD_get_connection_info(T.v[i].c, MHD_CONNECTION_INFO_REQUEST_HEADER_SIZE))
            continue;
        if (hit)
            return NULL; /* two candidates */
        hit = T.v[i].c;
    }
    return hit;
}

static const char PREFIX[] = "Error processing request (HTTP response code is %u";

int mhderr_on_log(const char *fmt, va_list ap)
{
    if (!fmt || strncmp(fmt, PREFIX, sizeof PREFIX - 1))
        return 0;
    va_list aq;
    va_copy(aq, ap);
    unsigned st = va_arg(aq, unsigned);
    const char *html = va_arg(aq, const char *);
    va_end(aq);
    const char *code, *field, *msg;
    describe(st, html, &code, &field, &msg);
    struct MHD_Connection *c = which(field != NULL);
    const union MHD_ConnectionInfo *fd =
        c ? MHD_get_connection_info(c, MHD_CONNECTION_INFO_CONNECTION_FD) : NULL;
    /* an answer already queued (too late for an error answer): leave it */
    if (!fd || MHD_get_connection_info(c, MHD_CONNECTION_INFO_HTTP_STATUS)) {
        atomic_fetch_add(&n_left, 1);
        return 0;
    }
    char body[300], out[1024];
    int bn = snprintf(body, sizeof body, "{\"error\":{\"code\":\"%s\",\"message\":\"%s\"%s%s%s}}\n",
                      code, msg, field ? ",\"field\":\"" : "", field ? field : "",
                      field ? "\"" : "");
    int n = snprintf(out, sizeof out,
                     "HTTP/1.1 %u %s\r\nConnection: close\r\nContent-Type: application/json\r\n"
                     "Content-Security-Policy: %s\r\nX-Content-Type-Options: nosniff\r\n"
                     "Referrer-Policy: no-referrer\r\nContent-Length: %d\r\n\r\n%s",
                     st, reason(st), HTTP_CSP, bn, body);
    if (bn <= 0 || n <= 0 || (size_t)n >= sizeof out) {
        atomic_fetch_add(&n_left, 1);
        return 0;
    }
    /* the socket's buffer is empty here (nothing of this request's answer
     * was sent), so the few hundred bytes go at once */
    ssize_t w = send(fd->connect_fd, out, (size_t)n, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (w <= 0) {
        atomic_fetch_add(&n_left, 1);
        return 0;
    }
    shutdown(fd->connect_fd, SHUT_WR); /* libmicrohttpd's own answer fails to send */
    if (w != n) {
        atomic_fetch_add(&n_left, 1);
        return 0;
    }
    atomic_fetch_add(&n_replaced, 1);
    return 1;
}

void mhderr_counts(unsigned long *replaced, unsigned long *left)
{
    *replaced = atomic_load(&n_replaced);
    *left = atomic_load(&n_left);
}
