/* metrics.c - process-wide counters and the Prometheus text exposition. */
#include "metrics.h"

#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "connguard.h"
#include "db.h"
#include "http.h"
#include "running.h"
#include "service_limits.h"
#include "util.h"

#define MAX_ROUTES 32
static const unsigned CODES[] = {200, 201, 202, 204, 400, 401, 404, 405, 409,
                                 413, 415, 422, 429, 500, 503, 507, 0 /* other */};
#define NCODES (sizeof CODES / sizeof CODES[0])

static atomic_ullong req_count[MAX_ROUTES + 1][NCODES];
static atomic_ullong req_usec[MAX_ROUTES + 1];
static atomic_ullong iterations;
static atomic_ullong busy_usec;
static atomic_ullong upload_bytes;
static atomic_ullong finished[JOB_STATE_COUNT]; /* by state; only final states count */
static double start_mono;

void metrics_request(int route_index, unsigned status, double seconds)
{
    int r = route_index >= 0 && route_index < MAX_ROUTES ? route_index : MAX_ROUTES;
    size_t k = 0;
    while (CODES[k] && CODES[k] != status)
        k++;
    atomic_fetch_add(&req_count[r][k], 1);
    atomic_fetch_add(&req_usec[r], (unsigned long long)(seconds * 1e6));
}

void metrics_iterations(uint64_t n) { atomic_fetch_add(&iterations, n); }
void metrics_worker_busy(double s) { atomic_fetch_add(&busy_usec, (unsigned long long)(s * 1e6)); }
void metrics_upload_bytes(uint64_t n) { atomic_fetch_add(&upload_bytes, n); }

void metrics_job_finished(const char *status)
{
    for (int i = 0; i < JOB_STATE_COUNT; i++)
        if (job_state_final(job_state_name(i)) && !strcmp(status, job_state_name(i)))
            atomic_fetch_add(&finished[i], 1);
}

typedef struct sbuf {
    char *p;
    size_t n, cap;
    int oom;
} sbuf;

static void put(sbuf *b, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static void put(sbuf *b, const char *fmt, ...)
{
    if (b->oom)
        return;
    for (;;) {
        va_list ap;
        va_start(ap, fmt);
        int n = vsnprintf(b->p + b->n, b->cap - b->n, fmt, ap);
        va_end(ap);
        if (n < 0) {
            b->oom = 1;
            return;
        }
        if ((size_t)n < b->cap - b->n) {
            b->n += (size_t)n;
            return;
        }
        size_t cap = b->cap * 2 + (size_t)n;
        char *q = realloc(b->p, cap);
        if (!q) {
            b->oom = 1;
            return;
        }
        b->p = q;
        b->cap = cap;
    }
}

static const char SQL_BY_STATUS[] = "SELECT status, count(*) FROM jobs GROUP BY status";

char *metrics_render(srv_t *s, size_t *len)
{
    if (start_mono == 0)
        start_mono = util_mono();
    sbuf b = {malloc(8192), 0, 8192, 0};
    if (!b.p)
        return NULL;
    put(&b, "# HELP bvhoptd_http_requests_total HTTP requests by route and status.\n"
            "# TYPE bvhoptd_http_requests_total counter\n");
    for (int r = 0; r <= MAX_ROUTES; r++) {
        if (r < MAX_ROUTES && r >= srv_nroutes)
            continue;
        const char *route = r < srv_nroutes ? srv_routes[r].pattern : "unmatched";
        const char *method = r < srv_nroutes ? srv_routes[r].method : "";
        for (size_t k = 0; k < NCODES; k++) {
            unsigned long long v = atomic_load(&req_count[r][k]);
            if (!v)
                continue;
            if (CODES[k])
                put(&b, "bvhoptd_http_requests_total{method=\"%s\",route=\"%s\",code=\"%u\"} %llu\n",
                    method, route, CODES[k], v);
            else
                put(&b, "bvhoptd_http_requests_total{method=\"%s\",route=\"%s\",code=\"other\"} %llu\n",
                    method, route, v);
        }
    }
    put(&b, "# HELP bvhoptd_http_request_seconds_total Time spent answering, by route.\n"
            "# TYPE bvhoptd_http_request_seconds_total counter\n");
    for (int r = 0; r < srv_nroutes && r < MAX_ROUTES; r++) {
        unsigned long long v = atomic_load(&req_usec[r]);
        if (v)
            put(&b, "bvhoptd_http_request_seconds_total{method=\"%s\",route=\"%s\"} %.6f\n",
                srv_routes[r].method, srv_routes[r].pattern, (double)v * 1e-6);
    }

    long long counts[JOB_STATE_COUNT] = {0};
    db_conn *c = db_get(s);
    sqlite3_stmt *st = c ? db_prep(c, SQL_BY_STATUS) : NULL;
    if (st) {
        while (sqlite3_step(st) == SQLITE_ROW) {
            const char *name = (const char *)sqlite3_column_text(st, 0);
            for (int i = 0; i < JOB_STATE_COUNT; i++)
                if (name && !strcmp(name, job_state_name(i)))
                    counts[i] = sqlite3_column_int64(st, 1);
        }
        sqlite3_reset(st);
    }
    put(&b, "# HELP bvhoptd_jobs Jobs in the database by state.\n# TYPE bvhoptd_jobs gauge\n");
    for (int i = 0; i < JOB_STATE_COUNT; i++)
        put(&b, "bvhoptd_jobs{state=\"%s\"} %lld\n", job_state_name(i), counts[i]);
    put(&b, "# HELP bvhoptd_queue_length Jobs waiting for a worker.\n"
            "# TYPE bvhoptd_queue_length gauge\nbvhoptd_queue_length %lld\n",
        counts[0]);
    put(&b, "# HELP bvhoptd_jobs_finished_total Jobs that reached a final state since start.\n"
            "# TYPE bvhoptd_jobs_finished_total counter\n");
    for (int i = 0; i < JOB_STATE_COUNT; i++)
        if (job_state_final(job_state_name(i)))
            put(&b, "bvhoptd_jobs_finished_total{state=\"%s\"} %llu\n", job_state_name(i),
                atomic_load(&finished[i]));
    put(&b, "# HELP bvhoptd_workers Worker threads.\n# TYPE bvhoptd_workers gauge\n"
            "bvhoptd_workers %u\n",
        s->cfg.workers);
    put(&b, "# HELP bvhoptd_workers_busy Workers running a job now.\n"
            "# TYPE bvhoptd_workers_busy gauge\nbvhoptd_workers_busy %u\n",
        running_busy(s->running));
    put(&b, "# HELP bvhoptd_worker_busy_seconds_total Time workers spent running jobs.\n"
            "# TYPE bvhoptd_worker_busy_seconds_total counter\n"
            "bvhoptd_worker_busy_seconds_total %.6f\n",
        (double)atomic_load(&busy_usec) * 1e-6);
    put(&b, "# HELP bvhoptd_optimization_iterations_total Optimizer iterations (batches / "
            "sweeps) run.\n# TYPE bvhoptd_optimization_iterations_total counter\n"
            "bvhoptd_optimization_iterations_total %llu\n",
        atomic_load(&iterations));
    put(&b, "# HELP bvhoptd_upload_bytes_total Bytes of accepted mesh uploads.\n"
            "# TYPE bvhoptd_upload_bytes_total counter\nbvhoptd_upload_bytes_total %llu\n",
        atomic_load(&upload_bytes));
    if (s->guard) {
        connguard_stats g;
        connguard_get_stats(s->guard, &g);
        put(&b, "# HELP bvhoptd_http_connections Open HTTP connections.\n"
                "# TYPE bvhoptd_http_connections gauge\nbvhoptd_http_connections %u\n",
            g.open);
        put(&b, "# HELP bvhoptd_http_connections_closed_total Connections the daemon closed: "
                "headers not complete within --conn-timeout, request body too slow, evicted "
                "near the connection limit while waiting for a request.\n"
                "# TYPE bvhoptd_http_connections_closed_total counter\n"
                "bvhoptd_http_connections_closed_total{reason=\"header_deadline\"} %llu\n"
                "bvhoptd_http_connections_closed_total{reason=\"slow_body\"} %llu\n"
                "bvhoptd_http_connections_closed_total{reason=\"evicted\"} %llu\n",
            (unsigned long long)g.header_deadline, (unsigned long long)g.slow_body,
            (unsigned long long)g.evicted);
    }
    put(&b, "# HELP bvhoptd_uptime_seconds Seconds since the daemon started.\n"
            "# TYPE bvhoptd_uptime_seconds gauge\nbvhoptd_uptime_seconds %.3f\n",
        util_mono() - start_mono);
    if (b.oom) {
        free(b.p);
        return NULL;
    }
    *len = b.n;
    return b.p;
}

void metrics_start(void) { start_mono = util_mono(); }
