/* routes_events.c - GET /v1/jobs/{id}/events: a job's progress and cost
 * history as Server-Sent Events (text/event-stream), read from the store.
 *
 * Events, in this order for a job followed from its start:
 *   event: progress   data: {"status", "progress": {iteration, cost, seconds} | null}
 *                     whenever the stored status or progress changes;
 *   event: history    id: <last iteration in it>
 *                     data: {"rows": [{iteration, cost, seconds, moved}, ...]}
 *                     the new history rows as the worker writes them (up to
 *                     EV_PAGE rows per event);
 *   event: done       data: the job object of GET /v1/jobs/{id} (final state,
 *                     result summary); then the stream ends.
 *   event: timeout    data: {"idle_timeout_s"}: nothing happened for
 *                     --events-idle-timeout seconds; the stream ends (a client
 *                     reconnects with Last-Event-ID).
 * Iteration 0 (the built tree) is stored with the final state, so it comes
 * last, just before `done`, with the id of the previous history event.
 * Comment lines (": keep-alive") are sent when nothing else was for a while.
 * A reconnecting client sends Last-Event-ID: N and gets the rows after
 * iteration N (then the current progress); a malformed value is 400.
 *
 * Everything comes from the store (the jobs and history tables, flushed by the
 * worker every 0.25 s), never from this daemon's memory, so any daemon that
 * shares the store can serve the stream of a job another one runs. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "events.h"
#include "jobstore.h"
#include "routes.h"
#include "store.h"
#include "util.h"

#define EV_PAGE 256

typedef struct sse {
    srv_t *s;
    ev_stream *ev;
    char id[ID_BUF];
    uint64_t next;   /* history rows with iteration >= next come next */
    char status[16]; /* last status sent ("" = none yet) */
    int64_t prog_it; /* iteration of the last progress sent, -1 = none */
    int done;        /* the last event is written: end once it is sent */
    int sent_zero;   /* iteration 0 was in a history event */
    double last_event, last_write, idle_s, beat_s;
    char *buf;
    size_t n, off, cap;
} sse;

static int put(sse *e, const char *p, size_t len)
{
    if (e->n + len + 1 > e->cap) {
        size_t cap = e->cap ? e->cap : 4096;
        while (cap < e->n + len + 1)
            cap *= 2;
        char *b = realloc(e->buf, cap);
        if (!b)
            return -1;
        e->buf = b;
        e->cap = cap;
    }
    memcpy(e->buf + e->n, p, len);
    e->n += len;
    e->buf[e->n] = 0;
    return 0;
}

static int putf(sse *e, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static int putf(sse *e, const char *fmt, ...)
{
    char tmp[256];
    va_list ap;
    va_start(ap, fmt);
    int k = vsnprintf(tmp, sizeof tmp, fmt, ap);
    va_end(ap);
    return k < 0 || (size_t)k >= sizeof tmp ? -1 : put(e, tmp, (size_t)k);
}

/* One event; data is one line of JSON (compact JSON has no raw newline). */
static int event(sse *e, const char *name, uint64_t id, int has_id, const char *data)
{
    e->last_event = e->last_write = util_mono();
    if (putf(e, "event: %s\n", name) || (has_id && putf(e, "id: %llu\n", (unsigned long long)id)) ||
        put(e, "data: ", 6) || put(e, data, strlen(data)) || put(e, "\n\n", 2))
        return -1;
    return 0;
}

static int event_json(sse *e, const char *name, cJSON *o)
{
    char *txt = o ? cJSON_PrintUnformatted(o) : NULL;
    cJSON_Delete(o);
    int rc = txt ? event(e, name, 0, 0, txt) : -1;
    free(txt);
    return rc;
}

typedef struct ev_page {
    opt_progress rows[EV_PAGE];
    int n;
} ev_page;

static int take_row(void *ctx, const opt_progress *row)
{
    ev_page *pg = ctx;
    if (pg->n >= EV_PAGE)
        return 1;
    pg->rows[pg->n++] = *row;
    return 0;
}

/* Appends a history event with the next rows (at most EV_PAGE; zero_only:
 * row 0 alone); returns how many rows, -1 on a store error (nothing
 * appended). */
static int history_event(sse *e, int64_t seq, int zero_only)
{
    ev_page pg;
    pg.n = 0;
    uint64_t got = 0;
    if (e->s->st->history(e->s, seq, zero_only ? 0 : e->next, zero_only ? 1 : EV_PAGE, take_row,
                          &pg, &got))
        return -1;
    int n = pg.n;
    if (zero_only && n && pg.rows[0].iteration != 0)
        n = 0;
    if (!n)
        return 0;
    size_t mark = e->n;
    /* the id is the resume cursor: row 0 (sent out of order) does not move it */
    uint64_t last = zero_only ? (e->next ? e->next - 1 : 0) : pg.rows[n - 1].iteration;
    int bad = putf(e, "event: history\nid: %llu\ndata: {\"rows\":[", (unsigned long long)last);
    for (int i = 0; i < n && !bad; i++)
        bad = putf(e, "%s{\"iteration\":%llu,\"cost\":%.17g,\"seconds\":%.17g,\"moved\":%llu}",
                   i ? "," : "", (unsigned long long)pg.rows[i].iteration, pg.rows[i].cost,
                   pg.rows[i].seconds, (unsigned long long)pg.rows[i].moved);
    if (bad || put(e, "]}\n\n", 4)) {
        e->n = mark;
        return -1;
    }
    if (pg.rows[0].iteration == 0)
        e->sent_zero = 1;
    if (!zero_only)
        e->next = last + 1;
    e->last_event = e->last_write = util_mono();
    return n;
}

/* Looks at the store once and appends what is new. 0, or -1 on a store
 * error (retried at the next tick). */
static int poll_store(sse *e)
{
    job_row j;
    /* the row first: when it is final, its last history rows were committed
     * with it, so the history read after it is complete */
    int rc = e->s->st->job_get(e->s, e->id, &j);
    if (rc < 0)
        return -1;
    if (rc == 0) {
        e->done = 1;
        return event_json(e, "error",
                          http_error_body("not_found", NULL, "the job no longer exists"));
    }
    int got = history_event(e, j.seq, 0);
    if (got < 0 || got == EV_PAGE) { /* more rows: the next call goes on */
        job_row_free(&j);
        return got < 0 ? -1 : 0;
    }
    int64_t it = j.has_progress ? j.iteration : -1;
    int err = 0;
    if (strcmp(j.status, e->status) || it != e->prog_it) {
        cJSON *o = cJSON_CreateObject();
        if (o) {
            cJSON_AddStringToObject(o, "status", j.status);
            if (j.has_progress) {
                cJSON *p = cJSON_AddObjectToObject(o, "progress");
                cJSON_AddNumberToObject(p, "iteration", (double)j.iteration);
                cJSON_AddNumberToObject(p, "cost", j.cost);
                cJSON_AddNumberToObject(p, "seconds", j.seconds);
            } else {
                cJSON_AddNullToObject(o, "progress");
            }
        }
        err = event_json(e, "progress", o);
        snprintf(e->status, sizeof e->status, "%s", j.status);
        e->prog_it = it;
    }
    if (!err && store_is_final(j.status)) {
        /* the worker writes iteration 0 (the built tree's cost) with the
         * final state, after the rows it was streaming: send it too */
        if (!e->sent_zero && history_event(e, j.seq, 1) < 0)
            err = -1;
        if (!err)
            err = event_json(e, "done", jobstore_json(e->s, &j));
        e->done = 1;
    }
    job_row_free(&j);
    return err;
}

static ssize_t sse_read(void *cls, uint64_t pos, char *buf, size_t max)
{
    (void)pos;
    sse *e = cls;
    for (;;) {
        if (e->off < e->n) {
            size_t k = e->n - e->off < max ? e->n - e->off : max;
            memcpy(buf, e->buf + e->off, k);
            e->off += k;
            return (ssize_t)k;
        }
        e->n = e->off = 0;
        if (e->done || events_stopping(e->ev))
            return MHD_CONTENT_READER_END_OF_STREAM;
        poll_store(e);
        if (e->n)
            continue;
        double now = util_mono();
        if (now - e->last_event >= e->idle_s) {
            char d[64];
            snprintf(d, sizeof d, "{\"idle_timeout_s\":%.0f}", e->idle_s);
            event(e, "timeout", 0, 0, d);
            e->done = 1;
            continue;
        }
        if (now - e->last_write >= e->beat_s) {
            e->last_write = now;
            put(e, ": keep-alive\n\n", 14);
            continue;
        }
        if (events_park(e->ev))
            return MHD_CONTENT_READER_END_OF_STREAM;
        return 0;
    }
}

static void sse_free(void *cls)
{
    sse *e = cls;
    if (e->ev)
        events_close(e->ev);
    free(e->buf);
    free(e);
}

/* Last-Event-ID: decimal digits only (an iteration); absent -> 0 and *has 0. */
static int parse_last_id(const char *v, uint64_t *out)
{
    if (!v[0] || strlen(v) > 19)
        return -1;
    uint64_t x = 0;
    for (const char *p = v; *p; p++) {
        if (*p < '0' || *p > '9')
            return -1;
        x = x * 10 + (uint64_t)(*p - '0');
    }
    *out = x;
    return 0;
}

void h_job_events(req_t *r)
{
    if (route_store(r))
        return;
    job_row j;
    int rc = util_id_valid('j', r->id) ? r->s->st->job_get(r->s, r->id, &j) : 0;
    if (rc < 0) {
        route_db_error(r);
        return;
    }
    if (rc == 0) {
        http_error(r, 404, "not_found", NULL, "no job with id '%.64s'", r->id);
        return;
    }
    char id[ID_BUF];
    memcpy(id, j.id, ID_BUF);
    job_row_free(&j);
    const char *lei = http_header(r, "Last-Event-ID");
    uint64_t last = 0;
    if (lei && parse_last_id(lei, &last)) {
        http_error(r, 400, "invalid_header", "Last-Event-ID",
                   "Last-Event-ID must be the decimal iteration of an event's id "
                   "(at most 19 digits)");
        return;
    }
    sse *e = calloc(1, sizeof *e);
    if (!e) {
        http_error(r, 500, "internal", NULL, "out of memory");
        return;
    }
    e->s = r->s;
    memcpy(e->id, id, ID_BUF);
    e->next = lei ? last + 1 : 0;
    e->prog_it = -1;
    e->idle_s = r->s->cfg.events_idle_s;
    double beat = r->s->lim.conn_timeout_s / 2.0;
    e->beat_s = beat < 1 ? 1 : beat > 15 ? 15 : beat;
    e->last_event = e->last_write = util_mono();
    int full = 0;
    e->ev = events_open(r->s->events, r->conn, &full);
    if (!e->ev) {
        free(e);
        if (full)
            http_error_retry(r, 503, "too_many_streams", 5,
                             "too many open event streams (--max-event-streams); retry later");
        else
            http_error_retry(r, 503, "shutting_down", 5, "the daemon is shutting down");
        return;
    }
    /* the first bytes at once: the retry hint for EventSource clients */
    put(e, "retry: 2000\n\n", 13);
    struct MHD_Response *resp =
        MHD_create_response_from_callback(MHD_SIZE_UNKNOWN, 16 * 1024, sse_read, e, sse_free);
    if (!resp) {
        sse_free(e);
        http_error(r, 500, "internal", NULL, "out of memory");
        return;
    }
    MHD_add_response_header(resp, "Content-Type", "text/event-stream; charset=utf-8");
    MHD_add_response_header(resp, "Cache-Control", "no-store");
    MHD_add_response_header(resp, "X-Accel-Buffering", "no");
    http_send(r, 200, resp);
}
