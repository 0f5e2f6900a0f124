/* mhd_errors.h - the project's JSON error in place of libmicrohttpd's own
 * error answers.
 *
 * libmicrohttpd 0.9.75 answers some requests itself, before any handler
 * runs: 400 for a malformed request line, header line, Content-Length or
 * chunk, 413 for a Content-Length beyond 2^64, 414 / 431 for a target or
 * header block over the connection's memory, 505 for an HTTP version other
 * than 1.0 / 1.1. Its answers are HTML without a Content-Type, and for a bad
 * Content-Length the answer is malformed (the status line and headers are
 * sent twice). It has no option or callback to replace them; what it does
 * have is its error log, which it writes ("Error processing request (HTTP
 * response code is N ...)") on the connection's own thread just before it
 * builds that answer.
 *
 * So each pool thread keeps the list of its connections (from the
 * connection notifications) and whether each is between requests or inside
 * one. When the log line comes and the connection it is about can be told
 * for certain - the thread has one connection, or (a bad Content-Length,
 * found once the headers are complete) exactly one connection whose headers
 * are complete but whose handler has not run - and no answer is queued on
 * it yet, the JSON answer (status N, Content-Type, Content-Length,
 * Connection: close) is written to its socket and the socket's sending side
 * shut, so libmicrohttpd's own answer can no longer be sent and it closes
 * the connection. When it cannot be told for certain (several connections
 * on the thread, one of them busy), libmicrohttpd's answer goes out as it
 * is; server/README.md lists those cases. */
#ifndef BVHOPTD_MHD_ERRORS_H
#define BVHOPTD_MHD_ERRORS_H

#include <microhttpd.h>
#include <stdarg.h>

/* Connection notifications (MHD_OPTION_NOTIFY_CONNECTION), on its thread. */
void mhderr_conn_started(struct MHD_Connection *c);
void mhderr_conn_closed(struct MHD_Connection *c);
/* The access handler's first call for a request / the request's end. */
void mhderr_request_begun(struct MHD_Connection *c);
void mhderr_request_ended(struct MHD_Connection *c);

/* From the error logger: 1 when the message was libmicrohttpd's "Error
 * processing request" and the JSON answer was sent in its place, else 0.
 * ap is not consumed (the caller's copy stays usable). */
int mhderr_on_log(const char *fmt, va_list ap);

/* Answers sent in place of libmicrohttpd's (JSON) and left to it (HTML). */
void mhderr_counts(unsigned long *replaced, unsigned long *left);

#endif
