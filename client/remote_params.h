/* remote_params.h - a job's parameters (core job_params, as parsed from the
 * `run` options by cli_job_option) as the JSON body of POST /v1/jobs. */
#ifndef BVHOPT_REMOTE_PARAMS_H
#define BVHOPT_REMOTE_PARAMS_H

#include <cJSON.h>
#include <stddef.h>

#include "job.h"

/* Builds the job request for p with every field given (the values `bvhopt
 * run` would use; only "no time limit" is left out, which the
 * daemon reads the same way), so the daemon runs the same job as `run` with the same
 * options (the daemon may still lower a time limit, iteration count or
 * thread count to its caps, and turns "no time limit" into its cap).
 * mesh_id may be NULL (multipart submission). With a render the daemon keeps
 * the shaded image; heatmap also keeps the nodes-visited heat map. Returns
 * NULL with a message naming the option when p cannot be sent (a seed above
 * 2^53 - 1, an epsilon of 1, out of memory). */
cJSON *remote_job_request(const job_params *p, const char *mesh_id, int heatmap, char *err,
                          size_t errlen);

#endif
