/* sqlite_results.c - the SQLite back end's result blobs: files under
 * results/ named <job id>.bvh (binary BVH), .png, .heat.png, .heat0.png. Each is written
 * to tmp/, fsynced and renamed into place, and results/ fsynced, before the
 * row that says the file exists is committed; so a committed `done` job
 * always has its files, whatever moment a kill -9 hits. Files no row claims
 * are removed at start. */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "bvh_io.h"
#include "faultpt.h"
#include "sqlite_store.h"
#include "png_out.h"
#include "util.h"

static const char *const EXT[] = {".bvh", ".png", ".heat.png", ".heat0.png"};

int sq_results_path(const srv_t *s, const char *id, int kind, char *buf, size_t len)
{
    if (kind < 0 || kind > RES_HEAT0 || !util_id_valid('j', id))
        return -1;
    return snprintf(buf, len, "%s/%s%s", s->result_dir, id, EXT[kind]) >= (int)len ? -1 : 0;
}

typedef int (*write_body_fn)(FILE *f, const void *arg, char *err, size_t errlen);

/* Writes a result through a temp file: write, flush, fsync, rename. */
static int write_file(srv_t *s, const char *id, int kind, write_body_fn body, const void *arg,
                      char *err, size_t errlen)
{
    char final[SRV_PATH_MAX], tmp[SRV_PATH_MAX];
    if (sq_results_path(s, id, kind, final, sizeof final) ||
        snprintf(tmp, sizeof tmp, "%s/res-XXXXXX", s->tmp_dir) >= (int)sizeof tmp) {
        snprintf(err, errlen, "result path too long");
        return -1;
    }
    int fd = mkostemp(tmp, O_CLOEXEC);
    if (fd < 0) {
        snprintf(err, errlen, "cannot create a temp file: %s", strerror(errno));
        return -1;
    }
    FILE *f = fdopen(fd, "wb");
    if (!f) {
        close(fd);
        unlink(tmp);
        snprintf(err, errlen, "fdopen: %s", strerror(errno));
        return -1;
    }
    errno = 0;
    int rc = body(f, arg, err, errlen);
    if (rc && errno) { /* say why the write failed: "No space left on device" */
        size_t n = strlen(err);
        snprintf(err + n, errlen - n, ": %s", strerror(errno));
    }
    if (!rc && fflush(f)) {
        snprintf(err, errlen, "write: %s", strerror(errno));
        rc = -1;
    }
    if (!rc && fsync(fileno(f))) {
        snprintf(err, errlen, "fsync: %s", strerror(errno));
        rc = -1;
    }
    if (fclose(f) && !rc) {
        snprintf(err, errlen, "close: %s", strerror(errno));
        rc = -1;
    }
    if (!rc)
        faultpt("result_written");
    if (!rc && rename(tmp, final)) {
        snprintf(err, errlen, "rename: %s", strerror(errno));
        rc = -1;
    }
    if (!rc)
        faultpt("result_renamed");
    if (rc)
        unlink(tmp);
    return rc;
}

typedef struct bvh_arg {
    const bvh_t *t;
    const double *offset;
} bvh_arg;

static int bvh_body(FILE *f, const void *arg, char *err, size_t errlen)
{
    const bvh_arg *a = arg;
    return bvh_write_binary(a->t, a->offset, bvh_write_file_fn, f, err, errlen) ? -1 : 0;
}

int sq_results_write_bvh(srv_t *s, const char *id, const bvh_t *t, const double offset[3],
                      char *err, size_t errlen)
{
    bvh_arg a = {t, offset};
    return write_file(s, id, RES_BVH, bvh_body, &a, err, errlen);
}

static int png_body(FILE *f, const void *arg, char *err, size_t errlen)
{
    return png_out_write(f, arg, err, errlen);
}

int sq_results_write_png(srv_t *s, const char *id, int kind, const image_rgb *img, char *err,
                      size_t errlen)
{
    return write_file(s, id, kind, png_body, img, err, errlen);
}

int sq_results_sync(srv_t *s) { return util_fsync_dir(s->result_dir); }

void sq_results_unlink(srv_t *s, const char *id)
{
    char p[SRV_PATH_MAX];
    for (int k = RES_BVH; k <= RES_HEAT0; k++)
        if (!sq_results_path(s, id, k, p, sizeof p))
            unlink(p);
}

/* Is `name` a result file that its job row claims? 1 yes, 0 no, -1 the
 * database could not tell (the file is kept). */
static int claimed(db_conn *c, const char *name)
{
    char id[ID_BUF];
    if (strlen(name) <= ID_LEN)
        return 0;
    memcpy(id, name, ID_LEN);
    id[ID_LEN] = 0;
    if (!util_id_valid('j', id))
        return 0;
    job_row j;
    int rc = sq_job_get(c, id, &j);
    if (rc != 1)
        return rc;
    const char *ext = name + ID_LEN;
    int ok = (!strcmp(ext, EXT[RES_BVH]) && j.bvh_file) ||
             (!strcmp(ext, EXT[RES_PNG]) && j.image_file) ||
             (!strcmp(ext, EXT[RES_HEAT]) && j.heatmap_file) ||
             (!strcmp(ext, EXT[RES_HEAT0]) && j.heatmap0_file);
    job_row_free(&j);
    return ok;
}

void sq_results_gc(srv_t *s, db_conn *c)
{
    DIR *d = opendir(s->result_dir);
    if (!d)
        return;
    struct dirent *de;
    int removed = 0;
    char p[SRV_PATH_MAX];
    while ((de = readdir(d))) {
        if (de->d_name[0] == '.' || claimed(c, de->d_name) != 0)
            continue;
        if (snprintf(p, sizeof p, "%s/%s", s->result_dir, de->d_name) < (int)sizeof p &&
            unlink(p) == 0)
            removed++;
    }
    closedir(d);
    if (removed)
        util_log("storage: removed %d result file(s) without a finished job", removed);
}
