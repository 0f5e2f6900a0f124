#!/bin/sh
# test_pg_events.sh - event streams from any daemon: two bvhoptd on one
# PostgreSQL database (throwaway cluster, pglib.sh); a job submitted to the
# first is followed through GET /v1/jobs/{id}/events on both daemons at once,
# and each stream must carry every history row and end with the final job
# object, whichever daemon's worker runs the job.
echo "CASES 3" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
. "$(dirname "$0")/lib.sh"
. "$(dirname "$0")/pglib.sh"
need_tools pg_events
pg_start pg_events || exit 0

mesh_obj "$T/sphere.obj" 20000
srv_start pga --db "$PGURI" --workers 1 --quiet || { fail pg_events "daemon A did not start"; exit 1; }
UA=$U
srv_start pgb --db "$PGURI" --workers 1 --quiet || { fail pg_events "daemon B did not start"; exit 1; }
UB=$U
U=$UA
req POST /v1/meshes --data-binary @"$T/sphere.obj" -H 'Content-Type: model/obj'
MESH=$(jget 'd["id"]')
req POST /v1/jobs -H 'Content-Type: application/json' \
    -d "{\"mesh_id\":\"$MESH\",\"termination\":{\"time_limit_s\":2,\"max_iterations\":0,\"converge\":{\"epsilon\":0}}}"
J=$(jget 'd["id"]')
"$PY" "$ROOT/tests/server/sse_clients.py" check "$UA" "$J" > "$T/a.out" 2>&1 &
PA=$!
"$PY" "$ROOT/tests/server/sse_clients.py" check "$UB" "$J" > "$T/b.out" 2>&1 &
PB=$!
wait $PA && pass "pg_events: stream from daemon A complete" || fail "pg_events: daemon A" "$(head -c 300 "$T/a.out")"
wait $PB && pass "pg_events: stream from daemon B complete" || fail "pg_events: daemon B" "$(head -c 300 "$T/b.out")"
n=$("$PY" -c 'import json,sys; print(sum(e[0] == "history" for e in json.load(open(sys.argv[1]))["events"]))' "$T/b.out" 2>/dev/null)
[ "${n:-0}" -ge 3 ] && pass "pg_events: daemon B streamed $n history events live" ||
    fail "pg_events: live on B" "$n history events"
[ $FAILS -eq 0 ]
