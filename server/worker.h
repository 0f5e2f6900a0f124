/* worker.h - the worker pool (see worker.c). */
#ifndef BVHOPTD_WORKER_H
#define BVHOPTD_WORKER_H

#include "srv.h"

/* Starts s->cfg.workers threads. 0 or -1. */
int worker_start(srv_t *s);

/* Wakes a worker after a job was queued (call after the commit). */
void worker_notify(srv_t *s);

/* Shutdown: sets s->stopping, cancels running jobs (they become
 * `interrupted`, keeping their history) and joins the threads. */
void worker_stop(srv_t *s);

/* Waits up to timeout_s for job `id` to leave the running set; 1 if it did. */
int worker_wait_final(srv_t *s, const char *id, double timeout_s);

#endif
