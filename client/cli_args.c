/* cli_args.c - option value parsing for the CLI (strict: whole token, in range). */
#include "cli_args.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const char *cli_value(int argc, char **argv, int *i)
{
    if (*i + 1 >= argc) {
        fprintf(stderr, "bvhopt: option %s needs a value\n", argv[*i]);
        return NULL;
    }
    (*i)++;
    return argv[*i];
}

int cli_u64(int argc, char **argv, int *i, uint64_t min, uint64_t max, uint64_t *out)
{
    const char *opt = argv[*i], *v = cli_value(argc, argv, i);
    if (!v)
        return -1;
    char *end;
    errno = 0;
    unsigned long long x = strtoull(v, &end, 10);
    if (errno || end == v || *end || v[0] == '-' || x < min || x > max) {
        fprintf(stderr, "bvhopt: %s: '%s' is not an integer in [%llu, %llu]\n", opt, v,
                (unsigned long long)min, (unsigned long long)max);
        return -1;
    }
    *out = x;
    return 0;
}
