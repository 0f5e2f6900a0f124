/* main.c - the bvhopt command line: dispatch to subcommands. */
#include <stdio.h>
#include <string.h>

#include "commands.h"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: bvhopt COMMAND [options]\n"
            "\n"
            "In-process commands (no daemon needed):\n"
            "  run MESH [options]      load, build, optimize and render; print a summary or JSON\n"
            "  gen KIND -o FILE.obj    write a generated scene (sphere, grid, soup, hard cases)\n"
            "  trace MESH --rays FILE --out FILE   cast rays from a file, write one hit per ray\n"
            "\n"
            "Run 'bvhopt COMMAND --help' for the options of a command.\n"
            "Exit status: 0 success, 1 job failed, 2 bad usage or input, 3 server or network error.\n");
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        usage(stderr);
        return 2;
    }
    const char *cmd = argv[1];
    if (!strcmp(cmd, "--help") || !strcmp(cmd, "-h") || !strcmp(cmd, "help")) {
        usage(stdout);
        return 0;
    }
    if (!strcmp(cmd, "--version")) {
        printf("bvhopt %s\n", BVHOPT_VERSION);
        return 0;
    }
    if (!strcmp(cmd, "run"))
        return cmd_run(argc - 1, argv + 1);
    if (!strcmp(cmd, "gen"))
        return cmd_gen(argc - 1, argv + 1);
    if (!strcmp(cmd, "trace"))
        return cmd_trace(argc - 1, argv + 1);
    fprintf(stderr, "bvhopt: unknown command '%s' (try 'bvhopt --help')\n", cmd);
    return 2;
}
