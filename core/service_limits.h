/* service_limits.h - constants the CLI, the daemon and the job parameter table
 * share, each written once: the largest exact JSON integer, the largest
 * render side, and the job states (schema/schema.sql's jobs.status CHECK and
 * schema/job.schema.json's status enum list the same names; a test compares). */
#ifndef BVH_SERVICE_LIMITS_H
#define BVH_SERVICE_LIMITS_H

/* 2^53 - 1: every integer up to this is exact in a JSON number (a double). */
#define JSON_MAX_INT 9007199254740991ull

/* Largest render width or height (pixels per side). */
#define RENDER_MAX_SIDE 16384

/* X(name, final): the job states in the order the API lists them; final
 * states never change again. */
#define JOB_STATES(X)        \
    X(queued, 0)             \
    X(running, 0)            \
    X(done, 1)               \
    X(failed, 1)             \
    X(cancelled, 1)          \
    X(interrupted, 1)

#include <stdio.h>
#include <string.h>

/* The i-th state's name (i in [0, JOB_STATE_COUNT)), else NULL. */
static inline const char *job_state_name(int i)
{
#define JOB_STATE_NAME_(n, f) #n,
    static const char *const names[] = {JOB_STATES(JOB_STATE_NAME_)};
#undef JOB_STATE_NAME_
    return i >= 0 && i < (int)(sizeof names / sizeof names[0]) ? names[i] : NULL;
}

#define JOB_STATE_ONE_(n, f) +1
enum { JOB_STATE_COUNT = 0 JOB_STATES(JOB_STATE_ONE_) };
#undef JOB_STATE_ONE_

/* 1 when s names a state (exact match). */
static inline int job_state_valid(const char *s)
{
    for (int i = 0; s && job_state_name(i); i++)
        if (!strcmp(s, job_state_name(i)))
            return 1;
    return 0;
}

/* The names joined by ", " into buf ("queued, running, ..."). */
static inline const char *job_state_list(char *buf, size_t len)
{
    size_t n = 0;
    buf[0] = 0;
    for (int i = 0; job_state_name(i) && n < len; i++) {
        int k = snprintf(buf + n, len - n, "%s%s", i ? ", " : "", job_state_name(i));
        if (k < 0)
            break;
        n += (size_t)k;
    }
    return buf;
}

/* 1 when s names a final state (done, failed, cancelled, interrupted). */
static inline int job_state_final(const char *s)
{
#define JOB_STATE_FINAL_(n, f) if (f && !strcmp(s, #n)) return 1;
    if (s) {
        JOB_STATES(JOB_STATE_FINAL_)
    }
#undef JOB_STATE_FINAL_
    return 0;
}

#endif
