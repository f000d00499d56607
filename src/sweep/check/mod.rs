//! The completeness and consistency of a results directory, checked without re-running
//! anything. One function, [`check_dir`], that `verify` runs first, `merge`
//! runs on every input before it reads a row, `archive` runs before it packs and
//! `inspect` runs before it counts:
//!
//! - the manifest: its spec against its hash, the spec's plan against its job count, its
//!   shard field, name, system and description against the spec;
//! - the files: every `files` entry a plain table name (`runs.parquet`, …: no path, so
//!   nothing outside the directory is ever read), a regular file of the recorded size and
//!   SHA-256; nothing in the directory that the manifest does not record, but for
//!   `plots/` (figures only), the Slurm layout, the lock, and a `spec.toml` and
//!   `PROVENANCE.md` equal to what `archive` writes;
//! - the rows: the plan's job set (or the shard's `chain % N == K` subset) against the
//!   runs rows, exactly one each, in run order; every other table's job ids among them;
//!   the manifest's status counts and panics against the rows; each table's metadata
//!   equal to the manifest's;
//! - what a whole run derives from its rows (`bifurcations.parquet`, a basin map's
//!   `attractor` column), derived again and compared bit for bit;
//! - `[continue]`'s `branches.parquet`: the plan's continued jobs and no others, each
//!   branch its points in order from a start, each corrected from an earlier point that
//!   keeps a tangent, and the columns stated twice in agreement.
//!
//! Every claim is a comparison with the plan and the manifest, never with what happens
//! to be there. This file runs the steps in order; `files` checks the files, `levels`
//! re-plans `[refine]`'s levels, `rows` the rows, `derived` the derived tables, `branches` the branches, `found` holds what they report.

mod branches;
mod curves;
mod derived;
mod files;
mod found;
mod levels;
mod rows;

use branches::check_branches;
use curves::check_curves;
use derived::check_derived;
use files::check_files;
pub use files::{hash_file, is_figure};
pub use found::{CheckError, Checked};
pub(super) use levels::checked_levels;
use rows::check_rows;

use super::plan::Plan;
use crate::spec::{text_hash, Spec};
use crate::store::dir::ResultsDir;
use crate::store::manifest::{short, Manifest};
use std::path::Path;

/// The manifest of a completed results directory, or why `dir` is not one.
pub fn completed_manifest(dir: &Path) -> Result<Manifest, String> {
    let rd = ResultsDir::new(dir);
    if !dir.exists() {
        return Err(format!("{}: no such file or directory, so not a results directory (nor an archive of one)", dir.display()));
    }
    if !dir.is_dir() {
        return Err(format!(
            "{}: not a results directory (a directory) nor an archive of one (a .tar.zst file of gearsweep archive)",
            dir.display()
        ));
    }
    match Manifest::read(dir)? {
        Some(m) => Ok(m),
        None if rd.parts().exists() => Err(format!(
            "{}: an unfinished run (parts in .parts/, no manifest.json); finish it with gearsweep run SPEC --out {} --resume",
            dir.display(),
            dir.display()
        )),
        None if rd.shard_count().is_some() => Err(format!(
            "{}: a Slurm set-up whose shards are not merged yet; merge them, or verify one shard directory under {}",
            dir.display(),
            rd.shards().display()
        )),
        None => Err(format!("{}: no manifest.json, so not a results directory of a finished gearsweep run", dir.display())),
    }
}

/// Checks `dir` against its manifest and its plan (see the module header). `stop` is
/// polled every MiB hashed and every batch read.
pub fn check_dir(dir: &Path, stop: &dyn Fn() -> Option<i32>) -> Result<Checked, CheckError> {
    let m = completed_manifest(dir).map_err(CheckError::Usage)?;
    let mut c =
        Checked { manifest: m, plan: None, problems: Vec::new(), lines: Vec::new(), files_checked: 0, jobs: 0, pending: None };
    c.plan = stored_plan(&c.manifest, &mut c.problems);
    let shard = match c.manifest.shard.as_deref() {
        None => Some(None),
        Some(s) => match parse_shard_field(s) {
            Some(k) => Some(Some(k)),
            None => {
                c.problems.push(format!("manifest.json: shard {s:?} is not K/N with 0 <= K < N"));
                None
            }
        },
    };
    check_files(dir, &mut c, stop)?;
    if let (Some(plan), Some(shard)) = (c.plan.take(), shard) {
        let Some((plan, units)) = checked_levels(dir, plan, shard, &mut c) else { return Ok(c) };
        check_rows(dir, &plan, shard, units, &mut c, stop)?;
        check_derived(&ResultsDir::new(dir), &plan, &mut c);
        let rows = check_branches(&ResultsDir::new(dir), &plan, &mut c);
        check_curves(&ResultsDir::new(dir), &plan, &rows, &mut c);
        // a shard of a level after the grid cannot re-plan its points without its base
        if !matches!(c.manifest.level, Some(k) if k > 0) {
            c.plan = Some(plan);
        }
    }
    Ok(c)
}

/// The shard `K/N` of a manifest's `shard` field.
pub fn parse_shard_field(s: &str) -> Option<(u64, u64)> {
    let (k, n) = s.split_once('/')?;
    let (k, n) = (k.parse().ok()?, n.parse().ok()?);
    (n > 0 && k < n).then_some((k, n))
}

/// The plan of the spec stored in the manifest, checked against its hash, its job count
/// and the manifest's other copies of the spec's fields.
fn stored_plan(m: &Manifest, problems: &mut Vec<String>) -> Option<Plan> {
    if text_hash(&m.spec_toml) != m.spec_hash {
        problems.push(format!(
            "manifest.json: its spec_toml does not hash to its spec_hash {} (the stored spec was edited, or written under another plan order)",
            short(&m.spec_hash)
        ));
        return None;
    }
    let spec = match Spec::parse(Path::new("manifest.json spec_toml"), &m.spec_toml) {
        Ok(s) => s,
        Err(e) => {
            problems.push(format!("the stored spec does not parse under this engine: {e}"));
            return None;
        }
    };
    if spec.name != m.spec_name {
        problems.push(format!("manifest.json: spec_name {:?}, but its spec is named {:?}", m.spec_name, spec.name));
    }
    if spec.system.as_str() != m.system {
        problems.push(format!("manifest.json: system {:?}, but its spec runs System {}", m.system, spec.system.as_str()));
    }
    if spec.description != m.description {
        problems.push("manifest.json: its description is not its spec's".to_string());
    }
    match Plan::new(spec, true) {
        Ok(p) if p.count == m.jobs || p.spec.refine.is_some() => Some(p),
        Ok(p) => {
            problems.push(format!("manifest.json: jobs = {}, but its spec plans {}", m.jobs, p.count));
            None
        }
        Err(e) => {
            problems.push(format!("the stored spec does not plan under this engine: {e}"));
            None
        }
    }
}
