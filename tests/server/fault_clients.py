#!/usr/bin/env python3
"""fault_clients.py - misbehaving clients against one bvhoptd (test_faults.sh).

usage: fault_clients.py BVHOPTD WORKDIR

The daemon runs with --conn-timeout 2 --max-connections 16. Checked, each
while other clients keep being served:
  - clients that disconnect in the middle of an upload (raw body with
    Content-Length, chunked, multipart; FIN and RST): no mesh row, no temp
    file left, the daemon answers the next request;
  - clients that disconnect in the middle of a download (streamed BVH JSON,
    history, binary BVH, PNG): the next full download is byte-identical;
  - slow clients sending one byte a second, in the headers and in a body:
    closed by the daemon after about the timeout (header deadline, body
    rate), never answered as if complete;
  - a crowd of idle connections and of half-sent headers, 4x the connection
    limit: requests from others are still answered, the daemon's open
    sockets stay under the limit."""
import os
import socket
import struct
import sys
import threading
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import faultlib as F  # noqa: E402

LIMIT = 16
TIMEOUT = 2


def rst_close(s):
    s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    s.close()


def healthy(port):
    r = F.try_request(port, "GET", "/healthz", timeout=10)
    return r is not None and r.status == 200


def mesh_count(port):
    r = F.request(port, "GET", "/v1/meshes?limit=1000")
    return len(r.json()["meshes"])


def tmp_empty(data, wait=5.0):
    t0 = time.time()
    while time.time() - t0 < wait:
        if not os.listdir(os.path.join(data, "tmp")):
            return True
        time.sleep(0.05)
    return False


def upload_disconnects(port, data):
    body = F.sphere_obj(20000, "disconnect")
    before = mesh_count(port)
    n = 0
    bad = []
    for k in range(12):
        kind = ("raw", "chunked", "multipart")[k % 3]
        s = F.raw_connect(port)
        cut = len(body) // (2 + k % 3)
        if kind == "raw":
            s.sendall(b"POST /v1/meshes HTTP/1.1\r\nHost: t\r\nContent-Type: model/obj\r\n"
                      b"Content-Length: %d\r\n\r\n" % len(body) + body[:cut])
        elif kind == "chunked":
            s.sendall(b"POST /v1/meshes HTTP/1.1\r\nHost: t\r\nContent-Type: model/obj\r\n"
                      b"Transfer-Encoding: chunked\r\n\r\n")
            for off in range(0, cut, 30000):
                piece = body[off:min(off + 30000, cut)]
                s.sendall(b"%x\r\n" % len(piece) + piece + b"\r\n")
        else:
            b = b"cutbnd"
            head = (b"--" + b + b"\r\nContent-Disposition: form-data; name=\"mesh\"; "
                    b"filename=\"m.obj\"\r\n\r\n")
            s.sendall(b"POST /v1/meshes HTTP/1.1\r\nHost: t\r\nContent-Type: multipart/form-data;"
                      b" boundary=cutbnd\r\nContent-Length: %d\r\n\r\n" % (len(head) + len(body) + 12)
                      + head + body[:cut])
        time.sleep(0.05)
        if k % 2:
            rst_close(s)
        else:
            s.close()
        n += 1
        if not healthy(port):
            bad.append("%s/%d" % (kind, k))
    F.check("faults_upload_disconnect_daemon_serves", not bad,
            "no answer after disconnects %s" % bad)
    F.check("faults_upload_disconnect_no_mesh", mesh_count(port) == before,
            "%d meshes, %d before" % (mesh_count(port), before))
    F.check("faults_upload_disconnect_no_temp_file", tmp_empty(data),
            "tmp/: %s" % os.listdir(os.path.join(data, "tmp")))
    return n


def download_disconnects(port):
    up = F.request(port, "POST", "/v1/meshes", F.sphere_obj(20000, "download"),
                   {"Content-Type": "model/obj"})
    mid = up.json()["id"]
    r = F.request(port, "POST", "/v1/jobs",
                  ('{"mesh_id":"%s","termination":{"max_iterations":2},'
                   '"render":{"width":64,"height":48,"repeats":1}}' % mid).encode(),
                  {"Content-Type": "application/json"})
    jid = r.json()["id"]
    st = F.wait_jobs_final(port, [jid], 120)
    if not F.check("faults_download_job_done", st.get(jid) == "done", "status %s" % st):
        return 0
    paths = ["/v1/jobs/%s/bvh" % jid, "/v1/jobs/%s/history" % jid,
             "/v1/jobs/%s/bvh?format=binary" % jid, "/v1/jobs/%s/image.png" % jid]
    full = {p: F.request(port, "GET", p).body for p in paths}
    n = 0
    bad = []
    for k in range(16):
        p = paths[k % len(paths)]
        s = F.raw_connect(port, rcvbuf=4096)
        s.sendall(b"GET %s HTTP/1.1\r\nHost: t\r\n\r\n" % p.encode())
        got = s.recv(1024 + 600 * k)
        time.sleep(0.05)  # the daemon is now blocked on a full socket
        if k % 2:
            rst_close(s)
        else:
            s.close()
        n += 1
        if not got.startswith(b"HTTP/1.1 200"):
            bad.append("%s: %r" % (p, got[:40]))
        if not healthy(port):
            bad.append("no answer after cutting " + p)
    F.check("faults_download_disconnect_daemon_serves", not bad, bad)
    same = [p for p in paths if F.request(port, "GET", p).body == full[p]]
    F.check("faults_download_after_disconnect_identical", len(same) == len(paths),
            "differ: %s" % [p for p in paths if p not in same])
    F.check("faults_download_bvh_is_large", len(full[paths[0]]) > 1 << 20,
            "BVH JSON only %d bytes (the cut must happen mid-stream)" % len(full[paths[0]]))
    print("# downloads cut: %s" % ", ".join("%s %d bytes" % (p.split("/")[-1], len(full[p]))
                                             for p in paths), flush=True)
    return n


def slow_sender(port, head, drip, result, key, limit_s=15):
    """Sends head at once, then one byte of drip per second; records after
    how many seconds the daemon closed the connection (None: never)."""
    s = F.raw_connect(port, timeout=limit_s + 5)
    s.sendall(head)
    t0 = time.time()
    answer = b""
    closed = None
    for i in range(limit_s):
        try:
            s.sendall(drip[i % len(drip):i % len(drip) + 1])
        except OSError:
            closed = time.time() - t0
            break
        s.settimeout(1.0)
        try:
            d = s.recv(4096)
            if d == b"":
                closed = time.time() - t0
                break
            answer += d
        except socket.timeout:
            pass
        except OSError:
            closed = time.time() - t0
            break
    s.close()
    result[key] = (closed, answer)


def slow_clients(port, data):
    res = {}
    th = [threading.Thread(target=slow_sender, args=(
              port, b"GET /healthz HTTP/1.1\r\nHost: t\r\nX-Slow: ", b"abcdefgh", res, "header")),
          threading.Thread(target=slow_sender, args=(
              port, b"G", b"ET /v1/meshes HTTP/1.1\r\n", res, "request_line")),
          threading.Thread(target=slow_sender, args=(
              port, b"POST /v1/meshes HTTP/1.1\r\nHost: t\r\nContent-Type: model/obj\r\n"
                    b"Content-Length: 100000\r\n\r\nv 0 0 0\n", b"v 1 2 3\n", res, "body"))]
    for t in th:
        t.start()
    # meanwhile, others are served
    served = 0
    t0 = time.time()
    while any(t.is_alive() for t in th) and time.time() - t0 < 30:
        served += healthy(port)
        time.sleep(0.1)
    for t in th:
        t.join()
    for key in ("header", "request_line", "body"):
        closed, answer = res[key]
        F.check("faults_slow_%s_closed" % key,
                closed is not None and closed < TIMEOUT + 6 and not answer.startswith(b"HTTP/1.1 2"),
                "closed after %s s (timeout %d s), answer %r" % (closed, TIMEOUT, answer[:60]))
    F.check("faults_slow_clients_others_served", served >= 5, "%d answers meanwhile" % served)
    print("# slow clients closed after %s s; %d health checks answered meanwhile" %
          (", ".join("%s %.1f" % (k, res[k][0] or -1) for k in sorted(res)), served), flush=True)
    F.check("faults_slow_body_no_temp_file", tmp_empty(data), os.listdir(os.path.join(data, "tmp")))
    return 3


def crowd(port, dmn):
    socks = []
    for k in range(4 * LIMIT):
        try:
            s = F.raw_connect(port)
        except OSError:
            continue
        if k % 2:
            try:
                s.sendall(b"GET /v1/meshes HTTP/1.1\r\nHost: t\r\nX-Half: ")
            except OSError:
                pass
        socks.append(s)
    time.sleep(0.3)
    served = sum(healthy(port) for _ in range(10))
    r = F.try_request(port, "GET", "/v1/meshes", timeout=10)
    nsock = dmn.socket_count()
    F.check("faults_crowd_others_served", served == 10 and r is not None and r.status == 200,
            "%d of 10 health checks and %s for the mesh list with %d idle connections open" %
            (served, r.status if r else "no answer", len(socks)))
    F.check("faults_crowd_under_limit", nsock <= LIMIT + 2,
            "%d sockets open (limit %d + listener)" % (nsock, LIMIT))
    for s in socks:
        s.close()
    return len(socks)


def main():
    exe, work = sys.argv[1], sys.argv[2]
    os.makedirs(work, exist_ok=True)
    data = os.path.join(work, "clients")
    dmn = F.Daemon(exe, data, os.path.join(work, "clients.log"),
                   ["--workers", "1", "--conn-timeout", str(TIMEOUT), "--max-connections",
                    str(LIMIT), "--max-time-limit", "20"])
    if not F.check("faults_clients_start", dmn.start(), "daemon did not start"):
        F.finish()
    try:
        nu = upload_disconnects(dmn.port, data)
        nd = download_disconnects(dmn.port)
        ns = slow_clients(dmn.port, data)
        nc = crowd(dmn.port, dmn)
        m = F.request(dmn.port, "GET", "/metrics").body.decode()
        closed = {l.split('"')[1]: int(l.split()[-1]) for l in m.splitlines()
                  if l.startswith("bvhoptd_http_connections_closed_total{")}
        F.check("faults_guard_metrics", closed.get("header_deadline", 0) >= 2 and
                closed.get("slow_body", 0) >= 1 and closed.get("evicted", 0) >= LIMIT,
                "closed connections by reason: %s" % closed)
        print("# clients: %d upload cuts, %d download cuts, %d slow clients, %d crowd "
              "connections; closed by the guard: %s" % (nu, nd, ns, nc, closed), flush=True)
    finally:
        rc = dmn.stop()
    F.check("faults_clients_clean_exit", rc == 0, "exit status %s" % rc)
    F.finish()


if __name__ == "__main__":
    main()
