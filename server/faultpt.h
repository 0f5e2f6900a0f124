/* faultpt.h - named crash points for the fault-injection tests.
 *
 * The environment variable BVHOPTD_CRASH_AT=NAME:N makes the daemon kill
 * itself with SIGKILL (exactly what `kill -9` does: no handler, no flush, no
 * atexit) the Nth time execution passes the crash point NAME (N >= 1,
 * default 1). Unset - the normal case - every point is one relaxed atomic
 * load. The points sit at the moments where a crash is hardest to survive
 * (between a file rename and the row that claims it, inside a transaction,
 * after a commit but before the answer); tests/server/test_faults.sh picks
 * them at random (seeded) and checks the recovery. The names:
 *
 *   upload_chunk     a mesh upload's body chunk was written to tmp/
 *   mesh_renamed     the upload was renamed into meshes/, no row yet
 *                    (PostgreSQL: its bytes and row are written, not committed)
 *   mesh_committed   the mesh row is committed, the answer not yet sent
 *   job_committed    a submitted job's row is committed, no answer yet
 *   job_claimed      a worker moved a job to running
 *   history_tx       a history batch is inserted, its transaction not committed
 *   result_written   a result file is written to tmp/, not yet renamed (SQLite)
 *   result_renamed   a result file is renamed into results/ (SQLite)
 *   finish_tx        the final state is updated, its transaction not committed
 *   job_finished     the final state is committed (the job is `done`)
 */
#ifndef BVHOPTD_FAULTPT_H
#define BVHOPTD_FAULTPT_H

/* Reads BVHOPTD_CRASH_AT once (call from main before any thread starts).
 * Logs the armed point; an unknown name is an error (-1) so a typo in a test
 * cannot silently arm nothing. */
int faultpt_init(void);

/* Crash point NAME (one of the names above). */
void faultpt(const char *name);

#endif
