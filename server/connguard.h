/* connguard.h - protects the HTTP daemon from clients that hold connections
 * without using them: slow senders, idle crowds.
 *
 * libmicrohttpd's own timeout (--conn-timeout) is an idle timeout: a client
 * that sends one byte a second is never idle, so it could keep a connection
 * (and, with a few hundred of them, the whole connection limit) forever. The
 * guard tracks every connection (MHD_OPTION_NOTIFY_CONNECTION) and enforces:
 *
 *  - header deadline: a connection must deliver a request's complete headers
 *    within --conn-timeout seconds of being accepted or of its previous
 *    request's end (a keep-alive connection waiting that long was idle for
 *    that long anyway, which the idle timeout would close too);
 *  - body rate: while a request body arrives, each --conn-timeout window must
 *    bring at least GUARD_MIN_BODY_RATE bytes per second (1 KiB/s);
 *  - idle eviction: when the open connections come within 1/8 of
 *    --max-connections, the connection that has been waiting for a request
 *    the longest is closed, so a crowd of idle or slow connections cannot
 *    lock others out; connections inside a request are never evicted.
 *
 * A connection is closed with shutdown(2) on its socket (libmicrohttpd then
 * sees end-of-file and releases it the usual way); the registry lock is also
 * taken by the close notification, which libmicrohttpd sends before it
 * closes the descriptor, so a descriptor is never shut after its reuse.
 * A reaper thread checks the deadlines every GUARD_TICK_S. */
#ifndef BVHOPTD_CONNGUARD_H
#define BVHOPTD_CONNGUARD_H

#include <microhttpd.h>
#include <stddef.h>
#include <stdint.h>

#define GUARD_MIN_BODY_RATE 1024.0 /* bytes per second, averaged over a window */
#define GUARD_TICK_S 0.25

typedef struct connguard connguard;

/* Starts the reaper thread. timeout_s: --conn-timeout; max_conns:
 * --max-connections. NULL on failure. */
connguard *connguard_start(unsigned timeout_s, unsigned max_conns);

/* Stops the reaper and frees the guard; call after MHD_stop_daemon. */
void connguard_stop(connguard *g);

/* The MHD_OPTION_NOTIFY_CONNECTION callback (cls = the guard). */
void connguard_notify(void *cls, struct MHD_Connection *c, void **socket_context,
                      enum MHD_ConnectionNotificationCode code);

/* From the access handler: the headers of a request arrived (body follows
 * or not), body bytes arrived, the request was answered; and from the
 * completion callback: the request ended (the connection waits again). */
void connguard_request_begin(connguard *g, struct MHD_Connection *c);
void connguard_body(connguard *g, struct MHD_Connection *c, size_t n);
void connguard_answered(connguard *g, struct MHD_Connection *c);
void connguard_request_end(connguard *g, struct MHD_Connection *c);

/* Connections closed by the guard so far, by reason (for tests and logs). */
typedef struct connguard_stats {
    uint64_t header_deadline, slow_body, evicted;
    unsigned open;
} connguard_stats;
void connguard_get_stats(connguard *g, connguard_stats *st);

#endif
