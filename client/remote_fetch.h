/* remote_fetch.h - what the commands about jobs share (`bvhopt bvh`, `image`,
 * `render`, `history`, `status`, `cancel`): job ids with the connection
 * options and a few flags on the command line, and a result downloaded to a file (streamed
 * to FILE.part, renamed to FILE once complete; '-' is stdout). */
#ifndef BVHOPT_REMOTE_FETCH_H
#define BVHOPT_REMOTE_FETCH_H

#include <stdio.h>

#include "remote.h"

/* A flag without a value: name given sets *set = 1. */
typedef struct remote_flag {
    const char *name;
    int *set;
} remote_flag;

/* An option with a value: name VALUE sets *set = VALUE. */
typedef struct remote_value {
    const char *name;
    const char **set;
} remote_value;

/* The command line of a command about jobs. */
typedef struct remote_cmdline {
    const char *cmd;            /* the command's name, for messages */
    void (*usage)(FILE *);      /* prints the command's usage */
    const char **out;           /* -o FILE, then required (NULL: not an option) */
    const char **fmt;           /* --format json|binary (NULL: not an option) */
    const remote_flag *flags;   /* the command's flags (nflags of them) */
    size_t nflags;
    const remote_value *values; /* its options with a value (nvalues of them) */
    size_t nvalues;
} remote_cmdline;

/* Parses JOB ids plus the connection options and cl's extra options (a
 * missing value, an unknown option, a malformed job id are usage errors). nids
 * NULL: exactly one JOB, stored in ids[0]; otherwise one or more, stored in
 * ids (room for argc - 1) with their count in *nids. Returns 0, -1 after
 * --help, or an exit status (after a message naming the command). */
int remote_fetch_args(int argc, char **argv, const remote_cmdline *cl, remote_opts *ro,
                      const char **ids, int *nids);

/* GET path (about job id) into the file out. 0 or an exit status. */
int remote_download(const char *cmd, const remote_opts *ro, const char *id, const char *path,
                    const char *out);

#endif
