#!/bin/sh
# test_flow.sh - the whole bvhoptd flow over HTTP: upload (raw, multipart,
# dedup), list / show, submit (JSON and one-call multipart), poll, history
# (JSON, since, CSV), BVH (streamed JSON, binary), render, image, metrics,
# delete; the result equals `bvhopt run` for the same mesh, parameters and
# seed; every JSON answer is checked against schema/.
echo "CASES 53" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
. "$(dirname "$0")/lib.sh"
[ -n "${BVHOPT_TEST_DB:-}" ] && . "$(dirname "$0")/pglib.sh"
need_tools server_flow

mesh_obj "$T/a.obj" 2000
mesh_obj "$T/b.obj" 600
srv_start flow --workers 2 --max-threads 5 || { fail server_flow_start "daemon did not start"; exit 1; }

req GET /healthz
expect flow_healthz 200 health.schema.json

req POST /v1/meshes -H 'Content-Type: model/obj' --data-binary "@$T/a.obj"
expect flow_upload_raw 201 mesh.schema.json
MA=$(jget 'd["id"]')
[ "$(jget 'd["triangles"]')" -gt 1000 ] && [ "$(jget 'd["deduplicated"]')" = false ] &&
    [ "$(header Location)" = "/v1/meshes/$MA" ] && pass flow_upload_fields ||
    fail flow_upload_fields "$(cat "$T/body")"

req POST /v1/meshes --data-binary "@$T/a.obj"
expect flow_upload_dedup 200 mesh.schema.json
[ "$(jget 'd["id"]')" = "$MA" ] && [ "$(jget 'd["deduplicated"]')" = true ] &&
    pass flow_dedup_same_id || fail flow_dedup_same_id "$(cat "$T/body")"
stored_meshes() { # mesh files (SQLite) or mesh blobs (PostgreSQL)
    if [ -n "${BVHOPT_TEST_DB:-}" ]; then
        psql_q "SELECT count(*) FROM blobs b WHERE NOT EXISTS (SELECT 1 FROM jobs j WHERE
                b.id IN (j.bvh_blob, j.image_blob, j.heatmap_blob, j.heatmap0_blob))"
    else
        ls "$T/flow/meshes" | wc -l
    fi
}
[ "$(stored_meshes)" -eq 1 ] && pass flow_dedup_one_file || fail flow_dedup_one_file "$(stored_meshes)"

req POST /v1/meshes -F "mesh=@$T/b.obj"
expect flow_upload_multipart 201 mesh.schema.json
MB=$(jget 'd["id"]')
[ "$(jget 'd["name"]')" = b.obj ] && pass flow_multipart_name || fail flow_multipart_name "$(cat "$T/body")"

req GET '/v1/meshes?limit=1'
expect flow_mesh_list_page1 200 mesh_list.schema.json
NEXT=$(jget 'd["next"]')
[ "$(jget 'd["meshes"][0]["id"]')" = "$MA" ] && [ "$NEXT" = "$MA" ] && pass flow_mesh_list_next ||
    fail flow_mesh_list_next "$(cat "$T/body")"
req GET "/v1/meshes?limit=1&after=$NEXT"
expect flow_mesh_list_page2 200 mesh_list.schema.json
[ "$(jget 'd["meshes"][0]["id"]')" = "$MB" ] && [ "$(jget 'd["next"]')" = null ] &&
    pass flow_mesh_list_last || fail flow_mesh_list_last "$(cat "$T/body")"
req GET "/v1/meshes/$MB"
expect flow_mesh_get 200 mesh.schema.json

PARAMS="{\"mesh_id\":\"$MA\",\"builder\":\"sah_binned\",\"optimizer\":{\"method\":\"insertion\",\"selection\":\"comb\",\"batch\":0.02},\"termination\":{\"max_iterations\":40},\"cost_model\":{\"ct\":1,\"ci\":1},\"render\":{\"width\":48,\"height\":32,\"repeats\":1,\"heatmap\":true},\"seed\":7,\"threads\":1}"
req POST /v1/jobs -H 'Content-Type: application/json' -d "$PARAMS"
expect flow_submit_json 202 job.schema.json
J1=$(jget 'd["id"]')
[ "$(header Location)" = "/v1/jobs/$J1" ] && pass flow_submit_location ||
    fail flow_submit_location "$(cat "$T/headers")"
[ "$(jget 'd["params"]["termination"]["time_limit_s"]')" = 60 ] &&
    [ "$(jget 'd["limits"]["max_time_limit_s"]')" = 60 ] && pass flow_caps_reported ||
    fail flow_caps_reported "$(cat "$T/body")"

if wait_job "$J1" 60 && [ "$STATUS" = done ]; then pass flow_job_done; else fail flow_job_done "status $STATUS"; fi
req GET "/v1/jobs/$J1"
expect flow_job_get 200 job.schema.json
ITERS=$(jget 'd["result"]["optimize"]["iterations"]')
[ "$ITERS" = 40 ] && [ "$(jget 'd["progress"]["iteration"]')" = 40 ] &&
    [ "$(jget 'd["result"]["final"]["cost"] > 0')" = true ] && pass flow_job_result ||
    fail flow_job_result "$(head -c 600 "$T/body")"

req GET "/v1/jobs/$J1/history"
expect flow_history 200 history.schema.json
[ "$(jget 'len(d["history"])')" = 41 ] && [ "$(jget 'd["history"][0]["iteration"]')" = 0 ] &&
    [ "$(jget 'd["next_since"]')" = 41 ] && pass flow_history_rows ||
    fail flow_history_rows "$(head -c 300 "$T/body")"
req GET "/v1/jobs/$J1/history?since=30&limit=5"
expect flow_history_since 200 history.schema.json
[ "$(jget '[h["iteration"] for h in d["history"]]')" = "[30, 31, 32, 33, 34]" ] &&
    [ "$(jget 'd["next_since"]')" = 35 ] && pass flow_history_since_rows ||
    fail flow_history_since_rows "$(cat "$T/body")"
req GET "/v1/jobs/$J1/history?format=csv"
if [ "$CODE" = 200 ] && [ "$(head -1 "$T/body")" = "iteration,cost,seconds,moved" ] &&
    [ "$(wc -l < "$T/body")" -eq 42 ] && header Content-Type | grep -q text/csv; then
    pass flow_history_csv
else
    fail flow_history_csv "$CODE $(head -3 "$T/body")"
fi

req GET "/v1/jobs/$J1/bvh"
expect flow_bvh_json 200 bvh.schema.json
cp "$T/body" "$T/daemon.bvh.json"
NT=$(jget 'd["triangles"]')
[ "$(jget 'd["node_count"]')" = $((2 * NT - 1)) ] && [ "$(jget 'len(d["nodes"])')" = $((2 * NT - 1)) ] &&
    ! grep -qi '^content-length' "$T/headers" && pass flow_bvh_streamed ||
    fail flow_bvh_streamed "node_count $(jget 'd["node_count"]') for $NT triangles"
req GET "/v1/jobs/$J1/bvh?format=binary"
SIZE=$(wc -c < "$T/body")
if [ "$CODE" = 200 ] && [ "$(head -c 7 "$T/body")" = BVHOPTB ] &&
    [ "$SIZE" -eq $((64 + (2 * NT - 1) * 36 + NT * 4)) ]; then
    pass flow_bvh_binary
else
    fail flow_bvh_binary "status $CODE size $SIZE"
fi

req GET "/v1/jobs/$J1/render"
expect flow_render 200 render.schema.json
[ "$(jget 'd["render"]["width"]')" = 48 ] &&
    [ "$(jget 'd["render"]["before"]["primary_rays"]')" = "$(jget '1536 * len(d["render"]["before"]["views"])')" ] &&
    pass flow_render_stats || fail flow_render_stats "$(head -c 300 "$T/body")"
for img in image heatmap heatmap_before; do
    req GET "/v1/jobs/$J1/$img.png"
    if [ "$CODE" = 200 ] && [ "$(od -An -tx1 -N8 "$T/body" | tr -d ' ')" = 89504e470d0a1a0a ]; then
        pass "flow_$img"
        cp "$T/body" "$T/$img.png"
    else
        fail "flow_$img" "status $CODE"
    fi
done

# the heat maps of the built and the final tree differ (40 iterations move
# nodes; core/render.h puts both on one scale, tests/test_trace_render.c)
req GET "/v1/jobs/$J1"
[ "$(jget 'd["links"]["heatmap_before"]')" = "/v1/jobs/$J1/heatmap_before.png" ] &&
    ! cmp -s "$T/heatmap.png" "$T/heatmap_before.png" &&
    pass flow_heatmap_before_differs || fail flow_heatmap_before_differs "$(head -c 300 "$T/body")"

# one curl call from a file to a job
req POST /v1/jobs -F "mesh=@$T/b.obj" -F 'params={"termination":{"max_iterations":5},"seed":3};type=application/json'
expect flow_submit_multipart 202 job.schema.json
J2=$(jget 'd["id"]')
[ "$(jget 'd["mesh_id"]')" = "$MB" ] && pass flow_multipart_dedup_mesh ||
    fail flow_multipart_dedup_mesh "$(jget 'd["mesh_id"]') != $MB"
if wait_job "$J2" 60 && [ "$STATUS" = done ]; then pass flow_multipart_done; else fail flow_multipart_done "$STATUS"; fi
req GET "/v1/jobs/$J2/render"
expect flow_render_absent 404 error.schema.json no_render

# the daemon's job is `bvhopt run`'s job: same tree for the same parameters and seed
CLI="$(dirname "$BVHOPTD")/bvhopt"
if [ -x "$CLI" ] && "$CLI" run "$T/a.obj" --builder sah_binned --batch 0.02 --max-iters 40 --seed 7 \
    --json --bvh-out "$T/cli.bvh.json" > "$T/cli.json" 2>"$T/cli.err"; then
    if cmp -s "$T/cli.bvh.json" "$T/daemon.bvh.json"; then pass flow_same_as_cli_bvh
    else fail flow_same_as_cli_bvh "BVH JSON differs from bvhopt run --bvh-out"; fi
    req GET "/v1/jobs/$J1"
    C1=$(jget 'd["result"]["final"]["cost"]')
    C2=$("$PY" -c 'import json,sys; print(json.load(open(sys.argv[1]))["final"]["cost"])' "$T/cli.json")
    [ "$C1" = "$C2" ] && pass flow_same_as_cli_cost || fail flow_same_as_cli_cost "$C1 != $C2"
else
    skip flow_same_as_cli "bvhopt run unavailable: $(head -c 200 "$T/cli.err" 2>/dev/null)"
fi

req GET '/v1/jobs?status=done'
expect flow_job_list 200 job_list.schema.json
[ "$(jget 'len(d["jobs"])')" = 2 ] && pass flow_job_list_filter || fail flow_job_list_filter "$(jget 'len(d["jobs"])')"
req GET "/v1/jobs?mesh_id=$MB&limit=1"
expect flow_job_list_mesh 200 job_list.schema.json
[ "$(jget 'd["jobs"][0]["id"]')" = "$J2" ] && [ "$(jget 'd["next"]')" = null ] &&
    pass flow_job_list_mesh_filter || fail flow_job_list_mesh_filter "$(head -c 200 "$T/body")"

req GET /metrics
if [ "$CODE" = 200 ] && grep -q '^bvhoptd_jobs{state="done"} 2$' "$T/body" &&
    grep -q '^bvhoptd_http_requests_total{method="POST",route="/v1/jobs",code="202"} 2$' "$T/body" &&
    grep -q '^bvhoptd_optimization_iterations_total 45$' "$T/body" &&
    grep -q '^bvhoptd_queue_length 0$' "$T/body" && grep -q '^bvhoptd_worker_busy_seconds_total' "$T/body"; then
    pass flow_metrics
else
    fail flow_metrics "$(grep -v '^#' "$T/body" | head -20 | tr '\n' ' ')"
fi

# finished jobs do not hold their mesh; they keep their results
req DELETE "/v1/meshes/$MB"
[ "$CODE" = 204 ] && pass flow_mesh_delete || fail flow_mesh_delete "$CODE $(cat "$T/body")"
req GET "/v1/meshes/$MB"
expect flow_mesh_gone 404 error.schema.json not_found
[ "$(stored_meshes)" -eq 1 ] && pass flow_mesh_file_removed || fail flow_mesh_file_removed "$(stored_meshes)"
req GET "/v1/jobs/$J2/bvh?format=binary"
[ "$CODE" = 200 ] && pass flow_results_outlive_mesh || fail flow_results_outlive_mesh "$CODE"

# the thread budget: --max-threads 5 over 2 workers leaves a job 2 threads
P3=$(echo "$PARAMS" | sed 's/"threads":1/"threads":3/; s/"max_iterations":40/"max_iterations":3/')
req POST /v1/jobs -H 'Content-Type: application/json' -d "$P3"
J3=$(jget 'd["id"]')
if [ "$CODE" = 202 ] && [ "$(jget 'd["params"]["threads"]')" = 2 ] &&
    [ "$(jget 'd["limits"]["max_threads"]')" = 2 ] && [ "$(jget '"threads" in d["clamped"]')" = true ] &&
    wait_job "$J3" 60 && [ "$STATUS" = done ]; then
    req GET "/v1/jobs/$J3"
    [ "$(jget 'd["result"]["optimize"]["threads"]')" = 2 ] && pass flow_threads_clamped ||
        fail flow_threads_clamped "$(head -c 400 "$T/body")"
else
    fail flow_threads_clamped "$CODE $STATUS $(head -c 400 "$T/body")"
fi

srv_stop
[ "$SRV_RC" = 0 ] && pass flow_sigterm_exit0 || fail flow_sigterm_exit0 "exit status $SRV_RC"
grep -q "POST /v1/jobs 202" "$T/flow.log" && grep -q "job $J1 done" "$T/flow.log" &&
    pass flow_log_lines || fail flow_log_lines "$(tail -5 "$T/flow.log")"

# schema/openapi.yaml documents every route of the daemon's table (server/routes.c)
if "$PY" -c 'import yaml' 2>/dev/null; then
    out=$("$PY" - "$ROOT" <<'PYEOF'
import os, re, sys, yaml
root = sys.argv[1]
api = yaml.safe_load(open(os.path.join(root, "schema/openapi.yaml")))
src = open(os.path.join(root, "server/routes.c")).read()
missing = []
for method, path in re.findall(r'\{"(GET|POST|DELETE)", "(/[^"]*)"', src):
    if method.lower() not in api["paths"].get(path, {}):
        missing.append(method + " " + path)
for ref in re.findall(r'\$ref: "\./([^"#]+)', open(os.path.join(root, "schema/openapi.yaml")).read()):
    if not os.path.exists(os.path.join(root, "schema", ref)):
        missing.append("file " + ref)
print(" ".join(missing))
PYEOF
)
    [ -z "$out" ] && pass flow_openapi_covers_routes || fail flow_openapi_covers_routes "missing: $out"
else
    skip flow_openapi_covers_routes "python3-yaml not installed"
fi

schema_check flow_schemas
[ "$FAILS" -eq 0 ]
