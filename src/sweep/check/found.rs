//! What a check found, and the small helpers its messages share.

use super::super::plan::Plan;
use crate::store::manifest::Manifest;
use std::collections::{BTreeMap, HashSet};
use std::path::Path;

/// Why a directory could not be checked at all (a difference is not an error).
#[derive(Debug)]
pub enum CheckError {
    /// not a completed results directory (exit 2)
    Usage(String),
    /// SIGINT or SIGTERM arrived
    Interrupted(i32),
}

/// What [`check_dir`] found.
#[derive(Debug)]
pub struct Checked {
    /// the directory's manifest
    pub manifest: Manifest,
    /// the plan of its stored spec, when that spec hashes to its hash and plans
    pub plan: Option<Plan>,
    /// every inconsistency, each naming the file, the job or the value and what was
    /// expected; empty when the directory is what its manifest says
    pub problems: Vec<String>,
    /// what was checked, one line per step, for `verify` to print
    pub lines: Vec<String>,
    /// table files compared with their recorded size and SHA-256
    pub files_checked: usize,
    /// the jobs the plan (or shard) holds
    pub jobs: u64,
    /// `[refine]`: a merge of the levels so far (`gearsweep slurm` writes them between
    /// levels): the next level and the jobs the rows plan for it
    pub pending: Option<(u32, u64)>,
}

impl Checked {
    /// The problems as one message for a command that refuses the directory.
    pub fn refusal(&self, dir: &Path, what: &str) -> String {
        let more = match self.problems.len() {
            0 | 1 => String::new(),
            n => format!(" (and {} more)", n - 1),
        };
        format!(
            "{}: does not match its manifest: {}{more}; {what}; run gearsweep verify {} to see every difference",
            dir.display(),
            self.problems.first().map(String::as_str).unwrap_or(""),
            crate::store::manifest::shell_quote(&dir.display().to_string())
        )
    }
}

/// Problems listed per kind before the rest are counted.
pub(super) const SHOWN: usize = 10;

/// Up to [`SHOWN`] ids, and how many in all when there are more.
pub(super) fn list(v: &[u64]) -> String {
    let mut s: Vec<String> = v.iter().take(SHOWN).map(u64::to_string).collect();
    if v.len() > SHOWN {
        s.push(format!("… ({} in all)", v.len()));
    }
    s.join(", ")
}

/// A value for a message: text cut to 40 characters, quoted.
pub(super) fn clip(s: &str) -> String {
    let one: String = s.chars().take(40).collect::<String>().replace('\n', "\\n");
    if s.chars().count() > 40 {
        format!("{one:?}…")
    } else {
        format!("{one:?}")
    }
}

pub(super) fn sorted(s: &HashSet<u64>) -> Vec<u64> {
    let mut v: Vec<u64> = s.iter().copied().collect();
    v.sort_unstable();
    v
}

pub(super) fn show_counts(c: &BTreeMap<String, u64>) -> String {
    if c.is_empty() {
        return "{} (no job)".into();
    }
    c.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ")
}
