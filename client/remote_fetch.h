/* remote_fetch.h - what `bvhopt bvh`, `image` and `render` share: one job id
 * with the connection options and a few flags on the command line, and a
 * result downloaded to a file (streamed to FILE.part, renamed to FILE once
 * complete; '-' is stdout). */
#ifndef BVHOPT_REMOTE_FETCH_H
#define BVHOPT_REMOTE_FETCH_H

#include <stdio.h>

#include "remote.h"

/* Parses JOB plus the connection options and the given extra flags:
 * -o FILE (out != NULL), --format json|binary (fmt != NULL), flag_name
 * (flag != NULL: *flag = 1 when given). Returns 0, -1 after --help, or an
 * exit status (after a message naming the command). */
int remote_fetch_args(int argc, char **argv, const char *cmd, void (*usage)(FILE *),
                      remote_opts *ro, const char **id, const char **out, const char **fmt,
                      const char *flag_name, int *flag);

/* GET path (about job id) into the file out. 0 or an exit status. */
int remote_download(const char *cmd, const remote_opts *ro, const char *id, const char *path,
                    const char *out);

#endif
