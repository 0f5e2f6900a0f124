/* cmd_image.c - `bvhopt image JOB -o out.png [--heatmap | --heatmap-before]`:
 * the shaded image of a job's final render, or its heat map after or before
 * optimization. */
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
    remote_flag flags[] = {{"--heatmap", &heat}, {"--heatmap-before", &before}};
    remote_cmdline cl = {.cmd = "image", .usage = image_usage, .out = &out, .flags = flags,
                         .nflags = sizeof flags / sizeof *flags};
    int ex = remote_fetch_args(argc, argv, &cl, &ro, &id, NULL);
    if (ex)
        return ex < 0 ? 0 : ex;
    char path[96];
    snprintf(path, sizeof path, "/v1/jobs/%s/%s.png", id,
             before ? "heatmap_before" : heat ? "heatmap" : "image");
    return remote_download("image", &ro, id, path, out);
}
