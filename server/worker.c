/* worker.c - the fixed pool of worker threads that run jobs from the queue.
 *
 * A worker claims the oldest queued job under a lease (store.h), runs it
 * with job_run (core/job.h, the same code as `bvhopt run`), streams its cost
 * history to the store in batches from the progress callback, and stores the
 * result blobs with the final state in one commit. Cancellation (DELETE
 * here or on another daemon, shutdown, a lost lease) goes through
 * opt_params.cancel; lease.c renews the leases. */
#include "worker.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

#include "err.h"
#include "faultpt.h"
#include "job.h"
#include "job_params.h"
#include "json_out.h"
#include "metrics.h"
#include "running.h"
#include "service_limits.h"
#include "store.h"
#include "util.h"

typedef struct worker_arg {
    srv_t *s;
    uint32_t k;
} worker_arg;

typedef struct progress_ctx {
    srv_t *s;
    uint32_t k;
    const claimed_job *cj;
} progress_ctx;

static void flush_rows(progress_ctx *pc)
{
    opt_progress *rows;
    size_t n;
    running_take_rows(pc->s->running, pc->k, &rows, &n);
    if (!n)
        return;
    if (pc->s->st->write_history(pc->s, pc->cj, rows, n) == 0) {
        running_mark_flushed(pc->s->running, pc->k, rows[n - 1].iteration);
        free(rows);
    } else {
        running_return_rows(pc->s->running, pc->k, rows, n); /* retried at the next flush */
    }
}

static void on_progress(void *ctx, const opt_progress *p)
{
    progress_ctx *pc = ctx;
    metrics_iterations(1);
    if (running_progress(pc->s->running, pc->k, p))
        flush_rows(pc);
}

/* Commits the outputs and the final state. A failure (disk full, I/O
 * error, a database locked or unreachable) is retried with a growing pause
 * (up to FINISH_RETRY_MAX_S) for as long as the daemon runs and the lease is
 * held, so the job does not stay `running` forever once the cause is gone;
 * meanwhile it shows as running with its last progress. Outputs that cannot
 * be stored at all (-2) make the job `failed` (`storage`). At shutdown it
 * gives up: the job's lease then expires (the rule of store.h). Returns 0
 * committed, 1 lease lost (discarded), -1 given up. */
#define FINISH_RETRY_MAX_S 2.0

static int record_final(srv_t *s, uint32_t k, const claimed_job *cj, job_final *f,
                        const job_outputs *o, char *ebuf, size_t elen)
{
    double pause = 0.05;
    for (int attempt = 1;; attempt++) {
        char ferr[256] = "";
        int rc = s->st->finish(s, cj, f, o, ferr, sizeof ferr);
        if (rc == -2) { /* the outputs cannot be stored: the job failed */
            o = NULL;
            f->status = "failed";
            f->result = NULL;
            f->error_code = "storage";
            snprintf(ebuf, elen, "storing the result: %s", ferr);
            f->error_message = ebuf;
            continue;
        }
        if (rc >= 0) {
            if (rc == 0 && attempt > 1)
                util_log("job %s: final state recorded after %d attempts", cj->id, attempt);
            return rc;
        }
        if (attempt == 1)
            util_log("job %s: cannot record the final state yet (%s); retrying", cj->id,
                     f->status);
        if (s->stopping || running_cancel_reason(s->running, k) == CANCEL_LEASE)
            break;
        struct timespec ts = {(time_t)pause, (long)((pause - (double)(time_t)pause) * 1e9)};
        nanosleep(&ts, NULL);
        pause = pause * 2 < FINISH_RETRY_MAX_S ? pause * 2 : FINISH_RETRY_MAX_S;
    }
    util_log("job %s: cannot record the final state (left running; its lease will expire)",
             cj->id);
    return -1;
}

/* Limits that clamp nothing: stored parameters already had the caps applied. */
static const srv_limits NO_CAPS = {0, 0, 0, 0, 0, RENDER_MAX_SIDE, 0, 0, 0, 0, 0};

/* 1 when the store's last failure may pass by itself (the database
 * unreachable, or locked for too long), 0 when it will not. */
static int failure_passes(srv_t *s)
{
    char msg[256];
    int kind = s->st->take_failure(s, msg, sizeof msg);
    return kind == SF_UNAVAILABLE || kind == SF_BUSY;
}

/* One try of load_mesh. */
static int load_mesh_once(srv_t *s, const claimed_job *cj, mesh_t *m, const char **ecode,
                          char *err, size_t errlen)
{
    mesh_info mi;
    char path[SRV_PATH_MAX];
    mesh_format fmt;
    int temp = 0;
    int rc = s->st->mesh_get(s, cj->mesh_id, &mi);
    if (rc < 0) {
        *ecode = "mesh_load";
        snprintf(err, errlen, "mesh %s: the store cannot be read", cj->mesh_id);
        return -1;
    }
    if (rc != 1 || mesh_format_parse(mi.format, &fmt)) {
        *ecode = "mesh_missing";
        snprintf(err, errlen, "mesh %s is not stored", cj->mesh_id);
        return -1;
    }
    if (s->st->mesh_fetch(s, &mi, path, sizeof path, &temp, err, errlen)) {
        *ecode = "mesh_load";
        return -1;
    }
    rc = mesh_load_file(path, fmt, NULL, m, err, errlen);
    if (temp)
        unlink(path);
    if (rc) {
        *ecode = "mesh_load";
        return -1;
    }
    return 0;
}

/* Loads the job's mesh from the store. A failure of the store that may pass
 * (the database restarting) is tried again with a growing pause for as long
 * as the run goes on, as record_final does: the job waits for the database
 * instead of failing. 0; -1 with ecode and err; -2 when the run was cancelled
 * meanwhile (shutdown, DELETE, its lease lost). */
static int load_mesh(srv_t *s, uint32_t k, const claimed_job *cj, mesh_t *m, const char **ecode,
                     char *err, size_t errlen)
{
    double pause = 0.05;
    for (int attempt = 1;; attempt++) {
        char old[256];
        s->st->take_failure(s, old, sizeof old); /* only this try's failure counts */
        if (load_mesh_once(s, cj, m, ecode, err, errlen) == 0)
            return 0;
        if (!failure_passes(s))
            return -1;
        if (attempt == 1)
            util_log("job %s: cannot load mesh %s yet (%s); retrying", cj->id, cj->mesh_id, err);
        if (s->stopping || running_cancel_reason(s->running, k) != CANCEL_NONE)
            return -2;
        struct timespec ts = {(time_t)pause, (long)((pause - (double)(time_t)pause) * 1e9)};
        nanosleep(&ts, NULL);
        pause = pause * 2 < FINISH_RETRY_MAX_S ? pause * 2 : FINISH_RETRY_MAX_S;
    }
}

static void run_job(srv_t *s, uint32_t k, claimed_job *cj)
{
    running_set *rs = s->running;
    running_begin(rs, k, cj->id, cj->seq, cj->attempt);
    if (cj->cancel_requested)
        running_cancel_slot(rs, k, CANCEL_USER);
    if (s->stopping)
        running_cancel_slot(rs, k, CANCEL_SHUTDOWN);
    if (cj->attempt > 1)
        util_log("job %s running (mesh %s, attempt %d)", cj->id, cj->mesh_id, cj->attempt);
    else
        util_log("job %s running (mesh %s)", cj->id, cj->mesh_id);

    char err[512] = "";
    const char *ecode = NULL;
    int rc = -1, have_result = 0;
    jp_result jp;
    jp_error je;
    mesh_t m;
    memset(&m, 0, sizeof m);
    job_result r;
    memset(&r, 0, sizeof r);
    int have_jp = 0;
    double t0 = util_mono();

    if (jp_parse(cj->params, strlen(cj->params), &NO_CAPS, 1, &jp, &je)) {
        ecode = "invalid_params";
        snprintf(err, sizeof err, "stored parameters: %s", je.msg);
        goto finish;
    }
    have_jp = 1;
    int lm = load_mesh(s, k, cj, &m, &ecode, err, sizeof err);
    if (lm) {
        if (lm == -2)
            rc = BVH_ECANCEL; /* stopped before it ran: as a cancelled run */
        goto finish;
    }
    progress_ctx pc = {s, k, cj};
    job_params p = jp.p;
    p.opt.progress = on_progress;
    p.opt.progress_ctx = &pc;
    p.opt.cancel = &rs->slots[k].cancel;
    rc = job_run(&m, &p, &r, err, sizeof err);
    if (rc) {
        ecode = rc == BVH_ECANCEL ? "cancelled" : "job_failed";
        goto finish;
    }
    have_result = 1;

finish:;
    int reason = running_cancel_reason(rs, k);
    int stopped_by_cancel =
        rc == BVH_ECANCEL ||
        (have_result && r.opt.stop_reason && !strcmp(r.opt.stop_reason, "cancelled"));
    const char *status = have_result ? "done" : "failed";
    if (reason == CANCEL_LEASE) {
        util_log("job %s: its lease was lost (expired or taken over): the run is discarded",
                 cj->id);
        metrics_lease_lost();
        goto done;
    }
    if (reason != CANCEL_NONE && stopped_by_cancel) {
        status = reason == CANCEL_SHUTDOWN ? "interrupted" : "cancelled";
        ecode = status;
        snprintf(err, sizeof err, "%s",
                 reason == CANCEL_SHUTDOWN ? "the daemon stopped while the job was running"
                                           : "cancelled by DELETE /v1/jobs/{id}");
    }

    job_final f;
    memset(&f, 0, sizeof f);
    f.status = status;
    membuf res = {0};
    opt_progress *rows = NULL, *tail = NULL;
    size_t nrows = 0;
    job_outputs out = {0};
    if (have_result) {
        out.tree = &r.tree;
        out.offset = m.offset;
        out.image = r.image.px ? &r.image : NULL;
        out.heatmap = r.heatmap.px ? &r.heatmap : NULL;
        /* the pair or neither (a cancelled job has no final render) */
        out.heatmap_before = out.heatmap && r.heatmap_before.px ? &r.heatmap_before : NULL;
        json_out j;
        json_init(&j, membuf_write_fn, &res, 0);
        job_write_json(&j, &m, &jp.p, &r, 0);
        if (json_finish(&j)) {
            out.tree = NULL;
            out.image = out.heatmap = out.heatmap_before = NULL;
            status = f.status = "failed";
            ecode = "storage";
            snprintf(err, sizeof err, "storing the result: out of memory for the result summary");
        } else {
            f.result = res.data;
        }
        /* The complete history is in r.opt.history: write what the progress
         * callback has not written yet (iteration 0 and the tail). */
        running_take_rows(rs, k, &rows, &nrows);
        free(rows);
        rows = NULL;
        uint64_t upto = running_flushed_upto(rs, k);
        tail = malloc((r.opt.nhistory ? r.opt.nhistory : 1) * sizeof *tail);
        nrows = 0;
        if (tail)
            for (size_t i = 0; i < r.opt.nhistory; i++)
                if (r.opt.history[i].iteration == 0 || r.opt.history[i].iteration > upto)
                    tail[nrows++] = r.opt.history[i];
        f.rows = tail;
        f.nrows = nrows;
        if (r.opt.nhistory) {
            f.has_progress = 1;
            f.progress = r.opt.history[r.opt.nhistory - 1];
        }
    } else {
        running_take_rows(rs, k, &rows, &nrows);
        f.rows = rows;
        f.nrows = nrows;
        if (nrows) {
            f.has_progress = 1;
            f.progress = rows[nrows - 1];
        }
    }
    if (strcmp(status, "done")) {
        f.error_code = ecode ? ecode : "job_failed";
        f.error_message = err[0] ? err : "the job failed";
    }
    double busy = util_mono() - t0;
    char ebuf[320];
    int frc = record_final(s, k, cj, &f, out.tree ? &out : NULL, ebuf, sizeof ebuf);
    if (frc == 0)
        faultpt("job_finished");
    metrics_worker_busy(busy);
    if (frc == 1) {
        util_log("job %s: its lease was lost before the result was stored: discarded", cj->id);
        metrics_lease_lost();
    } else if (frc == 0) {
        metrics_job_finished(f.status);
    }
    if (have_result && !strcmp(f.status, "failed"))
        util_log("job %s %s: %s", cj->id, f.status, f.error_message ? f.error_message : "");
    else if (have_result)
        util_log("job %s %s: cost %.6g -> %.6g (%.2f %% lower), %llu iterations, %s, %.3f s",
                 cj->id, f.status, r.opt.initial_cost, r.final_cost,
                 r.opt.initial_cost > 0
                     ? 100.0 * (r.opt.initial_cost - r.final_cost) / r.opt.initial_cost
                     : 0.0,
                 (unsigned long long)r.opt.iterations,
                 r.opt.stop_reason ? r.opt.stop_reason : "none", busy);
    else
        util_log("job %s %s: %s", cj->id, f.status, f.error_message ? f.error_message : "");

    free(tail);
    free(rows);
    membuf_free(&res);
done:
    if (have_result)
        job_result_free(&r);
    mesh_free(&m);
    if (have_jp)
        jp_free(&jp);

    running_end(rs, k);
    pthread_mutex_lock(&s->qmu);
    pthread_cond_broadcast(&s->jdone);
    pthread_mutex_unlock(&s->qmu);
}

static void *worker_main(void *arg)
{
    worker_arg wa = *(worker_arg *)arg;
    free(arg);
    srv_t *s = wa.s;
    /* Workers run at a lower priority (--worker-nice, Linux per-thread nice)
     * so HTTP threads get a core at once when all workers are busy: status
     * queries stay fast under load; on an idle machine it changes nothing. */
    if (s->cfg.worker_nice > 0 &&
        setpriority(PRIO_PROCESS, (id_t)syscall(SYS_gettid), s->cfg.worker_nice) != 0)
        util_log("worker %u: setpriority failed (running at normal priority)", wa.k);
    /* This thread's connection (PostgreSQL opens one per thread) is made
     * here, so the first claim is timed as a claim, not as a connect. */
    if (s->st->ping(s) != 0)
        util_log("worker %u: the store is not reachable yet (claims will retry)", wa.k);
    while (!s->stopping) {
        pthread_mutex_lock(&s->qmu);
        uint64_t seen = s->qgen;
        pthread_mutex_unlock(&s->qmu);

        claimed_job cj;
        double t0 = util_mono();
        int got = s->st->claim(s, &cj);
        if (got >= 0)
            metrics_claim(util_mono() - t0);
        if (got == 1) {
            if (s->stopping) {
                s->st->unclaim(s, &cj);
                free(cj.params);
                break;
            }
            run_job(s, wa.k, &cj);
            free(cj.params);
            continue;
        }
        pthread_mutex_lock(&s->qmu);
        if (!s->stopping && s->qgen == seen) {
            struct timespec ts;
            clock_gettime(CLOCK_REALTIME, &ts);
            /* other daemons' submissions are seen by polling (store_ops.poll_s) */
            double wait_s = got < 0 ? 1.0 : s->st->poll_s;
            long long ns = (long long)ts.tv_nsec + (long long)(wait_s * 1e9);
            ts.tv_sec += (time_t)(ns / 1000000000LL);
            ts.tv_nsec = (long)(ns % 1000000000LL);
            pthread_cond_timedwait(&s->qcond, &s->qmu, &ts);
        }
        pthread_mutex_unlock(&s->qmu);
    }
    return NULL;
}

int worker_start(srv_t *s)
{
    s->worker_tids = calloc(s->cfg.workers, sizeof *s->worker_tids);
    if (!s->worker_tids)
        return -1;
    for (uint32_t k = 0; k < s->cfg.workers; k++) {
        worker_arg *wa = malloc(sizeof *wa);
        if (!wa)
            return -1;
        wa->s = s;
        wa->k = k;
        if (pthread_create(&s->worker_tids[k], NULL, worker_main, wa)) {
            free(wa);
            return -1;
        }
        s->nworkers_started++;
    }
    return 0;
}

void worker_notify(srv_t *s)
{
    pthread_mutex_lock(&s->qmu);
    s->qgen++;
    pthread_cond_signal(&s->qcond);
    pthread_mutex_unlock(&s->qmu);
}

void worker_stop(srv_t *s)
{
    s->stopping = 1;
    running_cancel_all(s->running, CANCEL_SHUTDOWN);
    pthread_mutex_lock(&s->qmu);
    pthread_cond_broadcast(&s->qcond);
    pthread_mutex_unlock(&s->qmu);
    for (uint32_t k = 0; k < s->nworkers_started; k++)
        pthread_join(s->worker_tids[k], NULL);
    s->nworkers_started = 0;
    free(s->worker_tids);
    s->worker_tids = NULL;
}

int worker_wait_final(srv_t *s, const char *id, double timeout_s)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    long long ns = (long long)ts.tv_nsec + (long long)(timeout_s * 1e9);
    ts.tv_sec += (time_t)(ns / 1000000000LL);
    ts.tv_nsec = (long)(ns % 1000000000LL);
    pthread_mutex_lock(&s->qmu);
    int rc = 0;
    for (;;) {
        if (!running_has(s->running, id)) {
            rc = 1;
            break;
        }
        if (pthread_cond_timedwait(&s->jdone, &s->qmu, &ts))
            break;
    }
    pthread_mutex_unlock(&s->qmu);
    return rc;
}
