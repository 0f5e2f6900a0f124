#!/usr/bin/python3
"""ui_test.py - drives the dashboard in headless Chromium (Debian's chromium,
chromium-driver and python3-selenium) against real bvhoptd daemons started by
tests/server/test_ui.sh:

  ui_test.py URL TOKEN_URL TOKEN MESH BAD_FILE BIG_FILE OUT_DIR

URL is a daemon without a token (upload cap below BIG_FILE's size),
TOKEN_URL one started with --token TOKEN. Prints PASS / FAIL lines.

Flows: load /, upload MESH through the form, submit a 3 s job and see the
cost curve grow at least 3 times while the job runs (the event stream is
live); the final images; download the BVH (JSON and binary) and compare its
bytes with the API's; cancel a second job from its page; Compare two jobs and
check every number against the JSON API, sort and CSV export; bad input (a
wrong file type and an oversized file show the server's error in the page,
which keeps working; unknown job and page -> the not-found view); the 390 x 844
layout; and the --token flow (nothing but the token form without the token,
everything with it, the token kept in sessionStorage).

Any JavaScript console error fails, and so does any request to another host
or any failed request that the step did not expect. Screenshots go to OUT_DIR
and are checked not to be blank.
"""
import json
import os
import shutil
import struct
import sys
import tempfile
import time
import urllib.error
import urllib.parse
import urllib.request
import zlib

from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By

URL, TURL, TOKEN = sys.argv[1:4]
MESH, BAD, BIG, OUT = [os.path.realpath(x) for x in sys.argv[4:8]]  # chromedriver wants canonical paths
T0 = time.time()
FAILS = 0
FLAGS = ("--headless --no-sandbox --disable-gpu --disable-quic --no-first-run "
         "--disable-background-networking --disable-component-update --disable-sync "
         "--disable-features=Translate,MediaRouter,OptimizationHints --metrics-recording-only "
         "--no-default-browser-check --password-store=basic").split()


def ok(name):
    print("PASS ui: %s (at %.1f s)" % (name, time.time() - T0), flush=True)


def bad(name, why):
    global FAILS
    FAILS += 1
    print("FAIL ui: %s: %s" % (name, why), flush=True)


def check(name, cond, why=""):
    if cond:
        ok(name)
    else:
        bad(name, why or "condition false")
    return cond


def api(base, path, token=None, raw=False):
    rq = urllib.request.Request(base + path)
    if token:
        rq.add_header("Authorization", "Bearer " + token)
    try:
        with urllib.request.urlopen(rq, timeout=30) as r:
            body = r.read()
            return r.status, (body if raw else json.loads(body))
    except urllib.error.HTTPError as e:
        body = e.read()
        return e.code, (body if raw else json.loads(body or b"null"))


def api_post(base, path, body, token=None):
    rq = urllib.request.Request(base + path, data=json.dumps(body).encode(), method="POST")
    rq.add_header("Content-Type", "application/json")
    if token:
        rq.add_header("Authorization", "Bearer " + token)
    with urllib.request.urlopen(rq, timeout=30) as r:
        return json.loads(r.read())


def wait(fn, timeout=30, step=0.05):
    t = time.time() + timeout
    while time.time() < t:
        try:
            v = fn()
            if v:
                return v
        except Exception:
            pass
        time.sleep(step)
    return None


# ---------- screenshots: a small PNG decoder, enough for Chromium's output ----------

def png_pixels(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w = 8, b"", 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        chunk = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, hgt, depth, ctype = struct.unpack(">IIBB", chunk[:10])
            assert depth == 8 and ctype in (2, 6)
            bpp = 3 if ctype == 2 else 4
        elif kind == b"IDAT":
            idat += chunk
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = w * bpp
    prev = bytearray(stride)
    rows = []
    i = 0
    while i < len(raw):
        f = raw[i]
        line = bytearray(raw[i + 1:i + 1 + stride])
        i += 1 + stride
        for x in range(stride):
            a = line[x - bpp] if x >= bpp else 0
            b = prev[x]
            c = prev[x - bpp] if x >= bpp else 0
            if f == 1:
                line[x] = (line[x] + a) & 255
            elif f == 2:
                line[x] = (line[x] + b) & 255
            elif f == 3:
                line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return w, bpp, rows


def shot(d, name):
    path = os.path.join(OUT, name + ".png")
    d.save_screenshot(path)
    w, bpp, rows = png_pixels(path)
    colours = {}
    for r in rows[::4]:
        for x in range(0, len(r), bpp * 4):
            colours[r[x:x + 3]] = colours.get(r[x:x + 3], 0) + 1
    total = sum(colours.values())
    top = max(colours.values())
    check("screenshot %s is not blank (%d colours, %.0f %% background)" %
          (name, len(colours), 100.0 * top / total),
          len(colours) >= 8 and top < 0.97 * total, "looks blank")


# ---------- the browser ----------

def browser(prof, dl):
    o = webdriver.ChromeOptions()
    for a in FLAGS:
        o.add_argument(a)
    o.add_argument("--user-data-dir=" + prof)
    o.add_argument("--window-size=1280,800")
    o.binary_location = "/usr/bin/chromium"
    o.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    o.add_experimental_option("prefs", {"download.default_directory": dl,
                                        "download.prompt_for_download": False})
    d = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=o)
    d.execute_cdp_cmd("Browser.setDownloadBehavior", {"behavior": "allow", "downloadPath": dl})
    d.set_script_timeout(30)
    return d


ALLOWED_HOSTS = {urllib.parse.urlsplit(URL).netloc, urllib.parse.urlsplit(TURL).netloc}


def logs(d, step, expect_status=()):
    """Fails on JS console errors, requests to other hosts and failed
    requests other than the expected statuses."""
    errs = []
    for e in d.get_log("browser"):
        if e["level"] != "SEVERE":
            continue
        msg = e["message"]
        if e.get("source") == "network" and any(
                "status of %d" % s in msg for s in expect_status):
            continue
        errs.append(msg[:300])
    hosts = set()
    for e in d.get_log("performance"):
        m = json.loads(e["message"])["message"]
        if m.get("method") == "Network.requestWillBeSent":
            u = m["params"]["request"]["url"]
            sp = urllib.parse.urlsplit(u)
            if sp.scheme in ("blob", "data", "about", "chrome", "devtools"):
                continue
            if sp.netloc not in ALLOWED_HOSTS:
                hosts.add(u[:200])
    check(step + ": no console errors", not errs, "; ".join(errs))
    check(step + ": no request to another host", not hosts, ", ".join(sorted(hosts)))


def text(d, css):
    return d.find_element(By.CSS_SELECTOR, css).text


def attr(d, css, a):
    return d.find_element(By.CSS_SELECTOR, css).get_attribute(a)


def goto(d, base, frag):
    d.get(base + "/" + frag)
    wait(lambda: d.execute_script("return document.readyState") == "complete", 10)


def upload(d, path):
    """Picks path in the file input; returns the new mesh id or the error text."""
    before = int(attr(d, "#upload-msg", "data-uploads"))
    d.find_element(By.ID, "mesh-file").send_keys(path)
    wait(lambda: int(attr(d, "#upload-msg", "data-uploads")) > before, 60)
    okp = d.find_elements(By.CSS_SELECTOR, "#upload-msg .ok")
    if okp:
        return "ok", okp[0].get_attribute("data-mesh")
    return "error", text(d, "#upload-msg .error")


def set_field(d, path, value):
    el = d.find_element(By.ID, "p-" + path.replace(".", "-"))
    if el.tag_name == "select":
        d.execute_script("arguments[0].value = arguments[1]; arguments[0].dispatchEvent(new Event('change'))",
                         el, json.dumps(value) if not isinstance(value, bool) else ("true" if value else "false"))
    else:
        el.clear()
        el.send_keys(str(value))


def submit_form(d):
    d.find_element(By.ID, "submit-job").click()
    got = wait(lambda: "/jobs/j_" in d.current_url, 20)
    return d.current_url.rsplit("/", 1)[-1] if got else None


def wait_done(base, jid, token=None, timeout=60):
    return wait(lambda: api(base, "/v1/jobs/" + jid, token)[1]["status"] in
                ("done", "failed", "cancelled", "interrupted"), timeout, 0.1)


def downloaded(dl, name, timeout=20):
    p = os.path.join(dl, name)
    return wait(lambda: os.path.exists(p) and not os.path.exists(p + ".crdownload") and
                os.path.getsize(p) > 0 and p, timeout)


def flow_main(d, dl):
    # 1. the page loads
    goto(d, URL, "")
    check("jobs view at /", wait(lambda: text(d, "h1") == "Jobs", 15), d.page_source[:200])
    hdr = urllib.request.urlopen(URL + "/", timeout=10).headers
    csp = hdr.get("Content-Security-Policy", "")
    check("CSP without inline script or eval, nosniff",
          "script-src 'self'" in csp and "unsafe" not in csp and
          hdr.get("X-Content-Type-Options") == "nosniff", csp)
    size = sum(len(urllib.request.urlopen(URL + u, timeout=10).read()) for u in
               ["/"] + [s.get_attribute("src").split(URL, 1)[1] for s in
                        d.find_elements(By.CSS_SELECTOR, "script[src]")] + ["/ui/app.css", "/ui/icon.svg"])
    check("whole page with every asset is %d bytes (< 150 KB)" % size, size < 150 * 1024)
    shot(d, "jobs")
    logs(d, "jobs view")

    # 2. bad input on upload, then the real upload
    goto(d, URL, "#/submit")
    wait(lambda: d.find_element(By.ID, "p-termination-time_limit_s"), 15)
    kind, msg = upload(d, BAD)
    check("wrong file type shows the server's error", kind == "error" and "unsupported_format" in msg, msg)
    kind, msg = upload(d, BIG)
    check("oversized file shows the server's error", kind == "error" and "payload_too_large" in msg, msg)
    kind, mesh = upload(d, MESH)
    check("mesh uploaded through the form after the errors", kind == "ok" and mesh.startswith("m_"), mesh)
    check("upload progress bar at 100 %", attr(d, "#upload-progress", "value") == "100")
    labels = d.execute_script("""
        return Array.from(document.querySelectorAll('input, select')).filter(function (e) {
          return !(e.labels && e.labels.length) && !e.getAttribute('aria-label') && e.type !== 'hidden';
        }).map(function (e) { return e.id || e.outerHTML.slice(0, 60); });""")
    check("every form control has a label", not labels, ", ".join(labels))
    st, schema = api(URL, "/v1/schema/job_request.schema.json")
    fields = d.execute_script("return Array.from(document.querySelectorAll('#job-form [id^=p-]')).map(function (e) { return e.id; })")
    check("form fields come from the served schema (%d fields)" % len(fields),
          st == 200 and "p-termination-time_limit_s" in fields and "p-optimizer-selection" in fields and
          "p-render-width" in fields and "p-seed" in fields, str(fields))
    set_field(d, "termination.time_limit_s", 3)
    set_field(d, "termination.max_iterations", 0)
    set_field(d, "termination.converge.epsilon", 0)
    set_field(d, "render.width", 160)
    set_field(d, "render.height", 120)
    set_field(d, "render.heatmap", True)
    shot(d, "submit")
    logs(d, "submit view", expect_status=(413, 415))

    # 3. submit and watch the curve grow while the job runs
    jid = submit_form(d)
    if not check("submitted; the page went to the job", jid and jid.startswith("j_"), d.current_url):
        return None
    seen = []
    status = None
    t_end = time.time() + 40
    while time.time() < t_end:
        try:
            status = attr(d, "#job-status", "data-status")
            n = int(attr(d, "#plot-iterations svg", "data-points"))
        except Exception:
            time.sleep(0.05)
            continue
        if status == "done":
            break
        if status == "running" and n and (not seen or n > seen[-1]):
            seen.append(n)
        time.sleep(0.05)
    check("cost curve grew %d times while the job ran (live stream)" % len(seen), len(seen) >= 3, str(seen))
    check("job done in the page", status == "done", str(status))
    st, hist = api(URL, "/v1/jobs/%s/history" % jid)
    npts = wait(lambda: int(attr(d, "#plot-iterations svg", "data-points")) == len(hist["history"]), 10)
    check("final curve has every history row (%d)" % len(hist["history"]), npts,
          attr(d, "#plot-iterations svg", "data-points"))
    st, job = api(URL, "/v1/jobs/" + jid)
    stop = job["result"]["optimize"]["stop_reason"]
    check("stop reason shown (%s)" % stop, wait(lambda: stop in text(d, "#stop-reason"), 10), text(d, "#stop-reason"))
    imgs = wait(lambda: d.execute_script(
        "var a = document.getElementById('img-image'), b = document.getElementById('img-heatmap'),"
        " c = document.getElementById('img-heatmap_before');"
        "return a && b && c && a.complete && b.complete && c.complete && a.naturalWidth === 160 &&"
        " b.naturalWidth === 160 && c.naturalWidth === 160"), 15)
    check("image and heat maps before and after shown", imgs)
    rows = d.find_elements(By.CSS_SELECTOR, "#render-table tbody tr")
    check("render statistics table (%d rows)" % len(rows), len(rows) >= 10)
    shot(d, "job")

    # 4. downloads: the BVH as the API serves it
    for suffix, q in ((".bvh.json", ""), (".bvh", "?format=binary")):
        name = jid + suffix
        d.find_element(By.CSS_SELECTOR, "button[data-download='%s']" % name).click()
        p = downloaded(dl, name)
        st, want = api(URL, "/v1/jobs/%s/bvh%s" % (jid, q), raw=True)
        check("downloaded %s equals the API's bytes (%d bytes)" % (name, len(want)),
              p and open(p, "rb").read() == want, "missing" if not p else "differs")
    d.find_element(By.CSS_SELECTOR, "button[data-download='%s.history.csv']" % jid).click()
    p = downloaded(dl, jid + ".history.csv")
    st, want = api(URL, "/v1/jobs/%s/history?format=csv" % jid, raw=True)
    check("downloaded history CSV equals the API's", p and open(p, "rb").read() == want)
    logs(d, "job view")

    # 5. cancel a second job from its page
    j2 = api_post(URL, "/v1/jobs", {"mesh_id": mesh, "termination": {"time_limit_s": 30,
                                                                     "max_iterations": 0}})["id"]
    goto(d, URL, "#/jobs/" + j2)
    wait(lambda: attr(d, "#job-status", "data-status") == "running", 20)
    d.find_element(By.ID, "cancel-job").click()
    got = wait(lambda: attr(d, "#job-status", "data-status") == "cancelled", 20)
    check("second job cancelled from its page", got and api(URL, "/v1/jobs/" + j2)[1]["status"] == "cancelled",
          attr(d, "#job-status", "data-status"))
    check("cancel button disabled once cancelled", not d.find_element(By.ID, "cancel-job").is_enabled())
    shot(d, "job-cancelled")
    logs(d, "cancel")

    # 6. compare two jobs: every number against the JSON API
    j3 = api_post(URL, "/v1/jobs", {"mesh_id": mesh, "builder": "median", "seed": 7,
                                    "termination": {"time_limit_s": 1}, "render": {"width": 64, "height": 48}})["id"]
    wait_done(URL, j3)
    goto(d, URL, "#/compare?ids=%s,%s" % (jid, j3))
    wait(lambda: len(d.find_elements(By.CSS_SELECTOR, "#compare-table tbody tr")) == 2, 15)
    paths = {"triangles": "result.mesh.triangles", "cost_before": "result.build.cost",
             "cost_after": "result.final.cost", "build_s": "result.build.seconds",
             "optimize_s": "result.optimize.seconds", "iterations": "result.optimize.iterations",
             "render_gain_pct": "result.render.improvement_pct"}
    mism, checked = [], 0
    for tr in d.find_elements(By.CSS_SELECTOR, "#compare-table tbody tr"):
        rid = tr.get_attribute("data-job")
        jj = api(URL, "/v1/jobs/" + rid)[1]
        for td in tr.find_elements(By.CSS_SELECTOR, "td[data-value]"):
            key = td.get_attribute("data-key")
            if key == "reduction_pct":
                b, a = jj["result"]["build"]["cost"], jj["result"]["final"]["cost"]
                want = 100 * (b - a) / b
            else:
                want = jj
                for k in paths[key].split("."):
                    want = want[k]
            got = float(td.get_attribute("data-value"))
            shown = float(td.text)
            checked += 1
            if (got != want if key != "reduction_pct" else abs(got - want) > 1e-12 * max(1, abs(want))) or \
                    abs(shown - float("%.6g" % want)) > 1e-9 * max(1, abs(want)):
                mism.append("%s %s: shown %s, data %s, API %r" % (rid, key, td.text, got, want))
        scene = tr.find_element(By.CSS_SELECTOR, "td[data-key=scene]").text
        mname = api(URL, "/v1/meshes/" + jj["mesh_id"])[1]["name"] or jj["mesh_id"]
        if scene != mname:
            mism.append("%s scene %s != %s" % (rid, scene, mname))
    check("compare table: %d numbers equal the JSON API" % checked, checked >= 16 and not mism, "; ".join(mism))
    d.find_element(By.CSS_SELECTOR, "button.sort[data-key=cost_before]").click()
    vals = [float(x.get_attribute("data-value")) for x in
            d.find_elements(By.CSS_SELECTOR, "#compare-table tbody td[data-key=cost_before]")]
    check("sorting by cost before", vals == sorted(vals), str(vals))
    d.find_element(By.CSS_SELECTOR, "button.sort[data-key=cost_before]").click()
    vals = [float(x.get_attribute("data-value")) for x in
            d.find_elements(By.CSS_SELECTOR, "#compare-table tbody td[data-key=cost_before]")]
    check("sorting descending on a second press", vals == sorted(vals, reverse=True), str(vals))
    d.find_element(By.ID, "export-csv").click()
    p = downloaded(dl, "bvhopt-compare.csv")
    lines = open(p).read().splitlines() if p else []
    check("CSV export: header and two rows", len(lines) == 3 and lines[0].startswith("job,scene,triangles"),
          str(lines[:1]))
    n = sum(len(api(URL, "/v1/jobs/%s/history" % x)[1]["history"]) for x in (jid, j3))
    got = wait(lambda: int(attr(d, "#compare-cost svg", "data-points")) == n and
               int(attr(d, "#compare-time svg", "data-points")) == n, 10)
    check("overlaid curves hold both jobs' histories (%d points)" % n, got)
    shot(d, "compare")
    logs(d, "compare view")

    # 7. the jobs list: filter in the URL
    goto(d, URL, "#/jobs?status=cancelled")
    got = wait(lambda: [r.get_attribute("data-job") for r in d.find_elements(By.CSS_SELECTOR, "#jobs-table tbody tr[data-job]")] == [j2], 10)
    check("jobs list filtered by status from the URL", got)
    d.execute_script("var s = document.getElementById('f-status'); s.value = 'done'; s.dispatchEvent(new Event('change'))")
    got = wait(lambda: "status=done" in d.current_url and
               set(r.get_attribute("data-job") for r in d.find_elements(By.CSS_SELECTOR, "#jobs-table tbody tr[data-job]")) == {jid, j3}, 10)
    check("status filter changes the URL and the list", got, d.current_url)
    logs(d, "jobs list")

    # 7b. a batch opened directly in the compare view: every number as GET .../table
    b = api_post(URL, "/v1/batches", {"mesh_ids": [mesh], "params": {
        "seed": 5, "termination": {"max_iterations": 30}, "render": {"width": 32, "height": 24}}})
    bid, bjob = b["id"], b["jobs"][0]
    wait_done(URL, bjob)
    goto(d, URL, "#/compare")
    link = wait(lambda: d.find_elements(By.CSS_SELECTOR, "#batch-list a[data-batch='%s']" % bid), 15)
    if link:
        link[0].click()
    got = wait(lambda: "batch=" + bid in d.current_url and
               len(d.find_elements(By.CSS_SELECTOR, "#compare-table tbody tr")) == 1, 15)
    table = api(URL, "/v1/batches/%s/table" % bid)[1]
    mism, checked = [], 0
    for tr in d.find_elements(By.CSS_SELECTOR, "#compare-table tbody tr"):
        row = [r for r in table["rows"] if r["job_id"] == tr.get_attribute("data-job")]
        for td in tr.find_elements(By.CSS_SELECTOR, "td[data-value]"):
            key = td.get_attribute("data-key")
            want = row[0][key] if row else None
            val = td.get_attribute("data-value")
            checked += 1
            if want is None and val != "" or want is not None and float(val) != want:
                mism.append("%s: data %s, table %r" % (key, val, want))
    check("compare view opens a batch from the picker: %d numbers equal GET /v1/batches/{id}/table"
          % checked, got and checked >= 12 and not mism, "; ".join(mism) or d.current_url)
    goto(d, URL, "#/jobs/" + bjob)
    got = wait(lambda: d.find_elements(By.CSS_SELECTOR, "#job-batch"), 15)
    check("a batch's job links to its batch", got and
          d.find_element(By.ID, "job-batch").get_attribute("href").endswith("#/compare?batch=" + bid))
    shot(d, "compare-batch")
    logs(d, "compare batch")

    # 8. not found
    goto(d, URL, "#/jobs/j_aaaaaaaaaaaaaaaaaaaa")
    check("unknown job id: not-found view", wait(lambda: "no job" in text(d, ".notfound"), 10))
    shot(d, "notfound")
    goto(d, URL, "#/no/such/page")
    check("unknown page: not-found view", wait(lambda: text(d, "h1") == "Not found", 10))
    logs(d, "not found", expect_status=(404,))

    # 9. keyboard: the nav and the job page's controls are reachable with Tab
    goto(d, URL, "#/jobs/" + jid)
    wait(lambda: d.find_elements(By.CSS_SELECTOR, "#downloads button"), 15)
    from selenium.webdriver.common.keys import Keys
    reached = set()
    d.execute_script("document.querySelector('.skip').focus()")
    for _ in range(60):
        el = d.switch_to.active_element
        reached.add(el.get_attribute("id") or el.text)
        if el.text.startswith("BVH"):
            break
        el.send_keys(Keys.TAB)
    check("Tab reaches the navigation and the downloads", "Submit" in reached and
          any(str(x).startswith("BVH") for x in reached), str(sorted(map(str, reached)))[:300])

    # 10. small screen
    d.set_window_size(390, 844)
    goto(d, URL, "#/jobs/" + jid)
    wait(lambda: d.find_elements(By.CSS_SELECTOR, "#downloads button"), 15)
    over = d.execute_script("return document.documentElement.scrollWidth - window.innerWidth")
    check("390 x 844: no horizontal page scroll (%d px over)" % over, over <= 0)
    shot(d, "job-390x844")
    goto(d, URL, "#/submit")
    wait(lambda: d.find_element(By.ID, "p-seed"), 15)
    over = d.execute_script("return document.documentElement.scrollWidth - window.innerWidth")
    check("390 x 844 submit form fits (%d px over)" % over, over <= 0)
    d.set_window_size(1280, 800)
    logs(d, "small screen")
    return jid


def flow_token(d):
    st, _ = api(TURL, "/v1/jobs")
    check("token daemon: API answers 401 without the token", st == 401)
    goto(d, TURL, "")
    check("token form shown", wait(lambda: d.find_element(By.ID, "token-panel").is_displayed(), 15))
    check("no job data without the token", not d.find_elements(By.CSS_SELECTOR, "#jobs-table tbody tr[data-job]"))
    shot(d, "token-form")
    inp = d.find_element(By.ID, "token-input")
    inp.send_keys("wrong-token")
    d.find_element(By.CSS_SELECTOR, "#token-form button").click()
    check("wrong token: asked again", wait(lambda: d.find_element(By.ID, "token-panel").is_displayed() and
                                           "rejected" in text(d, "#token-msg"), 10))
    inp.send_keys(TOKEN)
    d.find_element(By.CSS_SELECTOR, "#token-form button").click()
    check("with the token: the jobs view", wait(lambda: not d.find_element(By.ID, "token-panel").is_displayed() and
                                                d.find_elements(By.ID, "jobs-table"), 10))
    check("token kept in sessionStorage",
          d.execute_script("return sessionStorage.getItem('bvhopt.token')") == TOKEN)
    goto(d, TURL, "#/submit")
    wait(lambda: d.find_element(By.ID, "p-termination-time_limit_s"), 15)
    check("asked only once (token form hidden after reload)", not d.find_element(By.ID, "token-panel").is_displayed())
    kind, mesh = upload(d, MESH)
    check("token: upload", kind == "ok", mesh)
    set_field(d, "termination.time_limit_s", 1)
    set_field(d, "render.width", 96)
    set_field(d, "render.height", 64)
    jid = submit_form(d)
    check("token: job submitted", jid)
    got = wait(lambda: attr(d, "#job-status", "data-status") == "done", 40)
    check("token: the event stream brought the job to done", got)
    imgs = wait(lambda: d.execute_script(
        "var a = document.getElementById('img-image'); return a && a.complete && a.naturalWidth === 96"), 15)
    check("token: image fetched with the token", imgs)
    st, hist = api(TURL, "/v1/jobs/%s/history" % jid, TOKEN)
    got = wait(lambda: int(attr(d, "#plot-iterations svg", "data-points")) == len(hist["history"]), 10)
    check("token: curve has every history row", got)
    shot(d, "token-job")
    logs(d, "token flow", expect_status=(401,))


def main():
    os.makedirs(OUT, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="bvhopt-ui-")
    dl = os.path.join(tmp, "downloads")
    os.makedirs(dl)
    d = None
    try:
        d = browser(os.path.join(tmp, "profile"), dl)
        t0 = time.time()
        flow_main(d, dl)
        flow_token(d)
        print("ui: flows took %.1f s" % (time.time() - t0))
    except Exception as e:
        import traceback
        traceback.print_exc()
        bad("driver", "%s: %s" % (type(e).__name__, str(e)[:300]))
        if d:
            try:
                d.save_screenshot(os.path.join(OUT, "failure.png"))
            except Exception:
                pass
    finally:
        if d:
            d.quit()
        shutil.rmtree(tmp, ignore_errors=True)
    sys.exit(1 if FAILS else 0)


if __name__ == "__main__":
    main()
