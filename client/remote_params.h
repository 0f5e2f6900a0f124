/* remote_params.h - a job's parameters (core job_params, as parsed from the
 * `run` options by cli_job_option) as the JSON body of POST /v1/jobs. */
#ifndef BVHOPT_REMOTE_PARAMS_H
#define BVHOPT_REMOTE_PARAMS_H

#include <cJSON.h>
#include <stddef.h>

#include "job.h"

/* Builds the job request for p with every field given but the PF_OMIT_ZERO
 * ones that are 0 ("no time limit", which the daemon turns into its cap
 * without listing the field as lowered), so the daemon runs the same job as
 * `run` with the same options (it may still lower a time limit, iteration
 * count or thread count to its caps). The table's ranges are the daemon's,
 * so any p that passes job_params_check is accepted. With a render the
 * request keeps p->want_image and p->want_heatmap. mesh_id may be NULL
 * (multipart submission). NULL with a message when out of memory. */
cJSON *remote_job_request(const job_params *p, const char *mesh_id, char *err, size_t errlen);

#endif
