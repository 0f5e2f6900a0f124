/* pg.c - per-thread PostgreSQL connections, failure classes, reconnection
 * with backoff, the schema migrations (see pg.h). */
#include "pg.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "schema_sql.h"
#include "store.h"
#include "tconn.h"
#include "util.h"

#define BACKOFF_MIN_S 0.1
#define BACKOFF_MAX_S 2.0
#define SCHEMA_LOCK_KEY "727274140" /* pg_advisory_xact_lock key of the migrations */

struct pg_conn {
    tconn link; /* first: the tconn is the connection */
    PGconn *db;
    double next_try; /* util_mono() before which no reconnect is tried */
    double backoff;
};

/* Set once by pg_init before other threads start, read-only afterwards. */
static char g_uri[1024];
static char g_password[256];


/* The thread's last failure. */
static _Thread_local int t_fail;
static _Thread_local char t_fail_msg[200];

void pg_scrub(const char *msg, char *out, size_t len)
{
    if (!len)
        return;
    size_t n = 0, pl = strlen(g_password);
    while (*msg && n + 1 < len) {
        if (pl && !strncmp(msg, g_password, pl)) {
            for (const char *m = "***"; *m && n + 1 < len; m++)
                out[n++] = *m;
            msg += pl;
            continue;
        }
        out[n++] = *msg == '\n' ? ' ' : *msg;
        msg++;
    }
    while (n > 0 && out[n - 1] == ' ')
        n--;
    out[n] = 0;
}

void pg_fail(int kind, const char *msg)
{
    t_fail = kind;
    pg_scrub(msg, t_fail_msg, sizeof t_fail_msg);
}

int pg_take_failure(char *msg, size_t len)
{
    int k = t_fail;
    snprintf(msg, len, "%s", k ? t_fail_msg : "");
    t_fail = SF_NONE;
    t_fail_msg[0] = 0;
    return k;
}

/* SF_* of a failed result (SQLSTATE classes), or of a broken connection. */
static int classify(PGconn *db, const PGresult *r)
{
    if (PQstatus(db) != CONNECTION_OK)
        return SF_UNAVAILABLE;
    const char *st = r ? PQresultErrorField(r, PG_DIAG_SQLSTATE) : NULL;
    if (!st)
        return SF_UNAVAILABLE; /* no server answer at all */
    if (!strncmp(st, "08", 2) || !strncmp(st, "57P", 3))
        return SF_UNAVAILABLE; /* connection exception, admin shutdown, cannot connect now */
    if (!strcmp(st, "53100"))
        return SF_FULL; /* disk_full */
    if (!strncmp(st, "53", 2) || !strcmp(st, "40001") || !strcmp(st, "40P01") ||
        !strcmp(st, "55P03"))
        return SF_BUSY; /* resources, serialization, deadlock, lock not available */
    if (!strncmp(st, "58", 2) || !strcmp(st, "25006"))
        return SF_IO; /* system error, read-only transaction */
    return SF_OTHER;
}

static void conn_close(tconn *t)
{
    pg_conn *c = (pg_conn *)t;
    if (c->db)
        PQfinish(c->db);
    free(c);
}

/* the open connections, one per thread */
static tconn_set g_conns = TCONN_SET(conn_close);

static void notice_quiet(void *arg, const char *msg)
{
    (void)arg;
    (void)msg; /* NOTICEs ("relation already exists, skipping") are not errors */
}

/* Every connection, new or reset: NOTICEs kept quiet, and large values
 * (blob chunks, results) TOAST-compressed with lz4 where the server has it.
 * Measured (24 jobs of the 20k-triangle sphere through one daemon, 1.5 MB
 * BVH each): the server's CPU per job falls from ~44 ms with its default
 * pglz to ~32 ms, the jobs' wall time ~5 %. Without lz4 the SET fails and
 * the server's default stays: values are readable under either. */
static void conn_setup(PGconn *db)
{
    PQsetNoticeProcessor(db, notice_quiet, NULL);
    PGresult *r = PQexec(db, "SET default_toast_compression = 'lz4'");
    PQclear(r);
}

/* A new connection to g_uri; NULL with the (scrubbed) reason in err. */
static PGconn *connect_uri(char *err, size_t errlen)
{
    /* later keywords win over the URI: only the defaults come first */
    const char *const keys[] = {"connect_timeout", "application_name", "dbname", NULL};
    const char *const vals[] = {"5", "bvhoptd", g_uri, NULL};
    PGconn *db = PQconnectdbParams(keys, vals, 1);
    if (!db) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    if (PQstatus(db) != CONNECTION_OK) {
        pg_scrub(PQerrorMessage(db), err, errlen);
        PQfinish(db);
        return NULL;
    }
    conn_setup(db);
    return db;
}

pg_conn *pg_get(srv_t *s)
{
    pg_conn *c = (pg_conn *)tconn_mine(&g_conns);
    if (c && c->db && PQstatus(c->db) == CONNECTION_OK)
        return c;
    if (!c) {
        c = calloc(1, sizeof *c);
        if (!c || tconn_adopt(&g_conns, &c->link)) {
            free(c);
            pg_fail(SF_OTHER, "out of memory");
            return NULL;
        }
        c->backoff = BACKOFF_MIN_S;
    }
    double now = util_mono();
    if (now < c->next_try) {
        pg_fail(SF_UNAVAILABLE, "the database is unreachable (retrying with backoff)");
        return NULL;
    }
    if (c->db) {
        PQfinish(c->db);
        c->db = NULL;
    }
    char err[300];
    c->db = connect_uri(err, sizeof err);
    if (!c->db) {
        c->next_try = now + c->backoff;
        /* at least four tries a lease: the lease keeper's connection must be
         * back before a lease claimed meanwhile by a worker lapses */
        double most = s->cfg.lease_s / 4 < BACKOFF_MAX_S ? s->cfg.lease_s / 4 : BACKOFF_MAX_S;
        c->backoff = c->backoff * 2 < most ? c->backoff * 2 : most;
        pg_fail(SF_UNAVAILABLE, err);
        util_log("db: cannot connect (next try in %.1f s): %s", c->next_try - now, err);
        return NULL;
    }
    if (c->backoff > BACKOFF_MIN_S)
        util_log("db: connected again");
    c->backoff = BACKOFF_MIN_S;
    c->next_try = 0;
    return c;
}

PGconn *pg_handle(pg_conn *c) { return c->db; }

static int ok_status(const PGresult *r)
{
    ExecStatusType st = r ? PQresultStatus(r) : PGRES_FATAL_ERROR;
    return st == PGRES_COMMAND_OK || st == PGRES_TUPLES_OK;
}

PGresult *pg_exec(pg_conn *c, const char *sql, int n, const char *const *vals, const int *lens,
                  const int *fmts, int binary)
{
    int idle = PQtransactionStatus(c->db) == PQTRANS_IDLE;
    PGresult *r = PQexecParams(c->db, sql, n, NULL, vals, lens, fmts, binary);
    if (ok_status(r))
        return r;
    /* A connection found dead (the server restarted since its last use) is
     * reopened at once and a plain read outside a transaction is sent again:
     * it cannot have changed anything. A write is not repeated (it may have
     * been done before the connection died): it fails, and its caller
     * retries or answers 503. */
    if (idle && PQstatus(c->db) != CONNECTION_OK && !strncmp(sql, "SELECT ", 7)) {
        PQreset(c->db);
        if (PQstatus(c->db) == CONNECTION_OK) {
            conn_setup(c->db);
            util_log("db: reconnected after a broken connection");
            PQclear(r);
            r = PQexecParams(c->db, sql, n, NULL, vals, lens, fmts, binary);
            if (ok_status(r))
                return r;
        }
    }
    int kind = classify(c->db, r);
    char msg[300];
    pg_scrub(r ? PQresultErrorMessage(r) : PQerrorMessage(c->db), msg, sizeof msg);
    if (!msg[0])
        pg_scrub(PQerrorMessage(c->db), msg, sizeof msg);
    pg_fail(kind, msg);
    util_log("db: %s: %.80s", msg, sql);
    PQclear(r);
    return NULL;
}

long pg_cmd(pg_conn *c, const char *sql, int n, const char *const *vals)
{
    PGresult *r = pg_exec(c, sql, n, vals, NULL, NULL, 0);
    if (!r)
        return -1;
    const char *t = PQcmdTuples(r);
    long rows = t && *t ? strtol(t, NULL, 10) : 0;
    PQclear(r);
    return rows;
}

int pg_one_i64(pg_conn *c, const char *sql, int n, const char *const *vals, long long *out)
{
    *out = 0;
    PGresult *r = pg_exec(c, sql, n, vals, NULL, NULL, 0);
    if (!r)
        return -1;
    int got = PQntuples(r) > 0;
    if (got)
        *out = pg_col_i64(r, 0, 0);
    PQclear(r);
    return got;
}

const char *pg_col(const PGresult *r, int row, int col)
{
    return PQgetisnull(r, row, col) ? NULL : PQgetvalue(r, row, col);
}

long long pg_col_i64(const PGresult *r, int row, int col)
{
    const char *v = pg_col(r, row, col);
    return v ? strtoll(v, NULL, 10) : 0;
}

double pg_col_f64(const PGresult *r, int row, int col)
{
    const char *v = pg_col(r, row, col);
    return v ? strtod(v, NULL) : 0;
}

void pg_col_copy(char *dst, size_t len, const PGresult *r, int row, int col)
{
    const char *v = pg_col(r, row, col);
    snprintf(dst, len, "%s", v ? v : "");
}

char *pg_col_dup(const PGresult *r, int row, int col)
{
    const char *v = pg_col(r, row, col);
    return v ? strdup(v) : NULL;
}

const char *pg_i64(char *buf, long long v)
{
    snprintf(buf, 24, "%lld", v);
    return buf;
}

int pg_begin(pg_conn *c) { return pg_cmd(c, "BEGIN", 0, NULL) < 0 ? -1 : 0; }
int pg_commit(pg_conn *c) { return pg_cmd(c, "COMMIT", 0, NULL) < 0 ? -1 : 0; }

void pg_rollback(pg_conn *c)
{
    if (!c->db || PQtransactionStatus(c->db) == PQTRANS_IDLE ||
        PQtransactionStatus(c->db) == PQTRANS_UNKNOWN)
        return;
    int keep = t_fail;
    char msg[sizeof t_fail_msg];
    memcpy(msg, t_fail_msg, sizeof msg);
    PGresult *r = PQexec(c->db, "ROLLBACK");
    PQclear(r);
    t_fail = keep;
    memcpy(t_fail_msg, msg, sizeof msg);
}

/* The URI is postgresql:// or postgres:// and libpq can parse it; the
 * password (if any) is remembered for scrubbing. 0 or -1 with err. */
static int check_uri(const char *uri, char *err, size_t errlen)
{
    if (strncmp(uri, "postgresql://", 13) && strncmp(uri, "postgres://", 11)) {
        snprintf(err, errlen, "--db: not a PostgreSQL URI (postgresql://USER@HOST/DB expected)");
        return -1;
    }
    char *perr = NULL;
    PQconninfoOption *opts = PQconninfoParse(uri, &perr);
    if (!opts) {
        char m[300];
        pg_scrub(perr ? perr : "cannot parse it", m, sizeof m);
        snprintf(err, errlen, "--db: not a valid PostgreSQL URI: %s", m);
        PQfreemem(perr);
        return -1;
    }
    for (PQconninfoOption *o = opts; o->keyword; o++)
        if (!strcmp(o->keyword, "password") && o->val)
            snprintf(g_password, sizeof g_password, "%s", o->val);
    PQconninfoFree(opts);
    return 0;
}

/* The URI for messages: the password (after "user:") replaced by ***. */
static void shown_uri(const char *uri, char *out, size_t len)
{
    const char *p = strstr(uri, "://");
    const char *at = p ? strchr(p + 3, '@') : NULL;
    const char *slash = p ? strchr(p + 3, '/') : NULL;
    const char *colon = p ? strchr(p + 3, ':') : NULL;
    if (at && (!slash || at < slash) && colon && colon < at)
        snprintf(out, len, "%.*s:***%s", (int)(colon - uri), uri, at);
    else
        pg_scrub(uri, out, len);
}

static int exec_plain(PGconn *db, const char *sql, char *err, size_t errlen)
{
    PGresult *r = PQexec(db, sql);
    ExecStatusType st = r ? PQresultStatus(r) : PGRES_FATAL_ERROR;
    int ok = st == PGRES_COMMAND_OK || st == PGRES_TUPLES_OK;
    if (!ok)
        pg_scrub(r ? PQresultErrorMessage(r) : PQerrorMessage(db), err, errlen);
    PQclear(r);
    return ok ? 0 : -1;
}

/* The stored schema version (0 for an empty database); -1 with err. */
static int schema_version(PGconn *db, char *err, size_t errlen)
{
    if (exec_plain(db, "CREATE TABLE IF NOT EXISTS bvhopt_schema (version INTEGER NOT NULL)",
                   err, errlen))
        return -1;
    PGresult *r = PQexec(db, "SELECT max(version) FROM bvhopt_schema");
    if (!r || PQresultStatus(r) != PGRES_TUPLES_OK) {
        pg_scrub(r ? PQresultErrorMessage(r) : PQerrorMessage(db), err, errlen);
        PQclear(r);
        return -1;
    }
    int v = PQgetisnull(r, 0, 0) ? 0 : atoi(PQgetvalue(r, 0, 0));
    PQclear(r);
    return v;
}

static int migrate(PGconn *db, const char *shown, char *err, size_t errlen)
{
    char e[400];
    if (exec_plain(db, "BEGIN", e, sizeof e) ||
        exec_plain(db, "SELECT pg_advisory_xact_lock(" SCHEMA_LOCK_KEY ")", e, sizeof e))
        goto fail;
    int v = schema_version(db, e, sizeof e);
    if (v < 0)
        goto fail;
    if (v > pg_nmigrations) {
        exec_plain(db, "ROLLBACK", e, sizeof e);
        snprintf(err, errlen,
                 "%s: the database has schema version %d, this bvhoptd needs version %d (it "
                 "was written by a newer bvhoptd); refusing to start",
                 shown, v, pg_nmigrations);
        return -2;
    }
    for (int k = v; k < pg_nmigrations; k++) {
        char ver[96];
        snprintf(ver, sizeof ver, "DELETE FROM bvhopt_schema; INSERT INTO bvhopt_schema VALUES (%d)",
                 k + 1);
        if (exec_plain(db, pg_migrations[k], e, sizeof e) || exec_plain(db, ver, e, sizeof e))
            goto fail;
        util_log("db: migrated %s to schema version %d", shown, k + 1);
    }
    if (exec_plain(db, "COMMIT", e, sizeof e))
        goto fail;
    return 0;
fail:
    snprintf(err, errlen, "%s: creating / migrating the schema: %s", shown, e);
    exec_plain(db, "ROLLBACK", e, sizeof e);
    return -1;
}

int pg_init(srv_t *s, char *err, size_t errlen)
{
    if (check_uri(s->cfg.db_uri, err, errlen))
        return -2;
    snprintf(g_uri, sizeof g_uri, "%s", s->cfg.db_uri);
    char shown[1100], why[400];
    shown_uri(g_uri, shown, sizeof shown);
    PGconn *db = connect_uri(why, sizeof why);
    if (!db) {
        snprintf(err, errlen, "--db %s: cannot connect: %s", shown, why);
        return -2;
    }
    int rc = migrate(db, shown, err, errlen);
    PQfinish(db);
    if (rc == 0)
        util_log("db: %s, schema version %d", shown, pg_nmigrations);
    return rc;
}

void pg_shutdown(void) { tconn_close_all(&g_conns); }
