/* db.h - SQLite access: one connection per thread, prepared statements only.
 *
 * Every thread that touches the database (libmicrohttpd's pool threads, the
 * workers, main) gets its own connection on first use, kept in thread-local
 * storage and closed when the thread exits (or at db_shutdown). Connections
 * run in WAL mode (readers never block the writer), synchronous=NORMAL (a
 * commit survives a crash of the process - kill -9 - at any moment; only an
 * OS crash may lose the last commits, never consistency), busy_timeout 5 s,
 * foreign keys on. SQL text is always a constant; values are bound. */
#ifndef BVHOPTD_DB_H
#define BVHOPTD_DB_H

#include <sqlite3.h>

#include "srv.h"

/* The schema version this build creates and understands (PRAGMA user_version). */
extern const int db_schema_version;

typedef struct db_conn db_conn;

/* Opens the database at s->db_path, creates / migrates the schema. Call once,
 * from main, before any other thread uses the database. 0, -2 + message when
 * the schema version is newer than this build's, -1 + message otherwise. */
int db_init(srv_t *s, char *err, size_t errlen);

/* This thread's connection (opened on first use); NULL on failure. */
db_conn *db_get(srv_t *s);

/* The prepared statement for this constant SQL text (compiled once per
 * connection, cached by the text's address), reset and with bindings
 * cleared. NULL on failure (logged). Callers sqlite3_reset() it when done. */
sqlite3_stmt *db_prep(db_conn *c, const char *sql);

/* Transactions: db_begin takes the write lock up front (BEGIN IMMEDIATE). */
int db_begin(db_conn *c);
int db_commit(db_conn *c);
void db_rollback(db_conn *c);

/* The SQLite result code of this connection's last failure - a failed
 * BEGIN / COMMIT, or the statement error a rollback followed - and forgets
 * it; SQLITE_OK when none was recorded. For the HTTP status of a failure:
 * SQLITE_FULL (disk full) is not the same answer as SQLITE_BUSY. */
int db_take_failure(db_conn *c);

/* The raw handle (for sqlite3_errmsg, sqlite3_changes). */
sqlite3 *db_handle(db_conn *c);

/* Closes every connection still open (after all other threads stopped). */
void db_shutdown(void);

#endif
