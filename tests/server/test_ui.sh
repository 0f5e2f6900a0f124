#!/bin/sh
# test_ui.sh - the dashboard in a real browser: headless Chromium driven by
# tests/ui/ui_test.py (python3-selenium, chromium-driver) against two daemons,
# one without a token (and a small upload cap, for the oversized-file case),
# one with --token. The mesh is ../shared/scenes/bunny.obj when present, else
# a generated sphere. Screenshots go to tests/ui/out/.
echo "CASES 77" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
. "$(dirname "$0")/lib.sh"
need_tools ui
for t in chromium chromedriver; do
    command -v $t >/dev/null 2>&1 || { skip ui "$t not installed (Debian: chromium chromium-driver)"; exit 0; }
done
"$PY" -c 'import selenium' 2>/dev/null || { skip ui "python3-selenium not installed"; exit 0; }

MESH="$ROOT/../shared/scenes/bunny.obj"
[ -f "$MESH" ] || { MESH="$T/sphere.obj"; mesh_obj "$MESH" 20000; }
cp "$ROOT/server/ui/icon.svg" "$T/not-a-mesh.svg"
"$PY" -c 'import sys
with open(sys.argv[1], "w") as f:
    f.write("v 0 0 0\n" * 700000)' "$T/too-big.obj"

srv_start plain --workers 2 --max-upload-bytes 4M --quiet || { fail ui "daemon did not start"; exit 1; }
U1=$U
srv_start token --workers 1 --token ui-secret-token --quiet || { fail ui "daemon did not start"; exit 1; }
U2=$U
mkdir -p "$ROOT/tests/ui/out"
"$PY" "$ROOT/tests/ui/ui_test.py" "$U1" "$U2" ui-secret-token "$MESH" "$T/not-a-mesh.svg" \
    "$T/too-big.obj" "$ROOT/tests/ui/out"
rc=$?
[ $rc -eq 0 ] || { echo "daemon logs:"; tail -n 5 "$T/plain.log" "$T/token.log"; }
exit 0
