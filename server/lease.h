/* lease.h - the lease keeper: one thread per daemon that renews the lease of
 * every job this daemon's workers run (the heartbeat), passes on a cancel
 * requested through any daemon, and expires the leases of dead daemons.
 *
 * Every LEASE_BEAT_S it renews each running job's lease for --lease-seconds
 * (renewal also returns the job's cancel flag, so a DELETE sent to another
 * daemon stops the job here within about LEASE_BEAT_S plus one batch). A
 * renewal that finds the lease gone (expired and taken over) cancels the run
 * with CANCEL_LEASE: it stores nothing. When renewals fail (the database is
 * unreachable) the job keeps running; once its lease has gone unrenewed for
 * --lease-seconds it may be re-queued elsewhere, so the run is cancelled the
 * same way. Every LEASE_EXPIRE_S it applies the expiry rule of store.h to
 * every job whose lease ended (any daemon's). */
#ifndef BVHOPTD_LEASE_H
#define BVHOPTD_LEASE_H

#include "srv.h"

#define LEASE_BEAT_S 0.4
#define LEASE_EXPIRE_S 1.0

/* Starts the thread. 0 or -1. */
int lease_start(srv_t *s);
/* Stops and joins it (after the workers stopped). */
void lease_stop(srv_t *s);

#endif
