#!/bin/sh
# test_pg_faults.sh - the kill -9 rounds of test_faults.sh (fault_rounds.py:
# seeded random moments and the named crash points of server/faultpt.h)
# against the PostgreSQL back end, on a throwaway cluster (pglib.sh): after
# every crash the store is consistent in the database (faultlib.checkstore_pg),
# acknowledged meshes and jobs are kept, done jobs return identical bytes,
# jobs running at the crash follow the lease rule, queued ones run.
#   FAULT_ROUNDS=20 sh tests/server/test_pg_faults.sh     (FAULT_SEED=N picks the seed)
echo "CASES 31" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
. "$(dirname "$0")/lib.sh"
. "$(dirname "$0")/pglib.sh"
need_tools server_pg_faults
pg_start server_pg_faults || exit 0
export PGBIN PGSOCK PGPORT
ROUNDS=${FAULT_ROUNDS:-3}
SEED=${FAULT_SEED:-1}
BVHOPT_TEST_DB=$PGURI "$PY" "$ROOT/tests/server/fault_rounds.py" "$BVHOPTD" "$T/rounds" \
    "$ROUNDS" "$SEED" || { fail pg_faults_kill9 "fault_rounds.py exited with status $?"; tail -15 "$T/rounds/daemon.log" >&2; }
[ "$FAILS" -eq 0 ]
