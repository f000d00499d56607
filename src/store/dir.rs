//! The layout of a results directory, owned by one type: the tables and the manifest,
//! `.parts/` (the spec, its hash, the shard, the part files) of an unfinished run, the
//! lock, a merge's staging directory, and the `slurm/` and `shards/K/` of a Slurm run.
//! Nothing else in the code base spells these paths.

use super::manifest::{is_hash, short, FileSum, Manifest};
use super::rows::FILES;
use super::StoreError;
use std::path::{Path, PathBuf};

/// A results directory (it need not exist yet).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ResultsDir {
    root: PathBuf,
}

impl ResultsDir {
    /// `report.html`, the page `gearsweep report` writes.
    pub const REPORT: &'static str = "report.html";
    /// `PROVENANCE.md`, the provenance an archive adds to each directory.
    pub const PROVENANCE: &'static str = "PROVENANCE.md";
    /// `spec.toml`, the spec an archive adds to each directory.
    pub const SPEC: &'static str = "spec.toml";
    /// `plots/`, where `gearsweep plot` writes a figure without `--out`.
    pub const PLOTS: &'static str = "plots";
    /// `slurm/`, the scripts and logs of a Slurm set-up.
    pub const SLURM: &'static str = "slurm";
    /// `shards/`, the shard directories of a Slurm run.
    pub const SHARDS: &'static str = "shards";
    /// The results directory at `root`.
    pub fn new(root: impl Into<PathBuf>) -> Self {
        ResultsDir { root: root.into() }
    }
    /// Its path.
    pub fn path(&self) -> &Path {
        &self.root
    }
    /// `<table>.parquet`.
    pub fn table(&self, name: &str) -> PathBuf {
        self.root.join(format!("{name}.parquet"))
    }
    /// `runs.parquet`.
    pub fn runs(&self) -> PathBuf {
        self.table("runs")
    }
    /// `manifest.json` (written last: a directory with one is complete).
    pub fn manifest(&self) -> PathBuf {
        self.root.join(Manifest::FILE)
    }
    /// `.lock`.
    pub fn lock_file(&self) -> PathBuf {
        self.root.join(".lock")
    }
    /// `.parts/`, the committed parts of an unfinished run.
    pub fn parts(&self) -> PathBuf {
        self.root.join(".parts")
    }
    /// `.parts/part-SEQ-TABLE.parquet`.
    pub fn part(&self, seq: u64, table: &str) -> PathBuf {
        self.parts().join(format!("part-{seq:06}-{table}.parquet"))
    }
    /// `.parts/continue-JOB-TABLE.parquet` (`branches`, `curves`): the last checkpoint of
    /// a `[continue]` job (what resumes it after an interruption).
    pub fn checkpoint(&self, job: u64, table: &str) -> PathBuf {
        self.parts().join(format!("continue-{job:012}-{table}.parquet"))
    }
    /// `.parts/spec.toml`, `.parts/spec_hash`, `.parts/shard`: what the parts belong to.
    pub fn parts_file(&self, which: PartsFile) -> PathBuf {
        self.parts().join(match which {
            PartsFile::SpecToml => "spec.toml",
            PartsFile::SpecHash => "spec_hash",
            PartsFile::Shard => "shard",
        })
    }
    /// `.merge/`, where a merge stages its tables.
    pub fn merge_staging(&self) -> ResultsDir {
        ResultsDir::new(self.root.join(".merge"))
    }
    /// `slurm/`, the scripts and logs of a Slurm set-up.
    pub fn slurm(&self) -> PathBuf {
        self.root.join(Self::SLURM)
    }
    /// `slurm/logs/`.
    pub fn slurm_logs(&self) -> PathBuf {
        self.slurm().join("logs")
    }
    /// `slurm/logs/shard-K.out`.
    pub fn shard_log(&self, k: u64) -> PathBuf {
        self.slurm_logs().join(format!("shard-{k}.out"))
    }
    /// `slurm/spec.toml`, the copy of the spec the shards run.
    pub fn slurm_spec(&self) -> PathBuf {
        self.slurm().join("spec.toml")
    }
    /// `slurm/array.sbatch`, the job array script.
    pub fn array_script(&self) -> PathBuf {
        self.slurm().join("array.sbatch")
    }
    /// `slurm/merge.sbatch`, the merge job script.
    pub fn merge_script(&self) -> PathBuf {
        self.slurm().join("merge.sbatch")
    }
    /// `slurm/shards`, the shard count of a Slurm set-up.
    pub fn shard_count_file(&self) -> PathBuf {
        self.slurm().join("shards")
    }
    /// `shards/K/`, shard K of a Slurm run.
    pub fn shard(&self, k: u64) -> ResultsDir {
        ResultsDir::new(self.shards().join(k.to_string()))
    }
    /// `shards/`.
    pub fn shards(&self) -> PathBuf {
        self.root.join(Self::SHARDS)
    }
    /// The shard count of a Slurm set-up, if this is one.
    pub fn shard_count(&self) -> Option<u64> {
        std::fs::read_to_string(self.shard_count_file()).ok()?.trim().parse().ok()
    }
    /// `plots/`, where `gearsweep plot` writes a figure without `--out`.
    pub fn plots(&self) -> PathBuf {
        self.root.join(Self::PLOTS)
    }
    /// `report.html`.
    pub fn report(&self) -> PathBuf {
        self.root.join(Self::REPORT)
    }
    /// `slurm/level-K/`, the Slurm set-up of refinement level K.
    pub fn slurm_level(&self, level: u32) -> ResultsDir {
        ResultsDir::new(self.slurm().join(format!("level-{level}")))
    }
    /// The size and SHA-256 of every table file present, in table order (what the
    /// manifest records).
    pub fn table_sums(&self) -> Result<Vec<FileSum>, StoreError> {
        FILES.iter().filter(|t| self.table(t).exists()).map(|t| FileSum::of(&self.root, &format!("{t}.parquet"))).collect()
    }
    /// Whether the run is complete (its manifest exists).
    pub fn is_complete(&self) -> bool {
        self.manifest().exists()
    }

    /// Takes `.lock`, or says which process holds it. A lock left by a dead process on this
    /// host is taken over; [`DirLock::took_over`] names it.
    pub fn lock(&self) -> Result<DirLock, LockError> {
        let path = self.lock_file();
        let out = self.root.display();
        let mut took_over = None;
        for _ in 0..3 {
            match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    use std::io::Write;
                    writeln!(f, "{} {}", std::process::id(), hostname()).map_err(|e| LockError::of(&self.root, e))?;
                    return Ok(DirLock { path, took_over });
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
                        return Err(LockError::Usage(format!(
                            "{out}: in use by process {} on {} (lock file {}); wait for it to finish or stop it; remove the lock only if that process is gone",
                            pid.map(|p| p.to_string()).unwrap_or_default(),
                            if host.is_empty() { "?" } else { &host },
                            path.display()
                        )));
                    }
                    took_over = Some(format!(
                        "{out}: taking over a stale lock of process {} that is no longer running",
                        pid.map(|p| p.to_string()).unwrap_or_else(|| "?".into())
                    ));
                    let _ = std::fs::remove_file(&path);
                }
                Err(e) => return Err(LockError::of(&self.root, e)),
            }
        }
        Err(LockError::Usage(format!("{out}: could not take the lock {}", path.display())))
    }

    /// What the directory holds, as far as a run or a merge is concerned. `slurm_layout`
    /// counts `slurm/` and `shards/` as nothing (the directory `gearsweep slurm` set up,
    /// into which its merge writes).
    pub fn find(&self, slurm_layout: bool) -> Found {
        let out = &self.root;
        if !out.is_dir() {
            return Found::Nothing;
        }
        let parts = self.parts();
        if parts.is_dir() {
            let read = |w| std::fs::read_to_string(self.parts_file(w)).ok();
            let text = read(PartsFile::SpecToml);
            let hash = read(PartsFile::SpecHash).map(|h| h.trim().to_string());
            let shard = read(PartsFile::Shard).map(|h| h.trim().to_string());
            return match (hash, text) {
                (Some(h), Some(t)) if is_hash(&h) => Found::Parts { hash: h, text: t, shard },
                // parts without spec_hash predate it: written under plan order v1
                (None, Some(t)) => Found::Parts { hash: "v1".into(), text: t, shard },
                (Some(h), _) if !is_hash(&h) => Found::Broken(format!(
                    "{}: spec_hash {:?} is not a SHA-256 hash, so which spec wrote these parts is unknown",
                    self.parts_file(PartsFile::SpecHash).display(),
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
        if rest.iter().any(|n| FILES.iter().any(|t| **n == format!("{t}.parquet"))) {
            return Found::Broken(format!(
                "{}: holds result tables but no manifest.json (an interrupted merge or compaction?), so which spec wrote them is unknown",
                out.display()
            ));
        }
        Found::Foreign
    }

    /// Removes every table and the manifest (what a new run or merge replaces).
    pub fn remove_tables(&self) -> Result<(), StoreError> {
        for t in FILES {
            let p = self.table(t);
            if p.exists() {
                std::fs::remove_file(&p).map_err(|e| StoreError::at(&p, e))?;
            }
        }
        let m = self.manifest();
        if m.exists() {
            std::fs::remove_file(&m).map_err(|e| StoreError::at(&m, e))?;
        }
        Ok(())
    }

    /// Clears what `--force` replaces: parts, tables, manifest, temporary files, and a
    /// Slurm layout (`slurm/`, `shards/`) with the shards of whatever spec it ran, which
    /// the new run's results would otherwise sit beside.
    pub fn clear(&self) -> Result<(), StoreError> {
        for d in [self.parts(), self.slurm(), self.shards(), self.merge_staging().root] {
            if d.exists() {
                std::fs::remove_dir_all(&d).map_err(|e| StoreError::at(&d, e))?;
            }
        }
        self.remove_tables()?;
        remove_stale_tmp(&self.root);
        Ok(())
    }

    /// Opens the directory for a run of the spec with `hash` and `text` as shard `shard`
    /// (see [`shard_text`]) in `mode`: what it holds decides how the run starts. Refuses
    /// another spec's results unless `--force`, another shard's always, and untrustworthy
    /// files unless `--force` replaces them; the message says how to go on.
    pub fn open(&self, mode: Mode, hash: &str, text: &str, shard: &str) -> Result<Start, String> {
        let out = self.root.display();
        if mode == Mode::Force {
            return Ok(Start::Fresh);
        }
        let resume = mode == Mode::Resume;
        let old_plan_order = || {
            format!(
                "{out}: was written by a gearsweep from before 2026-12-13, which took grid axes in alphabetical order: \
                 its job ids mean other grid points; start over with --force or choose another --out"
            )
        };
        match self.find(false) {
            Found::Nothing => Ok(Start::Fresh),
            Found::Foreign if resume => {
                Err(format!("{out}: holds files that are not gearsweep results; nothing to resume; choose another --out"))
            }
            Found::Foreign => Err(format!("{out}: exists and is not empty; choose another --out or pass --force")),
            Found::Broken(why) => Err(format!("{why}; start over with --force (it deletes them) or choose another --out")),
            Found::Parts { hash: h, text: t, shard: theirs } => {
                if h != hash && t == text {
                    return Err(old_plan_order());
                }
                if h != hash {
                    return Err(if resume {
                        format!(
                            "{out}: holds results of a different spec (hash {}…, this spec {}…); --resume needs the same spec",
                            short(&h),
                            short(hash)
                        )
                    } else {
                        format!("{out}: already holds a run of another spec; choose another --out or pass --force to replace it")
                    });
                }
                if let Some(sh) = theirs.filter(|s| s != shard) {
                    return Err(format!(
                        "{out}: holds an unfinished run with {}, not {}; resume it with its own --shard or choose another --out",
                        shard_flag(&sh),
                        shard_flag(shard)
                    ));
                }
                if resume {
                    Ok(Start::Resume)
                } else {
                    Err(format!(
                        "{out}: already holds a run of this spec, interrupted; pass --resume to continue it or --force to start over"
                    ))
                }
            }
            Found::Complete(m) => {
                if m.spec_hash != hash && m.spec_toml == text {
                    return Err(old_plan_order());
                }
                if m.spec_hash != hash {
                    return Err(if resume {
                        format!("{out}: holds results of a different spec; --resume needs the same spec")
                    } else {
                        format!(
                            "{out}: already holds a run of another spec ({}); choose another --out or pass --force to replace it",
                            m.spec_name
                        )
                    });
                }
                let theirs = m.shard.clone().unwrap_or_else(|| "all".into());
                if theirs != shard {
                    return Err(format!(
                        "{out}: holds the completed results of {}, not {}; choose another --out",
                        if theirs == "all" { "the whole run (or a merge)".to_string() } else { shard_flag(&theirs) },
                        shard_flag(shard)
                    ));
                }
                Ok(Start::Done(Box::new(*m)))
            }
        }
    }
}

/// Why `.lock` could not be taken.
#[derive(Debug)]
pub enum LockError {
    /// another process holds it, or the directory is not writable (exit 2)
    Usage(String),
    /// the disk is full or failed (exit 1)
    Storage(crate::store::StoreError),
}

/// Whether an I/O error is the storage's (a full disk, a quota, an I/O error), not a
/// place the user may not write to.
pub fn is_storage_failure(e: &std::io::Error) -> bool {
    matches!(e.raw_os_error(), Some(28) | Some(122) | Some(5))
}

impl LockError {
    fn of(root: &Path, e: std::io::Error) -> LockError {
        if is_storage_failure(&e) {
            LockError::Storage(crate::store::StoreError::at(root, format!("cannot write the lock: {e}")))
        } else {
            LockError::Usage(format!("{}: output directory is not writable: {e}", root.display()))
        }
    }
}

/// Which file of `.parts/`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PartsFile {
    /// the spec text the run started with
    SpecToml,
    /// its hash
    SpecHash,
    /// [`shard_text`] of the run
    Shard,
}

/// How `run` opens its output directory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// a new run: the directory must be empty, or hold this very run complete
    Fresh,
    /// `--resume`: continue the parts of this spec and shard
    Resume,
    /// `--force` without `--resume`: replace whatever is there
    Force,
}

/// How a run starts in its directory.
#[derive(Debug)]
pub enum Start {
    /// from nothing (after clearing what `--force` replaces)
    Fresh,
    /// continue the parts
    Resume,
    /// this very run is already complete: nothing to do
    Done(Box<Manifest>),
}

/// What a results directory holds, as far as a run or a merge is concerned.
#[derive(Debug)]
pub enum Found {
    /// does not exist, or holds nothing but a lock (and, for a Slurm set-up, `slurm/`
    /// and `shards/`)
    Nothing,
    /// files that are not gearsweep results
    Foreign,
    /// an unfinished run: `.parts/` with the hash and shard it was started with
    Parts {
        /// the spec hash of the parts ("v1" before hashes were stored)
        hash: String,
        /// the spec text
        text: String,
        /// the shard text, if stored
        shard: Option<String>,
    },
    /// a completed run, shard or merge
    Complete(Box<Manifest>),
    /// gearsweep files that cannot be trusted, and why
    Broken(String),
}

/// The lock that keeps two processes out of one results directory: `.lock` holds the
/// owner's pid and host; removed when dropped.
#[derive(Debug)]
pub struct DirLock {
    path: PathBuf,
    took_over: Option<String>,
}

impl DirLock {
    /// The note to show when a stale lock of a dead process was taken over.
    pub fn took_over(&self) -> Option<&str> {
        self.took_over.as_deref()
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default().trim().to_string()
}

/// `k/n` of a shard, `all` of a whole run: stored in `.parts/shard` and compared on resume.
pub fn shard_text(shard: Option<(u64, u64)>) -> String {
    shard.map_or_else(|| "all".to_string(), |(k, n)| format!("{k}/{n}"))
}

/// A [`shard_text`] as the user writes it: `--shard K/N`, or `no --shard`.
pub fn shard_flag(shard: &str) -> String {
    match shard {
        "all" => "no --shard".into(),
        s => format!("--shard {s}"),
    }
}

/// Removes temporary files (`*.tmp-PID`) that a killed process left in `dir`; called
/// with the directory's lock held, so no live process owns them.
pub fn remove_stale_tmp(dir: &Path) {
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            if e.file_name().to_string_lossy().contains(".tmp-") && e.path().is_file() {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// The figure files `plot` writes into `plots/` (and `archive` packs: figures, their
/// data as CSV, tables as Markdown), and the pages of `report` (`DIR/report.html`, or
/// any `--out` under `plots/`).
pub fn is_figure(name: &str) -> bool {
    [".png", ".svg", ".csv", ".md", ".html"].iter().any(|e| name.len() > e.len() && name.ends_with(e))
}

/// One entry under a results directory's `plots/`, named by its path relative to the
/// directory (`plots/…`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PlotsEntry {
    /// a plain file
    File(String),
    /// a link, a device, a FIFO or a socket
    Other(String),
    /// a folder that cannot be read
    Unreadable(String),
}

/// Every entry under `plots` (the folder `plots/` of a results directory), depth first in
/// name order; folders are descended into, not listed.
pub fn plots_entries(plots: &Path) -> Vec<PlotsEntry> {
    fn walk(dir: &Path, rel: &str, out: &mut Vec<PlotsEntry>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            out.push(PlotsEntry::Unreadable(rel.to_string()));
            return;
        };
        let mut entries: Vec<_> = rd.flatten().collect();
        entries.sort_by_key(|e| e.file_name());
        for e in entries {
            let r = format!("{rel}/{}", e.file_name().to_string_lossy());
            match e.file_type() {
                Ok(ft) if ft.is_dir() => walk(&e.path(), &r, out),
                Ok(ft) if ft.is_file() => out.push(PlotsEntry::File(r)),
                _ => out.push(PlotsEntry::Other(r)),
            }
        }
    }
    let mut out = Vec::new();
    if plots.is_dir() {
        walk(plots, ResultsDir::PLOTS, &mut out);
    }
    out
}
