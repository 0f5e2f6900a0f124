#!/bin/sh
# test_security.sh - bvhoptd against hostile input (security.py): the bearer
# token on every route but /healthz (no token, wrong, shorter, longer,
# other scheme, in the query: 401, nothing created), opaque validated ids
# (traversal, SQL, NUL, wrong kind: 404 / 400), oversized and malformed HTTP
# (431 / 400 / 414, each a JSON error), deep JSON nesting, numbers out of range, NaN /
# Infinity, duplicate keys and query parameters, NUL and control bytes
# (4xx), answers that stay valid UTF-8, and the loopback bind by default with
# its start-up line. Plus static checks of the server sources: the token is
# compared in constant time, SQL text is never built at run time, ids from
# the URL are validated before use.
echo "CASES 24" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
. "$(dirname "$0")/lib.sh"
need_tools server_security
"$PY" -c 'import yaml' 2>/dev/null || { skip server_security "python3-yaml not installed"; exit 0; }

"$PY" "$ROOT/tests/server/security.py" "$BVHOPTD" "$T/sec" "$ROOT/schema/openapi.yaml"
rc=$?
[ $rc -eq 0 ] || fail security_script "security.py exited with status $rc"

S="$ROOT/server"
# the token check goes through util_ct_equal with the header's real length...
grep -q 'return util_ct_equal(h, n, tok, strlen(tok));' "$S/http.c" &&
    pass security_token_compare_constant_time ||
    fail security_token_compare_constant_time "auth_ok does not use util_ct_equal"
# ...which looks at every byte of the expected token and returns once, at the end
body=$(sed -n '/^int util_ct_equal/,/^}/p' "$S/util.c")
[ "$(echo "$body" | grep -c 'return')" -eq 1 ] && echo "$body" | grep -q 'for (size_t i = 0; i < expected_len; i++)' &&
    ! echo "$body" | grep -q 'break' && pass security_ct_equal_no_early_exit ||
    fail security_ct_equal_no_early_exit "$body"
# SQL is constant text with bound values: no formatting of SQL, no exec/prepare outside db.c;
# every statement call of db.h names its SQL on the line of the call (so the check sees it)
bad=$(grep -nE 'sqlite3_(mprintf|vmprintf|snprintf|str_appendf)' "$S"/*.c; grep -nE 'sqlite3_(exec|prepare)' "$S"/*.c | grep -v '^'"$S"'/db.c:'
      grep -nE '[^a-z_]db_(prep|bind|exec|row|int)\( *[a-z]*,? *$' "$S"/*.c)
args=$(grep -hoE '[^a-z_]db_(prep|bind|exec|row|int)\([a-z]*, [^,)]*' "$S"/*.c | sed 's/.*, //' | sort -u |
       grep -vE '^(SQL_[A-Z_]+|sql)$')
[ -z "$bad$args" ] && pass security_sql_constant || fail security_sql_constant "$bad $args"
# every use of the URL's {id} is the validity check, the lookup it guards, or an error message
# (routes_ui.c: a file name compared with the compiled-in names, ui_*_find)
bad=$(grep -n 'r->id' "$S"/routes*.c | grep -v "util_id_valid('[mjb]', r->id) ?" | grep -v "with id '%.64s'\",\( what,\)\? r->id" |
      grep -v "ui_[a-z]*_find(r->id)" | grep -v "with name '%.64s'\", what, r->id")
[ -z "$bad" ] && pass security_url_ids_validated_first || fail security_url_ids_validated_first "$bad"
[ "$FAILS" -eq 0 ]
