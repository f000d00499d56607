//! Basin maps: the `attractor` column of a sweep over initial conditions (`x0_*` axes).
//!
//! Jobs of the same parameters (every axis but the `x0_*` ones, and the same sweep
//! direction) are compared in job-id order: a job takes the number of the first earlier
//! attractor whose first job's recorded Poincaré set coincides with its own
//! ([`crate::observe::regime::same_attractor`] at `motion_tol`, all 18 coordinates; two periodic jobs of other
//! periods never do); otherwise it opens the next number, from 0. Jobs that did not finish
//! `ok`, or recorded no point, get null. The numbering depends on job ids only, so it
//! does not depend on threads, shards or interruption. It needs every job of a group at
//! once, so it is computed when a whole run is compacted and when shards are merged (a
//! shard's own rows carry null), and `verify` recomputes it from the stored tables.

use crate::model::STATE_NAMES;
use crate::observe::regime::{resolution, same_attractor_at};
use crate::store::dir::ResultsDir;
use crate::store::view::View;
use crate::store::{read_batches, StoreError, TableWriter};
use arrow_array::{Array, ArrayRef, Float64Array, RecordBatch, UInt32Array};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use super::plan::Plan;
use crate::spec::initial_index;

/// The status, motion and motion_n of each job of a runs table.
struct RunInfo {
    ok: bool,
    motion: Option<String>,
    n: Option<u32>,
}

fn read_runs(path: &Path) -> Result<BTreeMap<u64, RunInfo>, StoreError> {
    let mut out = BTreeMap::new();
    for b in read_batches(path, 8192)? {
        let b = b?;
        let v = View::runs(&b);
        let at = |m: String| StoreError::at(path, m);
        let (ids, status, motion, n) = (
            v.u64("job_id").map_err(at)?,
            v.str("status").map_err(at)?,
            v.str("motion").map_err(at)?,
            v.u32("motion_n").map_err(at)?,
        );
        for i in 0..b.num_rows() {
            let info = RunInfo {
                ok: status.is_valid(i) && status.value(i) == "ok",
                motion: motion.is_valid(i).then(|| motion.value(i).to_string()),
                n: n.is_valid(i).then(|| n.value(i)),
            };
            out.insert(ids.value(i), info);
        }
    }
    Ok(out)
}

/// The recorded Poincaré points of every job (all 18 state entries).
fn read_points(path: &Path) -> Result<BTreeMap<u64, Vec<[f64; 18]>>, StoreError> {
    let mut out: BTreeMap<u64, Vec<[f64; 18]>> = BTreeMap::new();
    if !path.exists() {
        return Ok(out);
    }
    for b in read_batches(path, 8192)? {
        let b = b?;
        let v = View::new("poincare", &b);
        let ids = v.u64("job_id").map_err(|m| StoreError::at(path, m))?;
        let cols: Vec<&Float64Array> =
            STATE_NAMES.iter().map(|n| v.f64(n).map_err(|m| StoreError::at(path, m))).collect::<Result<_, _>>()?;
        for i in 0..b.num_rows() {
            let mut p = [0.0; 18];
            for (k, c) in cols.iter().enumerate() {
                p[k] = c.value(i);
            }
            out.entry(ids.value(i)).or_default().push(p);
        }
    }
    Ok(out)
}

/// One job of a basin group: its period when `periodic` (else `None`) and its recorded
/// Poincaré points; `None` for a job that did not finish `ok` or recorded no point.
pub type Recorded<'a> = Option<(Option<u32>, Vec<&'a [f64]>)>;

/// The attractor numbers of one group of jobs of equal parameters, in the order given
/// (job-id order): the first earlier attractor whose first job coincides
/// ([`crate::observe::regime::same_attractor`] at `tol`; two periodic jobs of other periods never do), else the
/// next number from 0; `None` for a job without a record.
pub fn number_attractors(jobs: &[Recorded], tol: f64) -> Vec<Option<u32>> {
    // the first job of each attractor found so far, with its set's resolution
    let mut firsts: Vec<(usize, f64)> = Vec::new();
    jobs.iter()
        .enumerate()
        .map(|(i, job)| {
            let (period, points) = job.as_ref()?;
            let res = resolution(points);
            let same = firsts.iter().position(|&(f, fres)| {
                let (fp, fpoints) = jobs[f].as_ref().expect("a first job has a record");
                let other_period = matches!((fp, period), (Some(a), Some(b)) if a != b);
                !other_period && same_attractor_at(fpoints, fres, points, res, tol)
            });
            Some(same.unwrap_or_else(|| {
                firsts.push((i, res));
                firsts.len() - 1
            }) as u32)
        })
        .collect()
}

/// The attractor number of every job of the runs table `runs`, from the Poincaré
/// points in `poincare` (see the module documentation).
pub fn attractors(plan: &Plan, runs: &Path, poincare: &Path) -> Result<BTreeMap<u64, Option<u32>>, StoreError> {
    let info = read_runs(runs)?;
    let points = read_points(poincare)?;
    let initial_axes: Vec<bool> =
        plan.spec.axes.iter().map(|a| a.columns.iter().any(|(n, _)| initial_index(n).is_some())).collect();
    // the jobs of each group of equal parameters, in job-id order
    type Key = (Vec<usize>, Option<&'static str>);
    let mut groups: BTreeMap<Key, Vec<u64>> = BTreeMap::new();
    for &id in info.keys() {
        let mut key = plan.indices(id);
        for (k, is_initial) in key.iter_mut().zip(&initial_axes) {
            if *is_initial {
                *k = 0;
            }
        }
        groups.entry((key, plan.direction(id).map(|d| d.as_str()))).or_default().push(id);
    }
    let mut out = BTreeMap::new();
    for ids in groups.values() {
        let jobs: Vec<Recorded> = ids
            .iter()
            .map(|id| {
                let r = &info[id];
                let pts = points.get(id).filter(|p| r.ok && !p.is_empty())?;
                let period = (r.motion.as_deref() == Some("periodic")).then_some(r.n).flatten();
                Some((period, pts.iter().map(|p| p.as_slice()).collect()))
            })
            .collect();
        for (id, label) in ids.iter().zip(number_attractors(&jobs, plan.spec.run.motion_tol)) {
            out.insert(*id, label);
        }
    }
    Ok(out)
}

/// Fills the `attractor` column of `dir`'s runs table in place (a new file renamed over
/// the old), when the plan sweeps an initial condition; otherwise leaves it null.
pub(super) fn label_runs(plan: &Plan, dir: &ResultsDir) -> Result<(), StoreError> {
    let runs = dir.runs();
    if !plan.has_initial_axes() || !runs.exists() {
        return Ok(());
    }
    let labels = attractors(plan, &runs, &dir.table("poincare"))?;
    let meta = crate::store::read_meta(&runs)?;
    let mut w = TableWriter::new(&runs, &meta);
    for b in read_batches(&runs, 8192)? {
        let b = b?;
        let ids = View::runs(&b).u64("job_id").map_err(|m| StoreError::at(&runs, m))?;
        let col: UInt32Array = (0..b.num_rows()).map(|i| labels.get(&ids.value(i)).copied().flatten()).collect();
        let at = b.schema().index_of("attractor").map_err(|e| StoreError::at(&runs, e))?;
        let mut cols: Vec<ArrayRef> = b.columns().to_vec();
        cols[at] = Arc::new(col);
        w.append(&RecordBatch::try_new(b.schema(), cols).map_err(|e| StoreError::at(&runs, e))?)?;
    }
    w.finish()?;
    Ok(())
}
