"""faultlib.py - shared helpers of the bvhoptd fault and security tests
(tests/server/test_faults.sh, test_security.sh): a daemon handle that can be
killed with SIGKILL, a small HTTP client (http.client, plus raw sockets for
misbehaving clients), unique test meshes, and the storage check that every
recovery is held to (checkstore).

Output convention (as tests/server/lib.sh): one line "PASS name",
"FAIL name: why" or "SKIP name: why" per check."""
import ctypes
import hashlib
import http.client
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time

FAILS = 0


def passed(name):
    print("PASS " + name, flush=True)


def failed(name, why):
    global FAILS
    FAILS += 1
    print("FAIL %s: %s" % (name, str(why)[:400]), flush=True)


def check(name, ok, why=""):
    if ok:
        passed(name)
    else:
        failed(name, why)
    return ok


def _die_with_parent():
    # The daemon must not outlive the test if the test itself is killed.
    try:
        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:
        pass


class Daemon:
    """One bvhoptd on a free loopback port with data in `data`."""

    def __init__(self, exe, data, log, args=(), env=None):
        self.exe, self.data, self.log, self.args = exe, data, log, list(args)
        self.env = env
        self.proc = None
        self.port = None

    def start(self, crash_at=None, timeout=15):
        pf = self.data + ".port"
        if os.path.exists(pf):
            os.unlink(pf)
        env = dict(os.environ if self.env is None else self.env)
        env.pop("BVHOPTD_CRASH_AT", None)
        if crash_at:
            env["BVHOPTD_CRASH_AT"] = crash_at
        logf = open(self.log, "ab")
        # lib.sh's switch to PostgreSQL: a database of its own per data directory
        db = pg_uri_for(self.data) if os.environ.get("BVHOPT_TEST_DB") else None
        extra = ["--db", db, "--lease-seconds", "1"] if db and "--db" not in self.args else []
        self.proc = subprocess.Popen(
            [self.exe, "--listen", "127.0.0.1:0", "--data", self.data, "--port-file", pf]
            + extra + self.args, stdout=logf, stderr=logf, env=env, preexec_fn=_die_with_parent)
        logf.close()
        t0 = time.time()
        while time.time() - t0 < timeout:
            if os.path.exists(pf) and os.path.getsize(pf) > 0:
                self.port = int(open(pf).read())
                return True
            if self.proc.poll() is not None:
                return False
            time.sleep(0.02)
        return False

    def alive(self):
        return self.proc is not None and self.proc.poll() is None

    def kill9(self):
        if self.alive():
            self.proc.send_signal(signal.SIGKILL)
        if self.proc:
            self.proc.wait()

    def stop(self, timeout=60):
        """SIGTERM; returns the exit status (None if it had to be killed)."""
        if not self.alive():
            return self.proc.returncode if self.proc else None
        self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill9()
            return None

    def wait_exit(self, timeout):
        try:
            self.proc.wait(timeout)
            return True
        except subprocess.TimeoutExpired:
            return False

    def rss_kb(self):
        try:
            for line in open("/proc/%d/status" % self.proc.pid):
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
        except OSError:
            pass
        return -1

    def socket_count(self):
        n = 0
        d = "/proc/%d/fd" % self.proc.pid
        for f in os.listdir(d):
            try:
                if os.readlink(os.path.join(d, f)).startswith("socket:"):
                    n += 1
            except OSError:
                pass
        return n


class Resp:
    def __init__(self, status, headers, body):
        self.status, self.headers, self.body = status, headers, body

    def json(self):
        try:
            return json.loads(self.body)
        except ValueError:
            return None

    def header(self, name):
        for k, v in self.headers:
            if k.lower() == name.lower():
                return v
        return None


def request(port, method, path, body=None, headers=None, timeout=20):
    """One request on a fresh connection. body may be bytes or an iterable of
    chunks (sent one by one, e.g. with pauses). Raises OSError /
    http.client.HTTPException when the daemon is gone."""
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout)
    try:
        c.request(method, path, body=body, headers=headers or {})
        r = c.getresponse()
        data = r.read()
        return Resp(r.status, r.getheaders(), data)
    finally:
        c.close()


def try_request(*a, **kw):
    """request() or None when the connection failed (daemon killed, ...)."""
    try:
        return request(*a, **kw)
    except (OSError, http.client.HTTPException):
        return None


def sphere_obj(tris, tag=""):
    """A closed UV sphere of about `tris` triangles as OBJ text; `tag` goes
    into a comment so equal sizes still make distinct uploads (no dedup)."""
    st = max(3, int(math.sqrt(tris / 4)))
    sl = 2 * st
    out = ["# bvhoptd test mesh %s\n" % tag, "v 0 1 0\n"]
    for i in range(1, st):
        th = math.pi * i / st
        for j in range(sl):
            ph = 2 * math.pi * j / sl
            out.append("v %.9g %.9g %.9g\n" % (math.sin(th) * math.cos(ph), math.cos(th),
                                                math.sin(th) * math.sin(ph)))
    out.append("v 0 -1 0\n")
    last = 2 + (st - 1) * sl

    def ring(i, j):
        return 2 + (i - 1) * sl + (j % sl)

    for j in range(sl):
        out.append("f 1 %d %d\n" % (ring(1, j + 1), ring(1, j)))
    for i in range(1, st - 1):
        for j in range(sl):
            a, b, c, d = ring(i, j), ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1)
            out.append("f %d %d %d\nf %d %d %d\n" % (a, b, c, b, d, c))
    for j in range(sl):
        out.append("f %d %d %d\n" % (last, ring(st - 1, j), ring(st - 1, j + 1)))
    return "".join(out).encode()


def chunks(data, size, pause):
    """data as an iterable of `size`-byte pieces with `pause` seconds between."""
    for off in range(0, len(data), size):
        if off and pause:
            time.sleep(pause)
        yield data[off:off + size]


# ---------- storage checks ----------

SQLITE = shutil.which("sqlite3")


def sql_json(db, query):
    """Rows of a query as dicts, through the sqlite3 CLI (-json)."""
    out = subprocess.run([SQLITE, "-json", db, query], capture_output=True, text=True,
                         timeout=60)
    if out.returncode:
        raise RuntimeError("sqlite3: " + out.stderr.strip())
    return json.loads(out.stdout) if out.stdout.strip() else []


def db_copy(data, dest):
    """Copies the database and its WAL (not the shm index, which SQLite
    rebuilds) as they are on disk - exactly what a restart would find - so
    checks never touch the real files."""
    if os.path.isdir(dest):
        shutil.rmtree(dest)
    os.makedirs(dest)
    for suffix in ("", "-wal"):
        p = os.path.join(data, "bvhopt.db" + suffix)
        if os.path.exists(p):
            shutil.copyfile(p, os.path.join(dest, "bvhopt.db" + suffix))
    return os.path.join(dest, "bvhopt.db")


def integrity(db):
    out = subprocess.run([SQLITE, db, "PRAGMA integrity_check; PRAGMA foreign_key_check;"],
                         capture_output=True, text=True, timeout=60)
    return (out.stdout + out.stderr).strip()


def sha256_file(p):
    h = hashlib.sha256()
    with open(p, "rb") as f:
        for b in iter(lambda: f.read(1 << 20), b""):
            h.update(b)
    return h.hexdigest()


def checkstore(data, scratch, clean):
    """Checks a data directory (daemon stopped, or idle when clean=True) and
    returns (problems, snapshot). The database must pass integrity_check and
    foreign_key_check; every mesh row has its file with the recorded size and
    SHA-256; every `done` job has its result and the files its row claims, and
    no other job claims files. clean=True (after a restart, nothing in
    flight) also demands that no file lacks its row and tmp/ is empty; a
    crashed directory may hold such leftovers (the next start removes them).
    snapshot: {"jobs": {id: status}, "meshes": {id: sha256}}."""
    probs = []
    db = db_copy(data, scratch)
    ic = integrity(db)
    if ic != "ok":
        probs.append("integrity_check: " + ic.replace("\n", " | ")[:200])
        return probs, {"jobs": {}, "meshes": {}}
    meshes = sql_json(db, "SELECT id, sha256, format, bytes FROM meshes")
    jobs = sql_json(db, "SELECT id, status, result IS NOT NULL AS has_result, bvh_file, "
                        "image_file, heatmap_file, heatmap0_file FROM jobs")
    mdir, rdir, tdir = (os.path.join(data, d) for d in ("meshes", "results", "tmp"))
    names = set(os.listdir(mdir)) if os.path.isdir(mdir) else set()
    for m in meshes:
        fn = "%s.%s" % (m["id"], m["format"])
        p = os.path.join(mdir, fn)
        if fn not in names:
            probs.append("mesh %s: row without file" % m["id"])
        elif os.path.getsize(p) != m["bytes"]:
            probs.append("mesh %s: file has %d bytes, row says %d" %
                         (m["id"], os.path.getsize(p), m["bytes"]))
        elif sha256_file(p) != m["sha256"]:
            probs.append("mesh %s: file content differs from its sha256" % m["id"])
        names.discard(fn)
    if clean and names:
        probs.append("mesh files without a row: %s" % sorted(names)[:5])
    rnames = set(os.listdir(rdir)) if os.path.isdir(rdir) else set()
    for j in jobs:
        claimed = []
        if j["bvh_file"]:
            claimed.append(j["id"] + ".bvh")
        if j["image_file"]:
            claimed.append(j["id"] + ".png")
        if j["heatmap_file"]:
            claimed.append(j["id"] + ".heat.png")
        if j["heatmap0_file"]:
            claimed.append(j["id"] + ".heat0.png")
        if j["status"] == "done":
            if not j["has_result"] or not j["bvh_file"]:
                probs.append("job %s: done without result or BVH file" % j["id"])
        elif claimed:
            probs.append("job %s: %s but claims files %s" % (j["id"], j["status"], claimed))
        if j["status"] not in ("queued", "running", "done", "failed", "cancelled",
                               "interrupted"):
            probs.append("job %s: status %r" % (j["id"], j["status"]))
        for fn in claimed:
            if fn not in rnames or os.path.getsize(os.path.join(rdir, fn)) == 0:
                probs.append("job %s: claimed file %s missing or empty" % (j["id"], fn))
            rnames.discard(fn)
    if clean and rnames:
        probs.append("result files without a finished job: %s" % sorted(rnames)[:5])
    if clean and os.path.isdir(tdir) and os.listdir(tdir):
        probs.append("tmp/ not empty: %s" % os.listdir(tdir)[:5])
    snap = {"jobs": {j["id"]: j["status"] for j in jobs},
            "meshes": {m["id"]: m["sha256"] for m in meshes}}
    return probs, snap


def pg_db_for(data):
    """The PostgreSQL test database of a data directory (with BVHOPT_TEST_DB
    set, every Daemon gets its own, as it gets its own SQLite file): created
    on first use in the cluster of pglib.sh (PGBIN, PGSOCK, PGPORT)."""
    name = "d_" + hashlib.sha256(os.path.abspath(data).encode()).hexdigest()[:16]
    subprocess.run([os.path.join(os.environ["PGBIN"], "createdb"), "-h", os.environ["PGSOCK"],
                    "-p", os.environ["PGPORT"], "-U", "bvhopt", name], capture_output=True)
    return name


def pg_uri_for(data):
    return "postgresql://bvhopt@/%s?host=%s&port=%s" % (pg_db_for(data), os.environ["PGSOCK"],
                                                        os.environ["PGPORT"])


def pg_rows(sql, db):
    """The rows of a query on test database db as dicts."""
    cmd = [os.path.join(os.environ["PGBIN"], "psql"), "-h", os.environ["PGSOCK"],
           "-p", os.environ["PGPORT"], "-U", "bvhopt", "-d", db,
           "-XAtq", "-c", "SELECT coalesce(json_agg(t), '[]') FROM (%s) t" % sql]
    return json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout)


def checkstore_pg(data, scratch, clean):
    """checkstore for the PostgreSQL back end: every mesh row's blob holds
    exactly its bytes (size and SHA-256 of the chunks in order); every `done`
    job has its result and BVH blob, no other job has blobs; every blob is
    complete; no blob is orphaned (a crash inside a transaction leaves
    nothing behind, so this holds even straight after a crash). clean=True
    also demands that the daemon's tmp/ is empty."""
    del scratch
    probs = []
    db = pg_db_for(data)
    meshes = pg_rows(
        "SELECT m.id, m.sha256, m.bytes, b.bytes AS blob_bytes, encode(sha256(coalesce("
        "(SELECT string_agg(c.data, ''::bytea ORDER BY c.n) FROM blob_chunks c "
        "WHERE c.blob_id = b.id), ''::bytea)), 'hex') AS content FROM meshes m "
        "JOIN blobs b ON b.id = m.blob_id", db)
    for m in meshes:
        if m["blob_bytes"] != m["bytes"]:
            probs.append("mesh %s: blob has %d bytes, row says %d" %
                         (m["id"], m["blob_bytes"], m["bytes"]))
        elif m["content"] != m["sha256"]:
            probs.append("mesh %s: blob content differs from its sha256" % m["id"])
    jobs = pg_rows("SELECT id, status, result IS NOT NULL AS has_result, bvh_blob, image_blob, "
                   "heatmap_blob, heatmap0_blob FROM jobs", db)
    for j in jobs:
        blobs = [j[k] for k in ("bvh_blob", "image_blob", "heatmap_blob", "heatmap0_blob")
                 if j[k]]
        if j["status"] == "done":
            if not j["has_result"] or not j["bvh_blob"]:
                probs.append("job %s: done without result or BVH blob" % j["id"])
        elif blobs:
            probs.append("job %s: %s but has blobs %s" % (j["id"], j["status"], blobs))
    bad = pg_rows("SELECT b.id, b.bytes, coalesce(sum(length(c.data)), 0) AS chunks, "
                  "count(c.n) AS n, coalesce(max(c.n), -1) AS last FROM blobs b "
                  "LEFT JOIN blob_chunks c ON c.blob_id = b.id GROUP BY b.id "
                  "HAVING b.bytes <> coalesce(sum(length(c.data)), 0) "
                  "OR count(c.n) <> coalesce(max(c.n), -1) + 1", db)
    probs += ["blob %d: %d bytes recorded, chunks hold %d (%d chunks, last %d)" %
              (b["id"], b["bytes"], b["chunks"], b["n"], b["last"]) for b in bad]
    orphans = pg_rows("SELECT b.id FROM blobs b WHERE NOT EXISTS (SELECT 1 FROM meshes m "
                      "WHERE m.blob_id = b.id) AND NOT EXISTS (SELECT 1 FROM jobs j "
                      "WHERE b.id IN (j.bvh_blob, j.image_blob, j.heatmap_blob, "
                      "j.heatmap0_blob))", db)
    if orphans:
        probs.append("blobs nothing refers to: %s" % [o["id"] for o in orphans][:5])
    tdir = os.path.join(data, "tmp")
    if clean and os.path.isdir(tdir) and os.listdir(tdir):
        probs.append("tmp/ not empty: %s" % os.listdir(tdir)[:5])
    snap = {"jobs": {j["id"]: j["status"] for j in jobs},
            "meshes": {m["id"]: m["sha256"] for m in meshes}}
    return probs, snap


def wait_jobs_final(port, ids, timeout):
    """Polls until every job is final; returns {id: status} (None when the
    request failed)."""
    left = set(ids)
    st = {}
    t0 = time.time()
    while left and time.time() - t0 < timeout:
        for i in list(left):
            r = try_request(port, "GET", "/v1/jobs/" + i)
            d = r.json() if r else None
            s = d.get("status") if isinstance(d, dict) else None
            st[i] = s
            if s in ("done", "failed", "cancelled", "interrupted"):
                left.discard(i)
        if left:
            time.sleep(0.05)
    return st


def raw_connect(port, timeout=10, rcvbuf=None):
    """A connected TCP socket; rcvbuf shrinks the receive buffer (set before
    connecting) so the daemon cannot hand a whole response to the kernel."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    if rcvbuf:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    s.settimeout(timeout)
    s.connect(("127.0.0.1", port))
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return s


def raw_exchange(port, data, timeout=10):
    """Sends raw bytes, reads the answer until the server closes (or timeout).
    Returns (status or None, whole answer bytes)."""
    s = raw_connect(port, timeout)
    out = b""
    try:
        try:
            s.sendall(data)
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
    status = None
    if out.startswith(b"HTTP/1."):
        try:
            status = int(out.split(b" ", 2)[1])
        except (IndexError, ValueError):
            pass
    return status, out


def finish():
    sys.exit(1 if FAILS else 0)
