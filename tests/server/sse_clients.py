#!/usr/bin/python3
"""sse_clients.py - event-stream clients for tests/server/test_events.sh.

  sse_clients.py many BASE N JOB_ID... : N concurrent streams spread over the
      jobs, read to their end while GET /v1/jobs/{id} is timed; checks that
      every stream got every history row and a final `done`; prints PASS/FAIL
      and the status latencies (p50, p99; figures, not assertions).
  sse_clients.py check BASE JOB_ID [LAST_EVENT_ID] : one stream read to its
      end, checked against the JSON API (rows, ids, the done event).
"""
import http.client
import json
import subprocess
import sys
import threading
import time
import urllib.parse


def read_stream(base, job, last_id=None, timeout=120):
    """Returns (status, headers, events[(name, id, data)])."""
    u = urllib.parse.urlsplit(base)
    c = http.client.HTTPConnection(u.hostname, u.port, timeout=timeout)
    h = {"Accept": "text/event-stream"}
    if last_id is not None:
        h["Last-Event-ID"] = str(last_id)
    c.request("GET", "/v1/jobs/%s/events" % job, headers=h)
    r = c.getresponse()
    if r.status != 200:
        body = r.read()
        c.close()
        return r.status, dict(r.getheaders()), body
    events, name, eid, data = [], None, None, []
    for raw in r:
        line = raw.decode().rstrip("\r\n")
        if not line:
            if data:
                events.append((name or "message", eid, json.loads("\n".join(data))))
            name, data = None, []
            continue
        if line.startswith(":"):
            continue
        f, _, v = line.partition(":")
        v = v[1:] if v.startswith(" ") else v
        if f == "event":
            name = v
        elif f == "data":
            data.append(v)
        elif f == "id":
            eid = v
    c.close()
    return 200, dict(r.getheaders()), events


def get_json(base, path):
    u = urllib.parse.urlsplit(base)
    c = http.client.HTTPConnection(u.hostname, u.port, timeout=30)
    c.request("GET", path)
    r = c.getresponse()
    body = r.read()
    c.close()
    return r.status, json.loads(body)


def check_events(base, job, events, last_id=None):
    """Problems of one stream's events against the API (empty list = fine)."""
    bad = []
    st, hist = get_json(base, "/v1/jobs/%s/history" % job)
    want = {r["iteration"]: r for r in hist["history"]}
    got, prev_id = {}, None
    for name, eid, data in events:
        if name == "history":
            for r in data["rows"]:
                if r["iteration"] in got:
                    bad.append("row %d twice" % r["iteration"])
                got[r["iteration"]] = r
            if prev_id is not None and int(eid) < prev_id:
                bad.append("ids go back: %s after %d" % (eid, prev_id))
            prev_id = int(eid)
    if last_id is not None:
        want = {k: v for k, v in want.items() if k > last_id or k == 0}
    if got != want:
        missing = sorted(set(want) - set(got))[:5]
        extra = sorted(set(got) - set(want))[:5]
        bad.append("rows differ from the API (%d vs %d; missing %s, extra %s)" %
                   (len(got), len(want), missing, extra))
    if not events or events[-1][0] != "done":
        bad.append("last event is %s, not done" % (events[-1][0] if events else None))
    else:
        st, job_now = get_json(base, "/v1/jobs/" + job)
        if events[-1][2] != job_now:
            bad.append("done event differs from GET /v1/jobs/{id}")
    return bad


def main():
    mode = sys.argv[1]
    if mode == "check":
        base, job = sys.argv[2], sys.argv[3]
        last = int(sys.argv[4]) if len(sys.argv) > 4 else None
        st, hdr, events = read_stream(base, job, last)
        if st != 200:
            print("FAIL stream status %d" % st)
            sys.exit(1)
        bad = check_events(base, job, events, last)
        print(json.dumps({"problems": bad, "events": [[n, i] for n, i, _ in events],
                          "content_type": hdr.get("Content-Type")}))
        sys.exit(1 if bad else 0)

    base, n, jobs = sys.argv[2], int(sys.argv[3]), sys.argv[4:]
    results = [None] * n

    def one(k):
        try:
            results[k] = read_stream(base, jobs[k % len(jobs)])
        except Exception as e:
            results[k] = (0, {}, str(e))

    def probe():
        """Status latencies (s) from another process - curl, one connection,
        100 requests a second - so this process's stream threads are not in them."""
        urls = [base + "/v1/jobs/" + jobs[k % len(jobs)] for k in range(200)]
        out = subprocess.run(["curl", "-s", "--rate", "100/s", "-w", "%{http_code} %{time_total}\\n"] +
                             sum([["-o", "/dev/null", u] for u in urls], []),
                             capture_output=True, text=True, timeout=60).stdout
        return sorted(float(x.split()[1]) for x in out.split("\n") if x.startswith("200 "))

    def pct(lat, q):
        return 1e3 * lat[min(len(lat) - 1, int(q * len(lat)))] if lat else float("nan")

    quiet = probe()
    threads = [threading.Thread(target=one, args=(k,)) for k in range(n)]
    for t in threads:
        t.start()
    time.sleep(1.0)  # the streams have caught up with the rows written so far
    busy = probe()
    running = sum(get_json(base, "/v1/jobs/" + j)[1]["status"] == "running" for j in jobs)
    for j in jobs:  # the jobs end: every stream must then get its done event
        u = urllib.parse.urlsplit(base)
        c = http.client.HTTPConnection(u.hostname, u.port, timeout=30)
        c.request("DELETE", "/v1/jobs/" + j)
        c.getresponse().read()
        c.close()
    for t in threads:
        t.join()
    print("INFO GET /v1/jobs/{id} (curl, 100/s, %d jobs running): without streams p50 %.2f ms, "
          "p99 %.2f ms; with %d streams open p50 %.2f ms, p99 %.2f ms"
          % (running, pct(quiet, 0.5), pct(quiet, 0.99), n, pct(busy, 0.5), pct(busy, 0.99)))
    fails = []
    for k, (st, hdr, events) in enumerate(results):
        if st != 200:
            fails.append("stream %d: status %s %s" % (k, st, str(events)[:100]))
            continue
        bad = check_events(base, jobs[k % len(jobs)], events)
        if bad:
            fails.append("stream %d: %s" % (k, "; ".join(bad)))
    if fails:
        print("FAIL events: %d concurrent streams: %s" % (n, "; ".join(fails[:3])))
        sys.exit(1)
    print("PASS events: %d concurrent streams while the workers ran, each got every row and done" % n)


if __name__ == "__main__":
    main()
