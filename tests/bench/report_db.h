/* report_db.h - the bench's raw records in memory, and the queries the report
 * writer makes of them: select records by type and key=value pairs, collect a
 * numeric field, medians with minimum and maximum, scene lists.
 *
 * Records are lines "TYPE key=value ..." (bench_util.h); "meta KEY VALUE..."
 * lines keep everything after KEY as the value (it may contain spaces). */
#ifndef BENCH_REPORT_DB_H
#define BENCH_REPORT_DB_H

#include <stdarg.h>
#include <stddef.h>

typedef struct rec {
    const char *type;
    int n;
    char **k, **v;
} rec;

typedef struct db {
    rec *r;
    size_t n, cap;
} db;

/* Reads every record of a file (appending to d). Returns 0 or -1. */
int db_load(db *d, const char *path);
void db_free(db *d);

/* The value of key in r, or NULL. */
const char *rec_get(const rec *r, const char *key);
/* The value as a number, NAN when absent or not a number. */
double rec_num(const rec *r, const char *key);

/* Records of `type` whose keys equal the given values: pairs of
 * (const char *key, const char *value) terminated by NULL. The result array
 * is malloc'ed (free it); *n gets the count. */
const rec **db_select(const db *d, size_t *n, const char *type, ...);
const rec **db_vselect(const db *d, size_t *n, const char *type, va_list ap);

/* First matching record, or NULL. */
const rec *db_first(const db *d, const char *type, ...);

/* The value of "meta KEY", or dflt. */
const char *db_meta(const db *d, const char *key, const char *dflt);

typedef struct stat {
    double med, min, max;
    int n;
} stat;

/* Median, minimum and maximum of v (sorted in place); n = 0 gives NANs. */
stat stat_of(double *v, size_t n);

/* Statistics of the numeric field over the selected records. */
stat db_stat(const db *d, const char *field, const char *type, ...);

/* Distinct values of `key` over records of `type`, in order of first
 * appearance. Returns the count; names point into the database. */
size_t db_distinct(const db *d, const char *type, const char *key, const char **out, size_t max);

#endif
