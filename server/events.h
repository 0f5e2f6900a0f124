/* events.h - the registry of open Server-Sent Events streams
 * (GET /v1/jobs/{id}/events, routes_events.c): the cap on open streams and
 * a ticker thread that wakes the parked ones.
 *
 * A stream's reader (a libmicrohttpd content reader) that has nothing to
 * send parks its connection (MHD_suspend_connection: the connection leaves
 * the poll set, costs no CPU and no pool thread); every tick the ticker
 * resumes every parked connection, whose reader then looks in the store for
 * new rows and parks again. So a stream costs two small indexed queries per
 * tick on an HTTP thread, never blocks a thread, and never touches a worker.
 * Backpressure is libmicrohttpd's: a reader is only asked for bytes when the
 * socket can take them, and it reads the store only when its own buffer is
 * empty, so a slow client holds one page of rows at most.
 *
 * Locking: the hub mutex is taken by the reader (park) and by the ticker
 * (resume); the response's free callback never takes it (it marks the node
 * dead; the ticker unlinks and frees it), so no libmicrohttpd lock is ever
 * waited for while another thread holds it in the other order. */
#ifndef BVHOPTD_EVENTS_H
#define BVHOPTD_EVENTS_H

#include <microhttpd.h>

typedef struct events_hub events_hub;
typedef struct ev_stream ev_stream;

/* Starts the ticker (a tick every tick_s seconds). NULL on failure. */
events_hub *events_start(unsigned max_streams, double tick_s);

/* Shutdown, before MHD_stop_daemon: no stream parks any more, every parked
 * one is resumed (its reader then ends it); waits up to 2 s for them to
 * close and stops the ticker. */
void events_stop(events_hub *h);
/* After MHD_stop_daemon: frees the hub and what is left of its streams. */
void events_free(events_hub *h);

/* Registers a stream on connection c. NULL when max_streams are open
 * (*full = 1) or out of memory (*full = 0). */
ev_stream *events_open(events_hub *h, struct MHD_Connection *c, int *full);
/* From the response's free callback: the stream is gone. */
void events_close(ev_stream *st);

/* From the reader, which then returns 0: parks the connection until the
 * next tick. -1 (nothing parked) when the hub is stopping: end the stream. */
int events_park(ev_stream *st);
int events_stopping(const ev_stream *st);

/* Streams open now. */
unsigned events_count(events_hub *h);

#endif
