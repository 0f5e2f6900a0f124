/* routes_meshes.c - POST/GET /v1/meshes, GET/DELETE /v1/meshes/{id}. */
#include <stdio.h>
#include <string.h>

#include "jobstore.h"
#include "faultpt.h"
#include "meshstore.h"
#include "routes.h"
#include "util.h"

static void send_store_err(req_t *r, const store_err *e)
{
    http_error(r, e->status, e->code, e->field[0] ? e->field : NULL, "%s", e->msg);
}

void h_mesh_upload(req_t *r)
{
    if (!r->have_mesh) {
        http_error(r, 422, "missing_part", "mesh", "the multipart body has no 'mesh' part");
        return;
    }
    mesh_info mi;
    store_err e;
    if (meshstore_stage(r->s, &r->up, http_query(r, "format"), &mi, &e)) {
        send_store_err(r, &e);
        return;
    }
    db_conn *c = route_db(r);
    if (!c)
        return;
    if (db_begin(c)) {
        route_db_error(r);
        return;
    }
    int existed;
    if (meshstore_commit(r->s, c, &r->up, &mi, &existed, &e)) {
        db_rollback(c);
        send_store_err(r, &e);
        return;
    }
    if (db_commit(c)) {
        db_rollback(c);
        if (!existed)
            meshstore_unlink(r->s, &mi);
        route_db_error(r);
        return;
    }
    faultpt("mesh_committed");
    if (!existed)
        util_log("mesh %s stored: %s, %u triangles, %llu bytes", mi.id, mi.format, mi.triangles,
                 (unsigned long long)mi.bytes);
    cJSON *o = meshstore_json(&mi);
    if (o)
        cJSON_AddBoolToObject(o, "deduplicated", existed);
    struct MHD_Response *resp = http_json_response(o);
    if (resp) {
        char loc[64];
        snprintf(loc, sizeof loc, "/v1/meshes/%s", mi.id);
        MHD_add_response_header(resp, "Location", loc);
    }
    http_send(r, existed ? 200 : 201, resp);
}

void h_mesh_list(req_t *r)
{
    int limit;
    if (route_limit(r, 100, 1000, &limit))
        return;
    db_conn *c = route_db(r);
    if (!c)
        return;
    int64_t after;
    if (route_after(r, c, 'm', meshstore_seq, &after))
        return;
    cJSON *o = cJSON_CreateObject();
    cJSON *arr = cJSON_AddArrayToObject(o, "meshes");
    int more;
    if (!arr || meshstore_list(c, after, limit, arr, &more)) {
        cJSON_Delete(o);
        route_db_error(r);
        return;
    }
    route_send_page(r, o, arr, more);
}

/* Looks the mesh up; answers 404 / 500 itself. 1 found. */
static int find_mesh(req_t *r, db_conn *c, mesh_info *mi)
{
    int rc = util_id_valid('m', r->id) ? meshstore_get(c, r->id, mi) : 0;
    if (rc < 0)
        route_db_error(r);
    else if (rc == 0)
        http_error(r, 404, "not_found", NULL, "no mesh with id '%.64s'", r->id);
    return rc == 1;
}

void h_mesh_get(req_t *r)
{
    db_conn *c = route_db(r);
    mesh_info mi;
    if (c && find_mesh(r, c, &mi))
        http_send_json(r, 200, meshstore_json(&mi));
}

void h_mesh_delete(req_t *r)
{
    db_conn *c = route_db(r);
    if (!c)
        return;
    if (db_begin(c)) {
        route_db_error(r);
        return;
    }
    mesh_info mi;
    if (!find_mesh(r, c, &mi)) {
        db_rollback(c);
        return;
    }
    int used = jobstore_mesh_in_use(c, mi.id);
    if (used) {
        db_rollback(c);
        if (used < 0)
            route_db_error(r);
        else
            http_error(r, 409, "mesh_in_use", NULL,
                       "mesh %s is used by queued or running jobs; cancel them first", mi.id);
        return;
    }
    if (meshstore_delete_row(c, mi.id) || db_commit(c)) {
        db_rollback(c);
        route_db_error(r);
        return;
    }
    meshstore_unlink(r->s, &mi);
    util_log("mesh %s deleted", mi.id);
    struct MHD_Response *resp = MHD_create_response_from_buffer(0, (void *)"", MHD_RESPMEM_PERSISTENT);
    http_send(r, 204, resp);
}
