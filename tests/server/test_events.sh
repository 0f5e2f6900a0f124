#!/bin/sh
# test_events.sh - GET /v1/jobs/{id}/events (Server-Sent Events) with curl
# and tests/server/sse_clients.py: the whole stream of a job against the JSON
# API, resuming with Last-Event-ID, malformed Last-Event-ID (400), unknown
# job (404), the idle timeout, the cap on open streams (503), a clean
# shutdown with streams open, and 100 concurrent streams while both workers
# run (the p99 of GET /v1/jobs/{id} meanwhile is printed, not asserted).
echo "CASES 16" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
. "$(dirname "$0")/lib.sh"
need_tools events

mesh_obj "$T/sphere.obj" 20000
srv_start ev --workers 2 --events-idle-timeout 2 --quiet || { fail events "daemon did not start"; exit 1; }
req POST /v1/meshes --data-binary @"$T/sphere.obj" -H 'Content-Type: model/obj'
MESH=$(jget 'd["id"]')
submit() { # submit TIME_LIMIT -> JOB
    req POST /v1/jobs -H 'Content-Type: application/json' \
        -d "{\"mesh_id\":\"$MESH\",\"termination\":{\"time_limit_s\":$1,\"max_iterations\":0,\"converge\":{\"epsilon\":0}}}"
    jget 'd["id"]'
}

# A whole stream, followed live from submission.
A=$(submit 1.5)
CODE=$(curl -sN -o "$T/a.sse" -D "$T/a.hdr" -w '%{http_code}' -m 60 "$U/v1/jobs/$A/events")
ct=$(tr -d '\r' < "$T/a.hdr" | sed -n 's/^Content-Type: //Ip')
nhist=$(grep -c '^event: history' "$T/a.sse")
if [ "$CODE" = 200 ] && [ "$ct" = "text/event-stream; charset=utf-8" ] && [ "$nhist" -ge 3 ] &&
    tail -n 3 "$T/a.sse" | grep -q '^event: done'; then
    pass "events: curl -N follows a job to its done event ($nhist history events)"
else
    fail "events: curl stream" "status $CODE, type '$ct', $nhist history events, tail: $(tail -c 200 "$T/a.sse")"
fi
if out=$("$PY" "$ROOT/tests/server/sse_clients.py" check "$U" "$A"); then
    pass "events: every history row once, ids increasing, done = GET /v1/jobs/{id}"
else
    fail "events: stream vs API" "$out"
fi
MID=$(sed -n 's/^id: //p' "$T/a.sse" | sed -n 2p)
if out=$("$PY" "$ROOT/tests/server/sse_clients.py" check "$U" "$A" "$MID"); then
    pass "events: Last-Event-ID $MID resumes after that iteration"
else
    fail "events: resume" "$out"
fi
for bad in abc -1 12x 99999999999999999999 ''; do
    req GET "/v1/jobs/$A/events" -H "Last-Event-ID: $bad"
    [ -z "$bad" ] && req GET "/v1/jobs/$A/events" -H "Last-Event-ID;"
    expect "events: malformed Last-Event-ID '$bad' -> 400" 400 error.schema.json invalid_header Last-Event-ID
done
req GET /v1/jobs/j_aaaaaaaaaaaaaaaaaaaa/events
expect "events: unknown job -> 404" 404 error.schema.json not_found
req GET /v1/jobs/nonsense/events
expect "events: malformed job id -> 404" 404 error.schema.json not_found

# Idle timeout: a job that stays queued (both workers busy) sends nothing new.
L1=$(submit 30)
L2=$(submit 30)
Q=$(submit 1)
wait_status "$L1" running 10
wait_status "$L2" running 10
curl -sN -o "$T/q.sse" -m 20 "$U/v1/jobs/$Q/events"
rc=$?
if [ $rc -eq 0 ] && grep -q '^event: timeout' "$T/q.sse" && grep -q '"idle_timeout_s":2' "$T/q.sse"; then
    pass "events: idle stream ended by the server after --events-idle-timeout"
else
    fail "events: idle timeout" "curl rc $rc: $(tail -c 200 "$T/q.sse")"
fi

# 100 concurrent streams on the two running jobs, while the workers run.
# (sse_clients.py cancels both jobs once it has measured; every stream must end with done)
if out=$("$PY" "$ROOT/tests/server/sse_clients.py" many "$U" 100 "$L1" "$L2" 2>&1); then
    echo "$out"
else
    echo "$out" | grep -v '^PASS'
    echo "$out" | grep -q '^FAIL' || fail "events: 100 streams" "$out"
fi
wait_job "$Q" 30

# The cap, and shutdown with streams open.
srv_start cap --workers 1 --max-event-streams 3 --quiet || { fail events "daemon did not start"; exit 1; }
req POST /v1/meshes --data-binary @"$T/sphere.obj" -H 'Content-Type: model/obj'
MESH=$(jget 'd["id"]')
C1=$(submit 30)
wait_status "$C1" running 10
CURLS=""
for i in 1 2 3; do
    curl -sN -o "$T/cap$i.sse" -m 30 "$U/v1/jobs/$C1/events" &
    CURLS="$CURLS $!"
done
PIDS="$PIDS $CURLS"
i=0
while [ $i -lt 100 ] && [ "$(grep -l '^event: history' "$T"/cap*.sse 2>/dev/null | wc -l)" -lt 3 ]; do
    sleep 0.1; i=$((i + 1))
done
req GET "/v1/jobs/$C1/events"
if expect "events: stream over --max-event-streams -> 503" 503 error.schema.json too_many_streams; then
    [ -n "$(header Retry-After)" ] && pass "events: 503 has Retry-After" || fail "events: Retry-After" "missing"
fi
t0=$(date +%s)
srv_stop
t1=$(date +%s)
wait $CURLS
if [ "$SRV_RC" = 0 ] && [ $((t1 - t0)) -lt 10 ]; then
    pass "events: SIGTERM with 3 streams open: clean exit"
else
    fail "events: shutdown with streams" "exit $SRV_RC after $((t1 - t0)) s"
fi
schema_check "events: error bodies match error.schema.json"
[ $FAILS -eq 0 ]
