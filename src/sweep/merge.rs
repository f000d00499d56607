//! Compaction and merging: the committed parts of a run into one Parquet file per table
//! in run order, and the completed shards of one run into one results directory, both
//! streaming (one batch per input in memory) through a k-way merge on the run key.

use super::check::{check_dir, CheckError};
use super::plan::Plan;
use super::shard::Units;
use super::tables::{merge_table, status_counts, Verify};
use super::RunError;
use crate::signals::Signals;
use crate::spec::text_hash;
use crate::store::dir::{remove_stale_tmp, Found, ResultsDir};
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
/// manifest comes last.
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool) -> Result<BTreeMap<String, u64>, RunError> {
    let mut manifests: Vec<Manifest> = Vec::new();
    let signals = Signals::register();
    let stop = || signals.raised();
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
        // Every input complete and consistent with its manifest before a row is read.
        let checked = match check_dir(d, &stop) {
            Ok(c) => c,
            Err(CheckError::Usage(m)) => return Err(RunError::Usage(m)),
            Err(CheckError::Interrupted(signal)) => return Err(RunError::Interrupted { signal, done: 0, total: 0 }),
        };
        let m = checked.manifest.clone();
        if m.spec_hash != text_hash(&m.spec_toml) {
            return Err(RunError::Usage(format!(
                "{}: its spec hash does not match its spec under this engine's plan order (written by a gearsweep \
                 from before 2026-12-13, which took grid axes in alphabetical order?); rerun it",
                d.display()
            )));
        }
        if m.files.is_none() {
            return Err(RunError::Usage(format!(
                "{}: manifest.json records no checksums (written by a gearsweep from before 2026-12-15), so its tables cannot be checked before they are merged; rerun it with this gearsweep",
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
    let m0 = manifests[0].clone();
    let spec = crate::spec::Spec::parse(Path::new("manifest.json spec_toml"), &m0.spec_toml)
        .map_err(|e| RunError::Usage(format!("{}: {e}", dirs[0].display())))?;
    let plan = Plan::new(spec, true).map_err(|e| RunError::Usage(e.to_string()))?;
    // [refine] (issue 24): the shards of a level after the grid merge with their base,
    // the merge of the levels before, and the level is planned from the base's rows.
    let level = manifests.iter().filter_map(|m| m.level).max().unwrap_or(0);
    let mut base = None;
    let plan = if level > 0 {
        let bases: Vec<usize> = (0..dirs.len()).filter(|&i| manifests[i].shard.is_none()).collect();
        let [b] = bases[..] else {
            return Err(RunError::Usage(format!(
                "the shards of refinement level {level} merge with their base, the merge of levels 0 … {}: give it once, with all the level's shards",
                level - 1
            )));
        };
        let (p, sha) = super::base::plan_level(&plan, &dirs[b], level, &stop)?;
        for (i, (d, m)) in dirs.iter().zip(&manifests).enumerate() {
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
        base = Some(b);
        p
    } else {
        plan
    };
    // Which shard each input is; together they must be the whole run (or level).
    let mut shards: Vec<Option<(u64, u64)>> = Vec::new();
    for (i, (d, m)) in dirs.iter().zip(&manifests).enumerate() {
        let sh = match &m.shard {
            None => None,
            Some(s) => Some(
                parse_shard_field(s)
                    .ok_or_else(|| RunError::Usage(format!("{}: manifest.json shard {s:?} is not K/N", d.display())))?,
            ),
        };
        let want = if base == Some(i) {
            plan.total() - plan.level_counts()[level as usize]
        } else if sh.is_none() {
            plan.total()
        } else {
            Units::new(&plan, level, sh).jobs(&plan)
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
    let roles: Vec<Role> = shards
        .iter()
        .enumerate()
        .map(|(i, sh)| match sh {
            _ if base == Some(i) => Role::Before(plan.total() - plan.level_counts()[level as usize]),
            None => Role::Before(plan.total()),
            Some(_) => Role::Share(Units::new(&plan, level, *sh)),
        })
        .collect();
    let (dirs_all, dirs) =
        (dirs, &dirs.iter().enumerate().filter(|(i, _)| base != Some(*i)).map(|(_, d)| d.clone()).collect::<Vec<_>>()[..]);
    let shards_all = shards.clone();
    let shards: Vec<Option<(u64, u64)>> = shards.iter().enumerate().filter(|(i, _)| base != Some(*i)).map(|(_, s)| *s).collect();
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
    let (dirs, _shards) = (dirs_all, shards_all);
    // The target: locked, and nothing there that is not ours to replace.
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
    let lock = || target.lock().map_err(RunError::Usage);
    let early_lock = if out.exists() { Some(lock()?) } else { None };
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
    let made = !out.exists();
    std::fs::create_dir_all(out).map_err(|e| RunError::Usage(format!("{}: cannot create: {e}", out.display())))?;
    let r = (|| -> Result<BTreeMap<String, u64>, RunError> {
        let _lock = match early_lock {
            Some(l) => l,
            None => lock()?,
        };
        let staging = target.merge_staging();
        let stage = staging.path();
        if stage.exists() {
            std::fs::remove_dir_all(stage).map_err(|e| StoreError::at(stage, e))?;
        }
        remove_stale_tmp(out);
        std::fs::create_dir_all(stage).map_err(|e| StoreError::at(stage, e))?;
        let r = merge_into(dirs, stage, &plan, &roles, &|| signals.raised());
        let r = r.and_then(|written| {
            // From here the old results go: manifest first (so a crash leaves no claim of
            // completeness), then every table from before, then the new ones move in.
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
        r?;
        let mut counts = BTreeMap::new();
        if target.runs().exists() {
            status_counts(&target.runs(), &mut counts)?;
        }
        let mut m = m0;
        m.shard = None;
        m.jobs = plan.total();
        m.levels = plan.spec.refine.as_ref().map(|_| plan.levels_done());
        m.level = None;
        m.base = None;
        m.status_counts = counts.clone();
        m.panics = manifests.iter().flat_map(|m| m.panics.clone()).collect();
        m.panics.sort_by_key(|p| p.job_id);
        m.merged_from = Some(dirs.iter().map(|d| d.display().to_string()).collect());
        // The shards ran side by side: the run took the longest of them, on all their threads.
        m.wall_time_s = manifests.iter().map(|m| m.wall_time_s).fold(0.0, f64::max);
        m.threads = manifests.iter().map(|m| m.threads).sum();
        m.command = Some(crate::store::manifest::command_line());
        m.files = Some(target.table_sums()?);
        write_text(&target.manifest(), &m.to_json())?;
        Ok(counts)
    })();
    if r.is_err() && made {
        // a directory this merge made holds nothing else: nothing half-written stays
        let _ = std::fs::remove_dir_all(out);
    }
    r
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
