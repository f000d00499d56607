//! The sweep executor: a rayon pool runs the plan's chains; one writer thread (the
//! caller's) collects results and flushes them to `.parts/` at least every 30 s or 64
//! jobs; a completed run compacts the parts into one Parquet file per table, in job-id
//! order, so the output never depends on thread count, sharding, interruption or timing.

use super::plan::Plan;
use super::spec::text_hash;
use crate::job::Status;
use crate::job::{run_job_cancellable, JobResult};
use crate::signals::Signals;
use crate::store::manifest::{is_hash, short, Machine, Manifest, PanicRow};
use crate::store::rows::{TableRows, TABLES};
use crate::store::{job_ids, read_batches, read_parquet, write_parquet, write_text, StoreError, TableWriter};
use arrow_array::RecordBatch;
use std::collections::{BTreeMap, HashSet};
use std::io::IsTerminal;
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

/// Flush parts once the rows held reach this many (a few jobs with long recordings).
pub const FLUSH_ROWS: usize = 1 << 20;

fn parts_dir(out: &Path) -> PathBuf {
    out.join(".parts")
}

/// `k/n` of a shard, `all` of a whole run: stored in `.parts/shard` and compared on resume.
fn shard_text(shard: Option<(u64, u64)>) -> String {
    shard.map_or_else(|| "all".to_string(), |(k, n)| format!("{k}/{n}"))
}

/// A [`shard_text`] as the user writes it: `--shard K/N`, or `no --shard`.
fn shard_flag(shard: &str) -> String {
    match shard {
        "all" => "no --shard".into(),
        s => format!("--shard {s}"),
    }
}

/// Removes temporary files (`*.tmp-PID`) that a killed process left in `dir`; called
/// with the directory's lock held, so no live process owns them.
fn remove_stale_tmp(dir: &Path) {
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            if e.file_name().to_string_lossy().contains(".tmp-") && e.path().is_file() {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// What the committed parts of a run hold.
struct Scan {
    done: HashSet<u64>,
    next_seq: u64,
    /// (part number, first and last run key of its jobs), in part order
    ranges: Vec<(u64, (u64, u64), (u64, u64))>,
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
                        let missing: Vec<&str> =
                            declared.columns.iter().map(|c| c.name).filter(|n| !names.contains(n)).collect();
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
            eprintln!("note: {}: unreadable part ({}); dropping part {seq:06} and running its jobs again", parts.display(), e);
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
fn compaction_groups(mut ranges: Vec<(u64, (u64, u64), (u64, u64))>) -> Vec<Vec<u64>> {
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

fn flush(parts: &Path, seq: &mut u64, rows: &mut TableRows, meta: &[(String, String)]) -> Result<(), StoreError> {
    if rows.get("runs").rows() == 0 {
        return Ok(());
    }
    // runs last: a part counts only once its runs file exists.
    for (schema, cols) in rows.iter() {
        if cols.rows() == 0 {
            continue;
        }
        let path = parts.join(format!("part-{:06}-{}.parquet", *seq, schema.name));
        write_parquet(&path, &cols.batch().map_err(|e| StoreError::at(&path, e))?, meta)?;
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

/// What an output directory holds, as far as a run or a merge is concerned.
#[derive(Debug)]
pub enum Found {
    /// does not exist, or holds nothing but a lock (and, for a Slurm set-up, `slurm/`
    /// and `shards/`)
    Nothing,
    /// files that are not gearsweep results
    Foreign,
    /// an unfinished run: `.parts/` with the hash and shard it was started with
    Parts { hash: String, text: String, shard: Option<String> },
    /// a completed run, shard or merge
    Complete(Box<Manifest>),
    /// gearsweep files that cannot be trusted, and why
    Broken(String),
}

/// Reads what `out` holds. `slurm_layout` counts `slurm/` and `shards/` as nothing (the
/// directory `gearsweep slurm` set up, into which its merge writes).
pub fn find(out: &Path, slurm_layout: bool) -> Found {
    if !out.is_dir() {
        return Found::Nothing;
    }
    let parts = parts_dir(out);
    if parts.is_dir() {
        let text = std::fs::read_to_string(parts.join("spec.toml")).ok();
        let hash = std::fs::read_to_string(parts.join("spec_hash")).ok().map(|h| h.trim().to_string());
        let shard = std::fs::read_to_string(parts.join("shard")).ok().map(|h| h.trim().to_string());
        return match (hash, text) {
            (Some(h), Some(t)) if is_hash(&h) => Found::Parts { hash: h, text: t, shard },
            // parts without spec_hash predate it: written under plan order v1
            (None, Some(t)) => Found::Parts { hash: "v1".into(), text: t, shard },
            (Some(h), _) if !is_hash(&h) => Found::Broken(format!(
                "{}: spec_hash {:?} is not a SHA-256 hash, so which spec wrote these parts is unknown",
                parts.join("spec_hash").display(),
                short(&h)
            )),
            _ => Found::Broken(format!("{}: has no spec.toml, so which spec wrote these parts is unknown", parts.display())),
        };
    }
    match Manifest::read(out) {
        Ok(Some(m)) => return Found::Complete(Box::new(m)),
        Ok(None) => {}
        Err(e) => return Found::Broken(e),
    }
    let entries: Vec<String> = std::fs::read_dir(out)
        .map(|d| d.flatten().map(|e| e.file_name().to_string_lossy().to_string()).collect())
        .unwrap_or_default();
    let ignorable =
        |n: &str| n == ".lock" || n == ".merge" || n.contains(".tmp-") || (slurm_layout && (n == "slurm" || n == "shards"));
    let rest: Vec<&String> = entries.iter().filter(|n| !ignorable(n)).collect();
    if rest.is_empty() {
        return Found::Nothing;
    }
    if rest.iter().any(|n| TABLES.iter().any(|t| **n == format!("{t}.parquet"))) {
        return Found::Broken(format!(
            "{}: holds result tables but no manifest.json (an interrupted merge or compaction?), so which spec wrote them is unknown",
            out.display()
        ));
    }
    Found::Foreign
}

/// What `run` does in its output directory.
enum Start {
    /// start from nothing (after clearing what `--force` replaces)
    Fresh,
    /// continue the parts
    Resume,
    /// this very run is already complete: nothing to do
    Done(BTreeMap<String, u64>),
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

/// Decides how to start in `opts.out` from what it holds; refuses another spec's
/// results unless `--force`, another shard's always, and untrustworthy files unless
/// `--force` replaces them.
fn decide(found: Found, plan: &Plan, opts: &RunOptions) -> Result<Start, RunError> {
    let out = opts.out.display();
    let me = shard_text(opts.shard);
    let hash = plan.spec.hash.as_str();
    if opts.force && !opts.resume {
        return Ok(Start::Fresh);
    }
    match found {
        Found::Nothing => Ok(Start::Fresh),
        Found::Foreign if opts.resume => Err(RunError::Usage(format!(
            "{out}: holds files that are not gearsweep results; nothing to resume; choose another --out"
        ))),
        Found::Foreign => Err(RunError::Usage(format!("{out}: exists and is not empty; choose another --out or pass --force"))),
        Found::Broken(why) => {
            Err(RunError::Usage(format!("{why}; start over with --force (it deletes them) or choose another --out")))
        }
        Found::Parts { hash: h, text, shard } => {
            if h != hash && text == plan.spec.text {
                return Err(old_plan_order(&opts.out));
            }
            if h != hash {
                return Err(RunError::Usage(if opts.resume {
                    format!(
                        "{out}: holds results of a different spec (hash {}…, this spec {}…); --resume needs the same spec",
                        short(&h),
                        short(hash)
                    )
                } else {
                    format!("{out}: already holds a run of another spec; choose another --out or pass --force to replace it")
                }));
            }
            if let Some(sh) = shard.filter(|s| *s != me) {
                return Err(RunError::Usage(format!(
                    "{out}: holds an unfinished run with {}, not {}; resume it with its own --shard or choose another --out",
                    shard_flag(&sh),
                    shard_flag(&me)
                )));
            }
            if opts.resume {
                Ok(Start::Resume)
            } else {
                Err(RunError::Usage(format!(
                    "{out}: already holds a run of this spec, interrupted; pass --resume to continue it or --force to start over"
                )))
            }
        }
        Found::Complete(m) => {
            if m.spec_hash != hash && m.spec_toml == plan.spec.text {
                return Err(old_plan_order(&opts.out));
            }
            if m.spec_hash != hash {
                return Err(RunError::Usage(if opts.resume {
                    format!("{out}: holds results of a different spec; --resume needs the same spec")
                } else {
                    format!(
                        "{out}: already holds a run of another spec ({}); choose another --out or pass --force to replace it",
                        m.spec_name
                    )
                }));
            }
            let theirs = m.shard.clone().unwrap_or_else(|| "all".into());
            if theirs != me {
                return Err(RunError::Usage(format!(
                    "{out}: holds the completed results of {}, not {}; choose another --out",
                    if theirs == "all" { "the whole run (or a merge)".to_string() } else { shard_flag(&theirs) },
                    shard_flag(&me)
                )));
            }
            Ok(Start::Done(m.status_counts.clone()))
        }
    }
}

/// Clears what `--force` replaces: parts, tables, manifest and temporary files.
fn clear(out: &Path) -> Result<(), RunError> {
    let parts = parts_dir(out);
    if parts.exists() {
        std::fs::remove_dir_all(&parts).map_err(|e| StoreError::at(&parts, e))?;
    }
    for t in TABLES {
        let p = out.join(format!("{t}.parquet"));
        if p.exists() {
            std::fs::remove_file(&p).map_err(|e| StoreError::at(&p, e))?;
        }
    }
    let m = out.join("manifest.json");
    if m.exists() {
        std::fs::remove_file(&m).map_err(|e| StoreError::at(&m, e))?;
    }
    remove_stale_tmp(out);
    Ok(())
}

fn run_one(
    plan: &Plan,
    id: u64,
    initial: Option<crate::model::State>,
    panic_id: Option<u64>,
    stop: &AtomicBool,
) -> Option<JobResult> {
    let mut job = plan.job(id);
    job.initial = initial;
    let r = std::panic::catch_unwind(|| {
        if panic_id == Some(id) {
            panic!("test panic requested by {PANIC_ENV} for job {id}");
        }
        run_job_cancellable(&job, stop)
    });
    match r {
        Ok(result) => result,
        Err(e) => {
            let msg = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "panic".into());
            let mut result = JobResult::empty(id, job.system, job.initial.unwrap_or([f64::NAN; 18]));
            result.status = Status::Panic;
            result.message = Some(msg);
            Some(result)
        }
    }
}

/// The chains of one shard (or of the whole run), numbered by slot: slot `s` is chain
/// `k + s·n`. Computed, never listed, so a plan of any size costs nothing to hold.
#[derive(Debug, Clone, Copy)]
struct ShardChains {
    k: u64,
    n: u64,
    chains: u64,
}

impl ShardChains {
    fn new(plan: &Plan, shard: Option<(u64, u64)>) -> Self {
        let (k, n) = shard.unwrap_or((0, 1));
        ShardChains { k, n, chains: plan.chain_count() }
    }
    fn slots(&self) -> u64 {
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

/// Runs (or resumes) a plan into `opts.out`.
pub fn run_sweep(plan: &Plan, opts: &RunOptions) -> Result<RunSummary, RunError> {
    let started = Instant::now();
    // Lock before anything in an existing directory is read or touched; a new one is
    // created below and locked right after.
    let early_lock = if opts.out.exists() { Some(acquire_lock(&opts.out)?) } else { None };
    let found = find(&opts.out, false);
    match decide(found, plan, opts)? {
        Start::Done(counts) => {
            let total = counts.values().sum();
            return Ok(RunSummary { total, ran: 0, skipped: total, counts, wall_s: 0.0, step_warnings: 0 });
        }
        Start::Fresh => clear(&opts.out)?,
        Start::Resume => remove_stale_tmp(&opts.out),
    }
    let parts = parts_dir(&opts.out);
    std::fs::create_dir_all(&parts).map_err(|e| {
        RunError::Usage(format!("{}: cannot create the output directory: {e}; choose a writable --out", opts.out.display()))
    })?;
    let _lock = match early_lock {
        Some(l) => l,
        None => acquire_lock(&opts.out)?,
    };
    let me = shard_text(opts.shard);
    write_text(&parts.join("spec.toml"), &plan.spec.text)
        .and_then(|()| write_text(&parts.join("spec_hash"), &plan.spec.hash))
        .and_then(|()| write_text(&parts.join("shard"), &me))
        .map_err(|e| RunError::Usage(format!("{}: output directory is not writable: {}", opts.out.display(), e.message)))?;

    let sc = ShardChains::new(plan, opts.shard);
    let in_shard = |id: u64| sc.contains_chain(plan.run_key(id).0);
    let key = |id: u64| plan.run_key(id);
    let scan = scan_parts(&parts, &plan.spec.hash, &in_shard, &me, &key)?;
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
        std::thread::spawn(move || {
            let next = AtomicU64::new(0);
            pool.scope(|s| {
                for _ in 0..threads {
                    let tx = tx.clone();
                    let (next, plan, stop, done) = (&next, &plan, &stop, &done);
                    s.spawn(move |_| loop {
                        let slot = next.fetch_add(1, Ordering::Relaxed);
                        if slot >= sc.slots() || stop.load(Ordering::Relaxed) {
                            return;
                        }
                        let ids = plan.chain(sc.chain(slot));
                        if ids.iter().all(|id| done.contains(id)) {
                            continue;
                        }
                        let mut state = None;
                        for (i, id) in ids.into_iter().enumerate() {
                            if stop.load(Ordering::Relaxed) {
                                return;
                            }
                            let Some(r) = run_one(plan, id, state, panic_id, stop) else { return };
                            state = plan.spec.seed_from_previous.then_some(r.final_state);
                            if !done.contains(&id) && tx.send(((slot, i), r)).is_err() {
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
    let progress = Progress::new(to_run, opts.quiet);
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
                progress.inc();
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
            progress.non_ok(non_ok);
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
            flush(&parts, &mut seq, &mut rows, &meta)?;
            pending = 0;
            last_flush = Instant::now();
        }
        progress.line(ran, started, non_ok);
    }
    let _ = worker.join();
    flush(&parts, &mut seq, &mut rows, &meta)?;
    progress.finish();
    if let Some(sig) = signal {
        let flushed = shard_total - order.count() as u64;
        return Err(RunError::Interrupted { signal: sig, done: flushed, total: shard_total });
    }
    // Compaction: every part, in job-id order, into one file per table.
    let scan = scan_parts(&parts, &plan.spec.hash, &in_shard, &me, &key)?;
    if (scan.done.len() as u64) < shard_total {
        return Err(RunError::Store(StoreError::at(&parts, format!("{} of {shard_total} jobs finished", scan.done.len()))));
    }
    compact_dir(&parts, &opts.out, &meta, &compaction_groups(scan.ranges), &key)?;
    let wall = started.elapsed().as_secs_f64();
    let mut all_counts: BTreeMap<String, u64> = BTreeMap::new();
    // an empty shard (more shards than jobs) writes no tables, only its manifest
    if opts.out.join("runs.parquet").exists() {
        status_counts(&opts.out.join("runs.parquet"), &mut all_counts)?;
    }
    let manifest =
        new_manifest(plan, opts.shard.map(|(k, n)| format!("{k}/{n}")), all_counts.clone(), wall, opts.threads, panics);
    write_text(&opts.out.join("manifest.json"), &manifest.to_json())?;
    std::fs::remove_dir_all(&parts).map_err(|e| StoreError::at(&parts, e))?;
    Ok(RunSummary { total: shard_total, ran, skipped, counts: all_counts, wall_s: wall, step_warnings: warnings })
}

/// Progress on stderr: a bar on a terminal, a line every 5 s otherwise, nothing with
/// `--quiet`.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    lines: bool,
    total: u64,
    last: std::cell::Cell<Instant>,
}

impl Progress {
    fn new(total: u64, quiet: bool) -> Self {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:30}] {pos}/{len} jobs {per_sec} ETA {eta} {msg}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b
        });
        Progress { lines: bar.is_none() && !quiet, bar, total, last: std::cell::Cell::new(Instant::now()) }
    }
    fn inc(&self) {
        if let Some(b) = &self.bar {
            b.inc(1);
        }
    }
    fn non_ok(&self, n: u64) {
        if let Some(b) = &self.bar {
            b.set_message(format!("non-ok {n}"));
        }
    }
    fn line(&self, ran: u64, started: Instant, non_ok: u64) {
        if self.lines && self.last.get().elapsed() >= Duration::from_secs(5) {
            let rate = ran as f64 / started.elapsed().as_secs_f64();
            let eta = if rate > 0.0 { (self.total - ran) as f64 / rate } else { f64::NAN };
            eprintln!("progress: {ran}/{} jobs, {rate:.2} jobs/s, ETA {eta:.0} s, non-ok {non_ok}", self.total);
            self.last.set(Instant::now());
        }
    }
    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Writes the committed parts of every table under `parts` into one file per table in
/// `out`, in run order: group by group (see [`compaction_groups`]), one batch per part
/// in memory at a time.
fn compact_dir(
    parts: &Path,
    out: &Path,
    meta: &[(String, String)],
    groups: &[Vec<u64>],
    key: &dyn Fn(u64) -> (u64, u64),
) -> Result<(), RunError> {
    for t in TABLES {
        let mut m = meta.to_vec();
        m.push(("table".into(), t.into()));
        let mut w = TableWriter::new(&out.join(format!("{t}.parquet")), &m);
        for g in groups {
            let files: Vec<PathBuf> =
                g.iter().map(|seq| parts.join(format!("part-{seq:06}-{t}.parquet"))).filter(|p| p.exists()).collect();
            if files.len() == 1 {
                for b in read_batches(&files[0], 8192)? {
                    w.append(&b?)?;
                }
            } else if !files.is_empty() {
                merge_sources(&mut w, &files, out, key, None, &|| None)?;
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

/// Checks the runs rows of a merge as they stream by: input `i` may hold only the jobs
/// of its own shard, and no job may appear twice.
type Verify<'a> = &'a dyn Fn(usize, u64) -> Result<(), RunError>;

/// Merges tables that are each in run order into one in run order: a k-way merge that
/// holds one batch per input. With `verify` (the runs table) keys must increase
/// strictly. Stops with `Interrupted` once `stop` reports a signal.
fn merge_table(
    inputs: &[PathBuf],
    out: &Path,
    meta: &[(String, String)],
    key: &dyn Fn(u64) -> (u64, u64),
    verify: Option<Verify>,
    stop: &dyn Fn() -> Option<i32>,
) -> Result<(), RunError> {
    let mut w = TableWriter::new(out, meta);
    merge_sources(&mut w, inputs, out, key, verify, stop)?;
    w.finish()?;
    Ok(())
}

/// The k-way merge of [`merge_table`] into an open writer.
fn merge_sources(
    w: &mut TableWriter,
    inputs: &[PathBuf],
    out: &Path,
    key: &dyn Fn(u64) -> (u64, u64),
    verify: Option<Verify>,
    stop: &dyn Fn() -> Option<i32>,
) -> Result<(), RunError> {
    let mut sources = Vec::new();
    for p in inputs {
        let mut s = MergeSource { batches: read_batches(p, 8192)?, batch: None, row: 0 };
        s.advance()?;
        sources.push(s);
    }
    let mut pending: Vec<RecordBatch> = Vec::new();
    let mut pending_rows = 0;
    let mut last: Option<(u64, u64)> = None;
    let flush = |w: &mut TableWriter, pending: &mut Vec<RecordBatch>| -> Result<(), StoreError> {
        if let Some(first) = pending.first() {
            let all =
                arrow_select::concat::concat_batches(&first.schema(), pending.iter()).map_err(|e| StoreError::at(out, e))?;
            w.append(&all)?;
        }
        pending.clear();
        Ok(())
    };
    loop {
        if let Some(signal) = stop() {
            return Err(RunError::Interrupted { signal, done: 0, total: 0 });
        }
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
            if let Some(v) = verify {
                let k = key(ids.value(end));
                if last.is_some_and(|l| k <= l) {
                    return Err(RunError::Usage(format!(
                        "{}: job {} appears twice among the merged directories",
                        inputs[best].display(),
                        ids.value(end)
                    )));
                }
                last = Some(k);
                v(best, ids.value(end))?;
            }
            end += 1;
        }
        if end == s.row {
            // equal keys in two inputs: a job twice (only the runs table is verified)
            end += 1;
            if verify.is_some() {
                return Err(RunError::Usage(format!(
                    "{}: job {} appears twice among the merged directories",
                    inputs[best].display(),
                    ids.value(s.row)
                )));
            }
        }
        pending.push(b.slice(s.row, end - s.row));
        pending_rows += end - s.row;
        s.row = end;
        s.advance()?;
        if pending_rows >= 8192 {
            flush(w, &mut pending)?;
            pending_rows = 0;
        }
    }
    flush(w, &mut pending)?;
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

/// The manifest of a completed run of `plan` (or of one shard).
fn new_manifest(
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
    }
}

/// The shard `K/N` of a manifest's `shard` field.
fn parse_shard_field(s: &str) -> Option<(u64, u64)> {
    let (k, n) = s.split_once('/')?;
    let (k, n) = (k.parse().ok()?, n.parse().ok()?);
    (n > 0 && k < n).then_some((k, n))
}

/// Merges the completed shard directories of one run (all N of them, or one whole run)
/// into `out`. `out` must hold nothing (or the Slurm layout, or an earlier merge of the
/// same spec) unless `force`; it is locked, the tables are written under `out/.merge/`
/// and moved into place once all are complete, tables from before are removed, and the
/// manifest comes last.
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool) -> Result<BTreeMap<String, u64>, RunError> {
    let mut manifests: Vec<Manifest> = Vec::new();
    for d in dirs {
        if parts_dir(d).exists() {
            return Err(RunError::Usage(format!(
                "{}: an unfinished run (parts in .parts/); finish it with gearsweep run SPEC --out {} --resume first",
                d.display(),
                d.display()
            )));
        }
        let m = Manifest::read(d)
            .map_err(RunError::Usage)?
            .ok_or_else(|| RunError::Usage(format!("{}: no manifest.json; is it a completed results directory?", d.display())))?;
        if m.spec_hash != text_hash(&m.spec_toml) {
            return Err(RunError::Usage(format!(
                "{}: its spec hash does not match its spec under this engine's plan order (written by a gearsweep \
                 from before 2026-12-13, which took grid axes in alphabetical order?); rerun it",
                d.display()
            )));
        }
        if let Some(m0) = manifests.first() {
            if m0.spec_hash != m.spec_hash {
                return Err(RunError::Usage(format!("{}: results of a different spec than {}", d.display(), dirs[0].display())));
            }
        }
        manifests.push(m);
    }
    let m0 = manifests[0].clone();
    let spec = super::spec::Spec::parse(Path::new("manifest.json spec_toml"), &m0.spec_toml)
        .map_err(|e| RunError::Usage(format!("{}: {e}", dirs[0].display())))?;
    let plan = Plan::new(spec, true).map_err(|e| RunError::Usage(e.to_string()))?;
    let chain_len = plan.chain(0).len() as u64;
    // Which shard each input is; together they must be the whole run.
    let mut shards: Vec<Option<(u64, u64)>> = Vec::new();
    for (d, m) in dirs.iter().zip(&manifests) {
        let sh = match &m.shard {
            None => None,
            Some(s) => Some(
                parse_shard_field(s)
                    .ok_or_else(|| RunError::Usage(format!("{}: manifest.json shard {s:?} is not K/N", d.display())))?,
            ),
        };
        let want = ShardChains::new(&plan, sh).slots() * chain_len;
        if m.jobs_here() != want {
            return Err(RunError::Usage(format!(
                "{}: holds {} of the {want} jobs of {}; rerun it with --resume",
                d.display(),
                m.jobs_here(),
                sh.map_or("the run".to_string(), |(k, n)| format!("shard {k}/{n}"))
            )));
        }
        shards.push(sh);
    }
    match shards.iter().find_map(|s| *s) {
        None if dirs.len() > 1 => {
            return Err(RunError::Usage(format!(
                "{} and {} are both whole runs of one spec: every job would appear twice; merge the shard directories of one run",
                dirs[0].display(),
                dirs[1].display()
            )))
        }
        None => {}
        Some((_, n)) => {
            let mut have = vec![None::<&PathBuf>; n as usize];
            for (d, s) in dirs.iter().zip(&shards) {
                match s {
                    Some((k, nn)) if *nn == n => {
                        if let Some(prev) = have[*k as usize] {
                            return Err(RunError::Usage(format!(
                                "{} and {}: both hold shard {k}/{n}; give each shard once",
                                prev.display(),
                                d.display()
                            )));
                        }
                        have[*k as usize] = Some(d);
                    }
                    Some((k, nn)) => {
                        return Err(RunError::Usage(format!(
                            "{}: shard {k}/{nn}, but {} is a shard of {n}; merge the shards of one run",
                            d.display(),
                            dirs[0].display()
                        )))
                    }
                    None => {
                        return Err(RunError::Usage(format!(
                            "{}: a whole run, not a shard; merge the shard directories of one run",
                            d.display()
                        )))
                    }
                }
            }
            let missing: Vec<String> = (0..n).filter(|&k| have[k as usize].is_none()).map(|k| k.to_string()).collect();
            if !missing.is_empty() {
                return Err(RunError::Usage(format!(
                    "shards {} of {n} are missing ({} of {n} given): merge all {n} shard directories of the run, or run the missing ones with --shard K/{n}",
                    missing.join(", "),
                    dirs.len()
                )));
            }
        }
    }
    // The target: locked, and nothing there that is not ours to replace.
    for d in dirs {
        if same_dir(d, out) {
            return Err(RunError::Usage(format!("{}: is also an input; merge into another --out", out.display())));
        }
    }
    let lock = if out.exists() { Some(acquire_lock(out)?) } else { None };
    match find(out, true) {
        Found::Nothing => {}
        Found::Complete(m) if m.spec_hash == plan.spec.hash && m.shard.is_none() => {}
        _ if force => {}
        Found::Complete(m) => {
            return Err(RunError::Usage(format!(
                "{}: already holds a run of {}; choose another --out or pass --force to replace it",
                out.display(),
                if m.spec_hash == plan.spec.hash {
                    format!("shard {} of this spec", m.shard.unwrap_or_default())
                } else {
                    format!("another spec ({})", m.spec_name)
                }
            )))
        }
        Found::Parts { .. } => {
            return Err(RunError::Usage(format!(
                "{}: already holds an unfinished run; choose another --out or pass --force to replace it",
                out.display()
            )))
        }
        Found::Foreign => {
            return Err(RunError::Usage(format!(
                "{}: exists and is not empty; choose another --out or pass --force",
                out.display()
            )))
        }
        Found::Broken(why) => return Err(RunError::Usage(format!("{why}; pass --force to replace it or choose another --out"))),
    }
    std::fs::create_dir_all(out).map_err(|e| RunError::Usage(format!("{}: cannot create: {e}", out.display())))?;
    let _lock = match lock {
        Some(l) => l,
        None => acquire_lock(out)?,
    };
    let stage = out.join(".merge");
    if stage.exists() {
        std::fs::remove_dir_all(&stage).map_err(|e| StoreError::at(&stage, e))?;
    }
    remove_stale_tmp(out);
    std::fs::create_dir_all(&stage).map_err(|e| StoreError::at(&stage, e))?;
    let signals = Signals::register();
    let r = merge_into(dirs, &stage, &plan, &shards, &|| signals.raised());
    let r = r.and_then(|written| {
        // From here the old results go: manifest first (so a crash leaves no claim of
        // completeness), then every table from before, then the new ones move in.
        let m = out.join("manifest.json");
        if m.exists() {
            std::fs::remove_file(&m).map_err(|e| StoreError::at(&m, e))?;
        }
        if let Some(p) = Some(parts_dir(out)).filter(|p| p.exists()) {
            std::fs::remove_dir_all(&p).map_err(|e| StoreError::at(&p, e))?;
        }
        for t in TABLES {
            let p = out.join(format!("{t}.parquet"));
            if p.exists() {
                std::fs::remove_file(&p).map_err(|e| StoreError::at(&p, e))?;
            }
        }
        for t in &written {
            let name = format!("{t}.parquet");
            std::fs::rename(stage.join(&name), out.join(&name)).map_err(|e| StoreError::at(&out.join(&name), e))?;
        }
        Ok(())
    });
    let _ = std::fs::remove_dir_all(&stage);
    r?;
    let mut counts = BTreeMap::new();
    if out.join("runs.parquet").exists() {
        status_counts(&out.join("runs.parquet"), &mut counts)?;
    }
    let mut m = m0;
    m.shard = None;
    m.status_counts = counts.clone();
    m.panics = manifests.iter().flat_map(|m| m.panics.clone()).collect();
    m.panics.sort_by_key(|p| p.job_id);
    m.merged_from = Some(dirs.iter().map(|d| d.display().to_string()).collect());
    write_text(&out.join("manifest.json"), &m.to_json())?;
    Ok(counts)
}

/// Whether two paths name one directory (both must exist to be compared).
fn same_dir(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Writes the merged tables into `stage`; returns the tables written.
fn merge_into(
    dirs: &[PathBuf],
    stage: &Path,
    plan: &Plan,
    shards: &[Option<(u64, u64)>],
    stop: &dyn Fn() -> Option<i32>,
) -> Result<Vec<&'static str>, RunError> {
    let meta = super::metadata(&plan.spec);
    let mut written = Vec::new();
    for t in TABLES {
        // the input index of each file, for the runs check
        let inputs: Vec<(usize, PathBuf)> =
            dirs.iter().enumerate().map(|(i, d)| (i, d.join(format!("{t}.parquet")))).filter(|(_, p)| p.exists()).collect();
        if inputs.is_empty() {
            continue;
        }
        let paths: Vec<PathBuf> = inputs.iter().map(|(_, p)| p.clone()).collect();
        let mut m = meta.clone();
        m.push(("table".into(), t.into()));
        let in_own_shard = |src: usize, id: u64| -> Result<(), RunError> {
            let (i, p) = &inputs[src];
            if id >= plan.count {
                return Err(RunError::Usage(format!("{}: job {id} is not a job of the spec ({} jobs)", p.display(), plan.count)));
            }
            match shards[*i] {
                Some((k, n)) if plan.run_key(id).0 % n != k => {
                    Err(RunError::Usage(format!("{}: holds job {id}, which is not in shard {k}/{n}", p.display())))
                }
                _ => Ok(()),
            }
        };
        let verify: Option<Verify> = (t == "runs").then_some(&in_own_shard as Verify);
        merge_table(&paths, &stage.join(format!("{t}.parquet")), &m, &|id| plan.run_key(id), verify, stop)?;
        if stage.join(format!("{t}.parquet")).exists() {
            written.push(t);
        }
    }
    Ok(written)
}
