#!/bin/sh
# Layering: client/ and server/ see only core's public headers. The Makefile
# compiles them against $BUILD/include, a copy of core/*.h without the
# *_internal.h ones; this checks that an internal header cannot be reached
# from there, that each core header client/ and server/ use stands alone there,
# and that no client or server source names an internal header.
echo "CASES 3" # every check below prints one PASS/FAIL/SKIP line (tests/run.sh)
BUILD=${BUILD:-build}
CC=${CC:-cc}
INC="$BUILD/include"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT

pass() { echo "PASS layering_$1"; }
fail() { echo "FAIL layering_$1: $2"; }

bad=$(grep -ln '#include "[a-z_]*_internal\.h"' client/*.c client/*.h server/*.c server/*.h 2>/dev/null)
[ -z "$bad" ] && pass no_internal_includes || fail no_internal_includes "$bad"

printf '#include "mesh_internal.h"\n' > "$T/x.c"
printf '#include "mesh.h"\n' > "$T/ok.c"
if ! "$CC" -std=c11 -fsyntax-only -I"$INC" "$T/ok.c" 2>/dev/null; then
    fail internal_unreachable "mesh.h does not compile against $INC (make builds it)"
elif "$CC" -std=c11 -fsyntax-only -I"$INC" "$T/x.c" 2>/dev/null; then
    fail internal_unreachable "mesh_internal.h compiles against $INC"
else
    pass internal_unreachable
fi

# the core headers client/ and server/ use compile on their own from $INC
bad=""
used=$(cat client/*.c client/*.h server/*.c server/*.h 2>/dev/null |
       sed -n 's/^#include "\([a-z0-9_]*\.h\)".*/\1/p' | sort -u)
for n in $used; do
    [ -f "core/$n" ] || continue
    printf '#include "%s"\n' "$n" > "$T/h.c"
    "$CC" -std=c11 -D_DEFAULT_SOURCE -D_GNU_SOURCE -fsyntax-only -I"$INC" "$T/h.c" 2>/dev/null ||
        bad="$bad $n"
done
[ -z "$bad" ] && pass used_headers_stand_alone || fail used_headers_stand_alone "$bad"
