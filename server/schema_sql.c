/* schema_sql.c - the schema migrations, compiled in from schema/ (the build
 * turns schema/schema.sql into a C string, schema_sql.inc). Migration k
 * brings a database from version k-1 to k. */
#include "schema_sql.h"

#include <stddef.h>

static const char MIGRATION_1[] =
#include "schema_sql.inc"
    ;

const char *const srv_migrations[] = {MIGRATION_1};
const int srv_nmigrations = (int)(sizeof srv_migrations / sizeof srv_migrations[0]);
