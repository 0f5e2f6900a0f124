/* cmd_image.c - `bvhopt image JOB -o out.png [--heatmap | --heatmap-before]`:
 * the shaded image of a job's final render, or its heat map after or before
 * optimization. */
#include <string.h>

#include <stdio.h>

#include "commands.h"
#include "remote_fetch.h"

static void image_usage(FILE *f)
{
    fprintf(f, "usage: bvhopt image JOB -o out.png [--heatmap | --heatmap-before]\n"
               "Downloads the shaded image of the job's final render (jobs submitted with\n"
               "--render WxH; the image is the same for every tree).\n"
               "  --heatmap          the nodes-visited heat map of the final tree instead\n"
               "                     (submitted with --keep-heatmap)\n"
               "  --heatmap-before   the heat map of the built tree, before optimization,\n"
               "                     on the same colour scale\n");
    remote_usage(f);
}

int cmd_image(int argc, char **argv)
{
    remote_opts ro = {0};
    const char *id, *out = NULL;
    int heat = 0, before = 0;
    for (int i = 1; i < argc; i++) /* the same flag, for the other tree */
        if (!strcmp(argv[i], "--heatmap-before")) {
            before = 1;
            argv[i] = "--heatmap";
        }
    int ex = remote_fetch_args(argc, argv, "image", image_usage, &ro, &id, &out, NULL, "--heatmap",
                               &heat);
    if (ex)
        return ex < 0 ? 0 : ex;
    char path[96];
    snprintf(path, sizeof path, "/v1/jobs/%s/%s.png", id,
             before ? "heatmap_before" : heat ? "heatmap" : "image");
    return remote_download("image", &ro, id, path, out);
}
