#!/bin/sh
# test_bad_input.sh - every kind of bad input gets its status and a JSON
# error naming the field, the daemon answers the next request, and nothing
# half-written stays in storage: unknown route 404, wrong method 405 + Allow,
# malformed JSON 400 + position, unknown field / wrong type / out of range /
# duplicate key / NaN / Infinity 422 naming the field, unknown mesh 404,
# unsupported format 415, body over the cap 413 (refused before the body is
# read when the client waits for 100-continue, else read and dropped), mesh
# over the triangle cap 413, invalid mesh 422 with the loader's
# message, queue full 429 + Retry-After, bearer token 401.
echo "CASES 74" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
. "$(dirname "$0")/lib.sh"
[ -n "${BVHOPT_TEST_DB:-}" ] && . "$(dirname "$0")/pglib.sh"
need_tools server_bad_input

mesh_obj "$T/a.obj" 500
mesh_obj "$T/big.obj" 8000
srv_start bad --workers 1 --max-upload-bytes 150k --max-triangles 3000 --max-json-bytes 4k \
    --max-queue 1 --max-image-side 256 || { fail server_bad_start "daemon did not start"; exit 1; }
req POST /v1/meshes --data-binary "@$T/a.obj"
expect bad_setup_mesh 201 mesh.schema.json
M=$(jget 'd["id"]')

alive() {
    req GET /healthz
    [ "$CODE" = 200 ] || fail "$1_then_alive" "daemon did not answer after $1"
}

req GET /v1/nothing
expect bad_unknown_route 404 error.schema.json not_found
alive bad_unknown_route
req GET /v1/jobs/j_aaaaaaaaaaaaaaaaaaaa/nope
expect bad_unknown_subroute 404 error.schema.json not_found
req PUT /v1/meshes
expect bad_wrong_method 405 error.schema.json method_not_allowed
[ "$(header Allow)" = "POST, GET" ] && pass bad_allow_header || fail bad_allow_header "Allow: $(header Allow)"
req PATCH "/v1/jobs/j_aaaaaaaaaaaaaaaaaaaa"
expect bad_wrong_method_item 405 error.schema.json method_not_allowed
[ "$(header Allow)" = "GET, DELETE" ] && pass bad_allow_header_item || fail bad_allow_header_item "Allow: $(header Allow)"
alive bad_wrong_method
req GET '/v1/meshes?limt=3'
expect bad_unknown_query 400 error.schema.json unknown_parameter limt
req GET '/v1/meshes?limit=0'
expect bad_limit_range 400 error.schema.json invalid_parameter limit
req GET '/v1/jobs?status=sleeping'
expect bad_status_filter 400 error.schema.json invalid_parameter status
req GET '/v1/meshes/m_notanid'
expect bad_mesh_id_format 404 error.schema.json not_found
req GET '/v1/jobs/../../etc/passwd'
expect bad_path_traversal 404 error.schema.json not_found

J='-H Content-Type:application/json'
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"seed\": 1,,}"
expect bad_malformed_json 400 error.schema.json invalid_json
# the double comma is at byte 48 (column 49); cJSON reports where it stopped
[ "$(jget '47 <= d["error"]["position"] <= 49 and d["error"]["column"] == d["error"]["position"] + 1')" = true ] &&
    pass bad_malformed_json_position || fail bad_malformed_json_position "$(cat "$T/body")"
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\"} trailing"
expect bad_trailing_garbage 400 error.schema.json invalid_json
req POST /v1/jobs $J -d ""
expect bad_empty_body 400 error.schema.json invalid_json
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"seed\": NaN}"
expect bad_nan_literal 400 error.schema.json invalid_json
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"cost_model\": {\"ct\": Infinity}}"
expect bad_infinity_literal 400 error.schema.json invalid_json
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"cost_model\": {\"ct\": 1e999}}"
expect bad_overflow_number 422 error.schema.json out_of_range cost_model.ct
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"colapse\": true}"
expect bad_unknown_field 422 error.schema.json unknown_field colapse
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"optimizer\": {\"methd\": \"insertion\"}}"
expect bad_unknown_nested_field 422 error.schema.json unknown_field optimizer.methd
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"seed\": 1, \"seed\": 2}"
expect bad_duplicate_key 422 error.schema.json duplicate_field seed
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"termination\": {\"max_iterations\": \"100\"}}"
expect bad_wrong_type 422 error.schema.json invalid_type termination.max_iterations
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"leaf_size\": 1.5}"
expect bad_not_integer 422 error.schema.json invalid_type leaf_size
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"optimizer\": {\"batch\": 2}}"
expect bad_out_of_range 422 error.schema.json out_of_range optimizer.batch
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"termination\": {\"converge\": {\"window\": 0}}}"
expect bad_out_of_range_nested 422 error.schema.json out_of_range termination.converge.window
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"builder\": \"octree\"}"
expect bad_enum_value 422 error.schema.json invalid_value builder
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"leaf_size\": 4}"
expect bad_combination 422 error.schema.json invalid_value leaf_size
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"render\": {\"width\": 512, \"height\": 64}}"
expect bad_image_over_cap 422 error.schema.json out_of_range render.width
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"render\": {\"views\": 0}}"
expect bad_render_views_zero 422 error.schema.json out_of_range render.views
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"render\": {\"views\": 65}}"
expect bad_render_views_over 422 error.schema.json out_of_range render.views
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"render\": {\"bounces\": 5}}"
expect bad_render_bounces 422 error.schema.json out_of_range render.bounces
req POST /v1/jobs $J -d "{\"mesh_id\": \"$M\", \"render\": {\"eye\": [1, 2]}}"
expect bad_vec3 422 error.schema.json invalid_type render.eye
req POST /v1/jobs $J -d '[1, 2, 3]'
expect bad_not_object 422 error.schema.json invalid_type
req POST /v1/jobs $J -d '{"seed": 1}'
expect bad_missing_mesh_id 422 error.schema.json missing_field mesh_id
req POST /v1/jobs $J -d '{"mesh_id": "m_aaaaaaaaaaaaaaaaaaaa"}'
expect bad_unknown_mesh 404 error.schema.json mesh_not_found mesh_id
req POST /v1/jobs $J -d '{"mesh_id": "../../etc/passwd"}'
expect bad_mesh_id_invalid 422 error.schema.json invalid_value mesh_id
req POST /v1/jobs -H 'Content-Type: text/xml' -d '<job/>'
expect bad_job_media_type 415 error.schema.json unsupported_media_type
"$PY" -c 'import sys; print("{\"mesh_id\": \"%s\", \"seed\": 1%s}" % (sys.argv[1], " " * 5000))' "$M" > "$T/big.json"
req POST /v1/jobs $J --data-binary "@$T/big.json"
expect bad_json_over_cap 413 error.schema.json payload_too_large
alive bad_json

req POST /v1/meshes -H 'Content-Type: image/png' --data-binary "@$T/a.obj"
expect bad_format_ctype 415 error.schema.json unsupported_format
req POST '/v1/meshes?format=gltf' --data-binary "@$T/a.obj"
expect bad_format_query 415 error.schema.json unsupported_format format
printf 'hello, this is not a mesh\n' > "$T/junk.txt"
req POST /v1/meshes -H 'Content-Type: application/octet-stream' --data-binary "@$T/junk.txt"
expect bad_format_undetectable 415 error.schema.json unsupported_format
req POST /v1/meshes --data-binary "@$T/big.obj"
expect bad_upload_over_cap 413 error.schema.json payload_too_large
# a client that waits (Expect: 100-continue) is refused before it sends the body
req POST /v1/meshes -H 'Expect: 100-continue' --data-binary "@$T/big.obj"
expect bad_upload_over_cap_expect 413 error.schema.json payload_too_large
[ "$(header Connection)" = close ] && pass bad_upload_refused_unread || fail bad_upload_refused_unread "no Connection: close"
req POST /v1/meshes -H 'Transfer-Encoding: chunked' --data-binary "@$T/big.obj"
expect bad_upload_chunked_over_cap 413 error.schema.json payload_too_large
req POST /v1/meshes -F "mesh=@$T/big.obj"
expect bad_multipart_over_cap 413 error.schema.json payload_too_large
alive bad_upload
mesh_obj "$T/mid.obj" 3600
req POST /v1/meshes --data-binary "@$T/mid.obj"
expect bad_triangle_cap 413 error.schema.json mesh_too_large
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n' > "$T/badidx.obj"
req POST /v1/meshes -H 'Content-Type: model/obj' --data-binary "@$T/badidx.obj"
expect bad_invalid_mesh 422 error.schema.json invalid_mesh
grep -q 'line 4' "$T/body" && pass bad_invalid_mesh_message || fail bad_invalid_mesh_message "$(cat "$T/body")"
printf 'v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n' > "$T/nan.obj"
req POST /v1/meshes -H 'Content-Type: model/obj' --data-binary "@$T/nan.obj"
expect bad_nan_mesh 422 error.schema.json invalid_mesh
req POST /v1/meshes -H 'Content-Type: model/stl' --data-binary "@$T/junk.txt"
expect bad_wrong_declared_format 422 error.schema.json invalid_mesh
req POST /v1/meshes -F "other=@$T/a.obj"
expect bad_multipart_part 422 error.schema.json invalid_multipart other
req POST /v1/jobs -F "params={\"mesh_id\":\"$M\"}"
expect bad_multipart_no_mesh 422 error.schema.json missing_part mesh
req POST /v1/jobs -F "mesh=@$T/badidx.obj" -F 'params={}'
expect bad_multipart_invalid_mesh 422 error.schema.json invalid_mesh
req POST /v1/jobs -F "mesh=@$T/a.obj" -F "params={\"mesh_id\":\"$M\"}"
expect bad_multipart_mesh_id 422 error.schema.json unknown_field mesh_id
req POST /v1/jobs -F "mesh=@$T/junk.txt" -F 'params={"seed":1}'
expect bad_multipart_format 415 error.schema.json unsupported_format
alive bad_mesh

# nothing half-written: one mesh row, one mesh file, an empty tmp/, no jobs
stored_meshes() { # mesh files (SQLite) or blobs (PostgreSQL: no job has results here)
    if [ -n "${BVHOPT_TEST_DB:-}" ]; then psql_q "SELECT count(*) FROM blobs"; else ls "$T/bad/meshes" | wc -l; fi
}
req GET /v1/meshes
[ "$(jget 'len(d["meshes"])')" = 1 ] && [ "$(stored_meshes)" -eq 1 ] &&
    [ "$(ls "$T/bad/tmp" | wc -l)" -eq 0 ] && pass bad_nothing_half_written ||
    fail bad_nothing_half_written "meshes: $(stored_meshes) tmp: $(ls "$T/bad/tmp")"
req GET /v1/jobs
[ "$(jget 'len(d["jobs"])')" = 0 ] && pass bad_no_jobs_created || fail bad_no_jobs_created "$(jget 'len(d["jobs"])')"

# queue full: --max-queue 1 with one worker: one job runs, one waits, the next is refused
LONG="{\"mesh_id\":\"$M\",\"termination\":{\"max_iterations\":0,\"time_limit_s\":30,\"converge\":{\"epsilon\":0}}}"
req POST /v1/jobs $J -d "$LONG"
JA=$(jget 'd["id"]')
wait_status "$JA" running 30 || fail bad_queue_setup "job did not start"
req POST /v1/jobs $J -d "$LONG"
JB=$(jget 'd["id"]')
req POST /v1/jobs $J -d "$LONG"
expect bad_queue_full 429 error.schema.json queue_full
[ -n "$(header Retry-After)" ] && pass bad_retry_after || fail bad_retry_after "no Retry-After"
req DELETE "/v1/jobs/$JB"
req DELETE "/v1/jobs/$JA"
wait_job "$JA" 30
[ "$STATUS" = cancelled ] && pass bad_queue_cleanup || fail bad_queue_cleanup "$STATUS"
req DELETE "/v1/jobs/$JA"
expect bad_cancel_finished 409 error.schema.json job_finished
req GET "/v1/jobs/$JB/bvh"
expect bad_bvh_of_cancelled 404 error.schema.json no_result
srv_stop
[ "$SRV_RC" = 0 ] && pass bad_exit0 || fail bad_exit0 "exit status $SRV_RC"

# bearer token
srv_start auth --workers 1 --token s3cret || { fail server_auth_start "daemon did not start"; exit 1; }
req GET /v1/meshes
expect auth_missing 401 error.schema.json unauthorized
header WWW-Authenticate | grep -q Bearer && pass auth_challenge || fail auth_challenge "no WWW-Authenticate"
req GET /v1/meshes -H 'Authorization: Bearer s3cre'
expect auth_wrong 401 error.schema.json unauthorized
req GET /v1/meshes -H 'Authorization: Bearer s3cretX'
expect auth_longer 401 error.schema.json unauthorized
req POST /v1/meshes --data-binary "@$T/a.obj"
expect auth_upload_refused 401 error.schema.json unauthorized
req GET /v1/meshes -H 'Authorization: Bearer s3cret'
expect auth_ok 200 mesh_list.schema.json
req GET /metrics
expect auth_metrics 401 error.schema.json unauthorized
req GET /healthz
expect auth_healthz_open 200 health.schema.json
srv_stop

schema_check bad_schemas
[ "$FAILS" -eq 0 ]
