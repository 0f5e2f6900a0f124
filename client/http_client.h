/* http_client.h - a small blocking HTTP/1.1 client over libcurl, as the remote
 * commands need it: JSON requests, multipart file uploads streamed from disk,
 * and downloads streamed to a FILE. One hc_conn keeps its connection alive
 * between requests. Not thread-safe (one hc_conn per thread). */
#ifndef BVHOPT_HTTP_CLIENT_H
#define BVHOPT_HTTP_CLIENT_H

#include <signal.h>
#include <stddef.h>
#include <stdio.h>

#define HC_RETRIES_DEFAULT 3
#define HC_RETRY_AFTER_MAX 60 /* a longer Retry-After is not waited for: the answer stands */

typedef struct hc_conn {
    void *curl;              /* CURL * */
    void *headers;           /* struct curl_slist *: Authorization (or NULL) */
    const char *extra_header; /* one more header line for hc_request ("Name: value"), or NULL */
    char base[1024];         /* "http://host:port", no trailing '/' */
    long connect_timeout_s;  /* default 10 */
    long stall_timeout_s;    /* abort when no byte moved for this long; default 60 */
    int retries;             /* a 429 or 503 answer is retried up to this often; default 3 */
    /* When set and non-zero, a transfer in progress and a wait between
     * retries stop (status 0, err "aborted"); a signal handler sets it. */
    volatile sig_atomic_t *abort_flag;
    unsigned rng;            /* jitter state */
} hc_conn;

typedef struct hc_resp {
    long status;             /* HTTP status; 0 when no answer arrived (see err) */
    char *body;              /* answer body, NUL-terminated (never NULL after a request);
                                empty when the body was streamed to a file */
    size_t len;
    char ctype[128];         /* Content-Type ("" when none) */
    char err[512];           /* transport failure message when status == 0 */
    long retry_after;        /* Retry-After in seconds, -1 when absent */
    int aborted;             /* stopped through abort_flag */
} hc_resp;

/* Prepares a connection to base ("http://host:port[/prefix]"); token may be
 * NULL or "" (no Authorization header). 0, or -1 with a message. */
int hc_init(hc_conn *c, const char *base, const char *token, char *err, size_t errlen);
void hc_close(hc_conn *c);

/* Every request below: an answer 429 or 503 is retried up to c->retries
 * times, after Retry-After seconds (plus up to 0.5 s of jitter) when the
 * server sent it (at most HC_RETRY_AFTER_MAX), else after an exponential
 * backoff with jitter (0.5 s, 1 s, 2 s, ... up to 8 s, each times a random
 * factor in [0.5, 1.5)); each retry is noted on stderr. The last answer is
 * the one returned.
 *
 * METHOD base+path with an optional body (ctype NULL = no Content-Type).
 * Returns 0 when an HTTP answer arrived (any status, in r), -1 on a
 * transport failure (r->status 0, r->err). Free r with hc_resp_free. */
int hc_request(hc_conn *c, const char *method, const char *path, const char *ctype,
               const char *body, size_t len, hc_resp *r);

/* POST base+path as multipart/form-data with one file part `part` streamed
 * from file (file name = its basename, type application/octet-stream).
 * Returns as hc_request; -1 also when the file cannot be read. */
int hc_post_file(hc_conn *c, const char *path, const char *part, const char *file,
                 hc_resp *r);

/* GET base+path; a 2xx body is written to out (r->body stays empty), any
 * other body is kept in r->body. Returns as hc_request; -1 also when writing
 * to out fails (r->err says so). */
int hc_download(hc_conn *c, const char *path, FILE *out, hc_resp *r);

void hc_resp_free(hc_resp *r);

/* Percent-encodes s for a query value into out. 0, or -1 if it does not fit. */
int hc_escape(const char *s, char *out, size_t len);

#endif
