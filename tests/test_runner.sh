#!/bin/sh
# The test runner itself (tests/run.sh, what `make test` runs): scripts and
# binaries that break its rules must make it fail, and a good one must not.
# Each case runs the runner on one generated script or binary (RUN_SCRIPTS /
# RUN_BINS) and checks its exit status and its FAIL line.
echo "CASES 9" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
ROOT=$(cd "$(dirname "$0")/.." && pwd)

pass() { echo "PASS runner_$1"; }
fail() { echo "FAIL runner_$1: $2"; }

# runner SCRIPT_BODY: runs tests/run.sh on a script with that body; status in
# RC, output in $T/out.
runner() {
    printf '%s\n' "$1" > "$T/t.sh"
    (cd "$ROOT" && RUN_BINS="" RUN_SCRIPTS="$T/t.sh" sh tests/run.sh) > "$T/out" 2>&1
    RC=$?
}
# expect NAME WANT_RC PATTERN: the runner's status and a line of its output.
expect() {
    if [ "$RC" -eq "$2" ] && grep -q -- "$3" "$T/out"; then pass "$1"
    else fail "$1" "status $RC, output: $(tr '\n' '|' < "$T/out" | head -c 300)"; fi
}

runner 'echo "CASES 2"; echo "PASS a"; echo "PASS b"'
expect good_script_passes 0 "2 passed, 0 failed"

# a broken script: exits 1 and prints no FAIL line
runner 'echo "CASES 1"; echo "PASS a"; exit 1'
expect exit1_without_fail_line_fails 1 "FAIL .*t.sh: exited with status 1"

runner 'echo "CASES 3"; echo "PASS a"; echo "PASS b"'
expect shortfall_fails 1 "FAIL .*declared 3 cases, ran 2"

runner 'echo "CASES 1"; echo "PASS a"; echo "PASS b"'
expect too_many_cases_fail 1 "FAIL .*declared 1 cases, ran 2"

runner 'echo "PASS a"'
expect no_cases_line_fails 1 "FAIL .*no 'CASES N' line"

runner 'echo "CASES 4"; echo "SKIP all: tool missing"'
expect whole_skip_passes 0 "0 passed, 0 failed"

# a binary that dies by a signal half-way (the C harness prints CASES first)
printf '#!/bin/sh\necho "CASES 2"\necho "PASS one"\nkill -SEGV $$\n' > "$T/test_crash"
chmod +x "$T/test_crash"
(cd "$ROOT" && RUN_BINS="$T/test_crash" RUN_SCRIPTS="" sh tests/run.sh) > "$T/out" 2>&1
RC=$?
expect crashed_binary_fails 1 "FAIL test_crash: exited with status 139"

# a real harness binary declares what it runs (one case selected: CASES 1)
B="$ROOT/${BUILD:-build}/tests/test_params"
case "${BUILD:-build}" in /*) B="$BUILD/tests/test_params" ;; esac
if [ -x "$B" ]; then
    "$B" params_writer > "$T/out" 2>&1
    RC=$?
    expect harness_prints_cases 0 "^CASES 1$"
else
    echo "SKIP runner_harness_prints_cases: $B not built"
fi

# make test is this runner, its status unmasked
if grep -q '^	@BUILD=$(BUILD) sh tests/run.sh$' "$ROOT/Makefile"; then pass make_test_is_the_runner
else fail make_test_is_the_runner "the Makefile's test recipe is not 'sh tests/run.sh'"; fi
