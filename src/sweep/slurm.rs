//! Sweeps as Slurm job arrays: one array task per shard (`gearsweep run --shard K/N
//! --resume` into `DIR/shards/K`), then a merge job that depends on the array
//! (`afterok`) and writes the same tables into `DIR` that an unsharded run would.
//! Resubmitting reruns only the shards without a completed manifest; each resumes from
//! its parts. We write scripts for the user's own Slurm and never schedule anything.

use super::plan::Plan;
use crate::store::dir::ResultsDir;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Settings of the generated scripts.
#[derive(Debug, Clone)]
pub struct SlurmOptions {
    /// number of array tasks (shards)
    pub shards: u64,
    /// #SBATCH --partition
    pub partition: Option<String>,
    /// #SBATCH --time
    pub time: Option<String>,
    /// #SBATCH --cpus-per-task (the threads of each shard)
    pub cpus_per_task: u32,
    /// #SBATCH --mem
    pub mem: Option<String>,
    /// the results directory
    pub out: PathBuf,
    /// submit with sbatch (else only write the scripts)
    pub submit: bool,
    /// allow more than 10^7 jobs (each task's run gets `--force` too)
    pub force: bool,
}

/// State of one shard directory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShardState {
    /// its manifest is written
    Complete,
    /// started but not finished
    Partial,
    /// not started
    Missing,
}

impl ShardState {
    /// The word `inspect` prints.
    pub fn as_str(self) -> &'static str {
        match self {
            ShardState::Complete => "complete",
            ShardState::Partial => "partial",
            ShardState::Missing => "missing",
        }
    }
}

/// Complete (manifest written), partial (parts or files but no manifest) or missing.
pub fn shard_state(out: &Path, k: u64) -> ShardState {
    let d = ResultsDir::new(out).shard(k);
    if d.is_complete() {
        ShardState::Complete
    } else if d.path().exists() {
        ShardState::Partial
    } else {
        ShardState::Missing
    }
}

/// The number of shards a Slurm directory was set up for (from `slurm/shards`).
pub fn shard_count(out: &Path) -> Option<u64> {
    ResultsDir::new(out).shard_count()
}

fn check_time(t: &str) -> bool {
    let parts: Vec<&str> = t.split(['-', ':']).collect();
    !parts.is_empty() && parts.len() <= 4 && parts.iter().all(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_digit()))
}

/// A Slurm partition list: letters, digits and `_ . -`, comma-separated.
fn check_partition(p: &str) -> bool {
    !p.is_empty() && p.chars().all(|c| c.is_ascii_alphanumeric() || "_.-,".contains(c))
}

/// Slurm's memory size: a whole number with an optional K, M, G or T.
fn check_mem(m: &str) -> bool {
    let digits = m.trim_end_matches(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't']);
    !digits.is_empty() && digits.len() + 1 >= m.len() && digits.chars().all(|c| c.is_ascii_digit())
}

/// The spec name as a Slurm job name: anything but letters, digits and `_ . + -`
/// becomes `_`, so a name can never write a line into a script.
fn job_name(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || "_.+-".contains(c) { c } else { '_' }).collect()
}

fn sh_quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', "'\\''"))
}

/// What `write_scripts` produced and, with `--submit`, the job ids.
#[derive(Debug, Clone)]
pub struct SlurmSetup {
    /// the job array script
    pub array_script: PathBuf,
    /// the merge job script
    pub merge_script: PathBuf,
    /// shards not yet complete (the array covers these)
    pub pending_shards: Vec<u64>,
    /// the array's Slurm job id, once submitted
    pub array_job: Option<String>,
    /// the merge job's Slurm job id, once submitted
    pub merge_job: Option<String>,
    /// `[refine]`: the array and merge scripts of levels 1 … K, with their job ids once
    /// submitted
    pub levels: Vec<LevelJobs>,
}

/// The Slurm jobs of one refinement level after the grid.
#[derive(Debug, Clone)]
pub struct LevelJobs {
    /// the level, ≥ 1
    pub level: u32,
    /// its job array script: shard K of the level, planned from the previous merge
    pub array_script: PathBuf,
    /// its merge script: the previous merge and the level's shards
    pub merge_script: PathBuf,
    /// the array's job id, once submitted
    pub array_job: Option<String>,
    /// the merge's job id, once submitted
    pub merge_job: Option<String>,
}

/// `DIR/slurm/level-L/`: level L's shards (`shards/K`) and, below the last level, the
/// merge of levels 0 … L (`merged/`) that level L+1 is planned from.
pub fn level_dir(out: &Path, level: u32) -> PathBuf {
    ResultsDir::new(out).slurm_level(level).path().to_path_buf()
}

/// Validates the options, writes `DIR/slurm/{array,merge}.sbatch` for the shards not
/// yet complete (and, with `[refine]`, each level's pair under `slurm/level-L/`), and
/// submits them with `--submit`.
pub fn setup(plan: &Plan, opts: &SlurmOptions) -> Result<SlurmSetup, String> {
    let n = opts.shards;
    check_options(plan, opts)?;
    let (out, spec_copy) = prepare_dir(plan, opts)?;
    let dir = ResultsDir::new(&out);
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate the gearsweep binary: {e}"))?;
    let scripts = Scripts::new(plan, opts, &dir, &exe, &spec_copy);
    let pending: Vec<u64> = (0..n).filter(|&k| shard_state(&out, k) != ShardState::Complete).collect();
    let levels = plan.spec.refine.as_ref().map_or(0, |r| r.levels);
    // [refine]: each level's merge writes slurm/level-L/merged, the last one DIR
    let merged = |l: u32| if l == levels { out.clone() } else { level_dir(&out, l).join("merged") };
    let tasks =
        if pending.is_empty() { "0".to_string() } else { pending.iter().map(|k| k.to_string()).collect::<Vec<_>>().join(",") };
    let shards: Vec<String> = (0..n).map(|k| sh_quote(dir.shard(k).path())).collect();
    let array_script = dir.array_script();
    let merge_script = dir.merge_script();
    write_script(&array_script, &scripts.array(0, &tasks, None, &dir.shards()))?;
    write_script(&merge_script, &scripts.merge(0, &shards.join(" "), &merged(0)))?;
    let mut s =
        SlurmSetup { array_script, merge_script, pending_shards: pending, array_job: None, merge_job: None, levels: Vec::new() };
    // Levels 1 … K: an array planned from the previous merge, then its merge.
    for l in 1..=levels {
        let ld = level_dir(&out, l);
        std::fs::create_dir_all(&ld).map_err(|e| format!("{}: cannot create: {e}", ld.display()))?;
        let base = sh_quote(&merged(l - 1));
        let level_shards = ld.join(ResultsDir::SHARDS);
        let inputs: Vec<String> =
            std::iter::once(base.clone()).chain((0..n).map(|k| sh_quote(&level_shards.join(k.to_string())))).collect();
        let (a, m) = (ld.join("array.sbatch"), ld.join("merge.sbatch"));
        write_script(&a, &scripts.array(l, &format!("0-{}", n - 1), Some(&base), &level_shards))?;
        write_script(&m, &scripts.merge(l, &inputs.join(" "), &merged(l)))?;
        s.levels.push(LevelJobs { level: l, array_script: a, merge_script: m, array_job: None, merge_job: None });
    }
    if opts.submit {
        submit(&mut s)?;
    }
    Ok(s)
}

/// The options, before anything is created.
fn check_options(plan: &Plan, opts: &SlurmOptions) -> Result<(), String> {
    let n = opts.shards;
    if n == 0 || n > plan.chain_count().max(1) {
        return Err(format!("--shards {n}: must lie in [1, {}] (the number of independent jobs or chains)", plan.chain_count()));
    }
    if opts.cpus_per_task == 0 {
        return Err("--cpus-per-task 0: need at least 1".into());
    }
    if let Some(t) = &opts.time {
        if !check_time(t) {
            return Err(format!("--time {}: expected Slurm's [D-]HH:MM:SS, e.g. 08:00:00", t.escape_debug()));
        }
    }
    if let Some(p) = &opts.partition {
        if !check_partition(p) {
            return Err(format!(
                "--partition {:?}: a partition name has letters, digits and _ . - only (several: comma-separated)",
                p.escape_debug().to_string()
            ));
        }
    }
    if let Some(m) = &opts.mem {
        if !check_mem(m) {
            return Err(format!(
                "--mem {:?}: expected a size such as 2G, 500M or 4096 (megabytes)",
                m.escape_debug().to_string()
            ));
        }
    }
    // The full path goes into #SBATCH lines: checked before anything is created.
    let out_text = std::path::absolute(&opts.out).unwrap_or_else(|_| opts.out.clone()).display().to_string();
    if out_text.chars().any(|c| c.is_control() || c.is_whitespace()) {
        return Err(format!(
            "--out {:?}: a Slurm output path must not contain spaces or control characters (it goes into #SBATCH lines)",
            out_text.escape_debug().to_string()
        ));
    }
    if let Some(prev) = shard_count(&opts.out) {
        if prev != n {
            return Err(format!(
                "{}: set up for {prev} shards, not {n}; keep --shards {prev} or choose another --out",
                opts.out.display()
            ));
        }
    }
    Ok(())
}

/// Makes `DIR/slurm/logs/`, copies the spec the shards run (so later edits of the
/// original cannot mix runs) and records the shard count: the directory's full path and
/// the copy.
fn prepare_dir(plan: &Plan, opts: &SlurmOptions) -> Result<(PathBuf, PathBuf), String> {
    let slurm = ResultsDir::new(&opts.out).slurm_logs();
    std::fs::create_dir_all(&slurm).map_err(|e| format!("{}: cannot create: {e}", slurm.display()))?;
    let out = std::fs::canonicalize(&opts.out).map_err(|e| format!("{}: {e}", opts.out.display()))?;
    if out.display().to_string().chars().any(|c| c.is_control() || c.is_whitespace()) {
        return Err(format!(
            "--out {}: its full path {:?} contains spaces or control characters, which cannot go into #SBATCH lines",
            opts.out.display(),
            out.display().to_string().escape_debug().to_string()
        ));
    }
    let dir = ResultsDir::new(&out);
    let spec_copy = dir.slurm_spec();
    if spec_copy.exists() {
        let old = std::fs::read_to_string(&spec_copy).unwrap_or_default();
        if crate::spec::text_hash(&old) != plan.spec.hash {
            return Err(format!("{}: set up for a different spec; choose another --out", opts.out.display()));
        }
    } else {
        std::fs::write(&spec_copy, &plan.spec.text).map_err(|e| format!("{}: {e}", spec_copy.display()))?;
    }
    std::fs::write(dir.shard_count_file(), format!("{}\n", opts.shards)).map_err(|e| e.to_string())?;
    Ok((out, spec_copy))
}

fn write_script(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

/// What every script of one set-up shares, and the two it renders: a job array and a merge.
struct Scripts {
    head: String,
    name: String,
    cpus: u32,
    logs: String,
    exe: String,
    spec: String,
    shards: u64,
    force: &'static str,
}

impl Scripts {
    fn new(plan: &Plan, opts: &SlurmOptions, dir: &ResultsDir, exe: &Path, spec_copy: &Path) -> Scripts {
        let mut head = String::from("#!/bin/bash\n");
        if let Some(p) = &opts.partition {
            head += &format!("#SBATCH --partition={p}\n");
        }
        if let Some(t) = &opts.time {
            head += &format!("#SBATCH --time={t}\n");
        }
        if let Some(m) = &opts.mem {
            head += &format!("#SBATCH --mem={m}\n");
        }
        Scripts {
            head,
            name: job_name(&plan.spec.name),
            cpus: opts.cpus_per_task,
            logs: dir.slurm_logs().display().to_string(),
            exe: sh_quote(exe),
            spec: sh_quote(spec_copy),
            shards: opts.shards,
            force: if opts.force { " --force" } else { "" },
        }
    }

    /// The array of level `level` (0: the grid) over `tasks`, each task a shard under
    /// `shards/`; a level after the grid is planned from `base`.
    fn array(&self, level: u32, tasks: &str, base: Option<&str>, shards: &Path) -> String {
        let Scripts { head, name, cpus, logs, exe, spec, shards: n, force } = self;
        let (suffix, log, comment, from) = match base {
            None => (
                String::new(),
                "shard-%a".to_string(),
                "Each task runs one shard into its own directory and resumes from its parts.".to_string(),
                String::new(),
            ),
            Some(base) => (
                format!("-L{level}"),
                format!("level-{level}-shard-%a"),
                format!(
                    "Refinement level {level}: each task plans the level from the merge of levels 0 … {} and runs its share.",
                    level - 1
                ),
                format!(" --level {level} --base {base}"),
            ),
        };
        format!(
            "{head}#SBATCH --job-name=gearsweep-{name}{suffix}\n#SBATCH --array={tasks}\n#SBATCH --cpus-per-task={cpus}\n#SBATCH --output={logs}/{log}.out\n\
             set -euo pipefail\n\
             # {comment}\n\
             exec {exe} run {spec} --shard \"$SLURM_ARRAY_TASK_ID/{n}\"{from} --out {shards}/\"$SLURM_ARRAY_TASK_ID\" \\\n    --threads \"${{SLURM_CPUS_PER_TASK:-1}}\" --resume --quiet{force}\n",
            shards = sh_quote(shards),
        )
    }

    /// The merge of level `level` of `inputs` (quoted, space-separated) into `out`.
    fn merge(&self, level: u32, inputs: &str, out: &Path) -> String {
        let Scripts { head, name, logs, exe, .. } = self;
        let (suffix, log, comment) = if level == 0 {
            (
                "-merge".to_string(),
                "merge".to_string(),
                "Runs after every array task succeeded (afterok); the same tables as an unsharded run.".to_string(),
            )
        } else {
            (
                format!("-L{level}-merge"),
                format!("level-{level}-merge"),
                format!(
                    "Levels 0 … {} and level {level}'s shards, after every task of the level succeeded (afterok).",
                    level - 1
                ),
            )
        };
        format!(
            "{head}#SBATCH --job-name=gearsweep-{name}{suffix}\n#SBATCH --cpus-per-task=1\n#SBATCH --output={logs}/{log}.out\n\
             set -euo pipefail\n\
             # {comment}\n\
             exec {exe} merge {inputs} --out {out}\n",
            out = sh_quote(out),
        )
    }
}

/// `--submit`: the array, its merge after it (`afterok`), then each level's array and
/// merge after the merge before.
fn submit(s: &mut SlurmSetup) -> Result<(), String> {
    let mut dep = None;
    if !s.pending_shards.is_empty() {
        let id = sbatch(&[], &s.array_script)?;
        dep = Some(format!("--dependency=afterok:{id}"));
        s.array_job = Some(id);
    }
    let args: Vec<&str> = dep.iter().map(|d| d.as_str()).collect();
    let mut last = sbatch(&args, &s.merge_script)?;
    s.merge_job = Some(last.clone());
    for l in &mut s.levels {
        let a = sbatch(&[&format!("--dependency=afterok:{last}")], &l.array_script)?;
        last = sbatch(&[&format!("--dependency=afterok:{a}")], &l.merge_script)?;
        l.array_job = Some(a);
        l.merge_job = Some(last.clone());
    }
    Ok(())
}

fn sbatch(args: &[&str], script: &Path) -> Result<String, String> {
    let o = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .arg(script)
        .output()
        .map_err(|e| format!("cannot run sbatch: {e} (is Slurm installed and SLURM_CONF set?)"))?;
    if !o.status.success() {
        return Err(format!("sbatch {} failed: {}", script.display(), String::from_utf8_lossy(&o.stderr).trim()));
    }
    let id = String::from_utf8_lossy(&o.stdout).trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() {
        return Err(format!("sbatch {} printed no job id", script.display()));
    }
    Ok(id)
}
