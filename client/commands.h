/* commands.h - the subcommands of the bvhopt CLI. Each takes argv with
 * argv[0] = the command name and returns the process exit status:
 * 0 success, 1 job failed, 2 bad usage or input, 3 server or network error. */
#ifndef BVHOPT_COMMANDS_H
#define BVHOPT_COMMANDS_H

#define BVHOPT_VERSION "0.1.0"

enum { EXIT_JOB_FAILED = 1, EXIT_USAGE = 2, EXIT_SERVER = 3 };

int cmd_run(int argc, char **argv);
int cmd_gen(int argc, char **argv);
int cmd_trace(int argc, char **argv);

#endif
