//! `curves.parquet` checked as a whole against the plan and the stored branches: each
//! located fold or period doubling of a followed kind (to `locate_tol`) has its curves,
//! one towards each end of the second parameter's range its job's value is inside, and
//! nothing else has one; each curve's rows are its points in order, the first the
//! branch's point itself (the same bits), the second parameter moving towards its end
//! and inside the range, its end on its last row; and the stability and leading
//! multiplier agree with the multipliers. `verify` re-derives sampled points from the
//! ones before them.

use super::branches::read_checked;
use super::found::Checked;
use crate::integrate::floquet::modulus;
use crate::job::branch::TwoParameter;
use crate::store::branches::BranchRow;
use crate::store::curves::{read, CurveRow};
use crate::store::dir::ResultsDir;
use crate::store::view::View;
use crate::sweep::plan::Plan;
use std::collections::BTreeMap;

/// At most this many problems of the table are listed.
const SHOWN: usize = 10;

/// The curves a job's stored branches call for, in order: (branch, point, kind, towards).
fn expected(plan: &Plan, t: &TwoParameter, tol: f64, id: u64, branch_rows: &[&BranchRow]) -> Vec<(u32, u32, &'static str, f64)> {
    let Some(p2_0) = plan.params(id).get(&t.parameter) else { return Vec::new() };
    let mut out = Vec::new();
    for r in branch_rows {
        let (Some(p), Some(i)) = (r.point.as_ref(), r.index) else { continue };
        let Some(kind) = p.special.filter(|k| t.kinds.contains(k)) else { continue };
        if p.p_err.is_none_or(|e| e > tol) {
            continue;
        }
        for towards in [t.range.0, t.range.1] {
            if towards != p2_0 {
                out.push((r.branch, i, kind.as_str(), towards));
            }
        }
    }
    out
}

/// The check (see the module header); nothing when the spec has no `[continue.curve]` and
/// the table is absent. `branches` are the stored branch rows, already checked.
pub(super) fn check_curves(rd: &ResultsDir, plan: &Plan, branches: &[BranchRow], c: &mut Checked) {
    let path = rd.table("curves");
    let Some((cont, t)) = plan.spec.continuation.as_ref().and_then(|c| c.job.curve.as_ref().map(|t| (c, t))) else {
        if path.exists() {
            c.problems.push("curves.parquet: the spec has no [continue.curve], so no job writes curve rows".into());
        }
        return;
    };
    let mut problems = Vec::new();
    let rows = match read_checked(&path, read, stated_twice, &mut problems) {
        Ok(rows) => rows,
        Err(e) => {
            c.problems.push(format!("curves.parquet: {e}"));
            return;
        }
    };
    let mut by_job: BTreeMap<u64, Vec<&BranchRow>> = BTreeMap::new();
    for r in branches {
        by_job.entry(r.job_id).or_default().push(r);
    }
    let mut curves: BTreeMap<(u64, u32), Vec<&CurveRow>> = BTreeMap::new();
    for r in &rows {
        curves.entry((r.job_id, r.curve)).or_default().push(r);
    }
    for r in &rows {
        if !by_job.contains_key(&r.job_id) {
            problems.push(format!("job {} curve {}: curve rows of a job without branch rows", r.job_id, r.curve));
            break;
        }
    }
    let mut points = 0usize;
    for (&id, brs) in &by_job {
        let want = expected(plan, t, cont.job.settings.locate_tol, id, brs);
        let have: Vec<(u32, u32, &str, f64)> = curves
            .range((id, 0)..=(id, u32::MAX))
            .map(|(_, rs)| (rs[0].branch, rs[0].point, rs[0].kind.as_str(), rs[0].towards))
            .collect();
        let same = want.len() == have.len()
            && want.iter().zip(&have).all(|(a, b)| a.0 == b.0 && a.1 == b.1 && a.2 == b.2 && a.3.to_bits() == b.3.to_bits());
        if !same {
            problems.push(format!(
                "job {id}: its branches' located points call for curves {want:?} (branch, point, kind, towards), the table holds {have:?}"
            ));
            continue;
        }
        for (n, (&(_, cv), rs)) in curves.range((id, 0)..=(id, u32::MAX)).enumerate() {
            if cv != n as u32 {
                problems.push(format!("job {id}: curve {cv} where curve {n} belongs (curves are numbered from 0)"));
            }
            let branch_point =
                brs.iter().find(|b| b.branch == rs[0].branch && b.index == Some(rs[0].point)).and_then(|b| b.point.as_ref());
            points += check_curve(id, cv, rs, t, plan.params(id).get(&t.parameter), branch_point, &mut problems);
        }
    }
    if problems.is_empty() {
        c.lines.push(format!(
            "curves    {} curves, {points} points in ({}, {}); each from a located point of a stored branch, in order towards its end, its end on its last row",
            curves.len(),
            cont.job.parameter,
            t.parameter
        ));
    } else {
        let n = problems.len();
        c.problems.extend(problems.into_iter().take(SHOWN).map(|p| format!("curves.parquet: {p}")));
        if n > SHOWN {
            c.problems.push(format!("curves.parquet: {} more problems", n - SHOWN));
        }
    }
}

/// One curve's rows; returns its points.
fn check_curve(
    id: u64,
    cv: u32,
    rs: &[&CurveRow],
    t: &TwoParameter,
    p2_0: Option<f64>,
    branch_point: Option<&crate::integrate::continuation::Point>,
    problems: &mut Vec<String>,
) -> usize {
    let at = |i: usize| format!("job {id} curve {cv} row {i}");
    if rs.iter().any(|r| {
        r.branch != rs[0].branch
            || r.point != rs[0].point
            || r.kind != rs[0].kind
            || r.towards.to_bits() != rs[0].towards.to_bits()
            || r.parameter != t.parameter
    }) {
        problems.push(format!("job {id} curve {cv}: its rows differ in branch, point, kind or towards, or follow another parameter than [continue.curve]'s {}", t.parameter));
    }
    let ends: Vec<usize> = (0..rs.len()).filter(|&i| rs[i].end.is_some()).collect();
    if ends != [rs.len() - 1] {
        problems.push(format!("job {id} curve {cv}: the end reason must be on its last row alone (rows {ends:?} hold one)"));
    }
    if rs[0].at.is_none() {
        if rs.len() != 1 || rs[0].k.is_some() {
            problems.push(format!("job {id} curve {cv}: a curve without points has one row, with no k"));
        }
        return 0;
    }
    let dir = (rs[0].towards - p2_0.unwrap_or(f64::NAN)).signum();
    let mut last_p2 = f64::NAN;
    for (i, r) in rs.iter().enumerate() {
        let Some(q) = r.at.as_ref() else {
            problems.push(format!("{}: a failed row inside a curve", at(i)));
            continue;
        };
        if r.k != Some(i as u32) {
            problems.push(format!("{}: k = {:?}, not {i} (rows are a curve's points in order)", at(i), r.k));
        }
        if i == 0 {
            let bits = |x: &[crate::model::State]| x.iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>();
            let mus = |p: &crate::integrate::continuation::Point| {
                p.multipliers.iter().flat_map(|m| [m.0.to_bits(), m.1.to_bits()]).collect::<Vec<_>>()
            };
            let same = branch_point.is_some_and(|b| {
                b.p.to_bits() == q.point.p.to_bits() && bits(&b.xs) == bits(&q.point.xs) && mus(b) == mus(&q.point)
            });
            if !same || p2_0.map(f64::to_bits) != Some(q.p2.to_bits()) {
                problems.push(format!(
                    "{}: the first point must be the branch's point (branch {} point {}) at the job's {}, the same bits",
                    at(i),
                    r.branch,
                    r.point,
                    t.parameter
                ));
            }
        } else if !((q.p2 - last_p2) * dir > 0.0 && (t.range.0..=t.range.1).contains(&q.p2)) {
            problems.push(format!(
                "{}: {} = {} does not move from {last_p2} towards {} inside [{}, {}]",
                at(i),
                t.parameter,
                q.p2,
                r.towards,
                t.range.0,
                t.range.1
            ));
        }
        last_p2 = q.p2;
    }
    rs.len()
}

/// The stability and the leading multiplier agree with the multipliers, bit for bit.
fn stated_twice(b: &arrow_array::RecordBatch, rows: &[CurveRow], problems: &mut Vec<String>) {
    let v = View::new("curves", b);
    let (Ok(unstable), Ok(mu_max)) = (v.u32("unstable"), v.f64("mu_max")) else { return };
    for (i, r) in rows.iter().enumerate() {
        let Some(q) = r.at.as_ref() else { continue };
        let lead = q.point.multipliers.first().map(|&m| modulus(m));
        let got = arrow_array::Array::is_valid(mu_max, i).then(|| mu_max.value(i));
        let agree = arrow_array::Array::is_valid(unstable, i)
            && unstable.value(i) == q.point.unstable() as u32
            && got.map(f64::to_bits) == lead.map(f64::to_bits);
        if !agree {
            problems.push(format!(
                "job {} curve {} k {:?}: unstable or mu_max is not what its multipliers give",
                r.job_id, r.curve, r.k
            ));
        }
    }
}
