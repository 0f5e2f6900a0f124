/* db.c - per-thread SQLite connections, the statement cache, migrations
 * (see db.h). */
#include "db.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "schema_sql.h"
#include "tconn.h"
#include "util.h"

#define STMT_CACHE 64 /* power of two, larger than the number of distinct statements */

struct db_conn {
    tconn link; /* first: the tconn is the connection */
    sqlite3 *db;
    struct {
        const char *sql;
        sqlite3_stmt *st;
    } cache[STMT_CACHE];
    int last_fail; /* see db_take_failure */
};

const int db_schema_version = 2;

static char g_path[SRV_PATH_MAX];

static void conn_close(db_conn *c)
{
    for (int i = 0; i < STMT_CACHE; i++)
        if (c->cache[i].st)
            sqlite3_finalize(c->cache[i].st);
    if (sqlite3_close(c->db) != SQLITE_OK)
        util_log("db: close: %s", sqlite3_errmsg(c->db));
    free(c);
}

static void link_close(tconn *t) { conn_close((db_conn *)t); }

/* the open connections, one per thread */
static tconn_set g_conns = TCONN_SET(link_close);

static int exec(sqlite3 *db, const char *sql, char *err, size_t errlen)
{
    char *msg = NULL;
    if (sqlite3_exec(db, sql, NULL, NULL, &msg) != SQLITE_OK) {
        snprintf(err, errlen, "%s", msg ? msg : sqlite3_errmsg(db));
        sqlite3_free(msg);
        return -1;
    }
    return 0;
}

static db_conn *conn_open(char *err, size_t errlen)
{
    db_conn *c = calloc(1, sizeof *c);
    if (!c) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    int rc = sqlite3_open_v2(g_path, &c->db,
                             SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX,
                             NULL);
    if (rc != SQLITE_OK) {
        snprintf(err, errlen, "%.300s: %s", g_path, c->db ? sqlite3_errmsg(c->db) : "cannot open");
        sqlite3_close(c->db);
        free(c);
        return NULL;
    }
    sqlite3_busy_timeout(c->db, 5000);
    if (exec(c->db,
             "PRAGMA journal_mode=WAL; PRAGMA synchronous=NORMAL; PRAGMA foreign_keys=ON;",
             err, errlen)) {
        sqlite3_close(c->db);
        free(c);
        return NULL;
    }
    return c;
}

db_conn *db_get(srv_t *s)
{
    (void)s;
    db_conn *c = (db_conn *)tconn_mine(&g_conns);
    if (c)
        return c;
    char err[512];
    c = conn_open(err, sizeof err);
    if (!c) {
        util_log("db: %s", err);
        return NULL;
    }
    if (tconn_adopt(&g_conns, &c->link)) {
        util_log("db: no thread-local storage for a connection");
        conn_close(c);
        return NULL;
    }
    return c;
}

static int user_version(sqlite3 *db)
{
    sqlite3_stmt *st;
    int v = -1;
    if (sqlite3_prepare_v2(db, "PRAGMA user_version", -1, &st, NULL) == SQLITE_OK) {
        if (sqlite3_step(st) == SQLITE_ROW)
            v = sqlite3_column_int(st, 0);
        sqlite3_finalize(st);
    }
    return v;
}

int db_init(srv_t *s, char *err, size_t errlen)
{
    snprintf(g_path, sizeof g_path, "%s", s->db_path);
    db_conn *c = db_get(s);
    if (!c) {
        snprintf(err, errlen, "cannot open the database %s", s->db_path);
        return -1;
    }
    if (exec(c->db, "BEGIN IMMEDIATE", err, errlen))
        return -1;
    int v = user_version(c->db);
    if (v < 0 || v > srv_nmigrations) {
        char e2[64];
        exec(c->db, "ROLLBACK", e2, sizeof e2);
        if (v < 0)
            snprintf(err, errlen, "%.300s: cannot read the schema version", s->db_path);
        else
            snprintf(err, errlen,
                     "%.300s: the database has schema version %d, this bvhoptd needs version %d "
                     "(it was written by a newer bvhoptd); refusing to start",
                     s->db_path, v, srv_nmigrations);
        return -2;
    }
    for (int k = v; k < srv_nmigrations; k++) {
        char ver[64];
        snprintf(ver, sizeof ver, "PRAGMA user_version = %d", k + 1);
        if (exec(c->db, srv_migrations[k], err, errlen) || exec(c->db, ver, err, errlen)) {
            char e2[8];
            exec(c->db, "ROLLBACK", e2, sizeof e2);
            return -1;
        }
        util_log("db: migrated %s to schema version %d", s->db_path, k + 1);
    }
    if (exec(c->db, "COMMIT", err, errlen))
        return -1;
    return 0;
}

sqlite3_stmt *db_prep(db_conn *c, const char *sql)
{
    uintptr_t h = (uintptr_t)sql;
    h ^= h >> 7;
    unsigned i = (unsigned)(h * 2654435761u) & (STMT_CACHE - 1);
    for (unsigned probe = 0; probe < STMT_CACHE; probe++, i = (i + 1) & (STMT_CACHE - 1)) {
        if (c->cache[i].sql == sql) {
            sqlite3_stmt *st = c->cache[i].st;
            sqlite3_reset(st);
            sqlite3_clear_bindings(st);
            return st;
        }
        if (!c->cache[i].sql) {
            sqlite3_stmt *st;
            if (sqlite3_prepare_v3(c->db, sql, -1, SQLITE_PREPARE_PERSISTENT, &st, NULL) !=
                SQLITE_OK) {
                util_log("db: prepare: %s: %.80s", sqlite3_errmsg(c->db), sql);
                return NULL;
            }
            c->cache[i].sql = sql;
            c->cache[i].st = st;
            return st;
        }
    }
    util_log("db: statement cache full");
    return NULL;
}

sqlite3_stmt *db_bind(db_conn *c, const char *sql, const db_val *v, int n)
{
    sqlite3_stmt *st = db_prep(c, sql);
    for (int i = 0; st && i < n; i++) {
        if (v[i].kind == DB_V_INT)
            sqlite3_bind_int64(st, i + 1, v[i].i);
        else if (v[i].kind == DB_V_REAL)
            sqlite3_bind_double(st, i + 1, v[i].d);
        else if (v[i].text)
            sqlite3_bind_text(st, i + 1, v[i].text, -1, SQLITE_TRANSIENT);
        else
            sqlite3_bind_null(st, i + 1);
    }
    return st;
}

int db_exec(db_conn *c, const char *sql, const db_val *v, int n)
{
    sqlite3_stmt *st = db_bind(c, sql, v, n);
    if (!st)
        return -1;
    int rc = sqlite3_step(st);
    sqlite3_reset(st);
    return rc == SQLITE_DONE ? 0 : -1;
}

int db_row(db_conn *c, const char *sql, const db_val *v, int n, sqlite3_stmt **st)
{
    if (!(*st = db_bind(c, sql, v, n)))
        return -1;
    int rc = sqlite3_step(*st);
    if (rc == SQLITE_ROW)
        return 1;
    sqlite3_reset(*st);
    return rc == SQLITE_DONE ? 0 : -1;
}

int db_int(db_conn *c, const char *sql, const db_val *v, int n, int64_t *out)
{
    sqlite3_stmt *st;
    int rc = db_row(c, sql, v, n, &st);
    *out = 0;
    if (rc == 1) {
        *out = sqlite3_column_int64(st, 0);
        sqlite3_reset(st);
    }
    return rc;
}

char *db_col_dup(sqlite3_stmt *st, int col)
{
    const unsigned char *t = sqlite3_column_text(st, col);
    return t ? strdup((const char *)t) : NULL;
}

void db_col_copy(char *dst, size_t len, sqlite3_stmt *st, int col)
{
    const unsigned char *t = sqlite3_column_text(st, col);
    snprintf(dst, len, "%s", t ? (const char *)t : "");
}

static const char SQL_BEGIN[] = "BEGIN IMMEDIATE";
static const char SQL_COMMIT[] = "COMMIT";
static const char SQL_ROLLBACK[] = "ROLLBACK";

static int step_done(db_conn *c, const char *sql)
{
    sqlite3_stmt *st = db_prep(c, sql);
    if (!st)
        return -1;
    int rc = sqlite3_step(st);
    sqlite3_reset(st);
    if (rc != SQLITE_DONE) {
        c->last_fail = sqlite3_extended_errcode(c->db);
        util_log("db: %s: %s", sql, sqlite3_errmsg(c->db));
        return -1;
    }
    return 0;
}

int db_begin(db_conn *c) { return step_done(c, SQL_BEGIN); }
int db_commit(db_conn *c) { return step_done(c, SQL_COMMIT); }
void db_rollback(db_conn *c)
{
    /* the statement that made the caller give up was the last call: keep its code */
    int rc = sqlite3_errcode(c->db);
    if (rc != SQLITE_OK && rc != SQLITE_ROW && rc != SQLITE_DONE)
        c->last_fail = sqlite3_extended_errcode(c->db);
    if (!sqlite3_get_autocommit(c->db)) {
        int keep = c->last_fail;
        step_done(c, SQL_ROLLBACK);
        c->last_fail = keep;
    }
}

int db_take_failure(db_conn *c)
{
    int rc = c->last_fail;
    c->last_fail = SQLITE_OK;
    if (rc == SQLITE_OK) {
        int now = sqlite3_errcode(c->db);
        if (now != SQLITE_ROW && now != SQLITE_DONE)
            rc = sqlite3_extended_errcode(c->db);
    }
    return rc;
}

sqlite3 *db_handle(db_conn *c) { return c->db; }

void db_shutdown(void) { tconn_close_all(&g_conns); }
