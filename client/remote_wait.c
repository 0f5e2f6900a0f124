/* remote_wait.c - polling submitted jobs, the progress display and Ctrl-C
 * (see remote_wait.h). The display goes to stderr; on a terminal the live
 * area (one line per unfinished job) is redrawn in place with ANSI cursor-up
 * and clear-to-end sequences, lines cut to the terminal width so none wraps. */
#include "remote_wait.h"

#include <math.h>
#include <signal.h>
#include <string.h>
#include <sys/ioctl.h>
#include <time.h>
#include <unistd.h>

#include "commands.h"
#include "service_limits.h"

#define PLAIN_EVERY_S 5.0 /* periodic line per running job without a terminal */
#define MAX_FAILED_POLLS 8

/* Signal handlers can only reach static storage. */
static volatile sig_atomic_t g_interrupted;
static struct sigaction g_old_sigint;

static void on_sigint(int sig)
{
    (void)sig;
    g_interrupted = 1;
}

void rwatch_begin(rwatch *w, remote *r, int cancel_on_interrupt, int quiet)
{
    memset(w, 0, sizeof *w);
    w->r = r;
    w->quiet = quiet;
    w->tty = !quiet && isatty(STDERR_FILENO);
    w->cancel_on_interrupt = cancel_on_interrupt;
    w->delay = 0.1;
    g_interrupted = 0;
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_sigint;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0; /* no SA_RESTART: the poll sleep wakes up at once */
    sigaction(SIGINT, &sa, &g_old_sigint);
}

static void clear_live(rwatch *w)
{
    if (w->tty && w->live_lines > 0)
        fprintf(stderr, "\r\033[%dA\033[J", w->live_lines);
    w->live_lines = 0;
}

void rwatch_clear(rwatch *w)
{
    clear_live(w);
}

void rwatch_end(rwatch *w)
{
    clear_live(w);
    fflush(stderr);
    sigaction(SIGINT, &g_old_sigint, NULL);
}

void rjob_init(rjob *j, const char *label)
{
    memset(j, 0, sizeof *j);
    snprintf(j->label, sizeof j->label, "%s", label);
    j->initial_cost = NAN;
}

void rjob_set(rjob *j, cJSON *job)
{
    cJSON_Delete(j->job);
    j->job = job;
    const char *id = rj_str(job, "id");
    if (id && !j->id[0])
        snprintf(j->id, sizeof j->id, "%s", id);
    const char *s = rjob_status(j);
    int fin = job_state_final(s);
    if (fin && !j->final) {
        j->final = 1;
        j->t_final = remote_now();
    }
    double ic = rj_num(job, "result.optimize.initial_cost");
    if (isfinite(ic))
        j->initial_cost = ic;
}

void rjob_free(rjob *j)
{
    cJSON_Delete(j->job);
    j->job = NULL;
}

const char *rjob_status(const rjob *j)
{
    const char *s = rj_str(j->job, "status");
    return s ? s : "";
}

int rjob_done(const rjob *j)
{
    return !strcmp(rjob_status(j), "done");
}

/* Cost of the built tree (history row 0), for the reduction shown while running. */
static void fetch_initial_cost(rwatch *w, rjob *j)
{
    char path[96];
    snprintf(path, sizeof path, "/v1/jobs/%s/history?since=0&limit=1", j->id);
    hc_resp resp;
    if (hc_request(&w->r->http, "GET", path, NULL, NULL, 0, &resp) == 0 && resp.status == 200) {
        cJSON *h = cJSON_ParseWithLength(resp.body, resp.len);
        const cJSON *rows = rj_get(h, "history");
        if (cJSON_IsArray(rows) && cJSON_GetArraySize(rows) > 0) {
            double c = rj_num(cJSON_GetArrayItem(rows, 0), "cost");
            if (isfinite(c))
                j->initial_cost = c;
        }
        cJSON_Delete(h);
    }
    hc_resp_free(&resp);
}

int rwatch_poll(rwatch *w, rjob *jobs, size_t n)
{
    int tried = 0, answered = 0;
    hc_resp last;
    memset(&last, 0, sizeof last);
    for (size_t k = 0; k < n; k++) {
        rjob *j = &jobs[k];
        if (!j->id[0] || j->final)
            continue;
        char path[64];
        snprintf(path, sizeof path, "/v1/jobs/%s", j->id);
        hc_resp resp;
        int rc = hc_request(&w->r->http, "GET", path, NULL, NULL, 0, &resp);
        tried++;
        if (rc || resp.status >= 500) { /* unreachable or busy: retried on the next poll */
            hc_resp_free(&last);
            last = resp;
            continue;
        }
        if (resp.status != 200) {
            char what[64];
            snprintf(what, sizeof what, "job %s", j->id);
            int ex = remote_report(w->r, &resp, what);
            hc_resp_free(&resp);
            hc_resp_free(&last);
            return ex;
        }
        cJSON *job = cJSON_ParseWithLength(resp.body, resp.len);
        hc_resp_free(&resp);
        if (!job)
            continue;
        answered++;
        rjob_set(j, job);
        if (!j->final && isnan(j->initial_cost) && rj_get(job, "progress") &&
            !cJSON_IsNull(rj_get(job, "progress")))
            fetch_initial_cost(w, j);
    }
    if (tried && !answered && last.body) {
        if (++w->failures >= MAX_FAILED_POLLS) {
            clear_live(w);
            int ex = remote_report(w->r, &last, "following the jobs");
            hc_resp_free(&last);
            return ex;
        }
    } else if (answered) {
        w->failures = 0;
    }
    hc_resp_free(&last);
    return 0;
}

static int term_width(void)
{
    struct winsize ws;
    if (ioctl(STDERR_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 20)
        return ws.ws_col;
    return 80;
}

static int term_rows(void)
{
    struct winsize ws;
    if (ioctl(STDERR_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_row > 4)
        return ws.ws_row;
    return 24;
}

/* Fraction of the budget used: the larger of iterations and time. */
static double budget_fraction(const cJSON *job)
{
    double it = rj_num(job, "progress.iteration"), s = rj_num(job, "progress.seconds");
    double max_it = rj_num(job, "params.termination.max_iterations");
    double max_s = rj_num(job, "params.termination.time_limit_s");
    double f = 0;
    if (isfinite(it) && max_it > 0)
        f = it / max_it;
    if (isfinite(s) && max_s > 0 && s / max_s > f)
        f = s / max_s;
    return f < 0 ? 0 : f > 1 ? 1 : f;
}

/* The state of an unfinished job in one line: with a bar (terminal; the
 * label first, the id was printed at submission) or plain (id first). */
static void job_line(const rjob *j, int bar, char *buf, size_t len)
{
    const char *st = rjob_status(j);
    const cJSON *job = j->job;
    int n = bar ? snprintf(buf, len, "%-16.16s ", j->label)
                : snprintf(buf, len, "%s  %s  ", j->id, j->label);
    if (n < 0 || (size_t)n >= len)
        return;
    char *p = buf + n;
    size_t left = len - (size_t)n;
    double it = rj_num(job, "progress.iteration");
    if (strcmp(st, "running") || !isfinite(it)) {
        snprintf(p, left, "%s%s", st[0] ? st : "submitted",
                 !strcmp(st, "running") ? " (building the BVH)" : "");
        return;
    }
    double cost = rj_num(job, "progress.cost"), s = rj_num(job, "progress.seconds");
    char red[32] = "";
    if (isfinite(j->initial_cost) && j->initial_cost > 0 && isfinite(cost))
        snprintf(red, sizeof red, " (%+.2f%%)", 100.0 * (cost - j->initial_cost) / j->initial_cost);
    if (bar) {
        enum { W = 20 };
        double f = budget_fraction(job);
        int fill = (int)lround(f * W);
        char b[W + 1];
        for (int k = 0; k < W; k++)
            b[k] = k < fill ? '#' : '-';
        b[W] = 0;
        snprintf(p, left, "[%s] %3.0f%% it %.0f cost %.6g%s %.1fs  %s", b, 100 * f, it, cost, red,
                 s, j->id);
    } else {
        double max_it = rj_num(job, "params.termination.max_iterations");
        char itbuf[48];
        if (max_it > 0)
            snprintf(itbuf, sizeof itbuf, "%.0f/%.0f", it, max_it);
        else
            snprintf(itbuf, sizeof itbuf, "%.0f", it);
        snprintf(p, left, "running  it %s  cost %.6g%s  %.1f s", itbuf, cost, red, s);
    }
}

void rjob_summary(const rjob *j, char *buf, size_t len)
{
    const cJSON *job = j->job;
    const char *st = rjob_status(j);
    const char *msg = rj_str(job, "error.message");
    double a = rj_num(job, "result.optimize.initial_cost"), b = rj_num(job, "result.final.cost");
    int n;
    if (isfinite(a) && isfinite(b)) {
        n = snprintf(buf, len, "%s: cost %.6g -> %.6g (%+.2f %%), %.0f iterations, %.2f s, stopped: %s",
                     st, a, b, a > 0 ? 100.0 * (b - a) / a : 0.0,
                     rj_num(job, "result.optimize.iterations"),
                     rj_num(job, "result.optimize.seconds"),
                     rj_str(job, "result.optimize.stop_reason") ? rj_str(job, "result.optimize.stop_reason")
                                                               : "?");
        double imp = rj_num(job, "result.render.improvement_pct");
        if (n > 0 && (size_t)n < len && isfinite(imp))
            n += snprintf(buf + n, len - (size_t)n, ", render %.1f %% faster", imp);
    } else {
        n = snprintf(buf, len, "%s", st);
    }
    if (msg && strcmp(st, "done") && n > 0 && (size_t)n < len)
        snprintf(buf + n, len - (size_t)n, " (%s)", msg);
}

void rwatch_draw(rwatch *w, rjob *jobs, size_t n, const char *header)
{
    if (w->quiet)
        return;
    double now = remote_now();
    clear_live(w);
    char line[1024], sum[700];
    for (size_t k = 0; k < n; k++) {
        rjob *j = &jobs[k];
        if (j->final && !j->logged) {
            rjob_summary(j, sum, sizeof sum);
            fprintf(stderr, "%s  %s  %s\n", j->id, j->label, sum);
            j->logged = 1;
        }
    }
    if (w->tty) {
        int width = term_width() - 1, rows = term_rows() - 2, lines = 0;
        size_t active = 0, shown = 0;
        for (size_t k = 0; k < n; k++)
            active += jobs[k].id[0] && !jobs[k].final;
        if (header) {
            fprintf(stderr, "%.*s\n", width, header);
            lines++;
        }
        for (size_t k = 0; k < n; k++) {
            rjob *j = &jobs[k];
            if (!j->id[0] || j->final)
                continue;
            if (lines + 1 >= rows && shown + 1 < active) {
                fprintf(stderr, "... and %zu more\n", active - shown);
                lines++;
                break;
            }
            job_line(j, 1, line, sizeof line);
            fprintf(stderr, "%.*s\n", width, line);
            lines++;
            shown++;
        }
        w->live_lines = lines;
    } else {
        for (size_t k = 0; k < n; k++) {
            rjob *j = &jobs[k];
            if (!j->id[0] || j->final)
                continue;
            const char *st = rjob_status(j);
            if (strcmp(st, j->last_status) || now - j->t_line >= PLAIN_EVERY_S) {
                job_line(j, 0, line, sizeof line);
                fprintf(stderr, "%s\n", line);
                snprintf(j->last_status, sizeof j->last_status, "%s", st);
                j->t_line = now;
            }
        }
    }
    fflush(stderr);
}

void rwatch_sleep(rwatch *w)
{
    if (g_interrupted)
        return;
    struct timespec ts;
    ts.tv_sec = (time_t)w->delay;
    ts.tv_nsec = (long)((w->delay - (double)ts.tv_sec) * 1e9);
    nanosleep(&ts, NULL); /* EINTR on Ctrl-C: handled by the caller */
    double max = w->tty ? 0.5 : 1.0;
    w->delay = w->delay * 1.5 > max ? max : w->delay * 1.5;
}

static void cancel_all(rwatch *w, rjob *jobs, size_t n)
{
    for (size_t k = 0; k < n; k++) {
        rjob *j = &jobs[k];
        if (!j->id[0] || j->final)
            continue;
        char path[64], what[64];
        snprintf(path, sizeof path, "/v1/jobs/%s", j->id);
        snprintf(what, sizeof what, "cancelling %s", j->id);
        cJSON *job = NULL;
        long status = 0;
        if (remote_json(w->r, "DELETE", path, NULL, what, &status, &job) == 0) {
            rjob_set(j, job);
            fprintf(stderr, "%s  %s  %s\n", j->id, j->label,
                    j->final ? "cancelled" : "cancel requested (stopping)");
            j->logged = j->final;
        }
    }
}

int rwatch_interrupted(rwatch *w, rjob *jobs, size_t n)
{
    if (!g_interrupted)
        return 0;
    g_interrupted = 0;
    clear_live(w);
    size_t open = 0;
    for (size_t k = 0; k < n; k++)
        open += jobs[k].id[0] && !jobs[k].final;
    if (open == 0)
        return 130;
    int cancel = w->cancel_on_interrupt;
    if (!cancel && isatty(STDIN_FILENO)) {
        fprintf(stderr,
                "\ninterrupted: %zu job(s) not finished. Cancel them on the server?\n"
                "  [y]es, cancel / [n]o, leave them running / [c]ontinue waiting: ",
                open);
        fflush(stderr);
        char ans[64];
        clearerr(stdin);
        if (fgets(ans, sizeof ans, stdin)) { /* a second Ctrl-C (EINTR) or EOF: leave running */
            if (ans[0] == 'c' || ans[0] == 'C') {
                g_interrupted = 0;
                return 0;
            }
            cancel = ans[0] == 'y' || ans[0] == 'Y';
        } else {
            fprintf(stderr, "\n");
        }
    }
    if (cancel) {
        cancel_all(w, jobs, n);
    } else {
        fprintf(stderr, "bvhopt %s: interrupted; these jobs keep running on the server "
                        "(bvhopt status ID, bvhopt cancel ID):\n",
                w->r->cmd);
        for (size_t k = 0; k < n; k++)
            if (jobs[k].id[0] && !jobs[k].final)
                fprintf(stderr, "  %s  %s\n", jobs[k].id, jobs[k].label);
    }
    return 130;
}
