#!/bin/sh
# cli_remote.sh - the remote commands of bvhopt (submit, status, list, cancel,
# history, bvh, render, image, batch) against a real bvhoptd on a free
# loopback port with a temporary data directory (tests/server/lib.sh): the
# happy paths with their --json / --csv output parsed, the job equal to
# `bvhopt run` with the same options, the SVG plot well-formed with one point
# per history row, Ctrl-C while waiting, and the error paths with their exit
# statuses (server down 3, bad token 3 with the server's message, bad mesh 2,
# unknown job 3, bad usage 2, a job that did not finish 'done' 1).
# Prints PASS / FAIL / SKIP lines.
echo "CASES 64" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
. "$(dirname "$0")/server/lib.sh"
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BVHOPTD="$ROOT/$BUILD/bvhoptd"
case "$BUILD" in /*) BVHOPTD="$BUILD/bvhoptd" ;; esac
CLI="$(dirname "$BVHOPTD")/bvhopt"
unset BVHOPT_SERVER BVHOPT_TOKEN http_proxy https_proxy HTTP_PROXY HTTPS_PROXY all_proxy ALL_PROXY
NO_PROXY=127.0.0.1,localhost
no_proxy=$NO_PROXY
export NO_PROXY no_proxy

[ -x "$BVHOPTD" ] || { skip remote "$BVHOPTD not built"; exit 0; }
[ -x "$CLI" ] || { skip remote "$CLI not built"; exit 0; }
command -v "$PY" >/dev/null 2>&1 || { skip remote "python3 not installed"; exit 0; }

# CHECK; res NAME $?: PASS when CHECK's status (given on the same line) is 0,
# else FAIL with $DETAIL (set before the check). A missing status fails.
res() {
    case "$2" in
    0) pass "remote_$1" ;;
    [1-9]*) fail "remote_$1" "$DETAIL" ;;
    *) fail "remote_$1" "res called without the check's status" ;;
    esac
    DETAIL=
}
# run ARGS...: runs the CLI with stdout in $T/out, stderr in $T/err, status in RC.
run() {
    "$CLI" "$@" > "$T/out" 2> "$T/err" < /dev/null
    RC=$?
}
# py EXPR FILE: evaluates a Python expression on the JSON document in FILE (`d`).
py() {
    "$PY" -c '
import json, sys
try:
    d = json.load(open(sys.argv[2]))
    v = eval(sys.argv[1])
except Exception as e:
    print("<%s: %s>" % (type(e).__name__, e)); sys.exit(0)
print(v if isinstance(v, str) else json.dumps(v))' "$1" "$2"
}
# job_state JOB: "status" plus "+" once it reports progress (straight over
# HTTP: cheap even when the CLI runs under a sanitizer).
job_state() {
    "$PY" - "$U" "$1" <<'PYEOF'
import json, sys, urllib.request
try:
    o = urllib.request.build_opener(urllib.request.ProxyHandler({}))
    j = json.load(o.open(sys.argv[1] + "/v1/jobs/" + sys.argv[2], timeout=10))
    print(j["status"] + ("+" if j["progress"] else ""))
except Exception:
    print("?")
PYEOF
}
# wait_running JOB: until the job runs and has progress (20 s at most).
wait_running() {
    [ -n "$1" ] || return 1
    "$PY" - "$U" "$1" <<'PYEOF'
import json, sys, time, urllib.request
o = urllib.request.build_opener(urllib.request.ProxyHandler({}))
end = time.time() + 20
while time.time() < end:
    try:
        j = json.load(o.open(sys.argv[1] + "/v1/jobs/" + sys.argv[2], timeout=10))
        if j["status"] == "running" and j["progress"]:
            sys.exit(0)
        if j["status"] not in ("queued", "running"):
            sys.exit(1)
    except Exception:
        pass
    time.sleep(0.05)
sys.exit(1)
PYEOF
}
# first_line FILE: waits (20 s at most) for a first line in FILE and prints it.
first_line() {
    i=0
    while [ ! -s "$1" ] && [ $i -lt 400 ]; do
        i=$((i + 1))
        sleep 0.05
    done
    head -1 "$1"
}

mesh_obj "$T/a.obj" 2000
mesh_obj "$T/b.obj" 600
printf 'v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n' > "$T/bad.obj"
srv_start main --workers 2 || { fail remote_start "daemon did not start"; exit 1; }
export BVHOPT_SERVER="$U"

# ---- help ----
bad=""
for c in submit status list cancel history bvh render image batch; do
    "$CLI" $c --help > "$T/help" 2>&1 || bad="$bad $c(exit)"
    grep -q -- "--server" "$T/help" && grep -q "usage: bvhopt" "$T/help" || bad="$bad $c"
done
DETAIL="commands:$bad"
[ -z "$bad" ]; res help_every_command $?
"$CLI" submit --help > "$T/help" 2>&1
grep -q -- "--max-iters" "$T/help"; res submit_help_has_job_options $?
"$CLI" --help > "$T/help" 2>&1
sh -c "grep -q 'batch DIR|LIST' '$T/help' && grep -q 'submit MESH' '$T/help'"; res main_help_lists_remote $?

# ---- submit --wait --json ----
OPTS="--max-iters 40 --seed 7 --batch 0.02 --render 48x32 --repeats 1"
run submit "$T/a.obj" "$T/b.obj" $OPTS --wait --json
cp "$T/out" "$T/sub.json"
cp "$T/err" "$T/sub.err"
DETAIL="rc $RC: $(head -c 300 "$T/err")"
[ "$RC" -eq 0 ]; res submit_wait_exit0 $?
DETAIL=$(head -c 400 "$T/sub.json")
[ "$(py '[j["status"] for j in d["jobs"]]' "$T/sub.json")" = '["done", "done"]' ]; res submit_json_two_done $?
J1=$(py 'd["jobs"][0]["id"]' "$T/sub.json")
J2=$(py 'd["jobs"][1]["id"]' "$T/sub.json")
M1=$(py 'd["jobs"][0]["mesh_id"]' "$T/sub.json")
DETAIL=$(head -c 400 "$T/sub.json")
[ "$(py '[d["jobs"][0]["params"][k] for k in ("seed", "leaf_size")] + [d["jobs"][0]["params"]["optimizer"]["batch"], d["jobs"][1]["result"]["optimize"]["iterations"], d["jobs"][0]["params"]["render"]["width"]]' "$T/sub.json")" = "[7, 1, 0.02, 40, 48]" ]; res submit_json_params $?
DETAIL=$(cat "$T/sub.err")
sh -c "grep -q '$J1.*done: cost' '$T/sub.err' && grep -q '$J2.*done: cost' '$T/sub.err'"; res submit_wait_progress_lines $?

# each mesh once: the same file twice is one job; the server deduplicates contents
run submit "$T/a.obj" "$T/a.obj" --max-iters 5
DETAIL="rc $RC: $(cat "$T/out" "$T/err")"
[ "$RC" -eq 0 ] && [ "$(wc -l < "$T/out")" -eq 1 ] && grep -q '^j_[a-z2-7]\{20\}$' "$T/out"; res submit_prints_ids $?
J3=$(head -1 "$T/out")
DETAIL="$(ls "$T/main/meshes")"
[ "$(ls "$T/main/meshes" | wc -l)" -eq 2 ]; res submit_mesh_stored_once $?

# ---- status ----
run status "$J1" --json
DETAIL="rc $RC $(head -c 300 "$T/out")"
[ "$RC" -eq 0 ] && [ "$(py '[d["jobs"][0]["id"], d["jobs"][0]["status"]]' "$T/out")" = "[\"$J1\", \"done\"]" ]; res status_json $?
run status "$J1" "$J3"
DETAIL="rc $RC $(head -c 300 "$T/out")"
[ "$RC" -eq 0 ] && grep -q "^job $J1: done" "$T/out" && grep -q "^job $J3: " "$T/out" &&
    grep -q "result .*-> " "$T/out"; res status_text $?
run status "$J3" --json
[ "$(py 'd["jobs"][0]["mesh_id"]' "$T/out")" = "$M1" ]; res submit_dedup_same_mesh $?

# ---- list ----
run list --json
DETAIL="rc $RC $(head -c 300 "$T/out")"
[ "$RC" -eq 0 ] && [ "$(py 'len(d["jobs"])' "$T/out")" -ge 3 ]; res list_json $?
run list --status done --limit 2 --json
DETAIL="$(head -c 300 "$T/out")"
[ "$(py '[j["status"] for j in d["jobs"]]' "$T/out")" = '["done", "done"]' ]; res list_status_limit $?
run list
grep -q "^$J1  *done" "$T/out"; res list_text $?
run list --status nonsense
[ "$RC" -eq 2 ]; res list_bad_status_exit2 $?

# ---- history ----
run history "$J1" --json
cp "$T/out" "$T/hist.json"
DETAIL="rc $RC $(head -c 300 "$T/out")"
[ "$RC" -eq 0 ] && [ "$(py '[len(d["history"]), d["history"][0]["iteration"], d["history"][-1]["iteration"], d["job_id"]]' "$T/hist.json")" = "[41, 0, 40, \"$J1\"]" ]; res history_json $?
run history "$J1" --csv
cp "$T/out" "$T/hist.csv"
DETAIL="$(head -3 "$T/hist.csv")"
[ "$(head -1 "$T/hist.csv")" = "iteration,cost,seconds,moved" ] && [ "$(wc -l < "$T/hist.csv")" -eq 42 ]; res history_csv $?
DETAIL="csv and json costs differ"
"$PY" -c '
import csv, json, sys
rows = list(csv.DictReader(open(sys.argv[1])))
h = json.load(open(sys.argv[2]))["history"]
sys.exit(0 if [float(r["cost"]) for r in rows] == [x["cost"] for x in h] else 1)' "$T/hist.csv" "$T/hist.json"; res history_csv_exact $?
run history "$J1" --plot "$T/h.svg"
DETAIL="rc $RC $(cat "$T/err")"
[ "$RC" -eq 0 ] && [ -s "$T/h.svg" ] && [ ! -e "$T/h.svg.part" ]; res history_plot_exit0 $?
out=$("$PY" - "$T/h.svg" <<'PYEOF'
import sys, xml.etree.ElementTree as ET
ns = "{http://www.w3.org/2000/svg}"
try:
    root = ET.parse(sys.argv[1]).getroot()
except Exception as e:
    print("not XML: %s" % e); sys.exit(0)
if root.tag != ns + "svg":
    print("root is " + root.tag); sys.exit(0)
lines = {p.get("id"): p for p in root.iter(ns + "polyline")}
texts = " | ".join(t.text or "" for t in root.iter(ns + "text"))
bad = []
for sid in ("series-SAH-cost", "series-elapsed-time"):
    p = lines.get(sid)
    if p is None:
        bad.append("no " + sid); continue
    pts = p.get("points").split()
    if len(pts) != 41 or p.get("data-points") != "41":
        bad.append("%s has %d points" % (sid, len(pts)))
    for xy in pts:
        x, y = (float(v) for v in xy.split(","))
        if not (0 <= x <= float(root.get("width")) and 0 <= y <= float(root.get("height"))):
            bad.append("%s point %s outside" % (sid, xy)); break
for label in ("iteration", "SAH cost", "elapsed time (s)"):
    if label not in texts:
        bad.append("no label " + label)
if len(list(root.iter(ns + "line"))) < 10:
    bad.append("no axis ticks")
print(" ".join(bad))
PYEOF
)
DETAIL="$out"
[ -z "$out" ]; res history_svg_wellformed_41_points $?

# ---- bvh: the daemon's job is `bvhopt run`'s job with the same options ----
run bvh "$J1" -o "$T/remote.bvh.json"
DETAIL="rc $RC $(cat "$T/err")"
[ "$RC" -eq 0 ] && [ "$(py 'd["triangles"]' "$T/remote.bvh.json")" -gt 1000 ]; res bvh_json_exit0 $?
"$CLI" run "$T/a.obj" $OPTS --bvh-out "$T/cli.bvh.json" > /dev/null 2>&1
DETAIL="BVH differs from bvhopt run --bvh-out"
cmp -s "$T/remote.bvh.json" "$T/cli.bvh.json"; res bvh_same_as_run $?
run bvh "$J1" -o "$T/remote.bvh" --format binary
DETAIL="rc $RC $(head -c 8 "$T/remote.bvh")"
[ "$RC" -eq 0 ] && [ "$(head -c 7 "$T/remote.bvh")" = BVHOPTB ]; res bvh_binary $?
OPTS2="--builder sah_sweep --leaf-size 4 --optimizer rotation --max-iters 6 --ct 1.5 --ci 0.75 --collapse-leaf 6 --seed 3"
run submit "$T/b.obj" $OPTS2 --wait --quiet
J4=$(head -1 "$T/out")
run bvh "$J4" -o "$T/r2.json"
"$CLI" run "$T/b.obj" $OPTS2 --bvh-out "$T/c2.json" > /dev/null 2>&1
DETAIL="rc $RC: BVH for '$OPTS2' differs from bvhopt run"
cmp -s "$T/r2.json" "$T/c2.json"; res bvh_same_as_run_other_options $?

# ---- render, image ----
run render "$J1" --json
DETAIL="rc $RC $(head -c 300 "$T/out")"
[ "$RC" -eq 0 ] && [ "$(py '[d["job_id"], d["render"]["width"], d["render"]["before"]["primary_rays"] // len(d["render"]["before"]["views"])]' "$T/out")" = "[\"$J1\", 48, 1536]" ]; res render_json $?
run render "$J1"
grep -q "improvement: .* faster" "$T/out"; res render_text $?
run render "$J3"
DETAIL="rc $RC $(cat "$T/err")"
[ "$RC" -eq 3 ] && grep -q "no_render" "$T/err"; res render_absent_exit3 $?
run image "$J1" -o "$T/i.png"
DETAIL="rc $RC $(od -An -tx1 -N8 "$T/i.png" 2>/dev/null)"
[ "$RC" -eq 0 ] && [ "$(od -An -tx1 -N8 "$T/i.png" | tr -d ' ')" = 89504e470d0a1a0a ]; res image_png $?
run image "$J1"
[ "$RC" -eq 2 ]; res image_needs_o_exit2 $?
run image "$J1" --heatmap-before -o "$T/h0.png" # submitted without --keep-heatmap
DETAIL="rc $RC $(cat "$T/err")"
[ "$RC" -eq 3 ] && grep -q "no_image" "$T/err" && grep -q "heat map" "$T/err"; res image_heatmap_before_absent_exit3 $?

# ---- batch: one server-side batch, its table; --resume, --skip-done ----
mkdir -p "$T/scenes"
cp "$T/a.obj" "$T/b.obj" "$T/bad.obj" "$T/scenes/"
echo "not a mesh" > "$T/scenes/notes.txt"
run batch "$T/scenes" --max-iters 20 --json
cp "$T/out" "$T/batch.json"
cp "$T/err" "$T/batch.err"
DETAIL="rc $RC $(head -c 300 "$T/err")"
[ "$RC" -eq 1 ] && grep -q "bad.obj: .*line 3" "$T/err"; res batch_bad_mesh_exit1 $?
DETAIL="$(head -c 600 "$T/batch.json")"
[ "$(py '[(s["scene"], s["status"]) for s in d["rows"]]' "$T/batch.json")" = '[["a.obj", "done"], ["b.obj", "done"]]' ]; res batch_json_rows $?
[ "$(py 'all(s["cost_before"] >= s["cost_after"] > 0 and s["iterations"] == 20 and s["triangles"] > 500 and s["change_pct"] <= 0 for s in d["rows"]) and d["status"] == "done"' "$T/batch.json")" = true ]; res batch_json_numbers $?
BID=$(sed -n 's/.*batch \(b_[a-z2-7]*\): .*/\1/p' "$T/batch.err" | head -1)
run batch --resume "$BID" --json --quiet
DETAIL="rc $RC id '$BID' $(head -c 300 "$T/err")"
[ "$RC" -eq 0 ] && cmp -s "$T/out" "$T/batch.json"; res batch_resume_same_table $?
run batch --resume j_aaaaaaaaaaaaaaaaaaaa
DETAIL="rc $RC $(cat "$T/err")"
[ "$RC" -eq 2 ] && grep -q "not a batch id" "$T/err"; res batch_resume_bad_id_exit2 $?
run batch "$T/scenes" --resume "$BID"
[ "$RC" -eq 2 ]; res batch_resume_with_dir_exit2 $?
printf 'a.obj\n# a comment\n\nb.obj\n' > "$T/scenes/list.txt"
run batch "$T/scenes/list.txt" --max-iters 10 --render 16x16 --repeats 1
DETAIL="rc $RC $(cat "$T/out" "$T/err" | head -c 500)"
[ "$RC" -eq 0 ] && grep -q "^SCENE" "$T/out" && grep -q "2 scene(s), 2 done" "$T/out" &&
    grep -q "^a.obj .* done " "$T/out"; res batch_list_text $?
run batch "$T/scenes/list.txt" --max-iters 10 --csv --quiet
cp "$T/out" "$T/batch.csv"
DETAIL="rc $RC $(head -c 400 "$T/out")"
[ "$RC" -eq 0 ] && [ "$(wc -l < "$T/out")" -eq 3 ] &&
    head -1 "$T/out" | grep -q "^scene,mesh_id,job_id,status,triangles,cost_before,cost_after,change_pct" &&
    grep -q "^b.obj,m_[a-z2-7]*,j_[a-z2-7]*,done,[0-9]" "$T/out"; res batch_csv $?
# the same meshes and options again with --skip-done: the done jobs are reused, nothing runs
run batch "$T/scenes/list.txt" --max-iters 10 --csv --quiet --skip-done
DETAIL="rc $RC $(cat "$T/out" "$T/batch.csv" | head -c 600)"
[ "$RC" -eq 0 ] && [ "$(cut -d, -f3 "$T/out")" = "$(cut -d, -f3 "$T/batch.csv")" ]; res batch_skip_done_reuses $?
run batch "$T/scenes" --parallel 2
[ "$RC" -eq 2 ]; res batch_bad_parallel_exit2 $?
# Ctrl-C without a terminal: the batch keeps running, the message says how to reattach
"$CLI" batch "$T/scenes/list.txt" --time-limit 30 --max-iters 0 --converge 1,0 > "$T/bi.out" 2> "$T/bi.err" < /dev/null &
BPID=$!
PIDS="$PIDS $BPID"
i=0
while ! grep -q "reattach" "$T/bi.err" && [ $i -lt 400 ]; do i=$((i + 1)); sleep 0.05; done
BI=$(sed -n 's/.*batch \(b_[a-z2-7]*\): .*/\1/p' "$T/bi.err" | head -1)
sleep 0.3
kill -INT "$BPID"
wait "$BPID"
rc=$?
DETAIL="rc $rc '$BI' $(tail -3 "$T/bi.err")"
[ "$rc" -eq 130 ] && [ -n "$BI" ] && grep -q "bvhopt batch --resume $BI" "$T/bi.err"; res batch_interrupt_130_hint $?
# ... and --resume follows it to its end (here: cancelled over HTTP) and prints its table
"$CLI" batch --resume "$BI" --csv --quiet > "$T/br.out" 2> "$T/br.err" < /dev/null &
RPID=$!
PIDS="$PIDS $RPID"
sleep 0.5
"$PY" -c 'import sys, urllib.request
o = urllib.request.build_opener(urllib.request.ProxyHandler({}))
o.open(urllib.request.Request(sys.argv[1] + "/v1/batches/" + sys.argv[2], method="DELETE"), timeout=10)' "$U" "$BI"
wait "$RPID"
rc=$?
DETAIL="rc $rc $(cat "$T/br.out" "$T/br.err" | head -c 400)"
[ "$rc" -eq 1 ] && [ "$(grep -c ',cancelled,' "$T/br.out")" -eq 2 ]; res batch_resume_after_interrupt $?

# ---- cancel: a waiting submit sees the job end 'cancelled' and exits 1 ----
"$CLI" submit "$T/a.obj" --time-limit 30 --max-iters 0 --converge 1,0 --wait > "$T/w.ids" 2> "$T/w.err" < /dev/null &
WPID=$!
PIDS="$PIDS $WPID"
JW=$(first_line "$T/w.ids")
if wait_running "$JW"; then
    run bvh "$JW" -o "$T/nr.json"
    DETAIL="rc $RC $(cat "$T/err")"
    [ "$RC" -eq 3 ] && grep -q "not_ready" "$T/err" && [ ! -e "$T/nr.json" ] &&
        [ ! -e "$T/nr.json.part" ]; res bvh_not_ready_exit3 $?
    run cancel "$JW"
    DETAIL="rc $RC $(cat "$T/out" "$T/err")"
    [ "$RC" -eq 0 ] && grep -q "^$JW: " "$T/out"; res cancel_running $?
    wait "$WPID"
    rc=$?
    DETAIL="rc $rc $(tail -3 "$T/w.err")"
    [ "$rc" -eq 1 ] && grep -q "$JW .*cancelled" "$T/w.err"; res submit_wait_cancelled_exit1 $?
    run cancel "$JW"
    DETAIL="rc $RC $(cat "$T/err")"
    [ "$RC" -eq 3 ] && grep -q "already finished" "$T/err"; res cancel_finished_exit3 $?
else
    fail remote_cancel_running "job $JW never ran: $(job_state "$JW")"
fi

# ---- Ctrl-C while waiting ----
"$CLI" submit "$T/a.obj" --time-limit 30 --max-iters 0 --converge 1,0 --wait --cancel-on-interrupt \
    > "$T/c.ids" 2> "$T/c.err" < /dev/null &
CPID=$!
PIDS="$PIDS $CPID"
JC=$(first_line "$T/c.ids")
if wait_running "$JC"; then
    kill -INT "$CPID"
    wait "$CPID"
    rc=$?
    DETAIL="rc $rc, job $(job_state "$JC"): $(tail -3 "$T/c.err")"
    [ "$rc" -eq 130 ] && [ "$(job_state "$JC" | tr -d +)" = cancelled ]; res interrupt_cancels_exit130 $?
else
    fail remote_interrupt_cancels_exit130 "job $JC never ran"
fi
"$CLI" submit "$T/a.obj" --time-limit 30 --max-iters 0 --converge 1,0 --wait > "$T/c2.ids" 2> "$T/c2.err" < /dev/null &
CPID=$!
PIDS="$PIDS $CPID"
JC=$(first_line "$T/c2.ids")
if wait_running "$JC"; then
    kill -INT "$CPID"
    wait "$CPID"
    rc=$?
    DETAIL="rc $rc, job $(job_state "$JC"): $(tail -3 "$T/c2.err")"
    [ "$rc" -eq 130 ] && [ "$(job_state "$JC")" = "running+" ] &&
        grep -q "keep running" "$T/c2.err"; res interrupt_leaves_running $?
    "$CLI" cancel "$JC" > /dev/null 2>&1
else
    fail remote_interrupt_leaves_running "job $JC never ran"
fi

# ---- error paths ----
run status j_aaaaaaaaaaaaaaaaaaaa
DETAIL="rc $RC $(cat "$T/err")"
[ "$RC" -eq 3 ] && grep -q "j_aaaaaaaaaaaaaaaaaaaa.*HTTP 404 not_found" "$T/err"; res unknown_job_exit3 $?
run status not-a-job
[ "$RC" -eq 2 ]; res malformed_job_id_exit2 $?
run submit "$T/bad.obj"
DETAIL="rc $RC $(cat "$T/err")"
[ "$RC" -eq 2 ] && grep -q "line 3.*HTTP 422 invalid_mesh" "$T/err"; res bad_mesh_exit2 $?
run submit "$T/missing.obj"
[ "$RC" -eq 2 ]; res missing_mesh_exit2 $?
run submit "$T/a.obj" --render 5000x10
DETAIL="rc $RC $(cat "$T/err")"
[ "$RC" -eq 2 ] && grep -q "render.width" "$T/err"; res server_rejects_params_exit2 $?
run submit
[ "$RC" -eq 2 ]; res submit_no_mesh_exit2 $?
run submit "$T/a.obj" --frobnicate
[ "$RC" -eq 2 ]; res submit_unknown_option_exit2 $?
run submit "$T/a.obj" --optimizer insertion --leaf-size 4
[ "$RC" -eq 2 ]; res submit_bad_params_exit2 $?
run --server "$U" run "$T/a.obj"
[ "$RC" -eq 2 ]; res server_option_on_local_command_exit2 $?
run history "$J1" --csv --json
[ "$RC" -eq 2 ]; res history_csv_json_exit2 $?

# server down: a port where nothing listens any more
srv_start down || fail remote_down_start "second daemon did not start"
DOWN=$U
srv_stop
U=$BVHOPT_SERVER
run --server "$DOWN" status "$J1"
DETAIL="rc $RC $(cat "$T/err")"
[ "$RC" -eq 3 ] && grep -q "cannot reach the server" "$T/err"; res server_down_exit3 $?
BVHOPT_SERVER=$DOWN "$CLI" submit "$T/a.obj" > "$T/out" 2> "$T/err" < /dev/null
rc=$?
DETAIL="rc $rc $(cat "$T/err")"
[ "$rc" -eq 3 ]; res server_down_env_submit_exit3 $?

# bad token: the server's own message is printed
srv_start tok --token sekrit || fail remote_tok_start "token daemon did not start"
MSG=$("$PY" - "$U/v1/jobs" <<'PYEOF'
import json, sys, urllib.request, urllib.error
req = urllib.request.Request(sys.argv[1], headers={"Authorization": "Bearer wrong"})
try:
    urllib.request.build_opener(urllib.request.ProxyHandler({})).open(req)
except urllib.error.HTTPError as e:
    print(json.load(e)["error"]["message"])
PYEOF
)
run --server "$U" --token wrong list
DETAIL="rc $RC, server says '$MSG': $(cat "$T/err")"
[ "$RC" -eq 3 ] && [ -n "$MSG" ] && grep -qF "$MSG" "$T/err" &&
    grep -q "HTTP 401" "$T/err"; res bad_token_exit3_server_message $?
BVHOPT_TOKEN=sekrit "$CLI" --server "$U" list > "$T/out" 2> "$T/err" < /dev/null
rc=$?
DETAIL="rc $rc $(cat "$T/err")"
[ "$rc" -eq 0 ] && grep -q "^JOB" "$T/out"; res token_from_env $?
run --server "$U" --token sekrit submit "$T/b.obj" --max-iters 3 --wait --quiet
DETAIL="rc $RC $(cat "$T/err")"
[ "$RC" -eq 0 ]; res token_option_submit $?

[ "$FAILS" -eq 0 ]
