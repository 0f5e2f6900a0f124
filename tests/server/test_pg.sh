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
#  4. (test_pg_cluster.sh) several daemons on one database.
# the scripts' own declared cases (tests/run.sh) and the 8 below
n=8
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
