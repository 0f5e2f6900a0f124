#!/bin/sh
# test_batches.sh - batches over HTTP with curl alone (test_pg.sh runs it on
# PostgreSQL too): upload 5 meshes, one batch, its table as JSON and CSV with
# every number equal to the jobs' own results; Idempotency-Key on
# POST /v1/batches and POST /v1/jobs; bad input (422 naming the field); fair
# share with one worker (a single job submitted after a 20-job batch starts
# before the batch's 3rd job, judged from the jobs' start times); cancelling
# a running batch (queued jobs cancelled, the running one stopped, done ones
# kept); queued per batch in /metrics; skip_done; listing with cursors;
# multipart batches (several mesh parts and a batch part).
echo "CASES 46" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
. "$(dirname "$0")/lib.sh"
[ -n "${BVHOPT_TEST_DB:-}" ] && . "$(dirname "$0")/pglib.sh"
need_tools server_batches

srv_start batches --workers 1 --max-batch-jobs 24 || { fail batches_start "daemon did not start"; exit 1; }
JSON='Content-Type: application/json'

# --- 1. five meshes, one batch, the table -------------------------------------
# mesh_obj N gives a sphere with 4 (sqrt(N/4))^2 triangles: distinct sizes, distinct meshes
upload() { # FILE: prints the mesh id
    req POST /v1/meshes -F "mesh=@$1"
    jget 'd["id"]'
}
IDS=""
for k in 3 4 5 6 7; do
    mesh_obj "$T/s$k.obj" $((4 * k * k))
    IDS="$IDS $(upload "$T/s$k.obj")"
done
ids_json() { "$PY" -c 'import json, sys; print(json.dumps(sys.argv[1:]))' "$@"; }
M5=$(ids_json $IDS)
P='{"termination":{"max_iterations":30},"seed":3,"render":{"width":24,"height":16,"repeats":1}}'
BODY="{\"mesh_ids\":$M5,\"params\":$P,\"overrides\":{\"$(echo $IDS | cut -d' ' -f2)\":{\"seed\":9}}}"
req POST /v1/batches -H "$JSON" -H 'Idempotency-Key: first-batch' -d "$BODY"
expect batches_submit 202 batch.schema.json
B1=$(jget 'd["id"]')
[ "$(header Location)" = "/v1/batches/$B1" ] && [ "$(jget 'len(d["jobs"])')" = 5 ] &&
    [ "$(jget 'd["total"]')" = 5 ] && pass batches_submit_fields || fail batches_submit_fields "$(head -c 400 "$T/body")"
cp "$T/body" "$T/b1.json"

req POST /v1/batches -H "$JSON" -H 'Idempotency-Key: first-batch' -d "$BODY"
[ "$CODE" = 202 ] && [ "$(jget 'd["id"]')" = "$B1" ] && [ "$(header Idempotent-Replayed)" = true ] &&
    pass batches_idempotent_replay || fail batches_idempotent_replay "$CODE $(head -c 300 "$T/body")"
req GET /v1/batches
[ "$(jget 'len(d["batches"])')" = 1 ] && pass batches_idempotent_one_batch ||
    fail batches_idempotent_one_batch "$(head -c 300 "$T/body")"
req POST /v1/batches -H "$JSON" -H 'Idempotency-Key: first-batch' -d "{\"mesh_ids\":$M5}"
expect batches_idempotent_other_body 422 "" idempotency_key_reused Idempotency-Key

wait_batch() { # ID [SECONDS]: until the batch is final; sets BSTATUS
    i=0
    while :; do
        req GET "/v1/batches/$1"
        BSTATUS=$(jget 'd["status"]')
        case "$BSTATUS" in done | failed | cancelled) return 0 ;; esac
        i=$((i + 1))
        [ $i -gt $((${2:-60} * 10)) ] && return 1
        sleep 0.1
    done
}
wait_batch "$B1" 120 && [ "$BSTATUS" = done ] && pass batches_done || fail batches_done "status $BSTATUS"
req GET "/v1/batches/$B1"
expect batches_get 200 batch.schema.json
[ "$(jget 'd["counts"]["done"]')" = 5 ] && [ "$(jget 'd["progress"]')" = 1 ] && [ "$(jget 'd["eta_s"]')" = 0 ] &&
    [ "$(jget 'd["mean_job_seconds"] > 0')" = true ] && pass batches_counts || fail batches_counts "$(head -c 400 "$T/body")"

req GET "/v1/batches/$B1/table"
expect batches_table_json 200 batch_table.schema.json
cp "$T/body" "$T/table.json"
req GET "/v1/batches/$B1/table?format=csv"
header Content-Type | grep -q '^text/csv' && [ "$CODE" = 200 ] && pass batches_table_csv ||
    fail batches_table_csv "$CODE $(header Content-Type)"
cp "$T/body" "$T/table.csv"
for j in $("$PY" -c 'import json,sys; print(" ".join(json.load(open(sys.argv[1]))["jobs"]))' "$T/b1.json"); do
    req GET "/v1/jobs/$j"
    cp "$T/body" "$T/job-$j.json"
done
# every number of the table (JSON and CSV) against the job objects
if out=$("$PY" - "$T" <<'PYEOF' 2>&1
import csv, glob, json, os, sys
t = sys.argv[1]
tab = json.load(open(os.path.join(t, "table.json")))
b1 = json.load(open(os.path.join(t, "b1.json")))
rows = tab["rows"]
assert [r["job_id"] for r in rows] == b1["jobs"], "rows not in mesh_ids order"
def at(o, path):
    for k in path.split("."):
        o = o.get(k) if isinstance(o, dict) else None
    return o
cols = {"triangles": "mesh.triangles", "cost_before": "build.cost", "cost_after": "final.cost",
        "build_seconds": "build.seconds", "optimize_seconds": "optimize.seconds",
        "iterations": "optimize.iterations", "stop_reason": "optimize.stop_reason",
        "render_gain_fast_pct": "render.gain.fast.total.improvement_pct",
        "render_gain_binary_pct": "render.gain.binary.total.improvement_pct",
        "nodes_per_ray_fast_before": "render.before.walks.fast.nodes_per_ray",
        "nodes_per_ray_fast_after": "render.after.walks.fast.nodes_per_ray",
        "nodes_per_ray_binary_before": "render.before.walks.binary.nodes_per_ray",
        "nodes_per_ray_binary_after": "render.after.walks.binary.nodes_per_ray"}
csvrows = list(csv.DictReader(open(os.path.join(t, "table.csv"))))
assert len(csvrows) == len(rows) == 5, (len(csvrows), len(rows))
n = 0
for r, c in zip(rows, csvrows):
    job = json.load(open(os.path.join(t, "job-%s.json" % r["job_id"])))
    res = job["result"]
    assert r["mesh_id"] == job["mesh_id"] and r["status"] == job["status"] == "done"
    assert job["batch_id"] == tab["batch_id"], job["batch_id"]
    for k, path in cols.items():
        want = at(res, path)
        assert want is not None, (k, "missing in the job")
        assert r[k] == want, (r["job_id"], k, r[k], want)
        got = c[k] if isinstance(want, str) else (int(c[k]) if isinstance(want, int) else float(c[k]))
        assert got == want, ("csv", r["job_id"], k, c[k], want)
        n += 2
    chg = 100 * (r["cost_after"] - r["cost_before"]) / r["cost_before"]
    assert r["change_pct"] == chg and float(c["change_pct"]) == chg, (r["change_pct"], chg)
    assert c["scene"] == r["scene"] and r["scene"].endswith(".obj"), r["scene"]
    n += 2
seeds = [json.load(open(os.path.join(t, "job-%s.json" % j)))["params"]["seed"] for j in b1["jobs"]]
assert seeds == [3, 9, 3, 3, 3], seeds
print(n)
PYEOF
); then pass "batches_table_equals_jobs ($out numbers)"; else fail batches_table_equals_jobs "$out"; fi

# multipart: the meshes and the batch in one request (overrides keyed by file name)
req POST /v1/batches -F "mesh=@$T/s3.obj" -F "mesh=@$T/s4.obj" \
    -F 'batch={"params":{"termination":{"max_iterations":5}},"overrides":{"s4.obj":{"seed":11}}}'
expect batches_multipart 202 batch.schema.json
BMP=$(jget 'd["id"]')
MPJ=$(jget 'd["jobs"][1]')
[ "$(jget 'len(d["jobs"])')" = 2 ] && pass batches_multipart_two_jobs || fail batches_multipart_two_jobs "$(head -c 300 "$T/body")"
req GET "/v1/jobs/$MPJ"
[ "$(jget 'd["params"]["seed"]')" = 11 ] && [ "$(jget 'd["mesh_id"]')" = "$(echo $IDS | cut -d' ' -f2)" ] &&
    pass batches_multipart_override_by_name || fail batches_multipart_override_by_name "$(head -c 300 "$T/body")"
printf 'v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n' > "$T/bad.obj"
req POST /v1/batches -F "mesh=@$T/s3.obj" -F "mesh=@$T/bad.obj"
expect batches_multipart_bad_part 422 error.schema.json invalid_mesh 'mesh[1]'

# --- 2. POST /v1/jobs with an Idempotency-Key -----------------------------------
M1=$(echo $IDS | cut -d' ' -f1)
JB="{\"mesh_id\":\"$M1\",\"termination\":{\"max_iterations\":5}}"
req POST /v1/jobs -H "$JSON" -H 'Idempotency-Key: job-key-1' -d "$JB"
expect batches_job_key_first 202 job.schema.json
JK=$(jget 'd["id"]')
req POST /v1/jobs -H "$JSON" -H 'Idempotency-Key: job-key-1' -d "$JB"
[ "$CODE" = 202 ] && [ "$(jget 'd["id"]')" = "$JK" ] && [ "$(header Idempotent-Replayed)" = true ] &&
    pass batches_job_key_replay || fail batches_job_key_replay "$CODE $(head -c 200 "$T/body")"
req GET "/v1/jobs?mesh_id=$M1"
[ "$(jget 'len([j for j in d["jobs"] if j["batch_id"] is None])')" = 1 ] && pass batches_job_key_one_job ||
    fail batches_job_key_one_job "$(jget '[j["id"] for j in d["jobs"]]')"
req POST /v1/jobs -H "$JSON" -H 'Idempotency-Key: job-key-1' -d "{\"mesh_id\":\"$M1\"}"
expect batches_job_key_other_body 422 "" idempotency_key_reused Idempotency-Key
req POST /v1/jobs -H "$JSON" -H 'Idempotency-Key: two words' -d "$JB"
expect batches_job_key_invalid 400 error.schema.json invalid_header Idempotency-Key

# --- 3. bad input ---------------------------------------------------------------
bad() { # NAME BODY CODE FIELD
    req POST /v1/batches -H "$JSON" -d "$2"
    expect "$1" 422 error.schema.json "$3" "$4"
}
bad batches_bad_empty '{"mesh_ids":[]}' invalid_value mesh_ids
bad batches_bad_unknown_mesh "{\"mesh_ids\":[\"$M1\",\"m_aaaaaaaaaaaaaaaaaaaa\"]}" mesh_not_found 'mesh_ids[1]'
grep -q m_aaaaaaaaaaaaaaaaaaaa "$T/body" && pass batches_bad_unknown_names_it || fail batches_bad_unknown_names_it "$(cat "$T/body")"
bad batches_bad_duplicate "{\"mesh_ids\":[\"$M1\",\"$(echo $IDS | cut -d' ' -f2)\",\"$M1\"]}" duplicate_mesh 'mesh_ids[2]'
OVER=$("$PY" -c 'import json; print(json.dumps({"mesh_ids": ["m_" + chr(97 + i) * 20 for i in range(25)]}))')
bad batches_bad_over_cap "$OVER" too_many_meshes mesh_ids
bad batches_bad_params "{\"mesh_ids\":[\"$M1\"],\"params\":{\"builder\":\"MEDIAN\"}}" invalid_value params.builder
bad batches_bad_override "{\"mesh_ids\":[\"$M1\"],\"overrides\":{\"$M1\":{\"seed\":-1}}}" out_of_range "overrides.$M1.seed"
bad batches_bad_unknown_field "{\"mesh_ids\":[\"$M1\"],\"mesh\":1}" unknown_field mesh

# --- 4. fair share with one worker, then cancelling the batch -------------------
# A blocker keeps the worker busy while the batch of 20 and the single job are
# queued, so their order is the queue's alone: the batch's first job, then the
# single job (the batch went to the end of the line when served), then the batch.
LONG='{"termination":{"time_limit_s":30,"max_iterations":1000000,"converge":{"window":1,"epsilon":0}}}'
FAIR=""
for k in $(seq 8 27); do
    mesh_obj "$T/f$k.obj" $((4 * k * k))
    FAIR="$FAIR $(upload "$T/f$k.obj")"
done
req POST /v1/jobs -H "$JSON" -d "{\"mesh_id\":\"$M1\",\"termination\":{\"time_limit_s\":1.5,\"max_iterations\":1000000,\"converge\":{\"window\":1,\"epsilon\":0}}}"
BLOCK=$(jget 'd["id"]')
wait_status "$BLOCK" running 30
THIRD=$(echo $FAIR | cut -d' ' -f3)
# members 1, 2 are quick, member 3 runs until cancelled
BODY="{\"mesh_ids\":$(ids_json $FAIR),\"params\":{\"termination\":{\"max_iterations\":5}},\"overrides\":{\"$THIRD\":$LONG}}"
req POST /v1/batches -H "$JSON" -d "$BODY"
expect batches_fair_submit 202 batch.schema.json
B2=$(jget 'd["id"]')
req POST /v1/jobs -H "$JSON" -d "{\"mesh_id\":\"$M1\",\"termination\":{\"max_iterations\":5},\"seed\":77}"
SINGLE=$(jget 'd["id"]')
req GET /metrics
sed -n "s/^bvhoptd_batch_queued{batch=\"$B2\"} //p" "$T/body" > "$T/q"
[ "$(cat "$T/q")" -ge 19 ] && grep -q '^bvhoptd_single_jobs_queued 1$' "$T/body" &&
    pass batches_metrics_queued_per_batch || fail batches_metrics_queued_per_batch "$(grep queued "$T/body")"
wait_job "$SINGLE" 60
req GET "/v1/batches/$B2"
B2JOBS=$(jget '" ".join(d["jobs"])')
THIRDJ=$(echo $B2JOBS | cut -d' ' -f3)
wait_status "$THIRDJ" running 60
starts() { for j in "$@"; do req GET "/v1/jobs/$j"; echo "$(jget 'd["started"] or "~"') $j"; done; }
starts $SINGLE $B2JOBS | sort > "$T/starts" # not started yet ("~") last
POS=$(grep -n " $SINGLE\$" "$T/starts" | cut -d: -f1)
# started times are ms; ties cannot happen with one worker
[ -n "$POS" ] && [ "$POS" -le 2 ] && pass "batches_fair_share (single job started ${POS}th of the 21)" ||
    fail batches_fair_share "$(cat "$T/starts" | head -5)"

req DELETE "/v1/batches/$B2"
if [ "$CODE" = 200 ] || [ "$CODE" = 202 ]; then keep batch.schema.json; pass batches_cancel; else fail batches_cancel "$CODE $(head -c 300 "$T/body")"; fi
wait_batch "$B2" 30
req GET "/v1/batches/$B2"
[ "$(jget 'd["status"]')" = cancelled ] && [ "$(jget 'd["counts"]["done"]')" = 2 ] &&
    [ "$(jget 'd["counts"]["cancelled"]')" = 18 ] && [ "$(jget 'd["cancel_requested"]')" = true ] &&
    pass batches_cancel_counts || fail batches_cancel_counts "$(jget 'd["status"], d["counts"]')"
req GET "/v1/jobs/$THIRDJ"
[ "$(jstatus)" = cancelled ] && [ "$(jget 'd["started"] is not None')" = true ] && pass batches_cancel_running_stopped ||
    fail batches_cancel_running_stopped "$(head -c 300 "$T/body")"
FIRSTJ=$(echo $B2JOBS | cut -d' ' -f1)
req GET "/v1/jobs/$FIRSTJ"
[ "$(jstatus)" = done ] && [ "$(jget 'd["result"]["optimize"]["iterations"]')" = 5 ] &&
    pass batches_cancel_done_kept || fail batches_cancel_done_kept "$(head -c 300 "$T/body")"
req DELETE "/v1/batches/$B2"
expect batches_cancel_again 409 error.schema.json batch_finished
req GET "/v1/batches/$B2/table"
expect batches_cancel_table 200 batch_table.schema.json
# the two done rows have their numbers, the 17 cancelled before they started none
[ "$(jget '[r["status"] for r in d["rows"] if r["cost_after"] is not None][:2]')" = '["done", "done"]' ] &&
    [ "$(jget 'sum(r["cost_after"] is None for r in d["rows"])')" = 17 ] && pass batches_cancel_table_rows ||
    fail batches_cancel_table_rows "$(jget '[(r["status"], r["cost_after"]) for r in d["rows"]]')"

# --- 5. skip_done, listing, 404 -------------------------------------------------
P2='{"termination":{"max_iterations":30},"seed":3,"render":{"width":24,"height":16,"repeats":1}}'
req POST /v1/batches -H "$JSON" -d "{\"mesh_ids\":$M5,\"params\":$P2,\"skip_done\":true}"
expect batches_skip_done 202 batch.schema.json
B3=$(jget 'd["id"]')
"$PY" -c '
import json, sys
a = json.load(open(sys.argv[1]))["jobs"]; b = json.load(open(sys.argv[2]))["jobs"]
# member 2 had seed 9 in the first batch: it runs again, the others are reused
sys.exit(0 if [x == y for x, y in zip(a, b)] == [True, False, True, True, True] else 1)' "$T/b1.json" "$T/body" &&
    pass batches_skip_done_reuses || fail batches_skip_done_reuses "$(jget 'd["jobs"]')"
wait_batch "$B3" 60 && [ "$BSTATUS" = done ] && pass batches_skip_done_done || fail batches_skip_done_done "$BSTATUS"
req GET '/v1/batches?limit=2'
expect batches_list 200 batch_list.schema.json
[ "$(jget '[b["id"] for b in d["batches"]]')" = "[\"$B1\", \"$BMP\"]" ] && [ "$(jget 'd["next"]')" = "$BMP" ] &&
    pass batches_list_cursor || fail batches_list_cursor "$(head -c 300 "$T/body")"
req GET "/v1/batches?after=$BMP"
[ "$(jget '[b["id"] for b in d["batches"]]')" = "[\"$B2\", \"$B3\"]" ] && [ "$(jget 'd["next"]')" = null ] &&
    pass batches_list_last || fail batches_list_last "$(head -c 300 "$T/body")"
req GET /v1/batches/b_aaaaaaaaaaaaaaaaaaaa
expect batches_get_unknown 404 error.schema.json not_found

schema_check batches_schema
[ "$FAILS" -eq 0 ]
