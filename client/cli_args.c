/* cli_args.c - option value parsing for the CLI (strict: whole token, in range). */
#include "cli_args.h"

#include <errno.h>
#include <math.h>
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

int cli_double(int argc, char **argv, int *i, double min, double max, double *out)
{
    const char *opt = argv[*i], *v = cli_value(argc, argv, i);
    if (!v)
        return -1;
    char *end;
    errno = 0;
    double x = strtod(v, &end);
    if (errno || end == v || *end || !isfinite(x) || x < min || x > max) {
        fprintf(stderr, "bvhopt: %s: '%s' is not a number in [%g, %g]\n", opt, v, min, max);
        return -1;
    }
    *out = x;
    return 0;
}

int cli_size(int argc, char **argv, int *i, uint32_t max, uint32_t *w, uint32_t *h)
{
    const char *opt = argv[*i], *v = cli_value(argc, argv, i);
    if (!v)
        return -1;
    unsigned long a, b;
    char *end;
    errno = 0;
    a = strtoul(v, &end, 10);
    if (errno || end == v || (*end != 'x' && *end != 'X'))
        goto bad;
    const char *s = end + 1;
    b = strtoul(s, &end, 10);
    if (errno || end == s || *end || a < 1 || b < 1 || a > max || b > max)
        goto bad;
    *w = (uint32_t)a;
    *h = (uint32_t)b;
    return 0;
bad:
    fprintf(stderr, "bvhopt: %s: '%s' is not WIDTHxHEIGHT with sides in [1, %u]\n", opt, v, max);
    return -1;
}

int cli_vec3(int argc, char **argv, int *i, double out[3])
{
    const char *opt = argv[*i], *v = cli_value(argc, argv, i);
    if (!v)
        return -1;
    const char *s = v;
    for (int k = 0; k < 3; k++) {
        char *end;
        errno = 0;
        out[k] = strtod(s, &end);
        if (errno || end == s || !isfinite(out[k]) || (k < 2 && *end != ',') || (k == 2 && *end))
            goto bad;
        s = end + 1;
    }
    return 0;
bad:
    fprintf(stderr, "bvhopt: %s: '%s' is not three numbers x,y,z\n", opt, v);
    return -1;
}
