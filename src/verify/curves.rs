//! `verify` of a `[continue.curve]` run's curves: sampled points re-derived from the
//! points before them on their curve (the slice at the stored second parameter, from the
//! stored regular point and slope), bit for bit. A curve's first point is the branch's
//! own located point, which the directory check holds to the same bits.

use super::branches::{problem, Branches};
use super::Outcome;
use crate::integrate::continuation::CurvePoint;
use crate::job::curve::curve_point_of;
use crate::store::branches::same_bits;
use crate::store::curves::{read, CurveRow};
use crate::sweep::plan::Plan;
use arrow_array::RecordBatch;
use rand_chacha::rand_core::{Rng, SeedableRng};
use std::collections::{BTreeMap, BTreeSet};

/// How many points of a curve are re-derived besides its last (all of them with
/// `--sample all`).
pub const DRAWN_PER_CURVE: usize = 2;

/// The points of a curve to re-derive: its last and [`DRAWN_PER_CURVE`] drawn (all but
/// the first with `all`).
fn pick(n: usize, all: bool, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<usize> {
    if all {
        return (1..n).collect();
    }
    let mut pick = if n > 1 { vec![n - 1] } else { Vec::new() };
    let mut rest: Vec<usize> = (1..n.saturating_sub(1)).collect();
    for _ in 0..DRAWN_PER_CURVE.min(rest.len()) {
        let k = (rng.next_u64() % rest.len() as u64) as usize;
        pick.push(rest.swap_remove(k));
    }
    pick.sort_unstable();
    pick
}

/// Re-derives point `i` of a stored curve from the ones before it.
fn derive(plan: &Plan, branches: &Branches, rows: &[CurveRow], i: usize) -> Result<(), String> {
    let r = &rows[i];
    let job = plan.job(r.job_id);
    let cont = job.continuation.as_ref().ok_or("the plan continues no branch from this job")?;
    let t = cont.curve.as_ref().ok_or("the plan follows no curve")?;
    let sh = branches
        .get(&(r.job_id, r.branch))
        .and_then(|b| b.first())
        .and_then(|b| b.shooting)
        .ok_or(format!("its branch {} holds no shooting", r.branch))?;
    let prior: Vec<CurvePoint> = rows[i.saturating_sub(2)..i].iter().filter_map(|r| r.at.clone()).collect();
    let stored = r.at.as_ref().ok_or("a picked row holds no point")?;
    let again = curve_point_of(&job, cont, t, &sh, r.kind, &prior, stored.p2)?;
    same_bits(&stored.point, &again.point)?;
    let bits = |p: &crate::integrate::continuation::Point| {
        (p.p.to_bits(), p.xs.iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>())
    };
    if bits(&stored.before) != bits(&again.before) {
        return Err("before_p, before_xs differ".into());
    }
    if stored.point.p_err.map(f64::to_bits) != again.point.p_err.map(f64::to_bits)
        || stored.point.s.to_bits() != again.point.s.to_bits()
    {
        return Err("p_err, s differ".into());
    }
    Ok(())
}

/// Re-derives sampled points of the stored curves `stored` of the jobs `jobs` (on
/// `threads` threads); `branches` are those jobs' stored branch rows. Returns the summary
/// line.
#[allow(clippy::too_many_arguments)]
pub(super) fn check(
    plan: &Plan,
    jobs: &BTreeSet<u64>,
    branches: &Branches,
    stored: Option<&RecordBatch>,
    all: bool,
    seed: u64,
    threads: usize,
    out: &mut Outcome,
) -> String {
    if plan.spec.continuation.as_ref().is_none_or(|c| c.job.curve.is_none()) {
        return String::new();
    }
    let rows = match stored.map(read).transpose() {
        Ok(r) => r.unwrap_or_default(),
        Err(e) => {
            out.problems.push(format!("curves.parquet: {e}"));
            return String::new();
        }
    };
    let mut curves: BTreeMap<(u64, u32), Vec<CurveRow>> = BTreeMap::new();
    for r in rows.into_iter().filter(|r| jobs.contains(&r.job_id)) {
        curves.entry((r.job_id, r.curve)).or_default().push(r);
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0xC0);
    let work: Vec<(&Vec<CurveRow>, usize)> = curves
        .values()
        .filter(|rs| rs[0].at.is_some())
        .flat_map(|rs| pick(rs.len(), all, &mut rng).into_iter().map(move |i| (rs, i)))
        .collect();
    let one = |&(rs, i): &(&Vec<CurveRow>, usize)| derive(plan, branches, rs, i);
    let results: Vec<Result<(), String>> = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        Ok(pool) => {
            use rayon::prelude::*;
            pool.install(|| work.par_iter().map(one).collect())
        }
        Err(_) => work.iter().map(one).collect(),
    };
    for ((rs, i), res) in work.iter().zip(&results) {
        if let Err(e) = res {
            problem(
                out,
                format!(
                    "curves.parquet: job {} curve {} point {i}: {e} when re-derived from the points before it",
                    rs[0].job_id, rs[0].curve
                ),
            );
        }
    }
    let total: usize = curves.values().map(Vec::len).sum();
    out.values += work.len() as u64;
    format!(
        "curves    {} curves; {} of {total} points re-derived from the points before them{}",
        curves.len(),
        work.len(),
        if results.iter().all(Result::is_ok) { " bit for bit" } else { "; NOT ALL the same" }
    )
}
