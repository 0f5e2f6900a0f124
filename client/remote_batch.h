/* remote_batch.h - a server-side batch (POST /v1/batches) from the client:
 * submitting it with an Idempotency-Key (so a retry after a lost answer
 * creates nothing new), following its progress (counts, ETA) on stderr with
 * Ctrl-C handling, and printing its evaluation table. `bvhopt batch` uses it,
 * also to reattach to a batch by id (--resume). */
#ifndef BVHOPT_REMOTE_BATCH_H
#define BVHOPT_REMOTE_BATCH_H

#include <cJSON.h>

#include "remote.h"

/* 1 if id looks like a batch id (b_ + 20 base32 characters). */
int rbatch_id_ok(const char *id);

/* POST /v1/batches with body under a fresh random Idempotency-Key; a request
 * that got no answer (network) is sent again with the same key, up to 3
 * times (429 / 503 are retried by hc_request, --retries). *batch is the server's batch object (caller deletes). 0 or the
 * exit status after a message. */
int rbatch_submit(remote *r, const cJSON *body, cJSON **batch);

/* Polls GET /v1/batches/{id} until every member is final, drawing one
 * progress line on stderr (redrawn in place on a terminal; plain lines when
 * the counts change or every 5 s otherwise; nothing with quiet). Ctrl-C:
 * cancels the batch with cancel_on_interrupt, else asks on a terminal
 * (cancel / leave running / continue), else leaves it running; then prints
 * how to reattach and returns 130. *final (may be NULL) receives the last
 * batch object. 0 or an exit status. */
int rbatch_follow(remote *r, const char *id, int cancel_on_interrupt, int quiet,
                  cJSON **final);

enum { RB_TEXT = 0, RB_CSV, RB_JSON };

/* Prints the batch's table to stdout: the server's CSV or JSON as sent, or a
 * text table with a summary line. 0 or an exit status. */
int rbatch_print_table(remote *r, const char *id, int format);

#endif
