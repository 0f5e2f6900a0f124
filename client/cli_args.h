/* cli_args.h - small helpers for parsing command-line option values. Each
 * prints a message naming the option on error and returns non-zero. */
#ifndef BVHOPT_CLI_ARGS_H
#define BVHOPT_CLI_ARGS_H

#include <stdint.h>

/* Returns argv[*i + 1] and advances *i, or NULL (with a message) if missing. */
const char *cli_value(int argc, char **argv, int *i);
int cli_u64(int argc, char **argv, int *i, uint64_t min, uint64_t max, uint64_t *out);
int cli_double(int argc, char **argv, int *i, double min, double max, double *out);
/* Parses "WxH" into two positive integers up to max. */
int cli_size(int argc, char **argv, int *i, uint32_t max, uint32_t *w, uint32_t *h);
/* Parses "x,y,z" into three finite doubles. */
int cli_vec3(int argc, char **argv, int *i, double out[3]);

#endif
