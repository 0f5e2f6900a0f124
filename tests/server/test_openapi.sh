#!/bin/sh
# test_openapi.sh - schema/openapi.yaml declares, for every row of the route
# tables, every status its handler (and what it calls) and the HTTP layer can
# send, each 4xx/5xx with the error schema (openapi_statuses.py derives them
# from server/*.c; no daemon runs).
echo "CASES 7" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
if [ -x /usr/bin/python3 ]; then PY=/usr/bin/python3; else PY=python3; fi
"$PY" -c 'import yaml' 2>/dev/null || { echo "SKIP openapi: python3-yaml not installed"; exit 0; }
"$PY" "$ROOT/tests/server/openapi_statuses.py" "$ROOT/server" "$ROOT/schema/openapi.yaml"
