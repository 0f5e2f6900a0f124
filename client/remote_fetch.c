/* remote_fetch.c - the command line and the download shared by the commands
 * about jobs (see remote_fetch.h). */
#include "remote_fetch.h"

#include <stdio.h>
#include <string.h>

#include "cli_args.h"
#include "commands.h"

/* 1 when argv[*i] is one of cl's flags or options with a value (its
 * variable set; *i moved past the value), -1 when the value is missing (after
 * a message), 0 when it is neither. */
static int take_option(const remote_cmdline *cl, int argc, char **argv, int *i)
{
    for (size_t k = 0; k < cl->nflags; k++)
        if (!strcmp(argv[*i], cl->flags[k].name)) {
            *cl->flags[k].set = 1;
            return 1;
        }
    for (size_t k = 0; k < cl->nvalues; k++)
        if (!strcmp(argv[*i], cl->values[k].name))
            return (*cl->values[k].set = cli_value(argc, argv, i)) ? 1 : -1;
    return 0;
}

int remote_fetch_args(int argc, char **argv, const remote_cmdline *cl, remote_opts *ro,
                      const char **ids, int *nids)
{
    const char *cmd = cl->cmd, **out = cl->out, **fmt = cl->fmt;
    int n = 0;
    ids[0] = NULL;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int rc = remote_option(argc, argv, &i, ro);
        if (rc == 0)
            rc = take_option(cl, argc, argv, &i);
        if (rc < 0)
            return EXIT_USAGE;
        if (rc > 0)
            continue;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            cl->usage(stdout);
            return -1;
        } else if (out && (!strcmp(a, "-o") || !strcmp(a, "--output"))) {
            if (!(*out = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
        } else if (fmt && !strcmp(a, "--format")) {
            if (!(*fmt = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
            if (strcmp(*fmt, "json") && strcmp(*fmt, "binary")) {
                fprintf(stderr, "bvhopt %s: --format: '%s' is not json or binary\n", cmd, *fmt);
                return EXIT_USAGE;
            }
        } else if (a[0] == '-' && a[1]) {
            fprintf(stderr, "bvhopt %s: unknown option '%s' (see bvhopt %s --help)\n", cmd, a, cmd);
            return EXIT_USAGE;
        } else if (!nids && n) {
            fprintf(stderr, "bvhopt %s: one job at a time ('%s' and '%s')\n", cmd, ids[0], a);
            return EXIT_USAGE;
        } else if (!remote_check_job_id(cmd, a)) {
            return EXIT_USAGE;
        } else {
            ids[n++] = a;
        }
    }
    if (nids)
        *nids = n;
    if (!n || (out && !*out)) {
        if (n)
            fprintf(stderr, "bvhopt %s: -o FILE is required\n", cmd);
        else
            cl->usage(stderr);
        return EXIT_USAGE;
    }
    return 0;
}

int remote_download(const char *cmd, const remote_opts *ro, const char *id, const char *path,
                    const char *out)
{
    remote r;
    int ex = remote_open(&r, ro, cmd);
    if (ex)
        return ex;
    remote_out o;
    if (remote_out_open(&o, cmd, out)) {
        remote_close(&r);
        return EXIT_USAGE;
    }
    hc_resp resp;
    int rc = hc_download(&r.http, path, o.f, &resp);
    int ok = rc == 0 && resp.status >= 200 && resp.status < 300;
    if (!ok)
        ex = remote_report(&r, &resp, id);
    if (remote_out_close(&o, cmd, ok) && ok)
        ex = EXIT_USAGE;
    hc_resp_free(&resp);
    remote_close(&r);
    return ex;
}
