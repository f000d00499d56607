#!/usr/bin/env python3
"""Issue 24's measurement: how a refined chart's verdicts agree with a full grid's.

    scripts/refine-agreement.py FULL[,FULL…] REFINED [--on motion,motion_n,motion_groups] [--x Omega]
                                [--y D] [--json OUT.json]

FULL is a results directory of the full grid (or several, comma-separated, that tile it),
REFINED one of a [refine] run over the same
range (1-D with --x only, 2-D with --x and --y). Every point of the full grid takes, in the
refined run, its own row's verdict when the refined run computed it, else the verdict of
the refined cell (2-D: the smallest cell of the quadtree with computed corners; 1-D: the
interval between the computed neighbours) that contains it: the nearest of that cell's
computed corners (they agree, or the cell would have been halved, unless it is of the
finest level). Prints the job counts, the agreement and every point where they differ.
Reads only the Parquet (pyarrow).
"""
import argparse
import bisect
import json
import sys

import pyarrow.parquet as pq


def table(d, cols):
    return pq.read_table(f"{d}/runs.parquet", columns=cols).to_pylist()


def verdict(r, on):
    return tuple(r[c] for c in on)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("full")
    ap.add_argument("refined")
    ap.add_argument("--on", default="motion,motion_n,motion_groups")
    ap.add_argument("--x", default="Omega")
    ap.add_argument("--y", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    on = a.on.split(",")
    axes = [a.x] + ([a.y] if a.y else [])
    full = [r for d in a.full.split(",") for r in table(d, axes + on)]
    ref = table(a.refined, axes + on + ["level"])
    # the full grid's points inside the refined chart's range
    lo = {c: min(r[c] for r in ref) - 1e-9 for c in axes}
    hi = {c: max(r[c] for r in ref) + 1e-9 for c in axes}
    full = [r for r in full if all(lo[c] <= r[c] <= hi[c] for c in axes)]
    key = lambda r: tuple(round(r[c], 9) for c in axes)
    rv = {key(r): verdict(r, on) for r in ref}
    diffs = []
    same_point = 0
    if a.y is None:
        xs = sorted(k[0] for k in rv)
        for r in full:
            x = round(r[a.x], 9)
            if (x,) in rv:
                got = rv[(x,)]
                same_point += 1
            else:
                i = bisect.bisect_left(xs, x)
                lo, hi = xs[max(i - 1, 0)], xs[min(i, len(xs) - 1)]
                got = rv[(lo,) if abs(x - lo) <= abs(hi - x) else (hi,)]
            if got != verdict(r, on):
                diffs.append({a.x: r[a.x], "full": verdict(r, on), "refined": got})
    else:
        # the finest lattice of the refined run: its smallest steps along each axis
        vals = [sorted({k[i] for k in rv}) for i in range(2)]
        step = [min(b - c for b, c in zip(v[1:], v)) for v in vals]
        org = [v[0] for v in vals]
        lat = lambda k: tuple(round((k[i] - org[i]) / step[i]) for i in range(2))
        at = {lat(k): v for k, v in rv.items()}
        levels = max(r["level"] for r in ref)
        for r in full:
            k = key(r)
            i, j = lat(k)
            got = at.get((i, j))
            if got is not None:
                same_point += 1
            h = 1
            while got is None and h <= 1 << (levels + 1):
                x0, y0 = i - i % h, j - j % h
                x1, y1 = (x0 if i % h == 0 else x0 + h), (y0 if j % h == 0 else y0 + h)
                corners = [(x0, y0), (x1, y0), (x0, y1), (x1, y1)]
                if all(c in at for c in corners):
                    near = min(corners, key=lambda c: ((c[0] - i) ** 2 + (c[1] - j) ** 2, c))
                    got = at[near]
                h *= 2
            if got != verdict(r, on):
                diffs.append({a.x: r[a.x], a.y: r[a.y], "full": verdict(r, on), "refined": got})
    n = len(full)
    out = {
        "full_jobs": n,
        "refined_jobs": len(ref),
        "refined_jobs_per_level": [sum(1 for r in ref if r["level"] == k) for k in range(max(r["level"] for r in ref) + 1)],
        "job_fraction": len(ref) / n,
        "points_computed_by_both": same_point,
        "agreement": 1 - len(diffs) / n,
        "differences": diffs,
    }
    # the full grid's own noise: points whose verdict differs from every grid neighbour
    if a.y is not None:
        fk = {key(r): verdict(r, on) for r in full}
        fx, fy = sorted({k[0] for k in fk}), sorted({k[1] for k in fk})
        ix, iy = {x: i for i, x in enumerate(fx)}, {y: i for i, y in enumerate(fy)}
        grid = {(ix[k[0]], iy[k[1]]): v for k, v in fk.items()}
        iso = 0
        for (i, j), v in grid.items():
            nb = [grid[k] for k in [(i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)] if k in grid]
            iso += all(x != v for x in nb)
        out["full_isolated"] = iso / n
    print(f"full grid     {n} jobs")
    print(f"refined       {len(ref)} jobs ({100 * out['job_fraction']:.1f} %), per level {out['refined_jobs_per_level']}")
    print(f"agreement     {100 * out['agreement']:.2f} % of the full grid's points on {', '.join(on)} ({len(diffs)} differ)")
    if "full_isolated" in out:
        print(f"noise         {100 * out['full_isolated']:.2f} % of the full grid's points differ from every grid neighbour")
    for d in diffs:
        print("  differs at", {k: v for k, v in d.items() if k in axes}, "full", d["full"], "refined", d["refined"])
    if a.json:
        json.dump(out, open(a.json, "w"), indent=1, default=str)
    return 0


if __name__ == "__main__":
    sys.exit(main())
