#!/bin/sh
# run.sh - runs the benchmark harnesses and writes the report. Called by
# `make bench [QUICK=1]` after the harnesses are built into $BUILD/bench.
#
# Scenes: every *.obj of ../shared/scenes (or $BVHOPT_SCENES) when present,
# plus generated ones (bvhopt gen KIND --tris N --seed 1: sphere, grid, soup at
# 10k, 100k and 1M triangles, and 30k / 300k for the scaling table), cached in
# $OUT/scenes: delete that directory after a change to the generator.
#   full:    every scene in every section; optimizer runs capped at 60 s;
#            5 runs of each insertion row; 640x480 bench image.
#   QUICK=1: a few scenes per section (Table 1 on armadillo and soup_10k,
#            Table 6 on sphere and soup at 10k / 30k / 100k), optimizer runs
#            capped at 1.5 s, 3 runs of each insertion row (the report says
#            so), 256x192 image; under 3 minutes on 2 shared cores including
#            the service section.
# Times are CPU times (thread or process) wherever the harness controls the
# clock, because the machine is shared; the optimizer's own seconds and time
# limits are wall time.
#
# BENCH_PLAN=1 prints the steps' predicted durations and exits.
# BENCH_SECTIONS="trace opt" runs only those sections (of: load build trace
# opt ins scale paropt; default all); the report says which ran. paropt is the
# parallel optimizer table (bench_par: city_composite, ons_reborn, oacmpctf3,
# sphere_1m at 1, 2 and 4, 8, 16 threads as far as the cores go; 20 s runs,
# 60 s for the city; QUICK: oacmpctf3, 3 s).
# BENCH_OUT=DIR writes everything (report, figures, raw records, generated
# scenes) to DIR instead of tests/bench/out.
#
# Every harness appends raw records to tests/bench/out/raw.txt; bench_report
# turns them into tests/bench/out/report.md + SVG figures and prints Table 1.
# Single-threaded throughout (Embree's device uses threads=1).
set -u
BUILD=${BUILD:-build}
QUICK=${QUICK:-0}
BIN=$BUILD/bench
OUT=${BENCH_OUT:-tests/bench/out}
RAW=$OUT/raw.txt
[ "${BENCH_PLAN:-0}" = 1 ] && RAW=$OUT/plan_raw.txt # a plan leaves the last report alone
SCENES=${BVHOPT_SCENES:-../shared/scenes}
mkdir -p "$OUT/scenes" "$OUT/rays" || exit 1
[ "${BENCH_PLAN:-0}" = 1 ] || rm -f "$OUT"/fig*.svg "$OUT/report.md"
: > "$RAW"
T0=$(date +%s)

meta() { echo "meta $*" >> "$RAW"; }
elapsed() { echo $(( $(date +%s) - T0 )); }

# REPS: timing runs of builds and traces; OPT_REPS: runs of insertion from
# median and from binned SAH per scene (Table 1; each run takes seconds, so
# QUICK does 3 and the report says so); SCALE_*: the fixed-work runs of
# Table 6 (exactly SCALE_BATCHES batches on each generated size).
if [ "$QUICK" = 1 ]; then
    REPS=5; OPT_REPS=3; LOAD_REPS=5; RAYS_W=256; RAYS_H=192; OPT_CAP=1.5; BUDGET=3; REF_WORK=3e7
    GAIN_BUDGET=5
    SCALE_BATCHES=100; SCALE_KINDS="sphere soup"; SCALE_SIZES="10k 30k 100k"
else
    REPS=5; OPT_REPS=5; LOAD_REPS=5; RAYS_W=640; RAYS_H=480; OPT_CAP=60; BUDGET=10; REF_WORK=2e8
    GAIN_BUDGET=5
    SCALE_BATCHES=100; SCALE_KINDS="sphere grid soup"; SCALE_SIZES="10k 30k 100k 300k 1m"
fi

# ---- scenes ----
gen_scene() { # kind size -> path (generated once, cached)
    f="$OUT/scenes/$1_$2.obj"
    case $2 in *k) n=${2%k}000 ;; *m) n=${2%m}000000 ;; esac
    if [ ! -s "$f" ]; then
        "$BUILD/bvhopt" gen "$1" --tris "$n" --seed 1 -o "$f.tmp" >/dev/null 2>"$OUT/gen.err" &&
            mv "$f.tmp" "$f" || { rm -f "$f.tmp"; return 1; }
    fi
    echo "$f"
}
real() { [ -r "$SCENES/$1.obj" ] && echo "$SCENES/$1.obj"; }

GEN_OK=1
"$BUILD/bvhopt" gen --help >/dev/null 2>&1 || GEN_OK=0
GEN_ALL=""     # the generated scenes: 10k, 100k, 1m of each kind
SCALE_SET=""   # Table 6: every kind of SCALE_KINDS at every size of SCALE_SIZES
if [ $GEN_OK = 1 ]; then
    for size in 10k 100k 1m; do
        for kind in sphere grid soup; do
            [ "$QUICK" = 1 ] && [ $size = 1m ] && [ $kind != sphere ] && continue
            p=$(gen_scene $kind $size) || { GEN_OK=0; break; }
            GEN_ALL="$GEN_ALL $p"
        done
    done
    for kind in $SCALE_KINDS; do
        for size in $SCALE_SIZES; do
            [ $GEN_OK = 1 ] || break
            p=$(gen_scene $kind $size) || { GEN_OK=0; break; }
            SCALE_SET="$SCALE_SET $p"
        done
    done
    [ $GEN_OK = 1 ] || echo "bench: bvhopt gen failed: $(cat "$OUT/gen.err")" >&2
fi
[ $GEN_OK = 1 ] || { GEN_ALL=""; SCALE_SET=""; meta skip_scaling "the scene generator (bvhopt gen) is not available"; }
g() { [ $GEN_OK = 1 ] && for s in "$@"; do echo "$OUT/scenes/$s.obj"; done; }

REAL_ALL=""
[ -d "$SCENES" ] && REAL_ALL=$(ls "$SCENES"/*.obj 2>/dev/null)
if [ "$QUICK" = 1 ]; then
    LOAD_SET="$(real armadillo) $(g sphere_1m)"
    BUILD_SET="$(real armadillo) $(real oa_thor) $(g sphere_100k)"
    TRACE_SET="$(real armadillo) $(real oa_thor) $(real cyberparcour01) $(g sphere_100k)"
    OPT_FULL_SET="$(real armadillo)"              # every optimizer run
    OPT_INS_SET="$(g soup_10k)"
    PAR_SET="$(real oacmpctf3)"
else
    LOAD_SET="$REAL_ALL $GEN_ALL"
    BUILD_SET="$REAL_ALL $GEN_ALL"
    TRACE_SET="$REAL_ALL $(g sphere_100k grid_100k soup_100k sphere_1m)"
    OPT_FULL_SET="$REAL_ALL"
    OPT_INS_SET="$(g sphere_10k grid_10k soup_10k sphere_100k grid_100k soup_100k)"
    PAR_SET="$(real city_composite) $(real ons_reborn) $(real oacmpctf3) $(g sphere_1m)"
fi
# the parallel table's thread counts: 1, 2, then 4, 8, 16 as far as the cores go
PAR_THREADS=1,2
NCORES=$(nproc 2>/dev/null || echo 2)
i=4
while [ $i -le "$NCORES" ] && [ $i -le 16 ]; do PAR_THREADS="$PAR_THREADS,$i"; i=$((i * 2)); done

SECTIONS=${BENCH_SECTIONS:-load build trace opt ins scale paropt}
want() { case " $SECTIONS " in *" $1 "*) return 0 ;; esac; return 1; }
want load || LOAD_SET=""
want build || BUILD_SET=""
want trace || TRACE_SET=""
want opt || OPT_FULL_SET=""
want ins || OPT_INS_SET=""
want scale || SCALE_SET=""
want paropt || PAR_SET=""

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
[ -n "${BENCH_SECTIONS:-}" ] && meta sections "only $SECTIONS (BENCH_SECTIONS)"
meta mode "$( [ "$QUICK" = 1 ] && echo "QUICK=1 (subset of scenes, optimizer runs capped at $OPT_CAP s, $OPT_REPS runs of insertion per scene instead of 5)" || echo "full (optimizer runs capped at $OPT_CAP s)")"
meta quick "$QUICK"
meta threads "1 everywhere (builders, optimizer, tracers, Embree) but the parallel optimizer table ($PAR_THREADS) and Table 6's per-thread scratch (2)"
meta cost_model "C_T = 1, C_I = 1"
meta reps "$REPS"
meta opt_reps "$OPT_REPS"
meta scale_batches "$SCALE_BATCHES"
meta load_reps "$LOAD_REPS"
meta rays "${RAYS_W}x${RAYS_H}"
meta opt_cap "$OPT_CAP"
meta budget "$BUDGET"
meta gain_budget "$GAIN_BUDGET"
meta scenes "$(for s in $LOAD_SET $BUILD_SET $TRACE_SET $OPT_FULL_SET $OPT_INS_SET $SCALE_SET $PAR_SET; do basename "$s" .obj; done | awk '!seen[$0]++' | tr '\n' ' ')(generated ones: bvhopt gen KIND --tris N --seed 1)"
meta generated "$(for s in $GEN_ALL $SCALE_SET; do basename "$s" .obj; done | awk '!seen[$0]++' | tr '\n' ' ')"
[ -n "$REAL_ALL" ] || meta scenes_note "../shared/scenes not present: generated scenes only"

# ---- steps, with progress and an estimate of the time left ----
# Every step gets a predicted duration from a rough model of this machine
# (seconds per triangle or per ray measured on the 2-core box; optimizer runs
# at most their cap). As steps finish, the prediction of what is left is scaled
# by (time taken so far / predicted so far), so the estimate corrects itself;
# 20 s of prediction at the model's own rate are added to both sides so one
# short first step cannot swing it.
TRIS_CACHE=$OUT/tris.txt
[ -f "$TRIS_CACHE" ] || : > "$TRIS_CACHE"
tris_of() { # triangle count of an OBJ (f lines), cached by path and size
    key="$1 $(wc -c < "$1")"
    n=$(awk -v k="$key" '{ v = $NF; $NF = ""; sub(/ $/, ""); if ($0 == k) { print v; exit } }' "$TRIS_CACHE")
    if [ -z "$n" ]; then
        n=$(grep -c '^f ' "$1")
        echo "$key $n" >> "$TRIS_CACHE"
    fi
    echo "$n"
}
pred() { # section file -> predicted seconds (integer, at least 1)
    awk -v sec="$1" -v n="$(tris_of "$2")" -v bytes="$(wc -c < "$2")" -v reps="$REPS" \
        -v oreps="$OPT_REPS" -v lreps="$LOAD_REPS" -v px=$((RAYS_W * RAYS_H)) -v cap="$OPT_CAP" \
        -v budget="$BUDGET" -v batches="$SCALE_BATCHES" -v gain="$GAIN_BUDGET" \
        -v quick="$QUICK" 'BEGIN {
        T = 3e-4 * n; if (cap > 0 && T > cap) T = cap       # one converged insertion run
        render = 2 * reps * 4 * (0.05 + 2.5e-6 * px) + 2 * px * 1e-5
        if (sec == "load") p = lreps * (bytes / 200e6 + bytes / 30e6 + 0.02)
        else if (sec == "build") p = reps * 8e-6 * n + 0.3
        else if (sec == "trace") p = 3.6e-4 * px + 1e-6 * n * reps + gain
        else if (sec == "opt") p = (2 * oreps + 6.5) * T + budget + render
        else if (sec == "ins") p = oreps * T + render
        else if (sec == "paropt") p = (quick ? 6 : (n > 500000 ? 150 : 70)) + 4e-5 * n
        else p = reps * (batches * 1e-7 * n + 3e-6 * n)    # scale
        printf "%d\n", p < 1 ? 1 : p + 0.5 }'
}
PLAN=$OUT/plan.txt
: > "$PLAN"
for f in $LOAD_SET; do echo "load $f" >> "$PLAN"; done
for f in $BUILD_SET; do echo "build $f" >> "$PLAN"; done
for f in $TRACE_SET; do echo "trace $f" >> "$PLAN"; done
for f in $OPT_FULL_SET; do echo "opt $f" >> "$PLAN"; done
for f in $OPT_INS_SET; do echo "ins $f" >> "$PLAN"; done
for f in $SCALE_SET; do echo "scale $f" >> "$PLAN"; done
for f in $PAR_SET; do echo "paropt $f" >> "$PLAN"; done
while read -r sec f; do echo "$sec $(pred "$sec" "$f") $f"; done < "$PLAN" > "$PLAN.tmp" &&
    mv "$PLAN.tmp" "$PLAN"
NSTEPS=$(wc -l < "$PLAN")
PRED_TOTAL=$(awk '{ s += $2 } END { print s + 0 }' "$PLAN")
STEP=0
fmt_s() { awk -v s="$1" 'BEGIN { s = int(s + 0.5); if (s >= 60) printf "%dm%02ds", s / 60, s % 60; else printf "%ds", s }'; }
echo "bench: $NSTEPS steps, predicted $(fmt_s $PRED_TOTAL) on this machine (a model; refined as steps finish)" >&2
if [ "${BENCH_PLAN:-0}" = 1 ]; then # BENCH_PLAN=1: print the plan and its prediction, run nothing
    awk '{ t[$1] += $2; k[$1]++ } END { for (s in t) printf "bench: plan: %-6s %3d steps %6d s\n", s, k[s], t[s] }' "$PLAN" >&2
    exit 0
fi
meta predicted "$PRED_TOTAL s for $NSTEPS steps (run.sh's model, before the run)"
LAST_SEC=""
STEP_T=""
STEP_SEC=""
STEP_PRED=""
DONE=$OUT/done.txt # finished steps: section predicted taken
: > "$DONE"
step_end() { # closes the running step (its seconds go to $DONE)
    [ -n "$STEP_T" ] && echo "$STEP_SEC $STEP_PRED $(( $(date +%s) - STEP_T ))" >> "$DONE"
    STEP_T=""
}
progress() { # section file description
    sec=$1
    f=$2
    shift 2
    step_end
    p=$(awk -v s="$sec" -v f="$f" '$1 == s && $3 == f { print $2; exit }' "$PLAN")
    if [ "$sec" != "$LAST_SEC" ]; then
        sp=$(awk -v s="$sec" '$1 == s { t += $2; k++ } END { printf "%d %d", k, t }' "$PLAN")
        echo "bench: -- section $sec: ${sp% *} steps, predicted $(fmt_s ${sp#* }) --" >&2
        LAST_SEC=$sec
    fi
    STEP=$((STEP + 1))
    # What is left: each remaining step's prediction times the ratio taken /
    # predicted of its own section so far, or of all finished steps when its
    # section has not started (both padded with 10 s at the model's rate).
    left=$(awk -v ndone=$((STEP - 1)) 'FNR == NR { P[$1] += $2; A[$1] += $3; p += $2; a += $3; next }
        FNR > ndone { r = ($1 in P) ? (A[$1] + 10) / (P[$1] + 10) : (a + 10) / (p + 10); t += r * $2 }
        END { print t + 0 }' "$DONE" "$PLAN")
    printf 'bench: [%d/%d, %s elapsed, ~%s left] %s\n' $STEP $NSTEPS "$(fmt_s "$(elapsed)")" \
        "$(fmt_s "$left")" "$*" >&2
    STEP_T=$(date +%s)
    STEP_SEC=$sec
    STEP_PRED=${p:-1}
}
run() { "$@" >> "$RAW" 2>>"$OUT/errors.txt" || echo "bench: failed: $*" >&2; }
: > "$OUT/errors.txt"

for f in $LOAD_SET; do
    progress load "$f" "loading $(basename "$f") (ours vs tinyobjloader, $LOAD_REPS processes each)"
    i=0
    while [ $i -lt $LOAD_REPS ]; do
        run "$BIN/bench_load" "$f"
        run "$BIN/bench_tinyobj" "$f"
        i=$((i + 1))
    done
done

for f in $BUILD_SET; do
    progress build "$f" "building $(basename "$f") (median, binned, sweep; Embree commit + rtcBuildBVH)"
    run "$BIN/bench_build" "$f" $REPS
    run "$BIN/bench_embree" build "$f" $REPS
done

for f in $TRACE_SET; do
    s=$(basename "$f" .obj)
    progress trace "$f" "tracing $s (ours robust/fast on binned, collapsed and ${GAIN_BUDGET}s-optimized trees vs Embree, brute-force check)"
    if "$BIN/bench_trace" rays "$f" $RAYS_W $RAYS_H "$OUT/rays/$s.rays" \
        >> "$RAW" 2>>"$OUT/errors.txt"; then
        eh=-
        "$BIN/bench_embree" trace "$f" "$OUT/rays/$s.rays" $REPS "$OUT/rays/$s.embree" \
            >> "$RAW" 2>>"$OUT/errors.txt" && eh="$OUT/rays/$s.embree"
        run "$BIN/bench_trace" run "$f" "$OUT/rays/$s.rays" $REPS $REF_WORK $GAIN_BUDGET "$eh"
    else
        echo "bench: no rays for $s" >&2
    fi
done
[ -z "$TRACE_SET" ] && meta skip_trace "no scenes to trace"

for f in $OPT_FULL_SET; do
    progress opt "$f" "optimizing $(basename "$f") (insertion from median and binned x$OPT_REPS, rotation, annealing, selection variants, ${BUDGET}s budget)"
    run "$BIN/bench_opt" "$f" --reps $OPT_REPS --cap $OPT_CAP --budget $BUDGET --rays ${RAYS_W}x${RAYS_H}
done
for f in $OPT_INS_SET; do
    progress ins "$f" "optimizing $(basename "$f") (insertion from binned SAH x$OPT_REPS)"
    run "$BIN/bench_opt" "$f" --runs ins_binned --reps $OPT_REPS --cap $OPT_CAP --rays ${RAYS_W}x${RAYS_H}
done
for f in $SCALE_SET; do
    progress scale "$f" "scaling: $(basename "$f") ($SCALE_BATCHES insertion batches from binned SAH x$REPS)"
    run "$BIN/bench_opt" "$f" --runs scale,scale_t2 --reps $REPS --batches $SCALE_BATCHES
done
[ -n "$PAR_SET" ] || meta skip_paropt "no scenes for the parallel optimizer table (BENCH_SECTIONS or ../shared/scenes)"
for f in $PAR_SET; do
    s=$(basename "$f" .obj)
    if [ "$QUICK" = 1 ]; then long=3 short=1 nb=10
    elif [ "$s" = city_composite ]; then long=60 short=5 nb=30
    else long=20 short=5 nb=40; fi
    progress paropt "$f" "parallel optimizer: $s (threads $PAR_THREADS: $nb batches, ${long} s runs, 1 thread seeds 2-3 for ${short} s)"
    run "$BIN/bench_par" "$f" --threads $PAR_THREADS --batches $nb --long $long --short $short --seeds 3
done

step_end
meta section_times "$(awk '{ P[$1] += $2; A[$1] += $3; if (!($1 in o)) o[$1] = n++ } END {
    for (s in o) k[o[s]] = s; for (i = 0; i < n; i++) printf "%s %ds (predicted %ds); ", k[i], A[k[i]], P[k[i]] }' "$DONE")"
meta elapsed "$(elapsed) s (predicted before the run: $PRED_TOTAL s); load average at the end: $(cut -d' ' -f1-3 /proc/loadavg)"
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
    if [ -x "$BUILD/bvhoptd" ] && ls -d /usr/lib/postgresql/*/bin >/dev/null 2>&1; then
        echo "bench: several daemons on one PostgreSQL (about two minutes)" >&2
        BUILD="$BUILD" OUT="$OUT" QUICK="$QUICK" sh tests/bench/bench_cluster.sh >/dev/null &&
            echo "bench: written to $OUT/service_cluster.md" >&2 ||
            echo "bench: the PostgreSQL service section failed" >&2
    fi
    echo "bench: event streams (100 open while 2 workers run, about 20 s)" >&2
    BUILD="$BUILD" OUT="$OUT" QUICK="$QUICK" sh tests/bench/bench_events.sh >/dev/null &&
        echo "bench: written to $OUT/service_events.md" >&2 ||
        echo "bench: the event stream section failed" >&2
    echo "bench: done in $(fmt_s "$(elapsed)") (load average now: $(cut -d' ' -f1-3 /proc/loadavg))" >&2
else
    echo "bench: wrk or $BUILD/bvhoptd missing: service section skipped" >&2
fi
