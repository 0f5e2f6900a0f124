#!/bin/sh
# tests/fuzz/run.sh - runs libFuzzer harnesses (called by `make fuzz`, see fuzz.mk).
#
# Usage: FUZZ_DIR=build/fuzz FUZZ_SECONDS=30 sh tests/fuzz/run.sh fuzz_obj fuzz_ply ...
# Each harness runs FUZZ_SECONDS seconds on its corpus ($FUZZ_DIR/corpus/<h>, kept
# between runs), its seeds ($FUZZ_DIR/seeds/<h>) and its regression inputs
# (tests/fuzz/regress/<h>), with the dictionary tests/fuzz/dict/<h>.dict when there
# is one. With FUZZ_REGRESS_ONLY=1 each harness only replays its regression inputs.
# Prints one line per harness (executions, corpus size, result) and exits non-zero
# if any harness crashed, leaked, timed out or failed a check.
FUZZ_DIR=${FUZZ_DIR:-build/fuzz}
FUZZ_SECONDS=${FUZZ_SECONDS:-30}
status=0
summary=""
mkdir -p "$FUZZ_DIR/log" "$FUZZ_DIR/crash"
for h in "$@"; do
    bin="$FUZZ_DIR/$h"
    reg="tests/fuzz/regress/$h"
    log="$FUZZ_DIR/log/$h.log"
    if [ ! -x "$bin" ]; then
        echo "FAIL $h: $bin not built"; status=1; continue
    fi
    if [ "${FUZZ_REGRESS_ONLY:-0}" = 1 ]; then
        files=$(find "$reg" -type f 2>/dev/null | sort)
        n=$(printf '%s\n' "$files" | grep -c .)
        if [ "$n" -eq 0 ]; then
            echo "SKIP $h: no regression inputs"; continue
        fi
        # shellcheck disable=SC2086
        if "$bin" -runs=1 $files > "$log" 2>&1; then
            echo "PASS $h: $n regression inputs"
        else
            echo "FAIL $h: a regression input fails (see $log)"; tail -30 "$log"; status=1
        fi
        continue
    fi
    corpus="$FUZZ_DIR/corpus/$h"
    mkdir -p "$corpus"
    dirs="$corpus $FUZZ_DIR/seeds/$h"
    [ -d "$reg" ] && dirs="$dirs $reg"
    dict=""
    [ -f "tests/fuzz/dict/$h.dict" ] && dict="-dict=tests/fuzz/dict/$h.dict"
    echo "== $h: ${FUZZ_SECONDS}s"
    # shellcheck disable=SC2086
    "$bin" -max_total_time="$FUZZ_SECONDS" -timeout=10 -rss_limit_mb=2048 \
        -print_final_stats=1 -artifact_prefix="$FUZZ_DIR/crash/$h-" $dict $FUZZ_ARGS \
        $dirs > "$log" 2>&1
    rc=$?
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    secs=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
    cov=$(grep -E '^#[0-9]+.*(DONE|INITED)' "$log" | tail -1 | sed -n 's/.*cov: \([0-9]*\).*/\1/p')
    size=$(find "$corpus" -type f | wc -l)
    line="$h: ${execs:-?} execs (${secs:-?}/s), cov ${cov:-?}, corpus $size"
    if [ $rc -ne 0 ]; then
        echo "FAIL $line: exit $rc (see $log)"
        grep -E 'ERROR|SUMMARY|check failed|Test unit written' "$log" | head -10
        echo "   keep the input: copy it from $FUZZ_DIR/crash/ to $reg/ once fixed"
        status=1
        summary="$summary
FAIL $line"
    else
        echo "PASS $line"
        summary="$summary
PASS $line"
    fi
done
if [ "${FUZZ_REGRESS_ONLY:-0}" != 1 ]; then
    echo "== fuzz summary (${FUZZ_SECONDS}s each)$summary"
fi
exit $status
