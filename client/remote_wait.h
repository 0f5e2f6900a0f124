/* remote_wait.h - following submitted jobs to their end (submit --wait,
 * batch): polling, the progress display on stderr (a live area redrawn in
 * place on a terminal: per job a bar for the time / iteration budget, the
 * iteration, the current cost and the reduction so far; plain periodic lines
 * otherwise), a line per finished job, and Ctrl-C (ask whether to cancel the
 * unfinished jobs, or cancel them at once with --cancel-on-interrupt). */
#ifndef BVHOPT_REMOTE_WAIT_H
#define BVHOPT_REMOTE_WAIT_H

#include <cJSON.h>

#include "remote.h"

typedef struct rjob {
    char id[32];          /* "" until submitted */
    char label[256];      /* what the display calls it (the mesh file) */
    cJSON *job;           /* last job object the server sent (owned) */
    double initial_cost;  /* cost at iteration 0, NAN until known */
    int final;            /* reached done / failed / cancelled / interrupted */
    int logged;           /* the "finished" line was printed */
    char last_status[16]; /* status at the last plain line (non-terminal display) */
    double t_submit, t_final, t_line; /* remote_now() at submit, at the end, last plain line */
} rjob;

typedef struct rwatch {
    remote *r;
    int tty;                 /* live display (stderr is a terminal) */
    int quiet;               /* no progress output at all */
    int cancel_on_interrupt; /* Ctrl-C cancels without asking */
    int live_lines;          /* lines of the live area on screen */
    double delay;            /* current poll interval, s */
    int failures;            /* consecutive failed polls */
} rwatch;

/* Starts watching: installs the SIGINT handler (restored by rwatch_end). */
void rwatch_begin(rwatch *w, remote *r, int cancel_on_interrupt, int quiet);
void rwatch_end(rwatch *w);

/* An empty entry for a job about label (initial_cost NAN). */
void rjob_init(rjob *j, const char *label);
/* Stores the latest job object (takes ownership of job). */
void rjob_set(rjob *j, cJSON *job);
void rjob_free(rjob *j);
const char *rjob_status(const rjob *j);  /* "" when unknown */
int rjob_done(const rjob *j);            /* finished with status done */

/* Polls each submitted, unfinished job once. 0, or an exit status after a
 * message when the server stays unreachable or answers an error. */
int rwatch_poll(rwatch *w, rjob *jobs, size_t n);

/* Updates the display; header is an extra first line of the live area
 * (batch counters) or NULL. */
void rwatch_draw(rwatch *w, rjob *jobs, size_t n, const char *header);

/* Removes the live area from the screen (before other output). */
void rwatch_clear(rwatch *w);

/* Sleeps until the next poll (cut short by Ctrl-C); the interval grows
 * from 0.1 s to 1 s. */
void rwatch_sleep(rwatch *w);

/* After Ctrl-C: asks on the terminal whether to cancel the unfinished jobs
 * (or cancels them with cancel_on_interrupt; leaves them running without a
 * terminal). Returns 0 to keep waiting (no Ctrl-C, or the user chose to
 * continue), else 130 once the jobs were cancelled or left running. */
int rwatch_interrupted(rwatch *w, rjob *jobs, size_t n);

/* The one-line summary of a finished job ("done: cost A -> B (-x %), ...")
 * into buf. */
void rjob_summary(const rjob *j, char *buf, size_t len);

#endif
