#!/usr/bin/env python3
"""fake_busy.py - a loopback stand-in for bvhoptd for the client's retry and
interrupt tests (tests/cli_retries.sh).

usage: fake_busy.py PORT_FILE LOG MODE N [RETRY_AFTER]

MODE busy: GET /v1/jobs... answers 503 (or 429 when N is negative: |N|
  times) with `Retry-After: RETRY_AFTER` (omitted when RETRY_AFTER is "-"),
  N times, then 200 with an empty job list.
MODE stall: accepts POST /v1/meshes and never reads its body nor answers
  (an upload that cannot finish).
Each request's arrival time (monotonic seconds) and status go to LOG, one
line each: "T STATUS PATH"."""
import http.server
import json
import os
import sys
import time

port_file, log, mode, n = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
retry_after = sys.argv[5] if len(sys.argv) > 5 else "-"
state = {"left": abs(n)}


class H(http.server.BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"

    def log_message(self, *a):
        pass

    def note(self, status):
        with open(log, "a") as f:
            f.write("%.3f %d %s\n" % (time.monotonic(), status, self.path))

    def send(self, status, body, extra=()):
        b = json.dumps(body).encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(b)))
        for k, v in extra:
            self.send_header(k, v)
        self.end_headers()
        self.wfile.write(b)
        self.note(status)

    def do_GET(self):
        if state["left"] > 0:
            state["left"] -= 1
            st = 429 if n < 0 else 503
            self.send(st, {"error": {"code": "queue_full" if st == 429 else "database_busy",
                                     "message": "busy; retry"}},
                      [] if retry_after == "-" else [("Retry-After", retry_after)])
            return
        self.send(200, {"jobs": [], "next": None})

    def do_POST(self):
        self.note(0)
        if mode == "stall":
            time.sleep(120)  # never reads the body; the client must give up by itself
        self.send(500, {"error": {"code": "internal", "message": "unexpected"}})


srv = http.server.HTTPServer(("127.0.0.1", 0), H)
with open(port_file + ".tmp", "w") as f:
    f.write(str(srv.server_address[1]))
os.rename(port_file + ".tmp", port_file)
srv.serve_forever()
