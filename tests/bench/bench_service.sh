#!/bin/sh
# bench_service.sh - the service section of the bench (not a test): bvhoptd
# under load on loopback. Called at the end of tests/bench/run.sh when wrk is
# installed (Debian wrk, in BENCH_DEBS); alone: BUILD=build sh tests/bench/bench_service.sh
#
#  1. load: wrk (1 thread, 8 connections) on the status and list routes
#     (GET /v1/jobs/{id}, /v1/jobs?limit=20, /v1/meshes?limit=20, /healthz,
#     round robin) while a client uploads meshes and submits jobs the whole
#     time: requests/s, p50 / p99, and every status; errors must be zero
#     besides explicit 429 (queue full) / 503;
#  2. memory: daemon RSS after warm-up, after 100 jobs + >= 10,000 requests,
#     and after another 100 jobs + >= 10,000 requests (growth in the second
#     round = no leak; the first round fills the documented caches); QUICK
#     runs rounds of 40 jobs + 4,000 requests (SERVICE_MEM_JOBS/_REQUESTS);
#  3. while every worker is busy (2 long jobs, --workers 2 = the cores):
#     p50 / p99 of GET /v1/jobs/{id} of a running job and of GET /healthz;
#  4. overhead: the same job (100k-triangle sphere, same parameters and
#     seed) through `bvhopt run` and through the daemon (POST -> seen done,
#     polling every 20 ms; workers at --worker-nice 0 like the CLI), alternating,
#     median of SERVICE_RUNS runs each; also the optimizer's own seconds of
#     both (the rest of the daemon's time is storing history and results);
#  5. batches: the time of POST /v1/batches with SERVICE_BATCH_JOBS (1,000)
#     meshes (median of 3 batches, each into a queue already holding the
#     previous ones), then wrk on GET /v1/batches/{id} of the first batch
#     (p50 / p99) while its jobs run on both workers; the claim time p99
#     (bvhoptd_claim_seconds_p99, the fair-share claim over every queued job).
#
# Writes tests/bench/out/service.md (and service.txt, the raw lines). Timing
# figures depend on the machine and its load (2 shared cores here); they are
# measurements, nothing is asserted except "no errors besides 429/503".
set -u
BUILD=${BUILD:-build}
OUT=${OUT:-tests/bench/out}
QUICK=${QUICK:-0}
RUNS=${SERVICE_RUNS:-5}
DUR=${SERVICE_SECONDS:-8}
MEM_JOBS=${SERVICE_MEM_JOBS:-100}
MEM_REQS=${SERVICE_MEM_REQUESTS:-10000}
[ "$QUICK" = 1 ] && { RUNS=${SERVICE_RUNS:-3}; DUR=${SERVICE_SECONDS:-4};
    MEM_JOBS=${SERVICE_MEM_JOBS:-40}; MEM_REQS=${SERVICE_MEM_REQUESTS:-4000}; }
D=$BUILD/bvhoptd
CLI=$BUILD/bvhopt
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
if [ -x /usr/bin/python3 ]; then PY=/usr/bin/python3; else PY=python3; fi
command -v wrk >/dev/null 2>&1 || { echo "bench_service: wrk not installed: skipped" >&2; exit 0; }
[ -x "$D" ] && [ -x "$CLI" ] || { echo "bench_service: $D or $CLI not built: skipped" >&2; exit 0; }
mkdir -p "$OUT" || exit 1
W=$(mktemp -d "${TMPDIR:-/tmp}/bvhoptd-bench.XXXXXX")
DPID=""
cleanup() {
    [ -n "$DPID" ] && kill -9 "$DPID" 2>/dev/null
    rm -rf "$W"
}
trap cleanup EXIT
trap 'exit 1' INT TERM
RAW=$OUT/service.txt
: > "$RAW"
log() { echo "bench_service: $*" >&2; }

# daemon NAME [options]: starts bvhoptd with data in $W/NAME; sets DPID, PORT, U
daemon() {
    n=$1
    shift
    rm -f "$W/$n.port"
    "$D" --listen 127.0.0.1:0 --data "$W/$n" --port-file "$W/$n.port" --quiet "$@" \
        2>>"$W/$n.log" &
    DPID=$!
    i=0
    while [ ! -s "$W/$n.port" ]; do
        i=$((i + 1))
        [ $i -gt 200 ] && { log "daemon did not start: $(tail -3 "$W/$n.log")"; exit 1; }
        sleep 0.05
    done
    PORT=$(cat "$W/$n.port")
    U=http://127.0.0.1:$PORT
}
stop_daemon() {
    kill -TERM "$DPID" 2>/dev/null
    wait "$DPID" 2>/dev/null
    DPID=""
}
rss() { sed -n 's/^VmRSS:[[:space:]]*\([0-9]*\).*/\1/p' "/proc/$DPID/status"; }

# wrk with a round-robin path list and per-status counts: prints one "WRK ..." line
cat > "$W/mix.lua" <<'EOF'
paths = {}
counts = {}
local i = 0
local threads = {}
function setup(thread) table.insert(threads, thread) end
function init(args) for _, p in ipairs(args) do paths[#paths + 1] = p end end
function request()
  i = i % #paths + 1
  return wrk.format("GET", paths[i])
end
function response(status, headers, body) counts[status] = (counts[status] or 0) + 1 end
function done(summary, latency, requests)
  local agg = {}
  for _, t in ipairs(threads) do
    for k, v in pairs(t:get("counts")) do agg[k] = (agg[k] or 0) + v end
  end
  local parts = {}
  for k, v in pairs(agg) do parts[#parts + 1] = k .. ":" .. v end
  table.sort(parts)
  local e = summary.errors
  io.write(string.format("WRK requests=%d seconds=%.2f rps=%.0f p50_ms=%.3f p99_ms=%.3f " ..
    "max_ms=%.3f connect_err=%d read_err=%d write_err=%d timeouts=%d status=%s\n",
    summary.requests, summary.duration / 1e6, summary.requests / (summary.duration / 1e6),
    latency:percentile(50) / 1e3, latency:percentile(99) / 1e3, latency.max / 1e3,
    e.connect, e.read, e.write, e.timeout, table.concat(parts, ",")))
end
EOF
wrk_mix() { # seconds connections path... -> the WRK line
    s=$1
    c=$2
    shift 2
    wrk -t1 -c"$c" -d"${s}s" --timeout 10s -s "$W/mix.lua" "$U" -- "$@" 2>&1 | grep '^WRK'
}
field() { echo "$1" | tr ' ' '\n' | sed -n "s/^$2=//p"; }

# the client side: uploads, job submissions, the overhead runs (Python, stdlib only)
cat > "$W/svc.py" <<'EOF'
import json, os, random, subprocess, sys, threading, time
sys.dont_write_bytecode = True
sys.path.insert(0, os.path.join(sys.argv[1], "tests", "server"))
import faultlib as F
port = int(sys.argv[3])
J = {"Content-Type": "application/json"}

def upload(tag, tris=600):
    r = F.request(port, "POST", "/v1/meshes", F.sphere_obj(tris, tag), {"Content-Type": "model/obj"})
    return r.status, (r.json() or {}).get("id")

def submit(mid, iters, seed=1, extra=None):
    p = {"mesh_id": mid, "seed": seed, "termination": {"max_iterations": iters}}
    p.update(extra or {})
    r = F.request(port, "POST", "/v1/jobs", json.dumps(p).encode(), J)
    return r.status, (r.json() or {}).get("id")

def status(jid):
    return F.request(port, "GET", "/v1/jobs/" + jid).json()

cmd = sys.argv[2]
if cmd == "seed":  # one mesh and one finished job for the status routes
    _, mid = upload("seed")
    _, jid = submit(mid, 10)
    while True:
        st = status(jid)
        if st["status"] == "done": break
        if st["status"] not in ("queued", "running"):
            sys.exit("seed job %s ended %s: %s" % (jid, st["status"], st.get("error")))
        time.sleep(0.02)
    print(mid, jid)
elif cmd == "load":  # uploads and submissions for N seconds; prints the status counts
    dur = float(sys.argv[4]); mid0 = sys.argv[5]
    counts = {}; lock = threading.Lock(); meshes = [mid0]; stop = time.time() + dur
    def note(kind, st):
        with lock:
            counts["%s %s" % (kind, st)] = counts.get("%s %s" % (kind, st), 0) + 1
    def uploader():
        k = 0
        while time.time() < stop:
            k += 1
            try:
                st, mid = upload("load-%d-%d" % (os.getpid(), k), random.choice([300, 1500, 4000]))
            except OSError as e:
                st, mid = "conn_error", None
            note("upload", st)
            if mid: meshes.append(mid)
            time.sleep(0.05)
    def submitter():
        k = 0
        while time.time() < stop:
            k += 1
            try:
                st, _ = submit(random.choice(meshes), random.randint(5, 40), k)
            except OSError:
                st = "conn_error"
            note("job", st)
            time.sleep(0.01)
    th = [threading.Thread(target=uploader), threading.Thread(target=submitter)]
    for t in th: t.start()
    for t in th: t.join()
    print(" ".join("%s=%d" % (k.replace(" ", ":"), v) for k, v in sorted(counts.items())))
elif cmd == "jobs":  # N small jobs, all waited for (the queue cap is respected)
    n = int(sys.argv[4]); mid = sys.argv[5]; ids = []; k = 0
    while len(ids) < n:
        st, jid = submit(mid, 20, len(ids) + 1, {"render": {"width": 32, "height": 24, "repeats": 1}})
        if st == 202: ids.append(jid)
        else: time.sleep(0.05)
    F.wait_jobs_final(port, ids, 600)
    print(len(ids))
elif cmd == "busy":  # two long jobs on the given mesh; waits until both run
    mid = sys.argv[4]; secs = float(sys.argv[5]); ids = []
    for s in (1, 2):
        _, jid = submit(mid, 0, s, {"termination": {"max_iterations": 0, "time_limit_s": secs,
                                                   "converge": {"epsilon": 0}}})
        ids.append(jid)
    t0 = time.time()
    while time.time() - t0 < 60:
        if F.request(port, "GET", "/healthz").json()["workers_busy"] == 2: break
        time.sleep(0.05)
    print(" ".join(ids))
elif cmd == "batchmeshes":  # N distinct small meshes; prints their ids, one line
    n = int(sys.argv[4]); ids = []
    for k in range(n):
        st, mid = upload("batch-%d" % k, 100)
        if st not in (200, 201): sys.exit("upload %d: HTTP %s" % (k, st))
        ids.append(mid)
    print(" ".join(ids))
elif cmd == "batches":  # 3 batches of the given meshes; prints the times and the ids
    ids = open(sys.argv[4]).read().split(); times = []; bids = []
    body = json.dumps({"mesh_ids": ids, "params": {"termination": {"max_iterations": 20}}}).encode()
    for k in range(3):
        t0 = time.monotonic()
        r = F.request(port, "POST", "/v1/batches", body, J, timeout=120)
        times.append(time.monotonic() - t0)
        if r.status != 202: sys.exit("batch %d: HTTP %s %s" % (k, r.status, r.body[:200]))
        bids.append(r.json()["id"])
    print("BATCH jobs=%d submit_s=%.3f submit_all=%s ids=%s" % (
        len(ids), sorted(times)[1], ",".join("%.3f" % x for x in times), ",".join(bids)))
elif cmd == "overhead":  # alternating CLI / daemon runs of the same job
    cli, scene, runs, iters = sys.argv[4], sys.argv[5], int(sys.argv[6]), int(sys.argv[7])
    r = F.request(port, "POST", "/v1/meshes", open(scene, "rb").read(), {"Content-Type": "model/obj"})
    mid = r.json()["id"]
    tc, td, tw, oc, od = [], [], [], [], []; cost_c = cost_d = None
    from datetime import datetime
    iso = lambda s: datetime.strptime(s, "%Y-%m-%dT%H:%M:%S.%fZ").timestamp()
    for k in range(runs):
        t0 = time.monotonic()
        out = subprocess.run([cli, "run", scene, "--max-iters", str(iters), "--seed", "1",
                              "--threads", "1", "--json"], capture_output=True, text=True)
        tc.append(time.monotonic() - t0)
        rc_ = json.loads(out.stdout)
        cost_c = rc_["final"]["cost"]
        oc.append(rc_["optimize"]["seconds"])
        t0 = time.monotonic()
        st, jid = submit(mid, iters, 1, {"threads": 1})
        while True:
            d = status(jid)
            if d["status"] not in ("queued", "running"): break
            time.sleep(0.02)
        td.append(time.monotonic() - t0)
        cost_d = d["result"]["final"]["cost"]
        od.append(d["result"]["optimize"]["seconds"])
        tw.append(iso(d["finished"]) - iso(d["started"]))
    med = lambda v: sorted(v)[len(v) // 2]
    print("OVERHEAD runs=%d cli_s=%.3f daemon_s=%.3f daemon_job_s=%.3f cli_opt_s=%.3f daemon_opt_s=%.3f overhead_s=%.3f overhead_pct=%.1f same_cost=%s cli_all=%s daemon_all=%s" % (
        runs, med(tc), med(td), med(tw), med(oc), med(od), med(td) - med(tc), 100 * (med(td) - med(tc)) / med(tc),
        cost_c == cost_d, ",".join("%.3f" % x for x in tc), ",".join("%.3f" % x for x in td)))
EOF
svc() { "$PY" "$W/svc.py" "$ROOT" "$@"; }

# ---------- 1. load ----------
log "load: wrk on status and list routes for ${DUR}s while uploads and jobs run"
daemon load --workers 2 --max-queue 20
seed() { # one mesh and one finished job; sets MID and JID or ends the section
    set -- $(svc seed "$PORT")
    [ $# = 2 ] || { log "the seed job did not finish: $(tail -1 "$W/$n.log")"; exit 1; }
    MID=$1
    JID=$2
}
seed
svc load "$PORT" "$DUR" "$MID" > "$W/load.out" &
LPID=$!
WL=$(wrk_mix "$DUR" 8 "/v1/jobs/$JID" "/v1/jobs?limit=20" "/v1/meshes?limit=20" /healthz)
wait $LPID
LOADGEN=$(cat "$W/load.out")
echo "load $WL" >> "$RAW"
echo "loadgen $LOADGEN" >> "$RAW"
stop_daemon

# ---------- 2. memory ----------
log "memory: RSS after warm-up, after $MEM_JOBS jobs + $MEM_REQS requests, after another round"
daemon mem --workers 2
seed
wrk_mix 1 4 "/v1/jobs/$JID" "/v1/jobs?limit=50" /v1/meshes >/dev/null
R0=$(rss)
mem_round() {
    svc jobs "$PORT" "$MEM_JOBS" "$MID" >/dev/null
    total=0
    while [ $total -lt "$MEM_REQS" ]; do
        l=$(wrk_mix 2 4 "/v1/jobs/$JID" "/v1/jobs?limit=50" "/v1/jobs/$JID/history" /v1/meshes)
        total=$((total + $(field "$l" requests)))
    done
    echo $total
}
N1=$(mem_round)
R1=$(rss)
N2=$(mem_round)
R2=$(rss)
echo "memory rss_kb_start=$R0 rss_kb_round1=$R1 rss_kb_round2=$R2 requests1=$N1 requests2=$N2 jobs_per_round=$MEM_JOBS" >> "$RAW"
stop_daemon

# ---------- 3. status latency while all workers are busy ----------
SCENE=$OUT/scenes/sphere_100k.obj
if [ ! -s "$SCENE" ]; then
    mkdir -p "$OUT/scenes"
    "$CLI" gen sphere --tris 100000 --seed 1 -o "$SCENE.tmp" >/dev/null && mv "$SCENE.tmp" "$SCENE"
fi
log "busy: p99 of GET /v1/jobs/{id} and /healthz while 2 of 2 workers run"
daemon busy --workers 2
MB=$(curl -s --data-binary "@$SCENE" -H 'Content-Type: model/obj' "$U/v1/meshes" |
    sed -n 's/^{"id":"\([^"]*\)".*/\1/p')
BUSYS=$((2 * DUR + 20))
set -- $(svc busy "$PORT" "$MB" "$BUSYS")
JB=$1
WJ=$(wrk_mix "$DUR" 4 "/v1/jobs/$JB")
WH=$(wrk_mix "$DUR" 4 /healthz)
BUSYNOW=$(curl -s "$U/healthz" | sed -n 's/.*"workers_busy":\([0-9]*\).*/\1/p')
echo "busy_job $WJ workers_busy_after=$BUSYNOW" >> "$RAW"
echo "busy_healthz $WH" >> "$RAW"
stop_daemon

# ---------- 4. overhead vs bvhopt run ----------
ITERS=${SERVICE_ITERS:-100}
log "overhead: $RUNS alternating runs of bvhopt run and the daemon, 100k triangles, $ITERS iterations"
daemon over --workers 1 --worker-nice 0 # the CLI runs at nice 0 too
OV=$(svc overhead "$PORT" "$CLI" "$SCENE" "$RUNS" "$ITERS")
echo "overhead $OV" >> "$RAW"
stop_daemon

# ---------- 5. batches ----------
BJOBS=${SERVICE_BATCH_JOBS:-1000}
log "batches: POST /v1/batches with $BJOBS meshes (3 times), GET /v1/batches/{id} p99 while it runs"
daemon batch --workers 2 --max-queue $((3 * BJOBS)) --max-batch-jobs "$BJOBS"
svc batchmeshes "$PORT" "$BJOBS" > "$W/batch.ids"
BL=$(svc batches "$PORT" "$W/batch.ids")
B1=$(field "$BL" ids | cut -d, -f1)
[ -n "$B1" ] || { log "the batches were not submitted: $BL"; exit 1; }
WB=$(wrk_mix "$DUR" 4 "/v1/batches/$B1")
BSTATE=$(curl -s "$U/v1/batches/$B1" | sed -n 's/.*"counts":\({[^}]*}\).*/\1/p')
CLAIM99=$(curl -s "$U/metrics" | sed -n 's/^bvhoptd_claim_seconds_p99 //p')
echo "batch $BL" >> "$RAW"
echo "batch_status $WB counts=$BSTATE claim_p99_s=$CLAIM99" >> "$RAW"
stop_daemon

# ---------- report ----------
ms() { echo "$1" | tr ' ' '\n' | sed -n "s/^$2=//p"; }
bad_status() { # statuses other than 2xx / 429 / 503 in a status=... list
    echo "$1" | tr ',' '\n' | grep -vE '^(2[0-9][0-9]|429|503):' | tr '\n' ' '
}
LST=$(ms "$WL" status)
errs="$(ms "$WL" connect_err)/$(ms "$WL" read_err)/$(ms "$WL" write_err)/$(ms "$WL" timeouts)"
LGBAD=$(echo "$LOADGEN" | tr ' ' '\n' | grep -vE ':(200|201|202|429|503)=' | tr '\n' ' ')
{
    echo "## Service (bvhoptd on loopback)"
    echo
    echo "$(date -u '+%Y-%m-%d %H:%M UTC'), $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg);"
    echo "wrk $(wrk --version 2>&1 | head -1 | cut -d' ' -f2), 1 thread. Raw lines: service.txt."
    echo
    echo "| measurement | result |"
    echo "|---|---|"
    echo "| load: status + list routes, 8 connections, ${DUR} s, uploads and jobs running | $(ms "$WL" rps) req/s, p50 $(ms "$WL" p50_ms) ms, p99 $(ms "$WL" p99_ms) ms, max $(ms "$WL" max_ms) ms |"
    echo "| load: statuses seen by wrk | $LST |"
    echo "| load: socket errors connect/read/write/timeout | $errs |"
    echo "| load: uploads and submissions meanwhile | $LOADGEN |"
    echo "| load: errors besides 429/503 | $( [ -z "$(bad_status "$LST")$LGBAD" ] && [ "$errs" = 0/0/0/0 ] && echo none || echo "**$(bad_status "$LST") $LGBAD $errs**") |"
    echo "| memory: RSS after warm-up | $R0 kB |"
    echo "| memory: after $MEM_JOBS jobs + $N1 requests | $R1 kB |"
    echo "| memory: after another $MEM_JOBS jobs + $N2 requests | $R2 kB (round 2 growth $((R2 - R1)) kB) |"
    echo "| all workers busy: GET /v1/jobs/{id} of a running job | $(ms "$WJ" rps) req/s, p50 $(ms "$WJ" p50_ms) ms, p99 $(ms "$WJ" p99_ms) ms |"
    echo "| all workers busy: GET /healthz | $(ms "$WH" rps) req/s, p50 $(ms "$WH" p50_ms) ms, p99 $(ms "$WH" p99_ms) ms |"
    echo "| batches: POST /v1/batches with $(ms "$BL" jobs) meshes (median of 3; into a queue of 0, 1 and 2 such batches) | $(ms "$BL" submit_s) s (all: $(ms "$BL" submit_all)) |"
    echo "| batches: GET /v1/batches/{id} of the first batch while its jobs run, 4 connections, ${DUR} s | $(ms "$WB" rps) req/s, p50 $(ms "$WB" p50_ms) ms, p99 $(ms "$WB" p99_ms) ms; statuses $(ms "$WB" status); counts at the end $BSTATE |"
    echo "| batches: claim transaction p99 with up to $((3 * BJOBS)) queued (fair share) | $CLAIM99 s |"
    echo "| overhead: \`bvhopt run\` vs daemon, sphere 100k, $ITERS iterations, seed 1 (median of $(ms "$OV" runs)) | CLI $(ms "$OV" cli_s) s (process start to exit), daemon $(ms "$OV" daemon_s) s (POST to seen done, polled every 20 ms; the job itself $(ms "$OV" daemon_job_s) s): +$(ms "$OV" overhead_s) s ($(ms "$OV" overhead_pct) %); optimizer alone $(ms "$OV" cli_opt_s) s vs $(ms "$OV" daemon_opt_s) s; same final cost: $(ms "$OV" same_cost) |"
    echo
    echo "Memory bounds (what round 1 may fill): SQLite page cache up to 2 MiB per connection"
    echo "(one connection per HTTP thread, worker and main: 4 + 2 + 1 here) and 64 prepared"
    echo "statements each; libmicrohttpd 128 KiB per open connection; one history buffer per"
    echo "worker (512 rows between flushes); glibc malloc arenas keep freed memory per thread."
    echo "Nothing grows with the number of requests or jobs served."
} > "$OUT/service.md"
cat "$OUT/service.md"
