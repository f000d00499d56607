//! `gearsweep verify`: the proof that a results directory (or an archive of one) holds
//! what its stated spec and engine produce. Three steps, each reported as it ends:
//!
//! 1. the provenance: the stored engine version, git commit and model version against
//!    the running binary's, and the stored spec against its hash;
//! 2. completeness and consistency, without re-running ([`crate::sweep::check`]): every
//!    table file against the size and SHA-256 the manifest records (a missing, extra or
//!    changed file is named), the plan's job set against the runs rows, every other
//!    table's jobs, the status counts and every table's metadata against the manifest;
//! 3. the rows: a reproducible sample of jobs re-run from the spec stored in the
//!    manifest, every column of every table compared with the stored rows bit for bit
//!    (all but `elapsed_s`), or within a relative tolerance.

pub mod archive;
pub mod format;
mod rerun;
mod study;
pub mod unpack;

pub use crate::sweep::check::completed_manifest;

use crate::sweep::check::{check_dir, CheckError};
use rerun::{read_runs, rerun_and_compare};

use crate::signals::Signals;
use crate::store::dir::ResultsDir;
use crate::store::manifest::short;
use crate::store::view::View;
use crate::store::{read_batches, StoreError};
use crate::sweep::plan::Plan;
use arrow_array::Array;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Which jobs to re-run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sample {
    /// 3 per minute of the recorded wall time, at least 8
    Default,
    /// about this many (the first, the last and every job not `ok` always)
    Jobs(u64),
    /// every job
    All,
}

/// What `verify` is asked to do.
#[derive(Debug, Clone)]
pub struct VerifyOptions {
    /// the jobs to re-run
    pub sample: Sample,
    /// the seed of the sample
    pub seed: u64,
    /// worker threads of the re-run
    pub threads: usize,
    /// compare floats within this relative difference instead of bit for bit
    pub tolerance: Option<f64>,
}

/// Why `verify` could not finish (a difference is not an error: see [`Outcome`]).
#[derive(Debug)]
pub enum VerifyError {
    /// the user named something that cannot be verified (exit 2)
    Usage(String),
    /// SIGINT or SIGTERM arrived (exit 128 + signal)
    Interrupted(i32),
}

/// The result of a finished verification.
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    /// every check passed
    pub verified: bool,
    /// problems found (files, spec, rows), in the order found; at most [`MAX_SHOWN`] rows
    /// differences among them
    pub problems: Vec<String>,
    /// row differences found in all (shown or not)
    pub differences: u64,
    /// table files checked against their recorded checksums
    pub files_checked: usize,
    /// jobs re-run (sampled) and jobs run for them (with chain prefixes)
    pub jobs: (u64, u64),
    /// columns compared, summed over tables
    pub columns: usize,
    /// values compared
    pub values: u64,
}

/// Row differences printed before the summary; the rest are counted.
pub const MAX_SHOWN: usize = 20;

/// Verifies `target` (a results directory or a `.tar.zst` archive of one), printing
/// each step through `say` as it ends.
pub fn verify(target: &Path, opts: &VerifyOptions, say: &mut dyn FnMut(&str)) -> Result<Outcome, VerifyError> {
    let signals = Signals::register();
    if target.is_file() {
        let t = Instant::now();
        let unpacked = unpack::unpack(target, &|| signals.raised()).map_err(|e| match e {
            unpack::UnpackError::Usage(m) => VerifyError::Usage(m),
            unpack::UnpackError::Interrupted(s) => VerifyError::Interrupted(s),
        })?;
        say(&format!(
            "archive   {}: unpacked into a temporary directory in {:.1} s (removed afterwards)",
            target.display(),
            t.elapsed().as_secs_f64()
        ));
        if unpacked.study().is_some() {
            return study::verify_study(unpacked.root(), &target.display().to_string(), opts, &signals, say);
        }
        return verify_dir(unpacked.root(), &target.display().to_string(), opts, &signals, say);
    }
    if target.join(format::Study::FILE).is_file() {
        return study::verify_study(target, &target.display().to_string(), opts, &signals, say);
    }
    verify_dir(target, &target.display().to_string(), opts, &signals, say)
}

fn verify_dir(
    dir: &Path,
    label: &str,
    opts: &VerifyOptions,
    signals: &Signals,
    say: &mut dyn FnMut(&str),
) -> Result<Outcome, VerifyError> {
    let started = Instant::now();
    let stop = || signals.raised();
    let checked = match check_dir(dir, &stop) {
        Ok(c) => c,
        Err(CheckError::Usage(m)) => return Err(VerifyError::Usage(m)),
        Err(CheckError::Interrupted(s)) => return Err(VerifyError::Interrupted(s)),
    };
    let m = &checked.manifest;
    let mut out = Outcome::default();
    say(&format!(
        "verify    {label}: spec {} (hash {}), {} jobs{}, made by gearsweep {} at {}",
        m.spec_name,
        short(&m.spec_hash),
        m.jobs_here(),
        m.shard.as_deref().map(|s| format!(" (shard {s})")).unwrap_or_default(),
        m.engine_version,
        short(&m.git_commit)
    ));

    // 1. Provenance, first: a newer engine may legitimately differ in round-off.
    let here = [
        ("engine version", m.engine_version.as_str(), env!("CARGO_PKG_VERSION")),
        ("git commit", m.git_commit.as_str(), env!("GEARSWEEP_GIT_COMMIT")),
        ("model version", m.model_version.as_str(), crate::sweep::MODEL_VERSION),
    ];
    let changed: Vec<String> =
        here.iter().filter(|(_, a, b)| a != b).map(|(what, a, b)| format!("{what}: stored {a}, this binary {b}")).collect();
    if changed.is_empty() {
        say("engine    the same engine version, git commit and model version as this binary");
    } else {
        for c in &changed {
            say(&format!("engine    DIFFERENT {c}"));
        }
        if opts.tolerance.is_none() {
            say("engine    comparing bit for bit anyway; another engine may differ in the last bits (pass --tolerance REL to bound them)");
        }
    }

    // 2. The files against the recorded checksums, and the job set against the plan.
    for l in &checked.lines {
        say(l);
    }
    out.files_checked = checked.files_checked;
    out.problems.extend(checked.problems.iter().cloned());
    if let Some((k, n)) = checked.pending {
        out.problems.push(format!(
            "the refinement is not finished: its rows plan {n} jobs for level {k} (a merge of the levels before; run level {k} with --level {k} --base DIR, or the whole spec without --shard)"
        ));
    }
    if matches!(m.level, Some(k) if k > 0) {
        say(&format!(
            "rows      a shard of refinement level {}: its points are planned from its base's rows; its jobs are re-run when the merged directory is verified",
            m.level.unwrap_or(0)
        ));
    }
    let plan = checked.plan.as_ref();

    // 3. The rows.
    if let Some(plan) = plan {
        let rd = ResultsDir::new(dir);
        if !rd.runs().exists() {
            if checked.jobs == 0 {
                say("rows      this directory holds no job (a shard of more shards than jobs): nothing to re-run");
            }
        } else {
            match read_runs(&rd.runs(), plan) {
                Err(e) => out.problems.push(format!("runs.parquet: cannot read the jobs to re-run: {e}")),
                Ok(runs) => rerun_and_compare(dir, plan, &runs, m, opts, signals, &mut out, say)?,
            }
            if plan.has_initial_axes() && m.shard.is_none() {
                check_attractors(&rd, plan, &mut out, say);
            }
            if m.shard.is_none() {
                check_bifurcations(&rd, plan, &mut out, say);
            }
        }
    }
    out.verified = out.problems.is_empty();
    let took = started.elapsed().as_secs_f64();
    if out.verified {
        say(&format!(
            "result    verified in {took:.1} s: {} files match their checksums; {} jobs re-run, {} columns, {} values {} (elapsed_s excluded)",
            out.files_checked,
            out.jobs.0,
            out.columns,
            out.values,
            match opts.tolerance {
                None => "identical bit for bit".to_string(),
                Some(t) => format!("within relative {t:e}"),
            }
        ));
    } else {
        for p in &out.problems {
            say(&format!("DIFFERENT {p}"));
        }
        let n_problems = out.problems.len() as u64 + out.differences.saturating_sub(MAX_SHOWN as u64);
        if out.differences > MAX_SHOWN as u64 {
            say(&format!("          … and {} more row differences", out.differences - MAX_SHOWN as u64));
        }
        say(&format!(
            "result    NOT verified ({took:.1} s): {} problem{}; {} jobs re-run, {} columns, {} values compared",
            n_problems,
            if n_problems == 1 { "" } else { "s" },
            out.jobs.0,
            out.columns,
            out.values
        ));
    }
    Ok(out)
}

/// `bifurcations.parquet` against the table derived again from the stored runs rows
/// (whose sampled rows are re-run above): the same rows, bit for bit.
fn check_bifurcations(rd: &ResultsDir, plan: &Plan, out: &mut Outcome, say: &mut dyn FnMut(&str)) {
    let path = rd.table(crate::store::rows::DERIVED);
    if !path.exists() {
        say("bifurcations NOT CHECKED: no bifurcations.parquet (written by a gearsweep from before 2026-12-17); `gearsweep bifurcations DIR` derives it from the runs rows");
        return;
    }
    let again =
        crate::sweep::bifurcations::derive(&plan.spec, &rd.runs()).and_then(|c| c.batch().map_err(|e| StoreError::at(&path, e)));
    match (crate::store::read_parquet(&path), again) {
        (Ok((stored, _)), Ok(again)) => {
            if stored.columns() == again.columns() && stored.schema().fields() == again.schema().fields() {
                say(&format!("bifurcations the {} transitions follow from the stored runs rows", stored.num_rows()));
            } else {
                out.problems.push(format!(
                    "bifurcations.parquet: its {} rows differ from the {} transitions the stored runs rows give",
                    stored.num_rows(),
                    again.num_rows()
                ));
            }
        }
        (Err(e), _) | (_, Err(e)) => out.problems.push(format!("bifurcations.parquet: cannot be derived again: {e}")),
    }
}

/// A basin map's `attractor` column against the numbers recomputed from the stored
/// runs and poincare tables (the rows those come from are re-run above).
fn check_attractors(rd: &ResultsDir, plan: &Plan, out: &mut Outcome, say: &mut dyn FnMut(&str)) {
    let stored = (|| -> Result<Vec<(u64, Option<u32>)>, StoreError> {
        let mut v = Vec::new();
        for b in read_batches(&rd.runs(), 8192)? {
            let b = b?;
            let view = View::runs(&b);
            let ids = view.u64("job_id").map_err(|m| StoreError::at(&rd.runs(), m))?;
            let a = view.u32("attractor").map_err(|m| StoreError::at(&rd.runs(), m))?;
            v.extend((0..b.num_rows()).map(|i| (ids.value(i), a.is_valid(i).then(|| a.value(i)))));
        }
        Ok(v)
    })();
    let again = crate::sweep::basin::attractors(plan, &rd.runs(), &rd.table("poincare"));
    match (stored, again) {
        (Ok(stored), Ok(again)) => {
            let wrong: Vec<u64> = stored.iter().filter(|(id, a)| again.get(id) != Some(a)).map(|(id, _)| *id).collect();
            if wrong.is_empty() {
                say(&format!(
                    "basins    the attractor numbers of all {} jobs follow from the stored Poincaré sets",
                    stored.len()
                ));
            } else {
                out.problems.push(format!(
                    "runs.parquet: the attractor numbers of {} jobs (first: job {}) differ from those the stored Poincaré sets give",
                    wrong.len(),
                    wrong[0]
                ));
            }
        }
        (Err(e), _) | (_, Err(e)) => out.problems.push(format!("the attractor column cannot be checked: {e}")),
    }
}

/// A directory under the system's temporary directory, removed with everything in it
/// when dropped.
#[derive(Debug)]
pub struct TempDir(PathBuf);

impl TempDir {
    /// A new, empty one named after `what`, this process and the time.
    pub fn new(what: &str) -> Result<TempDir, StoreError> {
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
        let p = std::env::temp_dir().join(format!("gearsweep-{what}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&p).map_err(|e| StoreError::at(&p, e))?;
        Ok(TempDir(p))
    }
    /// Its path.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
