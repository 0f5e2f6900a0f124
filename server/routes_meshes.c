/* routes_meshes.c - POST/GET /v1/meshes, GET/DELETE /v1/meshes/{id}. */
#include <stdio.h>
#include <string.h>

#include "meshstore.h"
#include "routes.h"
#include "util.h"

void h_mesh_upload(req_t *r)
{
    if (!r->have_mesh) {
        http_error(r, 422, "missing_part", "mesh", "the multipart body has no 'mesh' part");
        return;
    }
    mesh_info mi;
    store_err e;
    if (meshstore_stage(r->s, &r->up, http_query(r, "format"), &mi, &e)) {
        route_store_err(r, &e);
        return;
    }
    if (route_store(r))
        return;
    int existed;
    if (r->s->st->mesh_put(r->s, &r->up, &mi, &existed, &e)) {
        route_store_err(r, &e);
        return;
    }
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

static void add_mesh(void *ctx, const mesh_info *mi)
{
    cJSON_AddItemToArray(ctx, meshstore_json(mi));
}

void h_mesh_list(req_t *r)
{
    int limit;
    if (route_limit(r, 100, 1000, &limit) || route_store(r))
        return;
    int64_t after;
    if (route_after(r, 'm', r->s->st->mesh_seq, &after))
        return;
    cJSON *o = cJSON_CreateObject();
    cJSON *arr = cJSON_AddArrayToObject(o, "meshes");
    int more;
    if (!arr || r->s->st->mesh_list(r->s, after, limit, add_mesh, arr, &more)) {
        cJSON_Delete(o);
        route_db_error(r);
        return;
    }
    route_send_page(r, o, arr, more);
}

static void not_found(req_t *r)
{
    http_error(r, 404, "not_found", NULL, "no mesh with id '%.64s'", r->id);
}

void h_mesh_get(req_t *r)
{
    if (route_store(r))
        return;
    mesh_info mi;
    int rc = util_id_valid('m', r->id) ? r->s->st->mesh_get(r->s, r->id, &mi) : 0;
    if (rc < 0)
        route_db_error(r);
    else if (rc == 0)
        not_found(r);
    else
        http_send_json(r, 200, meshstore_json(&mi));
}

void h_mesh_delete(req_t *r)
{
    if (route_store(r))
        return;
    mesh_info mi;
    int rc = util_id_valid('m', r->id) ? r->s->st->mesh_delete(r->s, r->id, &mi) : 0;
    if (rc < 0) {
        route_db_error(r);
        return;
    }
    if (rc == 0) {
        not_found(r);
        return;
    }
    if (rc == 2) {
        http_error(r, 409, "mesh_in_use", NULL,
                   "mesh %s is used by queued or running jobs; cancel them first", mi.id);
        return;
    }
    util_log("mesh %s deleted", mi.id);
    struct MHD_Response *resp = MHD_create_response_from_buffer(0, (void *)"", MHD_RESPMEM_PERSISTENT);
    http_send(r, 204, resp);
}
