#!/usr/bin/env python3
"""The calibration search of issue 16: which physical set makes the paper's claims hold?

    scripts/calibrate.py specs  [--n 200] [--seed 16]   # writes sweeps/calibration/screen_*.toml
    scripts/calibrate.py run    ROOT                    # runs them into ROOT/<name> (resumable)
    scripts/calibrate.py score  ROOT [--out docs/scores/screen]   # one score per candidate
    scripts/calibrate.py profile K NAME [--from docs/scores/screen.csv]  # candidate K -> sweeps/profiles/NAME.toml
    scripts/calibrate.py robust PROFILE [--out sweeps/calibration]  # ±10 % specs around a profile

Stage 1 (the screen): a Latin hypercube of `--n` candidates over the parameters the paper
does not give (RANGES below, each with its source), every value the paper gives fixed.
Each candidate is one value of a `[grid.zip]` group added to a copy of the paper specs
whose claims are cheap (System I at Ω = 1.5 for three D, single and 100-period average;
the Table 1 speeds; System III at Ω = 1.5; Fig. 17's μm; Fig. 22's two ζ at Ω = 2.5).
The copies keep every run setting and output of the paper spec they come from.

Scoring reuses the frozen scorecard (scripts/score-paper.py) unchanged: for each
candidate the scorecard reads the screen tables restricted to that candidate's jobs,
so a candidate's claim is scored by exactly the rule the paper specs are scored by.
F3a (the backlash) reads `gearsweep plot` and depends on b0, G and N_f alone, not on the
dynamics: the screen leaves it to stage 2, as it does the long sweeps (Figs. 2, 16, 18,
19-21), which stage 2 scores on the full paper specs under the chosen profile.

Deterministic: the candidates follow from --seed (numpy's PCG64), and the engine's
results do not depend on threads or interruption. Needs numpy and polars.
"""

import argparse
import importlib.util
import json
import math
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import polars as pl

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
PAPER = REPO / "sweeps" / "paper"
CAL = REPO / "sweeps" / "calibration"

# The parameters the paper leaves to its reference [16] (its Tables 1-3), and the ranges
# searched. (name, low, high, log-uniform?, source). c_b and L are drawn as ratios of R
# (the clearance ratio c_b/R and the slenderness L/(2R)) because that is how practice
# gives them; every value keeps to what MODEL.md's equations accept.
RANGES = [
    ("kappa", 0.05, 0.5, False,
     "mesh-stiffness variation of a spur pair with contact ratio 1.4-1.8: the single/double "
     "tooth alternation moves the stiffness by about ±10-45 % of its mean (ISO 6336-1 "
     "c' ≈ 0.75 c_γ; Kahraman & Singh, J. Sound Vib. 142 (1990) use 0.2-0.4)"),
    ("psi_b", 0.0005, 0.003, True,
     "journal-bearing clearance ratio c_b/R of 0.5-3 ‰ (Khonsari & Booser, Applied "
     "Tribology, 2nd ed. 2008, ch. 8: about 1 ‰ for machinery bearings)"),
    ("mu_oil", 0.008, 0.2, True,
     "dynamic viscosity of ISO VG 32-220 mineral oils at 40-90 °C, 0.008-0.2 Pa·s "
     "(ISO 3448 grades; Khonsari & Booser, Table 2.2)"),
    ("m1", 0.3, 3.0, True,
     "journal 1 mass: the share of a steel shaft of radius r_0 = 20 mm (9.9 kg/m) carried "
     "by the journal, 3-30 cm of shaft"),
    ("m2", 0.3, 3.0, True, "journal 2 mass, as m1 (drawn independently)"),
    ("R", 0.02, 0.04, False,
     "journal radius from the shaft radius r_0 = 20 mm up to twice it"),
    ("slender", 0.25, 1.0, False,
     "bearing slenderness L/(2R) of 0.25-1: the short-bearing (Ocvirk) solution of MODEL.md "
     "section 5 holds up to L/D ≈ 1 (Khonsari & Booser ch. 8)"),
    ("b0", 0.5, 1.5, False,
     "nominal half backlash in units of b_c = 0.1 mm: 0.05-0.15 mm, the circumferential "
     "backlash of 0.1-0.3 mm that DIN 3967 / AGMA 2002 tolerance classes give a module-3 "
     "pair at 112.5 mm centre distance"),
    ("G", 1e-5, 1e-3, True,
     "fractal characteristic parameter: a decade either side of MODEL.md's 1e-4, so that the "
     "fractal backlash term stays between about 1 % and 50 % of b0 over D = 1.43-1.6"),
    ("N_f", 3, 8, False,
     "highest Weierstrass-Mandelbrot term: n_max = log(L/L_s)/log γ, 3-8 for sampling-to-cut-off "
     "length ratios L/L_s of 3.4-26 at γ = 1.5 (Majumdar & Bhushan, J. Tribol. 112 (1990)); above 8 "
     "the fastest term (γ^N_f cycles per period) gets fewer than the 8 steps per cycle the engine "
     "requires at the paper's 256 steps per period, and its weight γ^((D-2)N_f) is below 0.2"),
]
# The parameters the search sets on the engine (c_b and L follow from psi_b, slender and R).
ENGINE = ["kappa", "c_b", "mu_oil", "m1", "m2", "R", "L", "b0", "G", "N_f"]

# The paper specs with cheap claims, and what of each the screen keeps:
# (paper spec, grid override or None).
SCREEN = [
    ("system_i_D", None),
    ("system_i_D_avg100", None),
    ("table1_mean_force", None),
    ("table1_mean_force_avg100", None),
    ("fig10_12_system_iii_D", None),
    ("fig13_15_wear_rounds", None),
    ("fig17_poincare_mu_m", None),
    ("fig19_22_damping", {"Omega": [2.5], "zeta": [0.01, 0.1]}),  # Fig. 22 only
]
# The claims the screen scores (every other claim needs a long sweep or the backlash plot).
SCREEN_CLAIMS = [
    "F3b", "F3c", "F3d", "F3e", "F6", "F9a", "F9b",
    "F3b avg", "F3c avg", "F3d avg", "F3e avg", "F6 avg", "F9a avg", "F9b avg",
    "F10a", "F10b", "F13", "F14", "T1a", "T1b", "T1a avg", "T1b avg", "F17a", "F17b", "F22",
]
DEFAULTS = {"kappa": 0.2, "c_b": 5e-5, "mu_oil": 0.04, "m1": 1.0, "m2": 1.0, "R": 0.03, "L": 0.024,
            "b0": 1.0, "G": 1e-4, "N_f": 8}


def scorecard():
    spec = importlib.util.spec_from_file_location("score_paper", HERE / "score-paper.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# ------------------------------------------------------------------ TOML out


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def toml_text(doc, header):
    out = [f"# {line}" if line else "#" for line in header] + [""]
    for k, v in doc.items():
        if not isinstance(v, dict):
            out.append(f"{k} = {toml_value(v)}")
    for k, v in doc.items():
        if isinstance(v, dict):
            out.append(f"\n[{k}]")
            for kk, vv in v.items():
                if isinstance(vv, dict) and kk == "zip":
                    continue
                out.append(f"{kk} = {toml_value(vv)}")
            if "zip" in v:
                out.append(f"\n[{k}.zip]")
                for kk, vv in v["zip"].items():
                    out.append(f"{kk} = {toml_value(vv)}")
    return "\n".join(out) + "\n"


# ------------------------------------------------------------------ stage 1: the screen


def latin_hypercube(n, d, seed):
    """n points in [0, 1)^d, one in each of n strata per dimension, strata shuffled."""
    rng = np.random.default_rng(seed)
    u = (rng.random((n, d)) + np.arange(n)[:, None]) / n
    for j in range(d):
        u[:, j] = u[rng.permutation(n), j]
    return u


def candidates(n, seed):
    u = latin_hypercube(n, len(RANGES), seed)
    rows = []
    for i in range(n):
        c = {}
        for j, (name, lo, hi, log, _) in enumerate(RANGES):
            x = math.exp(math.log(lo) + u[i, j] * (math.log(hi) - math.log(lo))) if log else lo + u[i, j] * (hi - lo)
            c[name] = x
        c["N_f"] = int(min(RANGES[9][2], math.floor(RANGES[9][1] + u[i, 9] * (RANGES[9][2] - RANGES[9][1] + 1))))
        c["c_b"] = c["psi_b"] * c["R"]
        c["L"] = c["slender"] * 2 * c["R"]
        rows.append({k: (c[k] if k == "N_f" else float(f"{c[k]:.4g}")) for k in ENGINE})
    return rows


def zip_specs(cands, prefix, header, out_dir, paper_dir=PAPER, run=None, keys=ENGINE):
    """Writes one copy of each SCREEN paper spec with the candidates as a [grid.zip] group
    (and `run` merged into its [run] table)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    names = []
    for paper, grid in SCREEN:
        doc = tomllib.loads((paper_dir / f"{paper}.toml").read_text())
        if run:
            doc["run"] = {**doc.get("run", {}), **run}
        doc["name"] = f"{prefix}{paper}"
        doc["description"] = f"{header[0]} {paper}"
        g = dict(grid if grid is not None else doc.get("grid", {}))
        g["zip"] = {k: [c[k] for c in cands] for k in keys}
        doc["grid"] = g
        params = doc.get("params", {})
        clash = [k for k in ENGINE if k in params]
        if clash:
            sys.exit(f"error: {paper}.toml fixes {clash}, which the search sets")
        doc.setdefault("outputs", {}).pop("trajectory", None)  # no claim reads it
        src = paper_dir.resolve().relative_to(REPO) if paper_dir.resolve().is_relative_to(REPO) else paper_dir
        text = toml_text(doc, header + [f"From {src}/{paper}.toml: its [params], [run] and [outputs]; "
                                        f"{len(cands)} candidates as one [grid.zip] group (fastest axis)."])
        (out_dir / f"{prefix}{paper}.toml").write_text(text)
        names.append(f"{prefix}{paper}")
    return names


def cmd_specs(a):
    cands = candidates(a.n, a.seed)
    header = [
        f"Calibration screen of issue 16 (scripts/calibrate.py specs --n {a.n} --seed {a.seed}; do not edit).",
        "Latin hypercube over the parameters the paper does not give; ranges and sources in scripts/calibrate.py.",
    ]
    out = Path(a.out)
    names = zip_specs(cands, "screen_", header, out, Path(a.paper))
    with open(out / "screen_candidates.csv", "w") as f:
        f.write("candidate," + ",".join(ENGINE) + "\n")
        for i, c in enumerate(cands):
            f.write(f"{i}," + ",".join(str(c[k]) for k in ENGINE) + "\n")
    print(f"{len(cands)} candidates → {', '.join(names)} in {out}")


def cmd_profile(a):
    """Writes candidate K of a scored screen as a profile, one comment per value."""
    df = pl.read_csv(a.source)
    row = df.filter(pl.col("candidate") == a.candidate)
    if row.height != 1:
        sys.exit(f"error: {a.source}: no candidate {a.candidate}")
    r = row.row(0, named=True)
    src = {name: (lo, hi, log, why) for name, lo, hi, log, why in RANGES}
    lines = [f"# Parameter profile \"{a.name}\" (issue 16), written by scripts/calibrate.py profile {a.candidate} {a.name}",
             f"# from {Path(a.source).name}: candidate {a.candidate} of the Latin-hypercube screen",
             f"# (sweeps/calibration/screen_*.toml), which passed {r['passed']} of {len(SCREEN_CLAIMS)} screened claims.",
             "# Every value the paper gives (mu, k_i, the zetas, e_p, e_g, e, F_m, F_a, D, gamma) keeps",
             "# MODEL.md's default; so do the gear geometry, k_hm, b_c and the material values, which",
             "# MODEL.md chose to give Table 1's force level. Run a spec under it with --profile "
             f"{a.name} or profile = \"{a.name}\".",
             "", f"description = {json.dumps(a.description or f'screen candidate {a.candidate}', ensure_ascii=False)}", "", "[params]"]
    def ranged(name, value, unit=""):
        lo, hi, log, why = src[name]
        scale = "log-uniform" if log else "uniform"
        return f"{value:.4g}{unit} searched {lo:g}-{hi:g} ({scale}): {why}"
    for k in ENGINE:
        v = r[k]
        d = DEFAULTS[k]
        if k == "c_b":
            note = "c_b/R = " + ranged("psi_b", v / r["R"])
        elif k == "L":
            note = "L/(2R) = " + ranged("slender", v / (2 * r["R"]))
        else:
            note = ranged(k, v)
        lines.append(f"# {k}: MODEL.md default {d:g}; {note}")
        lines.append(f"{k} = {v if k == 'N_f' else float(v)!r}")
    out = Path(a.out) / f"{a.name}.toml"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")


def cmd_run(a):
    b = a.gearsweep
    root = Path(a.root)
    for spec in sorted(Path(a.specs).glob(f"{a.prefix}*.toml")):
        out = root / spec.stem
        args = [b, "run", str(spec), "--out", str(out), "--quiet"] + (["--resume"] if out.exists() else [])
        print(" ".join(args), flush=True)
        r = subprocess.run(args)
        if r.returncode != 0:
            sys.exit(r.returncode)


class CandidateCard:
    """A scorecard Card whose tables are the screen's, restricted to one candidate's jobs."""

    def __init__(self, sp, tables, prefix, ids):
        self.card = sp.Card(Path("."), "")
        self.tables, self.prefix, self.ids = tables, prefix, ids

    def __getattr__(self, k):
        return getattr(self.card, k)

    def table(self, spec, name="runs"):
        t = self.tables.get((self.prefix + spec, name))
        ids = self.ids.get(self.prefix + spec)
        if t is None or ids is None:
            return None
        return t.filter(pl.col("job_id").is_in(ids))


def load_screen(root, prefix, n_cand):
    """Tables of every screen spec, and per candidate the job ids of each spec."""
    tables, ids = {}, {}
    for paper, _ in SCREEN:
        s = prefix + paper
        for name in ("runs", "poincare", "tables", "rounds"):
            p = root / s / f"{name}.parquet"
            if p.is_file():
                tables[(s, name)] = pl.read_parquet(p)
        runs = tables.get((s, "runs"))
        if runs is None:
            continue
        if runs.height % n_cand:
            sys.exit(f"error: {root / s}: {runs.height} jobs is not a multiple of {n_cand} candidates (unfinished?)")
        ids[s] = runs.select("job_id", (pl.col("job_id") % n_cand).alias("c"))
    return tables, ids


def score_candidates(root, prefix, cands):
    sp = scorecard()
    sp.backlash_peak_to_peak = lambda card, spec: None  # F3a: stage 2 (see the docstring)
    tables, ids = load_screen(root, prefix, len(cands))
    out = []
    for i, c in enumerate(cands):
        mine = {s: t.filter(pl.col("c") == i)["job_id"].to_list() for s, t in ids.items()}
        # the zip group is the fastest axis: job_id % n is the candidate; check it
        for s in mine:
            r = tables[(s, "runs")].filter(pl.col("job_id").is_in(mine[s]))
            if not all(abs(v - c["kappa"]) <= 1e-12 for v in r["kappa"]):
                sys.exit(f"error: {s}: candidate {i}'s jobs do not carry its kappa")
        card = CandidateCard(sp, tables, prefix, mine)
        for part in (sp.system_i, sp.system_iii_d, sp.wear_rounds, sp.table1, sp.fig17, sp.damping):
            try:
                part(card)
            except (ValueError, TypeError, ZeroDivisionError, IndexError, KeyError):
                pass  # a part with no ok job to read (e.g. all bearing_contact): its claims fail below
        res = {r["id"]: r["result"] for r in card.card.rows if r["id"] in SCREEN_CLAIMS}
        res = {cid: res.get(cid, "FAIL") for cid in SCREEN_CLAIMS}
        # A candidate is feasible when every one of its jobs ran to the end (no bearing
        # contact, no divergence) within the step-size guard (max h·ρ(J) ≤ 2.5).
        status, stiff, jobs = set(), 0, 0
        for s in mine:
            r = tables[(s, "runs")].filter(pl.col("job_id").is_in(mine[s]))
            status |= set(r["status"])
            stiff += int(r["step_warning"].fill_null(False).sum())
            jobs += r.height
        bad = sorted(status - {"ok"})
        out.append({"candidate": i, **c, **res, "passed": sum(v == "pass" for v in res.values()),
                    "feasible": not bad and stiff == 0, "not_ok": ",".join(bad), "stiff_jobs": stiff, "jobs": jobs})
    return out


def read_candidates(path):
    rows = pl.read_csv(path).to_dicts()
    return [{k: v for k, v in r.items() if k != "candidate"} for r in rows]


def cmd_score(a):
    root = Path(a.root)
    cands = read_candidates(a.candidates)
    rows = score_candidates(root, a.prefix, cands)
    df = pl.DataFrame(rows)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    df.write_csv(str(out) + ".csv")
    n = len(rows)
    feas = df.filter(pl.col("feasible"))
    nf = feas.height
    contact = df.filter(pl.col("not_ok") != "").height
    stiff = df.filter((pl.col("not_ok") == "") & (pl.col("stiff_jobs") > 0)).height
    lines = [f"# Calibration screen: {n} candidates, {len(SCREEN_CLAIMS)} screened claims\n",
             f"Results {root}; candidates {a.candidates}; command `scripts/calibrate.py score {root}`.\n",
             f"Feasible candidates: **{nf} of {n}**. {contact} have a job that did not run to the end "
             f"({', '.join(sorted(set(','.join(df['not_ok']).split(',')) - {''}))}); {stiff} more ran past the "
             "step-size guard (max h·ρ(J) > 2.5 at 256 steps per period). Only feasible candidates are ranked.\n",
             "## Distribution of the number of screened claims passed\n",
             "| passed | feasible candidates | share | all candidates |", "|---|---|---|---|"]
    for p in range(len(SCREEN_CLAIMS), -1, -1):
        k = feas.filter(pl.col("passed") == p).height
        kall = df.filter(pl.col("passed") == p).height
        if k or kall:
            lines.append(f"| {p} | {k} | {k / max(nf, 1):.1%} | {kall} |")
    lines += ["", "## How often each claim holds over the feasible candidates\n", "| claim | pass | share |", "|---|---|---|"]
    for cid in SCREEN_CLAIMS:
        k = int((feas[cid] == "pass").sum())
        lines.append(f"| {cid} | {k} | {k / max(nf, 1):.1%} |")
    lines += ["", f"## The best {a.top} feasible candidates\n",
              "| candidate | passed | " + " | ".join(ENGINE) + " | failing |", "|---" * (len(ENGINE) + 3) + "|"]
    best = feas.sort(["passed", "candidate"], descending=[True, False]).head(a.top)
    for r in best.iter_rows(named=True):
        failing = ", ".join(c for c in SCREEN_CLAIMS if r[c] != "pass")
        lines.append(f"| {r['candidate']} | {r['passed']} | " + " | ".join(f"{r[k]:.4g}" if k != "N_f" else str(r[k]) for k in ENGINE)
                     + f" | {failing} |")
    if "label" in df.columns:
        # a robustness run: candidate 0 is the profile; which claims flip under each change?
        base = df.row(0, named=True)
        against = "the profile (candidate 0)"
        if a.base:
            rows0 = {r["id"]: r["result"] for r in json.load(open(a.base))["rows"]}
            base = {c: ("FAIL" if rows0.get(c) == "n/a" else rows0.get(c)) for c in SCREEN_CLAIMS}
            against = f"{a.base}"
        lines += ["", f"## Claims that flip against {against}\n",
                  "| variant | feasible | passed | claims that flip |", "|---|---|---|---|"]
        fragile = {}
        for r in df.iter_rows(named=True):
            flips = [f"{c} ({base[c]} → {r[c]})" for c in SCREEN_CLAIMS if r[c] != base[c]]
            for c in SCREEN_CLAIMS:
                if r[c] != base[c] and (r["candidate"] != 0 or a.base):
                    fragile.setdefault(c, []).append(r["label"])
            lines.append(f"| {r['label']} | {'yes' if r['feasible'] else 'no: ' + (r['not_ok'] or 'step guard')} | {r['passed']} | "
                         + (", ".join(flips) or "none") + " |")
        lines += ["", "Fragile claims (flip under at least one change): "
                  + ("; ".join(f"{c}: {', '.join(v)}" for c, v in fragile.items()) or "none") + "."]
    d = {k: v for k, v in DEFAULTS.items()}
    lines += ["", f"MODEL.md's defaults for comparison: " + ", ".join(f"{k} = {v:g}" for k, v in d.items()) + "."]
    Path(str(out) + ".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


# ------------------------------------------------------------------ stage 3: robustness


def cmd_robust(a):
    """Specs around a profile: each calibrated value moved by ±10 % (N_f by ±1) one at a
    time, a perturbed initial state (x0_dxh = 0.05 instead of 0), and, in a second set of
    specs, the profile at twice the steps per period."""
    prof = tomllib.loads(Path(a.profile).read_text())["params"]
    base = {k: prof.get(k, DEFAULTS[k]) for k in ENGINE}
    base["x0_dxh"] = 0.0
    variants, labels = [dict(base)], ["profile"]
    for k in ENGINE:
        for f in (0.9, 1.1):
            v = dict(base)
            if k == "N_f":
                v[k] = int(base[k] + (-1 if f < 1 else 1))  # an integer: one term fewer or more
                if v[k] > 8:
                    continue  # above 8 the engine needs more than 256 steps per period (RANGES)
            else:
                v[k] = float(f"{base[k] * f:.6g}")
            variants.append(v)
            labels.append(f"{k} {'-' if f < 1 else '+'}{'1' if k == 'N_f' else '10 %'}")
    v = dict(base)
    v["x0_dxh"] = 0.05
    variants.append(v)
    labels.append("initial x0_dxh = 0.05")
    header = [f"Robustness check of issue 16 (scripts/calibrate.py robust {a.profile}; do not edit).",
              "The profile's values and each one moved by ±10 % (N_f by ±1), one at a time; a perturbed start."]
    out = Path(a.out)
    names = zip_specs(variants, "robust_", header, out, keys=ENGINE + ["x0_dxh"])
    names += zip_specs([base], "robust2x_", [header[0], "The profile at twice the steps per period."], out,
                       run={"steps_per_period": 512}, keys=ENGINE)
    with open(out / "robust_candidates.csv", "w") as f:
        f.write("candidate,label," + ",".join(ENGINE + ["x0_dxh"]) + "\n")
        for i, (v, lab) in enumerate(zip(variants, labels)):
            f.write(f"{i},{lab}," + ",".join(str(v[k]) for k in ENGINE + ["x0_dxh"]) + "\n")
    # The same profile 21 times: each copy has its own job ids, so its own Lyapunov tangent
    # vectors (MODEL.md section 11 seeds them from the job id) and nothing else differs.
    # A claim that flips here flips with the seed, not with the parameters.
    copies = [dict(base) for _ in variants]
    names += zip_specs(copies, "robustnull_", [header[0], f"The profile {len(copies)} times (the seed-only control)."],
                       out, keys=ENGINE + ["x0_dxh"])
    with open(out / "robustnull_candidates.csv", "w") as f:
        f.write("candidate,label," + ",".join(ENGINE + ["x0_dxh"]) + "\n")
        for i, v in enumerate(copies):
            f.write(f"{i},copy {i}," + ",".join(str(v[k]) for k in ENGINE + ["x0_dxh"]) + "\n")
    with open(out / "robust2x_candidates.csv", "w") as f:
        f.write("candidate,label," + ",".join(ENGINE) + "\n")
        f.write("0,steps_per_period 512," + ",".join(str(base[k]) for k in ENGINE) + "\n")
    print(f"{len(variants)} variants → {', '.join(names)}")


def cmd_compare(a):
    """Claims × scorecards: `NAME=score.json ...` -> one Markdown table (measured, result)."""
    cards = []
    for arg in a.cards:
        name, _, path = arg.partition("=")
        cards.append((name, {r["id"]: r for r in json.load(open(path))["rows"]}, json.load(open(path))))
    ids = list(cards[0][1])
    if a.brief:
        lines = ["| id | " + " | ".join(n for n, _, _ in cards) + " |", "|---|" + "---|" * len(cards)]
        for cid in ids:
            lines.append(f"| {cid} | " + " | ".join(rows[cid]["result"] if cid in rows else "n/a" for _, rows, _ in cards) + " |")
        ids = []
    else:
        head = "| id | claim | " + " | ".join(f"{n}: measured | {n}" for n, _, _ in cards) + " |"
        lines = [head, "|---|---|" + "---|---|" * len(cards)]
    for cid in ids:
        claim = cards[0][1][cid]["claim"]
        cells = []
        for _, rows, _ in cards:
            r = rows.get(cid)
            cells += [r["measured"].replace("|", "\\|") if r else "–", (r["result"] if r else "n/a")]
        lines.append(f"| {cid} | {claim} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("Passed: " + ", ".join(f"{n} **{j['passed']} of {j['scored']}**" for n, _, j in cards) + ".")
    text = "\n".join(lines) + "\n"
    if a.out:
        Path(a.out).write_text(text)
    print(text)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("specs")
    s.add_argument("--n", type=int, default=200)
    s.add_argument("--seed", type=int, default=16)
    s.add_argument("--paper", default=str(PAPER), help="the paper specs to copy (sweeps/paper)")
    s.add_argument("--out", default=str(CAL))
    f = sub.add_parser("profile")
    f.add_argument("candidate", type=int)
    f.add_argument("name")
    f.add_argument("--from", dest="source", default=str(REPO / "docs/scores/screen.csv"))
    f.add_argument("--description")
    f.add_argument("--out", default=str(REPO / "sweeps/profiles"))
    r = sub.add_parser("run")
    r.add_argument("root")
    r.add_argument("--specs", default=str(CAL))
    r.add_argument("--prefix", default="screen_")
    r.add_argument("--gearsweep", default=os.environ.get("GEARSWEEP", str(REPO / "target/release/gearsweep")))
    c = sub.add_parser("score")
    c.add_argument("root")
    c.add_argument("--prefix", default="screen_")
    c.add_argument("--candidates", default=str(CAL / "screen_candidates.csv"))
    c.add_argument("--out", default=str(REPO / "docs/scores/screen"))
    c.add_argument("--top", type=int, default=10)
    c.add_argument("--base", help="compare every candidate with this scorecard JSON (robustness runs)")
    b = sub.add_parser("robust")
    b.add_argument("profile")
    b.add_argument("--out", default=str(CAL))
    m = sub.add_parser("compare")
    m.add_argument("cards", nargs="+", help="NAME=score.json")
    m.add_argument("--out")
    m.add_argument("--brief", action="store_true", help="results only, no measured values")
    a = ap.parse_args()
    cmds = {"compare": cmd_compare, "specs": cmd_specs, "run": cmd_run, "score": cmd_score, "profile": cmd_profile, "robust": cmd_robust}
    return cmds[a.cmd](a) or 0


if __name__ == "__main__":
    sys.exit(main())
