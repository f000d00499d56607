//! `gearsweep verify`: the proof that a results directory (or an archive of one) holds
//! what its stated spec and engine produce. Three steps, each reported as it ends:
//!
//! 1. the provenance: the stored engine version, git commit and model version against
//!    the running binary's, and the stored spec against its hash;
//! 2. the files: every table file against the size and SHA-256 the manifest records (a
//!    missing, extra or changed file is named);
//! 3. the rows: a reproducible sample of jobs re-run from the spec stored in the
//!    manifest, every column of every table compared with the stored rows bit for bit
//!    (all but `elapsed_s`), or within a relative tolerance.

pub mod archive;

use crate::job::{JobResult, Status};
use crate::signals::Signals;
use crate::store::compare::Cell;
use crate::store::dir::ResultsDir;
use crate::store::manifest::{short, FileSum, Manifest};
use crate::store::rows::TableRows;
use crate::store::{job_ids, read_batches, StoreError};
use crate::sweep::execute::run_one;
use crate::sweep::plan::Plan;
use crate::sweep::spec::{text_hash, Spec};
use arrow_array::{Array, BooleanArray, Float64Array, RecordBatch, StringArray};
use rand_chacha::rand_core::{Rng, SeedableRng};
use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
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
        let unpacked = archive::unpack(target, &|| signals.raised()).map_err(|e| match e {
            archive::UnpackError::Usage(m) => VerifyError::Usage(m),
            archive::UnpackError::Interrupted(s) => VerifyError::Interrupted(s),
        })?;
        say(&format!(
            "archive   {}: unpacked into a temporary directory in {:.1} s (removed afterwards)",
            target.display(),
            t.elapsed().as_secs_f64()
        ));
        return verify_dir(unpacked.root(), &target.display().to_string(), opts, &signals, say);
    }
    verify_dir(target, &target.display().to_string(), opts, &signals, say)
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

fn verify_dir(
    dir: &Path,
    label: &str,
    opts: &VerifyOptions,
    signals: &Signals,
    say: &mut dyn FnMut(&str),
) -> Result<Outcome, VerifyError> {
    let started = Instant::now();
    let m = completed_manifest(dir).map_err(VerifyError::Usage)?;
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
    let plan = stored_plan(&m, &mut out);

    // 2. The files against the recorded checksums.
    check_files(dir, &m, &mut out, say);

    // 3. The rows.
    if let Some(plan) = plan {
        let rd = ResultsDir::new(dir);
        if !rd.runs().exists() {
            if m.jobs_here() == 0 {
                say("rows      this directory holds no job (a shard of more shards than jobs): nothing to re-run");
            }
        } else {
            match read_runs(&rd.runs(), &plan) {
                Err(e) => out.problems.push(format!("runs.parquet: cannot read the jobs to re-run: {e}")),
                Ok(runs) => rerun_and_compare(dir, &plan, &runs, &m, opts, signals, &mut out, say)?,
            }
            if plan.has_initial_axes() && m.shard.is_none() {
                check_attractors(&rd, &plan, &mut out, say);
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

/// A basin map's `attractor` column against the numbers recomputed from the stored
/// runs and poincare tables (the rows those come from are re-run above).
fn check_attractors(rd: &ResultsDir, plan: &Plan, out: &mut Outcome, say: &mut dyn FnMut(&str)) {
    let stored = (|| -> Result<Vec<(u64, Option<u32>)>, StoreError> {
        let mut v = Vec::new();
        for b in read_batches(&rd.runs(), 8192)? {
            let b = b?;
            let ids = job_ids(&b).map_err(|m| StoreError::at(&rd.runs(), m))?;
            let a = b
                .column_by_name("attractor")
                .and_then(|c| c.as_any().downcast_ref::<arrow_array::UInt32Array>())
                .ok_or_else(|| StoreError::at(&rd.runs(), "no u32 column attractor"))?;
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

/// The plan of the spec stored in the manifest, checked against its hash.
fn stored_plan(m: &Manifest, out: &mut Outcome) -> Option<Plan> {
    if text_hash(&m.spec_toml) != m.spec_hash {
        out.problems.push(format!(
            "manifest.json: its spec_toml does not hash to its spec_hash {} (the stored spec was edited, or written under another plan order)",
            short(&m.spec_hash)
        ));
        return None;
    }
    let spec = match Spec::parse(Path::new("manifest.json spec_toml"), &m.spec_toml) {
        Ok(s) => s,
        Err(e) => {
            out.problems.push(format!("the stored spec does not parse under this engine: {e}"));
            return None;
        }
    };
    match Plan::new(spec, true) {
        Ok(p) if p.count == m.jobs => Some(p),
        Ok(p) => {
            out.problems.push(format!("manifest.json: {} jobs, but its spec plans {}", m.jobs, p.count));
            None
        }
        Err(e) => {
            out.problems.push(format!("the stored spec does not plan under this engine: {e}"));
            None
        }
    }
}

/// Files that a results directory may hold beside its tables and manifest, which no
/// checksum covers.
const UNCOVERED: [&str; 6] = ["plots", "slurm", "shards", ".lock", "PROVENANCE.md", "spec.toml"];

fn check_files(dir: &Path, m: &Manifest, out: &mut Outcome, say: &mut dyn FnMut(&str)) {
    let Some(files) = &m.files else {
        say("files     NOT CHECKED: manifest.json records no checksums (written by a gearsweep from before 2026-12-15); the rows are still re-derived");
        return;
    };
    let mut bytes = 0u64;
    let mut ok = 0usize;
    for f in files {
        match FileSum::of(dir, &f.path) {
            Err(_) if !dir.join(&f.path).exists() => {
                out.problems.push(format!("{}: missing (manifest.json records {} bytes)", f.path, f.bytes))
            }
            Err(e) => out.problems.push(format!("{}: cannot read: {}", f.path, e.message)),
            Ok(now) if now.bytes != f.bytes => {
                out.problems.push(format!("{}: changed ({} bytes, manifest.json records {})", f.path, now.bytes, f.bytes))
            }
            Ok(now) if now.sha256 != f.sha256 => out.problems.push(format!(
                "{}: changed (SHA-256 {}…, manifest.json records {}…)",
                f.path,
                short(&now.sha256),
                short(&f.sha256)
            )),
            Ok(_) => {
                ok += 1;
                bytes += f.bytes;
            }
        }
        out.files_checked += 1;
    }
    let listed: HashSet<&str> = files.iter().map(|f| f.path.as_str()).collect();
    let mut extra: Vec<String> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n != Manifest::FILE && !listed.contains(n.as_str()) && !UNCOVERED.contains(&n.as_str()))
                .collect()
        })
        .unwrap_or_default();
    extra.sort();
    for e in extra {
        out.problems.push(format!("{e}: not recorded in manifest.json (an extra file)"));
    }
    say(&format!(
        "files     {ok} of {} table files match the size and SHA-256 in manifest.json ({:.1} MB)",
        files.len(),
        bytes as f64 / 1e6
    ));
}

/// The jobs of the stored runs table: id, status and elapsed time, in run order.
struct StoredRuns {
    ids: Vec<u64>,
    not_ok: Vec<u64>,
    elapsed: HashMap<u64, f64>,
}

fn read_runs(path: &Path, plan: &Plan) -> Result<StoredRuns, String> {
    let mut r = StoredRuns { ids: Vec::new(), not_ok: Vec::new(), elapsed: HashMap::new() };
    for b in read_batches(path, 65_536).map_err(|e| e.message)? {
        let b = b.map_err(|e| e.message)?;
        let ids = job_ids(&b)?;
        let status =
            b.column_by_name("status").and_then(|c| c.as_any().downcast_ref::<StringArray>()).ok_or("no status column")?;
        let el = b.column_by_name("elapsed_s").and_then(|c| c.as_any().downcast_ref::<Float64Array>());
        for i in 0..b.num_rows() {
            let id = ids.value(i);
            if id >= plan.count {
                return Err(format!("job {id} is not a job of the spec ({} jobs)", plan.count));
            }
            r.ids.push(id);
            if status.is_null(i) || status.value(i) != Status::Ok.as_str() {
                r.not_ok.push(id);
            }
            r.elapsed.insert(id, el.map(|a| a.value(i)).filter(|x| x.is_finite()).unwrap_or(0.0));
        }
    }
    Ok(r)
}

/// The sample: the first and the last job, every job not `ok`, then jobs drawn
/// uniformly without replacement (Floyd's algorithm, ChaCha8 from `seed`) until `want`.
fn sample(runs: &StoredRuns, want: Option<u64>, seed: u64) -> BTreeSet<u64> {
    let n = runs.ids.len() as u64;
    let Some(want) = want else { return runs.ids.iter().copied().collect() };
    let mut set: BTreeSet<u64> = BTreeSet::new();
    if let (Some(&a), Some(&b)) = (runs.ids.first(), runs.ids.last()) {
        set.insert(a);
        set.insert(b);
    }
    set.extend(runs.not_ok.iter().copied());
    let draw = want.saturating_sub(set.len() as u64).min(n - set.len() as u64);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut below = |k: u64| {
        let zone = u64::MAX - u64::MAX % k;
        loop {
            let x = rng.next_u64();
            if x < zone {
                return x % k;
            }
        }
    };
    // Floyd's draws row indices; rows already taken are skipped (redrawn) so exactly
    // `draw` new jobs join.
    let mut drawn: HashSet<u64> = HashSet::new();
    let mut added = 0;
    let mut j = n - draw;
    while added < draw && j < n {
        let t = below(j + 1);
        let pick = if drawn.contains(&t) { j } else { t };
        drawn.insert(pick);
        j += 1;
        if set.insert(runs.ids[pick as usize]) {
            added += 1;
        }
    }
    // top up (only when drawn rows hit jobs taken already) in row order from a random start
    let mut i = below(n.max(1));
    while added < draw {
        if set.insert(runs.ids[i as usize]) {
            added += 1;
        }
        i = (i + 1) % n;
    }
    set
}

#[allow(clippy::too_many_arguments)]
fn rerun_and_compare(
    dir: &Path,
    plan: &Plan,
    runs: &StoredRuns,
    m: &Manifest,
    opts: &VerifyOptions,
    signals: &Signals,
    out: &mut Outcome,
    say: &mut dyn FnMut(&str),
) -> Result<(), VerifyError> {
    let want = match opts.sample {
        Sample::All => None,
        Sample::Jobs(n) => Some(n),
        Sample::Default => Some(((3.0 * m.wall_time_s / 60.0).ceil() as u64).max(8)),
    };
    let picked = sample(runs, want, opts.seed);
    // Chains: a job deep in a seed_from_previous chain is re-run from the chain start.
    let mut chains: BTreeMap<u64, u64> = BTreeMap::new();
    for &id in &picked {
        let (c, i) = plan.run_key(id);
        let e = chains.entry(c).or_insert(0);
        *e = (*e).max(i);
    }
    let runs_needed: u64 = chains.values().map(|&i| i + 1).sum();
    let cost: f64 = chains
        .iter()
        .map(|(&c, &last)| {
            plan.chain(c).iter().take(last as usize + 1).map(|id| runs.elapsed.get(id).copied().unwrap_or(0.0)).sum::<f64>()
        })
        .sum();
    let est = cost / opts.threads as f64;
    let not_ok = runs.not_ok.len();
    say(&format!(
        "sample    {} of {} jobs ({}; seed {}){}: about {} on {} threads (from the stored elapsed_s)",
        picked.len(),
        runs.ids.len(),
        match want {
            None => "all".to_string(),
            Some(_) => format!("the first, the last, {not_ok} not ok, the rest drawn"),
        },
        opts.seed,
        if runs_needed > picked.len() as u64 {
            format!(", {runs_needed} runs with their seed_from_previous chain prefixes")
        } else {
            String::new()
        },
        if est < 1.0 { "1 s".to_string() } else { crate::sweep::human_duration(est) },
        opts.threads
    ));
    let t = Instant::now();
    let results = rerun(plan, &chains, &picked, opts.threads, signals)?;
    out.jobs = (picked.len() as u64, runs_needed);
    say(&format!("rerun     {runs_needed} jobs in {:.1} s", t.elapsed().as_secs_f64()));
    let mut rows = TableRows::new();
    for r in &results {
        let job = plan.job(r.job_id);
        if let Err(e) = rows.push(r, &job.params, &job.run) {
            out.problems.push(format!("job {}: its rows do not fit this engine's schema: {e}", r.job_id));
            return Ok(());
        }
    }
    let rd = ResultsDir::new(dir);
    let mut summary = Vec::new();
    for (schema, cols) in rows.iter() {
        let t = schema.name;
        let want = cols.batch().map_err(|e| VerifyError::Usage(format!("{t}: {e}")))?;
        let path = rd.table(t);
        let file = format!("{t}.parquet");
        let stored = if path.exists() {
            match stored_rows(&path, &picked, &m.spec_hash) {
                Ok(b) => Some(b),
                Err(e) => {
                    out.problems.push(format!("{file}: {e}"));
                    continue;
                }
            }
        } else {
            None
        };
        match stored {
            None if want.num_rows() == 0 => continue,
            None => {
                out.problems.push(format!("{file}: missing, but the re-run jobs write {} rows to it", want.num_rows()));
                continue;
            }
            Some(mut s) => {
                // a basin map's attractor numbers compare every job of a group: they
                // are checked on their own, against the stored Poincaré sets
                let mut want = want;
                if t == "runs" && plan.has_initial_axes() {
                    for b in [&mut s, &mut want] {
                        if let Ok(i) = b.schema().index_of("attractor") {
                            b.remove_column(i);
                        }
                    }
                }
                let (c, v) = compare_table(&file, &s, &want, opts.tolerance, out);
                out.columns += c;
                out.values += v;
                summary.push(format!("{t} {} rows × {c}", want.num_rows()));
            }
        }
    }
    say(&format!("compare   {}", summary.join("; ")));
    Ok(())
}

fn rerun(
    plan: &Plan,
    chains: &BTreeMap<u64, u64>,
    picked: &BTreeSet<u64>,
    threads: usize,
    signals: &Signals,
) -> Result<Vec<JobResult>, VerifyError> {
    use rayon::prelude::*;
    let stop = Arc::new(AtomicBool::new(false));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| VerifyError::Usage(format!("--threads {threads}: {e}")))?;
    let work: Vec<(u64, u64)> = chains.iter().map(|(&c, &i)| (c, i)).collect();
    let watcher = {
        let stop = Arc::clone(&stop);
        let signals = signals.clone();
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                if signals.raised().is_some() {
                    stop.store(true, Ordering::Relaxed);
                    return;
                }
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
        })
    };
    let done: Vec<Option<Vec<JobResult>>> = pool.install(|| {
        work.par_iter()
            .map(|&(c, last)| {
                let mut state = None;
                let mut keep = Vec::new();
                for id in plan.chain(c).into_iter().take(last as usize + 1) {
                    let r = run_one(plan, id, state, None, &stop)?;
                    state = plan.spec.seed_from_previous.then_some(r.final_state);
                    if picked.contains(&id) {
                        keep.push(r);
                    }
                }
                Some(keep)
            })
            .collect()
    });
    let interrupted = stop.swap(true, Ordering::Relaxed);
    let _ = watcher.join();
    if interrupted || done.iter().any(Option::is_none) {
        return Err(VerifyError::Interrupted(signals.raised().unwrap_or(2)));
    }
    let mut all: Vec<JobResult> = done.into_iter().flatten().flatten().collect();
    all.sort_by_key(|r| plan.run_key(r.job_id));
    Ok(all)
}

/// The stored rows of the picked jobs, in file order, streamed; the file must belong to
/// the spec of the manifest.
fn stored_rows(path: &Path, picked: &BTreeSet<u64>, spec_hash: &str) -> Result<RecordBatch, String> {
    let f = std::fs::File::open(path).map_err(|e| format!("cannot read: {e}"))?;
    let b = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(f)
        .map_err(|e| format!("not a readable Parquet file: {e}"))?;
    let kv = b.metadata().file_metadata().key_value_metadata().cloned().unwrap_or_default();
    let hash = kv.iter().find(|k| k.key == "spec_hash").and_then(|k| k.value.clone()).unwrap_or_default();
    if hash != spec_hash {
        return Err(format!("its metadata names spec hash {:?}, the manifest {}", short(&hash), short(spec_hash)));
    }
    let schema = b.schema().clone();
    let reader = b.with_batch_size(65_536).build().map_err(|e| format!("not a readable Parquet file: {e}"))?;
    let mut kept = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|e| format!("not a readable Parquet file: {e}"))?;
        let ids = job_ids(&batch)?;
        let mask: BooleanArray = ids.iter().map(|id| Some(id.is_some_and(|id| picked.contains(&id)))).collect();
        let f = arrow_select::filter::filter_record_batch(&batch, &mask).map_err(|e| e.to_string())?;
        if f.num_rows() > 0 {
            kept.push(f);
        }
    }
    arrow_select::concat::concat_batches(&schema, &kept).map_err(|e| e.to_string())
}

/// Compares the stored rows `s` of the re-run jobs with the recomputed `r`: returns the
/// columns and values compared; differences go to `out`.
fn compare_table(file: &str, s: &RecordBatch, r: &RecordBatch, tol: Option<f64>, out: &mut Outcome) -> (usize, u64) {
    let problem = |out: &mut Outcome, p: String| {
        out.differences += 1;
        if out.differences <= MAX_SHOWN as u64 {
            out.problems.push(p);
        }
    };
    let (sid, rid) = match (job_ids(s), job_ids(r)) {
        (Ok(a), Ok(b)) => (a.clone(), b.clone()),
        (Err(e), _) | (_, Err(e)) => {
            problem(out, format!("{file}: {e}"));
            return (0, 0);
        }
    };
    // Rows per job first: a job with another row count is named, and its cells are not compared.
    let count = |a: &arrow_array::UInt64Array| {
        let mut m: BTreeMap<u64, usize> = BTreeMap::new();
        for id in a.values() {
            *m.entry(*id).or_default() += 1;
        }
        m
    };
    let (cs, cr) = (count(&sid), count(&rid));
    if cs != cr || sid.values() != rid.values() {
        let jobs: BTreeSet<u64> = cs.keys().chain(cr.keys()).copied().collect();
        let mut any = false;
        for j in jobs {
            let (a, b) = (cs.get(&j).copied().unwrap_or(0), cr.get(&j).copied().unwrap_or(0));
            if a != b {
                any = true;
                problem(out, format!("job {j}, {file}: {a} rows stored, {b} recomputed"));
            }
        }
        if !any {
            problem(out, format!("{file}: the rows of the re-run jobs are stored in another order than the run order"));
        }
        return (0, 0);
    }
    // The index of each row within its job (a job's rows are contiguous in run order).
    let mut within = Vec::with_capacity(sid.len());
    for i in 0..sid.len() {
        within.push(if i > 0 && sid.value(i) == sid.value(i - 1) { within[i - 1] + 1 } else { 0 });
    }
    let multi = cr.values().any(|&n| n > 1);
    let mut columns = 0;
    let mut values = 0u64;
    for f in r.schema().fields() {
        let name = f.name();
        if name == "elapsed_s" {
            continue;
        }
        let Some(sc) = s.column_by_name(name) else {
            problem(out, format!("{file}: column {name} is missing from the stored table"));
            continue;
        };
        let rc = r.column_by_name(name).expect("a column of its own schema");
        if sc.data_type() != rc.data_type() {
            problem(out, format!("{file}: column {name} is stored as {}, this engine writes {}", sc.data_type(), rc.data_type()));
            continue;
        }
        columns += 1;
        values += r.num_rows() as u64;
        let mut worst = 0.0f64;
        let mut worst_at = None;
        for (i, &w) in within.iter().enumerate() {
            let (a, b) = (Cell::at(sc.as_ref(), i), Cell::at(rc.as_ref(), i));
            let rel = tol.and_then(|_| a.rel_diff(&b));
            let differs = match rel {
                Some(d) => {
                    if d > worst {
                        worst = d;
                        worst_at = Some((i, a.clone(), b.clone()));
                    }
                    false
                }
                None => !a.same_bits(&b),
            };
            if differs {
                let row = if multi { format!(" (row {w} of the job)") } else { String::new() };
                problem(out, format!("job {}, {file}, column {name}{row}: stored {a}, recomputed {b}", sid.value(i)));
            }
        }
        if let (Some(t), Some((i, a, b))) = (tol, worst_at) {
            if worst > t {
                problem(
                    out,
                    format!(
                        "{file}, column {name}: largest relative difference {worst:.3e} > --tolerance {t:e} (job {}: stored {a}, recomputed {b})",
                        sid.value(i)
                    ),
                );
            }
        }
    }
    for f in s.schema().fields() {
        if r.column_by_name(f.name()).is_none() {
            problem(out, format!("{file}: stored column {} is not one this engine writes", f.name()));
        }
    }
    (columns, values)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn runs(n: u64, not_ok: &[u64]) -> StoredRuns {
        StoredRuns { ids: (0..n).collect(), not_ok: not_ok.to_vec(), elapsed: HashMap::new() }
    }

    fn batch(ids: &[u64], xs: &[f64], extra: bool) -> RecordBatch {
        use arrow_array::UInt64Array;
        let mut cols: Vec<(&str, arrow_array::ArrayRef)> =
            vec![("job_id", Arc::new(UInt64Array::from(ids.to_vec()))), ("x", Arc::new(Float64Array::from(xs.to_vec())))];
        if extra {
            cols.push(("old", Arc::new(Float64Array::from(xs.to_vec()))));
        }
        RecordBatch::try_from_iter(cols).unwrap()
    }

    #[test]
    fn row_counts_order_types_and_columns_are_compared_before_cells() {
        let mut out = Outcome::default();
        let (c, v) = compare_table(
            "t.parquet",
            &batch(&[1, 1, 2], &[0.0, 1.0, 2.0], false),
            &batch(&[1, 2], &[0.0, 2.0], false),
            None,
            &mut out,
        );
        assert_eq!((c, v), (0, 0));
        assert_eq!(out.problems, ["job 1, t.parquet: 2 rows stored, 1 recomputed"]);
        let mut out = Outcome::default();
        compare_table("t.parquet", &batch(&[2, 1], &[0.0, 1.0], false), &batch(&[1, 2], &[1.0, 0.0], false), None, &mut out);
        assert_eq!(out.problems, ["t.parquet: the rows of the re-run jobs are stored in another order than the run order"]);
        let mut out = Outcome::default();
        let (c, v) =
            compare_table("t.parquet", &batch(&[1, 1], &[0.0, 1.0], true), &batch(&[1, 1], &[0.0, -1.0], false), None, &mut out);
        assert_eq!((c, v), (2, 4));
        assert_eq!(
            out.problems,
            [
                "job 1, t.parquet, column x (row 1 of the job): stored 1.0, recomputed -1.0",
                "t.parquet: stored column old is not one this engine writes"
            ]
        );
    }

    #[test]
    fn the_sample_is_reproducible_and_always_has_first_last_and_not_ok() {
        let r = runs(1000, &[17, 500]);
        let a = sample(&r, Some(10), 7);
        assert_eq!(a, sample(&r, Some(10), 7));
        assert_ne!(a, sample(&r, Some(10), 8));
        assert_eq!(a.len(), 10);
        for must in [0, 999, 17, 500] {
            assert!(a.contains(&must));
        }
        assert_eq!(sample(&r, Some(2000), 1).len(), 1000);
        assert_eq!(sample(&r, None, 1).len(), 1000);
        assert_eq!(sample(&runs(1, &[]), Some(8), 1).len(), 1);
        // more jobs not ok than asked for: all of them still
        let bad: Vec<u64> = (100..150).collect();
        assert_eq!(sample(&runs(1000, &bad), Some(8), 1).len(), 52);
    }
}
