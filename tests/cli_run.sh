#!/bin/sh
# CLI tests for `bvhopt gen`, `bvhopt run` and `bvhopt trace`: exit codes,
# JSON keys, bad input messages, written files. Prints PASS/FAIL lines.
echo "CASES 48" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
BUILD=${BUILD:-build}
B="$BUILD/bvhopt"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT

pass() { echo "PASS cli_$1"; }
fail() { echo "FAIL cli_$1: $2"; }
check() { # name, condition-command...
    name=$1; shift
    if "$@"; then pass "$name"; else fail "$name" "$*"; fi
}

"$B" --help > "$T/help" 2>&1
check help grep -q "run MESH" "$T/help"

"$B" run --help > "$T/runhelp" 2>&1
check run_help_documents_options sh -c "grep -q -- --builder '$T/runhelp' && grep -q -- --leaf-size '$T/runhelp' && grep -q -- --optimizer '$T/runhelp' && grep -q -- --render '$T/runhelp'"

"$B" gen sphere --tris 2000 --seed 3 -o "$T/s.obj"
check gen_sphere_writes_obj sh -c "grep -q '^v ' '$T/s.obj' && grep -q '^f ' '$T/s.obj'"
"$B" gen sphere --tris 2000 --seed 3 -o "$T/s2.obj"
check gen_deterministic cmp -s "$T/s.obj" "$T/s2.obj"
"$B" gen nosuchkind -o "$T/x.obj" 2> "$T/err"; rc=$?
check gen_unknown_kind_exit2 [ "$rc" -eq 2 ]

"$B" run "$T/s.obj" --optimizer none --json > "$T/r.json" 2> "$T/err"; rc=$?
check run_json_exit0 [ "$rc" -eq 0 ]
for k in '"mesh"' '"triangles"' '"vertices"' '"degenerate"' '"build"' '"builder"' '"seconds"' \
         '"cost"' '"nodes"' '"optimize"'; do
    check "run_json_has_$(echo "$k" | tr -d '"')" grep -q "$k" "$T/r.json"
done

for b in median sah_binned sah_sweep; do
    "$B" run "$T/s.obj" --builder $b --optimizer none > "$T/out" 2>&1
    check "run_builder_$b" grep -q "build: $b" "$T/out"
done

"$B" run "$T/s.obj" --optimizer insertion --max-iters 20 --seed 5 --json > "$T/o1.json" 2>/dev/null
"$B" run "$T/s.obj" --optimizer insertion --max-iters 20 --seed 5 --json > "$T/o2.json" 2>/dev/null
check run_optimize_history grep -q '"history"' "$T/o1.json"
check run_optimize_stop_reason grep -q '"stop_reason": "max_iterations"' "$T/o1.json"
grep '"cost"' "$T/o1.json" > "$T/c1"; grep '"cost"' "$T/o2.json" > "$T/c2"
# 21 history entries (iterations 0..20) at least, the same in both runs
check run_optimize_deterministic sh -c "[ \$(wc -l < '$T/c1') -ge 21 ] && cmp -s '$T/c1' '$T/c2'"

# the options come from core's parameter table: its ranges, any case for names
"$B" run "$T/s.obj" --converge 10,1 > /dev/null 2> "$T/err"; rc=$?
check run_converge_eps_below_1 sh -c "[ $rc -eq 2 ] && grep -q -- '--converge' '$T/err'"
"$B" run "$T/s.obj" --seed 9007199254740992 > /dev/null 2> "$T/err"; rc=$?
check run_seed_at_most_2p53 sh -c "[ $rc -eq 2 ] && grep -q 9007199254740991 '$T/err'"
"$B" run "$T/s.obj" --builder SAH_Sweep --optimizer NONE > "$T/out" 2>&1
check run_names_any_case grep -q "build: sah_sweep" "$T/out"

"$B" run "$T/s.obj" --optimizer none --bvh-out "$T/tree.json" > /dev/null 2>&1
check run_bvh_out_json grep -q '"nodes"' "$T/tree.json"
"$B" run "$T/s.obj" --optimizer none --bvh-out "$T/tree.bin" --bvh-format binary > /dev/null 2>&1
check run_bvh_out_binary sh -c "head -c 7 '$T/tree.bin' | grep -q BVHOPTB"

printf 'v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n' > "$T/bad.obj"
"$B" run "$T/bad.obj" 2> "$T/err" > /dev/null; rc=$?
check run_bad_mesh_exit2 [ "$rc" -eq 2 ]
check run_bad_mesh_names_line grep -q "line 3" "$T/err"

"$B" run "$T/missing.obj" 2> "$T/err" > /dev/null; rc=$?
check run_missing_file_exit2 [ "$rc" -eq 2 ]
"$B" run "$T/s.obj" --builder nope 2> "$T/err" > /dev/null; rc=$?
check run_bad_builder_exit2 [ "$rc" -eq 2 ]
"$B" run "$T/s.obj" --leaf-size 0 2> "$T/err" > /dev/null; rc=$?
check run_bad_leaf_size_exit2 [ "$rc" -eq 2 ]
"$B" run "$T/s.obj" --frobnicate 2> "$T/err" > /dev/null; rc=$?
check run_unknown_option_exit2 [ "$rc" -eq 2 ]

"$B" run "$T/s.obj" --optimizer insertion --max-iters 5 --render 64x48 --image "$T/img.png" \
    --heatmap "$T/heat.png" --heatmap-before "$T/heat0.png" --json > "$T/rr.json" 2>/dev/null; rc=$?
check run_render_exit0 [ "$rc" -eq 0 ]
check run_render_json sh -c "grep -q '\"improvement_pct\"' '$T/rr.json' && grep -q '\"mrays_per_s\"' '$T/rr.json' && grep -q '\"nodes_per_ray\"' '$T/rr.json'"
check run_image_png sh -c "head -c 4 '$T/img.png' | grep -q PNG"
check run_heatmap_png sh -c "head -c 4 '$T/heat.png' | grep -q PNG"
check run_heatmap_before_png sh -c "head -c 4 '$T/heat0.png' | grep -q PNG"
"$B" run "$T/s.obj" --max-iters 2 --render 32x24 --tracer binary --json > "$T/rb.json" 2>/dev/null; rc=$?
check run_tracer_binary sh -c "[ $rc -eq 0 ] && grep -q '\"tracer\": *\"binary\"' '$T/rb.json' && grep -q '\"tracer\": *\"bvh2' '$T/rb.json'"
"$B" run "$T/s.obj" --render 32x24 --tracer wide 2> "$T/err" > /dev/null; rc=$?
check run_bad_tracer_exit2 sh -c "[ $rc -eq 2 ] && grep -q -- --tracer '$T/err'"
for bad in "--views 0" "--views 65" "--bounces 5"; do
    # shellcheck disable=SC2086
    "$B" run "$T/s.obj" --render 32x24 $bad 2> "$T/err" > /dev/null; rc=$?
    opt=${bad%% *}
    check "run_bad_${opt#--}_$(echo "$bad" | tr -cd 0-9)_exit2" sh -c "[ $rc -eq 2 ] && grep -q -- $opt '$T/err'"
done
"$B" run "$T/s.obj" --max-iters 2 --render 32x24 --views 2 --bounces 2 --json > "$T/rv.json" 2>/dev/null; rc=$?
check run_views_bounces sh -c "[ $rc -eq 0 ] && python3 -c \"
import json; r = json.load(open('$T/rv.json'))['render']; b = r['before']
assert r['views'] == 2 and r['bounces'] == 2 and len(b['views']) == 2
assert b['primary_rays'] == 2 * 32 * 24 and b['diffuse_rays'] >= b['hits'] > 0
assert set(r['gain']) == {'fast', 'binary'} and len(r['gain']['fast']['views']) == 2
\""

# trace: one ray straight through the sphere's centre must hit; one pointing away must miss.
printf '\000\000\000\000\000\000\000\000\000\000\240\300\000\000\000\000\000\000\000\000\000\000\200\077\000\000\200\177' > "$T/rays.bin"
printf '\000\000\000\000\000\000\000\000\000\000\240\300\000\000\000\000\000\000\000\000\000\000\200\277\000\000\200\177' >> "$T/rays.bin"
"$B" trace "$T/s.obj" --rays "$T/rays.bin" --out "$T/hits.bin" 2> "$T/err"; rc=$?
check trace_exit0 [ "$rc" -eq 0 ]
check trace_output_size [ "$(wc -c < "$T/hits.bin")" -eq 16 ]
hit=$(od -An -t d4 -N 4 "$T/hits.bin" | tr -d ' ')
miss=$(od -An -t d4 -j 8 -N 4 "$T/hits.bin" | tr -d ' ')
check trace_hits_and_misses sh -c "[ '$hit' -ge 0 ] && [ '$miss' = '-1' ]"
printf 'abc' > "$T/short.bin"
"$B" trace "$T/s.obj" --rays "$T/short.bin" --out "$T/h2.bin" 2> "$T/err"; rc=$?
check trace_bad_rays_exit2 [ "$rc" -eq 2 ]
exit 0
