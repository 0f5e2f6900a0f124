/* remote_fetch.c - the command line and the download shared by `bvhopt bvh`,
 * `image` and `render` (see remote_fetch.h). */
#include "remote_fetch.h"

#include <stdio.h>
#include <string.h>

#include "cli_args.h"
#include "commands.h"

int remote_fetch_args(int argc, char **argv, const char *cmd, void (*usage)(FILE *),
                      remote_opts *ro, const char **id, const char **out, const char **fmt,
                      const char *flag_name, int *flag)
{
    *id = NULL;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int rc = remote_option(argc, argv, &i, ro);
        if (rc < 0)
            return EXIT_USAGE;
        if (rc > 0)
            continue;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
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
        } else if (flag && !strcmp(a, flag_name)) {
            *flag = 1;
        } else if (a[0] == '-' && a[1]) {
            fprintf(stderr, "bvhopt %s: unknown option '%s' (see bvhopt %s --help)\n", cmd, a, cmd);
            return EXIT_USAGE;
        } else if (*id) {
            fprintf(stderr, "bvhopt %s: one job at a time ('%s' and '%s')\n", cmd, *id, a);
            return EXIT_USAGE;
        } else if (!remote_check_job_id(cmd, a)) {
            return EXIT_USAGE;
        } else {
            *id = a;
        }
    }
    if (!*id || (out && !*out)) {
        if (*id)
            fprintf(stderr, "bvhopt %s: -o FILE is required\n", cmd);
        else
            usage(stderr);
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
