/* cmd_gen.c - `bvhopt gen KIND [--tris N] [--seed S] -o FILE.obj`. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli_args.h"
#include "commands.h"
#include "gen.h"

static void gen_usage(FILE *f)
{
    fprintf(f,
            "usage: bvhopt gen KIND [--tris N] [--seed S] -o FILE.obj\n"
            "  KIND      one of: %s\n"
            "  --tris N  about N triangles (default 10000)\n"
            "  --seed S  generator seed (default 1)\n"
            "  -o FILE   output OBJ file ('-' for stdout)\n",
            gen_kinds());
}

int cmd_gen(int argc, char **argv)
{
    const char *kind = NULL, *out = NULL;
    uint64_t tris = 10000, seed = 1;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            gen_usage(stdout);
            return 0;
        } else if (!strcmp(a, "--tris")) {
            if (cli_u64(argc, argv, &i, 1, 0x7fffffff, &tris))
                return EXIT_USAGE;
        } else if (!strcmp(a, "--seed")) {
            if (cli_u64(argc, argv, &i, 0, UINT64_MAX, &seed))
                return EXIT_USAGE;
        } else if (!strcmp(a, "-o")) {
            if (!(out = cli_value(argc, argv, &i)))
                return EXIT_USAGE;
        } else if (a[0] == '-' && a[1]) {
            fprintf(stderr, "bvhopt gen: unknown option '%s'\n", a);
            return EXIT_USAGE;
        } else if (!kind) {
            kind = a;
        } else {
            fprintf(stderr, "bvhopt gen: unexpected argument '%s'\n", a);
            return EXIT_USAGE;
        }
    }
    if (!kind || !out) {
        gen_usage(stderr);
        return EXIT_USAGE;
    }
    char err[256];
    gen_mesh g;
    if (gen_scene(kind, (uint32_t)tris, seed, &g, err, sizeof err)) {
        fprintf(stderr, "bvhopt gen: %s\n", err);
        return EXIT_USAGE;
    }
    FILE *f = strcmp(out, "-") ? fopen(out, "wb") : stdout;
    if (!f) {
        fprintf(stderr, "bvhopt gen: cannot write %s: %s\n", out, strerror(errno));
        gen_free(&g);
        return EXIT_USAGE;
    }
    int rc = gen_write_obj(&g, f, err, sizeof err);
    if (f != stdout && fclose(f) != 0 && !rc)
        rc = snprintf(err, sizeof err, "close failed: %s", strerror(errno)) > 0;
    gen_free(&g);
    if (rc) {
        fprintf(stderr, "bvhopt gen: %s: %s\n", out, err);
        if (f != stdout)
            remove(out);
        return EXIT_USAGE;
    }
    return 0;
}
