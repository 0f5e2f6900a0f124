/* metrics.c - process-wide counters and the Prometheus text exposition. */
#include "metrics.h"

#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "connguard.h"
#include "http.h"
#include "mhd_errors.h"
#include "running.h"
#include "service_limits.h"
#include "store.h"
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
static atomic_ullong lease_renewals, leases_expired, requeued, lease_lost, claims, claim_usec;
/* the last CLAIM_RING claim durations (us), for the p99 */
#define CLAIM_RING 1024
static atomic_uint claim_ring[CLAIM_RING];

void metrics_lease_renewed(void) { atomic_fetch_add(&lease_renewals, 1); }
void metrics_lease_lost(void) { atomic_fetch_add(&lease_lost, 1); }
void metrics_leases_expired(uint64_t expired, uint64_t requeued_n)
{
    atomic_fetch_add(&leases_expired, expired);
    atomic_fetch_add(&requeued, requeued_n);
}

void metrics_claim(double seconds)
{
    unsigned long long us = (unsigned long long)(seconds * 1e6);
    unsigned long long n = atomic_fetch_add(&claims, 1);
    atomic_fetch_add(&claim_usec, us);
    atomic_store(&claim_ring[n % CLAIM_RING], us > 0xffffffffu ? 0xffffffffu : (unsigned)us);
}

static int cmp_uint(const void *a, const void *b)
{
    unsigned x = *(const unsigned *)a, y = *(const unsigned *)b;
    return x < y ? -1 : x > y;
}

/* The p99 of the recorded claim durations, in seconds (0 when none). */
static double claim_p99(void)
{
    unsigned long long n = atomic_load(&claims);
    size_t m = n < CLAIM_RING ? (size_t)n : CLAIM_RING;
    if (!m)
        return 0;
    unsigned v[CLAIM_RING];
    for (size_t i = 0; i < m; i++)
        v[i] = atomic_load(&claim_ring[i]);
    qsort(v, m, sizeof v[0], cmp_uint);
    size_t k = (size_t)((double)m * 0.99);
    return (double)v[k < m ? k : m - 1] * 1e-6;
}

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

/* Batches in /metrics: at most this many series (label cardinality). */
#define METRICS_MAX_GROUPS 100

typedef struct group_ctx {
    sbuf *b;
    int64_t singles;
} group_ctx;

static void put_group(void *ctx, const char *batch_id, int64_t queued)
{
    group_ctx *g = ctx;
    if (!batch_id)
        g->singles = queued;
    else
        put(g->b, "bvhoptd_batch_queued{batch=\"%s\"} %lld\n", batch_id, (long long)queued);
}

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

    int64_t counts[JOB_STATE_COUNT] = {0};
    int up = s->st->ping(s) == 0 && s->st->job_counts(s, counts) == 0;
    if (!up) {
        char why[64];
        s->st->take_failure(s, why, sizeof why);
    }
    put(&b, "# HELP bvhoptd_storage_up 1 when the storage back end answered this scrape.\n"
            "# TYPE bvhoptd_storage_up gauge\nbvhoptd_storage_up{backend=\"%s\"} %d\n",
        s->st->name, up);
    put(&b, "# HELP bvhoptd_jobs Jobs in the database by state.\n# TYPE bvhoptd_jobs gauge\n");
    for (int i = 0; i < JOB_STATE_COUNT; i++)
        put(&b, "bvhoptd_jobs{state=\"%s\"} %lld\n", job_state_name(i), (long long)counts[i]);
    put(&b, "# HELP bvhoptd_queue_length Jobs waiting for a worker.\n"
            "# TYPE bvhoptd_queue_length gauge\nbvhoptd_queue_length %lld\n",
        (long long)counts[0]);
    if (up) {
        group_ctx g = {&b, 0};
        put(&b, "# HELP bvhoptd_batch_queued Queued jobs per batch (fair-share group; the %d "
                "next in claim order).\n# TYPE bvhoptd_batch_queued gauge\n",
            METRICS_MAX_GROUPS);
        if (s->st->queued_groups(s, METRICS_MAX_GROUPS, put_group, &g)) {
            char why[64];
            s->st->take_failure(s, why, sizeof why);
        }
        put(&b, "# HELP bvhoptd_single_jobs_queued Queued jobs outside batches (each its own "
                "fair-share group).\n# TYPE bvhoptd_single_jobs_queued gauge\n"
                "bvhoptd_single_jobs_queued %lld\n",
            (long long)g.singles);
    }
    put(&b, "# HELP bvhoptd_lease_renewals_total Lease renewals (heartbeats) of this daemon's "
            "running jobs.\n# TYPE bvhoptd_lease_renewals_total counter\n"
            "bvhoptd_lease_renewals_total %llu\n",
        atomic_load(&lease_renewals));
    put(&b, "# HELP bvhoptd_leases_expired_total Expired leases (any daemon's) this daemon "
            "handled: re-queued or interrupted.\n# TYPE bvhoptd_leases_expired_total counter\n"
            "bvhoptd_leases_expired_total %llu\n",
        atomic_load(&leases_expired));
    put(&b, "# HELP bvhoptd_requeues_total Jobs this daemon re-queued after their lease "
            "expired.\n# TYPE bvhoptd_requeues_total counter\nbvhoptd_requeues_total %llu\n",
        atomic_load(&requeued));
    put(&b, "# HELP bvhoptd_leases_lost_total Runs of this daemon discarded because their "
            "lease was lost.\n# TYPE bvhoptd_leases_lost_total counter\n"
            "bvhoptd_leases_lost_total %llu\n",
        atomic_load(&lease_lost));
    put(&b, "# HELP bvhoptd_claims_total Claim transactions of the workers (found a job or "
            "not).\n# TYPE bvhoptd_claims_total counter\nbvhoptd_claims_total %llu\n"
            "# HELP bvhoptd_claim_seconds_total Time spent in claim transactions.\n"
            "# TYPE bvhoptd_claim_seconds_total counter\nbvhoptd_claim_seconds_total %.6f\n"
            "# HELP bvhoptd_claim_seconds_p99 p99 of the last 1024 claim transactions.\n"
            "# TYPE bvhoptd_claim_seconds_p99 gauge\nbvhoptd_claim_seconds_p99 %.6f\n",
        atomic_load(&claims), (double)atomic_load(&claim_usec) * 1e-6, claim_p99());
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
    unsigned long mj, mh;
    mhderr_counts(&mj, &mh);
    put(&b, "# HELP bvhoptd_http_layer_refusals_total Requests libmicrohttpd refused before "
            "any handler ran (malformed head, bad Content-Length, too large, bad version): "
            "answered with the JSON error, or with its own HTML when the connection could not "
            "be told for certain (server/README.md).\n"
            "# TYPE bvhoptd_http_layer_refusals_total counter\n"
            "bvhoptd_http_layer_refusals_total{answer=\"json\"} %lu\n"
            "bvhoptd_http_layer_refusals_total{answer=\"html\"} %lu\n",
        mj, mh);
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
