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
mod branches;
mod curves;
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
use crate::store::StoreError;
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
    /// the temporary copy of an archive could not be written (exit 1)
    Storage(String),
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
    /// what is in the directory but not vouched for (kept out of "verified"): figures,
    /// and pages another engine wrote
    pub not_checked: Vec<String>,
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
            unpack::UnpackError::Storage(m) => VerifyError::Storage(m),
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
    check_pages(dir, changed.is_empty(), &mut out, say);
    if let Some(p) = checked.plan.as_ref().and_then(|p| p.spec.profile.as_ref()).filter(|p| !p.vouched) {
        say(&format!(
            "profile   [profile_values] of profile {:?} NOT CHECKED: written before its values carried a digest (2026-12-18), so nothing shows they are the profile file's",
            p.name
        ));
        out.not_checked.push(format!("the values of profile {:?}", p.name));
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
        }
    }
    out.verified = out.problems.is_empty();
    let took = started.elapsed().as_secs_f64();
    if out.verified {
        say(&format!(
            "result    verified in {took:.1} s: {} files match their checksums; {} jobs re-run, {} columns, {} values {} (elapsed_s excluded){}",
            out.files_checked,
            out.jobs.0,
            out.columns,
            out.values,
            match opts.tolerance {
                None => "identical bit for bit".to_string(),
                Some(t) => format!("within relative {t:e}"),
            },
            if out.not_checked.is_empty() { String::new() } else { format!("; NOT CHECKED: {}", out.not_checked.join("; ")) }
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

/// The pages (`report.html`, any `.html` under `plots/`) and the other figures under
/// `plots/` of a results directory, as paths relative to it.
pub(crate) fn pages_and_figures(dir: &Path) -> (Vec<String>, usize) {
    use crate::store::dir::{plots_entries, PlotsEntry};
    let (mut pages, mut figures) = (Vec::new(), 0);
    if dir.join(ResultsDir::REPORT).is_file() {
        pages.push(ResultsDir::REPORT.to_string());
    }
    for e in plots_entries(&ResultsDir::new(dir).plots()) {
        match e {
            PlotsEntry::File(r) if r.ends_with(".html") => pages.push(r),
            PlotsEntry::File(r) if crate::store::dir::is_figure(r.rsplit('/').next().unwrap_or("")) => figures += 1,
            _ => {}
        }
    }
    (pages, figures)
}

/// The pages of `dir` that are not the page `gearsweep report` writes from its tables
/// (each with why), or why that page cannot be written.
pub(crate) fn pages_not_written_here(dir: &Path, pages: &[String]) -> Result<Vec<String>, String> {
    if pages.is_empty() {
        return Ok(Vec::new());
    }
    let html = crate::report::page(dir).map_err(|e| match e {
        crate::plot::PlotFailure::Usage(m) | crate::plot::PlotFailure::Storage(m) => m,
    })?;
    Ok(pages.iter().filter(|p| std::fs::read(dir.join(p.as_str())).map_or(true, |b| b != html.as_bytes())).cloned().collect())
}

/// The pages against the page this binary writes from the tables: the same page is
/// vouched for; another is a difference (with the same engine) or not checked (another
/// engine's page may legitimately differ). The figures are never vouched for: the
/// manifest does not record them.
fn check_pages(dir: &Path, same_engine: bool, out: &mut Outcome, say: &mut dyn FnMut(&str)) {
    let (pages, figures) = pages_and_figures(dir);
    match pages_not_written_here(dir, &pages) {
        Err(e) => out.problems.push(format!("{}: the page cannot be written again to compare: {e}", pages.join(", "))),
        Ok(other) => {
            for p in &pages {
                if !other.contains(p) {
                    say(&format!("page      {p}: the page gearsweep report writes from these tables, byte for byte"));
                } else if same_engine {
                    out.problems.push(format!(
                        "{p}: not the page gearsweep report writes from these tables (edited, or not written by gearsweep report); write it again with gearsweep report DIR (or remove it)"
                    ));
                } else {
                    say(&format!(
                        "page      {p} NOT CHECKED: not the page this gearsweep writes, and the directory was written by another"
                    ));
                    out.not_checked.push(p.clone());
                }
            }
        }
    }
    if figures > 0 {
        say(&format!("figures   {figures} under plots/ NOT CHECKED: the manifest does not record figures (gearsweep plot draws them again from the tables)"));
        out.not_checked.push(format!("{figures} figures under plots/"));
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
        let base = std::env::temp_dir();
        if !base.is_dir() {
            // TMPDIR names a directory that is not there: it is not made (nor left behind)
            return Err(StoreError::at(&base, "the temporary directory (TMPDIR) does not exist"));
        }
        let p = base.join(format!("gearsweep-{what}-{}-{nanos}", std::process::id()));
        std::fs::create_dir(&p).map_err(|e| StoreError::at(&p, e))?;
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
