/* remote_batch.c - submitting, following and printing a server-side batch
 * (see remote_batch.h). */
#include "remote_batch.h"

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/random.h>
#include <time.h>
#include <unistd.h>

#include "commands.h"

int rbatch_id_ok(const char *id)
{
    if (strlen(id) != 22 || id[0] != 'b' || id[1] != '_')
        return 0;
    for (int k = 2; k < 22; k++)
        if (!((id[k] >= 'a' && id[k] <= 'z') || (id[k] >= '2' && id[k] <= '7')))
            return 0;
    return 1;
}

static void sleep_s(double s)
{
    struct timespec ts = {(time_t)s, (long)((s - (double)(time_t)s) * 1e9)};
    nanosleep(&ts, NULL); /* EINTR on Ctrl-C: the caller looks at the flag */
}

int rbatch_submit(remote *r, const cJSON *body, cJSON **batch)
{
    *batch = NULL;
    unsigned char rnd[16];
    size_t got = 0;
    while (got < sizeof rnd) {
        ssize_t n = getrandom(rnd + got, sizeof rnd - got, 0);
        if (n < 0 && errno != EINTR) {
            fprintf(stderr, "bvhopt %s: no random bytes for the Idempotency-Key\n", r->cmd);
            return EXIT_SERVER;
        }
        got += n > 0 ? (size_t)n : 0;
    }
    char header[64];
    int p = snprintf(header, sizeof header, "Idempotency-Key: bvhopt-");
    for (size_t k = 0; k < sizeof rnd; k++)
        p += snprintf(header + p, sizeof header - (size_t)p, "%02x", rnd[k]);
    char *text = remote_json_text(body, 0);
    if (!text) {
        fprintf(stderr, "bvhopt %s: out of memory\n", r->cmd);
        return EXIT_SERVER;
    }
    hc_resp resp;
    int rc = -1;
    r->http.extra_header = header;
    for (int attempt = 1; attempt <= 3; attempt++) {
        rc = hc_request(&r->http, "POST", "/v1/batches", "application/json", text, strlen(text),
                        &resp);
        /* no answer at all (429 and 503 are retried inside hc_request) */
        int again = rc && resp.status == 0 && strcmp(resp.err, "aborted");
        if (!again || attempt == 3)
            break;
        hc_resp_free(&resp);
        sleep_s(attempt); /* the same key: the server creates the batch at most once */
    }
    r->http.extra_header = NULL;
    free(text);
    if (rc || resp.status < 200 || resp.status >= 300) {
        int ex = remote_report(r, &resp, "submitting the batch");
        hc_resp_free(&resp);
        return ex;
    }
    *batch = cJSON_ParseWithLength(resp.body, resp.len);
    hc_resp_free(&resp);
    if (!rj_str(*batch, "id") || !rbatch_id_ok(rj_str(*batch, "id"))) {
        cJSON_Delete(*batch);
        *batch = NULL;
        fprintf(stderr, "bvhopt %s: the server's answer has no batch id\n", r->cmd);
        return EXIT_SERVER;
    }
    return 0;
}

/* ---- following ---- */

/* Signal handlers can only reach static storage. */
static volatile sig_atomic_t g_interrupted;

static void on_sigint(int sig)
{
    (void)sig;
    g_interrupted = 1;
}

static void fmt_eta(double s, char *buf, size_t len)
{
    if (!isfinite(s))
        snprintf(buf, len, "ETA -");
    else if (s < 60)
        snprintf(buf, len, "ETA %.0f s", s);
    else if (s < 3600)
        snprintf(buf, len, "ETA %d min %02d s", (int)(s / 60), (int)fmod(s, 60));
    else
        snprintf(buf, len, "ETA %d h %02d min", (int)(s / 3600), (int)fmod(s / 60, 60));
}

static void progress_line(const cJSON *b, char *buf, size_t len)
{
    double tot = rj_num(b, "total");
    double done = rj_num(b, "counts.done"), failed = rj_num(b, "counts.failed");
    double canc = rj_num(b, "counts.cancelled"), intr = rj_num(b, "counts.interrupted");
    double run = rj_num(b, "counts.running"), q = rj_num(b, "counts.queued");
    char eta[48];
    fmt_eta(rj_num(b, "eta_s"), eta, sizeof eta);
    int bar = 20, fill = (int)(bar * rj_num(b, "progress") + 0.5);
    if (fill < 0 || fill > bar)
        fill = 0;
    char bars[32];
    for (int k = 0; k < bar; k++)
        bars[k] = k < fill ? '#' : '.';
    bars[bar] = 0;
    snprintf(buf, len, "%s [%s] %.0f/%.0f finished: %.0f done, %.0f not done; %.0f running, "
                       "%.0f queued; %s",
             rj_str(b, "id") ? rj_str(b, "id") : "?", bars, done + failed + canc + intr, tot,
             done, failed + canc + intr, run, q, eta);
}

static int is_final(const char *status)
{
    return status && (!strcmp(status, "done") || !strcmp(status, "failed") ||
                      !strcmp(status, "cancelled"));
}

/* After Ctrl-C: 0 to go on waiting, 130 once the batch was cancelled or left. */
static int interrupted(remote *r, const char *id, int cancel)
{
    g_interrupted = 0;
    if (!cancel && isatty(STDIN_FILENO)) {
        fprintf(stderr, "\ninterrupted: cancel batch %s on the server?\n"
                        "  [y]es, cancel / [n]o, leave it running / [c]ontinue waiting: ",
                id);
        fflush(stderr);
        char ans[64];
        clearerr(stdin);
        if (fgets(ans, sizeof ans, stdin)) { /* a second Ctrl-C (EINTR) or EOF: leave it */
            if (ans[0] == 'c' || ans[0] == 'C')
                return 0;
            cancel = ans[0] == 'y' || ans[0] == 'Y';
        } else {
            fprintf(stderr, "\n");
        }
    }
    if (cancel) {
        char path[64];
        snprintf(path, sizeof path, "/v1/batches/%s", id);
        cJSON *b = NULL;
        if (remote_json(r, "DELETE", path, NULL, "cancelling the batch", NULL, &b) == 0)
            fprintf(stderr, "bvhopt %s: batch %s cancelled (%s)\n", r->cmd, id,
                    rj_str(b, "status") ? rj_str(b, "status") : "?");
        cJSON_Delete(b);
    } else {
        fprintf(stderr, "bvhopt %s: interrupted; batch %s keeps running on the server: "
                        "bvhopt batch --resume %s\n",
                r->cmd, id, id);
    }
    return 130;
}

int rbatch_follow(remote *r, const char *id, int cancel_on_interrupt, int quiet,
                  cJSON **final)
{
    if (final)
        *final = NULL;
    int tty = !quiet && isatty(STDERR_FILENO);
    struct sigaction sa, old;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_sigint;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0; /* no SA_RESTART: the poll sleep wakes up at once */
    g_interrupted = 0;
    sigaction(SIGINT, &sa, &old);
    char path[64], line[256], last[256] = "";
    snprintf(path, sizeof path, "/v1/batches/%s", id);
    double t_line = 0, delay = 0.2;
    int failures = 0, ex = 0;
    cJSON *b = NULL;
    for (;;) {
        if (g_interrupted) {
            if (tty)
                fprintf(stderr, "\r\033[K");
            if ((ex = interrupted(r, id, cancel_on_interrupt)))
                break;
        }
        hc_resp resp;
        int rc = hc_request(&r->http, "GET", path, NULL, NULL, 0, &resp);
        if (rc || resp.status != 200) {
            /* a daemon restarting or a database away: a few polls before giving up */
            if ((rc && resp.status == 0) || resp.status == 503) {
                if (++failures <= 8) {
                    hc_resp_free(&resp);
                    sleep_s(1.0);
                    continue;
                }
            }
            if (tty)
                fprintf(stderr, "\r\033[K");
            ex = remote_report(r, &resp, id);
            hc_resp_free(&resp);
            break;
        }
        failures = 0;
        cJSON_Delete(b);
        b = cJSON_ParseWithLength(resp.body, resp.len);
        hc_resp_free(&resp);
        if (!b) {
            fprintf(stderr, "bvhopt %s: %s: the server's answer is not JSON\n", r->cmd, id);
            ex = EXIT_SERVER;
            break;
        }
        progress_line(b, line, sizeof line);
        double now = remote_now();
        if (tty) {
            fprintf(stderr, "\r\033[K%s", line);
            fflush(stderr);
        } else if (!quiet) {
            /* plain lines: when anything but the ETA changed, or every 5 s */
            const char *cut = strstr(line, "; ETA");
            int n = cut ? (int)(cut - line) : (int)strlen(line);
            if ((int)strlen(last) != n || strncmp(line, last, (size_t)n) || now - t_line >= 5) {
                fprintf(stderr, "%s\n", line);
                t_line = now;
                snprintf(last, sizeof last, "%.*s", n, line);
            }
        }
        if (is_final(rj_str(b, "status")))
            break;
        if (!g_interrupted)
            sleep_s(delay);
        delay = delay * 1.5 > 1.0 ? 1.0 : delay * 1.5;
    }
    if (tty)
        fprintf(stderr, "\n");
    sigaction(SIGINT, &old, NULL);
    if (final && !ex)
        *final = b;
    else
        cJSON_Delete(b);
    return ex;
}

/* ---- the table ---- */

static const char *cell(char *buf, size_t len, const char *fmt, const cJSON *row,
                        const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(row, key);
    if (!cJSON_IsNumber(v))
        snprintf(buf, len, "-");
    else
        snprintf(buf, len, fmt, v->valuedouble);
    return buf;
}

static const char *pair(char *buf, size_t len, const cJSON *row, const char *a, const char *b)
{
    char x[24], y[24];
    snprintf(buf, len, "%s -> %s", cell(x, sizeof x, "%.2f", row, a),
             cell(y, sizeof y, "%.2f", row, b));
    return buf;
}

static void print_text(const cJSON *t)
{
    const cJSON *rows = rj_get(t, "rows"), *row;
    int w = 5;
    cJSON_ArrayForEach(row, rows) {
        const char *s = rj_str(row, "scene");
        if (s && (int)strlen(s) > w)
            w = (int)strlen(s);
    }
    if (w > 40)
        w = 40;
    printf("%-*s  %9s  %-9s  %12s  %12s  %8s  %8s  %8s  %7s  %-14s  %7s  %7s  %-14s  %-14s\n", w,
           "SCENE", "TRIS", "STATUS", "COST BEFORE", "COST AFTER", "CHANGE%", "BUILD S", "OPT S",
           "ITERS", "STOP", "FAST%", "BINARY%", "NODES/RAY FAST", "NODES/RAY BIN");
    int n = 0, done = 0, nchg = 0;
    double sum = 0;
    cJSON_ArrayForEach(row, rows) {
        char c[9][64];
        const char *st = rj_str(row, "status") ? rj_str(row, "status") : "?";
        const char *stop = rj_str(row, "stop_reason");
        printf("%-*.*s  %9s  %-9s  %12s  %12s  %8s  %8s  %8s  %7s  %-14s  %7s  %7s  %-14s  "
               "%-14s\n",
               w, w, rj_str(row, "scene") ? rj_str(row, "scene") : "?",
               cell(c[0], 64, "%.0f", row, "triangles"), st,
               cell(c[1], 64, "%.6g", row, "cost_before"), cell(c[2], 64, "%.6g", row, "cost_after"),
               cell(c[3], 64, "%+.2f", row, "change_pct"),
               cell(c[4], 64, "%.3f", row, "build_seconds"),
               cell(c[5], 64, "%.3f", row, "optimize_seconds"),
               cell(c[6], 64, "%.0f", row, "iterations"), stop ? stop : "-",
               cell(c[7], 64, "%+.1f", row, "render_gain_fast_pct"),
               cell(c[8], 64, "%+.1f", row, "render_gain_binary_pct"),
               pair(c[0], 64, row, "nodes_per_ray_fast_before", "nodes_per_ray_fast_after"),
               pair(c[1], 64, row, "nodes_per_ray_binary_before", "nodes_per_ray_binary_after"));
        n++;
        if (!strcmp(st, "done")) {
            done++;
            double x = rj_num(row, "change_pct");
            if (isfinite(x))
                sum += x, nchg++;
        }
    }
    printf("batch %s: %d scene(s), %d done, %d not done", rj_str(t, "batch_id"), n, done,
           n - done);
    if (nchg)
        printf("; mean cost change %+.2f %%", sum / nchg);
    printf("\n");
}

int rbatch_print_table(remote *r, const char *id, int format)
{
    char path[96];
    snprintf(path, sizeof path, "/v1/batches/%s/table%s", id,
             format == RB_CSV ? "?format=csv" : "");
    hc_resp resp;
    int rc = hc_request(&r->http, "GET", path, NULL, NULL, 0, &resp);
    if (rc || resp.status != 200) {
        int ex = remote_report(r, &resp, "the batch's table");
        hc_resp_free(&resp);
        return ex;
    }
    int ex = 0;
    if (format == RB_CSV) {
        if (fwrite(resp.body, 1, resp.len, stdout) != resp.len)
            ex = EXIT_SERVER;
    } else {
        cJSON *t = cJSON_ParseWithLength(resp.body, resp.len);
        if (!t) {
            fprintf(stderr, "bvhopt %s: the table is not JSON\n", r->cmd);
            ex = EXIT_SERVER;
        } else if (format == RB_JSON) {
            ex = remote_print_json(t);
        } else {
            print_text(t);
        }
        cJSON_Delete(t);
    }
    hc_resp_free(&resp);
    return ex;
}
