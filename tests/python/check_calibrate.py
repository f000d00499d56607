#!/usr/bin/env python3
"""CI check of the calibration pipeline (issue 16), on the quick paper specs.

    tests/python/check_calibrate.py WORKDIR [--gearsweep BIN]

1. `scripts/calibrate.py specs` writes a 3-candidate screen from sweeps/paper/quick,
   `run` runs it and `score` scores every candidate through the frozen scorecard.
2. `profile` writes candidate 1 as a profile; the quick specs the screen copies are run
   under it (`gearsweep run --profile`) and scored by scripts/score-paper.py as a whole.
3. Both ways must give the same verdict on every screened claim: the screen's
   per-candidate reading of its zipped tables is the scorecard of a run under the
   candidate's values. And the profile's run tables must equal the screen's rows of
   candidate 1 bit for bit (a zipped job is the profiled job).
Exit 0 when all holds, 1 with the differences.
"""

import argparse
import csv
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import polars as pl

REPO = Path(__file__).resolve().parents[2]
CAL = REPO / "scripts" / "calibrate.py"
QUICK = REPO / "sweeps" / "paper" / "quick"


def sh(*args, **kw):
    print("+", " ".join(str(a) for a in args), flush=True)
    subprocess.run([str(a) for a in args], check=True, **kw)


# Columns that read the Lyapunov tangent vector, which MODEL.md section 11 seeds from the
# job id: a zipped job and the profiled job share everything else bit for bit.
LYAPUNOV_COLS = {"top_lyapunov", "top_lyapunov_err", "lyapunov_spectrum", "motion", "motion_n", "motion_groups",
                 "floquet_re", "floquet_im", "floquet_max", "message", "attractor"}


def check(w, n, k, gearsweep, env, cal):
    """Screen of n candidates from the quick specs; candidate k as a profile, run and scored."""
    py = sys.executable
    w.mkdir(parents=True, exist_ok=True)
    sh(py, CAL, "specs", "--n", n, "--seed", 7, "--paper", QUICK, "--out", w / "specs", env=env)
    sh(py, CAL, "run", w / "screen", "--specs", w / "specs", env=env)
    sh(py, CAL, "score", w / "screen", "--candidates", w / "specs/screen_candidates.csv", "--out", w / "screen/score",
       env=env, stdout=subprocess.DEVNULL)
    # The profile is found from the specs' directory: copy the quick specs beside it.
    study = w / "study"
    (study / "paper").mkdir(parents=True, exist_ok=True)
    sh(py, CAL, "profile", k, "ci_candidate", "--from", w / "screen/score.csv", "--out", study / "profiles", env=env)
    bad = []
    for paper, grid in cal.SCREEN:
        text = (QUICK / f"{paper}.toml").read_text()
        if grid is not None:  # the screen's own grid for this spec (Fig. 22's two ζ at Ω = 2.5)
            text = text.split("[grid]")[0] + "[grid]\n" + "".join(f"{a} = {v}\n" for a, v in grid.items()) + \
                "\n[outputs]" + text.split("[outputs]")[1]
        (study / "paper" / f"{paper}.toml").write_text(text)
        out = w / "profiled" / paper
        sh(gearsweep, "run", study / "paper" / f"{paper}.toml", "--profile", "ci_candidate", "--out", out, "--quiet",
           stdout=subprocess.DEVNULL)
        mine = pl.read_parquet(w / "screen" / f"screen_{paper}" / "runs.parquet")
        mine = mine.filter(pl.col("job_id") % n == k).sort("job_id")
        prof = pl.read_parquet(out / "runs.parquet").sort("job_id")
        skip = {"job_id", "elapsed_s"} | (LYAPUNOV_COLS if n > 1 else set())
        cols = [c for c in prof.columns if c not in skip and c in mine.columns]
        if mine.height != prof.height:
            bad.append(f"{paper}: {mine.height} screen rows vs {prof.height} profiled")
            continue
        for c in cols:
            x, y = mine[c], prof[c]
            if x.dtype == pl.Float64:
                same = (x.is_null() == y.is_null()).all() and (
                    x.fill_null(0).to_numpy().view("u8") == y.fill_null(0).to_numpy().view("u8")).all()
            else:
                same = x.equals(y)
            if not same:
                bad.append(f"n = {n}: {paper}: column {c} differs between the screen and the profiled run")
    if n == 1:
        # same job ids, so the same tangent vectors: the verdicts must agree claim by claim
        sh(py, REPO / "scripts" / "score-paper.py", w / "profiled", "--json", w / "profiled/score.json",
           stdout=subprocess.DEVNULL, env=env)
        whole = {r["id"]: r["result"] for r in json.load(open(w / "profiled/score.json"))["rows"]}
        with open(w / "screen/score.csv") as f:
            row = [r for r in csv.DictReader(f) if r["candidate"] == str(k)][0]
        for cid in cal.SCREEN_CLAIMS:
            # the screen counts a claim it cannot read (no ok job) as failed
            want = "FAIL" if whole.get(cid) == "n/a" else whole.get(cid)
            if want != row[cid]:
                bad.append(f"{cid}: screen says {row[cid]}, the scorecard of the profiled run says {whole.get(cid)}")
    return bad


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("work")
    ap.add_argument("--gearsweep", default=str(REPO / "target/release/gearsweep"))
    a = ap.parse_args()
    w = Path(a.work)
    env = {**os.environ, "GEARSWEEP": a.gearsweep}
    spec = importlib.util.spec_from_file_location("calibrate", CAL)
    cal = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cal)
    bad = check(w / "n3", 3, 1, a.gearsweep, env, cal) + check(w / "n1", 1, 0, a.gearsweep, env, cal)
    if bad:
        print("\n".join(bad))
        return 1
    print(f"calibration pipeline: a screen candidate's jobs equal the profiled run's bit for bit (but the "
          f"job-id-seeded Lyapunov columns when n > 1), and its {len(cal.SCREEN_CLAIMS)} screened verdicts equal "
          "the scorecard of the profiled run")
    return 0


if __name__ == "__main__":
    sys.exit(main())
