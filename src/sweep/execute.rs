//! The sweep executor: a rayon pool runs the plan's chains; one writer thread (the
//! caller's) collects results and flushes them to `.parts/` at least every 30 s or 64
//! jobs; a completed run compacts the parts into one Parquet file per table, in job-id
//! order, so the output never depends on thread count, sharding, interruption or timing.

use super::merge::compact_dir;
use super::plan::Plan;
use super::Report;
use crate::integrate::lanes::{drive, Batch, LaneEngine, LaneTask, Lanes};
use crate::job::Status;
use crate::job::{run_job_cancellable, run_job_with, JobInput, JobResult};
use crate::signals::Signals;
use crate::store::dir::{remove_stale_tmp, shard_flag, shard_text, Mode, PartsFile, ResultsDir, Start};
use crate::store::manifest::{short, Machine, Manifest, PanicRow};
use crate::store::rows::TableRows;
use crate::store::{job_ids, read_parquet, write_parquet, write_text, StoreError};
use std::collections::{BTreeMap, HashSet};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicU64;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// Flush parts at least this often…
pub const FLUSH_INTERVAL: Duration = Duration::from_secs(30);
/// …or after this many finished jobs.
pub const FLUSH_JOBS: usize = 64;
/// Test hook: the job with this id panics (to test that a panic is a row, not a crash).
pub const PANIC_ENV: &str = "GEARSWEEP_TEST_PANIC_JOB";
/// Test hook: after this many jobs are written to rows the run behaves as if SIGINT
/// arrived (to leave parts behind deterministically, for the truncation property).
pub const INTERRUPT_ENV: &str = "GEARSWEEP_TEST_INTERRUPT_AFTER";

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// the results directory
    pub out: PathBuf,
    /// worker threads
    pub threads: usize,
    /// continue an interrupted run
    pub resume: bool,
    /// replace what the directory holds
    pub force: bool,
    /// (K, N): run the jobs with job_id % N == K (chains with seed_from_previous)
    pub shard: Option<(u64, u64)>,
    /// jobs advanced together per thread (issue 14; results do not depend on it)
    pub lanes: Lanes,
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
    Interrupted {
        /// the signal number
        signal: i32,
        /// jobs written before it arrived
        done: u64,
        /// jobs of the run
        total: u64,
    },
}

/// A completed run.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// jobs of this run (or shard)
    pub total: u64,
    /// jobs run by this process
    pub ran: u64,
    /// jobs already finished before (resumed)
    pub skipped: u64,
    /// jobs per status
    pub counts: BTreeMap<String, u64>,
    /// wall time (s)
    pub wall_s: f64,
    /// jobs whose step guard fired
    pub step_warnings: u64,
}

/// Flush parts once the rows held reach this many (a few jobs with long recordings).
pub const FLUSH_ROWS: usize = 1 << 20;

/// A part's number and the first and last run key of its jobs.
type PartRange = (u64, (u64, u64), (u64, u64));

/// What the committed parts of a run hold.
struct Scan {
    done: HashSet<u64>,
    next_seq: u64,
    /// (part number, first and last run key of its jobs), in part order
    ranges: Vec<PartRange>,
}

/// Reads the committed parts under `parts`: the ids of their jobs, the next part number
/// and each part's key range. Every file of every part is read in full and must carry
/// `hash`; a part with an unreadable file is dropped (its jobs run again) with a note
/// naming it; a part without its runs file (an interrupted flush) is removed.
fn scan_parts(
    parts: &Path,
    hash: &str,
    in_shard: &dyn Fn(u64) -> bool,
    shard: &str,
    key: &dyn Fn(u64) -> (u64, u64),
    report: &dyn Report,
) -> Result<Scan, RunError> {
    let entries: Vec<_> = std::fs::read_dir(parts).map_err(|e| StoreError::at(parts, e))?.flatten().collect();
    let mut by_seq: BTreeMap<u64, Vec<(String, PathBuf)>> = BTreeMap::new();
    let mut next_seq = 0;
    for e in &entries {
        let name = e.file_name().to_string_lossy().to_string();
        if name.contains(".tmp-") {
            let _ = std::fs::remove_file(e.path());
            continue;
        }
        let Some(rest) = name.strip_prefix("part-").and_then(|r| r.strip_suffix(".parquet")) else { continue };
        let Some((seq, table)) = rest.split_once('-') else { continue };
        let Ok(seq) = seq.parse::<u64>() else { continue };
        next_seq = next_seq.max(seq + 1);
        by_seq.entry(seq).or_default().push((table.to_string(), e.path()));
    }
    let mut done = HashSet::new();
    let mut ranges = Vec::new();
    for (seq, files) in by_seq {
        let remove_all = |files: &[(String, PathBuf)]| -> Result<(), StoreError> {
            for (_, f) in files {
                std::fs::remove_file(f).map_err(|e| StoreError::at(f, e))?;
            }
            Ok(())
        };
        if !files.iter().any(|(t, _)| t == "runs") {
            remove_all(&files)?;
            continue;
        }
        let mut ids = None;
        let mut bad = None;
        for (t, f) in &files {
            match read_parquet(f) {
                Ok((batch, meta)) => {
                    let h = meta.iter().find(|(k, _)| k == "spec_hash").map(|(_, v)| v.as_str()).unwrap_or("");
                    if h != hash {
                        return Err(RunError::Usage(format!(
                            "{}: written by another spec (hash {}…, this spec {}…); resume it with its own spec, or start over with --force",
                            f.display(),
                            short(h),
                            short(hash)
                        )));
                    }
                    if let Some(declared) = crate::store::schema::table(t) {
                        let names: Vec<&str> = batch.schema_ref().fields().iter().map(|x| x.name().as_str()).collect();
                        let missing: Vec<&str> = declared.columns.iter().map(|c| c.name).filter(|n| !names.contains(n)).collect();
                        if !missing.is_empty() || names.len() != declared.columns.len() {
                            return Err(RunError::Usage(format!(
                                "{}: written by another version of gearsweep (its {t} columns differ from this version's{}); \
                                 start over with --force",
                                f.display(),
                                if missing.is_empty() { String::new() } else { format!(": no {}", missing.join(", ")) }
                            )));
                        }
                    }
                    if t == "runs" {
                        ids = Some(job_ids(&batch).map_err(|m| StoreError::at(f, m))?.values().to_vec());
                    }
                }
                Err(e) => {
                    bad = Some(e);
                    break;
                }
            }
        }
        if let Some(e) = bad {
            report.note(&format!(
                "{}: unreadable part ({}); dropping part {seq:06} and running its jobs again",
                parts.display(),
                e
            ));
            remove_all(&files)?;
            continue;
        }
        let ids = ids.unwrap_or_default();
        if let (Some(lo), Some(hi)) = (ids.iter().map(|&i| key(i)).min(), ids.iter().map(|&i| key(i)).max()) {
            ranges.push((seq, lo, hi));
        }
        for id in ids {
            if !in_shard(id) {
                return Err(RunError::Usage(format!(
                    "{}: holds job {id}, which {shard} does not run: this directory holds another shard; resume it with its own --shard",
                    parts.display(),
                    shard = shard_flag(shard)
                )));
            }
            done.insert(id);
        }
    }
    Ok(Scan { done, next_seq, ranges })
}

/// Parts grouped for compaction in run order: sorted by their first key, parts whose
/// key ranges overlap (a resume re-ran jobs of a dropped part alongside later ones) form
/// one group that is k-way merged; every other group is one part, copied as it is.
fn compaction_groups(mut ranges: Vec<PartRange>) -> Vec<Vec<u64>> {
    ranges.sort_by_key(|r| r.1);
    let mut groups: Vec<(Vec<u64>, (u64, u64))> = Vec::new();
    for (seq, lo, hi) in ranges {
        match groups.last_mut() {
            Some((g, end)) if lo <= *end => {
                g.push(seq);
                *end = (*end).max(hi);
            }
            _ => groups.push((vec![seq], hi)),
        }
    }
    groups.into_iter().map(|(g, _)| g).collect()
}

fn flush(dir: &ResultsDir, seq: &mut u64, rows: &mut TableRows, meta: &[(String, String)]) -> Result<(), StoreError> {
    if rows.get("runs").rows() == 0 {
        return Ok(());
    }
    // runs last: a part counts only once its runs file exists.
    for (schema, cols) in rows.iter() {
        if cols.rows() == 0 {
            continue;
        }
        let path = dir.part(*seq, schema.name);
        write_parquet(&path, &cols.batch().map_err(|e| StoreError::at(&path, e))?, meta)?;
    }
    *seq += 1;
    *rows = TableRows::new();
    Ok(())
}

pub(crate) fn run_one(
    plan: &Plan,
    id: u64,
    initial: Option<crate::model::State>,
    panic_id: Option<u64>,
    stop: &AtomicBool,
) -> Option<JobResult> {
    let mut job = plan.job(id);
    // a chain's seed replaces the start state; the chain's first job keeps the plan's
    // (section 6's, or the x0_* axes')
    if initial.is_some() {
        job.initial = initial;
    }
    let r = std::panic::catch_unwind(|| {
        test_panic(panic_id, id);
        run_job_cancellable(&job, stop)
    });
    match r {
        Ok(result) => result,
        Err(e) => Some(panic_result(&job, e)),
    }
}

/// The test hook of [`PANIC_ENV`].
fn test_panic(panic_id: Option<u64>, id: u64) {
    if panic_id == Some(id) {
        panic!("test panic requested by {PANIC_ENV} for job {id}");
    }
}

/// The row of a job that panicked, with the panic's message.
fn panic_result(job: &JobInput, e: Box<dyn std::any::Any + Send>) -> JobResult {
    let msg = crate::job::panic_message(&*e);
    let mut result = JobResult::empty(job.job_id, job.system, job.initial.unwrap_or([f64::NAN; 18]));
    result.status = Status::Panic;
    result.message = Some(msg);
    result
}

/// What every worker thread shares: the plan, the shard's chains and the next slot to
/// take, the stop flag, the jobs already done and the writer's channel.
struct Worker<'a> {
    plan: &'a Plan,
    sc: ShardChains,
    next: &'a AtomicU64,
    stop: &'a AtomicBool,
    done: &'a HashSet<u64>,
    tx: mpsc::Sender<((u64, usize), JobResult)>,
    panic_id: Option<u64>,
}

impl Worker<'_> {
    /// The next chain (its slot and job ids) with a job not yet done, in run order.
    fn next_chain(&self) -> Option<(u64, Vec<u64>)> {
        loop {
            let slot = self.next.fetch_add(1, Ordering::Relaxed);
            if slot >= self.sc.slots() || self.stop.load(Ordering::Relaxed) {
                return None;
            }
            let ids = self.plan.chain(self.sc.chain(slot));
            if !ids.iter().all(|id| self.done.contains(id)) {
                return Some((slot, ids));
            }
        }
    }

    /// The scalar worker: one job at a time.
    fn scalar(&self) {
        while let Some((slot, ids)) = self.next_chain() {
            let mut state = None;
            for (i, id) in ids.into_iter().enumerate() {
                if self.stop.load(Ordering::Relaxed) {
                    return;
                }
                let Some(r) = run_one(self.plan, id, state, self.panic_id, self.stop) else { return };
                if !self.send(slot, i, id, r, &mut state) {
                    return;
                }
            }
        }
    }

    /// Hands a finished job to the writer (unless it was done before) and keeps its final
    /// state as the chain's next seed; false when the writer is gone.
    fn send(&self, slot: u64, i: usize, id: u64, r: JobResult, state: &mut Option<crate::model::State>) -> bool {
        *state = self.plan.spec.seed_from_previous.then_some(r.final_state);
        self.done.contains(&id) || self.tx.send(((slot, i), r)).is_ok()
    }

    #[allow(clippy::too_many_arguments)]
    /// The rest of a chain from its job `from`, seeded with `state`, on a lane engine;
    /// `at` holds the job it is on and that job's seed (for a panic's row).
    async fn chain(
        &self,
        slot: u64,
        ids: &[u64],
        from: usize,
        mut state: Option<crate::model::State>,
        batch: &Batch,
        lane: usize,
        at: &std::cell::Cell<(usize, Option<crate::model::State>)>,
    ) {
        for (i, &id) in ids.iter().enumerate().skip(from) {
            if self.stop.load(Ordering::Relaxed) {
                return;
            }
            at.set((i, state));
            test_panic(self.panic_id, id);
            let r = run_job_with(&self.job(id, state), Some(self.stop), &LaneEngine::new(batch, lane)).await;
            if r.status == Status::Interrupted || !self.send(slot, i, id, r, &mut state) {
                return;
            }
        }
    }

    /// Job `id` with a chain's seed as its start state (the chain's first job keeps the
    /// plan's: section 6's, or the x0_* axes').
    fn job(&self, id: u64, state: Option<crate::model::State>) -> JobInput {
        let mut job = self.plan.job(id);
        if state.is_some() {
            job.initial = state;
        }
        job
    }

    /// The lane worker: up to `kernel.width()` chains at once, one per lane, each job
    /// waiting at every step for the batch. A job that panics becomes a `panic` row, as
    /// on the scalar path, and its chain goes on from the next job in the same lane; the
    /// other lanes' jobs are untouched (each is its own future, polled apart).
    fn lanes(&self, kernel: crate::integrate::lanes::Kernel) {
        type Chain = (u64, std::rc::Rc<Vec<u64>>);
        let width = kernel.width();
        let batch = Batch::default();
        let at: Vec<std::cell::Cell<(usize, Option<crate::model::State>)>> =
            (0..width).map(|_| std::cell::Cell::new((0, None))).collect();
        let chains: std::cell::RefCell<Vec<Option<Chain>>> = std::cell::RefCell::new(vec![None; width]);
        let (batch_r, at_r, chains_r) = (&batch, &at, &chains);
        let start = move |l: usize, slot: u64, ids: std::rc::Rc<Vec<u64>>, from: usize, state| -> LaneTask<'_> {
            chains_r.borrow_mut()[l] = Some((slot, std::rc::Rc::clone(&ids)));
            Box::pin(async move { self.chain(slot, &ids, from, state, batch_r, l, &at_r[l]).await })
        };
        drive(
            kernel,
            &batch,
            |l| self.next_chain().map(|(slot, ids)| start(l, slot, std::rc::Rc::new(ids), 0, None)),
            |l, e| {
                let (slot, ids) = chains.borrow_mut()[l].take().expect("a lane that panicked ran a chain");
                let (i, seed) = at[l].get();
                let id = ids[i];
                let mut state = None;
                if !self.send(slot, i, id, panic_result(&self.job(id, seed), e), &mut state) {
                    return ControlFlow::Break(());
                }
                ControlFlow::Continue((i + 1 < ids.len()).then(|| start(l, slot, ids, i + 1, state)))
            },
        );
    }
}

/// The chains of one shard (or of the whole run), numbered by slot: slot `s` is chain
/// `k + s·n`. Computed, never listed, so a plan of any size costs nothing to hold.
#[derive(Debug, Clone, Copy)]
pub(super) struct ShardChains {
    k: u64,
    n: u64,
    chains: u64,
}

impl ShardChains {
    pub(super) fn new(plan: &Plan, shard: Option<(u64, u64)>) -> Self {
        let (k, n) = shard.unwrap_or((0, 1));
        ShardChains { k, n, chains: plan.chain_count() }
    }
    pub(super) fn slots(&self) -> u64 {
        if self.k >= self.chains {
            0
        } else {
            (self.chains - self.k).div_ceil(self.n)
        }
    }
    fn chain(&self, slot: u64) -> u64 {
        self.k + slot * self.n
    }
    fn contains_chain(&self, c: u64) -> bool {
        c % self.n == self.k
    }
}

/// Runs (or resumes) a plan into `opts.out`, reporting progress and notes to `report`.
pub fn run_sweep(plan: &Plan, opts: &RunOptions, report: &dyn Report) -> Result<RunSummary, RunError> {
    let started = Instant::now();
    let dir = ResultsDir::new(&opts.out);
    let lock = |report: &dyn Report| {
        let l = dir.lock().map_err(RunError::Usage)?;
        if let Some(n) = l.took_over() {
            report.note(n);
        }
        Ok::<_, RunError>(l)
    };
    // Lock before anything in an existing directory is read or touched; a new one is
    // created below and locked right after.
    let early_lock = if opts.out.exists() { Some(lock(report)?) } else { None };
    let me = shard_text(opts.shard);
    let mode = match (opts.resume, opts.force) {
        (true, _) => Mode::Resume,
        (false, true) => Mode::Force,
        (false, false) => Mode::Fresh,
    };
    match dir.open(mode, &plan.spec.hash, &plan.spec.text, &me).map_err(RunError::Usage)? {
        Start::Done(m) => {
            let counts = m.status_counts;
            let total = counts.values().sum();
            return Ok(RunSummary { total, ran: 0, skipped: total, counts, wall_s: 0.0, step_warnings: 0 });
        }
        Start::Fresh => dir.clear()?,
        Start::Resume => remove_stale_tmp(dir.path()),
    }
    let parts = dir.parts();
    std::fs::create_dir_all(&parts).map_err(|e| {
        RunError::Usage(format!("{}: cannot create the output directory: {e}; choose a writable --out", opts.out.display()))
    })?;
    let _lock = match early_lock {
        Some(l) => l,
        None => lock(report)?,
    };
    write_text(&dir.parts_file(PartsFile::SpecToml), &plan.spec.text)
        .and_then(|()| write_text(&dir.parts_file(PartsFile::SpecHash), &plan.spec.hash))
        .and_then(|()| write_text(&dir.parts_file(PartsFile::Shard), &me))
        .map_err(|e| RunError::Usage(format!("{}: output directory is not writable: {}", opts.out.display(), e.message)))?;

    let sc = ShardChains::new(plan, opts.shard);
    let in_shard = |id: u64| sc.contains_chain(plan.run_key(id).0);
    let key = |id: u64| plan.run_key(id);
    let scan = scan_parts(&parts, &plan.spec.hash, &in_shard, &me, &key, report)?;
    let (done, mut seq) = (scan.done, scan.next_seq);
    let meta = super::metadata(&plan.spec);
    let chain_len = plan.chain(0).len() as u64;
    let shard_total: u64 = sc.slots() * chain_len;
    let to_run: u64 = shard_total - done.len() as u64;
    let skipped = done.len() as u64;

    let signals = Signals::register();
    let stop = Arc::new(AtomicBool::new(false));
    let panic_id: Option<u64> = std::env::var(PANIC_ENV).ok().and_then(|v| v.parse().ok());
    let interrupt_after: Option<u64> = std::env::var(INTERRUPT_ENV).ok().and_then(|v| v.parse().ok());

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .build()
        .map_err(|e| RunError::Usage(format!("--threads {}: {e}", opts.threads)))?;
    let done = Arc::new(done);
    // Workers take chains in run order from a shared counter, so results arrive nearly in
    // order and the writer's reorder buffer holds about one chain per thread.
    let (tx, rx) = mpsc::channel::<((u64, usize), JobResult)>();
    let worker = {
        let plan = plan.clone();
        let stop = Arc::clone(&stop);
        let done = Arc::clone(&done);
        let threads = opts.threads;
        let kernel = opts.lanes.kernel();
        std::thread::spawn(move || {
            let next = AtomicU64::new(0);
            pool.scope(|s| {
                for _ in 0..threads {
                    let tx = tx.clone();
                    let (next, plan, stop, done) = (&next, &plan, &*stop, &*done);
                    s.spawn(move |_| {
                        let w = Worker { plan, sc, next, stop, done, tx, panic_id };
                        match kernel {
                            None => w.scalar(),
                            Some(k) => w.lanes(k),
                        }
                    });
                }
                drop(tx);
            });
        })
    };
    // The run order the writer follows: every not-yet-finished (chain slot, index).
    let mut order = (0..sc.slots())
        .flat_map(|slot| {
            let done = Arc::clone(&done);
            plan.chain(sc.chain(slot))
                .into_iter()
                .enumerate()
                .filter(move |(_, id)| !done.contains(id))
                .map(move |(i, _)| (slot, i))
        })
        .peekable();
    let mut waiting: BTreeMap<(u64, usize), JobResult> = BTreeMap::new();
    report.start(to_run);
    let mut rows = TableRows::new();
    let mut pending = 0usize;
    let mut last_flush = Instant::now();
    let mut ran = 0u64;
    let mut non_ok = 0u64;
    let mut warnings = 0u64;
    let mut panics: Vec<PanicRow> = Vec::new();
    let mut signal = None;
    loop {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok((pos, f)) => {
                ran += 1;
                waiting.insert(pos, f);
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        // Move the finished prefix of the run order into the rows to flush.
        while let Some(r) = order.peek().and_then(|pos| waiting.remove(pos)) {
            order.next();
            let job = plan.job(r.job_id);
            rows.push(&r, &job.params, &job.run).map_err(|e| StoreError::at(&parts, e))?;
            if r.status != Status::Ok {
                non_ok += 1;
            }
            warnings += r.step_warning as u64;
            if r.status == Status::Panic {
                panics.push(PanicRow { job_id: r.job_id, message: r.message.clone().unwrap_or_default() });
            }
            pending += 1;
        }
        if interrupt_after.is_some_and(|n| ran >= n) {
            signals.raise_int();
        }
        if signal.is_none() {
            signal = signals.raised();
            if signal.is_some() {
                stop.store(true, Ordering::Relaxed);
            }
        }
        if pending >= FLUSH_JOBS || rows.total_rows() >= FLUSH_ROWS || (pending > 0 && last_flush.elapsed() >= FLUSH_INTERVAL) {
            flush(&dir, &mut seq, &mut rows, &meta)?;
            pending = 0;
            last_flush = Instant::now();
        }
        report.job_done(ran, non_ok, started);
    }
    let _ = worker.join();
    flush(&dir, &mut seq, &mut rows, &meta)?;
    report.finish();
    if let Some(sig) = signal {
        let flushed = shard_total - order.count() as u64;
        return Err(RunError::Interrupted { signal: sig, done: flushed, total: shard_total });
    }
    // Compaction: every part, in job-id order, into one file per table.
    let scan = scan_parts(&parts, &plan.spec.hash, &in_shard, &me, &key, report)?;
    if (scan.done.len() as u64) < shard_total {
        return Err(RunError::Store(StoreError::at(&parts, format!("{} of {shard_total} jobs finished", scan.done.len()))));
    }
    compact_dir(&dir, &meta, &compaction_groups(scan.ranges), &key)?;
    if opts.shard.is_none() {
        super::basin::label_runs(plan, &dir)?;
    }
    let wall = started.elapsed().as_secs_f64();
    let mut all_counts: BTreeMap<String, u64> = BTreeMap::new();
    // an empty shard (more shards than jobs) writes no tables, only its manifest
    if dir.runs().exists() {
        status_counts(&dir.runs(), &mut all_counts)?;
    }
    let mut manifest =
        new_manifest(plan, opts.shard.map(|(k, n)| format!("{k}/{n}")), all_counts.clone(), wall, opts.threads, panics);
    manifest.files = Some(dir.table_sums()?);
    write_text(&dir.manifest(), &manifest.to_json())?;
    std::fs::remove_dir_all(&parts).map_err(|e| StoreError::at(&parts, e))?;
    Ok(RunSummary { total: shard_total, ran, skipped, counts: all_counts, wall_s: wall, step_warnings: warnings })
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

/// The manifest of a completed run of `plan` (or of one shard).
pub(super) fn new_manifest(
    plan: &Plan,
    shard: Option<String>,
    counts: BTreeMap<String, u64>,
    wall: f64,
    threads: usize,
    panics: Vec<PanicRow>,
) -> Manifest {
    Manifest {
        engine_version: env!("CARGO_PKG_VERSION").into(),
        git_commit: env!("GEARSWEEP_GIT_COMMIT").into(),
        model_version: super::MODEL_VERSION.into(),
        spec_name: plan.spec.name.clone(),
        spec_hash: plan.spec.hash.clone(),
        spec_toml: plan.spec.text.clone(),
        description: plan.spec.description.clone(),
        system: plan.spec.system.as_str().into(),
        jobs: plan.count,
        shard,
        status_counts: counts,
        panics,
        wall_time_s: wall,
        threads,
        machine: Machine::here(),
        merged_from: None,
        command: Some(crate::store::manifest::command_line()),
        files: None,
    }
}
