#!/bin/sh
# bench_cluster.sh - the service section's figures for several daemons on one
# PostgreSQL (not a test: measurements, nothing asserted). A throwaway cluster
# (tests/server/pglib.sh: Debian postgresql, Unix socket, fsync off) on this
# machine; alone: BUILD=build sh tests/bench/bench_cluster.sh (tests/bench/run.sh
# calls it after bench_service.sh). Writes $OUT/service_cluster.md:
#
#  1. throughput of CPU-bound jobs: CLUSTER_JOBS jobs (the 20k-triangle
#     sphere, 2000 insertion iterations, ~1.3 s each, seeds 1..N) through
#     1 daemon x 1 worker, then through 2 daemons x 1 worker on the same
#     database (--worker-nice 0): jobs per second from the first job's
#     creation to the last one's end (the database's clock), the median of
#     CLUSTER_RUNS runs, and the ratio; the same for short jobs (400
#     iterations, ~0.3 s, where storing the result is ~10 % of a job);
#  2. claim latency with 1000 queued jobs: 1000 tiny jobs (300 triangles,
#     1 iteration) put in the queue at once, then one daemon with 2 workers
#     drains it; bvhoptd_claim_seconds_p99 (the claim transactions of its
#     workers: FOR UPDATE SKIP LOCKED, the run row, the commit) once 200
#     claims are done, the queue still holding 800 or more;
#  3. GET /v1/jobs/{id} while every worker is busy: 2 daemons x 1 worker, both
#     running long jobs; wrk (1 thread, 8 connections, 5 s) against daemon A
#     for a job running on daemon B, then on daemon A: p50 / p99;
#  4. storage of the same job (the 20k sphere, 400 iterations, a 256x192
#     render with image and heat map) in SQLite + files (data directory after
#     a clean stop) and in PostgreSQL (pg_total_relation_size of every table,
#     less the empty schema): bytes and the overhead in %;
#  5. a large BVH streamed (../shared/scenes/city_composite.obj, 931k
#     triangles, when present; optimizer none): GET /bvh?format=binary and the
#     JSON form from SQLite and from PostgreSQL: seconds (curl) and the
#     daemon's RSS growth while it streams (sampled every 10 ms).
BUILD=${BUILD:-build}
OUT=${OUT:-tests/bench/out}
QUICK=${QUICK:-0}
JOBS_N=${CLUSTER_JOBS:-12}
RUNS=${CLUSTER_RUNS:-3}
[ "$QUICK" = 1 ] && { JOBS_N=${CLUSTER_JOBS:-8}; RUNS=${CLUSTER_RUNS:-1}; }
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
case "$BUILD" in /*) ;; *) BUILD=$ROOT/$BUILD ;; esac
export BUILD
set -- # lib.sh and pglib.sh read no arguments
. "$ROOT/tests/server/lib.sh"
. "$ROOT/tests/server/pglib.sh"
[ -x "$BVHOPTD" ] || { echo "bench_cluster: $BVHOPTD not built: skipped" >&2; exit 0; }
command -v wrk >/dev/null 2>&1 || { echo "bench_cluster: wrk not installed: skipped" >&2; exit 0; }
pg_start bench_cluster > "$T/pg.out" || { cat "$T/pg.out" >&2; exit 0; }
log() { echo "bench_cluster: $(date +%T) $*" >&2; }
newdb() { as_pg "$PGBIN/createdb" -h "$PGSOCK" -p "$PGPORT" -U bvhopt "$1"; }
uri() { echo "postgresql://bvhopt@/$1?host=$PGSOCK&port=$PGPORT"; }
now() { "$PY" -c 'import time; print("%.3f" % time.time())'; }
median() { tr ' ' '\n' | grep . | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
mesh_obj "$T/m.obj" 20000
mesh_obj "$T/tiny.obj" 300
REPORT=$OUT/service_cluster.md
CPU=$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -1)
LOAD0=$(cut -d' ' -f1-3 /proc/loadavg)

# POSTs N jobs round-robin over the URLs in $URLS (database $PGDB); waits
# until all are done; prints jobs per second: N over the span from the first
# job's creation to the last one's end, both in the database's clock. The
# wait polls the database's counts (one GET /metrics every 0.2 s: nothing
# else is queued or running) and the span does not depend on when a poll
# sees the end: a poll per job every 20 ms (as this once did) spent a good
# part of a core in curl while both cores should run jobs.
run_jobs() {
    n=$1
    iters=$2
    ids=""
    k=0
    set -- $URLS
    while [ $k -lt $n ]; do
        eval "U=\${$((k % $# + 1))}"
        req POST /v1/jobs -H 'Content-Type: application/json' \
            -d "{\"mesh_id\":\"$MID\",\"termination\":{\"max_iterations\":$iters,\"converge\":{\"epsilon\":0}},\"seed\":$((k + 1))}"
        ids="$ids${ids:+,}'$(sed -n 's/^{"id":"\([^"]*\)".*/\1/p' "$T/body")'"
        k=$((k + 1))
    done
    while :; do
        req GET /metrics
        q=$(awk -F'[ {}"]+' '$1 == "bvhoptd_jobs" && ($3 == "queued" || $3 == "running") { s += $4 } END { print s + 0 }' "$T/body")
        [ "$CODE" = 200 ] && [ "$q" = 0 ] && break
        sleep 0.2
    done
    bad=$(psql_q "SELECT id || ' ' || status FROM jobs WHERE id IN ($ids) AND status <> 'done'")
    [ -z "$bad" ] || log "not done: $bad"
    psql_q "SELECT round($n * 1000.0 / (max(finished) - min(created)), 3) FROM jobs WHERE id IN ($ids)"
}

# --- 1. throughput: 1 x 1 against 2 x 1, for short jobs (400 iterations,
# ~0.3 s: storing the result is ~10 % of a job) and CPU-bound ones (2000)
throughput() { # ITERS: sets ONE, TWO, RATIO, one, two
    log "throughput: $JOBS_N jobs of $1 iterations, $RUNS runs"
    one="" two=""
    r=0
    while [ $r -lt $RUNS ]; do
        newdb "t$1_$r"
        srv_start "t1_$r" --workers 1 --worker-nice 0 --quiet --db "$(uri "t$1_$r")" || exit 1
        URLS=$U
        req POST /v1/meshes --data-binary "@$T/m.obj"
        MID=$(jget 'd["id"]')
        one="$one $(PGDB="t$1_$r" run_jobs "$JOBS_N" "$1")"
        A=$SRV_PID
        srv_start "t2_$r" --workers 1 --worker-nice 0 --quiet --db "$(uri "t$1_$r")" || exit 1
        URLS="$URLS $U"
        two="$two $(PGDB="t$1_$r" run_jobs "$JOBS_N" "$1")"
        kill -TERM "$A" "$SRV_PID"
        wait "$A" "$SRV_PID" 2>/dev/null
        r=$((r + 1))
    done
    ONE=$(echo "$one" | median)
    TWO=$(echo "$two" | median)
    RATIO=$("$PY" -c "print('%.2f' % ($TWO / $ONE))")
    log "$1 iterations: 1x1 $one / 2x1 $two jobs/s"
}
throughput 400
S_ONE=$ONE S_TWO=$TWO S_RATIO=$RATIO S_one=$one S_two=$two
throughput 2000

# --- 2. claim latency with 1000 queued
log "claim latency with 1000 queued"
newdb claim
srv_start claim0 --workers 1 --quiet --max-queue 5000 --db "$(uri claim)" || exit 1
req POST /v1/meshes --data-binary "@$T/tiny.obj"
TMID=$(jget 'd["id"]')
req POST /v1/jobs -H 'Content-Type: application/json' -d "{\"mesh_id\":\"$TMID\",\"termination\":{\"max_iterations\":1}}"
TJ=$(jget 'd["id"]')
sleep 0.5
kill -TERM "$SRV_PID"
wait "$SRV_PID" 2>/dev/null
PGDB=claim psql_q "INSERT INTO jobs (id, mesh_id, status, params, limits, clamped, created, max_attempts)
    SELECT 'j_' || translate(substr(md5(random()::text || g::text), 1, 20), '0123456789', 'klmnopqrst'),
           mesh_id, 'queued', params, limits, clamped, created, max_attempts
    FROM jobs, generate_series(1, 1000) g WHERE id = '$TJ'" > /dev/null
QUEUED=$(PGDB=claim psql_q "SELECT count(*) FROM jobs WHERE status = 'queued'")
srv_start claim1 --workers 2 --quiet --max-queue 5000 --db "$(uri claim)" || exit 1
while :; do
    req GET /metrics
    c=$(sed -n 's/^bvhoptd_claims_total //p' "$T/body")
    [ "${c:-0}" -ge 200 ] && break
    sleep 0.01
done
P99=$(sed -n 's/^bvhoptd_claim_seconds_p99 //p' "$T/body")
CSUM=$(sed -n 's/^bvhoptd_claim_seconds_total //p' "$T/body")
LEFT=$(PGDB=claim psql_q "SELECT count(*) FROM jobs WHERE status = 'queued'")
CMEAN=$("$PY" -c "print('%.2f' % (1000 * $CSUM / $c))")
P99MS=$("$PY" -c "print('%.2f' % (1000 * $P99))")
kill -TERM "$SRV_PID"
wait "$SRV_PID" 2>/dev/null
log "claims $c, p99 $P99MS ms, mean $CMEAN ms, $QUEUED queued at start, $LEFT left"

# --- 3. GET while every worker is busy
log "GET p99 while busy"
newdb busy
srv_start busyA --workers 1 --quiet --db "$(uri busy)" || exit 1
UA=$U PA=$SRV_PID
srv_start busyB --workers 1 --quiet --db "$(uri busy)" || exit 1
UB=$U PB=$SRV_PID
U=$UA
req POST /v1/meshes --data-binary "@$T/m.obj"
MID=$(jget 'd["id"]')
LONG="{\"mesh_id\":\"$MID\",\"termination\":{\"max_iterations\":0,\"time_limit_s\":30,\"converge\":{\"epsilon\":0}}}"
req POST /v1/jobs -H 'Content-Type: application/json' -d "$LONG"
L1=$(jget 'd["id"]')
req POST /v1/jobs -H 'Content-Type: application/json' -d "$LONG"
L2=$(jget 'd["id"]')
wait_status "$L1" running 30
wait_status "$L2" running 30
pa=$(PGDB=busy psql_q "SELECT id FROM jobs WHERE status = 'running' AND lease_owner LIKE '% pid $PA %'")
pb=$(PGDB=busy psql_q "SELECT id FROM jobs WHERE status = 'running' AND lease_owner LIKE '% pid $PB %'")
wrk1() { wrk -t1 -c8 -d5s --latency "$UA/v1/jobs/$1" 2>&1; }
W_B=$(wrk1 "$pb")
W_A=$(wrk1 "$pa")
pct() { echo "$1" | awk -v p="$2" '$1 == p {print $2}'; }
rps() { echo "$1" | sed -n 's/^Requests\/sec:[[:space:]]*//p'; }
GB50=$(pct "$W_B" 50%) GB99=$(pct "$W_B" 99%) GA50=$(pct "$W_A" 50%) GA99=$(pct "$W_A" 99%)
RB=$(rps "$W_B") RA=$(rps "$W_A")
U=$UA
req DELETE "/v1/jobs/$L1"
req DELETE "/v1/jobs/$L2"
kill -TERM "$PA" "$PB"
wait "$PA" "$PB" 2>/dev/null
log "GET job on B via A: p50 $GB50 p99 $GB99; job on A via A: p50 $GA50 p99 $GA99"

# --- 4. storage of one job, SQLite + files against PostgreSQL
log "storage"
STOREJOB="{\"termination\":{\"max_iterations\":400,\"converge\":{\"epsilon\":0}},\"seed\":1,\"render\":{\"width\":256,\"height\":192,\"repeats\":1,\"heatmap\":true}}"
one_job() { # daemon options...: uploads, runs the job, stops the daemon
    srv_start store "$@" --workers 1 --quiet || exit 1
    req POST /v1/meshes --data-binary "@$T/m.obj"
    m=$(jget 'd["id"]')
    req POST /v1/jobs -H 'Content-Type: application/json' -d "{\"mesh_id\":\"$m\",${STOREJOB#\{}"
    wait_job "$(jget 'd["id"]')" 120
    srv_stop
}
DBSIZE="SELECT sum(pg_total_relation_size(c.oid)) FROM pg_class c JOIN pg_namespace n ON n.oid = c.relnamespace
        WHERE n.nspname = 'public' AND c.relkind IN ('r', 'm')"
newdb store
srv_start store0 --workers 1 --quiet --db "$(uri store)" && srv_stop
PG0=$(PGDB=store psql_q "$DBSIZE")
one_job --db "$(uri store)"
PGDB=store psql_q "VACUUM ANALYZE" > /dev/null
PG1=$(PGDB=store psql_q "$DBSIZE")
rm -rf "$T/store"
srv_start store --workers 1 --quiet && srv_stop
SQ0=$(du -sb "$T/store" | cut -f1)
rm -rf "$T/store"
one_job
SQ1=$(du -sb "$T/store" | cut -f1)
BLOBS=$(PGDB=store psql_q "SELECT sum(bytes) FROM blobs")
PGJ=$((PG1 - PG0))
SQJ=$((SQ1 - SQ0))
OVER=$("$PY" -c "print('%+.1f' % (100.0 * ($PGJ - $SQJ) / $SQJ))")
log "storage: sqlite $SQJ B, postgresql $PGJ B ($OVER %)"

# --- 5. a large BVH streamed
CITY=${BVHOPT_SCENES:-$ROOT/../shared/scenes}/city_composite.obj
BIG=""
if [ -f "$CITY" ]; then
    log "large BVH: $CITY"
    rss_of() { sed -n 's/^VmRSS:[[:space:]]*\([0-9]*\).*/\1/p' "/proc/$1/status"; }
    stream() { # URL-suffix -> "seconds bytes rss_growth_MB"
        base=$(rss_of "$SRV_PID")
        ( peak=$base; while kill -0 "$SRV_PID" 2>/dev/null && [ ! -f "$T/stream.done" ]; do
              r=$(rss_of "$SRV_PID"); [ "${r:-0}" -gt "$peak" ] && peak=$r; sleep 0.01; done
          echo "$peak" > "$T/stream.peak" ) &
        sp=$!
        out=$(curl -s -o /dev/null -w '%{time_total} %{size_download}' "$U/v1/jobs/$BJ/bvh$1")
        touch "$T/stream.done"
        wait $sp
        rm -f "$T/stream.done"
        echo "$out $(( ($(cat "$T/stream.peak") - base) / 1024 ))"
    }
    big_run() { # daemon options...: "bin_s bin_bytes bin_MB json_s json_bytes json_MB"
        srv_start big "$@" --workers 1 --quiet --max-triangles 2000000 || exit 1
        req POST /v1/meshes --data-binary "@$CITY"
        m=$(jget 'd["id"]')
        req POST /v1/jobs -H 'Content-Type: application/json' -d "{\"mesh_id\":\"$m\",\"optimizer\":{\"method\":\"none\"}}"
        BJ=$(jget 'd["id"]')
        wait_job "$BJ" 600
        stream "?format=binary" > /dev/null # warm the caches once
        echo "$(stream "?format=binary") $(stream "")"
        srv_stop
        rm -rf "$T/big"
    }
    SQB=$(big_run)
    newdb big
    PGB=$(big_run --db "$(uri big)")
    f() { echo "$1" | cut -d' ' -f"$2"; }
    BIG="| $(basename "$CITY") BVH (931k triangles) from SQLite: binary $(f "$SQB" 2) B in $(f "$SQB" 1) s, JSON $(f "$SQB" 5) B in $(f "$SQB" 4) s | RSS growth while streaming: $(f "$SQB" 3) / $(f "$SQB" 6) MB |
| the same from PostgreSQL: binary in **$(f "$PGB" 1) s**, JSON in **$(f "$PGB" 4) s** | RSS growth: $(f "$PGB" 3) / $(f "$PGB" 6) MB |"
    log "large BVH: sqlite $SQB / postgresql $PGB"
fi

cat > "$REPORT" <<EOF
## Several daemons on one PostgreSQL (bench_cluster.sh)

Machine: $(nproc) cores ($CPU), shared with other work (load average $LOAD0 at the start,
$(cut -d' ' -f1-3 /proc/loadavg) at the end: the throughput ratio needs two idle cores); PostgreSQL $("$PGBIN/postgres" --version | awk '{print $3}')
on this machine (Unix socket, fsync off), the daemons on loopback. Command:
\`BUILD=build sh tests/bench/bench_cluster.sh\` (CLUSTER_JOBS=$JOBS_N, CLUSTER_RUNS=$RUNS).

| figure | value |
|---|---|
| throughput of CPU-bound jobs, 1 daemon x 1 worker ($JOBS_N jobs: 20k-triangle sphere, 2000 iterations; median of $RUNS) | $ONE jobs/s (runs: $one) |
| the same, 2 daemons x 1 worker, same database | $TWO jobs/s (runs: $two) |
| ratio 2 x 1 / 1 x 1 | **$RATIO x** |
| short jobs (400 iterations, storing the result ~10 % of a job): 1 x 1 / 2 x 1 | $S_ONE / $S_TWO jobs/s (runs: $S_one / $S_two): **$S_RATIO x** |
| claim transaction p99 / mean ($c claims by 2 workers of one daemon, queue $QUEUED -> $LEFT) | **$P99MS ms** / $CMEAN ms |
| GET /v1/jobs/{id} through daemon A of a job running on daemon B, both workers busy (wrk 8 conn, 5 s) | p50 $GB50, **p99 $GB99**, $RB req/s |
| GET /v1/jobs/{id} through daemon A of its own running job | p50 $GA50, **p99 $GA99**, $RA req/s |
| storage of one job (mesh 20k triangles, BVH, history, 2 PNGs): SQLite + files | $SQJ bytes |
| the same in PostgreSQL (all tables and indexes; blobs hold $BLOBS bytes) | $PGJ bytes (**$OVER %**) |
$BIG
EOF
cat "$REPORT"
