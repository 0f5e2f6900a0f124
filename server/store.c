/* store.c - picks the storage back end (see store.h). */
#include "store.h"

const store_ops *store_select(const srv_t *s)
{
    return s->cfg.db_uri[0] ? &store_pg_ops : &store_sqlite_ops;
}
