"""Issue 28: a report opened in a real browser (Debian's chromium, headless, driven by
Playwright for Python over the DevTools protocol; no browser is downloaded).

    python tests/browser/report_test.py DIR REPORT.html [--screenshot FILE.png]
        [--smoke] [--chromium /usr/bin/chromium]

Full mode (a bifurcation or Poincaré report with its poincare table): the number of
points drawn equals the rows of poincare.parquet; hovering one job's point shows that
job's runs row (job id, grid values, motion, motion_n, λ1, K, spread, bit for bit);
clicking it opens a panel whose Poincaré points are exactly that job's (xh, dxh) rows;
the page made no network request and logged no error; a screenshot is saved. --smoke
(any report): it opens, draws as many points or cells as its main view holds (the
poincare rows, the runs rows of a map, a [continue] run's converged branch points), and
logs no error nor request.
Exit 0 when every check holds, 1 with the failures listed.
"""

import argparse
import math
import pathlib
import subprocess
import sys
import time

import pyarrow.parquet as pq
from playwright.sync_api import sync_playwright

FLAGS = [
    "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-dev-shm-usage",
]


def same(a, b):
    """Equal as the engine wrote them: both missing (None / NaN) or bit-equal floats."""
    miss = lambda x: x is None or (isinstance(x, float) and math.isnan(x))
    if miss(a) or miss(b):
        return miss(a) and miss(b)
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    return float(a) == float(b)


def wait_for(page, predicate, seconds):
    """Polls `predicate` (a JavaScript function) from outside the page until it holds."""
    end = time.monotonic() + seconds
    while not page.evaluate(predicate):
        if time.monotonic() > end:
            raise TimeoutError(f"{predicate} did not hold within {seconds} s")
        time.sleep(0.05)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("report")
    ap.add_argument("--screenshot")
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    ap.add_argument("--gearsweep", help="the binary: run the panel's command and compare its summary with the runs row")
    a = ap.parse_args()
    d = pathlib.Path(a.dir)
    page_url = pathlib.Path(a.report).resolve().as_uri()
    runs = pq.read_table(d / "runs.parquet").to_pylist()
    by_job = {r["job_id"]: r for r in runs}
    poincare = pq.read_table(d / "poincare.parquet").to_pylist() if (d / "poincare.parquet").exists() else []
    failures = []
    requests, console_errors = [], []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=a.chromium, args=FLAGS, headless=True)
        # under the page's own Content-Security-Policy, as a user opens it: a script or a
        # style the policy blocks is a console error here, and a request the policy
        # blocks is a violation the page reports (Playwright's wait_for_function would
        # evaluate its predicate inside the page, which the policy forbids, so the test
        # polls from here)
        page = browser.new_page(viewport={"width": 1500, "height": 1000})
        page.add_init_script("document.addEventListener('securitypolicyviolation', e => (window.__csp = window.__csp || []).push(e.violatedDirective + ' ' + e.blockedURI))")
        page.on("request", lambda r: requests.append(r.url))
        page.on("console", lambda m: console_errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: console_errors.append(str(e)))
        t0 = time.monotonic()
        page.goto(page_url)
        wait_for(page, "() => !!(window.gsReport && (window.gsReport.ready || window.gsReport.errors.length))", 60)
        opened = time.monotonic() - t0
        errors = page.evaluate("window.gsReport.errors")
        failures += [f"page error: {e}" for e in errors]
        view = page.evaluate("window.gsReport.main && window.gsReport.main.view")
        drawn = page.evaluate("window.gsReport.main && window.gsReport.main.drawn")
        print(f"{a.report}: {view} view, {drawn} drawn, open and drawn in {opened:.2f} s")
        # what the view holds, from the Parquet tables and the selection the page shows
        # (one value of each other axis, and a direction for a map of both sweeps)
        sel = page.evaluate("window.gsReport.main.selection || {}")
        direction = page.evaluate("window.gsReport.main.direction || null")
        keep = {j for j, r in by_job.items()
                if all(same(r.get(c), v) for c, v in sel.items()) and (direction is None or r.get("direction") == direction)}
        print(f"  selection {sel or 'none'}{f', direction {direction}' if direction else ''}: {len(keep)} of {len(runs)} jobs")
        if view in ("bifurcation", "poincare"):
            rows = [r for r in poincare if r["job_id"] in keep]
            finite = sum(1 for r in rows if r["xh"] is not None and math.isfinite(r["xh"]))
            if drawn != len(rows) or finite != len(rows):
                failures.append(f"{drawn} points drawn, poincare.parquet has {len(rows)} rows of the selected jobs ({finite} finite)")
        elif view == "map":
            if drawn != len(keep):
                failures.append(f"{drawn} cells drawn, runs.parquet has {len(keep)} rows in the selection")
        elif view == "lines":
            if drawn != len(keep):
                failures.append(f"{drawn} points drawn, runs.parquet has {len(keep)} rows in the selection")
        elif view == "branches":
            rows = pq.read_table(d / "branches.parquet").to_pylist()
            ok = [r for r in rows if r["status"] == "ok" and r["response"] is not None and math.isfinite(r["response"])]
            if drawn != len(ok) or not ok:
                failures.append(f"{drawn} branch points drawn, branches.parquet has {len(ok)} converged points")
        if a.smoke:
            # every other view the menu offers opens and draws something, without error
            for v in page.eval_on_selector_all("#sel-view option", "os => os.map(o => o.value)"):
                if v == view:
                    continue
                page.select_option("#sel-view", v)
                got = page.evaluate("[window.gsReport.main.view, window.gsReport.main.drawn]")
                print(f"  view {v}: {got[1]} drawn")
                if got[0] != v or not got[1]:
                    failures.append(f"view {v}: {got}")
            page.select_option("#sel-view", view)
        if not a.smoke:
            if view not in ("bifurcation", "poincare"):
                failures.append(f"full mode needs a bifurcation or Poincaré report, not {view}")
            else:
                # the job in the middle of the line, its first recorded point
                jobs = sorted(by_job)
                job = jobs[len(jobs) // 2]
                px = page.evaluate(f"window.gsReport.main.pointPx({job}, 0)")
                page.mouse.move(px["x"], px["y"])
                wait_for(page, "() => window.gsReport.hover !== null", 5)
                hover = page.evaluate("window.gsReport.hover")
                shown = page.inner_text("#tip")
                row = by_job[job]
                if hover["job"] != job:
                    failures.append(f"hovered job {job}'s point, the page shows job {hover['job']}")
                else:
                    for k, v in hover["values"].items():
                        if not same(v, row.get(k)):
                            failures.append(f"hover of job {job}: {k} = {v}, its runs row has {row.get(k)}")
                    missing = [k for k in ("job_id", "motion", "motion_n", "top_lyapunov", "test01_K", "poincare_spread") if k not in hover["values"]]
                    if missing:
                        failures.append(f"hover does not show {missing}")
                    if str(job) not in shown or (row["motion"] or "–") not in shown:
                        failures.append(f"the tooltip's text does not name job {job} and its motion: {shown!r}")
                page.mouse.click(px["x"], px["y"])
                wait_for(page, f"() => !!(window.gsReport.panel && window.gsReport.panel.job === {job})", 5)
                pts = page.evaluate("window.gsReport.panel.points")
                mine = sorted((r["xh"], r["dxh"]) for r in poincare if r["job_id"] == job)
                if sorted(tuple(q) for q in pts) != mine:
                    failures.append(f"the panel of job {job} holds {len(pts)} points, not its {len(mine)} poincare rows (xh, dxh)")
                pd = page.evaluate("window.gsReport.panel.drawn")
                if pd != len(mine):
                    failures.append(f"the panel drew {pd} of job {job}'s {len(mine)} points")
                # the orbit's multipliers, as the runs row holds them (the leading six)
                shown_mu = page.evaluate(
                    "Array.from(document.querySelectorAll('#panel-multipliers tr')).slice(1).map(tr => tr.cells[1].innerText)"
                )
                want_mu = [f"{math.hypot(x, y):.6f}" for x, y in zip(row.get("floquet_re") or [], row.get("floquet_im") or [])][:6]
                if shown_mu != want_mu:
                    failures.append(f"the panel of job {job} lists |μ| {shown_mu}, its runs row {want_mu}")
                elif want_mu:
                    print(f"  panel of job {job}: its {len(want_mu)} leading multipliers as in the runs row")
                cmd = page.inner_text("#rerun")
                if not cmd.startswith("gearsweep single --system"):
                    failures.append(f"the panel's command: {cmd!r}")
                elif a.gearsweep:
                    # the command re-runs the job alone: its summary prints the runs row's
                    # exponent and RMS (to the summary's 6 decimals)
                    o = subprocess.run([a.gearsweep] + cmd.split()[1:], capture_output=True, text=True)
                    out = o.stdout.splitlines()
                    got = {
                        "top Lyapunov": next((l.split()[2] for l in out if l.startswith("top Lyapunov")), None),
                        "RMS of Xh": next((l.split()[6] for l in out if l.startswith("rms / std / mean Xh")), None),
                    }
                    want = {"top Lyapunov": f"{row['top_lyapunov']:.6f}", "RMS of Xh": f"{row['rms_xh']:.6f}"}
                    if o.returncode != 0 or got != want:
                        failures.append(f"{cmd}: exit {o.returncode}, printed {got}, the runs row has {want}; {o.stderr.strip()}")
                    else:
                        print(f"  {cmd}: λ1 and RMS as in the runs row")
                page.mouse.move(px["x"] + 2, px["y"] + 2)
        if a.screenshot:
            page.screenshot(path=a.screenshot, full_page=False)
        failures += [f"blocked by the page's policy: {v}" for v in page.evaluate("window.__csp || []")]
        browser.close()
    other = [u for u in requests if u != page_url and not u.startswith("data:") and not u.startswith("blob:")]
    failures += [f"network request: {u}" for u in other]
    failures += [f"console error: {e}" for e in console_errors]
    for f in failures:
        print("FAIL", f)
    if failures:
        sys.exit(1)
    print(f"{a.report}: ok")


if __name__ == "__main__":
    main()
