#!/bin/sh
# test_pg.sh - bvhoptd on PostgreSQL (--db), on a throwaway cluster
# (pglib.sh: the Debian server, initdb in a temp dir, Unix socket only):
#  1. the server test scripts on PostgreSQL, each on its own database (names
#     prefixed pg_): the API suite of test_flow.sh with its schema checks,
#     test_bad_input.sh, test_lifecycle.sh (cancel, SIGTERM and kill -9
#     restarts: the lease rule), test_security.sh; the kill -9 rounds and
#     crash points are test_pg_faults.sh (the disk-full and read-only checks
#     of fault_storage.py concern the SQLite data directory only);
#  2. start-up faults: a malformed URI, an unreachable server, a wrong
#     password (never printed), a database with a newer schema version: each
#     refused with a clear message and exit status 2;
#  3. large values compressed with lz4 (server/pg.c conn_setup): the flow
#     suite's blob chunks are lz4 or stored as they are, never pglz;
#  4. --max-queue holds for the shared queue: 40 submits at once through
#     two daemons never queue more than the limit;
#  5. (test_pg_cluster.sh) several daemons on one database.
# the scripts' own declared cases (tests/run.sh) and the 9 below
n=9
for t in flow bad_input lifecycle security batches; do
    n=$((n + $(sed -n 's/^echo "CASES \([0-9]*\)".*/\1/p' "$(dirname "$0")/test_$t.sh")))
done
echo "CASES $n"
. "$(dirname "$0")/lib.sh"
. "$(dirname "$0")/pglib.sh"
need_tools server_pg
pg_start server_pg || exit 0

# --- 1. the API suite, bad input, lifecycle and security scripts, each on a
# database of its own (the Python ones: one per daemon, faultlib.pg_db_for)
export PGBIN PGSOCK PGPORT
for t in flow bad_input lifecycle security batches; do
    as_pg "$PGBIN/createdb" -h "$PGSOCK" -p "$PGPORT" -U bvhopt "$t"
    PGDB=$t BVHOPT_TEST_DB="postgresql://bvhopt@/$t?host=$PGSOCK&port=$PGPORT" TEST_PREFIX=pg_ \
        sh "$(dirname "$0")/test_$t.sh" > "$T/$t.out" 2>&1
    rc=$?
    grep -v '^CASES ' "$T/$t.out"
    { [ $rc -ne 0 ] || grep -q '^FAIL' "$T/$t.out"; } && FAILS=$((FAILS + 1))
done

# --- 3. (before the start-up faults, which leave a refused database) lz4
psql_db() { as_pg "$PGBIN/psql" -h "$PGSOCK" -p "$PGPORT" -U bvhopt -d "$1" -XAtq -c "$2"; }
COMP=$(psql_db flow "SELECT coalesce(pg_column_compression(data), 'none'), count(*) FROM blob_chunks
    GROUP BY 1 ORDER BY 1" | tr '\n' ' ')
case "$COMP" in
*pglz*) fail pg_blobs_lz4 "chunks by compression: $COMP" ;;
*lz4*) pass pg_blobs_lz4 ;;
*) if psql_db flow "SET default_toast_compression = 'lz4'" > /dev/null 2>&1; then
       fail pg_blobs_lz4 "no lz4 chunk though the server has lz4: $COMP"
   else
       pass pg_blobs_lz4 # this server was built without lz4: its default stays
   fi ;;
esac

# --- 4. the queue limit across daemons: both workers busy, 20 submits
# through each daemon at once, --max-queue 6: 6 accepted (202), 34 refused (429)
as_pg "$PGBIN/createdb" -h "$PGSOCK" -p "$PGPORT" -U bvhopt mq
MQ="postgresql://bvhopt@/mq?host=$PGSOCK&port=$PGPORT"
mesh_obj "$T/mq.obj" 2000
srv_start mq1 --db "$MQ" --workers 1 --max-queue 6 && U1=$U && P1=$SRV_PID &&
    srv_start mq2 --db "$MQ" --workers 1 --max-queue 6 && U2=$U && P2=$SRV_PID
req POST /v1/meshes --data-binary "@$T/mq.obj"
MQM=$(jget 'd["id"]')
MQLONG="{\"mesh_id\":\"$MQM\",\"termination\":{\"max_iterations\":0,\"time_limit_s\":30,\"converge\":{\"epsilon\":0}}}"
for u in "$U1" "$U2"; do
    U=$u
    req POST /v1/jobs -H 'Content-Type: application/json' -d "$MQLONG"
done
i=0
while [ "$(psql_db mq "SELECT count(*) FROM jobs WHERE status = 'running'")" != 2 ] && [ $i -lt 200 ]; do
    sleep 0.05
    i=$((i + 1))
done
# 40 connections opened first, then every request sent at one barrier; 4
# rounds (the queue emptied between them): without the lock about one round
# in three queued 7
MQBAD=""
for round in 1 2 3 4; do
    "$PY" - "$U1" "$U2" "$MQLONG" "$T/mq" <<'PYEOF'
import http.client, sys, threading, urllib.parse
urls, body, out = sys.argv[1:3], sys.argv[3], sys.argv[4]
bar = threading.Barrier(40)
def one(k):
    u = urllib.parse.urlsplit(urls[k % 2])
    c = http.client.HTTPConnection(u.hostname, u.port, timeout=30)
    c.connect()
    bar.wait()
    try:
        c.request("POST", "/v1/jobs", body, {"Content-Type": "application/json"})
        code = c.getresponse().status
    except Exception as e:
        code = type(e).__name__
    open("%s.%d" % (out, k), "w").write("%s\n" % code)
ts = [threading.Thread(target=one, args=(k,)) for k in range(40)]
for t in ts: t.start()
for t in ts: t.join()
PYEOF
    codes=$(cat "$T"/mq.[0-9]* | sort | uniq -c | tr -s ' \n' ' ')
    queued=$(psql_db mq "SELECT count(*) FROM jobs WHERE status = 'queued'")
    [ "$queued" = 6 ] && [ "$(cat "$T"/mq.[0-9]* | grep -c '^202$')" = 6 ] &&
        [ "$(cat "$T"/mq.[0-9]* | grep -c '^429$')" = 34 ] ||
        MQBAD="$MQBAD round $round: queued $queued, answers $codes;"
    rm -f "$T"/mq.[0-9]*
    psql_db mq "UPDATE jobs SET status = 'cancelled' WHERE status = 'queued'" > /dev/null
done
[ -z "$MQBAD" ] && pass pg_max_queue_shared || fail pg_max_queue_shared "$MQBAD"
kill -9 "$P1" "$P2" 2>/dev/null
wait "$P1" "$P2" 2>/dev/null

# --- 2. start-up faults: exit status 2, a message naming the cause, no password
start_fails() { # NAME URI EXPECTED-TEXT
    "$BVHOPTD" --listen 127.0.0.1:0 --data "$T/bad" --db "$2" > "$T/bad.out" 2>&1
    rc=$?
    if [ $rc -eq 2 ] && grep -q "$3" "$T/bad.out" && ! grep -q 's3cret' "$T/bad.out"; then
        pass "$1"
    else
        fail "$1" "exit $rc: $(head -c 300 "$T/bad.out")"
    fi
}
start_fails pg_bad_uri_scheme "mysql://u:s3cret@localhost/db" "not a PostgreSQL URI"
start_fails pg_bad_uri_syntax "postgresql://u:s3cret@localhost/db?nosuchoption=1" "not a valid PostgreSQL URI"
FREE=$("$PY" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
start_fails pg_unreachable "postgresql://u:s3cret@127.0.0.1:$FREE/db?connect_timeout=2" "cannot connect"
start_fails pg_no_such_db "postgresql://bvhopt:s3cret@/nosuchdb?host=$PGSOCK&port=$PGPORT" 'database "nosuchdb" does not exist'
grep -q 'postgresql://bvhopt:\*\*\*@' "$T/bad.out" && pass pg_password_masked ||
    fail pg_password_masked "$(head -c 300 "$T/bad.out")"

as_pg "$PGBIN/createdb" -h "$PGSOCK" -p "$PGPORT" -U bvhopt newer
NEWER="postgresql://bvhopt@/newer?host=$PGSOCK&port=$PGPORT"
srv_start newer --db "$NEWER" && srv_stop
PG_VERSION=$(ls "$(dirname "$0")/../../schema/pg/"*.sql | wc -l) # one per file under schema/pg
[ "$(psql_db newer 'SELECT version FROM bvhopt_schema')" = "$PG_VERSION" ] &&
    pass pg_schema_version_current ||
    fail pg_schema_version_current "$(psql_db newer 'SELECT * FROM bvhopt_schema') (want $PG_VERSION)"
psql_db newer 'UPDATE bvhopt_schema SET version = 99'
start_fails pg_newer_schema_refused "$NEWER" "schema version 99, this bvhoptd needs version $PG_VERSION"

[ "$FAILS" -eq 0 ]
