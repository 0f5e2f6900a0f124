#!/bin/sh
# compare_builds.sh OLD NEW - shows that two builds (directories holding bvhopt
# and bvhoptd, e.g. a copy of build/ from main and this tree's build/) give
# the same outputs: `bvhopt run --json` on generated and fixture scenes with
# a set of option lists (wall times masked: they differ from run to run),
# and the daemon's answers to a set of job requests (valid ones: the
# effective parameters it stores and returns; bad ones: status and error).
# Prints one line per difference and "N compared, N differ"; exit 1 on any.
# Not part of `make test` (it needs two builds); run by hand around a refactor.
OLD=$1 NEW=$2
[ -x "$OLD/bvhopt" ] && [ -x "$NEW/bvhopt" ] || { echo "usage: $0 OLD_BUILD NEW_BUILD" >&2; exit 2; }
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
T=$(mktemp -d)
PIDS=""
trap 'for p in $PIDS; do kill "$p" 2>/dev/null; done; rm -rf "$T"' EXIT
n=0 bad=0

mask() { # wall-clock figures vary between runs
    python3 -c '
import json, sys
def m(v):
    if isinstance(v, dict):
        return {k: ("T" if ("seconds" in k or "mrays" in k or "improvement" in k) else m(x))
                for k, x in v.items()}
    if isinstance(v, list):
        return [m(x) for x in v]
    return v
d = json.load(sys.stdin)
print(json.dumps(m(d), indent=1))' ; }

"$NEW/bvhopt" gen sphere --tris 3000 -o "$T/sphere.obj" >/dev/null
"$NEW/bvhopt" gen soup --tris 2000 --seed 3 -o "$T/soup.obj" >/dev/null 2>&1 || cp "$ROOT/tests/fixtures/mesh/cube.obj" "$T/soup.obj"
SCENES="$T/sphere.obj $T/soup.obj $ROOT/tests/fixtures/mesh/cube.ply $ROOT/tests/fixtures/mesh/tri.stl"
[ -f "$ROOT/../shared/scenes/bunny.obj" ] && SCENES="$SCENES $ROOT/../shared/scenes/bunny.obj"

while read -r opts; do
    for s in $SCENES; do
        n=$((n + 1))
        # shellcheck disable=SC2086
        "$OLD/bvhopt" run "$s" --json $opts 2>"$T/e1" | mask > "$T/o1"; r1=$?
        # shellcheck disable=SC2086
        "$NEW/bvhopt" run "$s" --json $opts 2>"$T/e2" | mask > "$T/o2"; r2=$?
        if [ $r1 -ne $r2 ] || ! cmp -s "$T/o1" "$T/o2"; then
            bad=$((bad + 1)); echo "DIFF run $(basename "$s") $opts"; diff "$T/o1" "$T/o2" | head -10
        fi
    done
done <<'OPTS'
--max-iters 30
--max-iters 20 --render 48x32
--optimizer rotation --max-iters 10 --render 32x24 --shadows off --tracer binary --repeats 1
--optimizer annealing --max-iters 5 --seed 9 --threads 2 --ct 2 --ci 0.5
--builder median --optimizer none --collapse --collapse-leaf 4 --render 40x40 --fov 30 --light 1,2,3
--builder sah_sweep --converge 10,0.001 --selection area --batch 0.05 --max-iters 50 --target-cost 1
--max-iters 10 --render 32x32 --eye 0,0,5 --target 0,0,0 --up 0,1,0 --threads 2
--builder Median --optimizer Rotation --max-iters 5 --leaf-size 4
OPTS

start() { # start NAME DIR: a daemon on a free port; sets U
    rm -f "$T/$1.port"
    "$2/bvhoptd" --listen 127.0.0.1:0 --data "$T/$1" --port-file "$T/$1.port" --workers 1 \
        --max-time-limit 60 --max-iterations 100000 --max-image-side 4096 2>>"$T/$1.log" &
    PIDS="$PIDS $!"
    i=0
    while [ ! -s "$T/$1.port" ] && [ $i -lt 200 ]; do i=$((i + 1)); sleep 0.05; done
    U="http://127.0.0.1:$(cat "$T/$1.port")"
}
start old "$OLD"; UO=$U
start new "$NEW"; UN=$U
mid() { curl -s --data-binary @"$ROOT/tests/fixtures/mesh/cube.obj" "$1/v1/meshes?format=obj" |
        python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])'; }
MO=$(mid "$UO") MN=$(mid "$UN")
answer() { # answer URL MESH BODY: status + the body with ids and times masked
    printf '%s' "$3" | sed "s/MESH/$2/g" > "$T/req"
    curl -s -o "$T/a" -w '%{http_code}\n' -H 'Content-Type: application/json' -d @"$T/req" "$1/v1/jobs"
    python3 -c '
import json, sys
d = json.load(open(sys.argv[1]))
for k in ("id", "mesh_id", "status", "started", "finished", "created", "created_at", "updated_at"):
    d.pop(k, None)
if isinstance(d.get("params"), dict):
    d["params"].pop("mesh_id", None)
d.pop("progress", None)
d.pop("links", None)
print(json.dumps(d, sort_keys=False))' "$T/a"
}
while read -r body; do
    n=$((n + 1))
    answer "$UO" "$MO" "$body" > "$T/j1"
    answer "$UN" "$MN" "$body" > "$T/j2"
    if ! cmp -s "$T/j1" "$T/j2"; then
        bad=$((bad + 1)); echo "DIFF api $body"; diff "$T/j1" "$T/j2" | head -6
    fi
done <<'BODIES'
{"mesh_id": "MESH", "termination": {"max_iterations": 1}}
{"mesh_id": "MESH", "builder": "median", "leaf_size": 1, "optimizer": {"method": "rotation", "selection": "random", "batch": 0.05}, "termination": {"max_iterations": 3, "time_limit_s": 2.5, "target_cost": 0.5, "converge": {"window": 10, "epsilon": 0.001}}, "cost_model": {"ct": 1.5, "ci": 2}, "collapse_leaf": 6, "render": {"width": 16, "height": 8, "shadows": false, "repeats": 1, "eye": [0, 0, 5], "fov": 30, "light": [1, 2, 3], "image": false, "heatmap": true, "tracer": "binary"}, "seed": 42, "threads": 3}
{"mesh_id": "MESH", "termination": {"max_iterations": 1}, "collapse": false, "collapse_leaf": 3, "render": {}, "seed": null, "threads": 300}
{"mesh_id": "MESH", "termination": {"max_iterations": 1, "time_limit_s": 0}, "render": null}
{"mesh_id": "MESH", "bogus": 1}
{"mesh_id": "MESH", "render": {"bogus": 1}}
{"mesh_id": "MESH", "termination": {"converge": {"window": 5, "window": 6}}}
{"mesh_id": "MESH", "leaf_size": 4}
{"mesh_id": "MESH", "leaf_size": 1.5}
{"mesh_id": "MESH", "leaf_size": "1"}
{"mesh_id": "MESH", "optimizer": {"batch": 0}}
{"mesh_id": "MESH", "optimizer": {"method": "magic"}}
{"mesh_id": "MESH", "termination": {"converge": {"epsilon": 1}}}
{"mesh_id": "MESH", "render": {"width": 5000}}
{"mesh_id": "MESH", "render": {"eye": [1, 2]}}
{"mesh_id": "MESH", "render": {"eye": [1, 2, 1e19]}}
{"mesh_id": "MESH", "render": {"shadows": 1}}
{"mesh_id": "MESH", "seed": 9007199254740992}
{"mesh_id": "MESH", "cost_model": {"ct": 0}}
{"mesh_id": "MESH", "builder": "MEDIAN"}
{"builder": "median"}
BODIES
echo "$n compared, $bad differ"
[ $bad -eq 0 ]
