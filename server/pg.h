/* pg.h - PostgreSQL access for the PostgreSQL back end (store_pg*.c): one
 * libpq connection per thread, parameterized statements only, failures
 * classified for the HTTP answer, reconnection with backoff.
 *
 * Every thread that touches the database gets its own connection on first
 * use (thread-local, closed at thread exit or pg_shutdown). A connection
 * that broke (server restarted, network gone) is reopened on the next use,
 * but not more often than its backoff allows (0.1 s doubling to 2 s, or to a
 * quarter of --lease-seconds when that is shorter), so a dead server costs
 * no more than a failed connect every 2 s per thread;
 * meanwhile pg_get returns NULL and the caller answers 503. SQL text is
 * always a constant; values are sent as parameters. The password of the URI
 * never appears in a message (pg_scrub). */
#ifndef BVHOPTD_PG_H
#define BVHOPTD_PG_H

#include <libpq-fe.h>
#include <stddef.h>

#include "srv.h"

/* The database's clock in ms since the epoch, as an SQL expression. */
#define PG_NOW_MS "(extract(epoch from clock_timestamp()) * 1000)::bigint"

typedef struct pg_conn pg_conn;

/* Checks the URI (postgresql:// or postgres://), connects, creates or
 * migrates the schema (one transaction under an advisory lock, so daemons
 * starting together migrate once), refusing a newer schema version. 0; -2
 * with a message (URI wrong, server unreachable, authentication, schema
 * version); -1 otherwise. */
int pg_init(srv_t *s, char *err, size_t errlen);

/* This thread's connection, (re)opened as needed; NULL when the server
 * cannot be reached now (recorded as an SF_UNAVAILABLE failure). */
pg_conn *pg_get(srv_t *s);
PGconn *pg_handle(pg_conn *c);

/* Runs sql with n text parameters (vals[i] NULL = SQL NULL; lens / fmts may
 * be NULL for all-text; fmts[i] = 1 marks a binary parameter of lens[i]
 * bytes); binary = 1 asks for binary results. Returns the result of a
 * statement that succeeded (PGRES_COMMAND_OK or PGRES_TUPLES_OK; caller
 * PQclear()s it), else NULL with the failure recorded and logged. */
PGresult *pg_exec(pg_conn *c, const char *sql, int n, const char *const *vals, const int *lens,
                  const int *fmts, int binary);
/* pg_exec for a statement whose result is not needed: rows affected, or -1. */
long pg_cmd(pg_conn *c, const char *sql, int n, const char *const *vals);

/* One row's first column as an integer: 1 with *out, 0 when there is no row
 * (*out = 0), -1 on failure (as pg_exec). */
int pg_one_i64(pg_conn *c, const char *sql, int n, const char *const *vals, long long *out);

/* Column readers of a text-format result: the value (NULL for SQL NULL), as
 * an integer or a double (0 for NULL), copied into dst of len bytes ("" for
 * NULL, cut to fit), or a malloc'd copy (NULL for NULL or out of memory). */
const char *pg_col(const PGresult *r, int row, int col);
long long pg_col_i64(const PGresult *r, int row, int col);
double pg_col_f64(const PGresult *r, int row, int col);
void pg_col_copy(char *dst, size_t len, const PGresult *r, int row, int col);
char *pg_col_dup(const PGresult *r, int row, int col);

/* Formats v as decimal text for a parameter (buf >= 24). */
const char *pg_i64(char *buf, long long v);

int pg_begin(pg_conn *c);
int pg_commit(pg_conn *c);
/* Rolls back if a transaction is open (keeps the recorded failure). */
void pg_rollback(pg_conn *c);

/* The kind (SF_* of store.h) of this thread's last failure and a short
 * reason; forgets it. SF_NONE when there was none. */
int pg_take_failure(char *msg, size_t len);
/* Records a failure that is not a statement's (e.g. out of memory). */
void pg_fail(int kind, const char *msg);

/* Copies msg to out with every occurrence of the URI's password replaced by
 * "***" (also applied to every logged message). */
void pg_scrub(const char *msg, char *out, size_t len);

/* Closes every connection still open (after all other threads stopped). */
void pg_shutdown(void);

#endif
