#!/bin/sh
# bench_events.sh - what live event streams cost (not a test: measurements,
# nothing asserted). One daemon, 2 workers, both running long jobs on the
# 20k-triangle sphere; alone: BUILD=build sh tests/bench/bench_events.sh
# (tests/bench/run.sh calls it after bench_service.sh). Writes
# $OUT/service_events.md:
#
#  1. the workers' optimizer iterations per second and the CPU of every
#     other daemon thread (HTTP pool, ticker), over EV_SECONDS seconds, with
#     no stream open and with EV_STREAMS streams (curl -N, half on each job);
#  2. GET /v1/jobs/{id} under wrk (1 thread, 8 connections, EV_SECONDS s):
#     p50 / p99 without streams and with the streams open.
# Iterations per second are shared-machine figures (other load changes
# them); the CPU of the non-worker threads is what the streams add.
BUILD=${BUILD:-build}
OUT=${OUT:-tests/bench/out}
QUICK=${QUICK:-0}
N=${EV_STREAMS:-100}
S=${EV_SECONDS:-5}
[ "$QUICK" = 1 ] && S=3
command -v wrk >/dev/null 2>&1 || { echo "bench_events: wrk not installed: skipped" >&2; exit 0; }
T=$(mktemp -d "${TMPDIR:-/tmp}/bench-events.XXXXXX")
CURLS=""
DPID=""
trap 'for p in $CURLS $DPID; do kill "$p" 2>/dev/null; done; wait 2>/dev/null; rm -rf "$T"' EXIT
mkdir -p "$OUT"

"$BUILD/bvhopt" gen sphere --tris 20000 -o "$T/s.obj" >/dev/null || exit 1
"$BUILD/bvhoptd" --listen 127.0.0.1:0 --port-file "$T/port" --data "$T/d" --workers 2 \
    --max-event-streams $((N + 16)) --quiet 2>"$T/log" &
DPID=$!
i=0
while [ ! -s "$T/port" ]; do i=$((i + 1)); [ $i -gt 200 ] && exit 1; sleep 0.05; done
U="http://127.0.0.1:$(cat "$T/port")"
M=$(curl -s --data-binary @"$T/s.obj" -H 'Content-Type: model/obj' "$U/v1/meshes" |
    sed -n 's/^{"id":"\([^"]*\)".*/\1/p')
job() {
    curl -s -H 'Content-Type: application/json' "$U/v1/jobs" -d "{\"mesh_id\":\"$M\",\"seed\":$1,
      \"termination\":{\"time_limit_s\":600,\"max_iterations\":0,\"converge\":{\"epsilon\":0}}}" |
        sed -n 's/^{"id":"\([^"]*\)".*/\1/p'
}
J1=$(job 1)
J2=$(job 2)
iter() { curl -s "$U/v1/jobs/$1" | sed -n 's/.*"progress":{"iteration":\([0-9]*\).*/\1/p'; }
while [ -z "$(iter "$J1")" ] || [ -z "$(iter "$J2")" ]; do sleep 0.1; done

# cpu_phase: prints "ITERATIONS_PER_S OTHER_THREADS_CORES" over S seconds
# (the two busiest threads are the workers).
ticks() {
    for t in /proc/$DPID/task/*; do
        echo "${t##*/} $(sed 's/.*) //' "$t/stat" | awk '{print $12 + $13}')"
    done
}
cpu_phase() {
    a1=$(iter "$J1"); a2=$(iter "$J2"); ticks > "$T/t0"; t0=$(date +%s.%N)
    sleep "$S"
    b1=$(iter "$J1"); b2=$(iter "$J2"); ticks > "$T/t1"; t1=$(date +%s.%N)
    awk -v hz="$(getconf CLK_TCK)" -v dt="$(echo "$t1 - $t0" | bc)" \
        -v it="$((b1 - a1 + b2 - a2))" 'NR == FNR { a[$1] = $2; next }
        { d[++n] = ($2 - a[$1]) / hz / dt }
        END { for (i = 1; i <= n; i++) for (j = i + 1; j <= n; j++) if (d[j] > d[i]) { x = d[i]; d[i] = d[j]; d[j] = x }
              o = 0; for (i = 3; i <= n; i++) o += d[i]
              printf "%.0f %.3f %.2f\n", it / dt, o, d[1] + d[2] }' "$T/t0" "$T/t1"
}
wrk_phase() {
    wrk -t1 -c8 -d"${S}s" --latency "$U/v1/jobs/$J1" 2>&1 |
        awk '/^ +50%/ { p50 = $2 } /^ +99%/ { p99 = $2 } END { print p50, p99 }'
}

P0=$(cpu_phase)
W0=$(wrk_phase)
k=0
while [ $k -lt "$N" ]; do
    j=$J1; [ $((k % 2)) = 1 ] && j=$J2
    curl -sN -o /dev/null -m 600 "$U/v1/jobs/$j/events" &
    CURLS="$CURLS $!"
    k=$((k + 1))
done
sleep 2
P1=$(cpu_phase)
W1=$(wrk_phase)
open=$(ls /proc/$DPID/fd | wc -l)

{
    echo "# Event streams: what they cost"
    echo
    echo "bvhoptd, 2 workers, both optimizing the 20k-triangle sphere (insertion, no stop but"
    echo "time); $N streams = \`curl -N\` on GET /v1/jobs/{id}/events, half on each job."
    echo "$(nproc) cores, load average at the end $(cut -d' ' -f1-3 /proc/loadavg); $S s per phase."
    echo "Command: \`BUILD=$BUILD sh tests/bench/bench_events.sh\`."
    echo
    echo "| streams open | worker iterations/s (both) | workers' CPU (cores) | other daemon threads' CPU (cores) | GET /v1/jobs/{id} p50 | p99 |"
    echo "|---|---|---|---|---|---|"
    set -- $P0 $W0; echo "| 0 | $1 | $3 | $2 | $4 | $5 |"
    set -- $P1 $W1; echo "| $N | $1 | $3 | $2 | $4 | $5 |"
    echo
    echo "The latency is wrk's (1 thread, 8 connections), from the same machine; open descriptors"
    echo "of the daemon with the streams: $open."
} > "$OUT/service_events.md"
cat "$OUT/service_events.md"
