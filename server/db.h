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
#include <stdint.h>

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

/* A value for a statement's parameter: DB_TEXT(s) (copied; a NULL s binds
 * NULL), DB_INT(v), DB_REAL(v). */
typedef struct db_val {
    enum { DB_V_TEXT, DB_V_INT, DB_V_REAL } kind;
    const char *text;
    int64_t i;
    double d;
} db_val;
#define DB_TEXT(s) ((db_val){DB_V_TEXT, (s), 0, 0})
#define DB_INT(v) ((db_val){DB_V_INT, NULL, (int64_t)(v), 0})
#define DB_REAL(v) ((db_val){DB_V_REAL, NULL, 0, (double)(v)})
/* The two arguments (values, count) of db_bind, db_exec, db_row and db_int
 * for the values given: DB_VALS(DB_INT(seq), DB_TEXT(id)). No values: NULL, 0. */
#define DB_VALS(...)                                                                               \
    ((const db_val[]){__VA_ARGS__}),                                                               \
        ((int)(sizeof((const db_val[]){__VA_ARGS__}) / sizeof(db_val)))

/* db_prep with the n values bound to ?1 .. ?n in order. NULL on failure. */
sqlite3_stmt *db_bind(db_conn *c, const char *sql, const db_val *v, int n);

/* Runs a statement that returns no rows (INSERT, UPDATE, DELETE) with the
 * values bound, and resets it: 0 when it ran to the end, -1 on failure.
 * sqlite3_changes(db_handle(c)) then tells the rows it changed. */
int db_exec(db_conn *c, const char *sql, const db_val *v, int n);

/* Binds the values and steps once: 1 with *st on the first row (read its
 * columns, then sqlite3_reset(*st)), 0 when there is no row, -1 on failure
 * (both reset). */
int db_row(db_conn *c, const char *sql, const db_val *v, int n, sqlite3_stmt **st);

/* The first row's first column as an integer: 1 with *out, 0 no row (*out
 * = 0), -1 on failure. */
int db_int(db_conn *c, const char *sql, const db_val *v, int n, int64_t *out);

/* A text column: a malloc'd copy (NULL when NULL or out of memory), or
 * copied into dst of len bytes ("" when NULL, cut to fit). */
char *db_col_dup(sqlite3_stmt *st, int col);
void db_col_copy(char *dst, size_t len, sqlite3_stmt *st, int col);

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
