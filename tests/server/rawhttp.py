"""rawhttp.py - a raw-socket HTTP/1.1 client for the framing cases curl and
http.client cannot send (two Host or Content-Length fields, whitespace
before a colon, NUL and control bytes, bad versions), with a strict reader
of the answer: one status line, header fields, then exactly the body its
Content-Length or chunked coding says, and nothing after it. Used by
strict.py (test_http_strict.sh)."""
import json
import socket


class Answer:
    def __init__(self):
        self.status = None
        self.reason = ""
        self.headers = []      # [(name, value)]
        self.body = b""
        self.extra = b""       # bytes after the message (a malformed answer)
        self.problem = None    # why the answer is not a well-formed HTTP/1.1 message
        self.raw = b""

    def header(self, name):
        vals = [v for k, v in self.headers if k.lower() == name.lower()]
        return vals[-1] if vals else None

    def json(self):
        try:
            return json.loads(self.body)
        except ValueError:
            return None

    def error(self):
        """(code, field) of a JSON error answer, else None."""
        d = self.json()
        if not isinstance(d, dict) or not isinstance(d.get("error"), dict):
            return None
        return d["error"].get("code"), d["error"].get("field")

    def json_error_ok(self):
        """A 4xx/5xx whose body is the error schema's shape with Content-Type
        application/json, in a well-formed message."""
        e = self.json()
        return (self.problem is None and self.status is not None and self.status >= 400 and
                (self.header("Content-Type") or "").startswith("application/json") and
                isinstance(e, dict) and list(e) == ["error"] and
                isinstance(e["error"].get("code"), str) and
                isinstance(e["error"].get("message"), str))

    def __repr__(self):
        return "<%s %s %r%s>" % (self.status, self.reason, self.body[:160],
                                 " PROBLEM: " + self.problem if self.problem else "")


def parse(data):
    """Parses the bytes a server sent for one request."""
    a = Answer()
    a.raw = data
    end = data.find(b"\r\n\r\n")
    if end < 0:
        a.problem = "no complete header block" if data else "no answer"
        return a
    head, rest = data[:end].decode("latin-1").split("\r\n"), data[end + 4:]
    parts = head[0].split(" ", 2)
    if len(parts) < 2 or not parts[0].startswith("HTTP/1.") or not parts[1].isdigit():
        a.problem = "bad status line %r" % head[0]
        return a
    a.status, a.reason = int(parts[1]), parts[2] if len(parts) > 2 else ""
    for line in head[1:]:
        if ":" not in line:
            a.problem = "bad header line %r" % line
            return a
        k, v = line.split(":", 1)
        a.headers.append((k, v.strip()))
    cl = [v for k, v in a.headers if k.lower() == "content-length"]
    te = a.header("Transfer-Encoding")
    if te and te.lower() == "chunked":
        body, p = b"", 0
        while True:
            e = rest.find(b"\r\n", p)
            if e < 0:
                a.problem = "truncated chunk"
                return a
            size = int(rest[p:e].split(b";")[0], 16)
            p = e + 2
            if size == 0:
                t = rest.find(b"\r\n", p)  # (no trailers expected)
                p = t + 2 if t >= 0 else len(rest)
                break
            body += rest[p:p + size]
            p += size + 2
        a.body, a.extra = body, rest[p:]
    elif cl:
        if len(cl) != 1 or not cl[0].isdigit():
            a.problem = "Content-Length %r" % cl
            return a
        n = int(cl[0])
        a.body, a.extra = rest[:n], rest[n:]
        if len(a.body) < n:
            a.problem = "body shorter than its Content-Length"
    else:
        a.body = rest  # delimited by the close
    if a.extra and a.problem is None:
        a.problem = "%d bytes after the message: %r" % (len(a.extra), a.extra[:80])
    return a


def exchange(port, data, timeout=10, close=False):
    """Sends data on a new connection and reads until the server closes it (or
    timeout); returns the parsed Answer. close=True half-closes the sending
    side after sending (so a server waiting for more body gives up)."""
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    out = b""
    try:
        try:
            s.sendall(data)
            if close:
                s.shutdown(socket.SHUT_WR)
        except OSError:
            pass
        while True:
            try:
                d = s.recv(65536)
            except OSError:
                break
            if not d:
                break
            out += d
    finally:
        s.close()
    return parse(out)


def request(method, target, headers=(), body=b"", version="HTTP/1.1", host="127.0.0.1"):
    """The bytes of a request; headers as (name, value) pairs or raw lines
    (bytes), sent as given (duplicates, odd spacing and all)."""
    lines = [("%s %s %s" % (method, target, version)).encode("latin-1")
             if isinstance(target, str) else
             method.encode() + b" " + target + b" " + version.encode()]
    if host is not None:
        lines.append(b"Host: " + host.encode())
    for h in headers:
        lines.append(h if isinstance(h, bytes) else ("%s: %s" % h).encode("latin-1"))
    lines.append(b"Connection: close")
    return b"\r\n".join(lines) + b"\r\n\r\n" + body
