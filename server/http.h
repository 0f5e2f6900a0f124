/* http.h - the HTTP layer: the libmicrohttpd daemon, routing, request bodies,
 * JSON responses and errors, the per-request log line and metrics.
 *
 * A handler runs once per request, after the whole body (if any) arrived, on
 * one of libmicrohttpd's pool threads. It must answer by calling exactly one
 * of the http_send* / http_error* functions. Handlers never run optimization
 * work (that is the workers' job, worker.c). */
#ifndef BVHOPTD_HTTP_H
#define BVHOPTD_HTTP_H

#include <cJSON.h>
#include <microhttpd.h>

#include "sink.h"
#include "srv.h"
#include "upload.h"

typedef struct req req_t;

/* What a route reads from the request body. */
enum {
    BODY_NONE = 0,
    BODY_JSON, /* JSON parameters, or multipart with `mesh` and `params` parts */
    BODY_MESH, /* a mesh: raw body, or multipart with a `mesh` part */
    BODY_BATCH /* JSON, or multipart with `mesh` parts (several) and a `batch` part */
};

/* How the body actually arrived. */
enum { IN_NONE = 0, IN_JSON, IN_RAW, IN_MULTIPART };

typedef struct route {
    const char *method;   /* "GET", "POST", "DELETE" */
    const char *pattern;  /* "/v1/jobs/{id}/history"; also the metrics label */
    const char *query;    /* comma-separated query parameters it accepts, or "" */
    int body;             /* BODY_* */
    void (*handler)(req_t *r);
} route_t;

/* The route table (routes.c) and its size. */
extern const route_t srv_routes[];
extern const int srv_nroutes;

struct req {
    srv_t *s;
    struct MHD_Connection *conn;
    const route_t *route;
    int route_index;        /* into srv_routes, -1 if none matched */
    char method[16];
    char path[512];         /* for the log line (truncated) */
    char *raw;              /* the request target as sent (path?query), before decoding */
    const char *raw_at;     /* where libmicrohttpd holds it (to measure its real length) */
    int begun;              /* the access handler has seen this request */
    int close_conn;         /* answer with Connection: close (framing in doubt) */
    char id[64];            /* the {id} segment, NOT validated: use util_id_valid */
    double t0;
    unsigned status;        /* status of the queued response, 0 = none yet */
    int in;                 /* IN_* */
    /* JSON body, or the `params` part of a multipart body (NUL-terminated). */
    membuf json;
    uint64_t json_max;
    int have_params;
    /* Mesh body or the `mesh` part. */
    upload_t up;
    int have_mesh;
    /* BODY_BATCH multipart: the second and later `mesh` parts (the first is up). */
    upload_t *more_ups;
    int nmore, more_cap;
    struct MHD_PostProcessor *pp;
    /* An error found while reading the body, answered at its end. */
    unsigned err_status;
    char err_code[40], err_field[64], err_msg[300];
    char allow[64];         /* for 405 */
    uint64_t discarded;     /* body bytes dropped after an error */
};

/* Starts the daemon on the already listening socket fd. 0 or -1. */
int http_start(srv_t *s, int listen_fd);
/* Stops accepting new connections (open ones are still served). */
void http_quiesce(srv_t *s);
/* Closes every connection and stops the pool threads. */
void http_stop(srv_t *s);

/* Request accessors. */
const char *http_query(req_t *r, const char *key);   /* NULL when absent */
const char *http_header(req_t *r, const char *name); /* NULL when absent */

/* Responses. Each takes ownership of what it is given. */
struct MHD_Response *http_json_response(cJSON *body); /* NULL on out of memory */
void http_send(req_t *r, unsigned status, struct MHD_Response *resp);
void http_send_json(req_t *r, unsigned status, cJSON *body);
/* {"error":{"code","message","field"?}} with the given status. field may be NULL. */
void http_error(req_t *r, unsigned status, const char *code, const char *field, const char *fmt,
                ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;
/* As http_error, with extra members merged into the error object (taken). */
void http_error_extra(req_t *r, unsigned status, const char *code, const char *field,
                      cJSON *extra, const char *msg);
/* 429 / 503 with Retry-After. */
void http_error_retry(req_t *r, unsigned status, const char *code, unsigned retry_after_s,
                      const char *msg);

/* The Content-Security-Policy every answer carries. */
extern const char HTTP_CSP[];

/* Builds the error body; the caller may add members before sending. */
cJSON *http_error_body(const char *code, const char *field, const char *msg);

#endif
