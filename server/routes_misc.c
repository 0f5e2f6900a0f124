/* routes_misc.c - GET /healthz (liveness, no database access, no auth) and
 * GET /metrics (Prometheus text format). */
#include <stdlib.h>
#include <string.h>

#include "metrics.h"
#include "routes.h"
#include "running.h"

void h_healthz(req_t *r)
{
    cJSON *o = cJSON_CreateObject();
    if (o) {
        cJSON_AddStringToObject(o, "status", r->s->stopping ? "stopping" : "ok");
        cJSON_AddNumberToObject(o, "workers", r->s->cfg.workers);
        cJSON_AddNumberToObject(o, "workers_busy", running_busy(r->s->running));
    }
    http_send_json(r, 200, o);
}

void h_metrics(req_t *r)
{
    size_t len;
    char *text = metrics_render(r->s, &len);
    if (!text) {
        http_error(r, 500, "internal", NULL, "out of memory");
        return;
    }
    struct MHD_Response *resp = MHD_create_response_from_buffer(len, text, MHD_RESPMEM_MUST_FREE);
    if (!resp) {
        free(text);
        http_error(r, 500, "internal", NULL, "out of memory");
        return;
    }
    MHD_add_response_header(resp, "Content-Type", "text/plain; version=0.0.4; charset=utf-8");
    http_send(r, 200, resp);
}
