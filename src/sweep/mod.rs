//! Sweeps: plans (grid → jobs), the rayon executor with resumable parts,
//! shards and merge.

pub mod base;
pub mod basin;
pub mod bifurcations;
pub mod check;
pub mod execute;
pub mod lattice;
pub mod merge;
mod parts;
pub mod plan;
pub mod refine;
mod shard;
pub mod slurm;
mod tables;
pub mod test_hooks;

use crate::store::StoreError;

/// Why a run did not complete.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// the user's mistake: exit code 2, nothing written
    #[error("{0}")]
    Usage(String),
    /// a storage failure: exit code 1
    #[error(transparent)]
    Store(#[from] StoreError),
    /// an input differs from its own manifest (exit code 1): the message names it
    #[error("{0}")]
    Damaged(String),
    /// SIGINT (130) or SIGTERM (143): finished jobs are flushed
    #[error("interrupted by signal {signal} after {done} of {total} jobs; continue with --resume")]
    Interrupted {
        /// the signal number
        signal: i32,
        /// jobs written before it arrived
        done: u64,
        /// jobs of the run
        total: u64,
    },
}

/// Where a run reports its progress and its notes: the library prints nothing itself
/// (the binary draws a bar or progress lines; tests and library users may stay silent).
pub trait Report {
    /// The run starts with `total` jobs to run.
    fn start(&self, _total: u64) {}
    /// A job finished: `ran` so far in this process, `non_ok` of them not `ok`, since `started`.
    fn job_done(&self, _ran: u64, _non_ok: u64, _started: std::time::Instant) {}
    /// Every job is written.
    fn finish(&self) {}
    /// `[refine]`: level `level` of at most `levels` starts, with `jobs` jobs.
    fn level(&self, _level: u32, _levels: u32, _jobs: u64) {}
    /// Something the user should know that is not an error (a stale lock taken over, a
    /// broken part dropped).
    fn note(&self, _message: &str) {}
    /// A line of a running job's progress (a continuation's points, as they are found).
    fn progress(&self, _line: &str) {}
}

/// A [`Report`] that drops everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;
impl Report for Silent {}

/// Version of the model the engine implements (the MODEL.md it was checked against).
pub const MODEL_VERSION: &str = "MODEL.md sections 1-12 (shared/golden as of 2026-12)";

/// Key-value metadata written into every table and the manifest.
pub fn metadata(spec: &crate::spec::Spec) -> Vec<(String, String)> {
    vec![
        ("engine_version".into(), env!("CARGO_PKG_VERSION").into()),
        ("git_commit".into(), env!("GEARSWEEP_GIT_COMMIT").into()),
        ("model_version".into(), MODEL_VERSION.into()),
        ("spec_name".into(), spec.name.clone()),
        ("spec_hash".into(), spec.hash.clone()),
        ("spec_toml".into(), spec.text.clone()),
    ]
}

/// A duration for an estimate: seconds under 2 min, minutes under 2 h, else hours.
pub fn human_duration(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.1} min", s / 60.0)
    } else if s < 3.6e7 {
        format!("{:.1} h", s / 3600.0)
    } else {
        // past 10⁴ hours a fixed-point figure runs to hundreds of digits
        format!("{:.1e} h", s / 3600.0)
    }
}

/// A number as a person reads it: plain when it is short, with an exponent when plain
/// would run to many digits (f64's `Display` never uses one: 1e300 is 301 digits).
pub fn human_number(x: f64) -> String {
    let a = x.abs();
    if a != 0.0 && a.is_finite() && !(1e-4..1e15).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

impl From<crate::store::dir::LockError> for RunError {
    fn from(e: crate::store::dir::LockError) -> RunError {
        match e {
            crate::store::dir::LockError::Usage(m) => RunError::Usage(m),
            crate::store::dir::LockError::Storage(e) => RunError::Store(e),
        }
    }
}
