#!/bin/sh
# test_pg_nginx.sh - the README's sample nginx configuration (section "Beyond
# one machine", the ```nginx block, loopback addresses substituted) in front
# of two daemons sharing one PostgreSQL database (pglib.sh), nginx with its
# own configuration, logs and temp files in a temp directory. Through nginx
# only: the token is checked (every daemon has it; a large upload without it
# gets its 401, never nginx's 502), a mesh upload streams
# through, jobs run on both daemons, results stream back (the BVH equals
# `bvhopt run`'s), history and cancel work, every JSON answer matches schema/.
echo "CASES 12" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
. "$(dirname "$0")/lib.sh"
. "$(dirname "$0")/pglib.sh"
need_tools server_pg_nginx
NGINX=$(command -v nginx || echo /usr/sbin/nginx)
[ -x "$NGINX" ] || { skip server_pg_nginx "nginx not installed (Debian nginx)"; exit 0; }
CLI="$(dirname "$BVHOPTD")/bvhopt"
pg_start server_pg_nginx || exit 0

TOKEN=t0ken-nginx
for n in a b; do
    srv_start "$n" --workers 1 --token "$TOKEN" --db "$PGURI" ||
        { fail pgn_start "daemon $n did not start"; exit 1; }
    eval "P_$n=\$(cat \"\$T/$n.port\")"
done

# nginx: the README block, with the daemons' and its own loopback addresses
N=$T/nginx
mkdir -p "$N"
PN=$("$PY" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
sed -n '/^## Beyond one machine/,/^## /p' "$ROOT/README.md" | sed -n '/^```nginx$/,/^```$/p' |
    sed -e '1d' -e '$d' -e "s/10\.0\.0\.11:8080/127.0.0.1:$P_a/" -e "s/10\.0\.0\.12:8080/127.0.0.1:$P_b/" \
        -e "s/listen 80;/listen 127.0.0.1:$PN;/" > "$N/bvhoptd.conf"
grep -q "127.0.0.1:$P_a" "$N/bvhoptd.conf" && grep -q "listen 127.0.0.1:$PN;" "$N/bvhoptd.conf" &&
    pass pgn_readme_config || { fail pgn_readme_config "$(cat "$N/bvhoptd.conf")"; exit 1; }
cat > "$N/nginx.conf" <<EOF
daemon off;
worker_processes 1;
pid $N/nginx.pid;
error_log $N/error.log warn;
events { worker_connections 256; }
http {
    access_log $N/access.log;
    client_body_temp_path $N/body;
    proxy_temp_path $N/proxy;
    fastcgi_temp_path $N/fastcgi;
    uwsgi_temp_path $N/uwsgi;
    scgi_temp_path $N/scgi;
    include $N/bvhoptd.conf;
}
EOF
chmod 755 "$N"
"$NGINX" -p "$N" -e "$N/error.log" -c "$N/nginx.conf" 2>>"$N/error.log" &
PIDS="$PIDS $!"
STOP_PIDS="$STOP_PIDS $!" # SIGTERM first: its worker must go too
U="http://127.0.0.1:$PN"
i=0
until curl -s -o /dev/null "$U/healthz" || [ $i -gt 100 ]; do i=$((i + 1)); sleep 0.05; done
req GET /healthz
expect pgn_healthz_through_nginx 200 health.schema.json || { tail -5 "$N/error.log"; exit 1; }

A="Authorization: Bearer $TOKEN"
mesh_obj "$T/m.obj" 20000
mesh_obj "$T/small.obj" 20
req POST /v1/meshes --data-binary "@$T/small.obj"
expect pgn_token_required 401 error.schema.json
# a large upload without the token: the daemon reads and drops its body before
# the 401 (closing on it instead made nginx, still streaming the body, answer
# 502 about every other time and mark the daemon down)
bad=""
k=0
while [ $k -lt 8 ]; do
    req POST /v1/meshes -H 'Expect:' --data-binary "@$T/m.obj"
    [ "$CODE" = 401 ] || bad="$bad $CODE"
    k=$((k + 1))
done
[ -z "$bad" ] && ! grep -q 'upstream' "$N/error.log" && pass pgn_token_required_large_upload ||
    fail pgn_token_required_large_upload "answers:$bad; $(grep upstream "$N/error.log" | tail -2)"
req POST /v1/meshes -H "$A" --data-binary "@$T/m.obj"
expect pgn_upload 201 mesh.schema.json
MID=$(jget 'd["id"]')

JOBS=""
k=0
while [ $k -lt 6 ]; do
    req POST /v1/jobs -H "$A" -H 'Content-Type: application/json' \
        -d "{\"mesh_id\":\"$MID\",\"termination\":{\"max_iterations\":150},\"seed\":5}"
    JOBS="$JOBS $(jget 'd["id"]')"
    k=$((k + 1))
done
alldone=1
for id in $JOBS; do
    i=0
    while :; do
        req GET "/v1/jobs/$id" -H "$A"
        STATUS=$(jstatus)
        case "$STATUS" in done | failed | cancelled | interrupted) break ;; esac
        i=$((i + 1))
        [ $i -gt 1200 ] && break
        sleep 0.05
    done
    [ "$STATUS" = done ] || alldone=0
done
[ $alldone = 1 ] && pass pgn_jobs_done || fail pgn_jobs_done "a job ended $STATUS"
keep job.schema.json
[ "$(psql_q "SELECT count(DISTINCT owner) FROM job_runs")" = 2 ] && pass pgn_both_daemons_ran_jobs ||
    fail pgn_both_daemons_ran_jobs "$(psql_q "SELECT owner, count(*) FROM job_runs GROUP BY owner")"
grep -q " 200 " "$T/a.log" && grep -q " 200 " "$T/b.log" && pass pgn_both_daemons_answered ||
    fail pgn_both_daemons_answered "a: $(grep -c ' 200 ' "$T/a.log") b: $(grep -c ' 200 ' "$T/b.log")"

"$CLI" run "$T/m.obj" --max-iters 150 --seed 5 --bvh-out "$T/cli.json" > /dev/null 2>&1
same=0
for id in $JOBS; do
    req GET "/v1/jobs/$id/bvh" -H "$A"
    [ "$CODE" = 200 ] && cmp -s "$T/body" "$T/cli.json" && same=$((same + 1))
done
[ $same = 6 ] && ! grep -qi '^content-length' "$T/headers" && pass pgn_bvh_streamed_same_as_cli ||
    fail pgn_bvh_streamed_same_as_cli "$same of 6 identical"
set -- $JOBS
req GET "/v1/jobs/$1/history?since=100" -H "$A"
expect pgn_history 200 history.schema.json
req POST /v1/jobs -H "$A" -H 'Content-Type: application/json' -d "{\"mesh_id\":\"$MID\",\"termination\":{\"max_iterations\":0,\"time_limit_s\":60,\"converge\":{\"epsilon\":0}}}"
LJ=$(jget 'd["id"]')
i=0
while [ $i -lt 600 ]; do
    req GET "/v1/jobs/$LJ" -H "$A"
    [ "$(jstatus)" = running ] && break
    i=$((i + 1))
    sleep 0.05
done
req DELETE "/v1/jobs/$LJ" -H "$A"
i=0
while [ $i -lt 600 ]; do
    req GET "/v1/jobs/$LJ" -H "$A"
    [ "$(jstatus)" = cancelled ] && break
    i=$((i + 1))
    sleep 0.05
done
[ "$(jstatus)" = cancelled ] && pass pgn_cancel || fail pgn_cancel "$(jstatus)"

schema_check pgn_schemas
[ "$FAILS" -eq 0 ]
