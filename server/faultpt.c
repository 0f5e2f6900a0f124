/* faultpt.c - BVHOPTD_CRASH_AT crash points (see faultpt.h). The armed point
 * is process-wide state set once before the threads start; the pass counter
 * is atomic. */
#include "faultpt.h"

#include <signal.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "util.h"

static const char *const NAMES[] = {"upload_chunk",   "mesh_renamed",   "mesh_committed",
                                    "job_committed",  "job_claimed",    "history_tx",
                                    "result_written", "result_renamed", "finish_tx",
                                    "job_finished",   NULL};

static atomic_int armed; /* 1 when a point is armed */
static char armed_name[32];
static long armed_count;
static atomic_long passes;

int faultpt_init(void)
{
    const char *v = getenv("BVHOPTD_CRASH_AT");
    if (!v || !*v)
        return 0;
    const char *colon = strchr(v, ':');
    size_t n = colon ? (size_t)(colon - v) : strlen(v);
    long count = 1;
    if (colon) {
        char *end;
        count = strtol(colon + 1, &end, 10);
        if (*end || count < 1) {
            fprintf(stderr, "bvhoptd: BVHOPTD_CRASH_AT=%s: count must be an integer >= 1\n", v);
            return -1;
        }
    }
    int k = 0;
    while (NAMES[k] && (strlen(NAMES[k]) != n || strncmp(NAMES[k], v, n)))
        k++;
    if (!NAMES[k]) {
        fprintf(stderr, "bvhoptd: BVHOPTD_CRASH_AT=%s: unknown crash point\n", v);
        return -1;
    }
    snprintf(armed_name, sizeof armed_name, "%s", NAMES[k]);
    armed_count = count;
    atomic_store(&armed, 1);
    util_log("fault injection: SIGKILL at pass %ld of crash point %s", count, armed_name);
    return 0;
}

void faultpt(const char *name)
{
    if (!atomic_load_explicit(&armed, memory_order_relaxed) || strcmp(name, armed_name))
        return;
    if (atomic_fetch_add(&passes, 1) + 1 == armed_count) {
        util_log("fault injection: crash point %s reached: SIGKILL", armed_name);
        kill(getpid(), SIGKILL);
        for (;;)
            pause();
    }
}
