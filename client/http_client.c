/* http_client.c - the libcurl wrapper of the remote commands (see http_client.h). */
#include "http_client.h"

#include <curl/curl.h>
#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>
#include <unistd.h>

typedef struct sink {
    hc_resp *r;
    size_t cap;
    CURL *curl;
    FILE *out;      /* hc_download: 2xx bodies go here */
    int to_file;    /* -1 undecided, 0 memory, 1 file */
    int write_failed;
    int has_retry_after; /* the answer carried a Retry-After header */
} sink;

static int grow(sink *s, size_t add)
{
    hc_resp *r = s->r;
    if (r->len + add + 1 <= s->cap)
        return 0;
    size_t cap = s->cap ? s->cap : 4096;
    while (cap < r->len + add + 1) {
        if (cap > ((size_t)-1) / 2)
            return -1;
        cap *= 2;
    }
    char *b = realloc(r->body, cap);
    if (!b)
        return -1;
    r->body = b;
    s->cap = cap;
    return 0;
}

static size_t on_data(char *data, size_t size, size_t nmemb, void *ctx)
{
    sink *s = ctx;
    size_t n = size * nmemb;
    if (s->to_file < 0) {
        long code = 0;
        curl_easy_getinfo(s->curl, CURLINFO_RESPONSE_CODE, &code);
        s->to_file = s->out && code >= 200 && code < 300;
    }
    if (s->to_file) {
        if (fwrite(data, 1, n, s->out) != n) {
            s->write_failed = errno ? errno : EIO;
            return 0;
        }
        return n;
    }
    if (grow(s, n))
        return 0;
    memcpy(s->r->body + s->r->len, data, n);
    s->r->len += n;
    s->r->body[s->r->len] = 0;
    return n;
}

int hc_init(hc_conn *c, const char *base, const char *token, char *err, size_t errlen)
{
    memset(c, 0, sizeof *c);
    c->connect_timeout_s = 10;
    c->stall_timeout_s = 60;
    c->retries = HC_RETRIES_DEFAULT;
    c->rng = (unsigned)time(NULL) ^ ((unsigned)getpid() << 16);
    size_t n = strlen(base);
    while (n > 0 && base[n - 1] == '/')
        n--;
    if (n == 0 || n >= sizeof c->base) {
        snprintf(err, errlen, "server URL '%.200s' is empty or too long", base);
        return -1;
    }
    if (strncmp(base, "http://", 7) && strncmp(base, "https://", 8)) {
        snprintf(err, errlen, "server URL '%.200s' must start with http:// or https://", base);
        return -1;
    }
    memcpy(c->base, base, n);
    c->base[n] = 0;
    if (curl_global_init(CURL_GLOBAL_DEFAULT) != CURLE_OK) {
        snprintf(err, errlen, "libcurl initialisation failed");
        return -1;
    }
    c->curl = curl_easy_init();
    if (!c->curl) {
        snprintf(err, errlen, "libcurl initialisation failed");
        curl_global_cleanup();
        return -1;
    }
    if (token && token[0]) {
        if (strpbrk(token, "\r\n")) {
            snprintf(err, errlen, "the token must not contain line breaks");
            hc_close(c);
            return -1;
        }
        size_t hl = strlen(token) + 32;
        char *h = malloc(hl);
        if (!h) {
            snprintf(err, errlen, "out of memory");
            hc_close(c);
            return -1;
        }
        snprintf(h, hl, "Authorization: Bearer %s", token);
        c->headers = curl_slist_append(NULL, h);
        free(h);
        if (!c->headers) {
            snprintf(err, errlen, "out of memory");
            hc_close(c);
            return -1;
        }
    }
    return 0;
}

void hc_close(hc_conn *c)
{
    if (c->headers)
        curl_slist_free_all(c->headers);
    if (c->curl) {
        curl_easy_cleanup(c->curl);
        curl_global_cleanup();
    }
    c->curl = c->headers = NULL;
}

void hc_resp_free(hc_resp *r)
{
    free(r->body);
    r->body = NULL;
    r->len = 0;
}

/* Notes a Retry-After header (libcurl reports 0 both for "0" and none). */
static size_t on_header(char *data, size_t size, size_t nmemb, void *ctx)
{
    sink *s = ctx;
    size_t n = size * nmemb;
    if (n >= 12 && !strncasecmp(data, "Retry-After:", 12))
        s->has_retry_after = 1;
    return n;
}

/* Stops a transfer once the abort flag is up. */
static int on_progress(void *ctx, curl_off_t dlt, curl_off_t dln, curl_off_t ult, curl_off_t uln)
{
    (void)dlt, (void)dln, (void)ult, (void)uln;
    const hc_conn *c = ctx;
    return c->abort_flag && *c->abort_flag;
}

/* Resets the handle and sets the options every request shares. */
static void setup(hc_conn *c, const char *path, sink *s, char *errbuf)
{
    CURL *h = c->curl;
    curl_easy_reset(h);
    size_t ul = strlen(c->base) + strlen(path) + 1;
    char *url = malloc(ul);
    if (url) {
        snprintf(url, ul, "%s%s", c->base, path);
        curl_easy_setopt(h, CURLOPT_URL, url);
        free(url); /* libcurl copies option strings */
    }
    curl_easy_setopt(h, CURLOPT_NOSIGNAL, 1L);
    curl_easy_setopt(h, CURLOPT_CONNECTTIMEOUT, c->connect_timeout_s);
    curl_easy_setopt(h, CURLOPT_LOW_SPEED_LIMIT, 1L);
    curl_easy_setopt(h, CURLOPT_LOW_SPEED_TIME, c->stall_timeout_s);
    curl_easy_setopt(h, CURLOPT_USERAGENT, "bvhopt/0.1");
    curl_easy_setopt(h, CURLOPT_WRITEFUNCTION, on_data);
    curl_easy_setopt(h, CURLOPT_WRITEDATA, s);
    curl_easy_setopt(h, CURLOPT_HEADERFUNCTION, on_header);
    curl_easy_setopt(h, CURLOPT_HEADERDATA, s);
    curl_easy_setopt(h, CURLOPT_ERRORBUFFER, errbuf);
    if (c->abort_flag) {
        curl_easy_setopt(h, CURLOPT_XFERINFOFUNCTION, on_progress);
        curl_easy_setopt(h, CURLOPT_XFERINFODATA, c);
        curl_easy_setopt(h, CURLOPT_NOPROGRESS, 0L);
    }
#if LIBCURL_VERSION_NUM >= 0x075500
    curl_easy_setopt(h, CURLOPT_PROTOCOLS_STR, "http,https");
#else
    curl_easy_setopt(h, CURLOPT_PROTOCOLS, (long)(CURLPROTO_HTTP | CURLPROTO_HTTPS));
#endif
    errbuf[0] = 0;
}

static int finish(hc_conn *c, CURLcode rc, sink *s, const char *errbuf)
{
    hc_resp *r = s->r;
    r->retry_after = -1;
    if (!r->body && grow(s, 0) == 0)
        r->body[0] = 0;
    if (!r->body) {
        snprintf(r->err, sizeof r->err, "out of memory");
        return -1;
    }
    if (rc != CURLE_OK) {
        r->status = 0;
        r->aborted = rc == CURLE_ABORTED_BY_CALLBACK;
        if (r->aborted)
            snprintf(r->err, sizeof r->err, "aborted");
        else if (s->write_failed)
            snprintf(r->err, sizeof r->err, "writing the download: %s", strerror(s->write_failed));
        else
            snprintf(r->err, sizeof r->err, "%s", errbuf[0] ? errbuf : curl_easy_strerror(rc));
        size_t n = strlen(r->err);
        while (n > 0 && (r->err[n - 1] == '\n' || r->err[n - 1] == ' '))
            r->err[--n] = 0;
        return -1;
    }
    curl_easy_getinfo(c->curl, CURLINFO_RESPONSE_CODE, &r->status);
    char *ct = NULL;
    if (curl_easy_getinfo(c->curl, CURLINFO_CONTENT_TYPE, &ct) == CURLE_OK && ct)
        snprintf(r->ctype, sizeof r->ctype, "%s", ct);
    curl_off_t ra = -1;
    if (curl_easy_getinfo(c->curl, CURLINFO_RETRY_AFTER, &ra) == CURLE_OK && ra >= 0 &&
        (r->status == 429 || r->status == 503)) /* 0 when absent; a header says 0 too */
        r->retry_after = s->has_retry_after ? (long)ra : -1;
    return 0;
}

/* A uniform number in [0, 1) from the connection's jitter state. */
static double jitter(hc_conn *c)
{
    c->rng = c->rng * 1103515245u + 12345u;
    return (double)((c->rng >> 8) & 0xffffff) / 16777216.0;
}

/* Sleeps s seconds in slices, stopping early when the abort flag goes up.
 * 0, or -1 when aborted. */
static int nap(const hc_conn *c, double s)
{
    while (s > 0) {
        if (c->abort_flag && *c->abort_flag)
            return -1;
        double d = s < 0.1 ? s : 0.1;
        struct timespec ts = {0, (long)(d * 1e9)};
        nanosleep(&ts, NULL);
        s -= d;
    }
    return c->abort_flag && *c->abort_flag ? -1 : 0;
}

/* After attempt k (0-based) answered r: 1 when it is to be retried (the
 * wait is over and r freed), 0 when r stands. */
static int retry(hc_conn *c, hc_resp *r, int k)
{
    if ((r->status != 429 && r->status != 503) || k >= c->retries)
        return 0;
    double wait;
    if (r->retry_after > HC_RETRY_AFTER_MAX)
        return 0;
    if (r->retry_after >= 0) {
        wait = (double)r->retry_after + 0.5 * jitter(c);
    } else {
        double base = 0.5 * (double)(1u << (k < 4 ? k : 4));
        wait = base * (0.5 + jitter(c));
    }
    fprintf(stderr, "bvhopt: HTTP %ld from the server; retry %d of %d in %.1f s%s\n", r->status,
            k + 1, c->retries, wait, r->retry_after >= 0 ? " (Retry-After)" : "");
    if (nap(c, wait))
        return 0; /* aborted: the last answer stands, the caller sees the flag */
    hc_resp_free(r);
    return 1;
}

static int request_once(hc_conn *c, const char *method, const char *path, const char *ctype,
                        const char *body, size_t len, hc_resp *r)
{
    memset(r, 0, sizeof *r);
    sink s = {r, 0, c->curl, NULL, 0, 0, 0};
    char errbuf[CURL_ERROR_SIZE];
    setup(c, path, &s, errbuf);
    CURL *h = c->curl;
    struct curl_slist *hdrs = NULL, *own = NULL;
    for (struct curl_slist *it = c->headers; it; it = it->next)
        if (!(own = curl_slist_append(own, it->data)))
            break;
    if (ctype) {
        char line[200];
        snprintf(line, sizeof line, "Content-Type: %s", ctype);
        own = curl_slist_append(own, line);
    }
    if (c->extra_header)
        own = curl_slist_append(own, c->extra_header);
    /* no "Expect: 100-continue" round trip for small bodies */
    own = curl_slist_append(own, "Expect:");
    hdrs = own;
    curl_easy_setopt(h, CURLOPT_HTTPHEADER, hdrs);
    if (!strcmp(method, "GET")) {
        curl_easy_setopt(h, CURLOPT_HTTPGET, 1L);
    } else if (!strcmp(method, "POST")) {
        curl_easy_setopt(h, CURLOPT_POST, 1L);
        curl_easy_setopt(h, CURLOPT_POSTFIELDS, body ? body : "");
        curl_easy_setopt(h, CURLOPT_POSTFIELDSIZE_LARGE, (curl_off_t)(body ? len : 0));
    } else {
        curl_easy_setopt(h, CURLOPT_CUSTOMREQUEST, method);
        if (body) {
            curl_easy_setopt(h, CURLOPT_POSTFIELDS, body);
            curl_easy_setopt(h, CURLOPT_POSTFIELDSIZE_LARGE, (curl_off_t)len);
        }
    }
    CURLcode rc = curl_easy_perform(h);
    int ret = finish(c, rc, &s, errbuf);
    curl_easy_setopt(h, CURLOPT_HTTPHEADER, NULL);
    curl_slist_free_all(hdrs);
    return ret;
}

static int post_file_once(hc_conn *c, const char *path, const char *part, const char *file,
                          hc_resp *r)
{
    memset(r, 0, sizeof *r);
    FILE *probe = fopen(file, "rb");
    if (!probe) {
        snprintf(r->err, sizeof r->err, "cannot read %.300s: %s", file, strerror(errno));
        r->body = calloc(1, 1);
        return -1;
    }
    fclose(probe);
    sink s = {r, 0, c->curl, NULL, 0, 0, 0};
    char errbuf[CURL_ERROR_SIZE];
    setup(c, path, &s, errbuf);
    CURL *h = c->curl;
    curl_mime *mime = curl_mime_init(h);
    curl_mimepart *mp = mime ? curl_mime_addpart(mime) : NULL;
    CURLcode rc = CURLE_OUT_OF_MEMORY;
    struct curl_slist *hdrs = NULL;
    for (struct curl_slist *it = c->headers; it; it = it->next)
        hdrs = curl_slist_append(hdrs, it->data);
    /* libcurl's "Expect: 100-continue" stays for uploads: a daemon refusing
     * the body (size cap, bad token) answers before it is sent */
    if (mp && curl_mime_name(mp, part) == CURLE_OK && curl_mime_filedata(mp, file) == CURLE_OK &&
        curl_mime_type(mp, "application/octet-stream") == CURLE_OK) {
        curl_easy_setopt(h, CURLOPT_HTTPHEADER, hdrs);
        curl_easy_setopt(h, CURLOPT_MIMEPOST, mime);
        rc = curl_easy_perform(h);
    }
    int ret = finish(c, rc, &s, errbuf);
    curl_easy_setopt(h, CURLOPT_HTTPHEADER, NULL);
    curl_easy_setopt(h, CURLOPT_MIMEPOST, NULL);
    curl_slist_free_all(hdrs);
    curl_mime_free(mime);
    return ret;
}

static int download_once(hc_conn *c, const char *path, FILE *out, hc_resp *r)
{
    memset(r, 0, sizeof *r);
    sink s = {r, 0, c->curl, out, -1, 0, 0};
    char errbuf[CURL_ERROR_SIZE];
    setup(c, path, &s, errbuf);
    CURL *h = c->curl;
    curl_easy_setopt(h, CURLOPT_HTTPHEADER, (struct curl_slist *)c->headers);
    curl_easy_setopt(h, CURLOPT_HTTPGET, 1L);
    CURLcode rc = curl_easy_perform(h);
    int ret = finish(c, rc, &s, errbuf);
    curl_easy_setopt(h, CURLOPT_HTTPHEADER, NULL);
    return ret;
}

int hc_request(hc_conn *c, const char *method, const char *path, const char *ctype,
               const char *body, size_t len, hc_resp *r)
{
    for (int k = 0;; k++) {
        int rc = request_once(c, method, path, ctype, body, len, r);
        if (rc || !retry(c, r, k))
            return rc;
    }
}

int hc_post_file(hc_conn *c, const char *path, const char *part, const char *file, hc_resp *r)
{
    for (int k = 0;; k++) {
        int rc = post_file_once(c, path, part, file, r);
        if (rc || !retry(c, r, k))
            return rc;
    }
}

int hc_download(hc_conn *c, const char *path, FILE *out, hc_resp *r)
{
    for (int k = 0;; k++) {
        int rc = download_once(c, path, out, r);
        if (rc || !retry(c, r, k))
            return rc;
    }
}

int hc_escape(const char *s, char *out, size_t len)
{
    static const char HEX[] = "0123456789ABCDEF";
    size_t o = 0;
    for (; *s; s++) {
        unsigned char ch = (unsigned char)*s;
        int plain = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') ||
                    (ch >= '0' && ch <= '9') || ch == '-' || ch == '_' || ch == '.' || ch == '~';
        if (o + (plain ? 1 : 3) + 1 > len)
            return -1;
        if (plain) {
            out[o++] = (char)ch;
        } else {
            out[o++] = '%';
            out[o++] = HEX[ch >> 4];
            out[o++] = HEX[ch & 15];
        }
    }
    if (o >= len)
        return -1;
    out[o] = 0;
    return 0;
}
