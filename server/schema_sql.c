/* schema_sql.c - the schema migrations of both back ends, compiled in from
 * schema/ (the build turns each .sql file into a C string, *.inc).
 * Migration k brings a database from version k to k + 1. */
#include "schema_sql.h"

#include <stddef.h>

static const char SQLITE_1[] =
#include "schema_sql.inc"
    ;
static const char SQLITE_2[] =
#include "sqlite_002.inc"
    ;
static const char SQLITE_3[] =
#include "sqlite_003.inc"
    ;
static const char SQLITE_4[] =
#include "sqlite_004.inc"
    ;
static const char PG_1[] =
#include "pg_001.inc"
    ;
static const char PG_2[] =
#include "pg_002.inc"
    ;
static const char PG_3[] =
#include "pg_003.inc"
    ;
static const char PG_4[] =
#include "pg_004.inc"
    ;

const char *const srv_migrations[] = {SQLITE_1, SQLITE_2, SQLITE_3, SQLITE_4};
const int srv_nmigrations = (int)(sizeof srv_migrations / sizeof srv_migrations[0]);
const char *const pg_migrations[] = {PG_1, PG_2, PG_3, PG_4};
const int pg_nmigrations = (int)(sizeof pg_migrations / sizeof pg_migrations[0]);
