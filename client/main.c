/* main.c - the bvhopt command line: dispatch to subcommands. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "commands.h"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: bvhopt [--server URL] [--token T] [--retries N] COMMAND [options]\n"
            "\n"
            "In-process commands (no daemon needed):\n"
            "  run MESH [options]      load, build, optimize and render; print a summary or JSON\n"
            "  gen KIND -o FILE.obj    write a generated scene (sphere, grid, soup, hard cases)\n"
            "  trace MESH --rays FILE --out FILE   cast rays from a file, write one hit per ray\n"
            "\n"
            "Remote commands (talk to bvhoptd):\n"
            "  submit MESH... [options] [--wait]   upload meshes, one job each; print the ids\n"
            "  status JOB... [--json]              state, progress and result of jobs\n"
            "  list [--status S] [--json]          the server's jobs\n"
            "  cancel JOB...                       cancel queued or running jobs\n"
            "  history JOB [--csv|--json] [--plot out.svg]   cost history (and its plot)\n"
            "  bvh JOB -o FILE [--format json|binary]        download the optimized BVH\n"
            "  render JOB [--json]                 render statistics before / after\n"
            "  image JOB -o out.png                the shaded image of the final render\n"
            "  batch DIR|LIST [options]            optimize many meshes, print a summary table\n"
            "  Server: --server URL, else $BVHOPT_SERVER, else http://127.0.0.1:8080;\n"
            "  token: --token T, else $BVHOPT_TOKEN.\n"
            "\n"
            "Run 'bvhopt COMMAND --help' for the options of a command.\n"
            "Exit status: 0 success, 1 job failed, 2 bad usage or input, 3 server or network error\n"
            "(130: interrupted while waiting for remote jobs).\n");
}

typedef int (*command_fn)(int argc, char **argv);

static const struct {
    const char *name;
    command_fn fn;
    int remote;
} COMMANDS[] = {
    {"run", cmd_run, 0},         {"gen", cmd_gen, 0},         {"trace", cmd_trace, 0},
    {"submit", cmd_submit, 1},   {"status", cmd_status, 1},   {"list", cmd_list, 1},
    {"cancel", cmd_cancel, 1},   {"history", cmd_history, 1}, {"bvh", cmd_bvh, 1},
    {"render", cmd_render, 1},   {"image", cmd_image, 1},     {"batch", cmd_batch, 1},
};

int main(int argc, char **argv)
{
    /* connection options before the command move behind its name */
    int g = 1;
    while (g + 1 < argc && (!strcmp(argv[g], "--server") || !strcmp(argv[g], "--token") ||
                            !strcmp(argv[g], "--retries")))
        g += 2;
    if (g < argc && (!strcmp(argv[g], "--server") || !strcmp(argv[g], "--token") ||
                     !strcmp(argv[g], "--retries"))) {
        fprintf(stderr, "bvhopt: option %s needs a value\n", argv[g]);
        return 2;
    }
    if (g >= argc) {
        usage(stderr);
        return 2;
    }
    const char *cmd = argv[g];
    if (!strcmp(cmd, "--help") || !strcmp(cmd, "-h") || !strcmp(cmd, "help")) {
        usage(stdout);
        return 0;
    }
    if (!strcmp(cmd, "--version")) {
        printf("bvhopt %s\n", BVHOPT_VERSION);
        return 0;
    }
    for (size_t k = 0; k < sizeof COMMANDS / sizeof COMMANDS[0]; k++) {
        if (strcmp(cmd, COMMANDS[k].name))
            continue;
        if (g == 1)
            return COMMANDS[k].fn(argc - 1, argv + 1);
        if (!COMMANDS[k].remote) {
            fprintf(stderr,
                    "bvhopt: --server, --token and --retries apply to the remote commands, "
                    "not %s\n",
                    cmd);
            return 2;
        }
        char **v = malloc(sizeof *v * (size_t)argc);
        if (!v)
            return 2;
        int n = 0;
        v[n++] = argv[g];
        for (int k2 = 1; k2 < g; k2++)
            v[n++] = argv[k2];
        for (int k2 = g + 1; k2 < argc; k2++)
            v[n++] = argv[k2];
        int rc = COMMANDS[k].fn(n, v);
        free(v);
        return rc;
    }
    fprintf(stderr, "bvhopt: unknown command '%s' (try 'bvhopt --help')\n", cmd);
    return 2;
}
