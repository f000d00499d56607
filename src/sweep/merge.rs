//! `gearsweep merge`: the completed shards of one run (or a refinement level's shards and
//! their base) into one results directory, streaming (one batch per input in memory)
//! through the k-way merge on the run key of `tables`.

use super::check::{check_dir, CheckError};
use super::plan::Plan;
use super::shard::Units;
use super::tables::{merge_table, status_counts, Verify};
use super::RunError;
use crate::signals::Signals;
use crate::spec::text_hash;
use crate::store::dir::{remove_stale_tmp, DirLock, Found, ResultsDir};
use crate::store::manifest::Manifest;
use crate::store::rows::{DERIVED, TABLES};
use crate::store::{write_text, StoreError};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::check::parse_shard_field;

/// Merges the completed shard directories of one run (all N of them, or one whole run)
/// into `out`. `out` must hold nothing (or the Slurm layout, or an earlier merge of the
/// same spec) unless `force`; it is locked, the tables are written under `out/.merge/`
/// and moved into place once all are complete, tables from before are removed, and the
/// manifest comes last. The steps: check every input, plan the level being merged, give
/// each input its role (the shards must cover the run), check the target, then stage,
/// swap and write the manifest.
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool) -> Result<BTreeMap<String, u64>, RunError> {
    let signals = Signals::register();
    let stop = || signals.raised();
    let manifests = check_inputs(dirs, &stop)?;
    let spec = crate::spec::Spec::parse(Path::new("manifest.json spec_toml"), &manifests[0].spec_toml)
        .map_err(|e| RunError::Usage(format!("{}: {e}", dirs[0].display())))?;
    let plan = Plan::new(spec, true).map_err(|e| RunError::Usage(e.to_string()))?;
    let (plan, level, base) = level_plan(dirs, &manifests, plan, &stop)?;
    let roles = input_roles(dirs, &manifests, &plan, level, base)?;
    let early_lock = check_target(dirs, out, &plan, force)?;
    let made = !out.exists();
    std::fs::create_dir_all(out).map_err(|e| {
        if crate::store::dir::is_storage_failure(&e) {
            RunError::Store(StoreError::at(out, format!("cannot create: {e}")))
        } else {
            RunError::Usage(format!("{}: cannot create: {e}", out.display()))
        }
    })?;
    let target = ResultsDir::new(out);
    let r = (|| -> Result<BTreeMap<String, u64>, RunError> {
        let _lock = match early_lock {
            Some(l) => l,
            None => target.lock()?,
        };
        stage_and_swap(dirs, &target, &plan, &roles, &stop)?;
        let mut counts = BTreeMap::new();
        if target.runs().exists() {
            status_counts(&target.runs(), &mut counts)?;
        }
        let m = merged_manifest(&manifests, dirs, &target, &plan, &counts)?;
        write_text(&target.manifest(), &m.to_json())?;
        Ok(counts)
    })();
    if r.is_err() && made {
        // a directory this merge made holds nothing else: nothing half-written stays
        let _ = std::fs::remove_dir_all(out);
    }
    r
}

/// Every input complete, consistent with its manifest, and of one spec, before a row is
/// read: their manifests, in the order given.
fn check_inputs(dirs: &[PathBuf], stop: &dyn Fn() -> Option<i32>) -> Result<Vec<Manifest>, RunError> {
    let mut manifests: Vec<Manifest> = Vec::new();
    for d in dirs {
        if ResultsDir::new(d).parts().exists() {
            return Err(RunError::Usage(format!(
                "{}: an unfinished run (parts in .parts/); finish it with gearsweep run SPEC --out {} --resume first",
                d.display(),
                d.display()
            )));
        }
        if !d.join(Manifest::FILE).is_file() && d.is_dir() {
            return Err(RunError::Usage(format!("{}: no manifest.json; is it a completed results directory?", d.display())));
        }
        let checked = match check_dir(d, stop) {
            Ok(c) => c,
            Err(CheckError::Usage(m)) => return Err(RunError::Usage(m)),
            Err(CheckError::Interrupted(signal)) => return Err(RunError::Interrupted { signal, done: 0, total: 0 }),
        };
        let m = checked.manifest.clone();
        if m.spec_hash != text_hash(&m.spec_toml) {
            return Err(RunError::Usage(format!(
                "{}: its spec hash does not match its spec under this engine's plan order (an older gearsweep took grid axes in alphabetical order); rerun it with this gearsweep",
                d.display()
            )));
        }
        if !checked.problems.is_empty() {
            return Err(RunError::Damaged(checked.refusal(d, "nothing was merged")));
        }
        if let Some(m0) = manifests.first() {
            if m0.spec_hash != m.spec_hash {
                return Err(RunError::Usage(format!("{}: results of a different spec than {}", d.display(), dirs[0].display())));
            }
        }
        manifests.push(m);
    }
    Ok(manifests)
}

/// With `[refine]`, the shards of a level after the grid merge with their base (the
/// merge of the levels before), and the level is planned from the base's rows: the plan,
/// the level merged (0: the grid) and which input is the base.
fn level_plan(
    dirs: &[PathBuf],
    manifests: &[Manifest],
    plan: Plan,
    stop: &dyn Fn() -> Option<i32>,
) -> Result<(Plan, u32, Option<usize>), RunError> {
    let level = manifests.iter().filter_map(|m| m.level).max().unwrap_or(0);
    if level == 0 {
        return Ok((plan, 0, None));
    }
    let bases: Vec<usize> = (0..dirs.len()).filter(|&i| manifests[i].shard.is_none()).collect();
    let [b] = bases[..] else {
        return Err(RunError::Usage(format!(
            "the shards of refinement level {level} merge with their base, the merge of levels 0 … {}: give it once, with all the level's shards",
            level - 1
        )));
    };
    let (p, sha) = super::base::plan_level(&plan, &dirs[b], level, true, stop)?;
    for (i, (d, m)) in dirs.iter().zip(manifests).enumerate() {
        if i == b {
            continue;
        }
        if m.level != Some(level) {
            return Err(RunError::Usage(format!(
                "{}: a shard of level {}, not {level}: merge the base with the shards of one level",
                d.display(),
                m.level.unwrap_or(0)
            )));
        }
        if m.base.as_deref() != Some(sha.as_str()) {
            return Err(RunError::Usage(format!(
                "{}: ran level {level} from another base than {} (its manifest records another base manifest); rerun it with --base {}",
                d.display(),
                dirs[b].display(),
                dirs[b].display()
            )));
        }
    }
    Ok((p, level, Some(b)))
}

/// Which shard each input is and what it may hold: each must hold all of its share, and
/// the inputs but the base must be the whole run (or level) once.
fn input_roles(
    dirs: &[PathBuf],
    manifests: &[Manifest],
    plan: &Plan,
    level: u32,
    base: Option<usize>,
) -> Result<Vec<Role>, RunError> {
    let before_level = plan.total() - plan.level_counts()[level as usize];
    let mut shards: Vec<Option<(u64, u64)>> = Vec::new();
    for (i, (d, m)) in dirs.iter().zip(manifests).enumerate() {
        let sh = match &m.shard {
            None => None,
            Some(s) => Some(
                parse_shard_field(s)
                    .ok_or_else(|| RunError::Usage(format!("{}: manifest.json shard {s:?} is not K/N", d.display())))?,
            ),
        };
        let want = if base == Some(i) {
            before_level
        } else if sh.is_none() {
            plan.total()
        } else {
            Units::new(plan, level, sh).jobs(plan)
        };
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
    let others: Vec<(&PathBuf, Option<(u64, u64)>)> =
        dirs.iter().zip(&shards).enumerate().filter(|(i, _)| base != Some(*i)).map(|(_, (d, s))| (d, *s)).collect();
    check_coverage(&others)?;
    Ok(shards
        .iter()
        .enumerate()
        .map(|(i, sh)| match sh {
            _ if base == Some(i) => Role::Before(before_level),
            None => Role::Before(plan.total()),
            Some(_) => Role::Share(Units::new(plan, level, *sh)),
        })
        .collect())
}

/// The inputs (but a level's base) are one whole run, or every shard K/N of one run once.
fn check_coverage(inputs: &[(&PathBuf, Option<(u64, u64)>)]) -> Result<(), RunError> {
    let Some((_, n)) = inputs.iter().find_map(|(_, s)| *s) else {
        if inputs.len() > 1 {
            return Err(RunError::Usage(format!(
                "{} and {} are both whole runs of one spec: every job would appear twice; merge the shard directories of one run",
                inputs[0].0.display(),
                inputs[1].0.display()
            )));
        }
        return Ok(());
    };
    let mut have = vec![None::<&PathBuf>; n as usize];
    for (d, s) in inputs {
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
                    inputs[0].0.display()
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
            inputs.len()
        )));
    }
    Ok(())
}

/// The target is no input, lies in none, and holds nothing that is not ours to replace
/// (unless `force`); an existing one is locked now.
fn check_target(dirs: &[PathBuf], out: &Path, plan: &Plan, force: bool) -> Result<Option<DirLock>, RunError> {
    for d in dirs {
        if same_dir(d, out) {
            return Err(RunError::Usage(format!("{}: is also an input; merge into another --out", out.display())));
        }
        if lies_inside(out, d) {
            return Err(RunError::Usage(format!(
                "--out {}: lies inside the input {}; merge into a directory outside every input (--force never replaces an input)",
                out.display(),
                d.display()
            )));
        }
    }
    let target = ResultsDir::new(out);
    let early_lock = if out.exists() { Some(target.lock()?) } else { None };
    match target.find(true) {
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
    Ok(early_lock)
}

/// Writes the merged tables under `.merge/`, then replaces the old results: manifest
/// first (so a crash leaves no claim of completeness), then every table from before,
/// then the new ones move in.
fn stage_and_swap(
    dirs: &[PathBuf],
    target: &ResultsDir,
    plan: &Plan,
    roles: &[Role],
    stop: &dyn Fn() -> Option<i32>,
) -> Result<(), RunError> {
    let staging = target.merge_staging();
    let stage = staging.path();
    if stage.exists() {
        std::fs::remove_dir_all(stage).map_err(|e| StoreError::at(stage, e))?;
    }
    remove_stale_tmp(target.path());
    std::fs::create_dir_all(stage).map_err(|e| StoreError::at(stage, e))?;
    let r = merge_into(dirs, stage, plan, roles, stop).and_then(|written| {
        let m = target.manifest();
        if m.exists() {
            std::fs::remove_file(&m).map_err(|e| StoreError::at(&m, e))?;
        }
        if let Some(p) = Some(target.parts()).filter(|p| p.exists()) {
            std::fs::remove_dir_all(&p).map_err(|e| StoreError::at(&p, e))?;
        }
        target.remove_tables()?;
        for t in &written {
            std::fs::rename(staging.table(t), target.table(t)).map_err(|e| StoreError::at(&target.table(t), e))?;
        }
        Ok(())
    });
    let _ = std::fs::remove_dir_all(stage);
    r
}

/// The merged run's manifest: the first input's, made whole.
fn merged_manifest(
    manifests: &[Manifest],
    dirs: &[PathBuf],
    target: &ResultsDir,
    plan: &Plan,
    counts: &BTreeMap<String, u64>,
) -> Result<Manifest, RunError> {
    let mut m = manifests[0].clone();
    m.shard = None;
    m.jobs = plan.total();
    m.levels = plan.spec.refine.as_ref().map(|_| plan.levels_done());
    m.level = None;
    m.base = None;
    // each shard's manifest holds its own estimate; the merge ran no jobs
    m.estimate = None;
    m.status_counts = counts.clone();
    m.panics = manifests.iter().flat_map(|m| m.panics.clone()).collect();
    m.panics.sort_by_key(|p| p.job_id);
    m.merged_from = Some(dirs.iter().map(|d| d.display().to_string()).collect());
    // The shards ran side by side: the run took the longest of them, on all their threads.
    m.wall_time_s = manifests.iter().map(|m| m.wall_time_s).fold(0.0, f64::max);
    m.threads = manifests.iter().map(|m| m.threads).sum();
    m.command = Some(crate::store::manifest::command_line());
    m.files = Some(target.table_sums()?);
    Ok(m)
}

/// Whether `inner` lies strictly inside the existing directory `outer` (through its
/// nearest existing ancestor, so a directory not made yet is placed correctly).
fn lies_inside(inner: &Path, outer: &Path) -> bool {
    let Ok(o) = std::fs::canonicalize(outer) else { return false };
    let abs = if inner.is_absolute() { inner.to_path_buf() } else { std::env::current_dir().unwrap_or_default().join(inner) };
    let mut rest: Vec<std::ffi::OsString> = Vec::new();
    let mut cur = abs.as_path();
    loop {
        if let Ok(c) = std::fs::canonicalize(cur) {
            let full = rest.iter().rev().fold(c, |p, r| p.join(r));
            return full != o && full.starts_with(&o);
        }
        match (cur.file_name(), cur.parent()) {
            (Some(n), Some(p)) => {
                rest.push(n.to_os_string());
                cur = p;
            }
            _ => return false,
        }
    }
}

/// Whether two paths name one directory (both must exist to be compared).
fn same_dir(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// What one input of a merge may hold.
#[derive(Debug, Clone, Copy)]
enum Role {
    /// a whole run, or the base of a level: the jobs below this id
    Before(u64),
    /// one shard's share of a level
    Share(Units),
}

/// Writes the merged tables into `stage`; returns the tables written.
fn merge_into(
    dirs: &[PathBuf],
    stage: &Path,
    plan: &Plan,
    roles: &[Role],
    stop: &dyn Fn() -> Option<i32>,
) -> Result<Vec<&'static str>, RunError> {
    let meta = super::metadata(&plan.spec);
    let mut written = Vec::new();
    for t in TABLES {
        // the input index of each file, for the runs check
        let inputs: Vec<(usize, PathBuf)> =
            dirs.iter().enumerate().map(|(i, d)| (i, ResultsDir::new(d).table(t))).filter(|(_, p)| p.exists()).collect();
        if inputs.is_empty() {
            continue;
        }
        let paths: Vec<PathBuf> = inputs.iter().map(|(_, p)| p.clone()).collect();
        let mut m = meta.clone();
        m.push(("table".into(), t.into()));
        let in_own_shard = |src: usize, id: u64| -> Result<(), RunError> {
            let (i, p) = &inputs[src];
            if id >= plan.total() {
                return Err(RunError::Usage(format!(
                    "{}: job {id} is not a job of the spec ({} jobs)",
                    p.display(),
                    plan.total()
                )));
            }
            match roles[*i] {
                Role::Share(u) if !u.contains(plan, id) => {
                    Err(RunError::Usage(format!("{}: holds job {id}, which is not in its shard", p.display())))
                }
                Role::Before(limit) if id >= limit => {
                    Err(RunError::Usage(format!("{}: holds job {id}, which belongs to the level being merged", p.display())))
                }
                _ => Ok(()),
            }
        };
        let verify: Option<Verify> = (t == "runs").then_some(&in_own_shard as Verify);
        let staged = ResultsDir::new(stage).table(t);
        merge_table(&paths, &staged, &m, &|id| plan.run_key(id), verify, stop)?;
        if staged.exists() {
            written.push(t);
        }
    }
    // the basin labels compare the jobs of every shard
    super::basin::label_runs(plan, &ResultsDir::new(stage))?;
    // the transitions run along lines that cross the shards
    super::bifurcations::write(&plan.spec, &ResultsDir::new(stage), &meta)?;
    if ResultsDir::new(stage).table(DERIVED).exists() {
        written.push(DERIVED);
    }
    Ok(written)
}
