//! A job's two-parameter curves (`[continue.curve]`): each fold or period doubling its
//! branches located (to `locate_tol`) followed in a second parameter, towards both ends
//! of its range, by `integrate::continuation::curve`. Every curve point keeps what
//! re-derives it (its second parameter and the regular point its slice ended next to),
//! so `verify` re-derives sampled points from the points before them bit for bit
//! ([`curve_point_of`]).

use super::branch::{Continuation, JobBranch, TwoParameter};
use super::orbit::{GearFamily, CANCELLED};
use super::{Hooks, JobInput};
use crate::integrate::continuation::{
    curve, curve_on, curve_point_again, CurvePoint, CurveSettings, CurveStep, Point, Settings, Special,
};
use crate::integrate::shooting::Shooting;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

/// One curve of a job: a located special point of one of its branches, followed in the
/// second parameter towards one end of its range.
#[derive(Debug, Clone, PartialEq)]
pub struct JobCurve {
    /// the curve's index in the job
    pub curve: u32,
    /// the branch and point it starts from
    pub branch: u32,
    /// see `branch`
    pub point: u32,
    /// the second parameter
    pub parameter: String,
    /// the kind followed
    pub kind: Special,
    /// the end of the second parameter's range it runs towards
    pub towards: f64,
    /// its points (the first is the branch's point at the job's value)
    pub points: Vec<CurvePoint>,
    /// why it ended
    pub end: String,
}

/// The settings every slice of a curve runs with: the branch's, from `margin` before
/// the special point.
pub fn slice_settings(c: &Continuation, t: &TwoParameter) -> Settings {
    Settings { ds: t.margin, ds_min: c.settings.ds_min.min(t.margin / 64.0), stop_at: None, ..c.settings }
}

/// The job's family with the second parameter at `p2`.
fn family_at<'c>(
    job: &JobInput,
    c: &Continuation,
    t: &TwoParameter,
    p2: f64,
    cancel: Option<&'c AtomicBool>,
) -> Result<GearFamily<'c>, String> {
    let mut j = job.clone();
    j.params.set(&t.parameter, p2).map_err(|e| format!("{} = {p2}: {e}", t.parameter))?;
    j.params.validate().map_err(|e| e.to_string())?;
    Ok(GearFamily::new(&j, &c.parameter)?.cancelled_by(cancel))
}

/// The regular point of `points[..i]` nearest `margin` from `points[i]` in the
/// parameter (where a curve's first slice starts; its later slices choose alike).
fn before(points: &[Point], i: usize, margin: f64) -> Option<&Point> {
    let off = |p: &Point| ((p.p - points[i].p).abs() - margin).abs();
    points[..i].iter().filter(|p| matches!(p.special, None | Some(Special::Start))).min_by(|p, q| off(p).total_cmp(&off(q)))
}

/// The curves of a job's branches: every point of a followed kind located to
/// `locate_tol`, towards each end of the range its value is inside. The curves are
/// independent and run in parallel on the pool; each is a pure function of its branch
/// point, so the result does not depend on the thread count. `None` when `cancel` was
/// set before they were whole. Each curve point goes to `hooks.progress` as it is found
/// (with each miss of a slice and each curve's end), and the curves so far to
/// `hooks.checkpoint` after it; a curve an interrupted run left (`hooks.resume`) is taken
/// whole or followed on from its last point.
pub fn curves_of(
    job: &JobInput,
    c: &Continuation,
    t: &TwoParameter,
    branches: &[JobBranch],
    cancel: Option<&AtomicBool>,
    hooks: Hooks<'_>,
) -> Option<Vec<JobCurve>> {
    let p2_0 = job.params.get(&t.parameter)?;
    let mut todo: Vec<(JobCurve, &Point)> = Vec::new();
    for b in branches {
        for (i, p) in b.points.iter().enumerate() {
            let Some(kind) = p.special.filter(|k| t.kinds.contains(k)) else { continue };
            if b.shooting.is_none() || p.p_err.is_none_or(|e| e > c.settings.locate_tol) {
                continue;
            }
            for towards in [t.range.0, t.range.1].into_iter().filter(|&e| e != p2_0) {
                let curve = todo.len() as u32;
                let parameter = t.parameter.clone();
                let (points, end) = (Vec::new(), String::new());
                todo.push((JobCurve { curve, branch: b.branch, point: i as u32, parameter, kind, towards, points, end }, p));
            }
        }
    }
    // every curve so far (a finished one with its end, a running one once it has a point),
    // in curve order: what each checkpoint holds
    let left_of =
        |meta: &JobCurve| hooks.resume.and_then(|r| r.curves.iter().find(|x| same_curve(x, meta) && !x.points.is_empty()));
    let so_far: Mutex<Vec<JobCurve>> = Mutex::new(todo.iter().map(|(m, _)| left_of(m).unwrap_or(m).clone()).collect());
    let snapshot = |all: &[JobCurve]| -> Vec<JobCurve> {
        all.iter().filter(|x| !x.end.is_empty() || !x.points.is_empty()).cloned().collect()
    };
    let cancelled = || cancel.is_some_and(|f| f.load(Ordering::Relaxed));
    let run = |(meta, p): &(JobCurve, &Point)| -> Option<JobCurve> {
        let left = left_of(meta);
        if let Some(whole) = left.filter(|l| !l.end.is_empty()) {
            return Some(whole.clone());
        }
        let b = branches.iter().find(|b| b.branch == meta.branch)?;
        let (points, end) = follow_curve(
            job,
            c,
            t,
            b,
            meta,
            p,
            left,
            &|cp: &CurvePoint| {
                let mut all = so_far.lock().expect("no panic holds the curves");
                all[meta.curve as usize].points.push(cp.clone());
                if let Some(keep) = hooks.checkpoint.filter(|_| !cancelled()) {
                    keep(branches, &snapshot(&all));
                }
            },
            cancel,
            hooks,
        );
        if end.contains(CANCELLED) || cancelled() {
            return None;
        }
        let done = JobCurve { points, end, ..meta.clone() };
        let mut all = so_far.lock().expect("no panic holds the curves");
        all[meta.curve as usize] = done.clone();
        if let Some(keep) = hooks.checkpoint {
            keep(branches, &snapshot(&all));
        }
        Some(done)
    };
    todo.par_iter().map(run).collect()
}

/// One curve of a job (`meta`, from branch `b`'s located point `p`), started or followed
/// on from what an interrupted run `left`: its points and why it ended. Each found point
/// goes to `found` and, with each miss and the end, to `hooks.progress` as a line.
#[allow(clippy::too_many_arguments)]
fn follow_curve(
    job: &JobInput,
    c: &Continuation,
    t: &TwoParameter,
    b: &JobBranch,
    meta: &JobCurve,
    p: &Point,
    left: Option<&JobCurve>,
    found: &(dyn Fn(&CurvePoint) + Sync),
    cancel: Option<&AtomicBool>,
    hooks: Hooks<'_>,
) -> (Vec<CurvePoint>, String) {
    let Some(sh) = b.shooting else { return (vec![], "the branch has no orbit".into()) };
    let (kind, towards) = (meta.kind, meta.towards);
    let head = format!("job {} curve {} ({} in {}, towards {towards})", job.job_id, meta.curve, kind.as_str(), t.parameter);
    let say = |line: String| {
        if let Some(say) = hooks.progress {
            say(line)
        }
    };
    let mut tell = |step: CurveStep<'_>| match step {
        CurveStep::Found(cp) => {
            say(format!("{head}: {} = {:.9}, {} = {:.9}", t.parameter, cp.p2, c.parameter, cp.point.p));
            found(cp);
        }
        CurveStep::Missed { p2, step, why } => {
            say(format!("{head}: no {} in the slice at {} = {p2:.9} (step {step:.1e}): {why}", kind.as_str(), t.parameter))
        }
    };
    let cs = CurveSettings { p2_end: towards, dp2: t.dp, dp2_min: t.dp_min, slice: slice_settings(c, t) };
    let make = |p2: f64| family_at(job, c, t, p2, cancel);
    let i = meta.point as usize;
    let (points, end) = match (left, before(&b.points, i, t.margin)) {
        (Some(l), _) => {
            let cv = curve_on(make, &sh, kind, l.points.clone(), &cs, &mut tell);
            (cv.points, cv.end)
        }
        (None, None) => (vec![], "no regular point before it on the branch to start the slices from".to_string()),
        (None, Some(bp)) => {
            let cv = curve(make, &sh, bp, p, job.params.get(&t.parameter).unwrap_or(f64::NAN), &cs, &mut tell);
            (cv.points, cv.end)
        }
    };
    if !end.contains(CANCELLED) {
        say(format!("{head} ended after {} points: {end}", points.len()));
    }
    (points, end)
}

/// Whether a curve an interrupted run left is the one `meta` starts (the same branch
/// point, kind, second parameter and end).
fn same_curve(left: &JobCurve, meta: &JobCurve) -> bool {
    (left.curve, left.branch, left.point, left.kind, &left.parameter)
        == (meta.curve, meta.branch, meta.point, meta.kind, &meta.parameter)
        && left.towards.to_bits() == meta.towards.to_bits()
}

/// A stored curve point again from the points before it (`prior`: the one before and, when
/// there is one, the one before that) at its second parameter `p2`: `verify`'s check.
pub fn curve_point_of(
    job: &JobInput,
    c: &Continuation,
    t: &TwoParameter,
    sh: &Shooting,
    kind: Special,
    prior: &[CurvePoint],
    p2: f64,
) -> Result<CurvePoint, String> {
    curve_point_again(|q: f64| family_at(job, c, t, q, None), sh, kind, prior, p2, &slice_settings(c, t))
}
