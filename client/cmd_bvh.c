/* cmd_bvh.c - `bvhopt bvh JOB -o FILE [--format json|binary]`: a finished
 * job's BVH, as `bvhopt run --bvh-out` writes it. */
#include <stdio.h>

#include "commands.h"
#include "remote_fetch.h"

static void bvh_usage(FILE *f)
{
    fprintf(f, "usage: bvhopt bvh JOB -o FILE [--format json|binary]\n"
               "Downloads the job's final BVH (the format of 'bvhopt run --bvh-out'; '-o -'\n"
               "writes to stdout).\n"
               "  --format F         json (default) or binary\n");
    remote_usage(f);
}

int cmd_bvh(int argc, char **argv)
{
    remote_opts ro = {0};
    const char *id, *out = NULL, *fmt = "json";
    remote_cmdline cl = {.cmd = "bvh", .usage = bvh_usage, .out = &out, .fmt = &fmt};
    int ex = remote_fetch_args(argc, argv, &cl, &ro, &id, NULL);
    if (ex)
        return ex < 0 ? 0 : ex;
    char path[96];
    snprintf(path, sizeof path, "/v1/jobs/%s/bvh?format=%s", id, fmt);
    return remote_download("bvh", &ro, id, path, out);
}
