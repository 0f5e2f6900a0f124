/* remote_params.c - job_params -> the JSON job request (see remote_params.h),
 * written by core's table walker (params.h), as the daemon writes its
 * effective parameters. */
#include "remote_params.h"

#include <stdio.h>

#include "params.h"

cJSON *remote_job_request(const job_params *p, const char *mesh_id, char *err, size_t errlen)
{
    membuf b = {0};
    json_out j;
    json_init(&j, membuf_write_fn, &b, 0);
    json_obj_begin(&j);
    if (mesh_id)
        json_key(&j, "mesh_id"), json_str(&j, mesh_id);
    job_params_write_members(&j, p, 1);
    json_obj_end(&j);
    cJSON *o = json_finish(&j) ? NULL : cJSON_ParseWithLength(membuf_text(&b), b.len);
    membuf_free(&b);
    if (!o)
        snprintf(err, errlen, "out of memory");
    return o;
}
