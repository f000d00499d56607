//! `branches.parquet` checked as a whole: every job the plan continues has its branches
//! and no other job has any; each branch's rows are its points in order, from a start,
//! each corrected from an earlier point that keeps a tangent, the last saying why it
//! ended; a switched branch starts at a stored period doubling; and the columns stated
//! twice (the state at the section and the first segment's start, the stability and the
//! multipliers, the tangent's norm) agree bit for bit. `verify` re-derives sampled points
//! from what these rows keep; this is what every reader checks first.

use super::found::Checked;
use crate::integrate::continuation::Special;
use crate::integrate::floquet::modulus;
use crate::store::branches::{read, BranchRow};
use crate::store::dir::ResultsDir;
use crate::store::view::View;
use crate::store::{job_ids, read_batches};
use crate::sweep::plan::Plan;
use arrow_array::RecordBatch;
use std::collections::{BTreeMap, BTreeSet};

type ByBranch<'a> = BTreeMap<(u64, u32), Vec<&'a BranchRow>>;

/// At most this many problems of the table are listed.
const SHOWN: usize = 10;

/// The rows of the table at `path` (none when it is absent), each batch read by `read`
/// and its columns stated twice checked by `twice` on the batch it came from.
pub(super) fn read_checked<R>(
    path: &std::path::Path,
    read: fn(&RecordBatch) -> Result<Vec<R>, String>,
    twice: fn(&RecordBatch, &[R], &mut Vec<String>),
    problems: &mut Vec<String>,
) -> Result<Vec<R>, String> {
    let mut rows = Vec::new();
    if path.exists() {
        for b in read_batches(path, 8192).map_err(|e| e.message)? {
            let b = b.map_err(|e| e.message)?;
            let batch_rows = read(&b)?;
            twice(&b, &batch_rows, problems);
            rows.extend(batch_rows);
        }
    }
    Ok(rows)
}

/// The check (see the module header); nothing when the spec has no `[continue]` and the
/// table is absent. Returns the rows read (for the curves' check).
pub(super) fn check_branches(rd: &ResultsDir, plan: &Plan, c: &mut Checked) -> Vec<BranchRow> {
    let path = rd.table("branches");
    let Some(cont) = plan.spec.continuation.as_ref() else {
        if path.exists() {
            c.problems.push("branches.parquet: the spec has no [continue], so no job writes branch rows".into());
        }
        return Vec::new();
    };
    let mut problems = Vec::new();
    let rows = match read_checked(&path, read, stated_twice, &mut problems) {
        Ok(rows) => rows,
        Err(e) => {
            c.problems.push(format!("branches.parquet: {e}"));
            return Vec::new();
        }
    };
    let mut jobs: BTreeSet<u64> = BTreeSet::new();
    if let Ok(batches) = read_batches(&rd.runs(), 8192) {
        for b in batches.flatten() {
            if let Ok(ids) = job_ids(&b) {
                jobs.extend(ids.values().iter().copied());
            }
        }
    }
    let mut by: BTreeMap<(u64, u32), Vec<&BranchRow>> = BTreeMap::new();
    for r in &rows {
        by.entry((r.job_id, r.branch)).or_default().push(r);
    }
    for &id in &jobs {
        let continued = plan.continuation(id).is_some();
        let has = by.range((id, 0)..=(id, u32::MAX)).next().is_some();
        if continued && !has {
            problems.push(format!("job {id}: the plan continues a branch from it, but it has no branch rows"));
        }
        if !continued && has {
            problems.push(format!("job {id}: branch rows, but the plan continues no branch from it"));
        }
    }
    let mut branches = 0usize;
    // (points, located points)
    let mut counts = (0usize, 0usize);
    for (&(id, b), rs) in &by {
        branches += 1;
        check_branch(id, b, rs, &by, &jobs, &cont.job.parameter, &mut counts, &mut problems);
    }
    if problems.is_empty() {
        c.lines.push(format!(
            "branches  {branches} branches of {} jobs, {} points ({} located); each from a start, corrected from an earlier point with a tangent, its end on its last row",
            by.keys().map(|k| k.0).collect::<BTreeSet<_>>().len(),
            counts.0,
            counts.1
        ));
    } else {
        let n = problems.len();
        c.problems.extend(problems.into_iter().take(SHOWN).map(|p| format!("branches.parquet: {p}")));
        if n > SHOWN {
            c.problems.push(format!("branches.parquet: {} more problems", n - SHOWN));
        }
    }
    rows
}

/// One branch's rows: from a start, points in order, each corrected from an earlier point
/// with a tangent, its parent a stored doubling, its end on its last row. `counts` adds
/// its points and located points.
#[allow(clippy::too_many_arguments)]
fn check_branch(
    id: u64,
    b: u32,
    rs: &[&BranchRow],
    by: &ByBranch,
    jobs: &BTreeSet<u64>,
    parameter: &str,
    counts: &mut (usize, usize),
    problems: &mut Vec<String>,
) {
    let at = |i: usize| format!("job {id} branch {b} row {i}");
    if !jobs.contains(&id) {
        problems.push(format!("job {id}: branch rows, but no runs row"));
    }
    if b > 0 && !by.contains_key(&(id, b - 1)) {
        problems.push(format!("job {id}: branch {b} without branch {}", b - 1));
    }
    if rs.iter().any(|r| r.shooting != rs[0].shooting || r.parent != rs[0].parent || r.parameter != parameter) {
        problems.push(format!(
            "job {id} branch {b}: its rows differ in shooting or parent, or follow another parameter than [continue]'s {}",
            parameter
        ));
    }
    match (b, rs[0].parent) {
        (0, Some(_)) => problems.push(format!("job {id} branch 0: names a parent (only switched branches have one)")),
        (1.., None) => problems.push(format!("job {id} branch {b}: a switched branch without its parent")),
        (_, Some((pb, pp))) => {
            let parent = by.get(&(id, pb)).and_then(|p| p.get(pp as usize)).and_then(|r| r.point.as_ref());
            if pb >= b || parent.is_none_or(|p| p.special != Some(Special::PeriodDoubling)) {
                problems.push(format!("job {id} branch {b}: its parent ({pb}, {pp}) is not an earlier branch's period doubling"));
            }
        }
        _ => {}
    }
    let ends: Vec<usize> = (0..rs.len()).filter(|&i| rs[i].end.is_some()).collect();
    if ends != [rs.len() - 1] {
        problems.push(format!("job {id} branch {b}: the end reason must be on its last row alone (rows {ends:?} hold one)"));
    }
    if rs[0].point.is_none() {
        if rs.len() != 1 || rs[0].index.is_some() {
            problems.push(format!("job {id} branch {b}: a branch without points has one row, with no point index"));
        }
        return;
    }
    for (i, r) in rs.iter().enumerate() {
        let Some(p) = r.point.as_ref() else {
            problems.push(format!("{}: a failed row inside a branch", at(i)));
            continue;
        };
        counts.0 += 1;
        counts.1 += usize::from(!matches!(p.special, None | Some(Special::Start) | Some(Special::End)));
        if r.index != Some(i as u32) {
            problems.push(format!("{}: point {:?}, not {i} (rows are a branch's points in order)", at(i), r.index));
        }
        match (i, p.base) {
            (0, None) if p.special == Some(Special::Start) && p.tangent.is_some() => {}
            (0, _) => problems.push(format!("{}: a branch starts with a start point, with its tangent and no base", at(i))),
            (_, Some(base)) if base < i && rs[base].point.as_ref().is_some_and(|q| q.tangent.is_some()) => {}
            (_, base) => problems.push(format!("{}: base {base:?} is not an earlier point with a tangent", at(i))),
        }
        if r.shooting.is_some_and(|sh| p.xs.len() as u64 != sh.segments) {
            problems.push(format!("{}: xs holds {} segment starts, the shooting {:?}", at(i), p.xs.len(), r.shooting));
        }
        let x0 = p.xs.first().is_none_or(|x| x.iter().zip(&p.x).all(|(a, b)| a.to_bits() == b.to_bits()));
        if !x0 {
            problems.push(format!("{}: the state columns are not the first segment's start in xs", at(i)));
        }
        if p.tangent.as_ref().is_some_and(|t| t.len() != p.xs.len() * crate::model::N_STATE + 1) {
            problems.push(format!("{}: the tangent's length is not that of (xs, p)", at(i)));
        }
    }
}

/// The columns stated twice in a row (the stability and the leading multiplier from the
/// multipliers, the tangent's norm from the tangent) agree bit for bit.
fn stated_twice(b: &RecordBatch, rows: &[BranchRow], problems: &mut Vec<String>) {
    let v = View::new("branches", b);
    let (Ok(unstable), Ok(mu_max), Ok(norm)) = (v.u32("unstable"), v.f64("mu_max"), v.f64("tangent_norm")) else {
        return;
    };
    for (i, r) in rows.iter().enumerate() {
        let Some(p) = r.point.as_ref() else { continue };
        let n_out = p.unstable() as u32;
        let lead = p.multipliers.first().map(|&m| modulus(m));
        let tn = p.tangent.as_ref().map(|t| crate::store::rows::arc_norm(t));
        let same = |a: Option<f64>, b: Option<f64>| a.map(f64::to_bits) == b.map(f64::to_bits);
        let got = |a: &arrow_array::Float64Array| arrow_array::Array::is_valid(a, i).then(|| a.value(i));
        let agree = arrow_array::Array::is_valid(unstable, i)
            && unstable.value(i) == n_out
            && same(got(mu_max), lead)
            && same(got(norm), tn);
        if !agree {
            problems.push(format!(
                "job {} branch {} point {:?}: unstable, mu_max or tangent_norm is not what its multipliers and tangent give",
                r.job_id, r.branch, r.index
            ));
        }
    }
}
