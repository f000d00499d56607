//! `manifest.json`: what a completed results directory holds, read and written through
//! one serde struct.

use super::StoreError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// A job that panicked: its id and message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PanicRow {
    /// the job that panicked
    pub job_id: u64,
    /// its panic message
    pub message: String,
}

/// The machine a run was made on.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Machine {
    /// host name
    pub hostname: String,
    /// logical cores
    pub cpus: usize,
    /// operating system
    pub os: String,
    /// CPU architecture
    pub arch: String,
}

impl Machine {
    /// This machine.
    pub fn here() -> Self {
        Machine {
            hostname: std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default().trim().to_string(),
            cpus: std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
            os: std::env::consts::OS.into(),
            arch: std::env::consts::ARCH.into(),
        }
    }
}

/// The manifest of a completed run, shard or merge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// the gearsweep version
    pub engine_version: String,
    /// the git commit it was built from
    pub git_commit: String,
    /// the MODEL.md version implemented
    pub model_version: String,
    /// the spec's name
    pub spec_name: String,
    /// SHA-256 of the spec text and plan order
    pub spec_hash: String,
    /// the spec text
    pub spec_toml: String,
    #[serde(default)]
    /// the spec's description
    pub description: Option<String>,
    /// pipeline: I, II or III
    pub system: String,
    /// jobs of the whole plan (a shard holds fewer: see `status_counts`)
    pub jobs: u64,
    /// `K/N` for one shard of a sharded run, `null` for a whole run or a merge
    #[serde(default)]
    pub shard: Option<String>,
    /// jobs per status
    pub status_counts: BTreeMap<String, u64>,
    #[serde(default)]
    /// jobs that panicked, with their messages
    pub panics: Vec<PanicRow>,
    #[serde(default)]
    /// wall time of the run (s); of a merge, the longest of its shards'
    pub wall_time_s: f64,
    #[serde(default)]
    /// worker threads; of a merge, the sum over its shards
    pub threads: usize,
    #[serde(default)]
    /// the machine it ran on
    pub machine: Machine,
    /// the directories a merge read
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub merged_from: Option<Vec<String>>,
    /// the command line that wrote this manifest (`gearsweep run …` or `gearsweep merge …`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub command: Option<String>,
    /// every table file the directory holds, with its size and SHA-256, in table order;
    /// `None` in a manifest written before checksums existed (2026-12-15)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub files: Option<Vec<FileSum>>,
    /// `[refine]`: jobs per level, level 0 first, of the levels planned; a
    /// shard of level k records the counts of levels 0 … k
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub levels: Option<Vec<u64>>,
    /// `[refine]`: the one level a shard ran (`--shard K/N`, with `--level k`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level: Option<u32>,
    /// `--level k --base DIR`: SHA-256 of the base directory's manifest.json
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base: Option<String>,
    /// what `plan`'s calibration, run at the start, expected of the jobs this run ran
    /// (issue 40), beside `wall_time_s`; `None` where the run did not calibrate (a probe
    /// would cost more than 1 % of the run, a `[continue]` spec) and in a merge
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimate: Option<Estimate>,
}

/// `plan`'s estimate of a run, as its manifest records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// the calibrated cost of one job (s)
    pub per_job_s: f64,
    /// the jobs this run ran (every level of a refined run)
    pub jobs: u64,
    /// the threads they were estimated on (one per chain at most)
    pub threads_used: usize,
    /// per_job_s × jobs / threads_used
    pub seconds: f64,
    /// how it was calibrated (the probe, the kernel)
    pub calibration: String,
}

/// One file of a results directory as the manifest records it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileSum {
    /// its path relative to the directory (`runs.parquet`)
    pub path: String,
    /// its size in bytes
    pub bytes: u64,
    /// the SHA-256 of its bytes, in hex
    pub sha256: String,
}

impl FileSum {
    /// The size and SHA-256 of `root/rel`, read in 1 MiB blocks.
    pub fn of(root: &Path, rel: &str) -> Result<FileSum, StoreError> {
        let path = root.join(rel);
        let (bytes, sha256) = sha256_file(&path).map_err(|e| StoreError::at(&path, e))?;
        Ok(FileSum { path: rel.to_string(), bytes, sha256 })
    }
}

/// The size and SHA-256 (hex) of a file, streamed.
pub fn sha256_file(path: &Path) -> std::io::Result<(u64, String)> {
    use sha2::{Digest, Sha256};
    use std::io::Read;
    let mut f = std::fs::File::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut n = 0u64;
    loop {
        let k = f.read(&mut buf)?;
        if k == 0 {
            break;
        }
        h.update(&buf[..k]);
        n += k as u64;
    }
    Ok((n, hex(&h.finalize())))
}

/// Bytes in lower-case hex.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// An argument quoted for a POSIX shell when it needs it.
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// The command line of this process, each argument quoted for a POSIX shell when it
/// needs it, the program as `gearsweep`.
pub fn command_line() -> String {
    std::iter::once("gearsweep".to_string())
        .chain(std::env::args().skip(1).map(|a| shell_quote(&a)))
        .collect::<Vec<_>>()
        .join(" ")
}
impl Manifest {
    /// Its file name in a results directory.
    pub const FILE: &'static str = "manifest.json";
    /// Reads `DIR/manifest.json`: `Ok(None)` if there is none, `Err` with a one-line
    /// reason if it cannot be read or is not a gearsweep manifest.
    pub fn read(dir: &Path) -> Result<Option<Manifest>, String> {
        let p = dir.join(Self::FILE);
        let text = match std::fs::read_to_string(&p) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(format!("{}: cannot read: {e}", p.display())),
        };
        let m: Manifest = serde_json::from_str(&text).map_err(|e| format!("{}: not a gearsweep manifest ({e})", p.display()))?;
        if !is_hash(&m.spec_hash) {
            return Err(format!("{}: spec_hash {:?} is not a SHA-256 hash", p.display(), m.spec_hash));
        }
        Ok(Some(m))
    }

    /// Jobs this directory holds (the sum of the status counts).
    pub fn jobs_here(&self) -> u64 {
        self.status_counts.values().sum()
    }

    /// The manifest as pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a manifest serialises") + "\n"
    }
}

/// A SHA-256 in hex, as the spec hash is written.
pub fn is_hash(s: &str) -> bool {
    s.len() == 64 && s.bytes().all(|b| b.is_ascii_hexdigit())
}

/// The first 12 characters of a hash for messages (all of it if shorter).
pub fn short(h: &str) -> &str {
    h.get(..12).unwrap_or(h)
}

/// `PROVENANCE.md`: who made the tables, from what, where, and how to check them.
pub fn provenance(m: &Manifest, name: &str) -> String {
    let mut s = String::new();
    let counts: Vec<String> = m.status_counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
    s += &format!("# Provenance of `{name}`\n\n");
    if let Some(d) = &m.description {
        s += &format!("{d}\n\n");
    }
    s += "| | |\n|---|---|\n";
    s += &format!("| spec | `{}` (SHA-256 of plan order and text `{}`) |\n", m.spec_name, m.spec_hash);
    s += &format!("| system | {} |\n", m.system);
    s += &format!(
        "| jobs | {}{} |\n",
        m.jobs_here(),
        m.shard.as_deref().map(|k| format!(" (shard {k} of a plan of {})", m.jobs)).unwrap_or_default()
    );
    s += &format!("| status | {} |\n", counts.join(", "));
    s += &format!("| engine | gearsweep {} |\n", m.engine_version);
    s += &format!("| git commit | `{}` |\n", m.git_commit);
    s += &format!("| model | {} |\n", m.model_version);
    s += &format!("| command | `{}` |\n", m.command.as_deref().unwrap_or("(not recorded)"));
    s += &format!("| machine | {} ({} cores, {} {}) |\n", m.machine.hostname, m.machine.cpus, m.machine.os, m.machine.arch);
    s += &format!("| threads | {} |\n", m.threads);
    s += &format!("| wall time | {:.1} s |\n", m.wall_time_s);
    if let Some(from) = &m.merged_from {
        s += &format!("| merged from | {} |\n", from.join(", "));
    }
    s += "\n## Files\n\n| file | bytes | SHA-256 |\n|---|---:|---|\n";
    for f in m.files.iter().flatten() {
        s += &format!("| `{}` | {} | `{}` |\n", f.path, f.bytes, f.sha256);
    }
    s += "\n`manifest.json` is the record these come from; `spec.toml` is its spec text, byte for byte.\n";
    s += "\n## Check and reproduce\n\n```sh\n";
    // the commands as a shell reads them, whatever the folder's name holds
    let (file, spec, again) = (
        shell_quote(&format!("{name}.tar.zst")),
        shell_quote(&format!("{name}/spec.toml")),
        shell_quote(&format!("{name}-again")),
    );
    s += &format!("gearsweep verify {file}            # checksums, then a sample of jobs re-run and compared bit for bit\n");
    s += &format!("tar --zstd -xf {file} && gearsweep run {spec} --out {again}   # the whole study again\n");
    s += "```\n\n";
    s += &format!(
        "`verify --all` re-runs every job. Use the engine at git commit `{}` for bit-identical tables; another version may differ in round-off (`verify --tolerance REL` bounds it).\n\n## Spec\n\n```toml\n{}```\n",
        m.git_commit,
        if m.spec_toml.ends_with('\n') { m.spec_toml.clone() } else { format!("{}\n", m.spec_toml) }
    );
    s
}
