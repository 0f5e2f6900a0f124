#!/bin/sh
# run.sh - runs the benchmark harnesses and writes the report. Called by
# `make bench [QUICK=1]` after the harnesses are built into $BUILD/bench.
#
# Scenes: every *.obj of ../shared/scenes (or $BVHOPT_SCENES) when present,
# plus generated ones (bvhopt gen: sphere, grid, soup at 10k, 100k and 1M
# triangles, cached in tests/bench/out/scenes: delete that directory after a
# change to the generator). QUICK=1 runs a subset with
# an optimizer time cap so it ends in a few minutes on 2 cores.
#
# Every harness appends raw records to tests/bench/out/raw.txt; bench_report
# turns them into tests/bench/out/report.md + SVG figures and prints Table 1.
# Single-threaded throughout (Embree's device uses threads=1).
set -u
BUILD=${BUILD:-build}
QUICK=${QUICK:-0}
BIN=$BUILD/bench
OUT=tests/bench/out
RAW=$OUT/raw.txt
SCENES=${BVHOPT_SCENES:-../shared/scenes}
mkdir -p "$OUT/scenes" "$OUT/rays" || exit 1
rm -f "$OUT"/fig*.svg "$OUT/report.md"
: > "$RAW"
T0=$(date +%s)

meta() { echo "meta $*" >> "$RAW"; }
elapsed() { echo $(( $(date +%s) - T0 )); }

if [ "$QUICK" = 1 ]; then
    REPS=5; LOAD_REPS=5; RAYS_W=256; RAYS_H=192; OPT_CAP=1.5; BUDGET=3; REF_WORK=3e7
else
    REPS=5; LOAD_REPS=5; RAYS_W=640; RAYS_H=480; OPT_CAP=0; BUDGET=10; REF_WORK=2e8
fi

# ---- scenes ----
gen_scene() { # kind size -> path (generated once, cached)
    f="$OUT/scenes/$1_$2.obj"
    case $2 in 10k) n=10000 ;; 100k) n=100000 ;; 1m) n=1000000 ;; esac
    if [ ! -s "$f" ]; then
        "$BUILD/bvhopt" gen "$1" --tris "$n" --seed 1 -o "$f.tmp" >/dev/null 2>"$OUT/gen.err" &&
            mv "$f.tmp" "$f" || { rm -f "$f.tmp"; return 1; }
    fi
    echo "$f"
}
real() { [ -r "$SCENES/$1.obj" ] && echo "$SCENES/$1.obj"; }

GEN_OK=1
"$BUILD/bvhopt" gen --help >/dev/null 2>&1 || GEN_OK=0
GEN_ALL=""
if [ $GEN_OK = 1 ]; then
    for size in 10k 100k 1m; do
        for kind in sphere grid soup; do
            [ "$QUICK" = 1 ] && [ $size = 1m ] && [ $kind != sphere ] && continue
            p=$(gen_scene $kind $size) || { GEN_OK=0; break; }
            GEN_ALL="$GEN_ALL $p"
        done
    done
    [ $GEN_OK = 1 ] || echo "bench: bvhopt gen failed: $(cat "$OUT/gen.err")" >&2
fi
[ $GEN_OK = 1 ] || { GEN_ALL=""; meta skip_scaling "the scene generator (bvhopt gen) is not available"; }
g() { [ $GEN_OK = 1 ] && for s in "$@"; do echo "$OUT/scenes/$s.obj"; done; }

REAL_ALL=""
[ -d "$SCENES" ] && REAL_ALL=$(ls "$SCENES"/*.obj 2>/dev/null)
if [ "$QUICK" = 1 ]; then
    LOAD_SET="$(real armadillo) $(g sphere_1m)"
    BUILD_SET="$(real armadillo) $(real oa_thor) $(g sphere_100k sphere_1m)"
    TRACE_SET="$(real armadillo) $(real oa_thor) $(g sphere_100k)"
    OPT_FULL_SET="$(real armadillo)"              # every optimizer run
    OPT_INS_SET="$(g sphere_10k grid_10k soup_10k sphere_100k grid_100k soup_100k)"
else
    LOAD_SET="$REAL_ALL $GEN_ALL"
    BUILD_SET="$REAL_ALL $GEN_ALL"
    TRACE_SET="$REAL_ALL $(g sphere_100k grid_100k soup_100k sphere_1m)"
    OPT_FULL_SET="$REAL_ALL"
    OPT_INS_SET="$GEN_ALL"
fi

# ---- what this run is ----
meta date "$(date -u '+%Y-%m-%d %H:%M:%S UTC')"
meta commit "$(git rev-parse HEAD 2>/dev/null || echo unknown)$( [ -n "$(git status --porcelain 2>/dev/null | head -1)" ] && echo ' (working tree has uncommitted changes)')"
meta cpu "$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -1) (SIMD flags: $(grep -m1 '^flags' /proc/cpuinfo | tr ' ' '\n' | grep -E '^(sse4_2|avx|avx2|avx512f)$' | tr '\n' ' '))"
meta cores "$(nproc 2>/dev/null || echo '?') online; load average at start: $(cut -d' ' -f1-3 /proc/loadavg)"
meta kernel "$(uname -sr)"
meta cc "$(${CC:-cc} --version 2>/dev/null | head -1)"
meta cflags "${CFLAGS_USED:-?}"
meta cxx "${CXX_USED:-?}"
meta embree "$(dpkg-query -W -f='${Package} ${Version}' libembree-dev 2>/dev/null), device threads=1, build quality MEDIUM"
meta tinyobj "$(dpkg-query -W -f='${Package} ${Version}' libtinyobjloader-dev 2>/dev/null)"
meta mode "$( [ "$QUICK" = 1 ] && echo 'QUICK=1 (subset of scenes, optimizer runs capped)' || echo full)"
meta quick "$QUICK"
meta threads "1 everywhere (builders, optimizer, tracers, Embree)"
meta cost_model "C_T = 1, C_I = 1"
meta reps "$REPS"
meta load_reps "$LOAD_REPS"
meta rays "${RAYS_W}x${RAYS_H}"
meta opt_cap "$OPT_CAP"
meta budget "$BUDGET"
meta scenes "$(for s in $LOAD_SET $BUILD_SET $TRACE_SET $OPT_FULL_SET $OPT_INS_SET; do basename "$s" .obj; done | awk '!seen[$0]++' | tr '\n' ' ')(generated ones: bvhopt gen KIND --tris N --seed 1)"
[ -n "$REAL_ALL" ] || meta scenes_note "../shared/scenes not present: generated scenes only"

# ---- steps, with progress and an estimate of the time left ----
count() { n=0; for s in "$@"; do n=$((n + 1)); done; echo $n; }
NSTEPS=$(( $(count $LOAD_SET) + $(count $BUILD_SET) + $(count $TRACE_SET) + \
           $(count $OPT_FULL_SET) + $(count $OPT_INS_SET) ))
STEP=0
progress() {
    STEP=$((STEP + 1))
    e=$(elapsed)
    if [ $STEP -gt 1 ]; then left=$(( e * (NSTEPS - STEP + 1) / (STEP - 1) )); else left='?'; fi
    printf 'bench: [%d/%d, %ss elapsed, ~%ss left] %s\n' $STEP $NSTEPS "$e" "$left" "$*" >&2
}
run() { "$@" >> "$RAW" 2>>"$OUT/errors.txt" || echo "bench: failed: $*" >&2; }
: > "$OUT/errors.txt"

for f in $LOAD_SET; do
    progress "loading $(basename "$f") (ours vs tinyobjloader, $LOAD_REPS processes each)"
    i=0
    while [ $i -lt $LOAD_REPS ]; do
        run "$BIN/bench_load" "$f"
        run "$BIN/bench_tinyobj" "$f"
        i=$((i + 1))
    done
done

for f in $BUILD_SET; do
    progress "building $(basename "$f") (median, binned, sweep; Embree commit + rtcBuildBVH)"
    run "$BIN/bench_build" "$f" $REPS
    run "$BIN/bench_embree" build "$f" $REPS
done

for f in $TRACE_SET; do
    s=$(basename "$f" .obj)
    progress "tracing $s (ours robust/fast vs Embree, brute-force check)"
    if "$BIN/bench_trace" rays "$f" $RAYS_W $RAYS_H "$OUT/rays/$s.rays" 2>>"$OUT/errors.txt"; then
        eh=-
        "$BIN/bench_embree" trace "$f" "$OUT/rays/$s.rays" $REPS "$OUT/rays/$s.embree" \
            >> "$RAW" 2>>"$OUT/errors.txt" && eh="$OUT/rays/$s.embree"
        run "$BIN/bench_trace" run "$f" "$OUT/rays/$s.rays" $REPS $REF_WORK "$eh"
    else
        echo "bench: no rays for $s" >&2
    fi
done
[ -z "$TRACE_SET" ] && meta skip_trace "no scenes to trace"

for f in $OPT_FULL_SET; do
    progress "optimizing $(basename "$f") (insertion from median and binned x$REPS, rotation, annealing, selection variants, ${BUDGET}s budget)"
    run "$BIN/bench_opt" "$f" --reps $REPS --cap $OPT_CAP --budget $BUDGET --rays ${RAYS_W}x${RAYS_H}
done
for f in $OPT_INS_SET; do
    progress "optimizing $(basename "$f") (insertion from binned SAH x$REPS)"
    run "$BIN/bench_opt" "$f" --runs ins_binned --reps $REPS --cap $OPT_CAP --rays ${RAYS_W}x${RAYS_H}
done

meta elapsed "$(elapsed) s"
if [ -s "$OUT/errors.txt" ]; then
    echo "bench: harness messages (see $OUT/errors.txt):" >&2
    tail -5 "$OUT/errors.txt" >&2
fi
"$BIN/bench_report" "$RAW" "$OUT" || exit 1
echo "bench: report written to $OUT/report.md ($(elapsed) s)" >&2

# ---- the service section: bvhoptd under wrk (tests/bench/out/service.md) ----
if command -v wrk >/dev/null 2>&1 && [ -x "$BUILD/bvhoptd" ]; then
    echo "bench: service section (bvhoptd under wrk, about a minute)" >&2
    BUILD="$BUILD" OUT="$OUT" QUICK="$QUICK" sh tests/bench/bench_service.sh >/dev/null &&
        echo "bench: service section written to $OUT/service.md" >&2 ||
        echo "bench: the service section failed" >&2
else
    echo "bench: wrk or $BUILD/bvhoptd missing: service section skipped" >&2
fi
