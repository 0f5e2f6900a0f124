/* cli_job.c - the job options of `run`, `trace`, `submit` and `batch`, read
 * from core's parameter table (params.h): each row with a CLI option is one
 * option (rows sharing an option take one value, the parts joined by the
 * row's separator), and --help lists them in table order. */
#include "cli_job.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli_args.h"
#include "params.h"

/* The rows an option sets: the first row with that option and the rows right
 * after it that share it. Returns how many (0 when no row has it). */
static int rows_of(const char *opt, const param_def **rows, int max)
{
    int n = 0;
    for (int i = PARAM_NONE + 1; i < PARAM_COUNT && n < max; i++) {
        const param_def *d = param_get((param_id)i);
        if (d->cli && !strcmp(d->cli, opt))
            rows[n++] = d;
        else if (n)
            break;
    }
    return n;
}

static void default_text(const param_def *d, char *buf, size_t len)
{
    if (d->type == PT_ENUM)
        snprintf(buf, len, "%s", d->names((int)d->def));
    else if (d->type == PT_BOOL)
        snprintf(buf, len, "%s", d->def ? "on" : "off");
    else
        snprintf(buf, len, "%.15g", d->def);
}

void cli_job_usage(FILE *f)
{
    fprintf(f, "Job options (the API's job parameters, core/params_table.h):\n");
    for (int i = PARAM_NONE + 1; i < PARAM_COUNT; i++) {
        const param_def *rows[4];
        const param_def *d = param_get((param_id)i);
        if (!d->cli || (i > 1 && param_get((param_id)(i - 1))->cli &&
                        !strcmp(param_get((param_id)(i - 1))->cli, d->cli)))
            continue;
        int n = rows_of(d->cli, rows, 4);
        char head[64], names[128] = "", def[96] = "";
        snprintf(head, sizeof head, "%s%s%s", d->cli, d->meta ? " " : "", d->meta ? d->meta : "");
        if (d->type == PT_ENUM) {
            char list[100];
            param_enum_list(d, " | ", list, sizeof list);
            snprintf(names, sizeof names, ": %s", list);
        }
        /* no default for options that switch something on or have none */
        if (d->type != PT_VEC3 && !(d->flags & PF_SWITCH) && !(n > 1 && d->sets >= 0)) {
            size_t k = (size_t)snprintf(def, sizeof def, " (default ");
            for (int r = 0; r < n && k < sizeof def; r++) {
                if (r)
                    def[k++] = PF_SEP_OF(d->flags);
                default_text(rows[r], def + k, sizeof def - k);
                k += strlen(def + k);
            }
            snprintf(def + k, sizeof def - k, ")");
        }
        fprintf(f, "  %-18s %s%s%s\n", head, d->help, names, def);
    }
}

/* Parses text[0, n) as a value of the scalar row d into *out; 0 or -1. */
static int scalar(const param_def *d, const char *text, size_t n, double *out)
{
    char tok[64];
    if (n == 0 || n >= sizeof tok)
        return -1;
    memcpy(tok, text, n);
    tok[n] = 0;
    char *end;
    errno = 0;
    double x;
    if (d->type == PT_UINT) {
        if (tok[0] < '0' || tok[0] > '9')
            return -1;
        x = (double)strtoull(tok, &end, 10);
    } else {
        x = strtod(tok, &end);
    }
    if (errno || *end || !param_in_range(d, x))
        return -1;
    *out = x;
    return 0;
}

static int bad_value(const char *opt, const char *v, const param_def *const *rows, int n)
{
    char want[256] = "";
    size_t k = 0;
    for (int r = 0; r < n && k < sizeof want; r++) {
        const param_def *d = rows[r];
        char range[64];
        param_range_text(d, range, sizeof range);
        k += (size_t)snprintf(want + k, sizeof want - k, "%s%s %s", r ? ", " : "",
                              d->type == PT_UINT ? "an integer in" : "a number in", range);
    }
    if (n > 1)
        fprintf(stderr, "bvhopt: %s: '%s' is not %s (%s)\n", opt, v, rows[0]->meta, want);
    else
        fprintf(stderr, "bvhopt: %s: '%s' is not %s\n", opt, v, want);
    return -1;
}

int cli_job_option(int argc, char **argv, int *i, job_params *p)
{
    const char *a = argv[*i], *v;
    const param_def *rows[4];
    int n = rows_of(a, rows, 4);
    if (n == 0)
        return 0;
    const param_def *d = rows[0];
    uint64_t given = 0;
    for (int r = 0; r < n; r++)
        given |= PARAM_BIT(rows[r]->id);
    if (d->type == PT_BOOL && (d->flags & PF_SWITCH)) {
        param_set_int(p, d, 1);
        param_apply_given(p, given);
        return 1;
    }
    if (!(v = cli_value(argc, argv, i)))
        return -1;
    switch (d->type) {
    case PT_BOOL:
        if (strcmp(v, "on") && strcmp(v, "off")) {
            fprintf(stderr, "bvhopt: %s: '%s' is not on or off\n", a, v);
            return -1;
        }
        param_set_int(p, d, !strcmp(v, "on"));
        break;
    case PT_ENUM: {
        int e = param_enum_parse(d, v, 1); /* the CLI takes any case */
        if (e < 0) {
            char list[128];
            param_enum_list(d, ", ", list, sizeof list);
            fprintf(stderr, "bvhopt: %s: unknown %s '%s' (%s)\n", a, param_name(d), v, list);
            return -1;
        }
        param_set_int(p, d, e);
        break;
    }
    case PT_VEC3: {
        double x[3];
        const char *s = v;
        for (int k = 0; k < 3; k++) {
            char *end;
            errno = 0;
            x[k] = strtod(s, &end);
            if (errno || end == s || !param_in_range(d, x[k]) || (k < 2 && *end != ',') ||
                (k == 2 && *end)) {
                fprintf(stderr, "bvhopt: %s: '%s' is not three numbers x,y,z (|x| <= %g)\n", a,
                        v, d->hi);
                return -1;
            }
            s = end + 1;
        }
        param_set_vec3(p, d, x);
        break;
    }
    default: { /* UINT / NUM, one or several parts */
        double x[4];
        const char *s = v;
        char sep = PF_SEP_OF(d->flags);
        for (int r = 0; r < n; r++) {
            const char *end = r + 1 < n ? strchr(s, sep) : s + strlen(s);
            if (!end && sep == 'x')
                end = strchr(s, 'X');
            if (!end || scalar(rows[r], s, (size_t)(end - s), &x[r]))
                return bad_value(a, v, rows, n);
            s = end + 1;
        }
        for (int r = 0; r < n; r++)
            param_set_num(p, rows[r], x[r]);
        break;
    }
    }
    param_apply_given(p, given);
    return 1;
}
