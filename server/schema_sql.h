/* schema_sql.h - the schema migrations (see schema_sql.c and schema/schema.sql). */
#ifndef BVHOPTD_SCHEMA_SQL_H
#define BVHOPTD_SCHEMA_SQL_H

/* srv_migrations[k] takes a database from version k to k + 1. */
extern const char *const srv_migrations[];
extern const int srv_nmigrations;

#endif
