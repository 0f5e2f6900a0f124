/* sqlite_meshes.c - the SQLite back end's meshes: rows in the meshes
 * table, bytes in files meshes/<id>.<format> (see sqlite_store.h). */
#include <dirent.h>
#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "faultpt.h"
#include "meshstore.h"
#include "sqlite_store.h"

#define MESH_COLS                                                                            \
    "id, sha256, format, name, bytes, triangles, vertices, degenerate, lo_x, lo_y, lo_z, " \
    "hi_x, hi_y, hi_z, created"

static const char SQL_BY_SHA[] = "SELECT " MESH_COLS " FROM meshes WHERE sha256 = ?1";
static const char SQL_BY_ID[] = "SELECT " MESH_COLS " FROM meshes WHERE id = ?1";
static const char SQL_INSERT[] =
    "INSERT INTO meshes (" MESH_COLS ") VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, "
    "?12, ?13, ?14, ?15)";

static void row_to_info(sqlite3_stmt *st, mesh_info *mi)
{
    memset(mi, 0, sizeof *mi);
    db_col_copy(mi->id, sizeof mi->id, st, 0);
    db_col_copy(mi->sha256, sizeof mi->sha256, st, 1);
    db_col_copy(mi->format, sizeof mi->format, st, 2);
    db_col_copy(mi->name, sizeof mi->name, st, 3);
    mi->bytes = (uint64_t)sqlite3_column_int64(st, 4);
    mi->triangles = (uint32_t)sqlite3_column_int64(st, 5);
    mi->vertices = (uint32_t)sqlite3_column_int64(st, 6);
    mi->degenerate = (uint32_t)sqlite3_column_int64(st, 7);
    for (int k = 0; k < 3; k++) {
        mi->lo[k] = sqlite3_column_double(st, 8 + k);
        mi->hi[k] = sqlite3_column_double(st, 11 + k);
    }
    mi->created = sqlite3_column_int64(st, 14);
}

int sq_mesh_get(db_conn *c, const char *id, mesh_info *mi)
{
    sqlite3_stmt *st;
    int rc = db_row(c, SQL_BY_ID, DB_VALS(DB_TEXT(id)), &st);
    if (rc == 1) {
        row_to_info(st, mi);
        sqlite3_reset(st);
    }
    return rc;
}

static const char SQL_SEQ[] = "SELECT seq FROM meshes WHERE id = ?1";
static const char SQL_LIST[] =
    "SELECT " MESH_COLS " FROM meshes WHERE seq > ?1 ORDER BY seq LIMIT ?2";
static const char SQL_DELETE[] = "DELETE FROM meshes WHERE id = ?1";

int64_t sq_mesh_seq(db_conn *c, const char *id)
{
    int64_t v;
    return db_int(c, SQL_SEQ, DB_VALS(DB_TEXT(id)), &v) < 0 ? -1 : v;
}

int sq_mesh_list(db_conn *c, int64_t after_seq, int limit, mesh_each_fn fn, void *ctx,
                 int *more)
{
    sqlite3_stmt *st = db_bind(c, SQL_LIST, DB_VALS(DB_INT(after_seq), DB_INT(limit + 1)));
    if (!st)
        return -1;
    int n = 0, rc;
    *more = 0;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
        if (n == limit) {
            *more = 1;
            break;
        }
        mesh_info mi;
        row_to_info(st, &mi);
        fn(ctx, &mi);
        n++;
    }
    sqlite3_reset(st);
    return rc == SQLITE_ROW || rc == SQLITE_DONE ? 0 : -1;
}

int sq_mesh_delete_row(db_conn *c, const char *id)
{
    return db_exec(c, SQL_DELETE, DB_VALS(DB_TEXT(id)));
}

int sq_mesh_path(const srv_t *s, const char *id, const char *format, char *buf, size_t len)
{
    return snprintf(buf, len, "%s/%s.%s", s->mesh_dir, id, format) >= (int)len ? -1 : 0;
}

void sq_mesh_unlink(const srv_t *s, const mesh_info *mi)
{
    char path[SRV_PATH_MAX];
    if (util_id_valid('m', mi->id) && !sq_mesh_path(s, mi->id, mi->format, path, sizeof path))
        unlink(path);
}

int sq_mesh_commit(srv_t *s, db_conn *c, upload_t *u, mesh_info *mi, int *existed,
                     store_err *e)
{
    *existed = 0;
    sqlite3_stmt *st;
    int rc = db_row(c, SQL_BY_SHA, DB_VALS(DB_TEXT(mi->sha256)), &st);
    if (rc == 1) {
        row_to_info(st, mi);
        sqlite3_reset(st);
        *existed = 1;
        upload_discard(u);
        return 0;
    }
    if (rc < 0)
        return store_seterr(e, 500, "database", NULL, "database error: %s", sqlite3_errmsg(db_handle(c)));

    char path[SRV_PATH_MAX];
    if (util_new_id('m', mi->id) || sq_mesh_path(s, mi->id, mi->format, path, sizeof path))
        return store_seterr(e, 500, "internal", NULL, "cannot make a mesh id");
    mi->created = util_now_ms();
    if (fsync(u->fd) || rename(u->path, path) || util_fsync_dir(s->mesh_dir)) {
        int en = errno;
        unlink(path);
        errno = en;
        return store_seterr(e, 500, "storage", NULL, "cannot store the mesh: %s", strerror(en));
    }
    upload_release(u);
    faultpt("mesh_renamed");
    if (db_exec(c, SQL_INSERT,
                DB_VALS(DB_TEXT(mi->id), DB_TEXT(mi->sha256), DB_TEXT(mi->format),
                        DB_TEXT(mi->name[0] ? mi->name : NULL), DB_INT(mi->bytes),
                        DB_INT(mi->triangles), DB_INT(mi->vertices), DB_INT(mi->degenerate),
                        DB_REAL(mi->lo[0]), DB_REAL(mi->lo[1]), DB_REAL(mi->lo[2]),
                        DB_REAL(mi->hi[0]), DB_REAL(mi->hi[1]), DB_REAL(mi->hi[2]),
                        DB_INT(mi->created)))) {
        unlink(path);
        /* the statement's error (sqlite3_reset keeps it) */
        if ((sqlite3_extended_errcode(db_handle(c)) & 0xff) == SQLITE_FULL)
            return store_seterr(e, 507, "insufficient_storage", NULL,
                        "the disk holding the data directory is full: nothing was stored");
        return store_seterr(e, 500, "database", NULL, "database error: %s", sqlite3_errmsg(db_handle(c)));
    }
    return 0;
}

/* 1 if name is "<mesh id>.<ext>" for a row in the table, 0 if not, -1 when
 * the database could not tell (then the file is kept: a lookup error must
 * never delete stored data). */
static int referenced(db_conn *c, const char *name)
{
    char id[ID_BUF];
    if (strlen(name) < ID_LEN + 2 || name[ID_LEN] != '.')
        return 0;
    memcpy(id, name, ID_LEN);
    id[ID_LEN] = 0;
    if (!util_id_valid('m', id))
        return 0;
    mesh_info mi;
    int rc = sq_mesh_get(c, id, &mi);
    if (rc != 1)
        return rc;
    return !strcmp(name + ID_LEN + 1, mi.format);
}

void sq_mesh_gc(srv_t *s, db_conn *c)
{
    char path[SRV_PATH_MAX];
    DIR *d = opendir(s->tmp_dir);
    if (d) {
        struct dirent *de;
        while ((de = readdir(d)))
            if (de->d_name[0] != '.' &&
                snprintf(path, sizeof path, "%s/%s", s->tmp_dir, de->d_name) < (int)sizeof path)
                unlink(path);
        closedir(d);
    }
    d = opendir(s->mesh_dir);
    if (!d)
        return;
    struct dirent *de;
    int removed = 0;
    while ((de = readdir(d))) {
        if (de->d_name[0] == '.' || referenced(c, de->d_name) != 0)
            continue;
        if (snprintf(path, sizeof path, "%s/%s", s->mesh_dir, de->d_name) < (int)sizeof path &&
            unlink(path) == 0)
            removed++;
    }
    closedir(d);
    if (removed)
        util_log("storage: removed %d mesh file(s) without a database row", removed);
}
