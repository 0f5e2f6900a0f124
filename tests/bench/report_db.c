/* report_db.c - loading and querying the bench's raw records. See report_db.h. */
#include "report_db.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static char *dupn(const char *s, size_t n)
{
    char *p = malloc(n + 1);
    if (p) {
        memcpy(p, s, n);
        p[n] = 0;
    }
    return p;
}

static int add_field(rec *r, const char *k, size_t kn, const char *v, size_t vn)
{
    char **nk = realloc(r->k, (size_t)(r->n + 1) * sizeof *nk);
    if (!nk)
        return -1;
    r->k = nk;
    char **nv = realloc(r->v, (size_t)(r->n + 1) * sizeof *nv);
    if (!nv)
        return -1;
    r->v = nv;
    r->k[r->n] = dupn(k, kn);
    r->v[r->n] = dupn(v, vn);
    if (!r->k[r->n] || !r->v[r->n])
        return -1;
    r->n++;
    return 0;
}

static int parse_line(db *d, char *line)
{
    size_t len = strlen(line);
    while (len && (line[len - 1] == '\n' || line[len - 1] == '\r'))
        line[--len] = 0;
    char *p = line;
    while (*p == ' ')
        p++;
    if (!*p || *p == '#')
        return 0;
    char *e = strchr(p, ' ');
    if (!e)
        return 0;
    if (d->n == d->cap) {
        size_t nc = d->cap ? 2 * d->cap : 1024;
        rec *nr = realloc(d->r, nc * sizeof *nr);
        if (!nr)
            return -1;
        d->r = nr;
        d->cap = nc;
    }
    rec *r = &d->r[d->n];
    memset(r, 0, sizeof *r);
    r->type = dupn(p, (size_t)(e - p));
    if (!r->type)
        return -1;
    d->n++;
    p = e + 1;
    if (!strcmp(r->type, "meta")) { /* meta KEY VALUE... */
        e = strchr(p, ' ');
        if (!e)
            return add_field(r, p, strlen(p), "", 0);
        return add_field(r, p, (size_t)(e - p), e + 1, strlen(e + 1));
    }
    while (*p) {
        while (*p == ' ')
            p++;
        if (!*p)
            break;
        e = strchr(p, ' ');
        size_t tl = e ? (size_t)(e - p) : strlen(p);
        char *eq = memchr(p, '=', tl);
        if (eq && add_field(r, p, (size_t)(eq - p), eq + 1, tl - (size_t)(eq - p) - 1))
            return -1;
        p += tl;
    }
    return 0;
}

int db_load(db *d, const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f)
        return -1;
    char *line = NULL;
    size_t cap = 0;
    int rc = 0;
    while (getline(&line, &cap, f) > 0)
        if (parse_line(d, line)) {
            rc = -1;
            break;
        }
    free(line);
    fclose(f);
    return rc;
}

void db_free(db *d)
{
    for (size_t i = 0; i < d->n; i++) {
        rec *r = &d->r[i];
        for (int j = 0; j < r->n; j++) {
            free(r->k[j]);
            free(r->v[j]);
        }
        free(r->k);
        free(r->v);
        free((char *)r->type);
    }
    free(d->r);
    memset(d, 0, sizeof *d);
}

const char *rec_get(const rec *r, const char *key)
{
    for (int j = 0; j < r->n; j++)
        if (!strcmp(r->k[j], key))
            return r->v[j];
    return NULL;
}

double rec_num(const rec *r, const char *key)
{
    const char *v = rec_get(r, key);
    if (!v || !*v)
        return NAN;
    char *end;
    double x = strtod(v, &end);
    return *end ? NAN : x;
}

static int matches(const rec *r, const char *type, va_list ap)
{
    if (strcmp(r->type, type))
        return 0;
    for (;;) {
        const char *k = va_arg(ap, const char *);
        if (!k)
            return 1;
        const char *v = va_arg(ap, const char *);
        const char *got = rec_get(r, k);
        if (!got || !v || strcmp(got, v))
            return 0;
    }
}

const rec **db_vselect(const db *d, size_t *n, const char *type, va_list ap)
{
    const rec **out = malloc((d->n ? d->n : 1) * sizeof *out);
    *n = 0;
    if (!out)
        return NULL;
    for (size_t i = 0; i < d->n; i++) {
        va_list cp;
        va_copy(cp, ap);
        if (matches(&d->r[i], type, cp))
            out[(*n)++] = &d->r[i];
        va_end(cp);
    }
    return out;
}

const rec **db_select(const db *d, size_t *n, const char *type, ...)
{
    va_list ap;
    va_start(ap, type);
    const rec **out = db_vselect(d, n, type, ap);
    va_end(ap);
    return out;
}

const rec *db_first(const db *d, const char *type, ...)
{
    for (size_t i = 0; i < d->n; i++) {
        va_list ap;
        va_start(ap, type);
        int m = matches(&d->r[i], type, ap);
        va_end(ap);
        if (m)
            return &d->r[i];
    }
    return NULL;
}

const char *db_meta(const db *d, const char *key, const char *dflt)
{
    const char *v = NULL;
    for (size_t i = 0; i < d->n; i++)
        if (!strcmp(d->r[i].type, "meta") && d->r[i].n == 1 && !strcmp(d->r[i].k[0], key))
            v = d->r[i].v[0]; /* the last one wins */
    return v ? v : dflt;
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

stat stat_of(double *v, size_t n)
{
    stat s = {NAN, NAN, NAN, 0};
    size_t m = 0;
    for (size_t i = 0; i < n; i++)
        if (isfinite(v[i]))
            v[m++] = v[i];
    if (!m)
        return s;
    qsort(v, m, sizeof *v, cmp_d);
    s.n = (int)m;
    s.min = v[0];
    s.max = v[m - 1];
    s.med = m % 2 ? v[m / 2] : 0.5 * (v[m / 2 - 1] + v[m / 2]);
    return s;
}

stat db_stat(const db *d, const char *field, const char *type, ...)
{
    va_list ap;
    va_start(ap, type);
    size_t n = 0;
    const rec **rs = db_vselect(d, &n, type, ap);
    va_end(ap);
    double *v = malloc((n ? n : 1) * sizeof *v);
    stat s = {NAN, NAN, NAN, 0};
    if (rs && v) {
        for (size_t i = 0; i < n; i++)
            v[i] = rec_num(rs[i], field);
        s = stat_of(v, n);
    }
    free(v);
    free(rs);
    return s;
}

size_t db_distinct(const db *d, const char *type, const char *key, const char **out, size_t max)
{
    size_t n = 0;
    for (size_t i = 0; i < d->n && n < max; i++) {
        if (strcmp(d->r[i].type, type))
            continue;
        const char *v = rec_get(&d->r[i], key);
        if (!v)
            continue;
        size_t j = 0;
        while (j < n && strcmp(out[j], v))
            j++;
        if (j == n)
            out[n++] = v;
    }
    return n;
}
