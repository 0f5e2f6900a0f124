/* cmd_image.c - `bvhopt image JOB -o out.png [--heatmap]`: the shaded image
 * (or the heat map) of a job's final render. */
#include <stdio.h>

#include "commands.h"
#include "remote_fetch.h"

static void image_usage(FILE *f)
{
    fprintf(f, "usage: bvhopt image JOB -o out.png [--heatmap]\n"
               "Downloads the shaded image of the job's final render (jobs submitted with\n"
               "--render WxH).\n"
               "  --heatmap          the nodes-visited heat map instead (submitted with\n"
               "                     --keep-heatmap)\n");
    remote_usage(f);
}

int cmd_image(int argc, char **argv)
{
    remote_opts ro = {0};
    const char *id, *out = NULL;
    int heat = 0;
    int ex = remote_fetch_args(argc, argv, "image", image_usage, &ro, &id, &out, NULL, "--heatmap",
                               &heat);
    if (ex)
        return ex < 0 ? 0 : ex;
    char path[96];
    snprintf(path, sizeof path, "/v1/jobs/%s/%s.png", id, heat ? "heatmap" : "image");
    return remote_download("image", &ro, id, path, out);
}
