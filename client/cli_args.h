/* cli_args.h - small helpers for parsing command-line option values. Each
 * prints a message naming the option on error and returns non-zero. */
#ifndef BVHOPT_CLI_ARGS_H
#define BVHOPT_CLI_ARGS_H

#include <stdint.h>

/* Returns argv[*i + 1] and advances *i, or NULL (with a message) if missing. */
const char *cli_value(int argc, char **argv, int *i);
int cli_u64(int argc, char **argv, int *i, uint64_t min, uint64_t max, uint64_t *out);

#endif
