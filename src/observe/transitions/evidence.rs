//! The evidence a kind rests on: multipliers near −1, +1 or the circle, the jump of
//! a response against its local rate, a band at the tolerance.

use super::sample::{Sample, JUMP, SPLIT, WINDOW};
use crate::integrate::floquet::{modulus, Multiplier};
use crate::observe::regime::Motion;

pub(super) fn is_real(m: Multiplier) -> bool {
    m.1.abs() <= 1e-12 * modulus(m).max(1.0)
}

/// The multiplier nearest `target` among those `pick` accepts, with its distance.
pub(super) fn nearest(
    f: &[Multiplier],
    pick: impl Fn(Multiplier) -> bool,
    dist: impl Fn(Multiplier) -> f64,
) -> Option<(Multiplier, f64)> {
    f.iter().copied().filter(|&m| pick(m)).map(|m| (m, dist(m))).min_by(|a, b| a.1.total_cmp(&b.1))
}

pub(super) fn near_minus_one(f: &[Multiplier]) -> Option<(Multiplier, f64)> {
    nearest(f, |m| is_real(m) && m.0 < 0.0, |m| (m.0 + 1.0).abs())
}
pub(super) fn near_plus_one(f: &[Multiplier]) -> Option<(Multiplier, f64)> {
    nearest(f, |m| is_real(m) && m.0 > 0.0, |m| (m.0 - 1.0).abs())
}
pub(super) fn near_circle_complex(f: &[Multiplier]) -> Option<(Multiplier, f64)> {
    nearest(f, |m| !is_real(m), |m| (modulus(m) - 1.0).abs())
}

/// The nearest multiplier as a reason quotes it: "none of note" below 10⁻² in modulus
/// (a multiplier that small is a contraction, not a candidate for the crossing).
pub(super) fn fmt_nearest(m: Option<(Multiplier, f64)>, none: &str) -> String {
    match m {
        Some((m, _)) if modulus(m) >= 1e-2 => fmt_mu(m),
        Some(_) => format!("{none} of note"),
        None => none.to_string(),
    }
}

pub(super) fn fmt_mu(m: Multiplier) -> String {
    if is_real(m) {
        format!("μ = {:.4}", m.0)
    } else {
        format!("μ = {:.4} ± {:.4}i (|μ| = {:.4})", m.0, m.1.abs(), modulus(m))
    }
}

/// How many of the line's largest steps on either side of a pair the rate of change it
/// is compared with is taken over: the response varies smoothly and slowly where the
/// motion is regular and wildly inside chaotic bands, so a jump is measured against its
/// own neighbourhood, not the whole line.
pub const RATE_WINDOW: f64 = 5.0;

/// The rates of change |Δr|/Δx of the response between neighbours (`None` where a side
/// has no finite response).
pub(super) fn rates(line: &[Sample], of: impl Fn(&Sample) -> Option<f64>) -> Vec<Option<f64>> {
    line.windows(2)
        .map(|w| match (of(&w[0]), of(&w[1])) {
            (Some(a), Some(b)) if a.is_finite() && b.is_finite() && w[1].x > w[0].x => Some((b - a).abs() / (w[1].x - w[0].x)),
            _ => None,
        })
        .collect()
}

/// The median rate of the pairs within [`RATE_WINDOW`] steps of pair `i`.
pub(super) fn local_rate(line: &[Sample], rates: &[Option<f64>], i: usize, step: f64) -> Option<f64> {
    let (lo, hi) = (line[i].x - RATE_WINDOW * step, line[i + 1].x + RATE_WINDOW * step);
    let mut near: Vec<f64> =
        (0..rates.len()).filter(|&j| line[j].x >= lo && line[j + 1].x <= hi).filter_map(|j| rates[j]).collect();
    if near.is_empty() {
        return None;
    }
    near.sort_by(f64::total_cmp);
    Some(near[near.len() / 2])
}

/// Whether the change between `a` and `b` is a band crossing `motion_tol`: the other
/// side of a periodic side of period n also nearly repeats with period n (its spread(n)
/// under [`SPLIT`] × motion_tol), so the two are one response whose band width sits at
/// the tolerance. Returns the n and the other side's spread(n). (An other side whose
/// own period divides n repeats with period n anyway: that says nothing.)
pub(super) fn band_crossing(a: &Sample, b: &Sample) -> Option<(u32, f64)> {
    let near = |p: &Sample, q: &Sample| {
        let n = p.period.filter(|_| p.motion == Motion::Periodic)?;
        if q.motion == Motion::Periodic && q.period.is_some_and(|m| m > 0 && n % m == 0) {
            return None;
        }
        let s = *q.spreads.get(n as usize - 1)?;
        (s < SPLIT * q.motion_tol).then_some((n, s))
    };
    near(a, b).or_else(|| near(b, a))
}

/// The jump of the response between `a` and `b`, if it is one (`rate`: the local median
/// rate, `step`: the line's largest spacing).
pub(super) fn jump(a: &Sample, b: &Sample, rate: Option<f64>, step: f64) -> Option<f64> {
    let (ra, rb) = (a.response?, b.response?);
    jump_of(ra, rb, rate, step, a.motion_tol.max(b.motion_tol))
}

/// A change from `ra` to `rb` larger than [`JUMP`] × the local rate × the line's step
/// and than `floor`.
pub(super) fn jump_of(ra: f64, rb: f64, rate: Option<f64>, step: f64, floor: f64) -> Option<f64> {
    let d = (rb - ra).abs();
    (d.is_finite() && d > JUMP * rate? * step && d > floor).then_some(rb - ra)
}

/// The smallest change of System I's outcome (relative) that can make a model change:
/// its wear table is a smooth function of the parameters while System I keeps one
/// attractor, so a jump over one bracket of more than this share is another attractor.
pub const MODEL_CHANGE: f64 = 0.05;

/// Whether the points before a jump on `side` (the last three, towards the bracket)
/// carry a real multiplier approaching +1: each nearer +1 than the one before, the last
/// within [`WINDOW`].
pub(super) fn approaching_plus_one(side: &[&Sample]) -> Option<Multiplier> {
    let d: Vec<(Multiplier, f64)> = side.iter().filter_map(|s| s.multipliers().and_then(near_plus_one)).collect();
    if d.len() < 3 || side.len() != d.len() {
        return None;
    }
    let monotone = d.windows(2).all(|w| w[1].1 < w[0].1);
    let last = *d.last()?;
    (monotone && last.1 <= WINDOW).then_some(last.0)
}

/// How far inside the unit circle an orbit's largest multiplier must be at the last
/// point before a jump for the jump not to be its fold: a real multiplier tends to +1
/// like the square root of the distance to the fold, so within a refined bracket
/// (10⁻⁴ of the parameter or less) a fold's last point has it within a few 10⁻² of +1.
pub const INSIDE: f64 = 0.05;

/// Whether a periodic side's orbit is stable and not at the circle (see [`INSIDE`]);
/// `None` without multipliers.
pub(super) fn well_inside(s: &Sample) -> Option<bool> {
    let f = s.multipliers()?;
    Some(f.first().is_some_and(|&m| modulus(m) < 1.0 - INSIDE))
}
