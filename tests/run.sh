#!/bin/sh
# Runs every unit-test binary in $BUILD/tests and every tests/cli_*.sh script,
# then prints one summary line "N passed, N failed".
BUILD=${BUILD:-build}
export BUILD
out=$(mktemp)
trap 'rm -f "$out"' EXIT
status=0
for t in "$BUILD"/tests/test_*; do
    [ -x "$t" ] || continue
    case "$t" in *.o|*.d) continue ;; esac
    name=$(basename "$t")
    echo "== $name"
    timeout 600 "$t" > "$out.one" 2>"$out.err"; rc=$?
    cat "$out.one"
    cat "$out.one" >> "$out"
    if [ $rc -ne 0 ] && ! grep -q '^FAIL' "$out.one"; then
        echo "FAIL $name: exited with status $rc"; echo "FAIL $name: exit $rc" >> "$out"
        tail -20 "$out.err"
    elif [ $rc -ne 0 ]; then
        tail -20 "$out.err"
    fi
    rm -f "$out.one" "$out.err"
done
for s in tests/cli_*.sh tests/server/test_*.sh; do
    [ -f "$s" ] || continue
    echo "== $s"
    timeout 600 sh "$s" > "$out.one" 2>&1; rc=$?
    cat "$out.one"
    [ $rc -eq 124 ] && echo "FAIL $s: timed out after 600 s" | tee -a "$out"
    grep -E '^(PASS|FAIL|SKIP) ' "$out.one" >> "$out"
    rm -f "$out.one"
done
pass=$(grep -c '^PASS ' "$out")
fail=$(grep -c '^FAIL ' "$out")
skip=$(grep -c '^SKIP ' "$out")
[ "$skip" -gt 0 ] && echo "($skip skipped)"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
