/* jobstore.h - the API's job object, built from a job row of either back
 * end (store.h). */
#ifndef BVHOPTD_JOBSTORE_H
#define BVHOPTD_JOBSTORE_H

#include <cJSON.h>

#include "srv.h"
#include "store.h"

/* The API's job object. Live progress of a job running in this daemon comes
 * from the running set (newer than the last flushed row); of a job running
 * in another daemon, from its row (flushed every 0.25 s). */
cJSON *jobstore_json(srv_t *s, const job_row *j);

#endif
