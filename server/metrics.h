/* metrics.h - counters for GET /metrics (Prometheus text format): requests by
 * route and status, request time, worker busy time, optimization iterations
 * and job state changes. Counters are process-wide atomics (this is the one
 * place with global mutable state besides db.c's connection registry). */
#ifndef BVHOPTD_METRICS_H
#define BVHOPTD_METRICS_H

#include <stdint.h>

#include "srv.h"

/* route_index -1 = no route matched. */
void metrics_request(int route_index, unsigned status, double seconds);
void metrics_iterations(uint64_t n);
void metrics_worker_busy(double seconds);
void metrics_job_finished(const char *status);
void metrics_upload_bytes(uint64_t n);
/* Leases (lease.c, worker.c): a renewal, a run discarded for a lost lease,
 * expired leases handled (of which re-queued), a claim transaction's time. */
void metrics_lease_renewed(void);
void metrics_lease_lost(void);
void metrics_leases_expired(uint64_t expired, uint64_t requeued);
void metrics_claim(double seconds);

/* Writes the whole exposition into a malloc'd string (jobs by state and the
 * queue length are read from the store; the store's name is a label). NULL
 * on failure. */
char *metrics_render(srv_t *s, size_t *len);

/* Records the start time (for uptime). */
void metrics_start(void);

#endif
