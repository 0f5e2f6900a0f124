/* running.c - live progress, buffered history and cancel flags of running
 * jobs (see running.h). */
#include "running.h"

#include <stdlib.h>
#include <string.h>

#define FLUSH_ROWS 512
#define FLUSH_SECONDS 0.25

int running_init(running_set *rs, uint32_t n)
{
    memset(rs, 0, sizeof *rs);
    rs->slots = calloc(n ? n : 1, sizeof *rs->slots);
    if (!rs->slots)
        return -1;
    rs->n = n;
    for (uint32_t k = 0; k < n; k++)
        atomic_init(&rs->slots[k].cancel, 0);
    pthread_mutex_init(&rs->mu, NULL);
    return 0;
}

void running_free(running_set *rs)
{
    if (!rs->slots)
        return;
    for (uint32_t k = 0; k < rs->n; k++)
        free(rs->slots[k].buf);
    free(rs->slots);
    pthread_mutex_destroy(&rs->mu);
    rs->slots = NULL;
}

void running_begin(running_set *rs, uint32_t k, const char *id, int64_t seq, int attempt)
{
    pthread_mutex_lock(&rs->mu);
    run_slot *s = &rs->slots[k];
    s->used = 1;
    memcpy(s->id, id, ID_BUF);
    s->seq = seq;
    s->attempt = attempt;
    s->renewed = util_mono();
    atomic_store(&s->cancel, 0);
    s->cancel_reason = CANCEL_NONE;
    s->has_last = 0;
    s->nbuf = 0;
    s->flushed_upto = 0;
    s->last_flush = util_mono();
    pthread_mutex_unlock(&rs->mu);
}

void running_end(running_set *rs, uint32_t k)
{
    pthread_mutex_lock(&rs->mu);
    rs->slots[k].used = 0;
    rs->slots[k].id[0] = 0;
    rs->slots[k].nbuf = 0;
    pthread_mutex_unlock(&rs->mu);
}

int running_progress(running_set *rs, uint32_t k, const opt_progress *p)
{
    pthread_mutex_lock(&rs->mu);
    run_slot *s = &rs->slots[k];
    s->last = *p;
    s->has_last = 1;
    if (s->nbuf == s->capbuf) {
        size_t cap = s->capbuf ? 2 * s->capbuf : FLUSH_ROWS;
        opt_progress *nb = realloc(s->buf, cap * sizeof *nb);
        if (nb) {
            s->buf = nb;
            s->capbuf = cap;
        }
    }
    if (s->nbuf < s->capbuf)
        s->buf[s->nbuf++] = *p;
    int flush = s->nbuf >= FLUSH_ROWS || util_mono() - s->last_flush >= FLUSH_SECONDS;
    pthread_mutex_unlock(&rs->mu);
    return flush;
}

void running_take_rows(running_set *rs, uint32_t k, opt_progress **rows, size_t *n)
{
    pthread_mutex_lock(&rs->mu);
    run_slot *s = &rs->slots[k];
    *n = s->nbuf;
    *rows = NULL;
    if (s->nbuf) {
        *rows = malloc(s->nbuf * sizeof **rows);
        if (*rows)
            memcpy(*rows, s->buf, s->nbuf * sizeof **rows);
        else
            *n = 0;
    }
    if (*rows)
        s->nbuf = 0;
    s->last_flush = util_mono();
    pthread_mutex_unlock(&rs->mu);
}

void running_return_rows(running_set *rs, uint32_t k, opt_progress *rows, size_t n)
{
    pthread_mutex_lock(&rs->mu);
    run_slot *s = &rs->slots[k];
    size_t need = s->nbuf + n;
    if (need > s->capbuf) {
        opt_progress *nb = realloc(s->buf, need * sizeof *nb);
        if (nb) {
            s->buf = nb;
            s->capbuf = need;
        }
    }
    if (need <= s->capbuf) {
        memmove(s->buf + n, s->buf, s->nbuf * sizeof *s->buf);
        memcpy(s->buf, rows, n * sizeof *rows);
        s->nbuf = need;
    }
    pthread_mutex_unlock(&rs->mu);
    free(rows);
}

void running_mark_flushed(running_set *rs, uint32_t k, uint64_t upto)
{
    pthread_mutex_lock(&rs->mu);
    if (upto > rs->slots[k].flushed_upto)
        rs->slots[k].flushed_upto = upto;
    pthread_mutex_unlock(&rs->mu);
}

uint64_t running_flushed_upto(running_set *rs, uint32_t k)
{
    pthread_mutex_lock(&rs->mu);
    uint64_t u = rs->slots[k].flushed_upto;
    pthread_mutex_unlock(&rs->mu);
    return u;
}

int running_get_progress(running_set *rs, const char *id, opt_progress *p)
{
    int found = 0;
    pthread_mutex_lock(&rs->mu);
    for (uint32_t k = 0; k < rs->n; k++) {
        run_slot *s = &rs->slots[k];
        if (s->used && s->has_last && !strcmp(s->id, id)) {
            *p = s->last;
            found = 1;
            break;
        }
    }
    pthread_mutex_unlock(&rs->mu);
    return found;
}

int running_has(running_set *rs, const char *id)
{
    int found = 0;
    pthread_mutex_lock(&rs->mu);
    for (uint32_t k = 0; k < rs->n; k++)
        if (rs->slots[k].used && !strcmp(rs->slots[k].id, id))
            found = 1;
    pthread_mutex_unlock(&rs->mu);
    return found;
}

static void cancel_locked(run_slot *s, int reason)
{
    if (s->cancel_reason == CANCEL_NONE)
        s->cancel_reason = reason;
    atomic_store(&s->cancel, 1);
}

int running_cancel(running_set *rs, const char *id, int reason)
{
    int found = 0;
    pthread_mutex_lock(&rs->mu);
    for (uint32_t k = 0; k < rs->n; k++) {
        run_slot *s = &rs->slots[k];
        if (s->used && !strcmp(s->id, id)) {
            cancel_locked(s, reason);
            found = 1;
        }
    }
    pthread_mutex_unlock(&rs->mu);
    return found;
}

void running_cancel_all(running_set *rs, int reason)
{
    pthread_mutex_lock(&rs->mu);
    for (uint32_t k = 0; k < rs->n; k++)
        if (rs->slots[k].used)
            cancel_locked(&rs->slots[k], reason);
    pthread_mutex_unlock(&rs->mu);
}

void running_cancel_slot(running_set *rs, uint32_t k, int reason)
{
    pthread_mutex_lock(&rs->mu);
    cancel_locked(&rs->slots[k], reason);
    pthread_mutex_unlock(&rs->mu);
}

int running_cancel_reason(running_set *rs, uint32_t k)
{
    pthread_mutex_lock(&rs->mu);
    int r = rs->slots[k].cancel_reason;
    pthread_mutex_unlock(&rs->mu);
    return r;
}

uint32_t running_busy(running_set *rs)
{
    uint32_t n = 0;
    pthread_mutex_lock(&rs->mu);
    for (uint32_t k = 0; k < rs->n; k++)
        n += rs->slots[k].used != 0;
    pthread_mutex_unlock(&rs->mu);
    return n;
}

int running_lease(running_set *rs, uint32_t k, char id[ID_BUF], int64_t *seq, int *attempt,
                  double *renewed)
{
    pthread_mutex_lock(&rs->mu);
    run_slot *s = &rs->slots[k];
    int used = s->used;
    if (used) {
        memcpy(id, s->id, ID_BUF);
        *seq = s->seq;
        *attempt = s->attempt;
        *renewed = s->renewed;
    }
    pthread_mutex_unlock(&rs->mu);
    return used;
}

void running_renewed(running_set *rs, uint32_t k, int64_t seq, int attempt, double when)
{
    pthread_mutex_lock(&rs->mu);
    run_slot *s = &rs->slots[k];
    if (s->used && s->seq == seq && s->attempt == attempt && when > s->renewed)
        s->renewed = when;
    pthread_mutex_unlock(&rs->mu);
}

void running_cancel_lease(running_set *rs, uint32_t k, int64_t seq, int attempt, int reason)
{
    pthread_mutex_lock(&rs->mu);
    run_slot *s = &rs->slots[k];
    if (s->used && s->seq == seq && s->attempt == attempt)
        cancel_locked(s, reason);
    pthread_mutex_unlock(&rs->mu);
}
