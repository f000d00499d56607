//! A run's `.parts/`: the part files a running sweep flushes its rows into, the scan
//! that finds which jobs are done when a run resumes or completes, and the groups in
//! which compaction reads the parts back in run order.

use super::plan::Plan;
use super::{Report, RunError};
use crate::job::branch::JobBranch;
use crate::job::curve::JobCurve;
use crate::job::Left;
use crate::store::dir::{shard_flag, ResultsDir};
use crate::store::manifest::short;
use crate::store::rows::TableRows;
use crate::store::{job_ids, read_parquet, write_parquet, StoreError};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};

/// A part's number and the first and last run key of its jobs.
pub(super) type PartRange = (u64, (u64, u64), (u64, u64));

/// What the committed parts of a run hold.
pub(super) struct Scan {
    pub(super) done: HashSet<u64>,
    pub(super) next_seq: u64,
    /// (part number, first and last run key of its jobs), in part order
    pub(super) ranges: Vec<PartRange>,
}

/// Reads the committed parts under `parts`: the ids of their jobs, the next part number
/// and each part's key range. Every file of every part is read in full and must carry
/// `hash`; a part with an unreadable file is dropped (its jobs run again) with a note
/// naming it; a part without its runs file (an interrupted flush) is removed.
pub(super) fn scan_parts(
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
pub(super) fn compaction_groups(mut ranges: Vec<PartRange>) -> Vec<Vec<u64>> {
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

/// Writes the rows held as the next part (runs last) and starts an empty set.
pub(super) fn flush(dir: &ResultsDir, seq: &mut u64, rows: &mut TableRows, meta: &[(String, String)]) -> Result<(), StoreError> {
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

/// The runs tables of the committed parts under `parts` numbered `from` or later, part
/// by part (refinement plans its next level from them).
pub(super) fn runs_batches(
    parts: &Path,
    from: u64,
) -> Result<impl Iterator<Item = Result<arrow_array::RecordBatch, StoreError>>, StoreError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(parts)
        .map_err(|e| StoreError::at(parts, e))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            let n = p.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
            let seq = n.strip_prefix("part-").and_then(|r| r.strip_suffix("-runs.parquet")).and_then(|s| s.parse::<u64>().ok());
            seq.is_some_and(|s| s >= from)
        })
        .collect();
    files.sort();
    Ok(files.into_iter().map(|f| read_parquet(&f).map(|(b, _)| b)))
}

/// Writes the checkpoint of job `id`'s branches and curves so far
/// (`.parts/continue-ID-branches.parquet`, then `…-curves.parquet`, each atomically),
/// replacing the one before. The curves come only once every branch is whole, so a stop
/// between the two files leaves whole branches and the curves of the checkpoint before.
pub(super) fn write_checkpoint(dir: &ResultsDir, id: u64, left: &Left, meta: &[(String, String)]) -> Result<(), StoreError> {
    let [branches, curves] = TableRows::left_only(id, left).map_err(|e| StoreError::at(&dir.checkpoint(id, "branches"), e))?;
    write_parquet(&dir.checkpoint(id, "branches"), &branches, meta)?;
    write_parquet(&dir.checkpoint(id, "curves"), &curves, meta)
}

/// The last checkpoints of the `[continue]` jobs of `plan` not in `done`: each job's
/// branches as its interrupted run left them, read through the `branches` schema. A
/// checkpoint that cannot be read, or that another spec wrote, is dropped with a note
/// (its job follows its branches from their starts again).
pub(super) fn checkpoints(
    dir: &ResultsDir,
    plan: &Plan,
    done: &HashSet<u64>,
    report: &dyn Report,
) -> Result<HashMap<u64, Left>, RunError> {
    let mut out = HashMap::new();
    if plan.spec.continuation.is_none() {
        return Ok(out);
    }
    let parts = dir.parts();
    let entries: Vec<_> = std::fs::read_dir(&parts).map_err(|e| StoreError::at(&parts, e))?.flatten().collect();
    for e in entries {
        let name = e.file_name().to_string_lossy().to_string();
        let Some(id) =
            name.strip_prefix("continue-").and_then(|r| r.strip_suffix("-branches.parquet")).and_then(|n| n.parse::<u64>().ok())
        else {
            continue;
        };
        if done.contains(&id) || id >= plan.total() {
            continue;
        }
        let hashed = |path: &Path| {
            let (batch, meta) = read_parquet(path).map_err(|e| e.to_string())?;
            let h = meta.iter().find(|(k, _)| k == "spec_hash").map(|(_, v)| v.as_str()).unwrap_or("");
            if h != plan.spec.hash {
                return Err(format!("{}: written by another spec (hash {}…)", path.display(), short(h)));
            }
            Ok(batch)
        };
        let curves_path = dir.checkpoint(id, "curves");
        let read = hashed(&e.path()).and_then(|batch| {
            let rows = crate::store::branches::read(&batch)?;
            let p0 = rows.first().and_then(|r| plan.job(id).params.get(&r.parameter));
            let branches = as_branches(id, p0, rows).map_err(|m| format!("{}: {m}", e.path().display()))?;
            let curves = match curves_path.exists() {
                false => Vec::new(),
                true => {
                    let rows = crate::store::curves::read(&hashed(&curves_path)?)?;
                    as_curves(id, rows).map_err(|m| format!("{}: {m}", curves_path.display()))?
                }
            };
            Ok(Left { branches, curves })
        });
        match read {
            Ok(left) => {
                out.insert(id, left);
            }
            Err(m) => {
                report.note(&format!("{m}; job {id} follows its branches from their starts again"));
                for f in [e.path(), curves_path] {
                    if f.exists() {
                        std::fs::remove_file(&f).map_err(|err| StoreError::at(&f, err))?;
                    }
                }
            }
        }
    }
    Ok(out)
}

/// A checkpoint's curve rows (job `id`'s) as the job's curves: one per curve number, in
/// order, each with its points; a curve whose last row states no `end` is unfinished.
fn as_curves(id: u64, rows: Vec<crate::store::curves::CurveRow>) -> Result<Vec<JobCurve>, String> {
    let mut out: Vec<JobCurve> = Vec::new();
    for r in rows {
        if r.job_id != id {
            return Err(format!("holds a row of job {}", r.job_id));
        }
        if out.last().is_none_or(|c| c.curve != r.curve) {
            if r.curve != out.len() as u32 {
                return Err(format!("curve {} is not the next curve ({})", r.curve, out.len()));
            }
            out.push(JobCurve {
                curve: r.curve,
                branch: r.branch,
                point: r.point,
                parameter: r.parameter.clone(),
                kind: r.kind,
                towards: r.towards,
                points: Vec::new(),
                end: String::new(),
            });
        }
        let c = out.last_mut().expect("pushed above");
        append(&mut c.points, &mut c.end, r.at, r.end).map_err(|m| format!("curve {}: {m}", r.curve))?;
    }
    Ok(out)
}

/// A checkpoint's rows (job `id`'s, whose followed parameter is `p0` there) as the
/// job's branches: one per branch number, in order, each with its points; a branch whose
/// last row states no `end` is unfinished (its `end` is empty).
fn as_branches(id: u64, p0: Option<f64>, rows: Vec<crate::store::branches::BranchRow>) -> Result<Vec<JobBranch>, String> {
    let mut out: Vec<JobBranch> = Vec::new();
    for r in rows {
        if r.job_id != id {
            return Err(format!("holds a row of job {}", r.job_id));
        }
        if out.last().is_none_or(|b| b.branch != r.branch) {
            if r.branch != out.len() as u32 {
                return Err(format!("branch {} is not the next branch ({})", r.branch, out.len()));
            }
            // a failed branch's one row states its p0; a followed one starts at the job's
            // value or at its parent's doubling
            let start = match (&r.point, r.parent) {
                (None, _) => r.p,
                (Some(_), None) => p0.unwrap_or(f64::NAN),
                (Some(_), Some((b, k))) => out
                    .get(b as usize)
                    .and_then(|x| x.points.get(k as usize))
                    .map(|x| x.p)
                    .ok_or_else(|| format!("branch {}: its parent point {k} of branch {b} is not before it", r.branch))?,
            };
            out.push(JobBranch {
                branch: r.branch,
                parent: r.parent,
                parameter: r.parameter.clone(),
                p0: start,
                shooting: r.shooting,
                points: Vec::new(),
                end: String::new(),
            });
        }
        let b = out.last_mut().expect("pushed above");
        if b.shooting != r.shooting {
            return Err(format!("branch {}: shot two ways", r.branch));
        }
        append(&mut b.points, &mut b.end, r.point, r.end).map_err(|m| format!("branch {}: {m}", r.branch))?;
    }
    Ok(out)
}

/// A checkpoint row's point (`None`: a failed branch's or curve's one row) and `end`
/// added to the branch or curve it belongs to: no row after its end, no failed row after
/// its points.
fn append<T>(points: &mut Vec<T>, end: &mut String, point: Option<T>, row_end: Option<String>) -> Result<(), String> {
    if !end.is_empty() {
        return Err("rows after its end".into());
    }
    match point {
        Some(p) => points.push(p),
        None if points.is_empty() => {}
        None => return Err("a failed row after its points".into()),
    }
    *end = row_end.unwrap_or_default();
    Ok(())
}
