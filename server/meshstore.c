/* meshstore.c - stored meshes: validation, dedup, files and rows (see meshstore.h). */
#include "meshstore.h"

#include <dirent.h>
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

#include "err.h"
#include "faultpt.h"
#include "mesh.h"
#include "meshfmt.h"
#include "metrics.h"

static int serr(store_err *e, unsigned status, const char *code, const char *field,
                const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;

static int serr(store_err *e, unsigned status, const char *code, const char *field,
                const char *fmt, ...)
{
    if (status == 500 && !strcmp(code, "storage") && (errno == ENOSPC || errno == EDQUOT)) {
        status = 507; /* disk full: the errno of the failed call is still set */
        code = "insufficient_storage";
    }
    e->status = status;
    snprintf(e->code, sizeof e->code, "%s", code);
    snprintf(e->field, sizeof e->field, "%s", field ? field : "");
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(e->msg, sizeof e->msg, fmt, ap);
    va_end(ap);
    return -1;
}

int meshstore_stage(srv_t *s, upload_t *u, const char *format_q, mesh_info *mi, store_err *e)
{
    memset(mi, 0, sizeof *mi);
    memset(e, 0, sizeof *e);
    if (upload_finish(u, s->tmp_dir, mi->sha256))
        return serr(e, 500, "storage", NULL, "cannot store the upload: %s", strerror(errno));
    /* the temp file stays open (u->fd) until meshstore_commit fsyncs it */
    mesh_format f = MESH_FMT_AUTO;
    if (format_q && mesh_format_parse(format_q, &f))
        return serr(e, 415, "unsupported_format", "format",
                    "unknown mesh format '%.32s' (obj, ply, stl, off, auto)", format_q);
    if (f == MESH_FMT_AUTO && u->ctype[0] && !meshfmt_from_ctype(u->ctype, &f))
        return serr(e, 415, "unsupported_format", NULL,
                    "Content-Type %.64s is not a mesh format", u->ctype);
    if (f == MESH_FMT_AUTO && u->filename[0])
        meshfmt_from_filename(u->filename, &f);
    if (u->bytes == 0)
        return serr(e, 422, "invalid_mesh", NULL, "empty upload: no mesh data");
    void *map = mmap(NULL, (size_t)u->bytes, PROT_READ, MAP_PRIVATE, u->fd, 0);
    if (map == MAP_FAILED)
        return serr(e, 500, "storage", NULL, "cannot map the upload: %s", strerror(errno));
    if (f == MESH_FMT_AUTO) {
        f = mesh_detect(map, (size_t)u->bytes);
        if (f == MESH_FMT_AUTO) {
            munmap(map, (size_t)u->bytes);
            return serr(e, 415, "unsupported_format", NULL,
                        "cannot tell the mesh format from the content; send Content-Type "
                        "(model/obj, model/stl, application/ply, model/off) or ?format=");
        }
    }
    mesh_limits lim = {s->lim.max_triangles, 0};
    mesh_t m;
    char err[300];
    int rc = mesh_load_memory(map, (size_t)u->bytes, f, &lim, &m, err, sizeof err);
    munmap(map, (size_t)u->bytes);
    if (rc == BVH_ELIMIT)
        return serr(e, 413, "mesh_too_large", NULL, "%s (--max-triangles %llu)", err,
                    (unsigned long long)s->lim.max_triangles);
    if (rc == BVH_ENOMEM)
        return serr(e, 503, "out_of_memory", NULL, "%s", err);
    if (rc)
        return serr(e, 422, "invalid_mesh", NULL, "%s mesh: %s", mesh_format_name(f), err);
    snprintf(mi->format, sizeof mi->format, "%s", mesh_format_name(f));
    snprintf(mi->name, sizeof mi->name, "%s", u->filename);
    mi->bytes = u->bytes;
    mi->triangles = m.ntris;
    mi->vertices = m.nverts;
    mi->degenerate = m.degenerate;
    memcpy(mi->lo, m.lo, sizeof mi->lo);
    memcpy(mi->hi, m.hi, sizeof mi->hi);
    mesh_free(&m);
    metrics_upload_bytes(u->bytes);
    return 0;
}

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

int meshstore_get(db_conn *c, const char *id, mesh_info *mi)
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

int64_t meshstore_seq(db_conn *c, const char *id)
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

int meshstore_list(db_conn *c, int64_t after_seq, int limit, cJSON *arr, int *more)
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
        cJSON_AddItemToArray(arr, meshstore_json(&mi));
        n++;
    }
    sqlite3_reset(st);
    return rc == SQLITE_ROW || rc == SQLITE_DONE ? 0 : -1;
}

int meshstore_delete_row(db_conn *c, const char *id)
{
    sqlite3_stmt *st = db_prep(c, SQL_DELETE);
    if (!st)
        return -1;
    sqlite3_bind_text(st, 1, id, -1, SQLITE_TRANSIENT);
    int rc = sqlite3_step(st);
    sqlite3_reset(st);
    return rc == SQLITE_DONE ? 0 : -1;
}

int meshstore_path(const srv_t *s, const char *id, const char *format, char *buf, size_t len)
{
    return snprintf(buf, len, "%s/%s.%s", s->mesh_dir, id, format) >= (int)len ? -1 : 0;
}

void meshstore_unlink(const srv_t *s, const mesh_info *mi)
{
    char path[SRV_PATH_MAX];
    if (util_id_valid('m', mi->id) && !meshstore_path(s, mi->id, mi->format, path, sizeof path))
        unlink(path);
}

int meshstore_commit(srv_t *s, db_conn *c, upload_t *u, mesh_info *mi, int *existed,
                     store_err *e)
{
    *existed = 0;
    sqlite3_stmt *st = db_prep(c, SQL_BY_SHA);
    if (!st)
        return serr(e, 500, "database", NULL, "database error");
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
        return serr(e, 500, "database", NULL, "database error: %s", sqlite3_errmsg(db_handle(c)));

    char path[SRV_PATH_MAX];
    if (util_new_id('m', mi->id) || meshstore_path(s, mi->id, mi->format, path, sizeof path))
        return serr(e, 500, "internal", NULL, "cannot make a mesh id");
    mi->created = util_now_ms();
    if (fsync(u->fd) || rename(u->path, path) || util_fsync_dir(s->mesh_dir)) {
        int en = errno;
        unlink(path);
        errno = en;
        return serr(e, 500, "storage", NULL, "cannot store the mesh: %s", strerror(en));
    }
    upload_release(u);
    faultpt("mesh_renamed");
    st = db_prep(c, SQL_INSERT);
    if (!st) {
        unlink(path);
        return serr(e, 500, "database", NULL, "database error");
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
            return serr(e, 507, "insufficient_storage", NULL,
                        "the disk holding the data directory is full: nothing was stored");
        return serr(e, 500, "database", NULL, "database error: %s", sqlite3_errmsg(db_handle(c)));
    }
    return 0;
}

cJSON *meshstore_json(const mesh_info *mi)
{
    char ts[32];
    cJSON *o = cJSON_CreateObject();
    if (!o)
        return NULL;
    cJSON_AddStringToObject(o, "id", mi->id);
    cJSON_AddStringToObject(o, "format", mi->format);
    if (mi->name[0])
        cJSON_AddStringToObject(o, "name", mi->name);
    else
        cJSON_AddNullToObject(o, "name");
    cJSON_AddNumberToObject(o, "bytes", (double)mi->bytes);
    cJSON_AddStringToObject(o, "sha256", mi->sha256);
    cJSON_AddNumberToObject(o, "triangles", mi->triangles);
    cJSON_AddNumberToObject(o, "vertices", mi->vertices);
    cJSON_AddNumberToObject(o, "degenerate", mi->degenerate);
    cJSON *b = cJSON_AddObjectToObject(o, "bounds");
    cJSON_AddItemToObject(b, "lo", cJSON_CreateDoubleArray(mi->lo, 3));
    cJSON_AddItemToObject(b, "hi", cJSON_CreateDoubleArray(mi->hi, 3));
    util_iso8601(mi->created, ts, sizeof ts);
    cJSON_AddStringToObject(o, "created", ts);
    return o;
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
    int rc = meshstore_get(c, id, &mi);
    if (rc != 1)
        return rc;
    return !strcmp(name + ID_LEN + 1, mi.format);
}

void meshstore_gc(srv_t *s, db_conn *c)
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
