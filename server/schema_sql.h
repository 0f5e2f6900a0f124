/* schema_sql.h - the schema migrations (see schema_sql.c and schema/README.md). */
#ifndef BVHOPTD_SCHEMA_SQL_H
#define BVHOPTD_SCHEMA_SQL_H

/* SQLite: srv_migrations[k] takes a database from version k to k + 1
 * (schema/schema.sql, schema/migrations/NNN_*.sql). */
extern const char *const srv_migrations[];
extern const int srv_nmigrations;

/* PostgreSQL: the same versions (schema/pg/NNN_*.sql). */
extern const char *const pg_migrations[];
extern const int pg_nmigrations;

#endif
