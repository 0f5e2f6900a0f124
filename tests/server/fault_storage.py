#!/usr/bin/env python3
"""fault_storage.py - a full disk and an unwritable data directory under a
running bvhoptd (test_faults.sh).

usage: fault_storage.py BVHOPTD WORKDIR

Needs mount(2) (root, not in a locked-down container): the data directory
lives on a 2 MB tmpfs. Prints one SKIP line and exits 0 when mounting is not
permitted.

Disk full: an upload larger than the disk, then a disk filled to the last
byte: every write answers a clear 5xx JSON error (507 insufficient_storage
for uploads; a job either is refused with 507 or is accepted and ends
`failed` with a storage error), every read still answers with the same
bytes as before, the database stays consistent, nothing half-written stays;
once space is freed, uploads and jobs work again; a restart on a full disk
still serves reads.

Unwritable: tmp/, meshes/ and results/ become read-only (read-only bind
mounts) under the running daemon: uploads get 500 storage naming the cause,
a job ends `failed` (storage) instead of hanging, reads keep working; after
the remount writes work again. Started on a read-only data directory, the
daemon refuses to start with a message and changes nothing."""
import errno
import json
import os
import subprocess
import sys
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import faultlib as F  # noqa: E402

MOUNTS = []


def sh(*cmd):
    return subprocess.run(list(cmd), capture_output=True, text=True)


def mount(*args):
    r = sh("mount", *args)
    if r.returncode == 0:
        MOUNTS.append(args[-1])
    return r.returncode == 0, r.stderr.strip()


def umount(path):
    r = sh("umount", path)
    if r.returncode:
        r = sh("umount", "-l", path)
    if path in MOUNTS:
        MOUNTS.remove(path)
    return r.returncode == 0


def ro_bind(path):
    ok, err = mount("--bind", path, path)
    if not ok:
        return False, err
    r = sh("mount", "-o", "remount,bind,ro", path)
    if r.returncode:
        umount(path)
        return False, r.stderr.strip()
    return True, ""


def fill(path):
    """Writes zeros to path until the disk is full; returns the bytes written."""
    n = 0
    with open(path, "wb", buffering=0) as f:
        block = b"\0" * 65536
        while True:
            try:
                f.write(block)
                n += len(block)
            except OSError as e:
                if e.errno != errno.ENOSPC:
                    raise
                if len(block) == 1:
                    break
                block = block[:len(block) // 2]
    return n


def is_error(r, statuses):
    """A JSON error answer with one of the statuses."""
    if r is None or r.status not in statuses:
        return False
    d = r.json()
    return isinstance(d, dict) and isinstance(d.get("error"), dict) and "code" in d["error"]


def describe(r):
    return "no answer" if r is None else "%d %s" % (r.status, r.body[:200])


def snapshot(port, jid):
    out = {}
    for p in ("", "/history", "/bvh?format=binary", "/image.png"):
        r = F.try_request(port, "GET", "/v1/jobs/%s%s" % (jid, p))
        out[p] = (r.status, r.body if p else json.dumps(r.json()["result"], sort_keys=True)) \
            if r else None
    return out


def reads_identical(port, jid, before, mid):
    now = snapshot(port, jid)
    bad = [p for p in before if now.get(p) != before[p]]
    for path in ("/healthz", "/v1/meshes", "/v1/meshes/" + mid, "/v1/jobs?limit=10",
                 "/metrics"):
        r = F.try_request(port, "GET", path)
        if r is None or r.status != 200:
            bad.append(path + ": " + describe(r))
    return bad


def submit(port, mid, extra=None):
    p = {"mesh_id": mid, "termination": {"max_iterations": 10},
         "render": {"width": 32, "height": 24, "repeats": 1}}
    p.update(extra or {})
    return F.try_request(port, "POST", "/v1/jobs", json.dumps(p).encode(),
                         {"Content-Type": "application/json"})


def disk_full(exe, work, full):
    data = os.path.join(full, "data")
    dmn = F.Daemon(exe, data, os.path.join(work, "full.log"), ["--workers", "1"])
    if not F.check("faults_full_start", dmn.start(), "daemon did not start"):
        return
    port = dmn.port
    r = F.request(port, "POST", "/v1/meshes", F.sphere_obj(300, "full-a"),
                  {"Content-Type": "model/obj"})
    mid = r.json()["id"]
    r = F.request(port, "POST", "/v1/meshes", F.sphere_obj(3000, "full-m"),
                  {"Content-Type": "model/obj"})
    mid_big = r.json()["id"]  # its BVH (~100 KB) cannot fit in the gap left below
    jid = submit(port, mid).json()["id"]
    F.wait_jobs_final(port, [jid], 60)
    before = snapshot(port, jid)
    F.check("faults_full_setup", before[""][0] == 200 and before["/image.png"][0] == 200,
            "job %s: %s" % (jid, before))
    answers = 0

    # an upload larger than the whole disk
    big = F.sphere_obj(110000, "full-big")  # about 4 MB of OBJ on a 2 MB disk
    r = F.try_request(port, "POST", "/v1/meshes", F.chunks(big, 65536, 0),
                      {"Content-Type": "model/obj", "Content-Length": str(len(big))})
    answers += 1
    F.check("faults_full_big_upload_507", is_error(r, (507,)) and
            r.json()["error"]["code"] == "insufficient_storage", describe(r))
    # the partial temp file is removed when the write fails, before the answer
    F.check("faults_full_big_upload_no_temp", not os.listdir(os.path.join(data, "tmp")),
            os.listdir(os.path.join(data, "tmp")))

    # the last byte taken
    filler = os.path.join(full, "filler")
    fill(filler)
    writes = []
    r = F.try_request(port, "POST", "/v1/meshes", F.sphere_obj(2000, "full-b"),
                      {"Content-Type": "model/obj"})
    writes.append(("upload", r, is_error(r, (507,))))
    r2 = F.try_request(port, "POST", "/v1/jobs", b"--bnd42\r\nContent-Disposition: form-data; "
                       b"name=\"mesh\"; filename=\"m.obj\"\r\n\r\n" +
                       F.sphere_obj(2000, "full-c") + b"\r\n--bnd42--\r\n",
                       {"Content-Type": "multipart/form-data; boundary=bnd42"})
    writes.append(("multipart job", r2, is_error(r2, (507,))))
    jobs_while_full = []
    for k in range(3):
        r3 = submit(port, mid, {"seed": k + 2})
        ok = is_error(r3, (507,)) or (r3 is not None and r3.status == 202)
        if r3 is not None and r3.status == 202:
            jobs_while_full.append(r3.json()["id"])
        writes.append(("job %d" % k, r3, ok))
    # almost full: 48 KB free, room for a job row but not for its results
    with open(filler, "r+b") as f:
        f.truncate(os.path.getsize(filler) - 48 * 1024)
    r4 = submit(port, mid_big, {"seed": 9})
    writes.append(("job with 48 KB free", r4, is_error(r4, (507,)) or
                   (r4 is not None and r4.status == 202)))
    if r4 is not None and r4.status == 202:
        jobs_while_full.append(r4.json()["id"])
    answers += len(writes)
    bad = ["%s: %s" % (n, describe(r)) for n, r, ok in writes if not ok]
    F.check("faults_full_writes_clear_5xx", not bad, bad)
    # a job accepted while (almost) full ends failed with a storage error, or
    # done if everything fit; if not even its final state can be written it
    # shows as running until space is freed (checked below) - never lost
    st_full = F.wait_jobs_final(port, jobs_while_full, 10)
    for j in jobs_while_full:
        d = F.request(port, "GET", "/v1/jobs/" + j).json()
        if d["status"] == "failed":
            F.check("faults_full_job_error_named_%s" % j[:8],
                    d["error"]["code"] == "storage" and "space" in d["error"]["message"],
                    d["error"])
    fill(filler + "2")
    bad = reads_identical(port, jid, before, mid)
    answers += 10
    F.check("faults_full_reads_served", not bad, bad)
    probs, _ = F.checkstore(data, os.path.join(work, "scratch"), clean=False)
    F.check("faults_full_consistent", not probs, probs)

    # a restart on the full disk still serves reads
    rc = dmn.stop()
    F.check("faults_full_stop_exit0", rc == 0, "exit status %s" % rc)
    started = dmn.start()
    F.check("faults_full_restart_while_full", started,
            open(dmn.log).read().splitlines()[-3:])
    if started:
        port = dmn.port
        bad = reads_identical(port, jid, before, mid)
        F.check("faults_full_restart_reads_served", not bad, bad)

        # space again: writes work again; nothing accepted while full is stuck
        os.unlink(filler)
        os.unlink(filler + "2")
        st = F.wait_jobs_final(port, jobs_while_full, 30)
        stuck = [(j, st.get(j)) for j in jobs_while_full if st.get(j) not in ("failed", "done")]
        F.check("faults_full_accepted_jobs_final", not stuck, stuck)
        r = F.try_request(port, "POST", "/v1/meshes", F.sphere_obj(400, "full-d"),
                          {"Content-Type": "model/obj"})
        ok = r is not None and r.status == 201
        j2 = submit(port, r.json()["id"]).json()["id"] if ok else None
        st = F.wait_jobs_final(port, [j2], 60) if j2 else {}
        F.check("faults_full_recovers_after_space_freed", ok and st.get(j2) == "done",
                "%s / %s" % (describe(r), st))
        probs, _ = F.checkstore(data, os.path.join(work, "scratch"), clean=True)
        F.check("faults_full_clean_after", not probs, probs)
        rc = dmn.stop()
        F.check("faults_full_exit0", rc == 0, "exit status %s" % rc)
    print("# disk full: %d requests on a full 2 MB tmpfs; while full: %s; jobs accepted while "
          "full ended %s" % (answers, ", ".join("%s %s" % (n, r.status if r else "-")
                                                for n, r, _ in writes),
                             [st_full.get(j) for j in jobs_while_full]), flush=True)


def unwritable(exe, work, full):
    data = os.path.join(full, "data2")
    dmn = F.Daemon(exe, data, os.path.join(work, "ro.log"), ["--workers", "1"])
    if not F.check("faults_ro_start", dmn.start(), "daemon did not start"):
        return
    port = dmn.port
    mid = F.request(port, "POST", "/v1/meshes", F.sphere_obj(300, "ro-a"),
                    {"Content-Type": "model/obj"}).json()["id"]
    jid = submit(port, mid).json()["id"]
    F.wait_jobs_final(port, [jid], 60)
    before = snapshot(port, jid)
    subs = [os.path.join(data, d) for d in ("tmp", "meshes", "results")]
    for d in subs:
        ok, err = ro_bind(d)
        if not ok:
            F.failed("faults_ro_bind", "%s: %s" % (d, err))
            dmn.stop()
            return
    r = F.try_request(port, "POST", "/v1/meshes", F.sphere_obj(500, "ro-b"),
                      {"Content-Type": "model/obj"})
    F.check("faults_ro_upload_5xx", is_error(r, (500,)) and
            "Read-only" in r.json()["error"]["message"], describe(r))
    r = submit(port, mid, {"seed": 5})
    j2 = r.json()["id"] if r is not None and r.status == 202 else None
    st = F.wait_jobs_final(port, [j2], 30) if j2 else {}
    d = F.request(port, "GET", "/v1/jobs/%s" % j2).json() if j2 else {}
    F.check("faults_ro_job_fails_cleanly", st.get(j2) == "failed" and
            d["error"]["code"] == "storage" and "Read-only" in d["error"]["message"],
            "%s %s" % (describe(r), d.get("error")))
    bad = reads_identical(port, jid, before, mid)
    F.check("faults_ro_reads_served", not bad, bad)
    for d in subs:
        umount(d)
    r = F.try_request(port, "POST", "/v1/meshes", F.sphere_obj(500, "ro-c"),
                      {"Content-Type": "model/obj"})
    F.check("faults_ro_writes_after_remount", r is not None and r.status == 201, describe(r))
    rc = dmn.stop()
    F.check("faults_ro_exit0", rc == 0, "exit status %s" % rc)

    # the whole data directory read-only at start
    names = sorted(os.listdir(data))
    sums = {n: F.sha256_file(os.path.join(data, n)) for n in names
            if os.path.isfile(os.path.join(data, n))}
    ok, err = ro_bind(data)
    if not ok:
        F.failed("faults_ro_bind_datadir", err)
        return
    started = dmn.start(timeout=10)
    if started:
        dmn.stop()
    log = open(dmn.log).read().splitlines()[-2:]
    F.check("faults_ro_datadir_refused", not started and dmn.proc.returncode not in (0, None)
            and any("Read-only" in l for l in log), "started=%s rc=%s log=%s" %
            (started, dmn.proc.returncode, log))
    umount(data)
    same = sorted(os.listdir(data)) == names and all(
        F.sha256_file(os.path.join(data, n)) == s for n, s in sums.items())
    F.check("faults_ro_datadir_untouched", same, "files changed")


def main():
    exe, work = sys.argv[1], sys.argv[2]
    os.makedirs(work, exist_ok=True)
    full = os.path.join(work, "tmpfs")
    os.makedirs(full, exist_ok=True)
    ok, err = mount("-t", "tmpfs", "-o", "size=2m", "tmpfs", full)
    if not ok:
        print("SKIP faults_storage: cannot mount a tmpfs (%s)" % err, flush=True)
        return
    try:
        disk_full(exe, work, full)
        unwritable(exe, work, full)
    finally:
        for m in reversed(list(MOUNTS)):
            umount(m)
    F.finish()


if __name__ == "__main__":
    main()
