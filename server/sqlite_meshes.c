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

static void copy_text(char *dst, size_t len, sqlite3_stmt *st, int col)
{
    const unsigned char *t = sqlite3_column_text(st, col);
    snprintf(dst, len, "%s", t ? (const char *)t : "");
}

static void row_to_info(sqlite3_stmt *st, mesh_info *mi)
{
    memset(mi, 0, sizeof *mi);
    copy_text(mi->id, sizeof mi->id, st, 0);
    copy_text(mi->sha256, sizeof mi->sha256, st, 1);
    copy_text(mi->format, sizeof mi->format, st, 2);
    copy_text(mi->name, sizeof mi->name, st, 3);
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
    sqlite3_stmt *st = db_prep(c, SQL_BY_ID);
    if (!st)
        return -1;
    sqlite3_bind_text(st, 1, id, -1, SQLITE_TRANSIENT);
    int rc = sqlite3_step(st);
    int found = rc == SQLITE_ROW;
    if (found)
        row_to_info(st, mi);
    sqlite3_reset(st);
    return found ? 1 : rc == SQLITE_DONE ? 0 : -1;
}

static const char SQL_SEQ[] = "SELECT seq FROM meshes WHERE id = ?1";
static const char SQL_LIST[] =
    "SELECT " MESH_COLS " FROM meshes WHERE seq > ?1 ORDER BY seq LIMIT ?2";
static const char SQL_DELETE[] = "DELETE FROM meshes WHERE id = ?1";

int64_t sq_mesh_seq(db_conn *c, const char *id)
{
    sqlite3_stmt *st = db_prep(c, SQL_SEQ);
    if (!st)
        return -1;
    sqlite3_bind_text(st, 1, id, -1, SQLITE_TRANSIENT);
    int rc = sqlite3_step(st);
    int64_t v = rc == SQLITE_ROW ? sqlite3_column_int64(st, 0) : rc == SQLITE_DONE ? 0 : -1;
    sqlite3_reset(st);
    return v;
}

int sq_mesh_list(db_conn *c, int64_t after_seq, int limit, mesh_each_fn fn, void *ctx,
                 int *more)
{
    sqlite3_stmt *st = db_prep(c, SQL_LIST);
    if (!st)
        return -1;
    sqlite3_bind_int64(st, 1, after_seq);
    sqlite3_bind_int(st, 2, limit + 1);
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
    sqlite3_stmt *st = db_prep(c, SQL_DELETE);
    if (!st)
        return -1;
    sqlite3_bind_text(st, 1, id, -1, SQLITE_TRANSIENT);
    int rc = sqlite3_step(st);
    sqlite3_reset(st);
    return rc == SQLITE_DONE ? 0 : -1;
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
    sqlite3_stmt *st = db_prep(c, SQL_BY_SHA);
    if (!st)
        return store_seterr(e, 500, "database", NULL, "database error");
    sqlite3_bind_text(st, 1, mi->sha256, -1, SQLITE_TRANSIENT);
    int rc = sqlite3_step(st);
    if (rc == SQLITE_ROW) {
        row_to_info(st, mi);
        sqlite3_reset(st);
        *existed = 1;
        upload_discard(u);
        return 0;
    }
    sqlite3_reset(st);
    if (rc != SQLITE_DONE)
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
    st = db_prep(c, SQL_INSERT);
    if (!st) {
        unlink(path);
        return store_seterr(e, 500, "database", NULL, "database error");
    }
    sqlite3_bind_text(st, 1, mi->id, -1, SQLITE_TRANSIENT);
    sqlite3_bind_text(st, 2, mi->sha256, -1, SQLITE_TRANSIENT);
    sqlite3_bind_text(st, 3, mi->format, -1, SQLITE_TRANSIENT);
    if (mi->name[0])
        sqlite3_bind_text(st, 4, mi->name, -1, SQLITE_TRANSIENT);
    sqlite3_bind_int64(st, 5, (sqlite3_int64)mi->bytes);
    sqlite3_bind_int64(st, 6, mi->triangles);
    sqlite3_bind_int64(st, 7, mi->vertices);
    sqlite3_bind_int64(st, 8, mi->degenerate);
    for (int k = 0; k < 3; k++) {
        sqlite3_bind_double(st, 9 + k, mi->lo[k]);
        sqlite3_bind_double(st, 12 + k, mi->hi[k]);
    }
    sqlite3_bind_int64(st, 15, mi->created);
    rc = sqlite3_step(st);
    sqlite3_reset(st);
    if (rc != SQLITE_DONE) {
        unlink(path);
        if ((rc & 0xff) == SQLITE_FULL)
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
