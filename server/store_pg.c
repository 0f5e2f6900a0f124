/* store_pg.c - the PostgreSQL back end of store.h (in progress). */
#include <stdio.h>

#include "store.h"

static int pg_open(srv_t *s, char *err, size_t errlen)
{
    (void)s;
    snprintf(err, errlen, "--db: the PostgreSQL back end is not built into this bvhoptd yet");
    return -2;
}

const store_ops store_pg_ops = {.name = "postgresql", .open = pg_open};
