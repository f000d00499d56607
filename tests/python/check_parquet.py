"""Opens every table of the given results directories with pyarrow and polars and
checks the metadata and the join key (issue 4; bifurcations.parquet's are job_a and job_b)."""
import json
import pathlib
import sys

import polars as pl
import pyarrow.parquet as pq

REQUIRED_META = ["engine_version", "git_commit", "spec_toml", "spec_hash", "model_version"]
checked = 0
for d in map(pathlib.Path, sys.argv[1:]):
    files = sorted(d.glob("*.parquet"))
    assert any(f.name == "runs.parquet" for f in files), f"{d}: no runs.parquet"
    manifest = json.loads((d / "manifest.json").read_text())
    for f in files:
        t = pq.read_table(f)
        meta = {k.decode(): v.decode() for k, v in (t.schema.metadata or {}).items()}
        for k in REQUIRED_META:
            assert meta.get(k), f"{f}: metadata {k} missing"
        assert meta["spec_hash"] == manifest["spec_hash"], f"{f}: spec hash differs from the manifest"
        df = pl.read_parquet(f)
        assert df.height == t.num_rows, f
        if f.name == "bifurcations.parquet":
            # derived from runs (issue 25): its join keys are the jobs at a bracket's two ends
            ids = set(pl.read_parquet(d / "runs.parquet")["job_id"].to_list())
            assert set(df["job_a"].to_list()) <= ids and set(df["job_b"].to_list()) <= ids, f"{f}: jobs without a runs row"
            assert (df["a"] < df["b"]).all() and (df["width"] > 0).all(), f"{f}: a bracket is not a < b"
        else:
            assert "job_id" in df.columns, f
            assert df["job_id"].is_sorted(), f"{f}: not in job-id order"
        checked += 1
        print(f"{f}: {df.height} rows, {len(df.columns)} columns (pyarrow and polars)")
runs = pl.read_parquet(pathlib.Path(sys.argv[1]) / "runs.parquet")
assert runs["status"].is_in(["ok", "bearing_contact", "diverged", "non_finite", "panic"]).all()
print(f"{checked} passed, 0 failed")
