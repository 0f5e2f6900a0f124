/* running.h - the jobs that workers are running right now: their live
 * progress (the last history entry), their unflushed cost-history rows and
 * their cancel flags. One slot per worker; one mutex guards the whole set
 * (held for a handful of loads and stores at a time). */
#ifndef BVHOPTD_RUNNING_H
#define BVHOPTD_RUNNING_H

#include <pthread.h>
#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>

#include "optimize.h"
#include "util.h"

/* CANCEL_LEASE: the job's lease was lost (expired, the job re-queued or
 * interrupted by another daemon): its run must store nothing. */
enum { CANCEL_NONE = 0, CANCEL_USER = 1, CANCEL_SHUTDOWN = 2, CANCEL_LEASE = 3 };

typedef struct run_slot {
    int used;
    char id[ID_BUF];
    int64_t seq;
    int attempt;            /* the lease: (seq, attempt) */
    double renewed;         /* util_mono() of the last lease renewal (or the claim) */
    atomic_int cancel;      /* handed to opt_params.cancel */
    int cancel_reason;      /* CANCEL_* (first one wins) */
    opt_progress last;      /* live progress */
    int has_last;
    opt_progress *buf;      /* history rows not yet in the database */
    size_t nbuf, capbuf;
    uint64_t flushed_upto;  /* highest iteration written to the database */
    double last_flush;      /* util_mono() of the last flush */
} run_slot;

typedef struct running_set {
    pthread_mutex_t mu;
    run_slot *slots;
    uint32_t n;
} running_set;

int running_init(running_set *rs, uint32_t n);
void running_free(running_set *rs);

/* Worker side: claims slot k for a job / releases it. */
void running_begin(running_set *rs, uint32_t k, const char *id, int64_t seq, int attempt);
void running_end(running_set *rs, uint32_t k);

/* Records one progress entry (worker thread, under the lock). Returns 1 when
 * the buffered rows should be flushed (count or age). */
int running_progress(running_set *rs, uint32_t k, const opt_progress *p);

/* Moves the buffered rows out (caller frees *rows). */
void running_take_rows(running_set *rs, uint32_t k, opt_progress **rows, size_t *n);
/* Puts rows back in front after a failed flush (takes ownership). */
void running_return_rows(running_set *rs, uint32_t k, opt_progress *rows, size_t n);
void running_mark_flushed(running_set *rs, uint32_t k, uint64_t upto);
uint64_t running_flushed_upto(running_set *rs, uint32_t k);

/* Lookups from HTTP threads: 1 and *p when job `id` is running and has
 * progress; 0 otherwise. */
int running_get_progress(running_set *rs, const char *id, opt_progress *p);

/* 1 if job `id` occupies a slot. */
int running_has(running_set *rs, const char *id);

/* Requests cancellation; 1 if the job was running here. */
int running_cancel(running_set *rs, const char *id, int reason);
void running_cancel_all(running_set *rs, int reason);
/* Sets the cancel flag of slot k (the worker found cancel_requested set). */
void running_cancel_slot(running_set *rs, uint32_t k, int reason);
int running_cancel_reason(running_set *rs, uint32_t k);
uint32_t running_busy(running_set *rs);

/* The lease of slot k: 1 and its id / seq / attempt / last renewal when the
 * slot runs a job, else 0. */
int running_lease(running_set *rs, uint32_t k, char id[ID_BUF], int64_t *seq, int *attempt,
                  double *renewed);
/* Records a renewal of slot k's lease, if the slot still holds (seq, attempt). */
void running_renewed(running_set *rs, uint32_t k, int64_t seq, int attempt, double when);
/* Cancels slot k for reason if it still holds (seq, attempt). */
void running_cancel_lease(running_set *rs, uint32_t k, int64_t seq, int attempt, int reason);

#endif
