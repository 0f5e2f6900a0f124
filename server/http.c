/* http.c - the libmicrohttpd daemon: routing, auth, request bodies (JSON,
 * raw mesh, multipart via MHD's post processor), responses, log and metrics.
 *
 * Threading model: MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_EPOLL with a
 * pool of --http-threads threads (MHD_OPTION_THREAD_POOL_SIZE), each running
 * its own epoll loop over its share of the connections. Chosen over
 * thread-per-connection because status pollers keep many idle keep-alive
 * connections open (epoll costs nothing per idle connection, a thread costs a
 * stack each), and over a single polling thread because some requests take
 * milliseconds of CPU (parsing an uploaded mesh, streaming a large BVH) and
 * must not delay the status queries on other connections: with a pool they
 * run on another thread. Optimization never runs here: handlers only touch
 * the database and files; workers (worker.c) do the jobs. */
#include "http.h"

#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

#include "connguard.h"
#include "events.h"
#include "meshfmt.h"
#include "mhd_errors.h"
#include "metrics.h"
#include "reqcheck.h"
#include "ui_assets.h"
#include "util.h"

#define PP_BUFFER 65536
#define DISCARD_MAX (16u << 20)

/* ---------- responses ---------- */

struct MHD_Response *http_json_response(cJSON *body)
{
    char *txt = body ? cJSON_PrintUnformatted(body) : NULL;
    cJSON_Delete(body);
    if (!txt)
        return NULL;
    size_t n = strlen(txt);
    char *t2 = realloc(txt, n + 2);
    if (!t2) {
        free(txt);
        return NULL;
    }
    t2[n] = '\n';
    t2[n + 1] = 0;
    struct MHD_Response *resp =
        MHD_create_response_from_buffer(n + 1, t2, MHD_RESPMEM_MUST_FREE);
    if (!resp) {
        free(t2);
        return NULL;
    }
    MHD_add_response_header(resp, "Content-Type", "application/json");
    return resp;
}

static const char OOM_BODY[] =
    "{\"error\":{\"code\":\"internal\",\"message\":\"out of memory\"}}\n";

/* Every answer: the page may only load its own files (no inline script, no
 * eval, no other host), is never framed, and no type is sniffed. */
const char HTTP_CSP[] = "default-src 'none'; script-src 'self'; style-src 'self'; "
                          "img-src 'self' blob:; connect-src 'self'; base-uri 'none'; "
                          "form-action 'none'; frame-ancestors 'none'";

void http_send(req_t *r, unsigned status, struct MHD_Response *resp)
{
    if (!resp) {
        status = 500;
        resp = MHD_create_response_from_buffer(sizeof OOM_BODY - 1, (void *)OOM_BODY,
                                               MHD_RESPMEM_PERSISTENT);
        if (!resp)
            return;
        MHD_add_response_header(resp, "Content-Type", "application/json");
    }
    MHD_add_response_header(resp, "Content-Security-Policy", HTTP_CSP);
    MHD_add_response_header(resp, "X-Content-Type-Options", "nosniff");
    MHD_add_response_header(resp, "Referrer-Policy", "no-referrer");
    if (MHD_queue_response(r->conn, status, resp) == MHD_YES) {
        r->status = status;
        connguard_answered(r->s->guard, r->conn);
    }
    MHD_destroy_response(resp);
}

void http_send_json(req_t *r, unsigned status, cJSON *body)
{
    http_send(r, status, http_json_response(body));
}

cJSON *http_error_body(const char *code, const char *field, const char *msg)
{
    cJSON *root = cJSON_CreateObject(), *e = cJSON_CreateObject();
    if (!root || !e) {
        cJSON_Delete(root);
        cJSON_Delete(e);
        return NULL;
    }
    cJSON_AddItemToObject(root, "error", e);
    cJSON_AddStringToObject(e, "code", code);
    /* messages and fields may echo request bytes (an unknown key, a path):
     * the answer must stay valid UTF-8 */
    cJSON *m = cJSON_AddStringToObject(e, "message", msg);
    if (m && m->valuestring)
        util_utf8_clean(m->valuestring);
    if (field) {
        cJSON *f = cJSON_AddStringToObject(e, "field", field);
        if (f && f->valuestring)
            util_utf8_clean(f->valuestring);
    }
    return root;
}

void http_error_extra(req_t *r, unsigned status, const char *code, const char *field,
                      cJSON *extra, const char *msg)
{
    cJSON *b = http_error_body(code, field, msg);
    if (b && extra) {
        cJSON *e = cJSON_GetObjectItemCaseSensitive(b, "error");
        cJSON *it = extra->child;
        while (it) {
            cJSON *next = it->next;
            cJSON_DetachItemViaPointer(extra, it);
            cJSON_AddItemToObject(e, it->string, it);
            it = next;
        }
    }
    cJSON_Delete(extra);
    http_send_json(r, status, b);
}

void http_error(req_t *r, unsigned status, const char *code, const char *field, const char *fmt,
                ...)
{
    char msg[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    http_error_extra(r, status, code, field, NULL, msg);
}

void http_error_retry(req_t *r, unsigned status, const char *code, unsigned retry_after_s,
                      const char *msg)
{
    struct MHD_Response *resp = http_json_response(http_error_body(code, NULL, msg));
    if (resp) {
        char v[16];
        snprintf(v, sizeof v, "%u", retry_after_s);
        MHD_add_response_header(resp, "Retry-After", v);
    }
    http_send(r, status, resp);
}

/* ---------- request accessors ---------- */

const char *http_query(req_t *r, const char *key)
{
    return MHD_lookup_connection_value(r->conn, MHD_GET_ARGUMENT_KIND, key);
}

const char *http_header(req_t *r, const char *name)
{
    return MHD_lookup_connection_value(r->conn, MHD_HEADER_KIND, name);
}

/* ---------- routing ---------- */

/* 1 if the raw path (%-escaped as sent, without the query) matches pattern.
 * Segments are compared after decoding each one on its own, so an escaped
 * '/' (%2F) never separates segments: inside a literal segment it matches
 * nothing, inside {id} it makes the id invalid (copied as "", which the
 * handler answers 404), as does an id too long for id. */
static int match(const char *pattern, const char *path, char *id, size_t idlen)
{
    const char *p = pattern, *s = path;
    char seg[512];
    while (*p && *s) {
        if (*p != '/' || *s != '/')
            return 0;
        p++, s++;
        size_t pn = strcspn(p, "/"), sn = strcspn(s, "/");
        int n = reqcheck_segment(s, sn, seg, sizeof seg);
        if (pn >= 2 && p[0] == '{' && p[pn - 1] == '}') {
            if (sn == 0)
                return 0;
            if (n >= 0 && (size_t)n < idlen)
                memcpy(id, seg, (size_t)n + 1);
            else
                id[0] = 0; /* not an id: the handler answers 404 */
        } else if (n < 0 || (size_t)n != pn || memcmp(seg, p, pn)) {
            return 0;
        }
        p += pn, s += sn;
    }
    return *p == 0 && *s == 0;
}

static void set_error(req_t *r, unsigned status, const char *code, const char *field,
                      const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;

static void set_error(req_t *r, unsigned status, const char *code, const char *field,
                      const char *fmt, ...)
{
    if (r->err_status)
        return; /* keep the first */
    r->err_status = status;
    snprintf(r->err_code, sizeof r->err_code, "%s", code);
    snprintf(r->err_field, sizeof r->err_field, "%s", field ? field : "");
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(r->err_msg, sizeof r->err_msg, fmt, ap);
    va_end(ap);
}

static void send_set_error(req_t *r)
{
    struct MHD_Response *resp = http_json_response(
        http_error_body(r->err_code, r->err_field[0] ? r->err_field : NULL, r->err_msg));
    if (resp && r->err_status == 405)
        MHD_add_response_header(resp, "Allow", r->allow);
    if (resp && r->err_status == 401)
        MHD_add_response_header(resp, "WWW-Authenticate", "Bearer realm=\"bvhoptd\"");
    if (resp && r->err_status == 503)
        MHD_add_response_header(resp, "Retry-After", "5");
    if (resp && r->close_conn)
        MHD_add_response_header(resp, "Connection", "close");
    http_send(r, r->err_status, resp);
}

typedef struct qcheck {
    const char *allowed;
    const char *bad;
    int dup;       /* bad is a repeated (known) parameter */
    int novalue;   /* bad is a known parameter given without "=value" */
    unsigned seen; /* bit k: the k-th allowed parameter was given */
} qcheck;

/* Every query parameter must be one the route accepts, each at most once
 * (?limit=1&limit=2 is ambiguous: refused rather than guessed). */
static enum MHD_Result query_iter(void *cls, enum MHD_ValueKind kind, const char *key,
                                  const char *value)
{
    (void)kind;
    qcheck *q = cls;
    size_t n = strlen(key);
    unsigned k = 0;
    for (const char *a = q->allowed; *a; k++) {
        size_t m = strcspn(a, ",");
        if (m == n && !strncmp(a, key, n)) {
            if (k < 32 && (q->seen & (1u << k))) {
                q->bad = key;
                q->dup = 1;
                return MHD_NO;
            }
            if (k < 32)
                q->seen |= 1u << k;
            if (!value) { /* "?limit" without "=": not the same as absent */
                q->bad = key;
                q->novalue = 1;
                return MHD_NO;
            }
            return MHD_YES;
        }
        a += m;
        if (*a == ',')
            a++;
    }
    q->bad = key;
    return MHD_NO;
}

static int hexval(char c)
{
    return c >= '0' && c <= '9'   ? c - '0'
           : c >= 'a' && c <= 'f' ? c - 'a' + 10
           : c >= 'A' && c <= 'F' ? c - 'A' + 10
                                  : -1;
}

/* MHD_OPTION_UNESCAPE_CALLBACK for the path and the query: %HH decoding as
 * libmicrohttpd's own, except that %00 stays as the three characters "%00".
 * Decoded, it would cut the C string the handlers see, so
 * /v1/jobs/<id>%00anything would look up <id>; kept, it makes the id invalid. */
static size_t unescape(void *cls, struct MHD_Connection *c, char *s)
{
    (void)cls, (void)c;
    char *w = s;
    for (const char *p = s; *p;) {
        int hi, lo;
        if (p[0] == '%' && (hi = hexval(p[1])) >= 0 && (lo = hexval(p[2])) >= 0 && (hi | lo)) {
            *w++ = (char)(hi * 16 + lo);
            p += 3;
        } else {
            *w++ = *p++;
        }
    }
    *w = 0;
    return (size_t)(w - s);
}

/* ---------- bodies ---------- */

static int json_append(req_t *r, const char *data, size_t len)
{
    if (len > r->json_max - r->json.len)
        return -1;
    return membuf_append(&r->json, data, len) ? -2 : 0;
}

static void upload_state_error(req_t *r, int st, const char *field)
{
    if (st == UP_OVER)
        set_error(r, 413, "payload_too_large", field,
                  "the mesh exceeds the upload cap of %llu bytes (--max-upload-bytes)",
                  (unsigned long long)r->up.cap);
    else if (st == UP_IOERR && (r->up.err == ENOSPC || r->up.err == EDQUOT))
        set_error(r, 507, "insufficient_storage", NULL,
                  "the disk holding the data directory is full (%s): the upload was not stored",
                  strerror(r->up.err));
    else if (st == UP_IOERR)
        set_error(r, 500, "storage", NULL, "cannot write the upload to the data directory: %s",
                  strerror(r->up.err));
}

/* A further `mesh` part of a batch: a new upload (at most --max-batch-jobs in all). */
static enum MHD_Result batch_part(req_t *r, const char *filename, const char *content_type,
                                  const char *data, size_t size)
{
    if ((uint64_t)r->nmore + 1 >= r->s->lim.max_batch_jobs) {
        set_error(r, 422, "too_many_meshes", "mesh",
                  "more than %u mesh parts; a batch holds at most %u (--max-batch-jobs)",
                  r->s->lim.max_batch_jobs, r->s->lim.max_batch_jobs);
        return MHD_NO;
    }
    if (r->nmore == r->more_cap) {
        int cap = r->more_cap ? 2 * r->more_cap : 8;
        upload_t *p = realloc(r->more_ups, (size_t)cap * sizeof *p);
        if (!p) {
            set_error(r, 500, "internal", NULL, "out of memory");
            return MHD_NO;
        }
        r->more_ups = p;
        r->more_cap = cap;
    }
    upload_t *u = &r->more_ups[r->nmore++];
    upload_init(u, r->up.cap);
    u->fd = -1;
    if (filename) {
        snprintf(u->filename, sizeof u->filename, "%s", filename);
        util_utf8_clean(u->filename);
    }
    if (content_type)
        snprintf(u->ctype, sizeof u->ctype, "%s", content_type);
    int st = upload_write(u, r->s->tmp_dir, data, size);
    if (st != UP_OK) {
        upload_state_error(r, st, "mesh");
        return MHD_NO;
    }
    return MHD_YES;
}

static enum MHD_Result post_iter(void *cls, enum MHD_ValueKind kind, const char *key,
                                 const char *filename, const char *content_type,
                                 const char *transfer_encoding, const char *data, uint64_t off,
                                 size_t size)
{
    (void)kind, (void)transfer_encoding;
    req_t *r = cls;
    if (r->err_status)
        return MHD_NO;
    if (!strcmp(key, "mesh") && r->route->body == BODY_BATCH && off == 0 && r->have_mesh)
        return batch_part(r, filename, content_type, data, size);
    if (!strcmp(key, "mesh") && r->route->body == BODY_BATCH && off > 0 && r->nmore) {
        upload_t *u = &r->more_ups[r->nmore - 1];
        int st = upload_write(u, r->s->tmp_dir, data, size);
        if (st != UP_OK) {
            upload_state_error(r, st, "mesh");
            return MHD_NO;
        }
        return MHD_YES;
    }
    if (!strcmp(key, "mesh")) {
        if (off == 0 && r->have_mesh && r->up.bytes > 0) {
            set_error(r, 422, "invalid_multipart", "mesh",
                      "more than one mesh part");
            return MHD_NO;
        }
        if (!r->have_mesh) {
            r->have_mesh = 1;
            if (filename) { /* stored and shown in mesh listings: valid UTF-8 only */
                snprintf(r->up.filename, sizeof r->up.filename, "%s", filename);
                util_utf8_clean(r->up.filename);
            }
            if (content_type)
                snprintf(r->up.ctype, sizeof r->up.ctype, "%s", content_type);
        }
        int st = upload_write(&r->up, r->s->tmp_dir, data, size);
        if (st != UP_OK) {
            upload_state_error(r, st, "mesh");
            return MHD_NO;
        }
        return MHD_YES;
    }
    if ((!strcmp(key, "params") && r->route->body == BODY_JSON) ||
        (!strcmp(key, "batch") && r->route->body == BODY_BATCH)) {
        if (off == 0 && r->have_params && r->json.len > 0) {
            set_error(r, 422, "invalid_multipart", "params",
                      "more than one params part");
            return MHD_NO;
        }
        r->have_params = 1;
        int rc = json_append(r, data, size);
        if (rc == -1)
            set_error(r, 413, "payload_too_large", "params",
                      "the params part exceeds %llu bytes (--max-json-bytes)",
                      (unsigned long long)r->json_max);
        else if (rc)
            set_error(r, 500, "internal", NULL, "out of memory");
        return rc ? MHD_NO : MHD_YES;
    }
    set_error(r, 422, "invalid_multipart", key,
              "unknown multipart part '%.64s' (expected %s)", key,
              r->route->body == BODY_JSON    ? "mesh and params"
              : r->route->body == BODY_BATCH ? "mesh (one or more) and batch"
                                             : "mesh");
    return MHD_NO;
}

/* Content-Length when present and well-formed, else UINT64_MAX. */
static uint64_t content_length(req_t *r)
{
    const char *v = http_header(r, "Content-Length");
    if (!v || !*v)
        return UINT64_MAX;
    char *end;
    unsigned long long n = strtoull(v, &end, 10);
    return *end ? UINT64_MAX : (uint64_t)n;
}

/* The parameters of a JSON Content-Type: none, or charset=utf-8 (JSON is
 * UTF-8, RFC 8259 §8.1), any case, the value optionally quoted. */
static int json_charset_ok(const char *ct)
{
    const char *p = strchr(ct, ';');
    while (p) {
        p++;
        while (*p == ' ' || *p == '\t')
            p++;
        size_t n = strcspn(p, ";");
        char v[40];
        snprintf(v, sizeof v, "%.*s", (int)(n < 39 ? n : 39), p);
        size_t m = strlen(v);
        while (m && (v[m - 1] == ' ' || v[m - 1] == '\t'))
            v[--m] = 0;
        if (m && strcasecmp(v, "charset=utf-8") && strcasecmp(v, "charset=\"utf-8\""))
            return 0;
        p = strchr(p, ';');
    }
    return 1;
}

/* Sets up the body sink of a route with a body; records an error when the
 * request can be refused before its body is read. */
static void body_begin(req_t *r)
{
    const srv_limits *L = &r->s->lim;
    char mt[128];
    meshfmt_media_type(http_header(r, "Content-Type"), mt, sizeof mt);
    uint64_t cl = content_length(r), cap;
    upload_init(&r->up, L->max_upload_bytes);
    r->json_max = L->max_json_bytes;
    if (!strcmp(mt, "multipart/form-data")) {
        r->in = IN_MULTIPART;
        r->pp = MHD_create_post_processor(r->conn, PP_BUFFER, post_iter, r);
        if (!r->pp) {
            set_error(r, 400, "invalid_multipart", NULL,
                      "multipart/form-data without a usable boundary");
            return;
        }
        cap = L->max_upload_bytes; /* the whole body: mesh part, params part, boundaries */
    } else if (r->route->body == BODY_JSON || r->route->body == BODY_BATCH) {
        const char *ct = http_header(r, "Content-Type");
        if (strcmp(mt, "application/json") || !json_charset_ok(ct)) {
            set_error(r, 415, "unsupported_media_type", NULL,
                      "Content-Type %s: send application/json (charset utf-8 if any) or "
                      "multipart/form-data",
                      mt[0] ? ct : "missing");
            return;
        }
        r->in = IN_JSON;
        r->have_params = 1;
        cap = L->max_json_bytes;
    } else {
        mesh_format f;
        if (!meshfmt_from_ctype(mt, &f)) {
            set_error(r, 415, "unsupported_format", NULL,
                      "Content-Type %s is not a mesh format (model/obj, model/stl, "
                      "application/ply, model/off, application/octet-stream)",
                      mt);
            return;
        }
        r->in = IN_RAW;
        r->have_mesh = 1;
        snprintf(r->up.ctype, sizeof r->up.ctype, "%s", mt);
        cap = L->max_upload_bytes;
    }
    if (cl != UINT64_MAX && cl > cap)
        set_error(r, 413, "payload_too_large", NULL,
                  "request body of %llu bytes exceeds the cap of %llu bytes",
                  (unsigned long long)cl, (unsigned long long)cap);
}

static void body_feed(req_t *r, const char *data, size_t len)
{
    if (r->err_status)
        return;
    if (r->in == IN_MULTIPART) {
        if (MHD_post_process(r->pp, data, len) != MHD_YES && !r->err_status)
            set_error(r, 400, "invalid_multipart", NULL,
                      "malformed multipart/form-data body");
    } else if (r->in == IN_JSON) {
        int rc = json_append(r, data, len);
        if (rc == -1)
            set_error(r, 413, "payload_too_large", NULL,
                      "JSON body exceeds %llu bytes (--max-json-bytes)",
                      (unsigned long long)r->json_max);
        else if (rc)
            set_error(r, 500, "internal", NULL, "out of memory");
    } else if (r->in == IN_RAW) {
        int st = upload_write(&r->up, r->s->tmp_dir, data, len);
        if (st != UP_OK)
            upload_state_error(r, st, NULL);
    }
}

static void body_end(req_t *r)
{
    if (r->pp) {
        enum MHD_Result ok = MHD_destroy_post_processor(r->pp);
        r->pp = NULL;
        if (ok != MHD_YES && !r->err_status)
            set_error(r, 400, "invalid_multipart", NULL,
                      "incomplete multipart/form-data body");
    }
}

/* ---------- the access handler ---------- */

/* Authorization: Bearer <token>, the scheme case-insensitive (RFC 7235).
 * The value is taken with its real length (a NUL inside it must not cut it
 * short: "Bearer T\0junk" is not "Bearer T") and compared in constant time
 * (util_ct_equal: the time depends only on the configured token's length). */
static int auth_ok(req_t *r)
{
    const char *tok = r->s->cfg.token;
    if (!tok[0])
        return 1;
    const char *h = NULL;
    size_t n = 0;
    if (MHD_lookup_connection_value_n(r->conn, MHD_HEADER_KIND, "Authorization", 13, &h, &n) !=
            MHD_YES ||
        !h || n < 7 || strncasecmp(h, "Bearer ", 7))
        return 0;
    h += 7, n -= 7;
    while (n && (*h == ' ' || *h == '\t'))
        h++, n--;
    while (n && (h[n - 1] == ' ' || h[n - 1] == '\t')) /* RFC 9110 §5.5: not part of the value */
        n--;
    return util_ct_equal(h, n, tok, strlen(tok));
}

/* An error is known from the headers and a body follows: answer now, before
 * reading it, or read and drop the body and answer at its end? Answering at
 * once means closing the connection with the body still arriving, and a
 * close with unread data makes the kernel send a reset, which can destroy
 * the answer before the client reads it (seen in about 1 of 100 uploads of
 * 250 KB over the cap; behind nginx, which streams the body on, a reset
 * makes it answer 502 and count the daemon as failed - max_fails of them
 * take the daemon out of its pool). So the body is drained when it is small
 * enough (Content-Length up to DISCARD_MAX, with or without the token: a
 * body sent to any route without one is read and dropped the same way; or
 * chunked: dropped up to DISCARD_MAX, then closed), and the answer is
 * immediate only when the client waits for it before sending (Expect:
 * 100-continue, which curl uses for large bodies) or announced a larger
 * body. */
static int refuse_now(req_t *r)
{
    const char *ex = http_header(r, "Expect");
    if (ex && strcasestr(ex, "100-continue"))
        return 1;
    uint64_t cl = content_length(r);
    return cl != UINT64_MAX && cl > DISCARD_MAX;
}

/* 1 if the request announces a body (Content-Length > 0 or chunked). */
static int has_body(req_t *r)
{
    uint64_t cl = content_length(r);
    return (cl != UINT64_MAX && cl > 0) || http_header(r, "Transfer-Encoding") != NULL;
}

/* First call (headers only): route, auth, query check, body set-up. Errors
 * are recorded; when a body follows, ahc answers them at once (the body is
 * never read) or after reading and dropping it (see refuse_now), else after
 * the (empty) request is complete, which keeps the connection alive. */
static void begin(req_t *r, const char *url, const char *method)
{
    snprintf(r->method, sizeof r->method, "%s", method);
    snprintf(r->path, sizeof r->path, "%s", url);
    if (strcmp(url, "/healthz") && !ui_public_path(url) && !auth_ok(r)) {
        set_error(r, 401, "unauthorized", NULL,
                  "missing or wrong bearer token (Authorization: Bearer T)");
        return;
    }
    const char *m = !strcmp(method, "HEAD") ? "GET" : method;
    int path_matched = 0;
    for (int i = 0; i < srv_nroutes; i++) {
        char id[64];
        if (!match(srv_routes[i].pattern, url, id, sizeof id))
            continue;
        path_matched = 1;
        if (!strcmp(srv_routes[i].method, m)) {
            r->route = &srv_routes[i];
            r->route_index = i;
            memcpy(r->id, id, sizeof id);
            break;
        }
        if (!strstr(r->allow, srv_routes[i].method)) {
            size_t n = strlen(r->allow);
            snprintf(r->allow + n, sizeof r->allow - n, "%s%s", n ? ", " : "",
                     srv_routes[i].method);
        }
    }
    if (!r->route) {
        if (path_matched)
            set_error(r, 405, "method_not_allowed", NULL, "%s is not allowed on %.200s (Allow: %s)",
                      method, url, r->allow);
        else
            set_error(r, 404, "not_found", NULL, "no such route: %.200s", url);
        return;
    }
    qcheck q = {r->route->query, NULL, 0, 0, 0};
    MHD_get_connection_values(r->conn, MHD_GET_ARGUMENT_KIND, query_iter, &q);
    if (q.bad && q.dup) {
        set_error(r, 400, "duplicate_parameter", q.bad,
                  "query parameter '%.64s' is given more than once", q.bad);
        return;
    }
    if (q.bad && q.novalue) {
        set_error(r, 400, "invalid_parameter", q.bad,
                  "query parameter '%.64s' needs a value (%.64s=...)", q.bad, q.bad);
        return;
    }
    if (q.bad) {
        set_error(r, 400, "unknown_parameter", q.bad, "unknown query parameter '%.64s'%s%s",
                  q.bad, r->route->query[0] ? "; accepted: " : "", r->route->query);
        return;
    }
    if (r->s->stopping && r->route->body) {
        set_error(r, 503, "shutting_down", NULL, "the daemon is shutting down");
        return;
    }
    if (r->route->body)
        body_begin(r);
}

/* MHD_OPTION_URI_LOG_CALLBACK: runs on the request line, before
 * libmicrohttpd decodes the target; the request's state starts here so the
 * handler can route on the target as it was sent (match). */
static void *uri_log(void *cls, const char *uri, struct MHD_Connection *c)
{
    req_t *r = calloc(1, sizeof *r);
    if (!r)
        return NULL;
    r->s = cls;
    r->conn = c;
    r->route_index = -1;
    r->t0 = util_mono();
    r->up.fd = -1;
    r->raw = strdup(uri ? uri : "");
    r->raw_at = uri;
    return r;
}

/* The request line and header checks of reqcheck.h; 0, or -1 after
 * recording the 400 (answered at once, closing the connection). */
static int framing_ok(req_t *r, const char *method, const char *url, const char *version)
{
    char field[64], msg[200];
    size_t wire = 0;
    if (r->raw_at && url == r->raw_at && version && !strncmp(version, "HTTP/", 5))
        wire = (size_t)(version - 1 - url); /* the target ends where the version begins */
    int http11 = !strncmp(version ? version : "", "HTTP/1.", 7) && strcmp(version, "HTTP/1.0");
    if (reqcheck_target(r->raw, wire, field, sizeof field, msg, sizeof msg) == 0 &&
        reqcheck_headers(r->conn, http11, method, version, field, sizeof field, msg,
                         sizeof msg) == 0) {
        reqcheck_origin_form(r->raw);     /* "http://host/p" is "/p" */
        r->raw[strcspn(r->raw, "?")] = 0; /* routing needs the path only */
        return 0;
    }
    snprintf(r->path, sizeof r->path, "%s", r->raw);
    util_utf8_clean(r->path);
    set_error(r, 400, "bad_request", field[0] ? field : NULL, "%s", msg);
    r->close_conn = 1;
    return -1;
}

static enum MHD_Result ahc(void *cls, struct MHD_Connection *c, const char *url,
                           const char *method, const char *version, const char *upload_data,
                           size_t *upload_data_size, void **req_cls)
{
    req_t *r = *req_cls;
    if (!r) { /* the URI-log callback could not allocate */
        r = uri_log(cls, NULL, c);
        if (!r)
            return MHD_NO;
        *req_cls = r;
    }
    if (!r->begun) {
        r->begun = 1;
        mhderr_request_begun(c);
        connguard_request_begin(r->s->guard, c);
        snprintf(r->method, sizeof r->method, "%s", method);
        if (!r->raw) {
            set_error(r, 500, "internal", NULL, "out of memory");
        } else if (framing_ok(r, method, url, version) == 0) {
            begin(r, r->raw, method);
        }
        if (r->err_status && (r->close_conn || (has_body(r) && refuse_now(r)))) {
            send_set_error(r); /* refused before the body is read */
            if (!r->status)
                return MHD_NO;
        }
        return MHD_YES;
    }
    if (r->status) { /* already answered: drop whatever else arrives */
        *upload_data_size = 0;
        return MHD_YES;
    }
    if (*upload_data_size) {
        connguard_body(r->s->guard, c, *upload_data_size);
        if (r->err_status) {
            /* libmicrohttpd (0.9.x) can queue a response only before the body
             * or after all of it, so after an error found mid-body (a chunked
             * body over the cap, a bad multipart part) the rest is read and
             * dropped, up to DISCARD_MAX bytes; beyond that the connection is
             * closed without an answer. A body whose Content-Length is over
             * the cap is refused before any of it is read (begin). */
            r->discarded += *upload_data_size;
            *upload_data_size = 0;
            return r->discarded > DISCARD_MAX ? MHD_NO : MHD_YES;
        }
        body_feed(r, upload_data, *upload_data_size);
        *upload_data_size = 0;
        return MHD_YES;
    }
    body_end(r);
    if (r->err_status)
        send_set_error(r);
    else
        r->route->handler(r);
    if (!r->status)
        http_error(r, 500, "internal", NULL, "no response produced");
    return MHD_YES;
}

static void completed(void *cls, struct MHD_Connection *c, void **req_cls,
                      enum MHD_RequestTerminationCode toe)
{
    srv_t *s = cls;
    req_t *r = *req_cls;
    if (!r)
        return;
    *req_cls = NULL;
    mhderr_request_ended(c);
    if (r->begun)
        connguard_request_end(s->guard, c);
    double ms = 1e3 * (util_mono() - r->t0);
    if (r->pp)
        MHD_destroy_post_processor(r->pp);
    upload_discard(&r->up);
    for (int k = 0; k < r->nmore; k++)
        upload_discard(&r->more_ups[k]);
    free(r->more_ups);
    metrics_request(r->route_index, r->status, ms * 1e-3);
    if (!r->begun && !s->cfg.quiet) /* libmicrohttpd refused it (its own HTML answer) */
        util_log("- %.200s (refused by libmicrohttpd before the handler) %.1fms",
                 r->raw ? r->raw : "", ms);
    else if (!s->cfg.quiet)
        util_log("%s %s %u %.1fms%s", r->method, r->path, r->status, ms,
                 toe == MHD_REQUEST_TERMINATED_COMPLETED_OK ? "" : " (connection closed early)");
    membuf_free(&r->json);
    free(r->raw);
    free(r);
}

static void mhd_log(void *cls, const char *fmt, va_list ap)
{
    (void)cls;
    if (mhderr_on_log(fmt, ap)) /* answered as JSON; its HTML is not sent */
        util_log("libmicrohttpd: refused a request; answered with the JSON error");
    char msg[512];
    vsnprintf(msg, sizeof msg, fmt, ap);
    size_t n = strlen(msg);
    while (n && (msg[n - 1] == '\n' || msg[n - 1] == '\r'))
        msg[--n] = 0;
    util_log("libmicrohttpd: %s", msg);
}

/* Connection start and end: the guard (connguard.h) and the per-thread
 * connection list of mhd_errors.h. */
static void notify_connection(void *cls, struct MHD_Connection *c, void **socket_context,
                              enum MHD_ConnectionNotificationCode code)
{
    srv_t *s = cls;
    if (code == MHD_CONNECTION_NOTIFY_STARTED)
        mhderr_conn_started(c);
    connguard_notify(s->guard, c, socket_context, code);
    if (code == MHD_CONNECTION_NOTIFY_CLOSED)
        mhderr_conn_closed(c);
}

int http_start(srv_t *s, int listen_fd)
{
    unsigned base = MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_ITC | MHD_USE_ERROR_LOG |
                    MHD_ALLOW_SUSPEND_RESUME; /* parked event streams (events.h) */
    unsigned flavours[2] = {MHD_USE_EPOLL, MHD_USE_POLL};
    s->guard = connguard_start(s->lim.conn_timeout_s, s->lim.max_connections);
    if (!s->guard)
        return -1;
    s->events = events_start(s->cfg.max_event_streams, 0.25);
    if (!s->events) {
        connguard_stop(s->guard);
        s->guard = NULL;
        return -1;
    }
    for (int k = 0; k < 2 && !s->mhd; k++) {
        s->mhd = MHD_start_daemon(
            base | flavours[k], 0, NULL, NULL, ahc, s, MHD_OPTION_EXTERNAL_LOGGER, mhd_log, s,
            MHD_OPTION_LISTEN_SOCKET, listen_fd,
            MHD_OPTION_THREAD_POOL_SIZE, (unsigned)s->cfg.http_threads,
            MHD_OPTION_CONNECTION_LIMIT, (unsigned)s->lim.max_connections,
            MHD_OPTION_CONNECTION_TIMEOUT, (unsigned)s->lim.conn_timeout_s,
            MHD_OPTION_CONNECTION_MEMORY_LIMIT, (size_t)(128 * 1024),
            MHD_OPTION_NOTIFY_COMPLETED, completed, s,
            MHD_OPTION_NOTIFY_CONNECTION, notify_connection, s,
            MHD_OPTION_UNESCAPE_CALLBACK, unescape, NULL,
            MHD_OPTION_URI_LOG_CALLBACK, uri_log, s, MHD_OPTION_END);
    }
    if (!s->mhd) {
        events_stop(s->events);
        events_free(s->events);
        s->events = NULL;
        connguard_stop(s->guard);
        s->guard = NULL;
        return -1;
    }
    return 0;
}

void http_quiesce(srv_t *s)
{
    if (!s->mhd)
        return;
    MHD_socket fd = MHD_quiesce_daemon(s->mhd);
    if (fd != MHD_INVALID_SOCKET)
        close(fd);
}

void http_stop(srv_t *s)
{
    events_stop(s->events); /* no connection may stay suspended past here */
    if (s->mhd)
        MHD_stop_daemon(s->mhd);
    s->mhd = NULL;
    events_free(s->events);
    s->events = NULL;
    connguard_stop(s->guard);
    s->guard = NULL;
}
