#!/bin/sh
# test_http_strict.sh - HTTP conformance (strict.py): one Host, one
# Content-Length, no Transfer-Encoding beside it, no whitespace before a
# colon, no NUL or control bytes in the request head, libmicrohttpd's own
# refusals (400 / 413 / 414 / 431 / 505) as one well-formed JSON answer,
# %2F never a path separator, case-sensitive enums, JSON only as
# application/json, known query parameters without a value 400; then the
# daemon still answers and serves the earlier results byte for byte.
echo "CASES 70" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
. "$(dirname "$0")/lib.sh"
need_tools server_http_strict
"$PY" "$ROOT/tests/server/strict.py" "$BVHOPTD" "$T/strict"
