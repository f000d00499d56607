//! The rows: the plan's job set against the runs rows, every other table's ids among
//! them, the manifest's counts and each table's metadata.

use super::found::{clip, list, show_counts, sorted, CheckError, Checked, SHOWN};
use crate::store::dir::ResultsDir;
use crate::store::manifest::Manifest;
use crate::store::rows::{FILES, TABLES};
use crate::store::view::View;
use crate::store::{job_ids, read_meta};
use crate::sweep::plan::Plan;
use crate::sweep::shard::Units;
use arrow_array::Array;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ProjectionMask;
use std::collections::{BTreeMap, HashSet};
use std::path::Path;

/// The `job_id` (and, for runs, `status`) column of a table, read batch by batch with the
/// other columns left on disk. Calls `row(id, status)` per row.
pub(super) fn scan_ids(
    path: &Path,
    with_status: bool,
    stop: &dyn Fn() -> Option<i32>,
    row: &mut dyn FnMut(u64, Option<&str>),
) -> Result<Result<(), String>, CheckError> {
    let inner = || -> Result<ParquetRecordBatchReaderBuilder<std::fs::File>, String> {
        let f = std::fs::File::open(path).map_err(|e| e.to_string())?;
        ParquetRecordBatchReaderBuilder::try_new(f).map_err(|e| e.to_string())
    };
    let b = match inner() {
        Ok(b) => b,
        Err(e) => return Ok(Err(format!("cannot be read as Parquet: {e}"))),
    };
    let schema = b.schema().clone();
    let mut roots = Vec::new();
    for col in std::iter::once("job_id").chain(with_status.then_some("status")) {
        match schema.index_of(col) {
            Ok(i) => roots.push(i),
            Err(_) => return Ok(Err(format!("has no {col} column"))),
        }
    }
    let mask = ProjectionMask::roots(b.parquet_schema(), roots);
    let reader = match b.with_projection(mask).with_batch_size(65_536).build() {
        Ok(r) => r,
        Err(e) => return Ok(Err(format!("cannot be read as Parquet: {e}"))),
    };
    for batch in reader {
        if let Some(s) = stop() {
            return Err(CheckError::Interrupted(s));
        }
        let batch = match batch {
            Ok(b) => b,
            Err(e) => return Ok(Err(format!("cannot be read as Parquet: {e}"))),
        };
        let ids = match job_ids(&batch) {
            Ok(i) => i,
            Err(e) => return Ok(Err(e)),
        };
        let status = if with_status { View::runs(&batch).str_opt("status") } else { None };
        if with_status && status.is_none() {
            return Ok(Err("its status column is not text".into()));
        }
        for i in 0..batch.num_rows() {
            if ids.is_null(i) {
                return Ok(Err("a row has a null job_id".into()));
            }
            row(ids.value(i), status.and_then(|s| s.is_valid(i).then(|| s.value(i))));
        }
    }
    Ok(Ok(()))
}

pub(super) fn check_rows(
    dir: &Path,
    plan: &Plan,
    shard: Option<(u64, u64)>,
    units: Units,
    c: &mut Checked,
    stop: &dyn Fn() -> Option<i32>,
) -> Result<(), CheckError> {
    let rd = ResultsDir::new(dir);
    // a whole run: every level of the plan; a shard: its one level's share
    let want = Expected::new(plan, shard, units);
    c.jobs = want.jobs;
    let mut problems: Vec<String> = Vec::new();
    let runs_exists = rd.runs().exists();
    let runs = if runs_exists {
        match scan_runs(&rd, &want, c.manifest.jobs, stop)? {
            Ok(r) => r,
            Err(e) => {
                c.problems.push(format!("runs.parquet: {e}"));
                return Ok(());
            }
        }
    } else {
        if want.jobs > 0 {
            problems.push(format!("runs.parquet: missing, but {} has {} jobs", want.of, want.jobs));
        }
        RunsScan::new(c.manifest.jobs.max(plan.total()))
    };
    if runs_exists {
        runs.problems(&want, &mut problems);
    }
    check_manifest_counts(&c.manifest, runs_exists.then_some(&runs), &mut problems);
    let tables = check_other_tables(&rd, &want, &runs.seen, runs_exists, stop, &mut problems)?;
    check_metadata(&rd, &c.manifest, &mut problems);
    if problems.is_empty() {
        c.lines.push(format!(
            "complete  all {} jobs of {} have exactly one runs row, in run order; the rows of {tables} other table{} belong to them; status counts and the metadata of every table match manifest.json",
            want.jobs,
            want.of,
            if tables == 1 { "" } else { "s" }
        ));
    }
    c.problems.extend(problems);
    Ok(())
}

/// The jobs a directory must hold: a whole run's plan, or one shard's share of a level.
struct Expected<'a> {
    plan: &'a Plan,
    units: Units,
    whole: bool,
    /// how the set is named in a message
    of: String,
    jobs: u64,
}

impl<'a> Expected<'a> {
    fn new(plan: &'a Plan, shard: Option<(u64, u64)>, units: Units) -> Expected<'a> {
        let whole = shard.is_none();
        let of = match shard {
            Some((k, n)) => format!("shard {k}/{n} of the plan"),
            None => "the plan".into(),
        };
        Expected { plan, units, whole, of, jobs: if whole { plan.total() } else { units.jobs(plan) } }
    }
    fn contains(&self, id: u64) -> bool {
        if self.whole {
            id < self.plan.total()
        } else {
            self.units.contains(self.plan, id)
        }
    }
    /// The first jobs (at most [`SHOWN`]) without a row, in run order.
    fn first_missing(&self, seen: &JobSet) -> Vec<u64> {
        let plan = self.plan;
        let ids = |slot: u64| if self.whole { plan.chain(slot) } else { self.units.ids(plan, slot) };
        let slots = if self.whole { plan.chain_count() + plan.total() - plan.count } else { self.units.slots() };
        let mut missing = Vec::new();
        for slot in 0..slots {
            for id in ids(slot) {
                if !seen.contains(id) {
                    missing.push(id);
                    if missing.len() == SHOWN {
                        return missing;
                    }
                }
            }
        }
        missing
    }
}

/// What one pass over the runs rows found.
struct RunsScan {
    /// one bit per job of the plan (a plan holds at most 10^9 jobs: 125 MB at worst,
    /// 1.25 MB for 10^7), not a hash set of ids
    seen: JobSet,
    panicked: HashSet<u64>,
    counts: BTreeMap<String, u64>,
    outside: Vec<u64>,
    twice: Vec<u64>,
    disorder: Option<u64>,
}

impl RunsScan {
    fn new(all: u64) -> RunsScan {
        RunsScan {
            seen: JobSet::new(all),
            panicked: HashSet::new(),
            counts: BTreeMap::new(),
            outside: Vec::new(),
            twice: Vec::new(),
            disorder: None,
        }
    }

    /// Rows outside the set, twice, out of run order, or missing.
    fn problems(&self, want: &Expected, problems: &mut Vec<String>) {
        let of = &want.of;
        if !self.outside.is_empty() {
            problems.push(format!(
                "runs.parquet: rows of jobs that are not in {of} (a plan of {} jobs): {}",
                want.plan.total(),
                list(&self.outside)
            ));
        }
        if !self.twice.is_empty() {
            problems.push(format!("runs.parquet: more than one row for jobs {}", list(&self.twice)));
        }
        if let Some(id) = self.disorder {
            problems.push(format!("runs.parquet: rows not in run order (from job {id}); gearsweep writes them in run order"));
        }
        let (found, expected) = (self.seen.len(), want.jobs);
        if found < expected {
            let missing = want.first_missing(&self.seen);
            let more = if expected - found > missing.len() as u64 {
                format!(" … ({} in all)", expected - found)
            } else {
                String::new()
            };
            problems.push(format!(
                "runs.parquet: {found} of the {expected} jobs of {of} have a row; no row for jobs {}{more}",
                missing.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")
            ));
        }
    }
}

/// One pass over `runs.parquet`: which jobs have rows, their statuses, and what is odd.
fn scan_runs(
    rd: &ResultsDir,
    want: &Expected,
    manifest_jobs: u64,
    stop: &dyn Fn() -> Option<i32>,
) -> Result<Result<RunsScan, String>, CheckError> {
    let mut s = RunsScan::new(manifest_jobs.max(want.plan.total()));
    let mut last_key: Option<(u64, u64)> = None;
    let r = scan_ids(&rd.runs(), true, stop, &mut |id, status| {
        if !want.contains(id) {
            s.outside.push(id);
            return;
        }
        if !s.seen.insert(id) {
            s.twice.push(id);
            return;
        }
        let key = want.plan.run_key(id);
        if s.disorder.is_none() && last_key.is_some_and(|k| k >= key) {
            s.disorder = Some(id);
        }
        last_key = Some(key);
        if status == Some("panic") {
            s.panicked.insert(id);
        }
        *s.counts.entry(status.unwrap_or("(null)").to_string()).or_default() += 1;
    })?;
    Ok(r.map(|()| s))
}

/// The manifest's status counts and panics against the runs rows (`None`: no runs table).
fn check_manifest_counts(m: &Manifest, runs: Option<&RunsScan>, problems: &mut Vec<String>) {
    let Some(runs) = runs else {
        if m.jobs_here() != 0 {
            problems
                .push(format!("manifest.json: status_counts {}, but there is no runs.parquet", show_counts(&m.status_counts)));
        }
        return;
    };
    if runs.counts != m.status_counts {
        problems.push(format!(
            "manifest.json: status_counts {}, but runs.parquet holds {}",
            show_counts(&m.status_counts),
            show_counts(&runs.counts)
        ));
    }
    let named: HashSet<u64> = m.panics.iter().map(|p| p.job_id).collect();
    if named != runs.panicked {
        let mut odd: Vec<u64> = named.symmetric_difference(&runs.panicked).copied().collect();
        odd.sort_unstable();
        problems.push(format!(
            "manifest.json: panics names jobs {:?}, but the runs rows with status panic are jobs {:?} (they differ in {})",
            sorted(&named),
            sorted(&runs.panicked),
            list(&odd)
        ));
    }
}

/// Every other table's rows belong to jobs with a runs row, in run order; the number of
/// other tables.
fn check_other_tables(
    rd: &ResultsDir,
    want: &Expected,
    seen: &JobSet,
    runs_exists: bool,
    stop: &dyn Fn() -> Option<i32>,
    problems: &mut Vec<String>,
) -> Result<usize, CheckError> {
    let of = &want.of;
    let mut tables = 0usize;
    for t in TABLES.iter().filter(|t| **t != "runs") {
        let path = rd.table(t);
        if !path.is_file() {
            continue;
        }
        tables += 1;
        let (mut foreign, mut orphan, mut disorder) = (Vec::new(), Vec::new(), None);
        let mut last: Option<(u64, u64)> = None;
        let r = scan_ids(&path, false, stop, &mut |id, _| {
            if !want.contains(id) {
                if foreign.last() != Some(&id) {
                    foreign.push(id);
                }
                return;
            }
            if !seen.contains(id) && orphan.last() != Some(&id) {
                orphan.push(id);
            }
            let key = want.plan.run_key(id);
            if disorder.is_none() && last.is_some_and(|k| k > key) {
                disorder = Some(id);
            }
            last = Some(key);
        })?;
        match r {
            Err(e) => problems.push(format!("{t}.parquet: {e}")),
            Ok(()) => {
                if !foreign.is_empty() {
                    problems.push(format!("{t}.parquet: rows of jobs that are not in {of}: {}", list(&foreign)));
                }
                if !orphan.is_empty() && runs_exists {
                    problems.push(format!("{t}.parquet: rows of jobs that have no runs row: {}", list(&orphan)));
                }
                if let Some(id) = disorder {
                    problems.push(format!("{t}.parquet: rows not in run order (from job {id})"));
                }
            }
        }
    }
    Ok(tables)
}

/// Each table's metadata is the manifest's.
fn check_metadata(rd: &ResultsDir, m: &Manifest, problems: &mut Vec<String>) {
    for t in FILES {
        let path = rd.table(t);
        if !path.is_file() {
            continue;
        }
        let want: Vec<(&str, &str)> = vec![
            ("engine_version", &m.engine_version),
            ("git_commit", &m.git_commit),
            ("model_version", &m.model_version),
            ("spec_name", &m.spec_name),
            ("spec_hash", &m.spec_hash),
            ("spec_toml", &m.spec_toml),
            ("table", t),
        ];
        match read_meta(&path) {
            Err(e) => problems.push(format!("{t}.parquet: its metadata cannot be read: {}", e.message)),
            Ok(meta) => {
                let have: BTreeMap<&str, &str> = meta.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
                for (k, v) in &want {
                    match have.get(k) {
                        None => problems.push(format!("{t}.parquet: no metadata {k} (manifest.json: {})", clip(v))),
                        Some(h) if h != v => {
                            problems.push(format!("{t}.parquet: metadata {k} is {}, manifest.json says {}", clip(h), clip(v)))
                        }
                        Some(_) => {}
                    }
                }
                for k in have.keys().filter(|k| !want.iter().any(|(w, _)| w == *k)) {
                    problems.push(format!("{t}.parquet: metadata {k} that gearsweep does not write"));
                }
            }
        }
    }
}

/// A set of job ids below a plan's count, one bit each.
struct JobSet {
    bits: Vec<u64>,
    len: u64,
}

impl JobSet {
    fn new(count: u64) -> JobSet {
        JobSet { bits: vec![0; count.div_ceil(64) as usize], len: 0 }
    }
    /// Adds `id` (below the count); false if it was there.
    fn insert(&mut self, id: u64) -> bool {
        let (w, b) = ((id / 64) as usize, id % 64);
        let new = self.bits[w] & (1 << b) == 0;
        self.bits[w] |= 1 << b;
        self.len += new as u64;
        new
    }
    fn contains(&self, id: u64) -> bool {
        self.bits.get((id / 64) as usize).is_some_and(|w| w & (1 << (id % 64)) != 0)
    }
    fn len(&self) -> u64 {
        self.len
    }
}
