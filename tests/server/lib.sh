# lib.sh - shared helpers of the bvhoptd tests (sourced by tests/server/test_*.sh).
#
# Each test script starts its own daemons on free loopback ports (--listen
# 127.0.0.1:0 --port-file) with data under one mktemp directory, drives them
# with curl, and prints PASS / FAIL / SKIP lines. Everything started is killed
# and the directory removed on exit, also on failure (trap).
#
# BVHOPT_TEST_DB=URI runs the daemons on that PostgreSQL database (--db)
# instead of SQLite; TEST_PREFIX prefixes every check's name (test_pg.sh runs
# the API suite both ways).

BUILD=${BUILD:-build}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BVHOPTD="$ROOT/$BUILD/bvhoptd"
case "$BUILD" in /*) BVHOPTD="$BUILD/bvhoptd" ;; esac
if [ -x /usr/bin/python3 ]; then PY=/usr/bin/python3; else PY=python3; fi
T=$(mktemp -d "${TMPDIR:-/tmp}/bvhoptd-test.XXXXXX")
PIDS=""
FAILS=0
SCHEMA_LIST="$T/schema-list"
: > "$SCHEMA_LIST"
NDOC=0

# STOP_PIDS: processes that must stop their own children (an nginx master:
# SIGKILL would leave its workers running, listening); they get SIGTERM and
# up to 2 s before everything left gets SIGKILL.
STOP_PIDS=""
cleanup() {
    if [ -n "$STOP_PIDS" ]; then
        for p in $STOP_PIDS; do kill -TERM "$p" 2>/dev/null; done
        i=0
        while [ $i -lt 20 ]; do
            alive=0
            for p in $STOP_PIDS; do kill -0 "$p" 2>/dev/null && alive=1; done
            [ $alive = 0 ] && break
            sleep 0.1
            i=$((i + 1))
        done
    fi
    for p in $PIDS; do kill -9 "$p" 2>/dev/null; done
    wait 2>/dev/null
    if [ -n "$BVHOPTD_TEST_KEEP" ]; then echo "kept $T" >&2; else rm -rf "$T"; fi
}
trap cleanup EXIT
trap 'exit 1' INT TERM

pass() { echo "PASS ${TEST_PREFIX:-}$1"; }
fail() { echo "FAIL ${TEST_PREFIX:-}$1: $2"; FAILS=$((FAILS + 1)); }
skip() { echo "SKIP ${TEST_PREFIX:-}$1: $2"; }

# Skips the whole script (one SKIP line) when a tool is missing.
need_tools() {
    name=$1
    [ -x "$BVHOPTD" ] || { skip "$name" "$BVHOPTD not built"; exit 0; }
    command -v curl >/dev/null 2>&1 || { skip "$name" "curl not installed"; exit 0; }
    command -v "$PY" >/dev/null 2>&1 || { skip "$name" "python3 not installed"; exit 0; }
}

# srv_start NAME [daemon options...]: starts a daemon with data in $T/NAME;
# sets SRV_PID and U (base URL). Returns 1 if it does not come up in 10 s.
srv_start() {
    name=$1
    shift
    rm -f "$T/$name.port"
    # PostgreSQL: short leases, so a killed daemon's jobs move on quickly
    if [ -n "${BVHOPT_TEST_DB:-}" ]; then set -- --db "$BVHOPT_TEST_DB" --lease-seconds 2 "$@"; fi
    "$BVHOPTD" --listen 127.0.0.1:0 --data "$T/$name" --port-file "$T/$name.port" "$@" \
        2>>"$T/$name.log" &
    SRV_PID=$!
    PIDS="$PIDS $SRV_PID"
    i=0
    while [ ! -s "$T/$name.port" ]; do
        i=$((i + 1))
        if [ $i -gt 200 ] || ! kill -0 "$SRV_PID" 2>/dev/null; then
            echo "daemon $name did not start; log:" >&2
            tail -20 "$T/$name.log" >&2
            return 1
        fi
        sleep 0.05
    done
    U="http://127.0.0.1:$(cat "$T/$name.port")"
}

# srv_stop: SIGTERM and wait; sets SRV_RC to the exit status.
srv_stop() {
    kill -TERM "$SRV_PID" 2>/dev/null
    wait "$SRV_PID"
    SRV_RC=$?
}

srv_kill9() {
    kill -9 "$SRV_PID" 2>/dev/null
    wait "$SRV_PID" 2>/dev/null
}

# req METHOD PATH [curl options...]: the body goes to $T/body, the headers to
# $T/headers, the status to CODE.
req() {
    m=$1
    p=$2
    shift 2
    CODE=$(curl -s -S -o "$T/body" -D "$T/headers" -w '%{http_code}' -X "$m" "$@" "$U$p" 2>"$T/curl.err")
    [ -n "$CODE" ] || CODE=000
}

# jget EXPR: evaluates a Python expression on the JSON body `d` and prints it
# (strings raw, everything else as JSON).
jget() {
    "$PY" -c '
import json, sys
try:
    d = json.load(open(sys.argv[1]))
    v = eval(sys.argv[2])
except Exception as e:
    print("<" + type(e).__name__ + ">"); sys.exit(0)
print(v if isinstance(v, str) else json.dumps(v))' "$T/body" "$1"
}

# errfield KEY: a string member of the error object of the last body (the
# daemon writes compact JSON and escapes quotes inside strings, so sed is exact).
errfield() {
    sed -n "s/^{\"error\":{.*\"$1\":\"\([^\"]*\)\".*/\1/p" "$T/body"
}

# jstatus: the status of the job object in the last body.
jstatus() {
    sed -n 's/^{"id":"[^"]*","status":"\([a-z]*\)".*/\1/p' "$T/body"
}

# header NAME: a response header's value from the last req.
header() {
    tr -d '\r' < "$T/headers" | sed -n "s/^$1: //Ip" | tail -1
}

# keep SCHEMA: keeps the last body for schema validation at the end.
keep() {
    NDOC=$((NDOC + 1))
    cp "$T/body" "$T/doc-$NDOC.json"
    echo "$1 $T/doc-$NDOC.json" >> "$SCHEMA_LIST"
}

# expect NAME CODE [SCHEMA] [ERROR_CODE] [FIELD]: checks the last response.
expect() {
    n=$1
    want=$2
    if [ "$CODE" != "$want" ]; then
        fail "$n" "status $CODE, expected $want: $(head -c 300 "$T/body")"
        return 1
    fi
    [ -n "$3" ] && keep "$3"
    if [ -n "$4" ]; then
        got="$(errfield code) $(errfield field)"
        if [ "$got" != "$4 $5" ]; then
            fail "$n" "error code/field '$got', expected '$4 $5': $(head -c 300 "$T/body")"
            return 1
        fi
    fi
    pass "$n"
}

# wait_job ID [SECONDS]: polls until the job is final; sets STATUS.
wait_job() {
    limit=${2:-30}
    i=0
    while :; do
        req GET "/v1/jobs/$1"
        STATUS=$(jstatus)
        case "$STATUS" in done | failed | cancelled | interrupted) return 0 ;; esac
        i=$((i + 1))
        [ $i -gt $((limit * 20)) ] && return 1
        sleep 0.05
    done
}

# wait_status ID STATUS [SECONDS]: polls until the job has that status.
wait_status() {
    limit=${3:-30}
    i=0
    while :; do
        req GET "/v1/jobs/$1"
        [ "$(jstatus)" = "$2" ] && return 0
        i=$((i + 1))
        [ $i -gt $((limit * 20)) ] && return 1
        sleep 0.05
    done
}

# mesh_obj FILE TRIS: writes a closed UV sphere of about TRIS triangles as OBJ
# (no dependency on other tools).
mesh_obj() {
    "$PY" - "$1" "$2" <<'PYEOF'
import math, sys
out, n = sys.argv[1], int(sys.argv[2])
st = max(3, int(math.sqrt(n / 4)))
sl = 2 * st
with open(out, "w") as o:
    o.write("v 0 1 0\n")
    for i in range(1, st):
        th = math.pi * i / st
        for j in range(sl):
            ph = 2 * math.pi * j / sl
            o.write("v %.9g %.9g %.9g\n" % (math.sin(th) * math.cos(ph), math.cos(th), math.sin(th) * math.sin(ph)))
    o.write("v 0 -1 0\n")
    last = 2 + (st - 1) * sl
    ring = lambda i, j: 2 + (i - 1) * sl + (j % sl)
    for j in range(sl):
        o.write("f 1 %d %d\n" % (ring(1, j + 1), ring(1, j)))
    for i in range(1, st - 1):
        for j in range(sl):
            a, b, c, d = ring(i, j), ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1)
            o.write("f %d %d %d\nf %d %d %d\n" % (a, b, c, b, d, c))
    for j in range(sl):
        o.write("f %d %d %d\n" % (last, ring(st - 1, j), ring(st - 1, j + 1)))
PYEOF
}

# schema_check NAME: validates every kept body against its schema.
schema_check() {
    if [ "$NDOC" -eq 0 ]; then
        return 0
    fi
    if ! "$PY" -c 'import jsonschema' 2>/dev/null; then
        skip "$1" "python3-jsonschema not installed"
        return 0
    fi
    if out=$("$PY" "$ROOT/tests/server/validate.py" "$ROOT/schema" "$SCHEMA_LIST" 2>&1); then
        pass "$1 ($(echo "$out" | tail -1))"
    else
        fail "$1" "$(echo "$out" | head -5 | tr '\n' ' ')"
    fi
}
