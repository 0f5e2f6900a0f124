#!/usr/bin/env python3
"""openapi_statuses.py - every status a route can answer is declared in
schema/openapi.yaml (test_openapi.sh).

usage: openapi_statuses.py SERVER_DIR OPENAPI_YAML [--print]

The statuses are derived from the daemon's sources, not listed by hand:
  - the route tables: every `{"METHOD", "/pattern", "query", BODY_*, handler}`
    row in server/*.c;
  - a handler's statuses: the literal status of every answer and stored
    error in its body (http_error*, http_send*, set_error, store_seterr,
    seterr, ...) and, transitively, in every server function it calls;
  - what the HTTP layer adds before or around any handler (http.c,
    reqcheck.c, mhd_errors.c): 400 (framing, query parameters), 405 (another
    method on the same path), 500 (no answer produced, out of memory), 401 on
    every route but the public ones, and on routes with a body the statuses
    of the body readers (body_begin and what it calls) plus 503 (shutting
    down); libmicrohttpd's own answers (mhd_errors.c: 400, 413, 414, 431, 505)
    on every route.
A status passed through a variable is only allowed in the functions known to
forward a status found elsewhere (FORWARDERS); any other is a failure, so a
new kind of answer cannot hide from this test.

Prints one PASS / FAIL line per check (tests/run.sh)."""
import os
import re
import sys

sys.dont_write_bytecode = True

# calls whose second argument is the HTTP status of an answer or stored error
STATUS_CALLS = ("http_error", "http_error_extra", "http_error_retry", "http_send_json",
                "http_send", "set_error", "store_seterr", "seterr", "route_error_json")
# functions that forward a status decided elsewhere (a stored error, a
# recorded one, a helper's parameter): their variable statuses are fine
FORWARDERS = {"http_send", "http_send_json", "http_error", "http_error_extra",
              "http_error_retry", "send_set_error", "route_store_err", "set_error",
              "store_seterr", "seterr", "send_job", "send_jp_error"}
# statuses of the HTTP layer itself
LAYER_ALL = {400, 405, 500}
MHD_OWN = {400, 413, 414, 431, 505}
PUBLIC = {"/healthz", "/"}  # and /ui/... (ui_public_path)

FAILS = 0


def check(name, ok, why=""):
    global FAILS
    if ok:
        print("PASS " + name, flush=True)
    else:
        FAILS += 1
        print("FAIL %s: %s" % (name, str(why)[:1500]), flush=True)


def strip_comments(src):
    src = re.sub(r"/\*.*?\*/", lambda m: "\n" * m.group(0).count("\n"), src, flags=re.S)
    src = re.sub(r"//[^\n]*", "", src)
    return src


STATUS_PARAMS = {}  # function -> index of its parameter named status (filled by functions)
FUNCS = {}


def functions(server_dir):
    """{name: body} of every function defined in server/*.c (a definition
    starts at column 0 and its body ends at the first '}' at column 0, or it
    is one line: `void f(req_t *r) { ... }`)."""
    out = {}
    for fn in sorted(os.listdir(server_dir)):
        if not fn.endswith(".c"):
            continue
        src = strip_comments(open(os.path.join(server_dir, fn)).read())
        for m in re.finditer(r"^[A-Za-z_][\w \*]*?\b(\w+)\(([^;{]*?)\)\s*\n\{(.*?)\n\}", src,
                             re.S | re.M):
            out.setdefault(m.group(1), "")
            out[m.group(1)] += m.group(3)
            params = [p.strip() for p in m.group(2).split(",")]
            for i, p in enumerate(params):
                if re.search(r"\b(status)$", p):
                    STATUS_PARAMS[m.group(1)] = i
        for m in re.finditer(r"^[A-Za-z_][\w \*]*?\b(\w+)\(([^;{]*?)\)\s*\{([^\n]*)\}\s*$", src,
                             re.M):
            out.setdefault(m.group(1), "")
            out[m.group(1)] += m.group(3)
    return out


def call_args(body, name):
    """The argument lists (split at top-level commas) of every call of name."""
    out = []
    for m in re.finditer(r"\b%s\s*\(" % re.escape(name), body):
        i, depth, cur, args = m.end(), 1, "", []
        while i < len(body) and depth:
            ch = body[i]
            if ch in "([":
                depth += 1
            elif ch in ")]":
                depth -= 1
            if depth == 1 and ch == ",":
                args.append(cur.strip())
                cur = ""
            elif depth:
                cur += ch
            i += 1
        args.append(cur.strip())
        out.append(args)
    return out


def routes(server_dir):
    rows = []
    pat = re.compile(r'\{\s*"(GET|POST|DELETE|PUT|PATCH)",\s*"([^"]+)",\s*"([^"]*)",\s*'
                     r'(BODY_\w+),\s*(\w+)\s*\}')
    for fn in sorted(os.listdir(server_dir)):
        if fn.endswith(".c"):
            src = strip_comments(open(os.path.join(server_dir, fn)).read())
            rows += [m.groups() for m in pat.finditer(src)]
    return rows


def ternary_status(body):
    """The literals of `status = cond ? 200 : 202;` in body."""
    out = set()
    for m in re.finditer(r"\bstatus\s*=\s*[^;]*?\?\s*([1-5]\d\d)\s*:\s*([1-5]\d\d)\s*;", body):
        out.update((int(m.group(1)), int(m.group(2))))
    return out


def direct(body, name=None):
    """(literal statuses, non-literal status expressions) of a body (of
    function name)."""
    lits, var = set(), []
    for m in re.finditer(r"\b(%s)\(\s*[^,()]+,\s*([^,()]+)," % "|".join(STATUS_CALLS), body):
        arg = m.group(2).strip()
        if re.fullmatch(r"[1-5]\d\d", arg):
            lits.add(int(arg))
        else:
            var.append("%s(.., %s" % (m.group(1), arg))
    # a status stored in a struct the caller answers: e->status = 404, .status = 409
    for m in re.finditer(r"(?:->|\.)status\s*=\s*([1-5]\d\d)\b", body):
        lits.add(int(m.group(1)))
    # status = cond ? 200 : 202 - in a helper with a status parameter, that is
    # the status its callers get by passing 0 (see below)
    if name not in STATUS_PARAMS:
        lits |= ternary_status(body)
    # helpers with a parameter named status: send_job(r, id, 202, 1)
    for f, k in STATUS_PARAMS.items():
        for args in call_args(body, f):
            if k < len(args) and re.fullmatch(r"[1-5]\d\d", args[k]):
                lits.add(int(args[k]))
            elif k < len(args) and args[k] == "0" and f in FUNCS:
                lits |= ternary_status(FUNCS[f])
    # ternaries of literals: http_error(r, x ? 404 : 409, ...) -> both
    for m in re.finditer(r"\b(%s)\(\s*[^,()]+,\s*[^,]*?\?\s*([1-5]\d\d)\s*:\s*([1-5]\d\d)" %
                         "|".join(STATUS_CALLS), body):
        lits.update((int(m.group(2)), int(m.group(3))))
    var = [v for v in var if not re.search(r"\?\s*[1-5]\d\d\s*:\s*[1-5]\d\d", v)]
    return lits, var


MEMBERS = {}  # ops-table member -> functions assigned to it (.job_submit = sq_job_submit)


def members(server_dir, funcs):
    for fn in sorted(os.listdir(server_dir)):
        if fn.endswith(".c"):
            src = strip_comments(open(os.path.join(server_dir, fn)).read())
            for m in re.finditer(r"^\s*\.(\w+)\s*=\s*(\w+),?\s*$", src, re.M):
                if m.group(2) in funcs:
                    MEMBERS.setdefault(m.group(1), set()).add(m.group(2))


def closure(funcs, start):
    seen, todo, st = set(), [start], set()
    while todo:
        f = todo.pop()
        if f in seen or f not in funcs:
            continue
        seen.add(f)
        lits, _ = direct(funcs[f], f)
        st |= lits
        for callee in set(re.findall(r"\b(\w+)\s*\(", funcs[f])):
            if callee in funcs and callee not in seen:
                todo.append(callee)
        # calls through an operations table: r->s->st->job_submit(...)
        for mem in set(re.findall(r"->(\w+)\s*\(", funcs[f])):
            todo.extend(MEMBERS.get(mem, ()))
        # functions referenced as values (callbacks handed to the store, a streamer)
        for ref in set(re.findall(r"[,(]\s*&?(\w+)\s*[,)]", funcs[f])):
            if ref in funcs and ref not in seen:
                todo.append(ref)
    return st, seen


def compare(spec, rows, funcs, body_st, show):
    """(statuses missing from the spec, operations missing, declared count)."""
    missing, undeclared_ops = [], []
    ndecl = 0
    for method, pattern, query, body, handler in rows:
        st, _ = closure(funcs, handler)
        st |= LAYER_ALL | MHD_OWN
        if pattern not in PUBLIC and not pattern.startswith("/ui/"):
            st.add(401)
        if body != "BODY_NONE":
            st |= body_st | {503}
        op = (spec.get("paths", {}).get(pattern) or {}).get(method.lower())
        if op is None:
            undeclared_ops.append("%s %s" % (method, pattern))
            continue
        declared = set(int(k) for k in op.get("responses", {}) if str(k).isdigit())
        ndecl += len(declared)
        lack = sorted(st - declared)
        if show:
            print("# %-6s %-28s %s" % (method, pattern, " ".join(map(str, sorted(st)))))
        if lack:
            missing.append("%s %s lacks %s" % (method, pattern, lack))
        for code, resp in op.get("responses", {}).items():
            if str(code).isdigit() and int(code) >= 400:
                r = resp
                if "$ref" in r:
                    r = spec["components"]["responses"][r["$ref"].split("/")[-1]]
                ref = ((r.get("content") or {}).get("application/json") or {}).get("schema", {})
                if ref.get("$ref") != "./error.schema.json":
                    missing.append("%s %s %s: no application/json error.schema.json" %
                                   (method, pattern, code))
    return missing, undeclared_ops, ndecl


def main():
    server_dir, openapi = sys.argv[1], sys.argv[2]
    show = "--print" in sys.argv
    import yaml
    spec = yaml.safe_load(open(openapi))
    funcs = functions(server_dir)
    FUNCS.update(funcs)
    rows = routes(server_dir)
    members(server_dir, funcs)
    check("openapi_route_table_found", len(rows) >= 10 and all(r[4] in funcs for r in rows),
          "%d rows; handlers not found: %s" % (len(rows), [r[4] for r in rows if r[4] not in funcs]))

    # every non-literal status is a forwarding one
    bad = []
    for name, body in funcs.items():
        _, var = direct(body, name)
        if var and name not in FORWARDERS:
            bad.append("%s: %s" % (name, var[:3]))
    check("openapi_statuses_all_literal", not bad, bad)

    # the layer: http.c's own statuses must be classified here
    body_st, _ = closure(funcs, "body_begin")
    for f in ("body_feed", "body_end", "post_iter", "upload_state_error"):
        body_st |= closure(funcs, f)[0]
    http_src = strip_comments(open(os.path.join(server_dir, "http.c")).read())
    layer_lits = set(int(x) for x in re.findall(
        r"\b(?:set_error|http_error|http_error_retry|http_send)\(\s*r,\s*([1-5]\d\d)", http_src))
    known = LAYER_ALL | {401, 404, 503} | body_st
    check("openapi_layer_statuses_classified", layer_lits <= known,
          "http.c answers %s, not classified in openapi_statuses.py" %
          sorted(layer_lits - known))
    mhd_src = strip_comments(open(os.path.join(server_dir, "mhd_errors.c")).read())
    mhd_cases = set(int(x) for x in re.findall(r"case ([1-5]\d\d):",
                                               mhd_src.split("static const char *reason")[1]
                                               .split("\n}")[0]))
    check("openapi_mhd_statuses_known", mhd_cases == MHD_OWN,
          "mhd_errors.c reason() knows %s, expected %s" % (sorted(mhd_cases), sorted(MHD_OWN)))

    missing, undeclared_ops, ndecl = compare(spec, rows, funcs, body_st, show)
    check("openapi_every_route_declared", not undeclared_ops, undeclared_ops)
    check("openapi_every_status_declared", not missing, "; ".join(missing))
    # the check can fail: the spec without one derived status of each route is caught
    import copy
    caught = 0
    for method, pattern, _q, _b, _h in rows:
        m2 = copy.deepcopy(spec)
        op = m2["paths"][pattern][method.lower()]
        drop = max(int(k) for k in op["responses"] if str(k).isdigit())
        del op["responses"][drop if drop in op["responses"] else str(drop)]
        caught += bool(compare(m2, rows, funcs, body_st, False)[0])
    check("openapi_check_catches_a_missing_status", caught == len(rows),
          "%d of %d mutated specs caught" % (caught, len(rows)))
    print("# %d routes, %d declared statuses" % (len(rows), ndecl), flush=True)
    sys.exit(1 if FAILS else 0)


if __name__ == "__main__":
    main()
