#!/usr/bin/env python3
"""The paper's claims, scored from the results of the paper specs (issue 16).

    scripts/score-paper.py results/paper            # the full specs (scripts/reproduce-paper.sh)
    scripts/score-paper.py results/paper-quick      # the quick specs (--quick)
    scripts/score-paper.py ROOT --json score.json   # the same as JSON, for reports

One row per claim of the paper (sections 3-4 and its Conclusions, in its own words):
the measured quantity, the pass rule and pass / FAIL, or n/a where ROOT lacks the
results it needs. Claims the paper reads from one period (Table 1, Figs. 3-9) are
scored twice: from the single 2716th period and from the 100-period average
(`*_avg100` specs), as docs/REPRODUCTION.md does.

The rules were frozen (committed) before any calibration search; a rule changed
later is named, with its reason and its score before, in the closing note of the
change. Needs polars; draws the backlash through `gearsweep plot --out FILE.csv`
(GEARSWEEP or target/release/gearsweep). Exit 0 when it scored (whatever the
score), 2 when ROOT is not a directory.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import polars as pl

# The paper's Table 1: mean mesh force (N) of System I at D = 1.43.
TABLE1_OMEGA = [0.5, 0.8, 1.1, 1.4, 1.7, 2.0, 2.3, 2.6, 2.9, 3.2, 3.5, 3.8]
TABLE1_MEAN = [2523, 2532, 2367, 2778, 2739, 2589, 2544, 2801, 2575, 2481, 2475, 2473]
# Where the paper reads one period, each claim is scored from the single 2716th period
# and from the 100-period average: (spec suffix, id suffix, what the value covers).
SAMPLES = [("", "", "2716th period"), ("_avg100", " avg", "periods 2617-2716")]
HARMONICS = [(1 / 3, "1/3"), (1 / 2, "1/2"), (2 / 3, "2/3"), (1.0, "1"), (2.0, "2")]


class Card:
    def __init__(self, root: Path, gearsweep: str):
        self.root = root
        self.gearsweep = gearsweep
        self.rows = []

    def table(self, spec: str, name: str = "runs"):
        p = self.root / spec / f"{name}.parquet"
        return pl.read_parquet(p) if p.is_file() else None

    def add(self, cid, claim, data, measured, rule, ok):
        result = "n/a" if ok is None else ("pass" if ok else "FAIL")
        self.rows.append(
            {"id": cid, "claim": claim, "data": data, "measured": measured, "rule": rule, "result": result}
        )

    def na(self, cid, claim, data, rule, why):
        self.add(cid, claim, data, why, rule, None)


def fmt(x, digits=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return f"{x:.{digits}g}"


def strictly_falling(v):
    return all(b < a for a, b in zip(v, v[1:]))


def longest_run(flags):
    best = cur = 0
    for f in flags:
        cur = cur + 1 if f else 0
        best = max(best, cur)
    return best


def verdict(row):
    """(motion, n): the period of a periodic row, the group count of a quasi-periodic
    one (motion_groups; in tables from before 2026-12-17 motion_n held both), else None.
    The scorecard's rules "motion_n = k" read this n, so they score as they were frozen."""
    m = row["motion"]
    if m == "quasi_periodic":
        return m, row.get("motion_groups", row.get("motion_n"))
    if m == "periodic":
        return m, row["motion_n"]
    return m, None


def motion_of(row):
    m, n = verdict(row)
    if m == "periodic":
        return f"periodic {n}T"
    if m == "quasi_periodic":
        return f"quasi-{n}-periodic"
    return m


def by_value(runs, col, value):
    """The runs row(s) whose `col` equals `value` to 1e-9 (grid values carry round-off)."""
    return runs.filter((pl.col(col) - value).abs() <= 1e-9 * max(1.0, abs(value)))


# ---------------------------------------------------------------- Fig. 2 (System II)


def fig02(card):
    spec = "fig02_bifurcation"
    runs = card.table(spec)
    claim_a = "Fig. 2: as Ω goes 0.5 → 4 the motion passes through chaotic (region A, λ1 > 0) and nT-periodic (region B, λ1 < 0) states"
    rule_a = "a band of ≥ 3 consecutive chaotic speeds and a band of ≥ 3 consecutive periodic speeds"
    if runs is None:
        card.na("F2a", claim_a, spec, rule_a, "no results")
    else:
        r = runs.sort("Omega")
        chaos = longest_run([m == "chaotic" for m in r["motion"]])
        per = longest_run([m == "periodic" for m in r["motion"]])
        card.add("F2a", claim_a, spec, f"longest chaotic band {chaos} speeds, periodic band {per} (of {r.height})", rule_a,
                 chaos >= 3 and per >= 3)
    claim_b = "Fig. 2b: the spectrum contains 1/3 f_m, 1/2 f_m, 2/3 f_m, f_m and 2 f_m"
    rule_b = "each line above 10⁻² in amplitude (largest bin within ±0.01 f_m) at ≥ 5 % of the speeds"
    spec_t = card.table(spec, "spectrum")
    if runs is None or spec_t is None:
        card.na("F2b", claim_b, spec, rule_b, "no spectrum table")
    else:
        n = runs.height
        counts = []
        for f, name in HARMONICS:
            hit = (
                spec_t.filter((pl.col("freq_ratio") - f).abs() <= 0.01)
                .group_by("job_id")
                .agg(pl.col("amplitude").max())
                .filter(pl.col("amplitude") > 1e-2)
                .height
            )
            counts.append((name, hit))
        measured = ", ".join(f"{name}: {hit}" for name, hit in counts) + f" of {n} speeds"
        card.add("F2b", claim_b, spec, measured, rule_b, all(hit >= 0.05 * n for _, hit in counts))


# ------------------------------------------------------- Figs. 3-9 (System I, Ω = 1.5)


def backlash_peak_to_peak(card, spec):
    """Peak-to-peak of b̄0 + z̄(τ) over the last sampled period per D, from `plot --kind backlash`."""
    d = card.root / spec
    if not (d / "runs.parquet").is_file():
        return None
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "backlash.csv"
        r = subprocess.run([card.gearsweep, "plot", str(d), "--kind", "backlash", "--out", str(out)],
                           capture_output=True, text=True)
        if r.returncode != 0:
            return None
        b = pl.read_csv(out)
    ptp = b.group_by("series").agg((pl.col("y").max() - pl.col("y").min()).alias("ptp"))
    # series are labelled "D = 1.43"
    ptp = ptp.with_columns(pl.col("series").str.extract(r"D = ([0-9.]+)").cast(pl.Float64).alias("D")).sort("D")
    return list(zip(ptp["D"], ptp["ptp"]))


def system_i(card):
    spec = "system_i_D"
    rule_fall = "strictly falling over D = 1.43, 1.5, 1.6"
    claim = "Figs. 3-5: the amplitude of the backlash falls as D rises"
    v = backlash_peak_to_peak(card, spec)
    if not v:
        card.na("F3a", claim, spec, rule_fall, "no results (or gearsweep plot failed)")
    else:
        card.add("F3a", claim, spec, "peak-to-peak " + ", ".join(f"{fmt(p)} (D {d:g})" for d, p in v), rule_fall,
                 len(v) >= 2 and strictly_falling([p for _, p in v]))
    for suffix, tag, how in SAMPLES:
        s = spec + suffix
        runs = card.table(s)
        tables = card.table(s, "tables")
        # Poincaré shapes of System I
        for cid, d, want, words in [
            ("F3b", 1.43, ("quasi_periodic", 3), "Figs. 3-5: at D = 1.43 the Poincaré section is quasi-3-periodic"),
            ("F3c", 1.6, ("periodic", 3), "Figs. 3-5: at D = 1.6 the motion is stable 3-periodic"),
        ]:
            rule = f"motion = {want[0]}, motion_n = {want[1]}"
            row = None if runs is None else by_value(runs, "D", d)
            if row is None or row.height != 1:
                card.na(cid + tag, words, s, rule, "no run at that D")
                continue
            row = row.row(0, named=True)
            card.add(cid + tag, words + f" ({how})", s, motion_of(row), rule,
                     verdict(row) == want)
        # trends over D from runs and tables
        trends = [
            ("F3d", "Figs. 3-5: the amplitude of the mesh force falls with D", "max_force_N", None, "max force (N)"),
            ("F3e", "Figs. 3-5: the fluctuation of the mesh force falls with D", None, "mesh_force_N", "std of the binned force over the phase (N)"),
            ("F6", "Fig. 6: the flash temperature falls with D", "flash_max_K", None, "max flash temperature (K)"),
            ("F9a", "Fig. 9: the amplitude of the initial wear falls with D", "wear_initial_max_um", None, "max initial wear (µm)"),
            ("F9b", "Fig. 9: the fluctuation of the initial wear falls with D", None, "wear_um", "std of the binned wear over the phase (µm)"),
        ]
        for cid, words, runs_col, tables_col, what in trends:
            if runs is None or (tables_col and tables is None):
                card.na(cid + tag, words, s, rule_fall, "no results")
                continue
            if runs_col:
                r = runs.sort("D").select("D", runs_col).drop_nulls()
                vals = list(zip(r["D"], r[runs_col]))
            else:
                t = tables.filter(pl.col("stage") == "system_i").group_by("job_id").agg(pl.col(tables_col).std().alias("v"))
                r = runs.select("job_id", "D").join(t, on="job_id").sort("D")
                vals = list(zip(r["D"], r["v"]))
            card.add(cid + tag, words + f" ({how})", s, f"{what}: " + ", ".join(f"{fmt(v)} (D {d:g})" for d, v in vals),
                     rule_fall, len(vals) >= 2 and strictly_falling([v for _, v in vals]))


# ------------------------------------------------------ Figs. 10-15 (System III, Ω = 1.5)


def system_iii_d(card):
    spec = "fig10_12_system_iii_D"
    runs = card.table(spec)
    pts = card.table(spec, "poincare")
    claim_a = "Figs. 10-12: the Poincaré regions contract as D rises from 1.43 to 1.5 and 1.6"
    rule_a = "std of Poincaré Xh strictly falling over D"
    claim_b = "Figs. 10-12: at D = 1.6 the motion is close to periodic, the most stable of the three"
    rule_b = "D = 1.6 has the smallest λ1 of the three and motion periodic or quasi-periodic"
    if runs is None or pts is None:
        card.na("F10a", claim_a, spec, rule_a, "no results")
        card.na("F10b", claim_b, spec, rule_b, "no results")
        return
    s = pts.group_by("job_id").agg(pl.col("xh").std().alias("sd"))
    r = runs.join(s, on="job_id").sort("D")
    card.add("F10a", claim_a, spec, "std " + ", ".join(f"{fmt(v)} (D {d:g})" for d, v in zip(r["D"], r["sd"])), rule_a,
             strictly_falling(list(r["sd"])))
    rows = r.rows(named=True)
    last = max(rows, key=lambda x: x["D"])
    lam = [x["top_lyapunov"] for x in rows]
    ok = (
        None not in lam
        and last["top_lyapunov"] == min(lam)
        and last["motion"] in ("periodic", "quasi_periodic")
    )
    card.add("F10b", claim_b, spec,
             "; ".join(f"D {x['D']:g}: λ1 {fmt(x['top_lyapunov'])}, {motion_of(x)}" for x in rows), rule_b, ok)


def wear_rounds(card):
    spec = "fig13_15_wear_rounds"
    rounds = card.table(spec, "rounds")
    pts = card.table(spec, "poincare")
    claim_a = "Fig. 13: the dynamic cumulative wear grows with the rounds"
    rule_a = "wear_max_um never falls from round to round and the last round's exceeds the first's"
    if rounds is None:
        card.na("F13", claim_a, spec, rule_a, "no rounds table")
    else:
        w = list(rounds.sort("round")["wear_max_um"])
        card.add("F13", claim_a, spec, f"{fmt(w[0])} → {fmt(w[-1])} µm over {len(w)} rounds", rule_a,
                 len(w) >= 2 and w[-1] > w[0] and all(b >= a for a, b in zip(w, w[1:])))
    claim_b = "Figs. 14-15: the Poincaré points disperse from rounds 75-100 to rounds 125-150"
    rule_b = "std of Poincaré Xh over the last third of the recorded rounds > over the first third"
    if pts is None:
        card.na("F14", claim_b, spec, rule_b, "no poincare table")
    else:
        k = pts["k"].max() + 1
        third = k // 3
        early = pts.filter(pl.col("k") < third)["xh"].std()
        late = pts.filter(pl.col("k") >= k - third)["xh"].std()
        card.add("F14", claim_b, spec, f"std {fmt(early)} (first {third} recorded rounds) → {fmt(late)} (last {third})",
                 rule_b, third >= 2 and late > early)


# ------------------------------------------------------ Table 1, Figs. 16-18 (friction)


def table1(card):
    paper_mean = sum(TABLE1_MEAN) / len(TABLE1_MEAN)
    paper_cv = (sum((x - paper_mean) ** 2 for x in TABLE1_MEAN) / (len(TABLE1_MEAN) - 1)) ** 0.5 / paper_mean
    for suffix, tag, how in SAMPLES:
        spec = "table1_mean_force" + suffix
        runs = card.table(spec)
        claim_a = f"Table 1: the mean mesh force of System I at D = 1.43 lies at {paper_mean:.0f} N on average over Ω 0.5-3.8 ({how})"
        rule_a = "mean over the speeds within ±10 % of the paper's"
        claim_b = f"Table 1: the mean force varies over Ω by a coefficient of variation {paper_cv:.3f} ({how})"
        rule_b = "coefficient of variation within a factor 2 of the paper's"
        if runs is None:
            card.na("T1a" + tag, claim_a, spec, rule_a, "no results")
            card.na("T1b" + tag, claim_b, spec, rule_b, "no results")
            continue
        f = runs["mean_force_N"].drop_nulls()
        mean, cv = f.mean(), f.std() / f.mean() if f.len() > 1 else float("nan")
        card.add("T1a" + tag, claim_a, spec, f"{fmt(mean, 4)} N over {f.len()} speeds ({mean / paper_mean:.2f} × the paper)",
                 rule_a, abs(mean / paper_mean - 1) <= 0.10)
        card.add("T1b" + tag, claim_b, spec, f"CV {fmt(cv)}", rule_b,
                 math.isfinite(cv) and paper_cv / 2 <= cv <= 2 * paper_cv)


def fig16(card):
    for suffix, tag, how in SAMPLES:
        spec = "fig16_flash_speed" + suffix
        runs = card.table(spec)
        claim_a = f"Fig. 16: the flash temperature rises with the friction coefficient μm ({how})"
        rule_a = "flash_at_mean_force_K strictly rising in μm at ≥ 95 % of the speeds"
        claim_b = f"Fig. 16: the flash temperature rises with the relative speed Ω ({how})"
        rule_b = "Spearman correlation of flash_at_mean_force_K with Ω ≥ 0.5 for every μm"
        if runs is None:
            card.na("F16a" + tag, claim_a, spec, rule_a, "no results")
            card.na("F16b" + tag, claim_b, spec, rule_b, "no results")
            continue
        r = runs.select("Omega", "mu_m", "flash_at_mean_force_K").sort("Omega", "mu_m")
        rising = (
            r.group_by("Omega", maintain_order=True)
            .agg(pl.col("flash_at_mean_force_K"))
            .with_columns(
                pl.col("flash_at_mean_force_K")
                .map_elements(lambda v: all(b > a for a, b in zip(v, v[1:])), return_dtype=pl.Boolean)
                .alias("up")
            )
        )
        share = rising["up"].mean()
        card.add("F16a" + tag, claim_a, spec, f"rising at {share:.0%} of {rising.height} speeds", rule_a, share >= 0.95)
        rho = (
            r.group_by("mu_m", maintain_order=True)
            .agg(pl.corr("flash_at_mean_force_K", "Omega", method="spearman").alias("rho"))
            .sort("mu_m")
        )
        card.add("F16b" + tag, claim_b, spec, "ρ " + ", ".join(f"{fmt(v, 2)} (μm {m:g})" for m, v in zip(rho["mu_m"], rho["rho"])),
                 rule_b, rho.height > 0 and all(v is not None and v >= 0.5 for v in rho["rho"]))


def fig17(card):
    spec = "fig17_poincare_mu_m"
    runs = card.table(spec)
    claim_a = "Fig. 17: at μm = 0.02 the Poincaré section is a set of four groups of points (quasi-periodic)"
    rule_a = "motion = quasi_periodic, motion_n = 4 at μm = 0.02"
    claim_b = "Fig. 17: at μm = 0.1 the points break away and the motion changes to chaos"
    rule_b = "motion = chaotic at μm = 0.1, with λ1 above μm = 0.02's"
    if runs is None:
        card.na("F17a", claim_a, spec, rule_a, "no results")
        card.na("F17b", claim_b, spec, rule_b, "no results")
        return
    lo, hi = by_value(runs, "mu_m", 0.02), by_value(runs, "mu_m", 0.1)
    if lo.height != 1:
        card.na("F17a", claim_a, spec, rule_a, "no run at μm = 0.02")
    else:
        x = lo.row(0, named=True)
        card.add("F17a", claim_a, spec, motion_of(x), rule_a, verdict(x) == ("quasi_periodic", 4))
    if lo.height != 1 or hi.height != 1:
        card.na("F17b", claim_b, spec, rule_b, "no runs at μm = 0.02 and 0.1")
    else:
        a, b = lo.row(0, named=True), hi.row(0, named=True)
        ok = b["motion"] == "chaotic" and None not in (a["top_lyapunov"], b["top_lyapunov"]) and b["top_lyapunov"] > a["top_lyapunov"]
        card.add("F17b", claim_b, spec, f"{motion_of(b)}, λ1 {fmt(b['top_lyapunov'])} (μm 0.02: {fmt(a['top_lyapunov'])})",
                 rule_b, ok)


def fig18(card):
    spec = "fig18_rms_mu_m"
    runs = card.table(spec)
    claim = "Fig. 18: the RMS of the displacement grows with μm, for each of D = 1.43, 1.5, 1.6"
    rule = "for every D: Spearman correlation of rms_xh with μm ≥ 0.5 and RMS at the largest μm > at the smallest"
    if runs is None:
        card.na("F18", claim, spec, rule, "no results")
        return
    parts, ok = [], True
    for (d,), g in runs.sort("mu_m").group_by("D", maintain_order=True):
        rho = g.select(pl.corr("rms_xh", "mu_m", method="spearman")).item()
        rms = list(g["rms_xh"])
        parts.append(f"D {d:g}: ρ {fmt(rho, 2)}, {fmt(rms[0])} → {fmt(rms[-1])}")
        ok = ok and rho is not None and rho >= 0.5 and rms[-1] > rms[0]
    card.add("F18", claim, spec, "; ".join(sorted(parts)), rule, ok and bool(parts))


# ------------------------------------------------------------ Figs. 19-22 (damping)


def damping(card):
    spec = "fig19_22_damping"
    runs = card.table(spec)
    claim_a = "Figs. 19-21: as ζ rises 0.01 → 0.05 → 0.1 the system changes from chaotic and quasi-periodic to periodic motion"
    rule_a = "the number of chaotic speeds strictly falls with ζ"
    claim_b = "Fig. 21: at ζ = 0.1 the system presents stable periodic motion states"
    rule_b = "at ζ = 0.1 no chaotic speed and ≥ 90 % of the speeds periodic"
    claim_c = "Fig. 22: at Ω = 2.5 the motion changes from quasi-four-periodic (ζ = 0.01) to single periodic (ζ = 0.1)"
    rule_c = "Ω = 2.5: quasi_periodic with motion_n = 4 at ζ = 0.01 and periodic with motion_n = 1 at ζ = 0.1"
    if runs is None:
        for cid, c, r in [("F19a", claim_a, rule_a), ("F19b", claim_b, rule_b), ("F22", claim_c, rule_c)]:
            card.na(cid, c, spec, r, "no results")
        return
    z = runs.group_by("zeta_h").agg(
        (pl.col("motion") == "chaotic").sum().alias("chaotic"),
        (pl.col("motion") == "periodic").mean().alias("periodic"),
        pl.len().alias("n"),
    ).sort("zeta_h")
    chaos = list(z["chaotic"])
    card.add("F19a", claim_a, spec, "chaotic speeds " + " → ".join(f"{c} (ζ {zv:g})" for zv, c in zip(z["zeta_h"], chaos)),
             rule_a, len(chaos) >= 2 and strictly_falling(chaos))
    top = by_value(z, "zeta_h", 0.1)
    if top.height != 1:
        card.na("F19b", claim_b, spec, rule_b, "no runs at ζ = 0.1")
    else:
        t = top.row(0, named=True)
        card.add("F19b", claim_b, spec, f"{t['chaotic']} chaotic, {t['periodic']:.0%} periodic of {t['n']}", rule_b,
                 t["chaotic"] == 0 and t["periodic"] >= 0.9)
    at = by_value(runs, "Omega", 2.5)
    lo, hi = by_value(at, "zeta_h", 0.01), by_value(at, "zeta_h", 0.1)
    if lo.height != 1 or hi.height != 1:
        card.na("F22", claim_c, spec, rule_c, "no runs at Ω = 2.5, ζ = 0.01 and 0.1")
    else:
        a, b = lo.row(0, named=True), hi.row(0, named=True)
        card.add("F22", claim_c, spec, f"ζ 0.01: {motion_of(a)}; ζ 0.1: {motion_of(b)}", rule_c,
                 verdict(a) == ("quasi_periodic", 4) and verdict(b) == ("periodic", 1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", help="directory holding one results directory per paper spec (results/paper)")
    ap.add_argument("--json", help="also write the rows as JSON to this file")
    ap.add_argument("--gearsweep", default=os.environ.get("GEARSWEEP", "target/release/gearsweep"))
    a = ap.parse_args()
    root = Path(a.root)
    if not root.is_dir():
        print(f"error: {root}: not a directory (run scripts/reproduce-paper.sh first)", file=sys.stderr)
        return 2
    card = Card(root, a.gearsweep)
    for part in (fig02, system_i, system_iii_d, wear_rounds, table1, fig16, fig17, fig18, damping):
        part(card)
    cell = lambda s: str(s).replace("|", "\\|")
    print(f"# Scorecard of {root}\n")
    print("| id | claim | results | measured | pass rule | result |")
    print("|---|---|---|---|---|---|")
    for r in card.rows:
        print("| " + " | ".join(cell(r[k]) for k in ("id", "claim", "data", "measured", "rule", "result")) + " |")
    scored = [r for r in card.rows if r["result"] != "n/a"]
    passed = sum(r["result"] == "pass" for r in scored)
    print(f"\n**{passed} of {len(scored)} scored claims pass** ({len(card.rows) - len(scored)} n/a).")
    if a.json:
        Path(a.json).write_text(json.dumps({"root": str(root), "passed": passed, "scored": len(scored), "rows": card.rows},
                                           indent=1, ensure_ascii=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
