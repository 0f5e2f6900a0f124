#!/bin/sh
# Runs every unit-test binary in $BUILD/tests and every test script
# (tests/cli_*.sh, tests/test_*.sh, tests/server/test_*.sh), then prints one
# summary line "N passed, N failed". RUN_BINS / RUN_SCRIPTS replace the two
# lists (the runner's own test, tests/test_runner.sh, uses them).
#
# A case is a "PASS name", "FAIL name: why" or "SKIP name: why" line. Every
# binary and script first prints "CASES N", the number of cases it runs, and
# one of them fails (a FAIL line is added) when it:
#   - exits with a non-zero status, whatever it printed;
#   - times out (600 s);
#   - prints no CASES line, or a number of cases other than N (fewer is
#     allowed only when it printed a SKIP line: a skipped group of checks).
BUILD=${BUILD:-build}
export BUILD
out=$(mktemp)
trap 'rm -f "$out" "$out.one" "$out.err"' EXIT

# judge NAME RC FILE: appends the cases of FILE to $out and the FAIL lines
# the rules above add; prints those FAIL lines.
judge() {
    name=$1 rc=$2 f=$3
    grep -E '^(PASS|FAIL|SKIP) ' "$f" >> "$out"
    got=$(grep -cE '^(PASS|FAIL|SKIP) ' "$f")
    skips=$(grep -c '^SKIP ' "$f")
    want=$(sed -n 's/^CASES \([0-9][0-9]*\)$/\1/p' "$f" | head -1)
    if [ "$rc" -eq 124 ]; then
        echo "FAIL $name: timed out after 600 s" | tee -a "$out"
    elif [ "$rc" -ne 0 ]; then
        echo "FAIL $name: exited with status $rc" | tee -a "$out"
    fi
    if [ -z "$want" ]; then
        echo "FAIL $name: no 'CASES N' line (every test declares its number of cases)" | tee -a "$out"
    elif [ "$got" -gt "$want" ] || { [ "$got" -lt "$want" ] && [ "$skips" -eq 0 ]; }; then
        echo "FAIL $name: declared $want cases, ran $got" | tee -a "$out"
    fi
}

bins=${RUN_BINS-$(ls "$BUILD"/tests/test_* 2>/dev/null)}
scripts=${RUN_SCRIPTS-$(ls tests/cli_*.sh tests/test_*.sh tests/server/test_*.sh 2>/dev/null)}
for t in $bins; do
    [ -x "$t" ] || continue
    case "$t" in *.o|*.d) continue ;; esac
    name=$(basename "$t")
    echo "== $name"
    timeout 600 "$t" > "$out.one" 2>"$out.err"; rc=$?
    cat "$out.one"
    [ $rc -ne 0 ] && tail -20 "$out.err"
    judge "$name" $rc "$out.one"
    rm -f "$out.one" "$out.err"
done
for s in $scripts; do
    [ -f "$s" ] || continue
    echo "== $s"
    timeout 600 sh "$s" > "$out.one" 2>&1; rc=$?
    cat "$out.one"
    judge "$s" $rc "$out.one"
    rm -f "$out.one"
done
pass=$(grep -c '^PASS ' "$out")
fail=$(grep -c '^FAIL ' "$out")
skip=$(grep -c '^SKIP ' "$out")
[ "$skip" -gt 0 ] && echo "($skip skipped)"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
