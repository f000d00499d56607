//! The sweep executor: a rayon pool runs the plan's chains; one writer thread (the
//! caller's) collects results and flushes them to `.parts/` at least every 30 s or 64
//! jobs; a completed run compacts the parts into one Parquet file per table, in job-id
//! order, so the output never depends on thread count, sharding, interruption or timing.

use super::parts::{compaction_groups, flush, scan_parts};
use super::plan::Plan;
use super::shard::Units;
use super::tables::{compact_dir, status_counts};
use super::test_hooks;
use super::{Report, RunError};
use crate::integrate::lanes::{drive, Batch, Kernel, LaneEngine, LaneTask, Lanes};
use crate::integrate::GearSystem;
use crate::job::branch::JobBranch;
use crate::job::curve::JobCurve;
use crate::job::Status;
use crate::job::{run_job_cancellable, run_job_with, Hooks, JobInput, JobResult, Left, Seed};
use crate::signals::Signals;
use crate::store::dir::{remove_stale_tmp, shard_text, DirLock, Mode, PartsFile, ResultsDir, Start};
use crate::store::manifest::{Machine, Manifest, PanicRow};
use crate::store::rows::TableRows;
use crate::store::{write_text, StoreError};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::atomic::AtomicU64;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// Flush parts at least this often…
pub const FLUSH_INTERVAL: Duration = Duration::from_secs(30);

/// …or after this many finished jobs.
pub const FLUSH_JOBS: usize = 64;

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
    /// jobs advanced together per thread (results do not depend on it)
    pub lanes: Lanes,
    /// `--level k --base DIR`: run level k's share, planned from the base
    pub level: Option<LevelRun>,
    /// `plan`'s calibration of a job, made before the run (stored with the jobs it ran
    /// in the manifest's `estimate`)
    pub calibrated: Option<Calibrated>,
}

/// `plan`'s calibration of a job on the path the run takes.
#[derive(Debug, Clone)]
pub struct Calibrated {
    /// the cost of one job (s)
    pub per_job_s: f64,
    /// the threads the run can keep busy (one per chain at most)
    pub threads_used: usize,
    /// the probe and kernel
    pub how: String,
}

impl Calibrated {
    /// What it expects of `jobs` jobs, as the manifest records it.
    pub fn estimate(&self, jobs: u64) -> crate::store::manifest::Estimate {
        crate::store::manifest::Estimate {
            per_job_s: self.per_job_s,
            jobs,
            threads_used: self.threads_used,
            seconds: self.per_job_s * jobs as f64 / self.threads_used.max(1) as f64,
            calibration: self.how.clone(),
        }
    }
}

/// A shard of one `[refine]` level after the grid (`--level k --base DIR`).
#[derive(Debug, Clone)]
pub struct LevelRun {
    /// the level, ≥ 1
    pub level: u32,
    /// SHA-256 of the base directory's manifest.json (recorded in the shard's)
    pub base: String,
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
    /// what the calibration expected of the jobs run (s), when it ran
    pub estimate_s: Option<f64>,
}

/// Flush parts once the rows held reach this many (a few jobs with long recordings).
pub const FLUSH_ROWS: usize = 1 << 20;

/// What a worker hands the writer: a finished job at its place in the run order, or a
/// progress line of a long job.
pub(crate) enum Msg {
    /// job (slot, index in its chain) finished
    Done((u64, usize), Box<JobResult>),
    /// a line of a running job's progress (a continuation's points)
    Progress(String),
    /// a `[continue]` job's branches and curves so far (what resumes it: [`Hooks::resume`])
    Checkpoint(u64, Left),
}

pub(crate) fn run_one(
    plan: &Plan,
    id: u64,
    seed: Option<Seed>,
    panic_id: Option<u64>,
    stop: &AtomicBool,
    hooks: Hooks<'_>,
) -> Option<JobResult> {
    // a chain's seed replaces the start state and period; the chain's first job keeps the
    // plan's (section 6's, or the x0_* axes', at period 0)
    let job = plan.job(id).seeded(seed);
    // a panic leaves nothing behind that the progress sink (a channel's sender) would see
    // half-changed
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        test_hooks::maybe_panic(panic_id, id);
        run_job_cancellable(&job, stop, hooks)
    }));
    match r {
        Ok(result) => result,
        Err(e) => Some(panic_result(&job, e)),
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
    units: Units,
    next: &'a AtomicU64,
    stop: &'a AtomicBool,
    done: &'a HashSet<u64>,
    tx: mpsc::Sender<Msg>,
    panic_id: Option<u64>,
    /// what interrupted runs of `[continue]` jobs left (their last checkpoints)
    resume: &'a HashMap<u64, Left>,
}

impl Worker<'_> {
    /// The next chain (its slot and job ids) with a job not yet done, in run order.
    fn next_chain(&self) -> Option<(u64, Vec<u64>)> {
        loop {
            let slot = self.next.fetch_add(1, Ordering::Relaxed);
            if slot >= self.units.slots() || self.stop.load(Ordering::Relaxed) {
                return None;
            }
            let ids = self.units.ids(self.plan, slot);
            if !ids.iter().all(|id| self.done.contains(id)) {
                return Some((slot, ids));
            }
        }
    }

    /// The scalar worker: one job at a time.
    fn scalar(&self) {
        let progress = |line: String| {
            let _ = self.tx.send(Msg::Progress(line));
        };
        while let Some((slot, ids)) = self.next_chain() {
            let mut state = None;
            for (i, id) in ids.into_iter().enumerate() {
                if self.stop.load(Ordering::Relaxed) {
                    return;
                }
                let keep = |branches: &[JobBranch], curves: &[JobCurve]| {
                    let _ = self.tx.send(Msg::Checkpoint(id, Left { branches: branches.to_vec(), curves: curves.to_vec() }));
                };
                let hooks = Hooks { progress: Some(&progress), checkpoint: Some(&keep), resume: self.resume.get(&id) };
                let Some(r) = run_one(self.plan, id, state, self.panic_id, self.stop, hooks) else { return };
                if !self.send(slot, i, id, r, &mut state) {
                    return;
                }
            }
        }
    }

    /// Hands a finished job to the writer (unless it was done before) and keeps its final
    /// state and period as the chain's next seed; false when the writer is gone.
    fn send(&self, slot: u64, i: usize, id: u64, r: JobResult, state: &mut Option<Seed>) -> bool {
        *state = self.plan.spec.seed_from_previous.then(|| r.seed());
        self.done.contains(&id) || self.tx.send(Msg::Done((slot, i), Box::new(r))).is_ok()
    }

    #[allow(clippy::too_many_arguments)]
    /// The rest of a chain from its job `from`, seeded with `state`, on a lane engine;
    /// `at` holds the job it is on and that job's seed (for a panic's row).
    async fn chain<const L: usize>(
        &self,
        slot: u64,
        ids: &[u64],
        from: usize,
        mut state: Option<Seed>,
        batch: &Batch<GearSystem, L>,
        lane: usize,
        at: &std::cell::Cell<(usize, Option<Seed>)>,
    ) {
        for (i, &id) in ids.iter().enumerate().skip(from) {
            if self.stop.load(Ordering::Relaxed) {
                return;
            }
            at.set((i, state));
            test_hooks::maybe_panic(self.panic_id, id);
            let r = run_job_with(&self.job(id, state), Some(self.stop), Hooks::default(), &LaneEngine::new(batch, lane)).await;
            if r.status == Status::Interrupted || !self.send(slot, i, id, r, &mut state) {
                return;
            }
        }
    }

    /// Job `id` with a chain's seed as its start (the chain's first job keeps the
    /// plan's: section 6's, or the x0_* axes', at period 0).
    fn job(&self, id: u64, seed: Option<Seed>) -> JobInput {
        self.plan.job(id).seeded(seed)
    }

    /// The lane worker: up to `kernel.width()` chains at once, one per lane, each job
    /// waiting at every step for the batch. A job that panics becomes a `panic` row, as
    /// on the scalar path, and its chain goes on from the next job in the same lane; the
    /// other lanes' jobs are untouched (each is its own future, polled apart).
    fn lanes(&self, kernel: Kernel) {
        match kernel.width() {
            2 => self.lanes_of::<2>(kernel),
            4 => self.lanes_of::<4>(kernel),
            _ => self.lanes_of::<8>(kernel),
        }
    }

    /// [`Worker::lanes`] in a batch of `L` lanes.
    fn lanes_of<const L: usize>(&self, kernel: Kernel) {
        type Chain = (u64, std::rc::Rc<Vec<u64>>);
        let width = L;
        let batch = Batch::<GearSystem, L>::default();
        let at: Vec<std::cell::Cell<(usize, Option<Seed>)>> = (0..width).map(|_| std::cell::Cell::new((0, None))).collect();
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

/// Runs (or resumes) a plan into `opts.out`, reporting progress and notes to `report`:
/// open and lock the directory, run the shard's chains on a pool while this thread
/// writes their results in run order, then compact the parts and write the manifest.
///
/// With `[refine]` and no `--shard`, every level runs in turn: once a level's rows are
/// in `.parts/`, the next level is planned from them ([`refine::derive`]), so a resumed
/// run re-plans the levels it finished from its parts and goes on where it stopped.
/// With `--shard` it runs one level's share: level 0's, or with `opts.level` that of a
/// level `plan` already holds (planned from a base directory, see [`super::base::plan_level`]).
pub fn run_sweep(plan: &Plan, opts: &RunOptions, report: &dyn Report) -> Result<RunSummary, RunError> {
    let started = Instant::now();
    let dir = ResultsDir::new(&opts.out);
    let me = match &opts.level {
        Some(l) if l.level > 0 => format!("{} --level {}", shard_text(opts.shard), l.level),
        _ => shard_text(opts.shard),
    };
    let _lock = match open_output(plan, opts, &dir, &me, report)? {
        Opened::Done(summary) => return Ok(summary),
        Opened::Locked(l) => l,
    };
    let parts = dir.parts();
    // Every level in this process: a [refine] spec without --shard.
    let all_levels = plan.spec.refine.is_some() && opts.shard.is_none() && opts.level.is_none();
    let one = Units::new(plan, opts.level.as_ref().map_or(0, |l| l.level), opts.shard);
    let in_shard = |id: u64| all_levels || one.contains(plan, id);
    let key = |id: u64| plan.run_key(id);
    let signals = Signals::register();
    let stop = Arc::new(AtomicBool::new(false));
    let mut plan = plan.clone();
    let (mut ran, mut warnings, mut panics) = (0u64, 0u64, Vec::new());
    // The parts are scanned once; later levels add what the writer wrote, and the
    // verdicts the refinement plans from are read from the parts added since.
    let scan = scan_parts(&parts, &plan.spec.hash, &in_shard, &me, &key, report)?;
    let skipped = scan.done.len() as u64;
    let (mut done, mut next_seq) = (scan.done, scan.next_seq);
    // what interrupted [continue] jobs left, for the jobs still to run
    let resume = Arc::new(super::parts::checkpoints(&dir, &plan, &done, report)?);
    let mut verdicts = super::refine::Verdicts::new();
    let mut read_from = 0;
    loop {
        let units = if all_levels {
            let r = plan.spec.refine.clone().expect("a [refine] plan");
            super::refine::read_verdicts(super::parts::runs_batches(&parts, read_from)?, &r.on, &mut verdicts)
                .map_err(|m| RunError::Store(StoreError::at(&parts, m)))?;
            read_from = next_seq;
            let derived = super::refine::derive(&plan.with_levels(Vec::new()), &verdicts, r.levels).map_err(RunError::Usage)?;
            plan = plan.with_levels(derived.levels);
            if let Some(id) = done.iter().find(|&&id| id >= plan.total()) {
                return Err(RunError::Usage(format!(
                    "{}: holds job {id}, which the refinement its rows plan does not run; start over with --force",
                    parts.display()
                )));
            }
            match derived.incomplete {
                Some(level) => {
                    let u = Units::new(&plan, level, None);
                    report.level(level, r.levels, u.jobs(&plan));
                    u
                }
                None => break,
            }
        } else {
            one
        };
        let level_total = units.jobs(&plan);
        let level_done = done.iter().filter(|&&id| units.contains(&plan, id)).count() as u64;
        let done_arc = Arc::new(std::mem::take(&mut done));
        let (tx, rx) = mpsc::channel::<Msg>();
        let worker = spawn_workers(&plan, opts, units, &stop, &done_arc, &resume, tx)?;
        report.start(level_total - level_done);
        let mut writer = Writer::new(&plan, &dir, next_seq);
        // a storage failure returns at once: the workers stop when their results have no receiver
        let signal = writer.write_in_run_order(&rx, units, &done_arc, &stop, &signals, Instant::now(), report)?;
        let _ = worker.join();
        writer.flush_part()?;
        report.finish();
        ran += writer.ran;
        warnings += writer.warnings;
        panics.append(&mut writer.panics);
        next_seq = writer.seq;
        done = Arc::try_unwrap(done_arc).unwrap_or_else(|a| (*a).clone());
        if let Some(sig) = signal {
            let total = if all_levels { plan.total() } else { level_total };
            let flushed = (done.len() as u64 + level_total - level_done).saturating_sub(writer.unwritten);
            return Err(RunError::Interrupted { signal: sig, done: flushed, total });
        }
        done.extend(writer.written.drain(..));
        if !all_levels {
            break;
        }
    }
    let total = if all_levels { plan.total() } else { one.jobs(&plan) };
    // Compaction: every part, in run order, into one file per table.
    let scan = scan_parts(&parts, &plan.spec.hash, &in_shard, &me, &key, report)?;
    if (scan.done.len() as u64) < total {
        return Err(RunError::Store(StoreError::at(&parts, format!("{} of {total} jobs finished", scan.done.len()))));
    }
    let meta = super::metadata(&plan.spec);
    compact_dir(&dir, &meta, &compaction_groups(scan.ranges), &key)?;
    if opts.shard.is_none() {
        super::basin::label_runs(&plan, &dir)?;
        super::bifurcations::write(&plan.spec, &dir, &meta)?;
    }
    let wall = started.elapsed().as_secs_f64();
    let mut all_counts: BTreeMap<String, u64> = BTreeMap::new();
    // an empty shard (more shards than jobs) writes no tables, only its manifest
    if dir.runs().exists() {
        status_counts(&dir.runs(), &mut all_counts)?;
    }
    let mut manifest =
        new_manifest(&plan, opts.shard.map(|(k, n)| format!("{k}/{n}")), all_counts.clone(), wall, opts.threads, panics);
    if let Some(l) = opts.level.as_ref().filter(|l| l.level > 0) {
        manifest.level = Some(l.level);
        manifest.base = Some(l.base.clone());
    } else if plan.spec.refine.is_some() && opts.shard.is_some() {
        manifest.level = Some(0);
    }
    manifest.estimate = opts.calibrated.as_ref().filter(|_| ran > 0).map(|c| c.estimate(ran));
    let estimate_s = manifest.estimate.as_ref().map(|e| e.seconds);
    manifest.files = Some(dir.table_sums()?);
    write_text(&dir.manifest(), &manifest.to_json())?;
    std::fs::remove_dir_all(&parts).map_err(|e| StoreError::at(&parts, e))?;
    Ok(RunSummary { total, ran, skipped, counts: all_counts, wall_s: wall, step_warnings: warnings, estimate_s })
}

/// What opening the results directory found.
enum Opened {
    /// a completed run of this spec: nothing to do
    Done(RunSummary),
    /// the directory is ready for parts and locked
    Locked(DirLock),
}

/// Locks the results directory (before anything in an existing one is read or touched),
/// decides from `--resume` / `--force` what to do with what it holds, and records the
/// spec, its hash and the shard under `.parts/`.
/// A run found complete: its counts, nothing run.
fn complete(counts: BTreeMap<String, u64>) -> Opened {
    let total = counts.values().sum();
    Opened::Done(RunSummary { total, ran: 0, skipped: total, counts, wall_s: 0.0, step_warnings: 0, estimate_s: None })
}

fn open_output(plan: &Plan, opts: &RunOptions, dir: &ResultsDir, me: &str, report: &dyn Report) -> Result<Opened, RunError> {
    let lock = |report: &dyn Report| {
        let l = dir.lock()?;
        if let Some(n) = l.took_over() {
            report.note(n);
        }
        Ok::<_, RunError>(l)
    };
    // A completed run resumed: nothing is written, so no lock is taken (a finished
    // directory on a read-only file system resumes as complete, issue 38).
    if opts.resume && dir.manifest().exists() {
        if let Ok(Start::Done(m)) = dir.open(Mode::Resume, &plan.spec.hash, &plan.spec.text, me) {
            return Ok(complete(m.status_counts));
        }
    }
    // Lock before anything in an existing directory is read or touched; a new one is
    // created below and locked right after.
    let early_lock = if opts.out.exists() { Some(lock(report)?) } else { None };
    let mode = match (opts.resume, opts.force) {
        (true, _) => Mode::Resume,
        (false, true) => Mode::Force,
        (false, false) => Mode::Fresh,
    };
    match dir.open(mode, &plan.spec.hash, &plan.spec.text, me).map_err(RunError::Usage)? {
        Start::Done(m) => return Ok(complete(m.status_counts)),
        Start::Fresh => dir.clear()?,
        Start::Resume => remove_stale_tmp(dir.path()),
    }
    let parts = dir.parts();
    std::fs::create_dir_all(&parts).map_err(|e| {
        RunError::Usage(format!("{}: cannot create the output directory: {e}; choose a writable --out", opts.out.display()))
    })?;
    let lock = match early_lock {
        Some(l) => l,
        None => lock(report)?,
    };
    write_text(&dir.parts_file(PartsFile::SpecToml), &plan.spec.text)
        .and_then(|()| write_text(&dir.parts_file(PartsFile::SpecHash), &plan.spec.hash))
        .and_then(|()| write_text(&dir.parts_file(PartsFile::Shard), me))
        .map_err(|e| RunError::Usage(format!("{}: output directory is not writable: {}", opts.out.display(), e.message)))?;
    Ok(Opened::Locked(lock))
}

/// Starts the worker pool on its own thread: `opts.threads` workers take chains in run
/// order from a shared counter, so results arrive nearly in order and the writer's
/// reorder buffer holds about one chain per thread.
fn spawn_workers(
    plan: &Plan,
    opts: &RunOptions,
    units: Units,
    stop: &Arc<AtomicBool>,
    done: &Arc<HashSet<u64>>,
    resume: &Arc<HashMap<u64, Left>>,
    tx: mpsc::Sender<Msg>,
) -> Result<std::thread::JoinHandle<()>, RunError> {
    let panic_id = test_hooks::panic_job();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .build()
        .map_err(|e| RunError::Usage(format!("--threads {}: {e}", opts.threads)))?;
    let plan = plan.clone();
    let stop = Arc::clone(stop);
    let done = Arc::clone(done);
    let resume = Arc::clone(resume);
    let threads = opts.threads;
    // no batch wider than its thread's share of the chains left
    let todo = (0..units.slots()).filter(|&slot| !units.ids(&plan, slot).iter().all(|id| done.contains(id))).count();
    // a [continue] job's branches run on the scalar path (their segments on the pool)
    let kernel = if plan.spec.continuation.is_some() { None } else { opts.lanes.kernel_for(todo as u64, threads) };
    Ok(std::thread::spawn(move || {
        let next = AtomicU64::new(0);
        pool.scope(|s| {
            for _ in 0..threads {
                let tx = tx.clone();
                let (next, plan, stop, done, resume) = (&next, &plan, &*stop, &*done, &*resume);
                s.spawn(move |_| {
                    let w = Worker { plan, units, next, stop, done, tx, panic_id, resume };
                    match kernel {
                        None => w.scalar(),
                        Some(k) => w.lanes(k),
                    }
                });
            }
            drop(tx);
        });
    }))
}

/// The writer (the caller's thread): it holds the results that arrive early and turns
/// the finished prefix of the run order into rows, flushed as parts.
struct Writer<'a> {
    plan: &'a Plan,
    dir: &'a ResultsDir,
    meta: Vec<(String, String)>,
    seq: u64,
    rows: TableRows,
    ran: u64,
    warnings: u64,
    panics: Vec<PanicRow>,
    /// jobs of the run order not yet written when the writer stopped
    unwritten: u64,
    /// the ids it wrote into rows (flushed once `flush_part` returns)
    written: Vec<u64>,
}

impl<'a> Writer<'a> {
    fn new(plan: &'a Plan, dir: &'a ResultsDir, seq: u64) -> Self {
        let meta = super::metadata(&plan.spec);
        Writer {
            plan,
            dir,
            meta,
            seq,
            rows: TableRows::new(),
            ran: 0,
            warnings: 0,
            panics: Vec::new(),
            unwritten: 0,
            written: Vec::new(),
        }
    }

    /// Receives results until the workers are gone, writing them in run order (every
    /// not-yet-finished (chain slot, index) of the shard) and flushing at least every
    /// [`FLUSH_INTERVAL`], [`FLUSH_JOBS`] jobs or [`FLUSH_ROWS`] rows. A signal sets
    /// `stop` for the workers; it is returned once they have ended.
    #[allow(clippy::too_many_arguments)]
    fn write_in_run_order(
        &mut self,
        rx: &mpsc::Receiver<Msg>,
        units: Units,
        done: &Arc<HashSet<u64>>,
        stop: &AtomicBool,
        signals: &Signals,
        started: Instant,
        report: &dyn Report,
    ) -> Result<Option<i32>, RunError> {
        let plan = self.plan;
        let parts = self.dir.parts();
        let interrupt_after = test_hooks::interrupt_after();
        let interrupt_at_point = test_hooks::interrupt_after_points();
        let mut checkpoints = 0u64;
        let mut order = (0..units.slots())
            .flat_map(|slot| {
                let done = Arc::clone(done);
                units
                    .ids(plan, slot)
                    .into_iter()
                    .enumerate()
                    .filter(move |(_, id)| !done.contains(id))
                    .map(move |(i, _)| (slot, i))
            })
            .peekable();
        let mut waiting: BTreeMap<(u64, usize), JobResult> = BTreeMap::new();
        let mut pending = 0usize;
        let mut last_flush = Instant::now();
        let mut non_ok = 0u64;
        let mut signal = None;
        loop {
            match rx.recv_timeout(Duration::from_millis(100)) {
                Ok(Msg::Done(pos, f)) => {
                    self.ran += 1;
                    waiting.insert(pos, *f);
                }
                Ok(Msg::Progress(line)) => report.progress(&line),
                Ok(Msg::Checkpoint(id, left)) => {
                    super::parts::write_checkpoint(self.dir, id, &left, &self.meta)?;
                    checkpoints += 1;
                    if interrupt_at_point.is_some_and(|n| checkpoints >= n) {
                        signals.raise_int();
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
            // Move the finished prefix of the run order into the rows to flush.
            while let Some(r) = order.peek().and_then(|pos| waiting.remove(pos)) {
                order.next();
                let job = plan.job(r.job_id);
                self.rows.push(&r, &job.params, &job.run).map_err(|e| StoreError::at(&parts, e))?;
                self.written.push(r.job_id);
                if r.status != Status::Ok {
                    non_ok += 1;
                }
                self.warnings += r.step_warning as u64;
                if r.status == Status::Panic {
                    self.panics.push(PanicRow { job_id: r.job_id, message: r.message.clone().unwrap_or_default() });
                }
                pending += 1;
            }
            if interrupt_after.is_some_and(|n| self.ran >= n) {
                signals.raise_int();
            }
            if signal.is_none() {
                signal = signals.raised();
                if signal.is_some() {
                    stop.store(true, Ordering::Relaxed);
                }
            }
            if pending >= FLUSH_JOBS
                || self.rows.total_rows() >= FLUSH_ROWS
                || (pending > 0 && last_flush.elapsed() >= FLUSH_INTERVAL)
            {
                self.flush_part()?;
                pending = 0;
                last_flush = Instant::now();
            }
            report.job_done(self.ran, non_ok, started);
        }
        self.unwritten = order.count() as u64;
        Ok(signal)
    }

    /// Flushes the rows held as a part.
    fn flush_part(&mut self) -> Result<(), StoreError> {
        flush(self.dir, &mut self.seq, &mut self.rows, &self.meta)
    }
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
        jobs: plan.total(),
        shard,
        status_counts: counts,
        panics,
        wall_time_s: wall,
        threads,
        machine: Machine::here(),
        merged_from: None,
        command: Some(crate::store::manifest::command_line()),
        files: None,
        levels: plan.spec.refine.as_ref().map(|_| plan.level_counts()),
        level: None,
        base: None,
        estimate: None,
    }
}
