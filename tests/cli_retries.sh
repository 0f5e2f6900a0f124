#!/bin/sh
# cli_retries.sh - bvhopt against a busy server (tests/tools/fake_busy.py on a
# free loopback port): answers 503 / 429 are retried --retries N times
# (default 3) after Retry-After (plus jitter; a Retry-After over 60 s is not
# waited for) or an exponential backoff with jitter, each retry noted; the
# last answer stands when retries run out. And Ctrl-C during an upload: the
# first press only says how to abort, the second aborts it with exit 130.
# And enum names in any case on the command line reach the API in lower case.
# Timing checks are lower bounds of the waits the client must make (read from
# the fake server's arrival times), never upper bounds.
echo "CASES 13" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
. "$(dirname "$0")/server/lib.sh"
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BVHOPTD="$ROOT/$BUILD/bvhoptd"
case "$BUILD" in /*) BVHOPTD="$BUILD/bvhoptd" ;; esac
CLI="$(dirname "$BVHOPTD")/bvhopt"
unset BVHOPT_SERVER BVHOPT_TOKEN http_proxy https_proxy HTTP_PROXY HTTPS_PROXY all_proxy ALL_PROXY
NO_PROXY=127.0.0.1,localhost
no_proxy=$NO_PROXY
export NO_PROXY no_proxy
[ -x "$CLI" ] || { skip retries "$CLI not built"; exit 0; }
command -v "$PY" >/dev/null 2>&1 || { skip retries "python3 not installed"; exit 0; }

# fake MODE N [RETRY_AFTER]: starts the fake server; sets S (its URL) and LOG.
NF=0
fake() {
    NF=$((NF + 1))
    LOG="$T/fake$NF.log"
    : > "$LOG"
    "$PY" "$ROOT/tests/tools/fake_busy.py" "$T/fake$NF.port" "$LOG" "$@" 2> "$T/fake$NF.err" &
    FPID=$!
    PIDS="$PIDS $FPID"
    i=0
    while [ ! -s "$T/fake$NF.port" ] && [ $i -lt 200 ]; do sleep 0.05; i=$((i + 1)); done
    S="http://127.0.0.1:$(cat "$T/fake$NF.port")"
}
stop_fake() { kill "$FPID" 2>/dev/null; wait "$FPID" 2>/dev/null; }
run() {
    "$CLI" "$@" > "$T/out" 2> "$T/err" < /dev/null
    RC=$?
}
# requests: how many requests the fake server saw
requests() { wc -l < "$LOG" | tr -d ' '; }
# gap K: seconds between request K and K+1 (1-based)
gap() { awk -v k="$1" 'NR == k { a = $1 } NR == k + 1 { printf "%.3f", $1 - a }' "$LOG"; }
ge() { awk -v a="$1" -v b="$2" 'BEGIN { exit !(a + 0 >= b + 0) }'; }

fake busy 2 0
run list --server "$S" --json
[ $RC -eq 0 ] && [ "$(requests)" = 3 ] && [ "$(grep -c 'retry [12] of 3' "$T/err")" = 2 ] &&
    pass retries_default_three_503 || fail retries_default_three_503 "rc $RC, $(requests) requests: $(cat "$T/err")"
stop_fake

fake busy 2 0
run list --server "$S" --retries 1 --json
[ $RC -eq 3 ] && [ "$(requests)" = 2 ] && grep -q 'database_busy' "$T/err" &&
    pass retries_run_out_last_answer_stands || fail retries_run_out_last_answer_stands "rc $RC, $(requests) requests: $(cat "$T/err")"
stop_fake

fake busy 1 0
run --retries 0 list --server "$S"
[ $RC -eq 3 ] && [ "$(requests)" = 1 ] && ! grep -q 'retry [0-9] of' "$T/err" &&
    pass retries_zero_before_command || fail retries_zero_before_command "rc $RC, $(requests) requests: $(cat "$T/err")"
stop_fake

fake busy 1 1
run list --server "$S"
[ $RC -eq 0 ] && ge "$(gap 1)" 1.0 && grep -q '(Retry-After)' "$T/err" &&
    pass retries_honour_retry_after || fail retries_honour_retry_after "rc $RC, gap $(gap 1): $(cat "$T/err")"
stop_fake

# no Retry-After: 0.5 s then 1 s, each times a factor in [0.5, 1.5)
fake busy 2 -
run list --server "$S"
[ $RC -eq 0 ] && ge "$(gap 1)" 0.25 && ge "$(gap 2)" 0.5 && ! grep -q '(Retry-After)' "$T/err" &&
    pass retries_backoff_without_retry_after || fail retries_backoff_without_retry_after "rc $RC, gaps $(gap 1) $(gap 2): $(cat "$T/err")"
stop_fake

fake busy -1 0
run list --server "$S"
[ $RC -eq 0 ] && [ "$(requests)" = 2 ] && grep -q 'HTTP 429' "$T/err" &&
    pass retries_429 || fail retries_429 "rc $RC, $(requests) requests: $(cat "$T/err")"
stop_fake

fake busy 1 3600
run list --server "$S"
[ $RC -eq 3 ] && [ "$(requests)" = 1 ] &&
    pass retries_long_retry_after_not_waited || fail retries_long_retry_after_not_waited "rc $RC, $(requests) requests: $(cat "$T/err")"
stop_fake

run list --retries -1
[ $RC -eq 2 ] && pass retries_bad_value_usage || fail retries_bad_value_usage "rc $RC: $(cat "$T/err")"
run list --retries
[ $RC -eq 2 ] && pass retries_missing_value_usage || fail retries_missing_value_usage "rc $RC: $(cat "$T/err")"

# ---- Ctrl-C during an upload that cannot finish
mesh_obj "$T/m.obj" 200
fake stall 0
"$CLI" submit "$T/m.obj" --server "$S" > "$T/out" 2> "$T/err" < /dev/null &
CPID=$!
i=0
while [ "$(requests)" = 0 ] && [ $i -lt 200 ]; do sleep 0.05; i=$((i + 1)); done
sleep 0.3
kill -INT "$CPID"
sleep 0.5
if kill -0 "$CPID" 2>/dev/null && grep -q 'Ctrl-C again aborts' "$T/err"; then
    pass upload_first_ctrl_c_warns
else
    fail upload_first_ctrl_c_warns "$(cat "$T/err")"
fi
kill -INT "$CPID"
i=0
while kill -0 "$CPID" 2>/dev/null && [ $i -lt 100 ]; do sleep 0.1; i=$((i + 1)); done
if kill -0 "$CPID" 2>/dev/null; then
    kill -9 "$CPID"
    fail upload_second_ctrl_c_exit130 "still running 10 s after the second Ctrl-C"
    fail upload_abort_message "still running"
else
    wait "$CPID"
    rc=$?
    [ $rc -eq 130 ] && pass upload_second_ctrl_c_exit130 || fail upload_second_ctrl_c_exit130 "exit $rc: $(cat "$T/err")"
    grep -q 'upload aborted' "$T/err" && pass upload_abort_message || fail upload_abort_message "$(cat "$T/err")"
fi
stop_fake

# the CLI takes enum names in any case; it sends the API's lower-case ones
if [ -x "$BVHOPTD" ] && srv_start fmt --workers 1; then
    run submit "$T/m.obj" --server "$U" --format OBJ --builder MEDIAN --max-iters 5
    [ $RC -eq 0 ] && grep -q '^j_' "$T/out" && pass client_enum_any_case ||
        fail client_enum_any_case "rc $RC: $(cat "$T/err")"
    srv_stop
else
    fail client_enum_any_case "daemon did not start"
fi
[ "$FAILS" -eq 0 ]
