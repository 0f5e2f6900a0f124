/* commands.h - the subcommands of the bvhopt CLI. Each takes argv with
 * argv[0] = the command name and returns the process exit status:
 * 0 success, 1 job failed, 2 bad usage or input, 3 server or network error
 * (130: interrupted by Ctrl-C while waiting for remote jobs). */
#ifndef BVHOPT_COMMANDS_H
#define BVHOPT_COMMANDS_H

#define BVHOPT_VERSION "0.1.0"

enum { EXIT_JOB_FAILED = 1, EXIT_USAGE = 2, EXIT_SERVER = 3 };

/* in-process */
int cmd_run(int argc, char **argv);
int cmd_gen(int argc, char **argv);
int cmd_trace(int argc, char **argv);

/* remote: talk to bvhoptd (--server URL / BVHOPT_SERVER, --token T / BVHOPT_TOKEN) */
int cmd_submit(int argc, char **argv);   /* cmd_submit.c */
int cmd_status(int argc, char **argv);   /* cmd_status.c */
int cmd_list(int argc, char **argv);     /* cmd_status.c */
int cmd_cancel(int argc, char **argv);   /* cmd_status.c */
int cmd_history(int argc, char **argv);  /* cmd_history.c */
int cmd_bvh(int argc, char **argv);      /* cmd_bvh.c */
int cmd_render(int argc, char **argv);   /* cmd_render.c */
int cmd_image(int argc, char **argv);    /* cmd_image.c */
int cmd_batch(int argc, char **argv);    /* cmd_batch.c */

#endif
