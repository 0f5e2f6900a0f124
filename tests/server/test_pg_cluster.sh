#!/bin/sh
# test_pg_cluster.sh - several bvhoptd daemons sharing one PostgreSQL
# database (a throwaway cluster, pglib.sh):
#  1. three daemons, one worker each; 30 small jobs submitted round-robin
#     through all three; one daemon is killed with kill -9 while it runs a
#     job. Every job ends in the documented state (the killed run's lease
#     expires, the job is re-queued - attempt 2 of --max-attempts 2 - and
#     runs to `done` elsewhere), none is lost, no job's runs overlap in time
#     (job_runs), and every done job's BVH, read through a daemon other than
#     the one that ran it, is byte-identical to `bvhopt run` with the same
#     parameters and seed;
#  2. a DELETE sent to one daemon cancels the job another daemon runs (the
#     lease renewal carries the flag; the delay is printed, not asserted);
#  3. PostgreSQL restarted while jobs run: the daemons answer 503 with a
#     JSON error meanwhile, and every job still ends `done` with its whole
#     history;
#  4. no daemon made a meshes/ or results/ directory or a SQLite file: all
#     of it is in the database.
echo "CASES 22" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
. "$(dirname "$0")/lib.sh"
. "$(dirname "$0")/pglib.sh"
need_tools server_pg_cluster
CLI="$(dirname "$BVHOPTD")/bvhopt"
[ -x "$CLI" ] || { skip server_pg_cluster "bvhopt not built"; exit 0; }
pg_start server_pg_cluster || exit 0

mesh_obj "$T/m.obj" 20000
ITERS=150
# three daemons; short leases so the test does not wait long for an expiry
for n in a b c; do
    srv_start "$n" --workers 1 --lease-seconds 2 --db "$PGURI" ||
        { fail pgc_start "daemon $n did not start"; exit 1; }
    eval "U_$n=\$U PID_$n=\$SRV_PID"
done
daemon_of_pid() { # the daemon name (a, b, c) whose pid is $1
    for n in a b c; do eval "[ \"\$PID_$n\" = \"$1\" ] && echo $n"; done
    return 0
}

U=$U_a
req POST /v1/meshes --data-binary "@$T/m.obj"
MID=$(jget 'd["id"]')
U=$U_c
req GET "/v1/meshes/$MID"
expect pgc_mesh_seen_by_other_daemon 200 mesh.schema.json

# --- 1. 30 jobs round-robin, kill -9 one daemon in the middle of a job
JOBS=""
k=0
while [ $k -lt 30 ]; do
    case $((k % 3)) in 0) U=$U_a ;; 1) U=$U_b ;; 2) U=$U_c ;; esac
    seed=$((k % 6 + 1))
    req POST /v1/jobs -H 'Content-Type: application/json' \
        -d "{\"mesh_id\":\"$MID\",\"termination\":{\"max_iterations\":$ITERS},\"seed\":$seed}"
    [ "$CODE" = 202 ] || fail pgc_submit "job $k: $CODE $(head -c 200 "$T/body")"
    JOBS="$JOBS $(jget 'd["id"]'):$seed"
    k=$((k + 1))
done
i=0
VICTIM=""
while [ $i -lt 400 ] && [ -z "$VICTIM" ]; do
    # a job far from its end (progress is flushed every 0.25 s), so it is
    # still running when the kill lands
    pid=$(psql_q "SELECT lease_owner FROM jobs WHERE status = 'running'
                  AND coalesce(iteration, 0) < $((ITERS / 3)) LIMIT 1" |
          sed -n 's/.* pid \([0-9]*\) .*/\1/p')
    [ -n "$pid" ] && VICTIM=$(daemon_of_pid "$pid")
    i=$((i + 1))
    [ -z "$VICTIM" ] && sleep 0.02
done
[ -n "$VICTIM" ] && eval "kill -9 \$PID_$VICTIM"
# the victim's rows are frozen now: the job it was running
KILLED_JOB=$(psql_q "SELECT id FROM jobs WHERE status = 'running' AND lease_owner LIKE '% pid $pid %'")
[ -n "$VICTIM" ] && [ -n "$KILLED_JOB" ] && pass pgc_killed_daemon_mid_job ||
    fail pgc_killed_daemon_mid_job "victim '$VICTIM', its running job '$KILLED_JOB'"
SURVIVORS=""
for n in a b c; do [ "$n" != "$VICTIM" ] && SURVIVORS="$SURVIVORS $n"; done
set -- $SURVIVORS
eval "U=\$U_$1"
alldone=1
for jk in $JOBS; do
    wait_job "${jk%%:*}" 90 || { alldone=0; break; }
    [ "$STATUS" = done ] || alldone=0
done
[ $alldone = 1 ] && pass pgc_all_30_done || fail pgc_all_30_done "job ${jk%%:*} ended $STATUS"
[ "$(psql_q "SELECT count(*) FROM jobs")" = 30 ] && pass pgc_none_lost ||
    fail pgc_none_lost "$(psql_q "SELECT count(*) FROM jobs") jobs"
req GET "/v1/jobs/$KILLED_JOB"
keep job.schema.json
[ "$(jget 'd["status"] == "done" and d["attempts"] == 2 and d["max_attempts"] == 2')" = true ] &&
    pass pgc_killed_job_requeued_and_done || fail pgc_killed_job_requeued_and_done "$(head -c 400 "$T/body")"
[ "$(psql_q "SELECT r.outcome FROM job_runs r JOIN jobs j ON j.seq = r.job_seq
             WHERE j.id = '$KILLED_JOB' ORDER BY r.attempt" | tr '\n' ' ')" = "expired done " ] &&
    pass pgc_killed_run_expired || fail pgc_killed_run_expired "$(psql_q "SELECT * FROM job_runs")"
overlap=$(psql_q "SELECT count(*) FROM job_runs a JOIN job_runs b ON a.job_seq = b.job_seq
                  AND a.attempt < b.attempt WHERE a.ended IS NULL OR b.started < a.ended")
runs=$(psql_q "SELECT count(*) FROM jobs j WHERE j.attempts <> (SELECT count(*) FROM job_runs r WHERE r.job_seq = j.seq)")
[ "$overlap" = 0 ] && [ "$runs" = 0 ] && pass pgc_no_job_ran_twice_at_once ||
    fail pgc_no_job_ran_twice_at_once "overlapping runs $overlap, attempts != runs for $runs jobs"
[ "$(psql_q "SELECT count(DISTINCT owner) FROM job_runs")" -ge 2 ] && pass pgc_work_shared ||
    fail pgc_work_shared "$(psql_q "SELECT owner, count(*) FROM job_runs GROUP BY owner")"

# every done BVH equals `bvhopt run`, read through a daemon that did not run it
s=1
while [ $s -le 6 ]; do
    "$CLI" run "$T/m.obj" --max-iters $ITERS --seed $s --bvh-out "$T/cli$s.json" > /dev/null 2>&1 ||
        fail pgc_cli_run "bvhopt run --seed $s failed"
    s=$((s + 1))
done
same=0 diff=""
for jk in $JOBS; do
    id=${jk%%:*}
    owner=$(psql_q "SELECT r.owner FROM job_runs r JOIN jobs j ON j.seq = r.job_seq
                    WHERE j.id = '$id' AND r.outcome = 'done'" | sed -n 's/.* pid \([0-9]*\) .*/\1/p')
    ran=$(daemon_of_pid "$owner")
    reader=""
    for n in $SURVIVORS; do [ "$n" != "$ran" ] && [ -z "$reader" ] && reader=$n; done
    eval "U=\$U_$reader"
    req GET "/v1/jobs/$id/bvh"
    if [ "$CODE" = 200 ] && cmp -s "$T/body" "$T/cli${jk##*:}.json"; then same=$((same + 1)); else diff="$diff $id($ran->$reader)"; fi
done
[ $same = 30 ] && pass pgc_bvh_identical_to_cli_through_other_daemon ||
    fail pgc_bvh_identical_to_cli_through_other_daemon "$same of 30 identical; differ:$diff"

req GET /metrics
m() { sed -n "s/^$1 //p" "$T/body"; }
[ "$(m 'bvhoptd_storage_up{backend="postgresql"}')" = 1 ] && pass pgc_metrics_backend ||
    fail pgc_metrics_backend "$(grep storage_up "$T/body")"
expired=0 requeued=0 renewed=0
for n in $SURVIVORS; do
    eval "U=\$U_$n"
    req GET /metrics
    expired=$((expired + $(m bvhoptd_leases_expired_total)))
    requeued=$((requeued + $(m bvhoptd_requeues_total)))
    renewed=$((renewed + $(m bvhoptd_lease_renewals_total)))
done
[ $expired -ge 1 ] && [ $requeued -ge 1 ] && [ $renewed -ge 1 ] && pass pgc_metrics_leases ||
    fail pgc_metrics_leases "expired $expired requeued $requeued renewals $renewed"

# --- 2. cancel through one daemon, the job runs on another
set -- $SURVIVORS
eval "U=\$U_$1"
req POST /v1/jobs -H 'Content-Type: application/json' -d "{\"mesh_id\":\"$MID\",\"termination\":{\"max_iterations\":0,\"time_limit_s\":60,\"converge\":{\"epsilon\":0}}}"
LJ=$(jget 'd["id"]')
wait_status "$LJ" running 30
pid=$(psql_q "SELECT lease_owner FROM jobs WHERE id = '$LJ'" | sed -n 's/.* pid \([0-9]*\) .*/\1/p')
runner=$(daemon_of_pid "$pid")
other=$1
[ "$other" = "$runner" ] && other=$2
eval "U=\$U_$other"
t0=$("$PY" -c 'import time; print(time.time())')
req DELETE "/v1/jobs/$LJ"
case "$CODE" in 200 | 202) pass pgc_cancel_other_daemon_answer ;; *) fail pgc_cancel_other_daemon_answer "$CODE" ;; esac
wait_job "$LJ" 30
t1=$("$PY" -c 'import time; print(time.time())')
[ "$STATUS" = cancelled ] && [ "$runner" != "$other" ] && pass pgc_cancel_stops_job_on_other_daemon ||
    fail pgc_cancel_stops_job_on_other_daemon "status $STATUS (ran on $runner, cancelled via $other)"
echo "# cancel through daemon $other of the job on daemon $runner: cancelled after $("$PY" -c "print('%.2f' % ($t1 - $t0))") s"

# --- 3. PostgreSQL restarts while jobs run
R=""
k=0
while [ $k -lt 6 ]; do
    req POST /v1/jobs -H 'Content-Type: application/json' \
        -d "{\"mesh_id\":\"$MID\",\"termination\":{\"max_iterations\":$((ITERS * 2))},\"seed\":$((k + 11))}"
    R="$R $(jget 'd["id"]')"
    k=$((k + 1))
done
set -- $R
wait_status "$1" running 30
pg_stop_server
req GET "/v1/jobs/$1"
expect pgc_db_down_503 503 error.schema.json database_unavailable
[ -n "$(header Retry-After)" ] && pass pgc_db_down_retry_after || fail pgc_db_down_retry_after "$(cat "$T/headers")"
req GET /healthz
expect pgc_db_down_healthz 200 health.schema.json
sleep 1
pg_start_server || fail pgc_db_restart "postgres did not start again"
alldone=1
for id in $R; do
    wait_job "$id" 120 || { alldone=0; break; }
    [ "$STATUS" = done ] || alldone=0
done
[ $alldone = 1 ] && pass pgc_restart_jobs_done || fail pgc_restart_jobs_done "job $id ended $STATUS"
bad=""
for id in $R; do
    req GET "/v1/jobs/$id/history"
    [ "$(jget 'len(d["history"]) == '$((ITERS * 2 + 1))' and [h["iteration"] for h in d["history"]] == list(range('$((ITERS * 2 + 1))'))')" = true ] ||
        bad="$bad $id(missing: $(jget 'sorted(set(range('$((ITERS * 2 + 1))')) - set(h["iteration"] for h in d["history"]))' | cut -c1-80))"
done
[ -z "$bad" ] && pass pgc_restart_histories_complete || fail pgc_restart_histories_complete "$bad"
for n in $SURVIVORS; do
    eval "U=\$U_$n"
    req GET /healthz
done
grep -qE "db: (connected again|reconnected)" "$T/a.log" "$T/b.log" "$T/c.log" && pass pgc_reconnected_logged ||
    fail pgc_reconnected_logged "no reconnect line"
alive=1
for n in $SURVIVORS; do eval "kill -0 \$PID_$n" 2>/dev/null || alive=0; done
[ $alive = 1 ] && pass pgc_daemons_survived_db_restart || fail pgc_daemons_survived_db_restart "a daemon died"

# every byte lives in the database: a daemon's --data holds only tmp/ (uploads
# in flight) and its lock, no meshes/, results/ or SQLite file
extra=""
for n in a b c; do
    for f in meshes results bvhopt.db; do [ -e "$T/$n/$f" ] && extra="$extra $n/$f"; done
    [ -d "$T/$n/tmp" ] || extra="$extra $n/tmp-missing"
done
[ -z "$extra" ] && pass pgc_data_dir_only_tmp || fail pgc_data_dir_only_tmp "$extra"

schema_check pgc_schemas
[ "$FAILS" -eq 0 ]
