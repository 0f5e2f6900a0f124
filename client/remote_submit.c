/* remote_submit.c - mesh upload and job submission (see remote_submit.h). */
#include "remote_submit.h"

#include <signal.h>
#include <string.h>
#include <unistd.h>

#include "commands.h"
#include "mesh.h"

/* Ctrl-C during an upload: the first press says how to abort (and is passed
 * on to the handler that was there, e.g. the batch's wait, which acts on it
 * once the upload is over); the second stops the transfer. Signal handlers
 * can only reach static storage. */
static volatile sig_atomic_t g_presses, g_abort;
static struct sigaction g_prev;

static void on_sigint(int sig)
{
    if (++g_presses >= 2) {
        g_abort = 1;
        return;
    }
    static const char msg[] = "\nbvhopt: an upload is in progress; Ctrl-C again aborts it\n";
    ssize_t w = write(STDERR_FILENO, msg, sizeof msg - 1);
    (void)w;
    if (!(g_prev.sa_flags & SA_SIGINFO) && g_prev.sa_handler != SIG_DFL &&
        g_prev.sa_handler != SIG_IGN)
        g_prev.sa_handler(sig);
}

int remote_upload(remote *r, const char *file, const char *format, cJSON **mesh, char *why,
                  size_t whylen)
{
    if (why && whylen)
        why[0] = 0;
    char path[96] = "/v1/meshes";
    *mesh = NULL;
    mesh_format mf; /* the CLI takes any case, the API its lower-case names */
    if (format && mesh_format_parse(format, &mf) == 0)
        format = mesh_format_name(mf);
    if (format && strcmp(format, "auto")) {
        char esc[32];
        if (hc_escape(format, esc, sizeof esc)) {
            fprintf(stderr, "bvhopt %s: --format: '%s' is too long\n", r->cmd, format);
            return EXIT_USAGE;
        }
        snprintf(path, sizeof path, "/v1/meshes?format=%s", esc);
    }
    hc_resp resp;
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_sigint;
    sigemptyset(&sa.sa_mask);
    g_presses = g_abort = 0;
    sigaction(SIGINT, &sa, &g_prev);
    r->http.abort_flag = &g_abort;
    int rc = hc_post_file(&r->http, path, "mesh", file, &resp);
    r->http.abort_flag = NULL;
    sigaction(SIGINT, &g_prev, NULL);
    if (g_abort) {
        fprintf(stderr, "bvhopt %s: %s: upload aborted (Ctrl-C twice)\n", r->cmd, file);
        if (why)
            snprintf(why, whylen, "upload aborted");
        hc_resp_free(&resp);
        return 130;
    }
    if (rc && resp.status == 0 && !strncmp(resp.err, "cannot read", 11)) {
        fprintf(stderr, "bvhopt %s: %s\n", r->cmd, resp.err);
        if (why)
            snprintf(why, whylen, "%s", resp.err);
        hc_resp_free(&resp);
        return EXIT_USAGE;
    }
    if (rc || resp.status < 200 || resp.status >= 300) {
        int ex = remote_report(r, &resp, file);
        if (why)
            remote_error_text(r, &resp, why, whylen);
        hc_resp_free(&resp);
        return ex;
    }
    *mesh = cJSON_ParseWithLength(resp.body, resp.len);
    hc_resp_free(&resp);
    if (!rj_str(*mesh, "id")) {
        cJSON_Delete(*mesh);
        *mesh = NULL;
        fprintf(stderr, "bvhopt %s: %s: the server's answer has no mesh id\n", r->cmd, file);
        return EXIT_SERVER;
    }
    return 0;
}

int remote_submit(remote *r, const cJSON *request, const char *mesh_id, const char *label,
                  int quiet, cJSON **job)
{
    *job = NULL;
    cJSON *req = cJSON_Duplicate(request, 1);
    if (!req || !cJSON_AddStringToObject(req, "mesh_id", mesh_id)) {
        cJSON_Delete(req);
        fprintf(stderr, "bvhopt %s: out of memory\n", r->cmd);
        return EXIT_SERVER;
    }
    int ex = remote_json(r, "POST", "/v1/jobs", req, label, NULL, job);
    cJSON_Delete(req);
    if (ex)
        return ex;
    if (!rj_str(*job, "id")) {
        cJSON_Delete(*job);
        *job = NULL;
        fprintf(stderr, "bvhopt %s: %s: the server's answer has no job id\n", r->cmd, label);
        return EXIT_SERVER;
    }
    const cJSON *cl = rj_get(*job, "clamped"), *it;
    if (!quiet && cJSON_IsArray(cl))
        cJSON_ArrayForEach(it, cl) {
            if (!cJSON_IsString(it))
                continue;
            char key[160];
            snprintf(key, sizeof key, "params.%s", it->valuestring);
            fprintf(stderr, "bvhopt %s: note: %s: the server lowered %s to its cap, %.10g\n",
                    r->cmd, label, it->valuestring, rj_num(*job, key));
        }
    return 0;
}
