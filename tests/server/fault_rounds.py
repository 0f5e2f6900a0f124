#!/usr/bin/env python3
"""fault_rounds.py - seeded kill -9 rounds against bvhoptd (test_faults.sh).

usage: fault_rounds.py BVHOPTD WORKDIR ROUNDS SEED

Every round starts the daemon on the same data directory, runs uploads
(raw and multipart, sent in slow pieces), job submissions (short jobs that
finish and write results all the time, with and without images, and a few
long ones) and a poller that fetches the results of every job that reports
`done`; then the daemon dies with SIGKILL at a point chosen by the round's
seeded RNG: either at a random moment (kill -9 from outside) or at one of
the named crash points of server/faultpt.h, at its Nth pass (the daemon
SIGKILLs itself there, BVHOPTD_CRASH_AT). Even rounds take the crash points
in a seeded order (20 rounds visit all 10 points), odd rounds kill at a
seeded random moment. Then:

  - the database as the crash left it passes PRAGMA integrity_check and
    foreign_key_check; every mesh row has its complete file (size, SHA-256),
    every done job its result files, no other job claims files;
  - after a restart: every mesh and job the daemon acknowledged (201/200/202)
    is there; every job that was reported done is still done and returns the
    same bytes for its result summary, history, BVH (binary) and image; jobs
    running at the crash follow the expired-lease rule (schema/README.md:
    re-queued and run to `done` while attempts < max_attempts, else
    `interrupted` with every attempt used), jobs queued at the crash run to
    `done`; once idle, no file lacks its row and tmp/ is empty.

Rounds accumulate: round k re-checks the results of all earlier rounds.

With BVHOPT_TEST_DB set (test_pg_faults.sh) the daemons run on that
PostgreSQL database (--db, one-second leases) and the store is checked in
the database (faultlib.checkstore_pg: every blob complete, none orphaned);
the crash points are those the PostgreSQL back end passes."""
import json
import os
import random
import sys
import threading
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import faultlib as F  # noqa: E402

POINTS = ["upload_chunk", "mesh_renamed", "mesh_committed", "job_committed", "job_claimed",
          "history_tx", "result_written", "result_renamed", "finish_tx", "job_finished"]
DB = os.environ.get("BVHOPT_TEST_DB")
if DB:  # no result files: outputs are written inside the finishing transaction
    POINTS = [p for p in POINTS if p not in ("result_written", "result_renamed")]
checkstore = F.checkstore_pg if DB else F.checkstore


class World:
    """What the clients were told, across rounds."""

    def __init__(self):
        self.lock = threading.Lock()
        self.meshes = {}        # acknowledged mesh id -> sha256
        self.jobs = set()       # acknowledged job ids
        self.reported_done = set()
        self.ledger = {}        # job id -> {"result", "history", "bvh", "image"}
        self.nuploads = self.nsubmits = 0


def uploader(port, w, rng, stop, tag):
    k = 0
    while not stop.is_set():
        k += 1
        body = F.sphere_obj(rng.choice([300, 800, 2000, 6000]), "%s-%d" % (tag, k))
        piece = rng.choice([8192, 32768])
        if rng.random() < 0.7:
            r = F.try_request(port, "POST", "/v1/meshes", F.chunks(body, piece, 0.002),
                              {"Content-Type": "model/obj", "Content-Length": str(len(body))})
        else:  # one-call multipart job: mesh and parameters
            b = "----faultbnd%d" % k
            params = json.dumps({"termination": {"max_iterations": rng.randint(5, 40)},
                                 "seed": k})
            mp = ("--%s\r\nContent-Disposition: form-data; name=\"params\"\r\n\r\n%s\r\n"
                  "--%s\r\nContent-Disposition: form-data; name=\"mesh\"; filename=\"m.obj\""
                  "\r\nContent-Type: model/obj\r\n\r\n" % (b, params, b)).encode() + body + \
                ("\r\n--%s--\r\n" % b).encode()
            r = F.try_request(port, "POST", "/v1/jobs", F.chunks(mp, piece, 0.002),
                              {"Content-Type": "multipart/form-data; boundary=" + b,
                               "Content-Length": str(len(mp))})
            if r and r.status == 202:
                d = r.json()
                with w.lock:
                    w.jobs.add(d["id"])
                    w.nsubmits += 1
                mr = F.try_request(port, "GET", "/v1/meshes/" + d["mesh_id"])
                if mr and mr.status == 200:
                    with w.lock:
                        w.meshes[d["mesh_id"]] = mr.json()["sha256"]
            continue
        if r is None:
            return
        if r.status in (200, 201):
            d = r.json()
            with w.lock:
                w.meshes[d["id"]] = d["sha256"]
                w.nuploads += 1


def submitter(port, w, rng, stop, nlong):
    k = 0
    while not stop.is_set():
        with w.lock:
            ids = sorted(w.meshes)
        if not ids:
            time.sleep(0.02)
            continue
        k += 1
        p = {"mesh_id": rng.choice(ids), "seed": rng.randint(1, 1000),
             "termination": {"max_iterations": rng.randint(5, 60)}}
        if rng.random() < 0.4:
            p["render"] = {"width": 32, "height": 24, "repeats": 1,
                           "heatmap": rng.random() < 0.5}
        if nlong[0] > 0 and rng.random() < 0.15:
            nlong[0] -= 1
            p["termination"] = {"max_iterations": 0, "time_limit_s": 1.5,
                                "converge": {"epsilon": 0}}
        r = F.try_request(port, "POST", "/v1/jobs", json.dumps(p).encode(),
                          {"Content-Type": "application/json"})
        if r is None:
            return
        if r.status == 202:
            with w.lock:
                w.jobs.add(r.json()["id"])
                w.nsubmits += 1
        time.sleep(rng.uniform(0.005, 0.04))


def fetch_results(port, jid, meta):
    """The bytes a client gets for a done job; None if any request failed."""
    out = {"result": json.dumps(meta.get("result"), sort_keys=True)}
    for key, path in (("history", "/history"), ("bvh", "/bvh?format=binary")):
        r = F.try_request(port, "GET", "/v1/jobs/%s%s" % (jid, path))
        if r is None or r.status != 200:
            return None
        out[key] = r.body
    out["image"] = None
    if "image" in (meta.get("links") or {}):
        r = F.try_request(port, "GET", "/v1/jobs/%s/image.png" % jid)
        if r is None or r.status != 200:
            return None
        out["image"] = r.body
    return out


def poller(port, w, stop):
    while not stop.is_set():
        with w.lock:
            todo = [j for j in w.jobs if j not in w.ledger]
        for jid in todo:
            r = F.try_request(port, "GET", "/v1/jobs/" + jid)
            if r is None:
                return
            d = r.json()
            if r.status == 200 and d and d.get("status") == "done":
                with w.lock:
                    w.reported_done.add(jid)
                res = fetch_results(port, jid, d)
                if res is None:
                    return
                with w.lock:
                    w.ledger[jid] = res
        time.sleep(0.02)


def one_round(exe, work, w, k, seed):
    rng = random.Random(seed * 7919 + k)
    name = "r%02d" % k
    data = os.path.join(work, "data")
    dmn = F.Daemon(exe, data, os.path.join(work, "daemon.log"),
                   ["--workers", "2", "--max-time-limit", "3", "--conn-timeout", "5"])
    if k % 2 == 0:  # even rounds walk a seeded shuffle of the crash points
        order = POINTS[:]
        random.Random(seed).shuffle(order)
        point = order[(k // 2) % len(order)]
        crash = "%s:%d" % (point, rng.randint(1, 3))
        how = "crash point " + crash
    else:
        crash = None
        at = rng.uniform(0.15, 1.8)
        how = "kill -9 after %.2f s" % at
    with open(dmn.log, "a") as f:
        f.write("==== fault round %d (seed %d): %s\n" % (k, seed, how))
    if not F.check("faults_%s_start" % name, dmn.start(crash), "daemon did not start"):
        return False
    port = dmn.port
    stop = threading.Event()
    nlong = [2]
    th = [threading.Thread(target=uploader, args=(port, w, random.Random(rng.random()), stop,
                                                  "%d-%d" % (seed, k))),
          threading.Thread(target=submitter, args=(port, w, random.Random(rng.random()), stop,
                                                   nlong)),
          threading.Thread(target=poller, args=(port, w, stop))]
    for t in th:
        t.daemon = True
        t.start()
    if crash:
        died = dmn.wait_exit(4.0)
        if not died:  # the point was not reached often enough: kill from outside
            how += " (not reached in 4 s: kill -9)"
    else:
        time.sleep(at)
    dmn.kill9()
    stop.set()
    for t in th:
        t.join(30)

    # 1. the directory exactly as the crash left it
    probs, snap = checkstore(data, os.path.join(work, "scratch"), clean=False)
    F.check("faults_%s_after_crash_consistent" % name, not probs,
            "%s: %s" % (how, "; ".join(probs)))
    was_running = [j for j, s in snap["jobs"].items() if s == "running"]
    was_queued = [j for j, s in snap["jobs"].items() if s == "queued"]

    # 2. restart, recovery
    dmn2 = F.Daemon(exe, data, dmn.log, ["--workers", "2", "--max-time-limit", "3"])
    if not F.check("faults_%s_restart" % name, dmn2.start(), "%s: no restart" % how):
        return False
    port = dmn2.port
    ok = True
    with w.lock:
        meshes, jobs = dict(w.meshes), set(w.jobs)
        done, ledger = set(w.reported_done), dict(w.ledger)
    miss = []
    for mid, sha in meshes.items():
        r = F.try_request(port, "GET", "/v1/meshes/" + mid)
        if r is None or r.status != 200 or r.json().get("sha256") != sha:
            miss.append(mid)
    ok &= F.check("faults_%s_acked_meshes_kept" % name, not miss,
                  "%s: %d of %d acknowledged meshes missing: %s" %
                  (how, len(miss), len(meshes), miss[:3]))
    # jobs in the crashed database the client may never have heard of (the
    # daemon died before answering) are checked as well
    final = F.wait_jobs_final(port, jobs | set(was_running) | set(was_queued), 60)
    missing = [j for j in jobs if final.get(j) is None]
    ok &= F.check("faults_%s_acked_jobs_kept" % name, not missing,
                  "%s: %d acknowledged jobs missing: %s" % (how, len(missing), missing[:3]))
    def lease_rule(j):
        r = F.try_request(port, "GET", "/v1/jobs/" + j)
        d = r.json() if r is not None and r.status == 200 else {}
        a, m = d.get("attempts"), d.get("max_attempts")
        return (final.get(j) == "done" and a is not None and a >= 2) or \
            (final.get(j) == "interrupted" and a is not None and a == m)
    bad = [j for j in was_running if not lease_rule(j)]
    ok &= F.check("faults_%s_running_lease_rule" % name, not bad,
                  "%s: %s" % (how, [(j, final.get(j)) for j in bad][:3]))
    bad = [j for j in was_queued if final.get(j) != "done"]
    ok &= F.check("faults_%s_queued_run" % name, not bad,
                  "%s: %s" % (how, [(j, final.get(j)) for j in bad][:3]))
    notdone = [j for j in done if final.get(j) != "done"]
    diff = []
    for jid, old in ledger.items():
        r = F.try_request(port, "GET", "/v1/jobs/" + jid)
        new = fetch_results(port, jid, r.json()) if r and r.status == 200 else None
        if new != old:
            diff.append(jid if new is None else
                        "%s(%s)" % (jid, ",".join(k for k in old if old[k] != new[k])))
    ok &= F.check("faults_%s_done_results_identical" % name, not notdone and not diff,
                  "%s: no longer done %s; differ %s" % (how, notdone[:3], diff[:3]))
    # 3. idle again: the clean-up left nothing half-present
    probs, _ = checkstore(data, os.path.join(work, "scratch"), clean=True)
    ok &= F.check("faults_%s_after_restart_clean" % name, not probs,
                  "%s: %s" % (how, "; ".join(probs)))
    rc = dmn2.stop()
    ok &= F.check("faults_%s_clean_exit" % name, rc == 0, "exit status %s" % rc)
    print("# round %d: %s; %d meshes, %d jobs, %d done results kept so far" %
          (k, how, len(meshes), len(jobs), len(ledger)), flush=True)
    return ok


def main():
    exe, work, rounds, seed = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    os.makedirs(work, exist_ok=True)
    w = World()
    for k in range(rounds):
        one_round(exe, work, w, k, seed)
    F.check("faults_kill9_rounds_%d_seed_%d" % (rounds, seed), F.FAILS == 0,
            "%d checks failed (log %s)" % (F.FAILS, os.path.join(work, "daemon.log")))
    F.finish()


if __name__ == "__main__":
    main()
