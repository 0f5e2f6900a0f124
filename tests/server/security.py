#!/usr/bin/env python3
"""security.py - hostile requests against bvhoptd (test_security.sh).

usage: security.py BVHOPTD WORKDIR OPENAPI_YAML

  - with --token: every route of schema/openapi.yaml (and HEAD, unknown
    routes, every method) answers 401 + WWW-Authenticate without the token,
    with a wrong one (shorter, longer, same length, other scheme, in the
    query, empty) - except GET /healthz - and creates nothing; with the token
    no route answers 401;
  - ids: malformed, traversal, SQL, NUL-suffixed, wrong-kind ids -> 404 /
    400 JSON errors, never another object;
  - oversized and malformed HTTP: huge header, many headers, huge URL,
    header without colon, bad Content-Length, bad chunk size -> 4xx (431 /
    400 / 414 / 404), the daemon answers the next request;
  - JSON: deep nesting, numbers out of range, NaN / Infinity, duplicate keys
    (top level, nested, multipart params), duplicate query parameters -> 4xx
    with the error code and field;
  - the bind address: --listen :0 binds 127.0.0.1 and the start line says
    "loopback only"; a non-loopback bind says so and warns when there is no
    token; without --listen the daemon binds 127.0.0.1:8080 (checked in a
    fresh network namespace when unshare(1) may create one)."""
import json
import os
import shutil
import subprocess
import sys
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import faultlib as F  # noqa: E402

TOKEN = "s3cret-T0ken"


def routes(openapi, public=False):
    """(METHOD, path) of every operation; public=True: only those declared
    without auth (`security: [{}]`), else only those that need the token."""
    import yaml
    d = yaml.safe_load(open(openapi))
    out = []
    for path, ops in d["paths"].items():
        for m in ops:
            if m in ("get", "post", "delete", "put", "patch"):
                if (ops[m].get("security") == [{}]) == public:
                    out.append((m.upper(), path))
    return out


def auth_tests(exe, work, openapi):
    dmn = F.Daemon(exe, os.path.join(work, "auth"), os.path.join(work, "auth.log"),
                   ["--workers", "1", "--token", TOKEN])
    if not F.check("security_auth_start", dmn.start(), "daemon did not start"):
        return
    port = dmn.port
    ok_h = {"Authorization": "Bearer " + TOKEN}
    mesh = F.sphere_obj(300, "auth")
    r = F.request(port, "POST", "/v1/meshes", mesh, dict(ok_h, **{"Content-Type": "model/obj"}))
    mid = r.json()["id"]
    r = F.request(port, "POST", "/v1/jobs",
                  json.dumps({"mesh_id": mid, "termination": {"max_iterations": 3},
                              "render": {"width": 16, "height": 16, "repeats": 1,
                                         "heatmap": True}}).encode(),
                  dict(ok_h, **{"Content-Type": "application/json"}))
    jid = r.json()["id"]
    t0 = time.time()
    while time.time() - t0 < 30:
        if F.request(port, "GET", "/v1/jobs/" + jid, headers=ok_h).json()["status"] == "done":
            break
        time.sleep(0.05)
    wrong = [None, "", "Bearer", "Bearer ", "Bearer " + TOKEN[:-1], "Bearer " + TOKEN + "x",
             "Bearer " + TOKEN[:-1] + chr(ord(TOKEN[-1]) + 1), "Basic " + TOKEN,
             "Token " + TOKEN, TOKEN, "Bearer " + TOKEN.upper(), "Bearer  " + TOKEN + " junk"]
    bodies = {("POST", "/v1/meshes"): (mesh, "model/obj"),
              ("POST", "/v1/jobs"): (json.dumps({"mesh_id": mid}).encode(), "application/json")}
    cases = routes(openapi) + [("HEAD", "/metrics"), ("HEAD", "/v1/jobs/{id}"),
                               ("GET", "/v1/nothing"), ("PUT", "/v1/meshes"),
                               ("PATCH", "/v1/jobs/{id}"), ("GET", "/healthz/")]
    n = 0
    bad = []
    for method, path in cases:
        p = path.replace("{id}", mid if path.startswith("/v1/meshes") else jid)
        for w in wrong:
            h = {} if w is None else {"Authorization": w}
            body, ctype = bodies.get((method, path), (None, None))
            if ctype:
                h["Content-Type"] = ctype
            if p == "/healthz":
                continue
            r = F.try_request(port, method, p + ("?token=" + TOKEN if w is None else ""),
                              body, h)
            n += 1
            if r is None or r.status != 401 or \
                    "Bearer" not in (r.header("WWW-Authenticate") or "") or \
                    (method != "HEAD" and (r.json() or {}).get("error", {}).get("code")
                     != "unauthorized"):
                bad.append("%s %s with %r: %s" % (method, p, w, r.status if r else "no answer"))
    F.check("security_token_required_everywhere", not bad,
            "%d of %d: %s" % (len(bad), n, bad[:4]))
    r = F.request(port, "GET", "/healthz")
    F.check("security_healthz_open", r.status == 200, r.status)
    pub = [(m, p) for m, p in routes(openapi, public=True) if p != "/healthz"]
    st = [F.request(port, m, p.replace("{id}", "app.js")).status for m, p in pub]
    F.check("security_dashboard_files_public", pub and st == [200] * len(pub), list(zip(pub, st)))
    # nothing was created or deleted by the refused requests
    meshes = F.request(port, "GET", "/v1/meshes", headers=ok_h).json()["meshes"]
    jobs = F.request(port, "GET", "/v1/jobs", headers=ok_h).json()["jobs"]
    F.check("security_refused_changed_nothing",
            [m["id"] for m in meshes] == [mid] and [j["id"] for j in jobs] == [jid] and
            jobs[0]["status"] == "done", "%d meshes, jobs %s" %
            (len(meshes), [(j["id"], j["status"]) for j in jobs]))
    # with the token (scheme in any case) no route says 401
    bad = []
    for method, path in routes(openapi):
        p = path.replace("{id}", mid if path.startswith("/v1/meshes") else jid)
        if method in ("DELETE", "POST"):
            continue  # exercised by the other tests; here only reads
        for scheme in ("Bearer", "bearer", "BEARER"):
            r = F.request(port, method, p, headers={"Authorization": scheme + " " + TOKEN})
            if r.status == 401:
                bad.append("%s %s (%s)" % (method, p, scheme))
    F.check("security_token_accepted", not bad, bad)
    print("# auth: %d refused requests over %d routes and %d wrong credentials" %
          (n, len(cases), len(wrong)), flush=True)
    rc = dmn.stop()
    F.check("security_auth_exit0", rc == 0, "exit status %s" % rc)


def input_tests(exe, work):
    dmn = F.Daemon(exe, os.path.join(work, "input"), os.path.join(work, "input.log"),
                   ["--workers", "1"])
    if not F.check("security_input_start", dmn.start(), "daemon did not start"):
        return
    port = dmn.port
    r = F.request(port, "POST", "/v1/meshes", F.sphere_obj(300, "ids"),
                  {"Content-Type": "model/obj"})
    mid = r.json()["id"]
    r = F.request(port, "POST", "/v1/jobs", json.dumps(
        {"mesh_id": mid, "termination": {"max_iterations": 2}}).encode(),
        {"Content-Type": "application/json"})
    jid = r.json()["id"]
    F.wait_jobs_final(port, [jid], 60)
    kept = ["/v1/meshes/" + mid, "/v1/jobs/" + jid + "/bvh", "/v1/jobs/" + jid + "/history"]
    before = [F.request(port, "GET", p).body for p in kept]
    total = 0

    def alive():
        r = F.try_request(port, "GET", "/healthz")
        return r is not None and r.status == 200

    # ---- ids
    bad_ids = [jid.upper(), jid[:-1], jid + "a", jid + "%00", jid + "%00x", jid + "%2f",
               "j_" + "1" * 20, "j_" + "a" * 19 + "%20", "..%2f..%2fetc%2fpasswd",
               "%2e%2e", "j_aaaa'%20OR%20'1'%3D'1", "j_%27%3B%20DROP%20TABLE%20jobs%3B--",
               mid, "j_" + "%C3%A9" * 10, "j_" + "a" * 5000,
               "j_*", "%25", "j_aaaaaaaaaaaaaaaaaaa%0a"]
    bad = []
    for i in bad_ids:
        for suffix in ("", "/history", "/bvh", "/render", "/image.png"):
            r = F.try_request(port, "GET", "/v1/jobs/" + i + suffix)
            total += 1
            d = r.json() if r else None
            if r is None or r.status != 404 or not isinstance(d, dict) or list(d) != ["error"]:
                bad.append("%s%s: %s" % (i[:40], suffix, r.status if r else "no answer"))
        r = F.try_request(port, "DELETE", "/v1/jobs/" + i)
        total += 1
        if r is None or r.status not in (404, 405):
            bad.append("DELETE %s: %s" % (i[:40], r.status if r else None))
    for i in (jid, mid[:-1], mid + "%00", "m_%27%20OR%201%3D1--"):
        r = F.try_request(port, "GET", "/v1/meshes/" + i)
        total += 1
        if r is None or r.status != 404:
            bad.append("mesh %s: %s" % (i[:30], r.status if r else None))
    for q in ("after=%s%%00" % jid, "after=j_%27%20OR%201%3D1", "mesh_id=%s%%00" % mid,
              "mesh_id=m_'--", "status=done'--", "after=" + mid):
        r = F.try_request(port, "GET", "/v1/jobs?" + q)
        total += 1
        if r is None or r.status != 400:
            bad.append("?%s: %s" % (q, r.status if r else None))
    r = F.request(port, "GET", "/v1/jobs/" + jid)
    F.check("security_ids_validated", not bad and r.status == 200 and alive(), bad[:5])

    # ---- malformed / oversized HTTP
    cases = [
        ("huge_header", b"GET /healthz HTTP/1.1\r\nHost: t\r\nX-Big: " + b"a" * 300000 +
         b"\r\n\r\n", (431,)),
        ("many_headers", b"GET /healthz HTTP/1.1\r\nHost: t\r\n" + b"X-A: b\r\n" * 30000 +
         b"\r\n", (431,)),
        ("huge_url", b"GET /v1/jobs/" + b"a" * 200000 + b" HTTP/1.1\r\nHost: t\r\n\r\n",
         (414, 431)),
        ("long_id_url", b"GET /v1/jobs/" + b"a" * 60000 + b" HTTP/1.1\r\nHost: t\r\n"
         b"Connection: close\r\n\r\n", (404,)),
        ("huge_query", b"GET /v1/jobs?status=" + b"q" * 200000 + b" HTTP/1.1\r\nHost: t\r\n\r\n",
         (414, 431)),
        ("header_no_colon", b"GET /healthz HTTP/1.1\r\nHost: t\r\nNoColonHere\r\n\r\n", (400,)),
        ("bad_content_length", b"POST /v1/jobs HTTP/1.1\r\nHost: t\r\nContent-Length: 12x\r\n"
         b"\r\n{}", (400,)),
        ("huge_content_length", b"POST /v1/jobs HTTP/1.1\r\nHost: t\r\nContent-Type: "
         b"application/json\r\nContent-Length: 99999999999999999999999\r\n\r\n{}", (400, 413)),
        ("bad_chunk", b"POST /v1/jobs HTTP/1.1\r\nHost: t\r\nContent-Type: application/json"
         b"\r\nTransfer-Encoding: chunked\r\n\r\nzz\r\n{}\r\n0\r\n\r\n", (400,)),
        ("http_version", b"GET /healthz HTTP/7.0\r\nHost: t\r\n\r\n", (505, 400)),
        ("garbage", b"\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03" + bytes(range(256)) +
         b"\r\n\r\n", (400, None)),  # a TLS hello: 400 or closed
        ("bad_method", b"BREW /v1/meshes HTTP/1.1\r\nHost: t\r\nConnection: close\r\n\r\n",
         (405,)),
    ]
    bad = []
    for name, raw, want in cases:
        for _ in range(3):  # libmicrohttpd's own HTML answer when the connection is not certain
            st, out = F.raw_exchange(port, raw, timeout=10)
            if st is None or b"\r\nContent-Type: " in out.split(b"\r\n\r\n")[0]:
                break
        total += 1
        if st not in want:
            bad.append("%s: %s %r" % (name, st, out[:60]))
        elif st is not None and b"\r\nContent-Type: application/json\r\n" not in \
                out.split(b"\r\n\r\n")[0] + b"\r\n":
            bad.append("%s: %s without a JSON error: %r" % (name, st, out[:80]))
        if not alive():
            bad.append("no answer after " + name)
    F.check("security_malformed_http_4xx", not bad, bad)

    # ---- JSON bodies
    J = {"Content-Type": "application/json"}

    def job(text):
        return F.try_request(port, "POST", "/v1/jobs", text.encode() if isinstance(text, str)
                             else text, J)

    def expect(name, text, status, code, field=None):
        nonlocal total
        total += 1
        r = job(text)
        d = r.json() if r else None
        e = (d or {}).get("error", {}) if isinstance(d, dict) else {}
        ok = r is not None and r.status == status and e.get("code") == code and \
            (field is None or e.get("field") == field)
        return ok or "%s: %s %s (want %d %s %s)" % (name, r.status if r else None,
                                                    r.body[:150] if r else b"", status, code,
                                                    field)

    m = '"mesh_id": "%s"' % mid
    checks = [
        ("nest_array_100k", '{%s, "render": %s%s}' % (m, "[" * 100000, "]" * 100000), 400,
         "invalid_json", None),
        ("nest_object_5000", '{%s, "x": %s1%s}' % (m, '{"a":' * 5000, "}" * 5000), 400,
         "invalid_json", None),
        ("nest_object_500", '{%s, "x": %s1%s}' % (m, '{"a":' * 500, "}" * 500), 422,
         "unknown_field", "x"),
        ("nest_known_500", '{%s, "optimizer": %s1%s}' % (m, '{"method":' * 500, "}" * 500), 422,
         "invalid_type", "optimizer.method"),
        ("seed_negative", '{%s, "seed": -1}' % m, 422, "out_of_range", "seed"),
        ("seed_2p53", '{%s, "seed": 9007199254740992}' % m, 422, "out_of_range", "seed"),
        ("seed_1e400", '{%s, "seed": 1e400}' % m, 422, "invalid_type", "seed"),
        ("seed_fraction", '{%s, "seed": 1.5}' % m, 422, "invalid_type", "seed"),
        ("threads_zero", '{%s, "threads": 0}' % m, 422, "out_of_range", "threads"),
        ("threads_huge", '{%s, "threads": 1e12}' % m, 422, "out_of_range", "threads"),
        ("batch_over", '{%s, "optimizer": {"batch": 1.0000001}}' % m, 422, "out_of_range",
         "optimizer.batch"),
        ("batch_underflow", '{%s, "optimizer": {"batch": 1e-400}}' % m, 422, "out_of_range",
         "optimizer.batch"),
        ("ct_overflow", '{%s, "cost_model": {"ct": 1e999}}' % m, 422, "out_of_range",
         "cost_model.ct"),
        ("ct_negative", '{%s, "cost_model": {"ct": -1}}' % m, 422, "out_of_range",
         "cost_model.ct"),
        ("iterations_negative", '{%s, "termination": {"max_iterations": -5}}' % m, 422,
         "out_of_range", "termination.max_iterations"),
        ("iterations_1e300", '{%s, "termination": {"max_iterations": 1e300}}' % m, 422,
         "out_of_range", "termination.max_iterations"),
        ("width_huge", '{%s, "render": {"width": 1e9}}' % m, 422, "out_of_range",
         "render.width"),
        ("eye_huge", '{%s, "render": {"eye": [1e300, 0, 0]}}' % m, 422, "out_of_range",
         "render.eye"),
        ("window_zero", '{%s, "termination": {"converge": {"window": 0}}}' % m, 422,
         "out_of_range", "termination.converge.window"),
        ("nan", '{%s, "seed": NaN}' % m, 400, "invalid_json", None),
        ("nan_lower", '{%s, "seed": nan}' % m, 400, "invalid_json", None),
        ("infinity", '{%s, "cost_model": {"ct": Infinity}}' % m, 400, "invalid_json", None),
        ("minus_infinity", '{%s, "cost_model": {"ct": -Infinity}}' % m, 400, "invalid_json",
         None),
        ("inf", '{%s, "cost_model": {"ct": inf}}' % m, 400, "invalid_json", None),
        ("nan_string", '{%s, "seed": "NaN"}' % m, 422, "invalid_type", "seed"),
        ("dup_top", '{%s, "seed": 1, "seed": 1}' % m, 422, "duplicate_field", "seed"),
        ("dup_mesh_id", '{%s, %s}' % (m, m), 422, "duplicate_field", "mesh_id"),
        ("dup_nested", '{%s, "optimizer": {"method": "insertion", "method": "rotation"}}' % m,
         422, "duplicate_field", "optimizer.method"),
        ("dup_deep", '{%s, "termination": {"converge": {"window": 5, "window": 6}}}' % m, 422,
         "duplicate_field", "termination.converge.window"),
        ("dup_render", '{%s, "render": {"width": 16, "height": 16, "width": 32}}' % m, 422,
         "duplicate_field", "render.width"),
        ("dup_object", '{%s, "render": {}, "render": {}}' % m, 422, "duplicate_field",
         "render"),
        ("case_variant", '{%s, "Seed": 1}' % m, 422, "unknown_field", "Seed"),
        ("nul_in_key", '{%s, "seed\\u0000x": 1}' % m, 400, "invalid_json", None),
        ("nul_in_id", '{"mesh_id": "%s\\u0000junk"}' % mid, 400, "invalid_json", None),
        ("nul_in_value", '{%s, "builder": "sah_binned\\u0000x"}' % m, 400, "invalid_json", None),
        ("raw_control_in_string", '{%s, "builder": "sah\x01binned"}' % m, 400, "invalid_json",
         None),
        ("control_between_tokens", '{%s,\x0b"seed": 1}' % m, 400, "invalid_json", None),
        ("raw_nul", b'{"mesh_id": "' + mid.encode() + b'"\x00, "seed": 1}', 400,
         "invalid_json", None),
        # (a UTF-8 byte order mark is skipped, as RFC 8259 permits: not tested)
        ("lone_surrogate", '{%s, "builder": "\\ud800"}' % m, 400, "invalid_json", None),
        ("bad_utf8", b'{"mesh_id": "' + mid.encode() + b'", "builder": "\xc3\x28"}', 422,
         "invalid_value", "builder"),
    ]
    bad = [x for x in (expect(*c) for c in checks) if x is not True]
    F.check("security_json_4xx", not bad and alive(), bad[:4])
    # request bytes echoed in answers stay valid UTF-8 (a file name, a path)
    b = "utfbnd"
    mp = ("--%s\r\nContent-Disposition: form-data; name=\"mesh\"; filename=\"" % b).encode() + \
        b"bad\xc3\x28\xff.obj\"\r\n\r\n" + F.sphere_obj(250, "utf") + ("\r\n--%s--\r\n" % b).encode()
    r = F.request(port, "POST", "/v1/meshes", mp, {"Content-Type": "multipart/form-data; boundary="
                                                   + b})
    lst = F.request(port, "GET", "/v1/meshes")
    r2 = F.request(port, "GET", "/v1/jobs/j_%C3%28%FF")
    total += 3
    try:
        names = [m["name"] for m in json.loads(lst.body.decode("utf-8"))["meshes"]]
        r2.body.decode("utf-8")
        ok = r.status == 201 and "bad?(?.obj" in names and r2.status == 404
    except (UnicodeDecodeError, ValueError) as ex:
        ok, names = False, repr(ex)
    F.check("security_answers_valid_utf8", ok, "%s %s %r" % (r.status, names, r2.body[:100]))
    # duplicates in a multipart body and in the query
    b = "dupbnd"
    mp = ("--%s\r\nContent-Disposition: form-data; name=\"params\"\r\n\r\n{\"seed\":1,\"seed\":2}"
          "\r\n--%s\r\nContent-Disposition: form-data; name=\"mesh\"; filename=\"m.obj\"\r\n\r\n"
          % (b, b)).encode() + F.sphere_obj(200, "dup") + ("\r\n--%s--\r\n" % b).encode()
    r = F.request(port, "POST", "/v1/jobs", mp, {"Content-Type": "multipart/form-data; boundary="
                                                 + b})
    total += 1
    F.check("security_dup_multipart_params", r.status == 422 and
            r.json()["error"]["code"] == "duplicate_field", "%d %s" % (r.status, r.body[:200]))
    bad = []
    for q in ("/v1/jobs?limit=1&limit=2", "/v1/jobs?status=done&status=queued",
              "/v1/meshes?after=%s&after=%s" % (mid, mid), "/v1/jobs/%s/history?since=1&since=2"
              % jid):
        r = F.request(port, "GET", q)
        total += 1
        if r.status != 400 or r.json()["error"]["code"] != "duplicate_parameter":
            bad.append("%s: %d" % (q, r.status))
    F.check("security_dup_query_400", not bad, bad)
    # the earlier results are served byte for byte as before
    F.check("security_results_unchanged", [F.request(port, "GET", p).body for p in kept] == before,
            "a result changed after the hostile requests")
    # nothing of it was stored
    jobs = F.request(port, "GET", "/v1/jobs").json()["jobs"]
    F.check("security_bad_input_stored_nothing", [j["id"] for j in jobs] == [jid],
            [j["id"] for j in jobs])
    print("# input: %d hostile requests" % total, flush=True)
    rc = dmn.stop()
    F.check("security_input_exit0", rc == 0, "exit status %s" % rc)


def listen_line(log):
    for line in open(log).read().splitlines()[::-1]:
        if " listening on " in line:
            return line
    return ""


def listen_tests(exe, work):
    dmn = F.Daemon(exe, os.path.join(work, "listen"), os.path.join(work, "listen.log"),
                   ["--workers", "1"])
    # --listen :0 (the daemon is started with 127.0.0.1:0 by Daemon; add :0 last)
    dmn.args += ["--listen", ":0"]
    ok = dmn.start()
    line = listen_line(dmn.log)
    tcp = open("/proc/net/tcp").read() if ok else ""
    bound = ok and (":%04X " % dmn.port) in tcp and ("0100007F:%04X" % dmn.port) in tcp
    F.check("security_listen_port_only_is_loopback", ok and bound and
            "127.0.0.1:%d (loopback only" % dmn.port in line, line)
    if ok:
        dmn.stop()
    dmn2 = F.Daemon(exe, os.path.join(work, "listen2"), os.path.join(work, "listen2.log"),
                    ["--workers", "1", "--listen", "0.0.0.0:0"])
    ok = dmn2.start()
    log = open(dmn2.log).read()
    F.check("security_listen_any_warns", ok and "NOT loopback" in log and
            "WARNING: listening beyond loopback without --token" in log, log[-300:])
    if ok:
        dmn2.stop()
    # the default: no --listen at all, in a fresh network namespace (port 8080 is free there)
    unshare = shutil.which("unshare")
    if not unshare or subprocess.run([unshare, "-n", "true"], capture_output=True).returncode:
        print("SKIP security_listen_default: cannot create a network namespace", flush=True)
        return
    data = os.path.join(work, "listen3")
    script = ("ip link set lo up 2>/dev/null || true; \"$0\" --data \"$1\" --workers 1 & p=$!; "
              "i=0; while [ $i -lt 100 ] && ! grep -q ' 0100007F:1F90 ' /proc/net/tcp; do "
              "sleep 0.05; i=$((i+1)); done; cat /proc/net/tcp > \"$1.tcp\"; kill -TERM $p; wait $p")
    r = subprocess.run([unshare, "-n", "sh", "-c", script, exe, data], capture_output=True,
                       text=True, timeout=60)
    tcp = open(data + ".tcp").read() if os.path.exists(data + ".tcp") else ""
    listening = [l.split()[1] for l in tcp.splitlines()[1:] if l.split()[3] == "0A"]
    F.check("security_listen_default_loopback",
            listening == ["0100007F:1F90"] and "127.0.0.1:8080 (loopback only" in r.stderr,
            "listening %s; %s" % (listening, r.stderr[-300:]))


def main():
    exe, work, openapi = sys.argv[1], sys.argv[2], sys.argv[3]
    os.makedirs(work, exist_ok=True)
    auth_tests(exe, work, openapi)
    input_tests(exe, work)
    listen_tests(exe, work)
    F.finish()


if __name__ == "__main__":
    main()
