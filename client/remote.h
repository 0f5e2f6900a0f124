/* remote.h - what the remote commands (submit, status, list, cancel, history,
 * bvh, render, image, batch) share: the connection options (--server,
 * --token and their environment variables), requests whose JSON answers are
 * parsed with cJSON, small accessors for those answers, and the mapping of
 * failures to exit statuses with the server's own error message.
 *
 * Exit statuses (commands.h): 1 a job failed, 2 bad usage or input (also a
 * mesh or job parameters the server rejected: HTTP 400, 413, 415, 422),
 * 3 server or network error (unreachable, timeout, 401, 404, 409, 429, 5xx). */
#ifndef BVHOPT_REMOTE_H
#define BVHOPT_REMOTE_H

#include <cJSON.h>
#include <stdio.h>

#include "http_client.h"

#define REMOTE_DEFAULT_SERVER "http://127.0.0.1:8080"

typedef struct remote_opts {
    const char *server; /* NULL: $BVHOPT_SERVER, else REMOTE_DEFAULT_SERVER */
    const char *token;  /* NULL: $BVHOPT_TOKEN, else none */
    int retries_given;  /* --retries N was given (else HC_RETRIES_DEFAULT) */
    int retries;        /* retries of an answer 429 / 503 (http_client.h) */
} remote_opts;

typedef struct remote {
    hc_conn http;
    const char *cmd;    /* the command, for messages ("bvhopt CMD: ...") */
} remote;

/* If argv[*i] is --server URL, --token T or --retries N, takes it (and its value) into o,
 * advances *i and returns 1; 0 if it is not; -1 after a message. */
int remote_option(int argc, char **argv, int *i, remote_opts *o);

/* Prints the help text of the connection options and the exit statuses. */
void remote_usage(FILE *f);

/* Opens the connection described by o (and the environment). 0, or
 * EXIT_USAGE after a message (bad URL). */
int remote_open(remote *r, const remote_opts *o, const char *cmd);
void remote_close(remote *r);

/* The exit status for a non-2xx HTTP status (0 = no answer): see above. */
int remote_exit_status(long status);

/* The message for a failed request into buf: the server's error message,
 * field and code ("... (HTTP 422 invalid_mesh)") or the transport error. */
void remote_error_text(const remote *r, const hc_resp *resp, char *buf, size_t len);

/* Prints "bvhopt CMD: WHAT: <server message> (HTTP <status> <code>)" (or the
 * transport error) to stderr and returns the exit status for it. */
int remote_report(const remote *r, const hc_resp *resp, const char *what);

/* METHOD path with an optional JSON body. On a 2xx answer stores the parsed
 * JSON in *out (when out is not NULL; the caller deletes it), the status in
 * *status (may be NULL) and returns 0; otherwise reports (what names the
 * object of the request) and returns the exit status. */
int remote_json(remote *r, const char *method, const char *path, const cJSON *body,
                const char *what, long *status, cJSON **out);

/* 1 if id looks like a job id (j_ + 20 base32 characters). */
int remote_job_id_ok(const char *id);
/* As remote_job_id_ok, printing "bvhopt CMD: 'ID' is not a job id" when not. */
int remote_check_job_id(const char *cmd, const char *id);

/* Accessors on parsed answers; path is dotted ("result.final.cost"). */
const cJSON *rj_get(const cJSON *o, const char *path);
double rj_num(const cJSON *o, const char *path);       /* NAN when absent / not a number */
const char *rj_str(const cJSON *o, const char *path);  /* NULL when absent / not a string */
int rj_true(const cJSON *o, const char *path);         /* 1 only for true */

/* remote_json.c: j as JSON text with exact numbers (the shortest form that
 * reads back as the same double), compact or pretty; NULL when out of
 * memory (caller frees). remote_print_json prints it, pretty, to stdout:
 * 0, or EXIT_SERVER when stdout fails. */
char *remote_json_text(const cJSON *j, int pretty);
int remote_print_json(const cJSON *j);

/* Formats x into buf as the shortest "%.Ng" that reads back as x ("null"
 * when not finite): exact and readable CSV and table numbers. */
const char *remote_fmt_num(char *buf, size_t len, double x);

/* Seconds from a monotonic clock. */
double remote_now(void);

/* Writes a downloaded body through a temporary file renamed into place
 * (path "-" = stdout): opens it; remote_out_close commits (ok) or removes it.
 * Return 0, or -1 after a message naming the file. */
typedef struct remote_out {
    FILE *f;
    char tmp[4200];
    const char *path;
} remote_out;
int remote_out_open(remote_out *o, const char *cmd, const char *path);
int remote_out_close(remote_out *o, const char *cmd, int ok);

#endif
