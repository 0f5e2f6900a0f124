/* meshstore.c - mesh uploads: staging and validation, and the API's mesh
 * object (see meshstore.h); the back ends store them (store.h). */
#include "meshstore.h"

#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <sys/mman.h>

#include "err.h"
#include "mesh.h"
#include "meshfmt.h"
#include "metrics.h"

int store_seterr(store_err *e, unsigned status, const char *code, const char *field,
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
        return store_seterr(e, 500, "storage", NULL, "cannot store the upload: %s", strerror(errno));
    /* the temp file stays open (u->fd) until meshstore_commit fsyncs it */
    mesh_format f = MESH_FMT_AUTO;
    /* the API's names are lower case, as the schema says (the CLI is lenient) */
    if (format_q && (mesh_format_parse(format_q, &f) || strcmp(format_q, mesh_format_name(f))))
        return store_seterr(e, 415, "unsupported_format", "format",
                    "unknown mesh format '%.32s' (obj, ply, stl, off, auto)", format_q);
    if (f == MESH_FMT_AUTO && u->ctype[0] && !meshfmt_from_ctype(u->ctype, &f))
        return store_seterr(e, 415, "unsupported_format", NULL,
                    "Content-Type %.64s is not a mesh format", u->ctype);
    if (f == MESH_FMT_AUTO && u->filename[0])
        meshfmt_from_filename(u->filename, &f);
    if (u->bytes == 0)
        return store_seterr(e, 422, "invalid_mesh", NULL, "empty upload: no mesh data");
    void *map = mmap(NULL, (size_t)u->bytes, PROT_READ, MAP_PRIVATE, u->fd, 0);
    if (map == MAP_FAILED)
        return store_seterr(e, 500, "storage", NULL, "cannot map the upload: %s", strerror(errno));
    if (f == MESH_FMT_AUTO) {
        f = mesh_detect(map, (size_t)u->bytes);
        if (f == MESH_FMT_AUTO) {
            munmap(map, (size_t)u->bytes);
            return store_seterr(e, 415, "unsupported_format", NULL,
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
        return store_seterr(e, 413, "mesh_too_large", NULL, "%s (--max-triangles %llu)", err,
                    (unsigned long long)s->lim.max_triangles);
    if (rc == BVH_ENOMEM)
        return store_seterr(e, 503, "out_of_memory", NULL, "%s", err);
    if (rc)
        return store_seterr(e, 422, "invalid_mesh", NULL, "%s mesh: %s", mesh_format_name(f), err);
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

