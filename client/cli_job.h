/* cli_job.h - the job options shared by `run`, `trace`, `submit` and `batch`:
 * one per row of core's parameter table with a CLI option (params_table.h). */
#ifndef BVHOPT_CLI_JOB_H
#define BVHOPT_CLI_JOB_H

#include <stdio.h>

#include "job.h"

/* If argv[*i] is a job option, parses it (and its value) into p, advances *i
 * and returns 1; returns 0 if argv[*i] is not a job option; -1 after printing
 * an error naming the option. */
int cli_job_option(int argc, char **argv, int *i, job_params *p);

/* Prints the job options' help text. */
void cli_job_usage(FILE *f);

#endif
