#!/bin/sh
# test_lifecycle.sh - jobs over time: cancel (queued and running: the running
# one stops and keeps its history), concurrent submissions from several
# clients, SIGTERM with queued jobs then restart (running -> interrupted,
# queued ones run after the restart), kill -9 during a job then restart
# (finished results intact, the database passes PRAGMA integrity_check; the
# killed job is re-queued once and interrupted when killed again: the lease
# rule of schema/README.md with the default --max-attempts 2).
echo "CASES 33" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
. "$(dirname "$0")/lib.sh"
[ -n "${BVHOPT_TEST_DB:-}" ] && . "$(dirname "$0")/pglib.sh"
need_tools server_lifecycle
# wait_for ID EXPR [SECONDS]: polls the job until the Python expression on it (d) holds
wait_for() {
    i=0
    while [ $i -lt $((${3:-30} * 20)) ]; do
        req GET "/v1/jobs/$1"
        [ "$(jget "$2")" = true ] && return 0
        i=$((i + 1))
        sleep 0.05
    done
    return 1
}

mesh_obj "$T/long.obj" 20000
mesh_obj "$T/short.obj" 800
J='-H Content-Type:application/json'

srv_start life --workers 1 || { fail server_life_start "daemon did not start"; exit 1; }
req POST /v1/meshes --data-binary "@$T/long.obj"
ML=$(jget 'd["id"]')
req POST /v1/meshes --data-binary "@$T/short.obj"
MS=$(jget 'd["id"]')
LONG="{\"mesh_id\":\"$ML\",\"termination\":{\"max_iterations\":0,\"time_limit_s\":60,\"converge\":{\"epsilon\":0}}}"
SHORT="{\"mesh_id\":\"$MS\",\"termination\":{\"max_iterations\":20}}"

# --- cancel
req POST /v1/jobs $J -d "$LONG"
JA=$(jget 'd["id"]')
req POST /v1/jobs $J -d "$SHORT"
JB=$(jget 'd["id"]')
req DELETE "/v1/meshes/$ML"
expect life_mesh_in_use 409 error.schema.json mesh_in_use
req DELETE "/v1/jobs/$JB"
expect life_cancel_queued 200 job.schema.json
[ "$(jstatus)" = cancelled ] && pass life_cancel_queued_status || fail life_cancel_queued_status "$(jstatus)"
wait_status "$JA" running 30 || fail life_running "job did not start"
i=0 # wait for some progress (the history must have rows to keep)
while [ $i -lt 400 ]; do
    req GET "/v1/jobs/$JA"
    [ "$(jget '(d["progress"] or {}).get("iteration", 0) >= 3')" = true ] && break
    i=$((i + 1))
    sleep 0.05
done
keep job.schema.json
req DELETE "/v1/jobs/$JA"
case "$CODE" in 200 | 202) pass life_cancel_running_answer ;; *) fail life_cancel_running_answer "$CODE" ;; esac
wait_job "$JA" 30
[ "$STATUS" = cancelled ] && pass life_cancel_running || fail life_cancel_running "status $STATUS"
req GET "/v1/jobs/$JA"
keep job.schema.json
[ "$(jget 'd["cancel_requested"] and d["error"]["code"] == "cancelled"')" = true ] &&
    pass life_cancel_fields || fail life_cancel_fields "$(head -c 400 "$T/body")"
req GET "/v1/jobs/$JA/history"
expect life_cancel_history 200 history.schema.json
[ "$(jget 'len(d["history"]) >= 3')" = true ] && pass life_cancel_keeps_history ||
    fail life_cancel_keeps_history "$(head -c 300 "$T/body")"
req DELETE "/v1/jobs/$JA"
expect life_cancel_twice 409 error.schema.json job_finished

# --- a job whose mesh file vanished fails with an error (and the daemon goes on)
mesh_obj "$T/gone.obj" 300
req POST /v1/meshes --data-binary "@$T/gone.obj"
MG=$(jget 'd["id"]')
if [ -n "${BVHOPT_TEST_DB:-}" ]; then # the bytes vanish from the database instead
    psql_q "DELETE FROM blob_chunks WHERE blob_id = (SELECT blob_id FROM meshes WHERE id = '$MG')"
else
    rm -f "$T/life/meshes/$MG".*
fi
req POST /v1/jobs $J -d "{\"mesh_id\":\"$MG\"}"
JF=$(jget 'd["id"]')
wait_job "$JF" 30
req GET "/v1/jobs/$JF"
keep job.schema.json
[ "$STATUS" = failed ] && [ "$(jget 'd["error"]["code"]')" = mesh_load ] && [ "$(jget 'd["result"]')" = null ] &&
    pass life_failed_job || fail life_failed_job "$(head -c 300 "$T/body")"
req GET "/v1/jobs/$JF/bvh"
expect life_failed_no_bvh 404 error.schema.json no_result

# --- concurrent submissions from several clients
n=0
cpids=""
while [ $n -lt 6 ]; do
    curl -s -o "$T/c$n.json" -w '%{http_code}' -H 'Content-Type: application/json' \
        -d "{\"mesh_id\":\"$MS\",\"termination\":{\"max_iterations\":10},\"seed\":$n}" \
        "$U/v1/jobs" > "$T/c$n.code" &
    cpids="$cpids $!"
    n=$((n + 1))
done
for p in $cpids; do wait "$p"; done
ok=1
ids=""
n=0
while [ $n -lt 6 ]; do
    [ "$(cat "$T/c$n.code")" = 202 ] || ok=0
    ids="$ids $(sed -n 's/^{"id":"\([^"]*\)".*/\1/p' "$T/c$n.json")"
    n=$((n + 1))
done
[ $ok = 1 ] && [ "$(echo $ids | tr ' ' '\n' | sort -u | wc -l)" -eq 6 ] && pass life_concurrent_submit ||
    fail life_concurrent_submit "codes $(cat "$T"/c*.code) ids $ids"
alldone=1
for id in $ids; do
    wait_job "$id" 60
    [ "$STATUS" = done ] || alldone=0
done
[ $alldone = 1 ] && pass life_concurrent_done || fail life_concurrent_done "a job ended $STATUS"

# --- SIGTERM with a running and queued jobs, then restart
req POST /v1/jobs $J -d "$LONG"
JR=$(jget 'd["id"]')
req POST /v1/jobs $J -d "$SHORT"
JQ1=$(jget 'd["id"]')
req POST /v1/jobs $J -d "$SHORT"
JQ2=$(jget 'd["id"]')
wait_status "$JR" running 30
sleep 0.3
srv_stop
[ "$SRV_RC" = 0 ] && pass life_sigterm_exit0 || fail life_sigterm_exit0 "exit status $SRV_RC"
grep -q "job $JR interrupted" "$T/life.log" && pass life_sigterm_interrupts ||
    fail life_sigterm_interrupts "$(tail -5 "$T/life.log")"
srv_start life --workers 1 || { fail life_restart "daemon did not restart"; exit 1; }
req GET "/v1/jobs/$JR"
expect life_restart_get 200 job.schema.json
[ "$(jstatus)" = interrupted ] && pass life_running_became_interrupted ||
    fail life_running_became_interrupted "$(jstatus)"
req GET "/v1/jobs/$JR/history"
[ "$(jget 'len(d["history"]) > 0')" = true ] && pass life_interrupted_keeps_history ||
    fail life_interrupted_keeps_history "$(head -c 200 "$T/body")"
wait_job "$JQ1" 60
s1=$STATUS
wait_job "$JQ2" 60
[ "$s1" = done ] && [ "$STATUS" = done ] && pass life_queued_run_after_restart ||
    fail life_queued_run_after_restart "$s1 $STATUS"

# --- kill -9 during a job, then restart
req GET "/v1/jobs/$JQ1/bvh?format=binary"
cp "$T/body" "$T/before.bvh"
req GET "/v1/jobs/$JQ1"
cp "$T/body" "$T/before.job"
req POST /v1/jobs $J -d "$LONG"
JK=$(jget 'd["id"]')
req POST /v1/jobs $J -d "$SHORT"
JK2=$(jget 'd["id"]')
wait_status "$JK" running 30
sleep 0.5
srv_kill9
if [ -n "${BVHOPT_TEST_DB:-}" ]; then
    skip life_kill9_integrity "a SQLite file check (test_pg_faults.sh checks the PostgreSQL store)"
else
    "$PY" - "$T/life/bvhopt.db" > "$T/integrity" 2>&1 <<'PYEOF'
import sqlite3, sys
c = sqlite3.connect(sys.argv[1])
print(c.execute("PRAGMA integrity_check").fetchone()[0])
PYEOF
    [ "$(cat "$T/integrity")" = ok ] && pass life_kill9_integrity || fail life_kill9_integrity "$(cat "$T/integrity")"
fi
srv_start life --workers 1 || { fail life_restart_after_kill "daemon did not restart"; exit 1; }
# SQLite: at start (the dead daemon's leases); PostgreSQL: once the lease ran out
i=0
until grep -qE 'recovered: 1 job|leases expired: 1 job' "$T/life.log" || [ $i -gt 200 ]; do
    i=$((i + 1))
    sleep 0.05
done
grep -qE 'recovered: 1 job|leases expired: 1 job' "$T/life.log" && pass life_recovery_logged ||
    fail life_recovery_logged "$(tail -3 "$T/life.log")"
req GET "/v1/jobs/$JQ1/bvh?format=binary"
cmp -s "$T/body" "$T/before.bvh" && pass life_kill9_result_intact || fail life_kill9_result_intact "BVH differs"
req GET "/v1/jobs/$JQ1"
[ "$(jget 'd["result"]')" = "$("$PY" -c 'import json,sys; print(json.dumps(json.load(open(sys.argv[1]))["result"]))' "$T/before.job")" ] &&
    pass life_kill9_summary_intact || fail life_kill9_summary_intact "result differs"
req GET "/v1/jobs/$JK"
st=$(jstatus)
[ "$st" = queued ] || [ "$st" = running ] && [ "$(jget 'd["max_attempts"]')" = 2 ] &&
    pass life_kill9_requeued || fail life_kill9_requeued "$st $(head -c 300 "$T/body")"
wait_for "$JK" 'd["status"] == "running" and d["attempts"] == 2' 30 && pass life_kill9_second_attempt ||
    fail life_kill9_second_attempt "$(jget 'd["attempts"]')"
sleep 0.3
srv_kill9
srv_start life --workers 1 || { fail life_restart_after_kill2 "daemon did not restart"; exit 1; }
wait_for "$JK" 'd["status"] != "running"' 30
[ "$(jstatus)" = interrupted ] && [ "$(jget 'd["attempts"]')" = 2 ] && pass life_kill9_attempts_used_up ||
    fail life_kill9_attempts_used_up "$(head -c 300 "$T/body")"
wait_job "$JK2" 60
[ "$STATUS" = done ] && pass life_kill9_queued_runs || fail life_kill9_queued_runs "$STATUS"
[ "$(ls "$T/life/tmp" | wc -l)" -eq 0 ] && pass life_no_temp_leftovers || fail life_no_temp_leftovers "$(ls "$T/life/tmp")"
req GET /metrics
grep -q '^bvhoptd_jobs{state="interrupted"} 2$' "$T/body" && grep -q '^bvhoptd_jobs{state="cancelled"} 2$' "$T/body" &&
    pass life_metrics_states || fail life_metrics_states "$(grep '^bvhoptd_jobs' "$T/body" | tr '\n' ' ')"
srv_stop
[ "$SRV_RC" = 0 ] && pass life_final_exit0 || fail life_final_exit0 "exit status $SRV_RC"
if [ -n "${BVHOPT_TEST_DB:-}" ]; then
    skip life_db_clean "SQLite file checks (test_pg.sh checks the PostgreSQL schema version)"
    skip life_newer_schema_refused "see test_pg.sh pg_newer_schema_refused"
    schema_check life_schemas
    [ "$FAILS" -eq 0 ]
    exit
fi
"$PY" - "$T/life/bvhopt.db" > "$T/integrity" 2>&1 <<'PYEOF'
import sqlite3, sys
c = sqlite3.connect(sys.argv[1])
print(c.execute("PRAGMA integrity_check").fetchone()[0], c.execute("PRAGMA user_version").fetchone()[0],
      c.execute("PRAGMA journal_mode").fetchone()[0])
PYEOF
# the schema version: 1 (schema.sql) plus one per migration under schema/migrations
SQLITE_VERSION=$(( $(ls "$(dirname "$0")/../../schema/migrations/"*.sql | wc -l) + 1 ))
[ "$(cat "$T/integrity")" = "ok $SQLITE_VERSION wal" ] && pass life_db_clean || fail life_db_clean "$(cat "$T/integrity")"

# a database from a newer schema version is refused, not touched
"$PY" -c 'import sqlite3, sys; c = sqlite3.connect(sys.argv[1]); c.execute("PRAGMA user_version = 99"); c.commit()' "$T/life/bvhopt.db"
if srv_start life --workers 1 2>/dev/null; then
    fail life_newer_schema_refused "the daemon started"
    srv_stop
else
    grep -q "schema version 99, this bvhoptd needs version $SQLITE_VERSION" "$T/life.log" && pass life_newer_schema_refused ||
        fail life_newer_schema_refused "$(tail -2 "$T/life.log")"
fi

schema_check life_schemas
[ "$FAILS" -eq 0 ]
