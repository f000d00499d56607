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
//!   equal to the manifest's.
//!
//! Every claim is a comparison with the plan and the manifest, never with what happens
//! to be there.

use super::plan::Plan;
use super::refine::{derive, read_table};
use super::shard::Units;
use crate::spec::{text_hash, Spec};
use crate::store::dir::ResultsDir;
use crate::store::manifest::{hex, provenance, short, Manifest};
use crate::store::rows::{FILES, TABLES};
use crate::store::view::View;
use crate::store::{job_ids, read_meta};
use arrow_array::Array;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ProjectionMask;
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
const SHOWN: usize = 10;

/// The table file names a manifest may record.
fn table_file(name: &str) -> bool {
    FILES.iter().any(|t| name == format!("{t}.parquet"))
}

/// Entries of a results directory that no checksum covers, each with what it may be.
const UNCOVERED_DIRS: [&str; 3] = [ResultsDir::PLOTS, ResultsDir::SLURM, ResultsDir::SHARDS];

/// The figure files `plot` writes into `plots/` (and `archive` packs), and the pages of
/// `report` (`DIR/report.html`, or any `--out` under `plots/`).
pub fn is_figure(name: &str) -> bool {
    [".png", ".svg", ".csv", ".html"].iter().any(|e| name.len() > e.len() && name.ends_with(e))
}

/// The manifest of a completed results directory, or why `dir` is not one.
pub fn completed_manifest(dir: &Path) -> Result<Manifest, String> {
    let rd = ResultsDir::new(dir);
    if !dir.is_dir() {
        return Err(format!("{}: no such directory", dir.display()));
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
        None => Err(format!("{}: no manifest.json; not a completed results directory of gearsweep", dir.display())),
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

/// With `[refine]`: the plan of every level the stored rows plan, checked against the
/// manifest's `levels`, and the jobs the directory must hold. A whole run
/// re-derives every level from its rows; a shard of level 0 holds the grid's share; a
/// shard of level k ≥ 1 holds that level's share of the counts it records (its points
/// are re-derived when it is merged with its base). Without `[refine]`: the plan as is.
pub(super) fn checked_levels(dir: &Path, plan: Plan, shard: Option<(u64, u64)>, c: &mut Checked) -> Option<(Plan, Units)> {
    let m = &c.manifest;
    let Some(r) = plan.spec.refine.clone() else {
        if m.levels.is_some() || m.level.is_some() {
            c.problems.push("manifest.json: records refinement levels, but its spec has no [refine]".into());
            return None;
        }
        let units = Units::new(&plan, 0, shard);
        return Some((plan, units));
    };
    let Some(counts) = m.levels.clone().filter(|v| !v.is_empty() && v[0] == plan.count) else {
        c.problems.push(format!(
            "manifest.json: levels = {:?}, but a [refine] run records its jobs per level, level 0 = the grid's {}",
            m.levels, plan.count
        ));
        return None;
    };
    if counts.iter().sum::<u64>() != m.jobs || counts.len() > r.levels as usize + 1 {
        c.problems.push(format!(
            "manifest.json: levels = {counts:?} (at most {} levels after the grid), but jobs = {}",
            r.levels, m.jobs
        ));
        return None;
    }
    let last = counts.len() as u32 - 1;
    match (shard, m.level) {
        (Some(_), Some(k)) if k == last => {
            c.lines.push(format!("refine    a shard of level {k} of {}: levels 0 … {k} hold {counts:?} jobs", r.levels));
            let units = Units::from_counts(&plan, &counts, k, shard);
            return Some((plan, units));
        }
        (None, None) => {}
        _ => {
            c.problems.push(format!(
                "manifest.json: shard {:?} and level {:?} do not fit levels = {counts:?} (a shard runs the last level it records; a whole run has no level)",
                m.shard, m.level
            ));
            return None;
        }
    }
    let rd = ResultsDir::new(dir);
    let rows = if rd.runs().exists() {
        match read_table(&rd.runs(), &r.on) {
            Ok(v) => v,
            Err(e) => {
                c.problems.push(format!("runs.parquet: {e}"));
                return None;
            }
        }
    } else {
        Default::default()
    };
    let derived = match derive(&plan, &rows, r.levels) {
        Ok(d) => d,
        Err(e) => {
            c.problems.push(e);
            return None;
        }
    };
    let mut levels = derived.levels;
    let planned: Vec<u64> = std::iter::once(plan.count).chain(levels.iter().map(|l| l.points.len() as u64)).collect();
    let upto = (counts.len() - 1).min(levels.len());
    if planned[..=upto] != counts[..=upto] || counts.len() > planned.len() {
        c.problems.push(format!(
            "manifest.json: levels = {counts:?}, but the stored rows plan {planned:?} (refinement re-derived from runs.parquet)"
        ));
    }
    c.pending = (planned.len() > counts.len()).then(|| (counts.len() as u32, planned[counts.len()]));
    match c.pending {
        Some((k, n)) => c.lines.push(format!(
            "refine    levels 0 … {} re-derived from the rows: {:?} jobs; level {k} would add {n} more (a merge of the levels so far)",
            counts.len() - 1,
            &planned[..counts.len()]
        )),
        None => c.lines.push(format!(
            "refine    every level re-derived from the rows: {planned:?} jobs over levels 0 … {} of at most {}{}",
            planned.len() - 1,
            r.levels,
            if (planned.len() as u32) <= r.levels && derived.incomplete.is_none() { " (the last level added no point)" } else { "" }
        )),
    }
    levels.truncate(counts.len() - 1);
    let plan = plan.with_levels(levels);
    let units = Units::new(&plan, 0, None);
    Some((plan, units))
}

/// The size and SHA-256 of a file, read in 1 MiB blocks with a stop check between them.
pub fn hash_file(path: &Path, stop: &dyn Fn() -> Option<i32>) -> Result<Result<(u64, String), std::io::Error>, CheckError> {
    use sha2::{Digest, Sha256};
    use std::io::Read;
    let mut f = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) => return Ok(Err(e)),
    };
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut n = 0u64;
    loop {
        if let Some(s) = stop() {
            return Err(CheckError::Interrupted(s));
        }
        let k = match f.read(&mut buf) {
            Ok(k) => k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Ok(Err(e)),
        };
        if k == 0 {
            break;
        }
        h.update(&buf[..k]);
        n += k as u64;
    }
    Ok(Ok((n, hex(&h.finalize()))))
}

/// A manifest without checksums: an engine before 1.0 wrote none, and without them no
/// table can be vouched for, so it is refused with the command that re-runs it.
fn no_checksums(m: &Manifest, dir: &Path) -> String {
    format!(
        "manifest.json: records no checksums (an older gearsweep, {} at commit {}, or an edit), so no table can be checked; re-run it with this gearsweep: gearsweep run SPEC --out {} --force",
        m.engine_version,
        short(&m.git_commit),
        crate::store::manifest::shell_quote(&dir.display().to_string())
    )
}

fn check_files(dir: &Path, c: &mut Checked, stop: &dyn Fn() -> Option<i32>) -> Result<(), CheckError> {
    let m = &c.manifest;
    let mut problems = Vec::new();
    let Some(files) = &m.files else {
        c.problems.push(no_checksums(m, dir));
        return Ok(());
    };
    let (mut ok, mut bytes) = (0usize, 0u64);
    let mut listed: HashSet<&str> = HashSet::new();
    for f in files {
        if !table_file(&f.path) {
            problems.push(format!(
                "manifest.json: files entry {:?} is not a table file of a results directory (allowed: {}); it was not read",
                f.path,
                FILES.iter().map(|t| format!("{t}.parquet")).collect::<Vec<_>>().join(", ")
            ));
            continue;
        }
        if !listed.insert(f.path.as_str()) {
            problems.push(format!("manifest.json: files lists {} twice", f.path));
            continue;
        }
        c.files_checked += 1;
        let path = dir.join(&f.path);
        match std::fs::symlink_metadata(&path) {
            Err(_) => {
                problems.push(format!("{}: missing (manifest.json records {} bytes)", f.path, f.bytes));
                continue;
            }
            Ok(md) if !md.file_type().is_file() => {
                problems.push(format!(
                    "{}: not a regular file (a link or a directory); a results directory holds plain files",
                    f.path
                ));
                continue;
            }
            Ok(md) if md.len() != f.bytes => {
                problems.push(format!("{}: changed ({} bytes, manifest.json records {})", f.path, md.len(), f.bytes));
                continue;
            }
            Ok(_) => {}
        }
        match hash_file(&path, stop)? {
            Err(e) => problems.push(format!("{}: cannot read: {e}", f.path)),
            Ok((_, sha)) if sha != f.sha256 => problems.push(format!(
                "{}: changed (SHA-256 {}…, manifest.json records {}…)",
                f.path,
                short(&sha),
                short(&f.sha256)
            )),
            Ok(_) => {
                ok += 1;
                bytes += f.bytes;
            }
        }
    }
    // What else the directory holds.
    let mut names: Vec<(String, std::fs::FileType)> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten().filter_map(|e| Some((e.file_name().to_string_lossy().into_owned(), e.file_type().ok()?))).collect()
        })
        .unwrap_or_default();
    names.sort_by(|a, b| a.0.cmp(&b.0));
    for (n, ft) in &names {
        let n = n.as_str();
        if n == Manifest::FILE || listed.contains(n) {
            continue;
        }
        let ok_kind = match n {
            ".lock" => ft.is_file(),
            ResultsDir::PROVENANCE | ResultsDir::SPEC | ResultsDir::REPORT => ft.is_file(),
            _ if UNCOVERED_DIRS.contains(&n) => ft.is_dir(),
            _ => false,
        };
        if !ok_kind {
            problems.push(format!("{n}: not recorded in manifest.json (an extra file)"));
        }
    }
    let spec_toml = dir.join(ResultsDir::SPEC);
    if spec_toml.is_file() {
        match std::fs::read(&spec_toml) {
            Ok(b) if b == m.spec_toml.as_bytes() => {}
            Ok(_) => problems.push("spec.toml: differs from the spec manifest.json records (spec_toml)".into()),
            Err(e) => problems.push(format!("spec.toml: cannot read: {e}")),
        }
    }
    let prov = dir.join(ResultsDir::PROVENANCE);
    if prov.is_file() {
        match std::fs::read_to_string(&prov) {
            Ok(t) => {
                let name = t
                    .lines()
                    .next()
                    .and_then(|l| l.strip_prefix("# Provenance of `"))
                    .and_then(|l| l.strip_suffix('`'))
                    .unwrap_or("");
                if t != provenance(m, name) {
                    problems.push(
                        "PROVENANCE.md: differs from the one manifest.json gives (gearsweep archive writes it from the manifest)"
                            .into(),
                    );
                }
            }
            Err(e) => problems.push(format!("PROVENANCE.md: cannot read: {e}")),
        }
    }
    let plots = ResultsDir::new(dir).plots();
    if plots.is_dir() {
        check_plots(&plots, ResultsDir::PLOTS, &mut problems);
    }
    c.lines.push(format!(
        "files     {ok} of {} table files match the size and SHA-256 in manifest.json ({:.1} MB)",
        files.len(),
        bytes as f64 / 1e6
    ));
    c.problems.extend(problems);
    Ok(())
}

/// `plots/` holds figures (and directories of them) only.
fn check_plots(dir: &Path, rel: &str, problems: &mut Vec<String>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        problems.push(format!("{rel}: cannot be read"));
        return;
    };
    let mut entries: Vec<_> = rd.flatten().collect();
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let n = e.file_name().to_string_lossy().into_owned();
        let r = format!("{rel}/{n}");
        match e.file_type() {
            Ok(ft) if ft.is_dir() => check_plots(&e.path(), &r, problems),
            Ok(ft) if ft.is_file() && is_figure(&n) => {}
            _ => problems.push(format!(
                "{r}: not a figure (plots/ holds the .png, .svg and .csv files gearsweep plot writes; nothing else is covered by the manifest)"
            )),
        }
    }
}

/// The `job_id` (and, for runs, `status`) column of a table, read batch by batch with the
/// other columns left on disk. Calls `row(id, status)` per row.
fn scan_ids(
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

fn check_rows(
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

/// Up to [`SHOWN`] ids, and how many in all when there are more.
fn list(v: &[u64]) -> String {
    let mut s: Vec<String> = v.iter().take(SHOWN).map(u64::to_string).collect();
    if v.len() > SHOWN {
        s.push(format!("… ({} in all)", v.len()));
    }
    s.join(", ")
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

/// A value for a message: text cut to 40 characters, quoted.
fn clip(s: &str) -> String {
    let one: String = s.chars().take(40).collect::<String>().replace('\n', "\\n");
    if s.chars().count() > 40 {
        format!("{one:?}…")
    } else {
        format!("{one:?}")
    }
}

fn sorted(s: &HashSet<u64>) -> Vec<u64> {
    let mut v: Vec<u64> = s.iter().copied().collect();
    v.sort_unstable();
    v
}

fn show_counts(c: &BTreeMap<String, u64>) -> String {
    if c.is_empty() {
        return "{} (no job)".into();
    }
    c.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ")
}
