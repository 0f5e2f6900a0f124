#!/usr/bin/env python3
"""strict.py - HTTP conformance of bvhoptd (test_http_strict.sh): request
framing (Host, Content-Length, Transfer-Encoding, header names, NUL and
control bytes; raw sockets, rawhttp.py), libmicrohttpd's own refusals
answered as well-formed JSON, routing on the raw path (%2F), case-sensitive
enums, JSON bodies only as application/json, query parameters without a
value, the token with trailing whitespace. Every bad input must get a 4xx
(or 5xx from the HTTP layer) with a JSON error and Content-Type, in a
well-formed message; afterwards the daemon answers /healthz and serves the
earlier results byte for byte.

usage: strict.py BVHOPTD WORKDIR"""
import json
import os
import re
import sys
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import faultlib as F  # noqa: E402
import rawhttp as H  # noqa: E402

TOKEN = "strict-T0ken"
AUTH = ("Authorization", "Bearer " + TOKEN)
BAD = 0  # bad inputs sent


def main():
    global BAD
    exe, work = sys.argv[1], sys.argv[2]
    os.makedirs(work, exist_ok=True)
    dmn = F.Daemon(exe, os.path.join(work, "d"), os.path.join(work, "d.log"),
                   ["--workers", "1", "--token", TOKEN])
    if not F.check("strict_start", dmn.start(), "daemon did not start"):
        F.finish()
    port = dmn.port
    ok_h = {"Authorization": "Bearer " + TOKEN}
    J = dict(ok_h, **{"Content-Type": "application/json"})
    r = F.request(port, "POST", "/v1/meshes", F.sphere_obj(300, "strict"),
                  dict(ok_h, **{"Content-Type": "model/obj"}))
    mid = r.json()["id"]
    r = F.request(port, "POST", "/v1/jobs", json.dumps(
        {"mesh_id": mid, "termination": {"max_iterations": 3},
         "render": {"width": 16, "height": 16, "repeats": 1}}).encode(), J)
    jid = r.json()["id"]
    t0 = time.time()  # (F.wait_jobs_final polls without the token)
    while time.time() - t0 < 60 and F.request(port, "GET", "/v1/jobs/" + jid, headers=ok_h).json()[
            "status"] not in ("done", "failed", "cancelled", "interrupted"):
        time.sleep(0.05)
    before = {p: F.request(port, "GET", p, headers=ok_h).body
              for p in ("/v1/meshes/" + mid, "/v1/jobs/" + jid + "/bvh",
                        "/v1/jobs/" + jid + "/history", "/v1/jobs/" + jid + "/render")}

    not_json = []  # bad inputs whose answer was not a well-formed JSON error

    mhd_sent = [0]  # requests libmicrohttpd refuses itself (counted in /metrics)

    def raw(name, data, status, code=None, field=None, close=True, mhd=False):
        """Sends one bad request; checks status, error code/field, a JSON
        error in a well-formed message and (close) Connection: close. mhd:
        libmicrohttpd refuses it itself; its HTML answer is left alone when
        the connection cannot be told for certain (another connection of
        the same pool thread still open - server/README.md), so an HTML
        answer is tried again, up to 3 times."""
        global BAD
        BAD += 1
        for _ in range(3 if mhd else 1):
            a = H.exchange(port, data)
            mhd_sent[0] += mhd
            if a.json_error_ok() or a.header("Content-Type") or a.status is None:
                break
        why = []
        if a.status != status:
            why.append("status %s, want %s" % (a.status, status))
        if not a.json_error_ok():
            why.append("not a well-formed JSON error")
            not_json.append(name)
        e = a.error() or (None, None)
        if code and (e[0] != code or (field is not None and e[1] != field)):
            why.append("error %s, want %s" % (a.error(), (code, field)))
        if close and (a.header("Connection") or "").lower() != "close":
            why.append("no Connection: close")
        return F.check("strict_" + name, not why, "%s: %r" % ("; ".join(why), a))

    R = H.request
    M = mid.encode()
    # ---- Host (RFC 9112 §3.2)
    raw("host_missing", R("GET", "/healthz", host=None), 400, "bad_request", "Host")
    raw("host_twice", R("GET", "/healthz", [("Host", "b")]), 400, "bad_request", "Host")
    raw("host_space", R("GET", "/healthz", host="a b"), 400, "bad_request", "Host")
    raw("host_control", R("GET", "/healthz", host="a\x01b"), 400, "bad_request", "Host")
    a = H.exchange(port, R("GET", "/healthz", host=None, version="HTTP/1.0"))
    F.check("strict_host_optional_http10", a.status == 200 and a.problem is None, repr(a))
    a = H.exchange(port, R("GET", "/healthz", host="[::1]:8080"))
    F.check("strict_host_ip_literal", a.status == 200, repr(a))
    # ---- header names and values (RFC 9112 §5.1, RFC 9110 §5.5)
    raw("space_before_colon", R("GET", "/healthz", [b"X-A : 1"]), 400, "bad_request", "X-A")
    raw("tab_before_colon", R("GET", "/healthz", [b"X-A\t: 1"]), 400, "bad_request", "X-A")
    raw("control_in_value", R("GET", "/healthz", [b"X-A: a\x01b"]), 400, "bad_request", "X-A")
    raw("del_in_value", R("GET", "/healthz", [b"X-A: a\x7fb"]), 400, "bad_request", "X-A")
    raw("nul_in_value", R("GET", "/healthz", [b"X-A: a\x00b"]), 400, "bad_request", "X-A")
    raw("bad_name_char", R("GET", "/healthz", [b"X(A): 1"]), 400, "bad_request", "X(A)")
    raw("folded_value", R("GET", "/healthz", [b"X-A: 1\r\n 2"]), 400, "bad_request")
    # valid shapes stay accepted: bare LF line ends, whitespace around values, empty
    # values, tabs inside values, pipelined requests on one connection
    shapes = [b"GET /healthz HTTP/1.1\nHost: a\nX-A: 1\nConnection: close\n\n",
              b"GET /healthz HTTP/1.1\r\nHost: a  \r\nX-A: v \t \r\nX-B:   s\r\nX-E:\r\n"
              b"X-T: a\tb\r\nCookie: a=1; b=2\r\nConnection: close\r\n\r\n",
              b"GET /healthz HTTP/1.1\r\nHost: a\r\n\r\nGET /healthz HTTP/1.1\r\nHost: a\r\n"
              b"X-B: 2\r\n\r\nGET /healthz HTTP/1.1\r\nHost: a\r\nConnection: close\r\n\r\n"]
    got = [H.exchange(port, x).raw.count(b"HTTP/1.1 200 OK\r\n") for x in shapes]
    F.check("strict_valid_shapes_accepted", got == [1, 1, 3], got)
    # ---- Content-Length and Transfer-Encoding (RFC 9112 §6.3): never two lengths
    body = json.dumps({"mesh_id": mid}).encode()
    raw("two_lengths_long_first", R("POST", "/v1/jobs", [AUTH, ("Content-Type", "application/json"),
        ("Content-Length", str(len(body))), ("Content-Length", "5")], body), 400, "bad_request",
        "Content-Length")
    raw("two_lengths_short_first", R("POST", "/v1/jobs", [AUTH, ("Content-Type", "application/json"),
        ("Content-Length", "5"), ("Content-Length", str(len(body)))], body), 400, "bad_request",
        "Content-Length")
    raw("two_equal_lengths", R("POST", "/v1/jobs", [AUTH, ("Content-Type", "application/json"),
        ("Content-Length", str(len(body))), ("Content-Length", str(len(body)))], body), 400,
        "bad_request", "Content-Length")
    raw("te_and_cl", R("POST", "/v1/jobs", [AUTH, ("Content-Type", "application/json"),
        ("Content-Length", "5"), ("Transfer-Encoding", "chunked")], b"0\r\n\r\n"), 400,
        "bad_request", "Transfer-Encoding")
    raw("te_gzip", R("POST", "/v1/jobs", [AUTH, ("Content-Type", "application/json"),
        ("Transfer-Encoding", "gzip, chunked")], b"0\r\n\r\n"), 400, "bad_request",
        "Transfer-Encoding")
    raw("te_twice", R("POST", "/v1/jobs", [AUTH, ("Content-Type", "application/json"),
        ("Transfer-Encoding", "chunked"), ("Transfer-Encoding", "chunked")], b"0\r\n\r\n"), 400,
        "bad_request", "Transfer-Encoding")
    # libmicrohttpd refuses these itself; the answer is still one JSON message
    for name, cl in (("cl_negative", "-1"), ("cl_letters", "abc"), ("cl_list", "66, 66"),
                     ("cl_plus", "+5")):
        raw(name, R("POST", "/v1/jobs", [AUTH, ("Content-Type", "application/json"),
            ("Content-Length", cl)], b"{}"), 400, "bad_request", "Content-Length", mhd=True)
    raw("cl_over_2p64", R("POST", "/v1/jobs", [AUTH, ("Content-Type", "application/json"),
        ("Content-Length", "9" * 25)], b"{}"), 413, "payload_too_large", "Content-Length",
        mhd=True)
    # ---- the request line and target
    raw("nul_in_path", R("GET", b"/v1/meshes/" + M + b"\x00junk", [AUTH]), 400, "bad_request",
        "path")
    raw("space_in_path", R("GET", b"/v1/meshes/" + M + b" junk", [AUTH]), 400, "bad_request",
        "path")
    raw("control_in_path", R("GET", b"/v1/meshes/" + M + b"\x01", [AUTH]), 400, "bad_request",
        "path")
    raw("high_byte_in_path", R("GET", b"/v1/meshes/" + M + b"\xc3\xa9", [AUTH]), 400,
        "bad_request", "path")
    raw("bad_escape", R("GET", "/v1/meshes/%zz", [AUTH]), 400, "bad_request", "path")
    raw("not_absolute", R("GET", "v1/meshes", [AUTH]), 400, "bad_request", "path")
    raw("http_2", R("GET", "/healthz", version="HTTP/2.0"), 505, "http_version_not_supported",
        mhd=True)
    raw("http_0_9", R("GET", "/healthz", version="HTTP/0.9"), 505, mhd=True)
    raw("header_no_colon", R("GET", "/healthz", [b"NoColonHere"]), 400, "bad_request", mhd=True)
    raw("bad_chunk", R("POST", "/v1/jobs", [AUTH, ("Content-Type", "application/json"),
        ("Transfer-Encoding", "chunked")], b"zz\r\n{}\r\n0\r\n\r\n"), 400, "bad_request", mhd=True)
    raw("huge_header", R("GET", "/healthz", [b"X-Big: " + b"a" * 200000]), 431,
        "headers_too_large", mhd=True)
    raw("huge_target", R("GET", "/v1/jobs/" + "a" * 200000, [AUTH]), 414, "uri_too_long",
        mhd=True)

    # ---- routing on the raw path: %2F is not '/'
    def api(name, method, path, status, code=None, field=None, body=None, headers=None):
        global BAD
        BAD += 1
        r = F.try_request(port, method, path, body, headers if headers is not None else ok_h)
        e = (r.json() or {}).get("error", {}) if r and isinstance(r.json(), dict) else {}
        ok = (r is not None and r.status == status and
              (r.header("Content-Type") or "").startswith("application/json") and
              isinstance(e.get("message"), str) and
              (code is None or (e.get("code"), e.get("field")) == (code, field)))
        if r is None or not ok:
            not_json.append(name)
        return F.check("strict_" + name, ok, "%s %s" % (r.status if r else None,
                                                         r.body[:200] if r else b""))

    api("escaped_slash_in_id", "GET", "/v1/jobs/%s%%2Fbvh" % jid, 404, "not_found")
    api("escaped_slash_in_id_lower", "GET", "/v1/jobs/%s%%2fhistory" % jid, 404, "not_found")
    api("escaped_slash_in_route", "GET", "/v1/meshes%%2F%s" % mid, 404, "not_found")
    a = H.exchange(port, H.request("GET", "http://127.0.0.1:%d/v1/meshes/%s" % (port, mid), [AUTH]))
    F.check("strict_absolute_form_target", a.status == 200 and (a.json() or {}).get("id") == mid,
            repr(a))
    r = F.request(port, "GET", "/v1/m%%65shes/%s" % mid, headers=ok_h)
    F.check("strict_escaped_letter_is_the_letter", r.status == 200 and r.json()["id"] == mid,
            r.status)
    # ---- enums are case-sensitive in the API (the schemas are lower case)
    for name, params, field in (
            ("builder", {"builder": "MEDIAN"}, "builder"),
            ("method", {"optimizer": {"method": "NONE"}}, "optimizer.method"),
            ("selection", {"optimizer": {"selection": "Comb"}}, "optimizer.selection"),
            ("tracer", {"render": {"tracer": "FAST"}}, "render.tracer")):
        api("enum_case_" + name, "POST", "/v1/jobs", 422, "invalid_value", field,
            json.dumps(dict(params, mesh_id=mid)).encode(), J)
    api("format_case_upload", "POST", "/v1/meshes?format=OBJ", 415, "unsupported_format",
        "format", F.sphere_obj(200, "case"), ok_h)
    api("format_case_bvh", "GET", "/v1/jobs/%s/bvh?format=BINARY" % jid, 400,
        "invalid_parameter", "format")
    # ---- JSON bodies need application/json (an optional charset=utf-8)
    js = json.dumps({"mesh_id": mid, "termination": {"max_iterations": 1}}).encode()
    for name, ct in (("text_plain", "text/plain"),
                     ("form_urlencoded", "application/x-www-form-urlencoded"),
                     ("no_type", None), ("latin1", "application/json; charset=latin1"),
                     ("json_suffix", "application/jsonx")):
        h = dict(ok_h)
        if ct:
            h["Content-Type"] = ct
        api("json_type_" + name, "POST", "/v1/jobs", 415, "unsupported_media_type", None, js, h)
    r = F.request(port, "POST", "/v1/jobs", js,
                  dict(ok_h, **{"Content-Type": "Application/JSON; Charset=\"UTF-8\""}))
    F.check("strict_json_type_utf8_charset_accepted", r.status == 202, r.body[:200])
    jid2 = (r.json() or {}).get("id")
    # ---- a known query parameter without "=value" is not absent
    for path, key in (("/v1/jobs?limit", "limit"), ("/v1/jobs?status", "status"),
                      ("/v1/meshes?after", "after"), ("/v1/jobs/%s/history?since" % jid, "since"),
                      ("/v1/jobs/%s/history?format" % jid, "format"),
                      ("/v1/jobs/%s/bvh?format" % jid, "format")):
        api("query_no_value_" + key + ("_" + path.split("/")[-1].split("?")[0]
                                       if "history" in path or "bvh" in path else ""),
            "GET", path, 400, "invalid_parameter", key)
    api("query_no_value_upload_format", "POST", "/v1/meshes?format",
        400, "invalid_parameter", "format", F.sphere_obj(200, "nv"), ok_h)
    # ---- the token: surrounding whitespace is not part of the field value
    a = H.exchange(port, H.request("GET", "/v1/meshes/" + mid,
                                   [b"Authorization: Bearer " + TOKEN.encode() + b" \t"]))
    F.check("strict_token_trailing_whitespace", a.status == 200 and a.problem is None, repr(a))
    api("token_inner_space", "GET", "/v1/meshes/" + mid, 401, "unauthorized", None, None,
        {"Authorization": "Bearer " + TOKEN[:4] + " " + TOKEN[4:]})

    F.check("strict_every_refusal_json", not not_json, not_json)
    m = F.request(port, "GET", "/metrics", headers=ok_h).body.decode()
    got = {k: int(v) for k, v in re.findall(
        r'^bvhoptd_http_layer_refusals_total\{answer="(\w+)"\} (\d+)$', m, re.M)}
    # the 11 requests above that libmicrohttpd refuses itself (Content-Length x5, version x2,
    # header line, chunk, header and target size): each answered once as JSON, any try
    # before that as HTML
    F.check("strict_layer_refusals_counted", got.get("json") == 11 and
            got.get("json", 0) + got.get("html", 0) == mhd_sent[0], "%s, %d sent" % (got, mhd_sent[0]))
    # ---- afterwards: alive, nothing created, earlier results byte-identical
    r = F.try_request(port, "GET", "/healthz")
    F.check("strict_alive_after", r is not None and r.status == 200, r.status if r else None)
    after = {p: F.request(port, "GET", p, headers=ok_h).body for p in before}
    F.check("strict_results_unchanged", after == before,
            [p for p in before if before[p] != after[p]])
    jobs = F.request(port, "GET", "/v1/jobs", headers=ok_h).json()["jobs"]
    F.check("strict_bad_input_created_nothing",
            sorted(j["id"] for j in jobs) == sorted([jid, jid2]), [j["id"] for j in jobs])
    print("# strict: %d bad inputs" % BAD, flush=True)
    rc = dmn.stop()
    F.check("strict_exit0", rc == 0, "exit status %s" % rc)
    F.finish()


if __name__ == "__main__":
    main()
