/* lease.c - lease renewal, remote cancel and expiry (see lease.h). */
#include "lease.h"

#include <pthread.h>
#include <time.h>

#include "metrics.h"
#include "running.h"
#include "store.h"
#include "util.h"
#include "worker.h"

static void renew_all(srv_t *s)
{
    running_set *rs = s->running;
    for (uint32_t k = 0; k < rs->n; k++) {
        claimed_job cj = {0};
        double renewed;
        if (!running_lease(rs, k, cj.id, &cj.seq, &cj.attempt, &renewed))
            continue;
        double now = util_mono();
        int cancel = 0;
        int rc = s->st->renew(s, &cj, &cancel);
        if (rc == 1) {
            metrics_lease_renewed();
            running_renewed(rs, k, cj.seq, cj.attempt, now);
            if (cancel)
                running_cancel_lease(rs, k, cj.seq, cj.attempt, CANCEL_USER);
        } else if (rc == 0) {
            util_log("job %s: lease lost (attempt %d is no longer the job's run)", cj.id,
                     cj.attempt);
            running_cancel_lease(rs, k, cj.seq, cj.attempt, CANCEL_LEASE);
        } else if (now - renewed >= s->cfg.lease_s) {
            util_log("job %s: lease not renewed for %.1f s (database unreachable): stopping "
                     "the run, the job follows the expired-lease rule",
                     cj.id, now - renewed);
            running_cancel_lease(rs, k, cj.seq, cj.attempt, CANCEL_LEASE);
        }
    }
}

static void *lease_main(void *arg)
{
    srv_t *s = arg;
    double next_expire = 0;
    while (!s->stopping) {
        renew_all(s);
        double now = util_mono();
        if (now >= next_expire) {
            next_expire = now + LEASE_EXPIRE_S;
            int rq = 0, in = 0;
            if (s->st->expire(s, &rq, &in) == 0 && rq + in > 0) {
                util_log("leases expired: %d job(s) re-queued, %d interrupted (attempts used "
                         "up)",
                         rq, in);
                metrics_leases_expired((uint64_t)(rq + in), (uint64_t)rq);
                if (rq)
                    worker_notify(s);
            }
        }
        for (int i = 0; i < 4 && !s->stopping; i++) { /* LEASE_BEAT_S in 4 naps */
            struct timespec ts = {0, (long)(LEASE_BEAT_S / 4 * 1e9)};
            nanosleep(&ts, NULL);
        }
    }
    return NULL;
}

int lease_start(srv_t *s)
{
    if (pthread_create(&s->lease_tid, NULL, lease_main, s))
        return -1;
    s->lease_running = 1;
    return 0;
}

void lease_stop(srv_t *s)
{
    if (!s->lease_running)
        return;
    s->stopping = 1;
    pthread_join(s->lease_tid, NULL);
    s->lease_running = 0;
}
