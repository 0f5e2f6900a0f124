/* remote.c - connection options, JSON requests, error reports and exit
 * statuses shared by the remote commands (see remote.h). */
#include "remote.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "cli_args.h"
#include "commands.h"

int remote_option(int argc, char **argv, int *i, remote_opts *o)
{
    const char *a = argv[*i];
    if (!strcmp(a, "--server") || !strcmp(a, "--token")) {
        const char *v = cli_value(argc, argv, i);
        if (!v)
            return -1;
        if (a[2] == 's')
            o->server = v;
        else
            o->token = v;
        return 1;
    }
    if (!strcmp(a, "--retries")) {
        uint64_t n;
        if (cli_u64(argc, argv, i, 0, 100, &n))
            return -1;
        o->retries_given = 1;
        o->retries = (int)n;
        return 1;
    }
    return 0;
}

void remote_usage(FILE *f)
{
    fprintf(f,
            "Connection (also before the command: bvhopt --server URL COMMAND ...):\n"
            "  --server URL       bvhoptd address (default $BVHOPT_SERVER, else %s)\n"
            "  --token T          bearer token (default $BVHOPT_TOKEN, else none)\n"
            "  --retries N        retry an answer 429 / 503 up to N times, waiting\n"
            "                     Retry-After or a growing backoff with jitter (default %d)\n"
            "Exit status: 0 success; 1 a job failed (failed, cancelled, interrupted);\n"
            "  2 bad usage or input (also a mesh or parameters the server rejected:\n"
            "  HTTP 400, 413, 415, 422); 3 server or network error (unreachable, timeout,\n"
            "  bad token 401, unknown job 404, not ready 409, queue full 429, 5xx);\n"
            "  130 interrupted by Ctrl-C while waiting, or by a second Ctrl-C during an\n"
            "  upload.\n",
            REMOTE_DEFAULT_SERVER, HC_RETRIES_DEFAULT);
}

int remote_open(remote *r, const remote_opts *o, const char *cmd)
{
    const char *server = o->server, *token = o->token;
    if (!server || !server[0])
        server = getenv("BVHOPT_SERVER");
    if (!server || !server[0])
        server = REMOTE_DEFAULT_SERVER;
    if (!token)
        token = getenv("BVHOPT_TOKEN");
    r->cmd = cmd;
    char err[300];
    if (hc_init(&r->http, server, token, err, sizeof err)) {
        fprintf(stderr, "bvhopt %s: %s\n", cmd, err);
        return EXIT_USAGE;
    }
    if (o->retries_given)
        r->http.retries = o->retries;
    return 0;
}

void remote_close(remote *r)
{
    hc_close(&r->http);
}

int remote_exit_status(long status)
{
    if (status == 400 || status == 413 || status == 415 || status == 422)
        return EXIT_USAGE;
    return EXIT_SERVER;
}

void remote_error_text(const remote *r, const hc_resp *resp, char *buf, size_t len)
{
    if (resp->status == 0) {
        snprintf(buf, len, "cannot reach the server at %.300s: %.500s", r->http.base,
                 resp->err[0] ? resp->err : "no answer");
        return;
    }
    cJSON *j = resp->body && resp->len ? cJSON_ParseWithLength(resp->body, resp->len) : NULL;
    const char *msg = rj_str(j, "error.message"), *code = rj_str(j, "error.code"),
               *field = rj_str(j, "error.field");
    if (msg) {
        char fld[200] = "";
        if (field && !strstr(msg, field))
            snprintf(fld, sizeof fld, " [field %.150s]", field);
        snprintf(buf, len, "%s%s (HTTP %ld%s%s)", msg, fld, resp->status, code ? " " : "",
                 code ? code : "");
    } else {
        char snippet[201];
        size_t n = 0;
        for (size_t k = 0; resp->body && k < resp->len && n < 200; k++) {
            char ch = resp->body[k];
            snippet[n++] = (ch == '\n' || ch == '\r' || ch == '\t') ? ' ' : ch;
        }
        snippet[n] = 0;
        snprintf(buf, len, "server answered HTTP %ld%s%s", resp->status, n ? ": " : "", snippet);
    }
    cJSON_Delete(j);
}

int remote_report(const remote *r, const hc_resp *resp, const char *what)
{
    char msg[1024];
    remote_error_text(r, resp, msg, sizeof msg);
    fprintf(stderr, "bvhopt %s: %s%s%s\n", r->cmd, what ? what : "", what && what[0] ? ": " : "",
            msg);
    return resp->status == 0 ? EXIT_SERVER : remote_exit_status(resp->status);
}

int remote_json(remote *r, const char *method, const char *path, const cJSON *body,
                const char *what, long *status, cJSON **out)
{
    char *text = NULL;
    if (body && !(text = remote_json_text(body, 0))) {
        fprintf(stderr, "bvhopt %s: out of memory\n", r->cmd);
        return EXIT_SERVER;
    }
    hc_resp resp;
    int rc = hc_request(&r->http, method, path, text ? "application/json" : NULL, text,
                        text ? strlen(text) : 0, &resp);
    free(text);
    if (status)
        *status = resp.status;
    if (out)
        *out = NULL;
    if (rc || resp.status < 200 || resp.status >= 300) {
        int ex = remote_report(r, &resp, what);
        hc_resp_free(&resp);
        return ex;
    }
    if (out && resp.status != 204) {
        *out = cJSON_ParseWithLength(resp.body, resp.len);
        if (!*out) {
            fprintf(stderr, "bvhopt %s: %s%sthe server's answer is not JSON\n", r->cmd,
                    what ? what : "", what && what[0] ? ": " : "");
            hc_resp_free(&resp);
            return EXIT_SERVER;
        }
    }
    hc_resp_free(&resp);
    return 0;
}

int remote_job_id_ok(const char *id)
{
    if (strlen(id) != 22 || id[0] != 'j' || id[1] != '_')
        return 0;
    for (int k = 2; k < 22; k++)
        if (!((id[k] >= 'a' && id[k] <= 'z') || (id[k] >= '2' && id[k] <= '7')))
            return 0;
    return 1;
}

int remote_check_job_id(const char *cmd, const char *id)
{
    if (remote_job_id_ok(id))
        return 1;
    fprintf(stderr, "bvhopt %s: '%s' is not a job id (j_ and 20 characters a-z, 2-7)\n", cmd,
            id);
    return 0;
}

const cJSON *rj_get(const cJSON *o, const char *path)
{
    char key[128];
    while (o && *path) {
        const char *dot = strchr(path, '.');
        size_t n = dot ? (size_t)(dot - path) : strlen(path);
        if (n >= sizeof key)
            return NULL;
        memcpy(key, path, n);
        key[n] = 0;
        o = cJSON_IsObject(o) ? cJSON_GetObjectItemCaseSensitive(o, key) : NULL;
        path += n + (dot ? 1 : 0);
    }
    return o;
}

double rj_num(const cJSON *o, const char *path)
{
    const cJSON *v = rj_get(o, path);
    return cJSON_IsNumber(v) ? v->valuedouble : NAN;
}

const char *rj_str(const cJSON *o, const char *path)
{
    const cJSON *v = rj_get(o, path);
    return cJSON_IsString(v) ? v->valuestring : NULL;
}

int rj_true(const cJSON *o, const char *path)
{
    return cJSON_IsTrue(rj_get(o, path));
}

const char *remote_fmt_num(char *buf, size_t len, double x)
{
    if (!isfinite(x)) {
        snprintf(buf, len, "null");
        return buf;
    }
    for (int prec = 6; prec <= 17; prec++) {
        snprintf(buf, len, "%.*g", prec, x);
        if (strtod(buf, NULL) == x)
            break;
    }
    return buf;
}

double remote_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

int remote_out_open(remote_out *o, const char *cmd, const char *path)
{
    memset(o, 0, sizeof *o);
    o->path = path;
    if (!strcmp(path, "-")) {
        o->f = stdout;
        return 0;
    }
    if (snprintf(o->tmp, sizeof o->tmp, "%s.part", path) >= (int)sizeof o->tmp) {
        fprintf(stderr, "bvhopt %s: output path too long\n", cmd);
        return -1;
    }
    o->f = fopen(o->tmp, "wb");
    if (!o->f) {
        fprintf(stderr, "bvhopt %s: cannot write %s: %s\n", cmd, o->tmp, strerror(errno));
        return -1;
    }
    return 0;
}

int remote_out_close(remote_out *o, const char *cmd, int ok)
{
    if (o->f == stdout) {
        if (fflush(stdout) != 0 && ok) {
            fprintf(stderr, "bvhopt %s: writing to stdout: %s\n", cmd, strerror(errno));
            return -1;
        }
        return ok ? 0 : -1;
    }
    int bad = fclose(o->f) != 0;
    o->f = NULL;
    if (ok && bad)
        fprintf(stderr, "bvhopt %s: writing %s: %s\n", cmd, o->tmp, strerror(errno));
    if (ok && !bad && rename(o->tmp, o->path) != 0) {
        fprintf(stderr, "bvhopt %s: cannot rename %s to %s: %s\n", cmd, o->tmp, o->path,
                strerror(errno));
        bad = 1;
    }
    if (!ok || bad) {
        remove(o->tmp);
        return -1;
    }
    return 0;
}
