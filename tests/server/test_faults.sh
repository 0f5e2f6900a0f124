#!/bin/sh
# test_faults.sh - fault injection and recovery of bvhoptd:
#  1. kill -9 rounds (fault_rounds.py): the daemon dies at a seeded random
#     moment or at a named crash point (server/faultpt.h) during uploads,
#     jobs and result writes; the database passes integrity_check, acknowledged
#     meshes and jobs are kept, done jobs return identical bytes, running jobs
#     become interrupted, queued ones run, nothing is half-present;
#  2. misbehaving clients (fault_clients.py): disconnects mid-upload and
#     mid-download, one-byte-a-second senders (--conn-timeout 2), a crowd of
#     idle connections over the connection limit;
#  3. storage faults (fault_storage.py, needs mount(2), else SKIP): a full
#     2 MB tmpfs and read-only directories under a running daemon.
#
# The normal run does FAULT_ROUNDS=3 kill rounds; the full run is
#   FAULT_ROUNDS=20 sh tests/server/test_faults.sh      (FAULT_SEED=N picks the seed)
# (or FAULT_ROUNDS=20 make test). Each round re-checks every earlier result.
echo "CASES 71" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
. "$(dirname "$0")/lib.sh"
need_tools server_faults
command -v sqlite3 >/dev/null 2>&1 || { skip server_faults "sqlite3 CLI not installed"; exit 0; }

# storage faults mount under $T: unmount before lib.sh removes it
umount_all() {
    for m in $(awk -v t="$T" 'index($2, t) == 1 {print $2}' /proc/mounts | sort -r); do
        umount -l "$m" 2>/dev/null
    done
}
trap 'umount_all; cleanup' EXIT

ROUNDS=${FAULT_ROUNDS:-3}
SEED=${FAULT_SEED:-1}
# a script that dies (traceback) prints no FAIL line of its own: add one
run_py() {
    name=$1
    shift
    "$PY" "$@"
    rc=$?
    [ $rc -eq 0 ] || fail "$name" "$(basename "$1") exited with status $rc"
}
run_py faults_kill9 "$ROOT/tests/server/fault_rounds.py" "$BVHOPTD" "$T/rounds" "$ROUNDS" "$SEED"
run_py faults_clients "$ROOT/tests/server/fault_clients.py" "$BVHOPTD" "$T/clients"
run_py faults_storage "$ROOT/tests/server/fault_storage.py" "$BVHOPTD" "$T/storage"
if [ "$FAILS" -ne 0 ] && [ -z "$BVHOPTD_TEST_KEEP" ]; then
    for f in "$T"/rounds/daemon.log "$T"/clients/clients.log "$T"/storage/*.log; do
        [ -f "$f" ] && { echo "--- tail of $f" >&2; tail -15 "$f" >&2; }
    done
fi
[ "$FAILS" -eq 0 ]
