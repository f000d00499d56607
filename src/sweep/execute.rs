//! The sweep executor: a rayon pool runs the plan's chains; one writer thread (the
//! caller's) collects results and flushes them to `.parts/` at least every 30 s or 64
//! jobs; a completed run compacts the parts into one Parquet file per table, in job-id
//! order, so the output never depends on thread count, sharding, interruption or timing.

use super::plan::Plan;
use super::spec::text_hash;
use crate::integrate::Status;
use crate::job::{run_job, JobResult};
use crate::store::rows::{TableRows, TABLES};
use crate::store::{job_ids, read_batches, read_parquet, write_parquet, write_text, StoreError, TableWriter};
use arrow_array::RecordBatch;
use std::collections::{BTreeMap, HashSet};
use std::sync::atomic::AtomicUsize;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// Flush parts at least this often…
pub const FLUSH_INTERVAL: Duration = Duration::from_secs(30);
/// …or after this many finished jobs.
pub const FLUSH_JOBS: usize = 64;
/// Test hook: the job with this id panics (to test that a panic is a row, not a crash).
pub const PANIC_ENV: &str = "GEARSWEEP_TEST_PANIC_JOB";

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub out: PathBuf,
    pub threads: usize,
    pub resume: bool,
    pub force: bool,
    /// (K, N): run the jobs with job_id % N == K (chains with seed_from_previous)
    pub shard: Option<(u64, u64)>,
    pub quiet: bool,
}

/// Why a run did not complete.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// the user's mistake: exit code 2, nothing written
    #[error("{0}")]
    Usage(String),
    /// a storage failure: exit code 1
    #[error(transparent)]
    Store(#[from] StoreError),
    /// SIGINT (130) or SIGTERM (143): finished jobs are flushed
    #[error("interrupted by signal {signal} after {done} of {total} jobs; continue with --resume")]
    Interrupted { signal: i32, done: u64, total: u64 },
}

/// A completed run.
#[derive(Debug, Clone)]
pub struct RunSummary {
    pub total: u64,
    pub ran: u64,
    pub skipped: u64,
    pub counts: BTreeMap<String, u64>,
    pub wall_s: f64,
    pub step_warnings: u64,
}

struct Finished {
    result: JobResult,
    message: Option<String>,
}

fn parts_dir(out: &Path) -> PathBuf {
    out.join(".parts")
}

/// Ids of the jobs whose runs part exists; removes parts of incomplete flushes.
fn scan_parts(parts: &Path) -> Result<(HashSet<u64>, u64), StoreError> {
    let mut done = HashSet::new();
    let mut next_seq = 0;
    let mut complete = HashSet::new();
    let entries: Vec<_> = std::fs::read_dir(parts).map_err(|e| StoreError::at(parts, e))?.flatten().collect();
    for e in &entries {
        let name = e.file_name().to_string_lossy().to_string();
        if let Some(seq) = name.strip_prefix("part-").and_then(|r| r.strip_suffix("-runs.parquet")) {
            let (batch, _) = read_parquet(&e.path())?;
            done.extend(job_ids(&batch).map_err(|m| StoreError::at(&e.path(), m))?.values().iter().copied());
            complete.insert(seq.to_string());
        }
    }
    for e in &entries {
        let name = e.file_name().to_string_lossy().to_string();
        if name.contains(".tmp-") {
            let _ = std::fs::remove_file(e.path());
            continue;
        }
        if let Some(rest) = name.strip_prefix("part-") {
            let seq = rest.split('-').next().unwrap_or("");
            if let Ok(n) = seq.parse::<u64>() {
                next_seq = next_seq.max(n + 1);
            }
            if !complete.contains(seq) {
                std::fs::remove_file(e.path()).map_err(|er| StoreError::at(&e.path(), er))?;
            }
        }
    }
    Ok((done, next_seq))
}

fn flush(parts: &Path, seq: &mut u64, rows: &mut TableRows, meta: &[(String, String)]) -> Result<(), StoreError> {
    if rows.get("runs").rows() == 0 {
        return Ok(());
    }
    // runs last: a part counts only once its runs file exists.
    for t in TABLES {
        let cols = rows.get(t);
        if cols.rows() == 0 {
            continue;
        }
        write_parquet(&parts.join(format!("part-{:06}-{t}.parquet", *seq)), &cols.batch(), meta)?;
    }
    *seq += 1;
    *rows = TableRows::new();
    Ok(())
}

/// The lock that keeps two processes out of one output directory: `DIR/.lock` holds
/// the owner's pid and host; removed when dropped.
pub struct DirLock(PathBuf);

impl Drop for DirLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default().trim().to_string()
}

/// Takes `out/.lock`, or says which process holds it. A lock left by a dead process on
/// this host is taken over.
pub fn acquire_lock(out: &Path) -> Result<DirLock, RunError> {
    let path = out.join(".lock");
    for _ in 0..3 {
        match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(mut f) => {
                use std::io::Write;
                writeln!(f, "{} {}", std::process::id(), hostname())
                    .map_err(|e| RunError::Usage(format!("{}: output directory is not writable: {e}", out.display())))?;
                return Ok(DirLock(path));
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let text = std::fs::read_to_string(&path).unwrap_or_default();
                let mut it = text.split_whitespace();
                let pid: Option<u32> = it.next().and_then(|p| p.parse().ok());
                let host = it.next().unwrap_or("").to_string();
                let alive = match pid {
                    Some(pid) if host == hostname() => Path::new(&format!("/proc/{pid}")).exists(),
                    Some(_) => true, // another host: cannot tell, assume it runs
                    None => false,   // unreadable or half-written lock: stale
                };
                if alive {
                    return Err(RunError::Usage(format!(
                        "{}: in use by process {} on {} (lock file {}); wait for it to finish or stop it; remove the lock only if that process is gone",
                        out.display(),
                        pid.map(|p| p.to_string()).unwrap_or_default(),
                        if host.is_empty() { "?" } else { &host },
                        path.display()
                    )));
                }
                eprintln!(
                    "note: {}: taking over a stale lock of process {} that is no longer running",
                    out.display(),
                    pid.map(|p| p.to_string()).unwrap_or_else(|| "?".into())
                );
                let _ = std::fs::remove_file(&path);
            }
            Err(e) => {
                return Err(RunError::Usage(format!("{}: output directory is not writable: {e}", out.display())));
            }
        }
    }
    Err(RunError::Usage(format!("{}: could not take the lock {}", out.display(), path.display())))
}

/// Prepares the output directory: refuses another spec's results unless `force`,
/// refuses a finished or started run without `resume`/`force`.
fn prepare(out: &Path, plan: &Plan, opts: &RunOptions) -> Result<(), RunError> {
    let parts = parts_dir(out);
    let spec_file = parts.join("spec.toml");
    let manifest = out.join("manifest.json");
    // The hash the directory was written with, as stored (never recomputed: the hash
    // covers the plan order, which an older engine may have applied differently), and
    // the spec text it holds.
    let hash_file = parts.join("spec_hash");
    let (existing_hash, existing_text) = if spec_file.exists() {
        let text = std::fs::read_to_string(&spec_file).map_err(|e| StoreError::at(&spec_file, e))?;
        // parts without spec_hash predate it: written under plan order v1
        let h = std::fs::read_to_string(&hash_file).map(|h| h.trim().to_string()).unwrap_or_else(|_| "v1".into());
        (Some(h), Some(text))
    } else if manifest.exists() {
        let m: serde_json::Value = std::fs::read_to_string(&manifest)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default();
        (m["spec_hash"].as_str().map(str::to_string), m["spec_toml"].as_str().map(str::to_string))
    } else {
        (None, None)
    };
    if let (Some(h), Some(text)) = (&existing_hash, &existing_text) {
        if *h != plan.spec.hash && *text == plan.spec.text && (opts.resume || !opts.force) {
            return Err(old_plan_order(out));
        }
    }
    let dir_used = out.exists()
        && std::fs::read_dir(out).map(|d| d.flatten().any(|e| e.file_name() != ".lock")).unwrap_or(false);
    match (&existing_hash, opts.resume, opts.force) {
        (Some(h), true, _) if *h != plan.spec.hash => {
            return Err(RunError::Usage(format!(
                "{}: holds results of a different spec (hash {}…, this spec {}…); --resume needs the same spec",
                out.display(),
                &h[..12],
                &plan.spec.hash[..12]
            )))
        }
        (_, true, _) => {}
        (_, false, true) => {
            if parts.exists() {
                std::fs::remove_dir_all(&parts).map_err(|e| StoreError::at(&parts, e))?;
            }
            for t in TABLES {
                let _ = std::fs::remove_file(out.join(format!("{t}.parquet")));
            }
            let _ = std::fs::remove_file(&manifest);
        }
        (Some(_), false, false) => {
            return Err(RunError::Usage(format!(
                "{}: already holds a run; pass --resume to continue it or --force to start over",
                out.display()
            )))
        }
        (None, false, false) if dir_used => {
            return Err(RunError::Usage(format!(
                "{}: exists and is not empty; choose another --out or pass --force",
                out.display()
            )))
        }
        _ => {}
    }
    std::fs::create_dir_all(&parts).map_err(|e| {
        RunError::Usage(format!("{}: cannot create the output directory: {e}; choose a writable --out", out.display()))
    })?;
    write_text(&spec_file, &plan.spec.text)
        .and_then(|()| write_text(&hash_file, &plan.spec.hash))
        .map_err(|e| RunError::Usage(format!("{}: output directory is not writable: {}", out.display(), e.message)))?;
    Ok(())
}

fn run_one(plan: &Plan, id: u64, initial: Option<crate::model::State>, panic_id: Option<u64>) -> Finished {
    let mut job = plan.job(id);
    job.initial = initial;
    let r = std::panic::catch_unwind(|| {
        if panic_id == Some(id) {
            panic!("test panic requested by {PANIC_ENV} for job {id}");
        }
        run_job(&job)
    });
    match r {
        Ok(result) => Finished { result, message: None },
        Err(e) => {
            let msg = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "panic".into());
            let mut result = JobResult::empty(id, job.system, job.initial.unwrap_or([f64::NAN; 18]));
            result.status = Status::Panic;
            Finished { result, message: Some(msg) }
        }
    }
}

/// A directory of this very spec text whose stored hash differs: written under plan
/// order v1 (see `spec::PLAN_ORDER`).
fn old_plan_order(out: &Path) -> RunError {
    RunError::Usage(format!(
        "{}: was written by a gearsweep from before 2026-12-13, which took grid axes in alphabetical order: \
         its job ids mean other grid points; start over with --force or choose another --out",
        out.display()
    ))
}

/// The status counts of a completed run of `spec` in `out`, if there is one.
fn completed_run(out: &Path, spec: &super::spec::Spec) -> Result<Option<BTreeMap<String, u64>>, RunError> {
    let hash = spec.hash.as_str();
    let m: Option<serde_json::Value> =
        std::fs::read_to_string(out.join("manifest.json")).ok().and_then(|t| serde_json::from_str(&t).ok());
    match m {
        Some(m) if m["spec_toml"].as_str() == Some(spec.text.as_str()) && m["spec_hash"].as_str() != Some(hash) => {
            Err(old_plan_order(out))
        }
        Some(m) if m["spec_hash"].as_str() == Some(hash) => {
            let mut counts = BTreeMap::new();
            status_counts(&out.join("runs.parquet"), &mut counts)?;
            Ok(Some(counts))
        }
        Some(_) => Err(RunError::Usage(format!(
            "{}: holds results of a different spec; --resume needs the same spec",
            out.display()
        ))),
        None => Ok(None),
    }
}

/// Runs (or resumes) a plan into `opts.out`.
pub fn run_sweep(plan: &Plan, opts: &RunOptions) -> Result<RunSummary, RunError> {
    let started = Instant::now();
    if opts.resume && !opts.force && !parts_dir(&opts.out).exists() {
        if let Some(counts) = completed_run(&opts.out, &plan.spec)? {
            let total = counts.values().sum();
            return Ok(RunSummary { total, ran: 0, skipped: total, counts, wall_s: 0.0, step_warnings: 0 });
        }
    }
    // Lock before anything in an existing directory is touched; a new one is created
    // by `prepare` and locked right after.
    let early_lock = if opts.out.exists() { Some(acquire_lock(&opts.out)?) } else { None };
    prepare(&opts.out, plan, opts)?;
    let _lock = match early_lock {
        Some(l) => l,
        None => acquire_lock(&opts.out)?,
    };
    let parts = parts_dir(&opts.out);
    let (done, mut seq) = scan_parts(&parts)?;
    let meta = super::metadata(&plan.spec);
    let in_shard = |c: u64| opts.shard.map_or(true, |(k, n)| c % n == k);
    let chains: Vec<u64> = (0..plan.chain_count())
        .filter(|&c| in_shard(c) && plan.chain(c).iter().any(|id| !done.contains(id)))
        .collect();
    let chains = Arc::new(chains);
    let shard_total: u64 = (0..plan.chain_count()).filter(|&c| in_shard(c)).map(|c| plan.chain(c).len() as u64).sum();
    let to_run: u64 = chains.iter().map(|&c| plan.chain(c).iter().filter(|id| !done.contains(id)).count() as u64).sum();
    let skipped = shard_total - to_run;

    let sigint = Arc::new(AtomicBool::new(false));
    let sigterm = Arc::new(AtomicBool::new(false));
    let _ = signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&sigint));
    let _ = signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&sigterm));
    let stop = Arc::new(AtomicBool::new(false));
    let panic_id: Option<u64> = std::env::var(PANIC_ENV).ok().and_then(|v| v.parse().ok());

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .build()
        .map_err(|e| RunError::Usage(format!("--threads {}: {e}", opts.threads)))?;
    // Workers take chains in run order from a shared counter, so results arrive nearly in
    // order and the writer's reorder buffer holds about one chain per thread.
    let (tx, rx) = mpsc::channel::<((usize, usize), Finished)>();
    let worker = {
        let plan = plan.clone();
        let stop = Arc::clone(&stop);
        let done = done.clone();
        let chains = Arc::clone(&chains);
        let threads = opts.threads;
        std::thread::spawn(move || {
            let next = AtomicUsize::new(0);
            pool.scope(|s| {
                for _ in 0..threads {
                    let tx = tx.clone();
                    let (next, plan, stop, done, chains) = (&next, &plan, &stop, &done, &chains);
                    s.spawn(move |_| loop {
                        let slot = next.fetch_add(1, Ordering::Relaxed);
                        if slot >= chains.len() || stop.load(Ordering::Relaxed) {
                            return;
                        }
                        let mut state = None;
                        for (i, id) in plan.chain(chains[slot]).into_iter().enumerate() {
                            if stop.load(Ordering::Relaxed) {
                                return;
                            }
                            let f = run_one(plan, id, state, panic_id);
                            state = plan.spec.seed_from_previous.then_some(f.result.final_state);
                            if !done.contains(&id) && tx.send(((slot, i), f)).is_err() {
                                return;
                            }
                        }
                    });
                }
                drop(tx);
            });
        })
    };
    // The run order the writer follows: every not-yet-finished (chain slot, index).
    let mut order = chains
        .iter()
        .enumerate()
        .flat_map(|(slot, &c)| {
            plan.chain(c)
                .into_iter()
                .enumerate()
                .filter(|(_, id)| !done.contains(id))
                .map(move |(i, _)| (slot, i))
                .collect::<Vec<_>>()
        })
        .peekable();
    let mut waiting: BTreeMap<(usize, usize), Finished> = BTreeMap::new();

    let bar = (!opts.quiet && std::io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(to_run);
        b.set_style(
            indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} jobs {per_sec} ETA {eta} {msg}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        b
    });
    let mut rows = TableRows::new();
    let mut pending = 0usize;
    let mut last_flush = Instant::now();
    let mut last_line = Instant::now();
    let mut ran = 0u64;
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut non_ok = 0u64;
    let mut warnings = 0u64;
    let mut panics: Vec<(u64, String)> = Vec::new();
    let mut signal = None;
    loop {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok((pos, f)) => {
                ran += 1;
                if let Some(b) = &bar {
                    b.inc(1);
                }
                waiting.insert(pos, f);
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        // Move the finished prefix of the run order into the rows to flush.
        while let Some(f) = order.peek().and_then(|pos| waiting.remove(pos)) {
            order.next();
            {
                let job = plan.job(f.result.job_id);
                rows.push(&f.result, &job.params, &job.run, f.message.as_deref());
                *counts.entry(f.result.status.as_str().to_string()).or_default() += 1;
                if f.result.status != Status::Ok {
                    non_ok += 1;
                }
                warnings += f.result.step_warning as u64;
                if let Some(m) = f.message {
                    panics.push((f.result.job_id, m));
                }
                pending += 1;
                if let Some(b) = &bar {
                    b.set_message(format!("non-ok {non_ok}"));
                }
            }
        }
        if signal.is_none() {
            if sigint.load(Ordering::Relaxed) {
                signal = Some(2);
            } else if sigterm.load(Ordering::Relaxed) {
                signal = Some(15);
            }
            if signal.is_some() {
                stop.store(true, Ordering::Relaxed);
            }
        }
        if pending >= FLUSH_JOBS || (pending > 0 && last_flush.elapsed() >= FLUSH_INTERVAL) {
            flush(&parts, &mut seq, &mut rows, &meta)?;
            pending = 0;
            last_flush = Instant::now();
        }
        if bar.is_none() && !opts.quiet && last_line.elapsed() >= Duration::from_secs(5) {
            let rate = ran as f64 / started.elapsed().as_secs_f64();
            let eta = if rate > 0.0 { (to_run - ran) as f64 / rate } else { f64::NAN };
            eprintln!("progress: {ran}/{to_run} jobs, {rate:.2} jobs/s, ETA {eta:.0} s, non-ok {non_ok}");
            last_line = Instant::now();
        }
    }
    let _ = worker.join();
    flush(&parts, &mut seq, &mut rows, &meta)?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    if let Some(sig) = signal {
        let flushed = shard_total - order.count() as u64;
        return Err(RunError::Interrupted { signal: sig, done: flushed, total: shard_total });
    }
    // Compaction: every part, in job-id order, into one file per table.
    let (all_done, _) = scan_parts(&parts)?;
    let expected: u64 = shard_total;
    if (all_done.len() as u64) < expected {
        return Err(RunError::Store(StoreError::at(&parts, format!("{} of {expected} jobs finished", all_done.len()))));
    }
    compact_dir(&parts, &opts.out, &meta)?;
    let wall = started.elapsed().as_secs_f64();
    let mut all_counts: BTreeMap<String, u64> = BTreeMap::new();
    status_counts(&opts.out.join("runs.parquet"), &mut all_counts)?;
    let manifest = manifest_json(plan, opts, &all_counts, wall, &panics);
    write_text(&opts.out.join("manifest.json"), &manifest)?;
    std::fs::remove_dir_all(&parts).map_err(|e| StoreError::at(&parts, e))?;
    Ok(RunSummary { total: shard_total, ran, skipped, counts: all_counts, wall_s: wall, step_warnings: warnings })
}

/// Concatenates the committed parts of every table under `parts`, in part order (which
/// is run order), into one file per table in `out`, one batch in memory at a time.
fn compact_dir(parts: &Path, out: &Path, meta: &[(String, String)]) -> Result<(), StoreError> {
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(parts).map_err(|e| StoreError::at(parts, e))?.flatten().map(|e| e.path()).collect();
    files.sort();
    for t in TABLES {
        let suffix = format!("-{t}.parquet");
        let mut m = meta.to_vec();
        m.push(("table".into(), t.into()));
        let mut w = TableWriter::new(&out.join(format!("{t}.parquet")), &m);
        for f in files.iter().filter(|f| f.to_string_lossy().ends_with(&suffix)) {
            for b in read_batches(f, 8192)? {
                w.append(&b?)?;
            }
        }
        w.finish()?;
    }
    Ok(())
}

/// One input of a merge: a table read batch by batch with a row cursor.
struct MergeSource<I> {
    batches: I,
    batch: Option<RecordBatch>,
    row: usize,
}

impl<I: Iterator<Item = Result<RecordBatch, StoreError>>> MergeSource<I> {
    fn advance(&mut self) -> Result<(), StoreError> {
        while self.batch.as_ref().is_none_or(|b| self.row >= b.num_rows()) {
            match self.batches.next() {
                Some(b) => {
                    self.batch = Some(b?);
                    self.row = 0;
                }
                None => {
                    self.batch = None;
                    return Ok(());
                }
            }
        }
        Ok(())
    }
}

/// Merges tables that are each in run order into one in run order: a k-way merge that
/// holds one batch per input.
fn merge_table(
    inputs: &[PathBuf],
    out: &Path,
    meta: &[(String, String)],
    key: &dyn Fn(u64) -> (u64, u64),
) -> Result<(), StoreError> {
    let mut sources = Vec::new();
    for p in inputs {
        let mut s = MergeSource { batches: read_batches(p, 8192)?, batch: None, row: 0 };
        s.advance()?;
        sources.push(s);
    }
    let mut w = TableWriter::new(out, meta);
    let mut pending: Vec<RecordBatch> = Vec::new();
    let mut pending_rows = 0;
    let flush = |w: &mut TableWriter, pending: &mut Vec<RecordBatch>| -> Result<(), StoreError> {
        if let Some(first) = pending.first() {
            let all = arrow_select::concat::concat_batches(&first.schema(), pending.iter()).map_err(|e| StoreError::at(out, e))?;
            w.append(&all)?;
        }
        pending.clear();
        Ok(())
    };
    loop {
        let mut live: Vec<(usize, (u64, u64))> = Vec::new();
        for (i, s) in sources.iter().enumerate() {
            if let Some(b) = &s.batch {
                live.push((i, key(job_ids(b).map_err(|m| StoreError::at(out, m))?.value(s.row))));
            }
        }
        let Some(&(best, _)) = live.iter().min_by_key(|(_, k)| *k) else { break };
        let bound = live.iter().filter(|(i, _)| *i != best).map(|(_, k)| *k).min();
        let s = &mut sources[best];
        let b = s.batch.clone().expect("live source");
        let ids = job_ids(&b).map_err(|m| StoreError::at(out, m))?;
        let mut end = s.row;
        while end < b.num_rows() && bound.is_none_or(|bd| key(ids.value(end)) < bd) {
            end += 1;
        }
        pending.push(b.slice(s.row, end - s.row));
        pending_rows += end - s.row;
        s.row = end;
        s.advance()?;
        if pending_rows >= 8192 {
            flush(&mut w, &mut pending)?;
            pending_rows = 0;
        }
    }
    flush(&mut w, &mut pending)?;
    w.finish()?;
    Ok(())
}

/// Adds the status counts of a runs table.
pub fn status_counts(runs: &Path, counts: &mut BTreeMap<String, u64>) -> Result<(), StoreError> {
    let (b, _) = read_parquet(runs)?;
    let col = b
        .column_by_name("status")
        .and_then(|c| c.as_any().downcast_ref::<arrow_array::StringArray>())
        .ok_or_else(|| StoreError::at(runs, "no status column"))?;
    for s in col.iter().flatten() {
        *counts.entry(s.to_string()).or_default() += 1;
    }
    Ok(())
}

fn manifest_json(plan: &Plan, opts: &RunOptions, counts: &BTreeMap<String, u64>, wall: f64, panics: &[(u64, String)]) -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default().trim().to_string();
    let m = serde_json::json!({
        "engine_version": env!("CARGO_PKG_VERSION"),
        "git_commit": env!("GEARSWEEP_GIT_COMMIT"),
        "model_version": super::MODEL_VERSION,
        "spec_name": plan.spec.name,
        "spec_hash": plan.spec.hash,
        "spec_toml": plan.spec.text,
        "description": plan.spec.description,
        "system": plan.spec.system.as_str(),
        "jobs": plan.count,
        "shard": opts.shard.map(|(k, n)| format!("{k}/{n}")),
        "status_counts": counts,
        "panics": panics.iter().map(|(id, m)| serde_json::json!({"job_id": id, "message": m})).collect::<Vec<_>>(),
        "wall_time_s": wall,
        "threads": opts.threads,
        "machine": { "hostname": host, "cpus": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1), "os": std::env::consts::OS, "arch": std::env::consts::ARCH },
    });
    serde_json::to_string_pretty(&m).expect("json") + "\n"
}

/// Merges completed results directories (e.g. shards) of one spec into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<BTreeMap<String, u64>, RunError> {
    let mut hash: Option<String> = None;
    let mut manifest0: Option<serde_json::Value> = None;
    for d in dirs {
        let mp = d.join("manifest.json");
        let m: serde_json::Value = std::fs::read_to_string(&mp)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .ok_or_else(|| RunError::Usage(format!("{}: no manifest.json; is it a completed results directory?", d.display())))?;
        let h = m["spec_hash"].as_str().unwrap_or_default().to_string();
        if h != text_hash(m["spec_toml"].as_str().unwrap_or_default()) {
            return Err(RunError::Usage(format!(
                "{}: its spec hash does not match its spec under this engine's plan order (written by a gearsweep \
                 from before 2026-12-13, which took grid axes in alphabetical order?); rerun it",
                d.display()
            )));
        }
        if let Some(h0) = &hash {
            if *h0 != h {
                return Err(RunError::Usage(format!("{}: results of a different spec than {}", d.display(), dirs[0].display())));
            }
        }
        hash = Some(h);
        manifest0.get_or_insert(m);
    }
    let m0 = manifest0.clone().unwrap_or_default();
    let text = m0["spec_toml"].as_str().unwrap_or_default();
    let spec = super::spec::Spec::parse(Path::new("manifest.json spec_toml"), text)
        .map_err(|e| RunError::Usage(format!("{}: {e}", dirs[0].display())))?;
    let plan = Plan::new(spec, true).map_err(|e| RunError::Usage(e.to_string()))?;
    // Every job id once, across all inputs.
    let mut seen = HashSet::new();
    for d in dirs {
        let p = d.join("runs.parquet");
        for b in read_batches(&p, 8192)? {
            for id in job_ids(&b?).map_err(|m| StoreError::at(&p, m))?.values() {
                if !seen.insert(*id) {
                    return Err(RunError::Usage(format!("{}: job {id} appears in two of the directories", d.display())));
                }
            }
        }
    }
    std::fs::create_dir_all(out).map_err(|e| RunError::Usage(format!("{}: cannot create: {e}", out.display())))?;
    let meta = super::metadata(&plan.spec);
    for t in TABLES {
        let inputs: Vec<PathBuf> = dirs.iter().map(|d| d.join(format!("{t}.parquet"))).filter(|p| p.exists()).collect();
        let mut m = meta.clone();
        m.push(("table".into(), t.into()));
        merge_table(&inputs, &out.join(format!("{t}.parquet")), &m, &|id| plan.run_key(id))?;
    }
    let mut counts = BTreeMap::new();
    status_counts(&out.join("runs.parquet"), &mut counts)?;
    let mut m = manifest0.unwrap_or_default();
    m["shard"] = serde_json::Value::Null;
    m["status_counts"] = serde_json::json!(counts);
    m["merged_from"] = serde_json::json!(dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>());
    write_text(&out.join("manifest.json"), &(serde_json::to_string_pretty(&m).expect("json") + "\n"))?;
    Ok(counts)
}
