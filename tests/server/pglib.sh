# pglib.sh - a throwaway PostgreSQL cluster for the bvhoptd tests (sourced
# after lib.sh). The real server from the Debian packages, never a mock:
# initdb in a temp directory owned by the `postgres` user when the tests run
# as root (CI), the server listening only on a Unix socket in that directory
# with a free port number, stopped (and the directory removed) at the end.
#
# pg_start: sets PGURI (postgresql://bvhopt@/bvhopt?host=DIR&port=PORT),
# PGSOCK, PGPORT; returns 1 (with a SKIP line, no FAIL) when PostgreSQL is not
# installed. pg_restart / pg_stop_server / pg_start_server control the
# server; psql_q SQL prints the result (unaligned, tuples only) of a query
# on database $PGDB (default bvhopt).

PGBIN=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1)
PGD=""

# as_pg CMD...: runs CMD as the cluster's owner (postgres when root).
as_pg() {
    if [ "$(id -u)" = 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi
}

pg_cleanup() {
    if [ -n "$PGD" ] && [ -f "$PGD/data/postmaster.pid" ]; then
        as_pg "$PGBIN/pg_ctl" -D "$PGD/data" -m immediate stop >/dev/null 2>&1
    fi
    [ -n "$PGD" ] && rm -rf "$PGD"
    cleanup
}

pg_start() {
    if [ -z "$PGBIN" ] || [ ! -x "$PGBIN/initdb" ]; then
        skip "$1" "PostgreSQL server not installed (Debian postgresql)"
        return 1
    fi
    if [ "$(id -u)" = 0 ] && ! id postgres >/dev/null 2>&1; then
        skip "$1" "no postgres user to run the server as"
        return 1
    fi
    PGD=$(mktemp -d "${TMPDIR:-/tmp}/bvhopt-pg.XXXXXX")
    trap pg_cleanup EXIT
    [ "$(id -u)" = 0 ] && chown postgres "$PGD"
    chmod 755 "$PGD"
    if ! as_pg "$PGBIN/initdb" -D "$PGD/data" -A trust -U bvhopt -E UTF8 --no-sync \
        > "$PGD/initdb.log" 2>&1; then
        fail "$1" "initdb failed: $(tail -3 "$PGD/initdb.log")"
        return 1
    fi
    PGSOCK=$PGD
    PGPORT=$("$PY" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
    pg_start_server || { fail "$1" "postgres did not start: $(tail -3 "$PGD/log")"; return 1; }
    as_pg "$PGBIN/createdb" -h "$PGSOCK" -p "$PGPORT" -U bvhopt bvhopt ||
        { fail "$1" "createdb failed"; return 1; }
    PGURI="postgresql://bvhopt@/bvhopt?host=$PGSOCK&port=$PGPORT"
}

# The server alone (fsync off: a throwaway cluster; restarts in the tests
# are clean shutdowns, so nothing depends on it).
pg_start_server() {
    as_pg "$PGBIN/pg_ctl" -D "$PGD/data" -l "$PGD/log" -w -t 30 \
        -o "-k $PGSOCK -p $PGPORT -c listen_addresses= -c fsync=off -c max_connections=200" \
        start > /dev/null 2>&1
}

pg_stop_server() {
    as_pg "$PGBIN/pg_ctl" -D "$PGD/data" -m fast -w stop > /dev/null 2>&1
}

psql_q() { # on database $PGDB (default bvhopt)
    as_pg "$PGBIN/psql" -h "$PGSOCK" -p "$PGPORT" -U bvhopt -d "${PGDB:-bvhopt}" -XAtq -c "$1"
}
