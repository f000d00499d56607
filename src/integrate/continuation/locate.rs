//! Locating special points between two points of a branch: a test function's zero by
//! the Illinois variant of regula falsi, and a change of the orbit's switches (grazing)
//! by bisection, each trial point corrected on the hyperplane of its arclength.

use super::{corrected, point, tests, Point, Settings, Special};
use crate::integrate::shooting::{Converged, Failure, Family, Shooting};

/// Locates the zero of test function `which` between `a` (arclength 0 from `za`, tangent
/// `ta`) and the point at arclength `sb` whose test value is `fb`: Illinois regula falsi
/// until the parameter moves by at most `tol` (at most 40 trials): the point, its last
/// move in the parameter and its arclength from `a`.
#[allow(clippy::too_many_arguments)]
pub(super) fn locate<F: Family>(
    fam: &F,
    sh: &Shooting,
    za: &[f64],
    ta: &[f64],
    (fa, sb, fb): (f64, f64, f64),
    which: usize,
    set: &Settings,
    d: usize,
) -> Result<(Converged, f64, f64), Failure> {
    let (mut lo, mut flo, mut hi, mut fhi) = (0.0, fa, sb, fb);
    let mut side = 0i8;
    let mut last_p = f64::NAN;
    let mut best: Option<(Converged, f64, f64)> = None;
    for _ in 0..40 {
        let s = if flo == fhi { 0.5 * (lo + hi) } else { (lo * fhi - hi * flo) / (fhi - flo) };
        let s = if s <= lo.min(hi) || s >= lo.max(hi) { 0.5 * (lo + hi) } else { s };
        let c = corrected(fam, sh, za, ta, s, &set.newton, d)?;
        let mu = c.lin.multipliers().ok_or(Failure::Singular)?;
        let f = tests(&mu)[which];
        let moved = (c.orbit.p - last_p).abs();
        last_p = c.orbit.p;
        let done = moved <= set.locate_tol || f == 0.0;
        best = Some((c, moved, s));
        if done {
            break;
        }
        if (f < 0.0) == (flo < 0.0) {
            lo = s;
            flo = f;
            if side == -1 {
                fhi *= 0.5;
            }
            side = -1;
        } else {
            hi = s;
            fhi = f;
            if side == 1 {
                flo *= 0.5;
            }
            side = 1;
        }
    }
    best.ok_or(Failure::Singular)
}

/// Locates where the orbit's switch count leaves `from` between arclength 0 and `ds`
/// from `z` along `t`: bisection until the parameter bracket is at most `locate_tol`
/// (at most 40 halvings); the point is the first on the far side, its `p_err` the
/// bracket. `None` when a corrector fails before a bracket is had.
#[allow(clippy::too_many_arguments)]
pub(super) fn graze<F: Family>(
    fam: &F,
    sh: &Shooting,
    z: &[f64],
    t: &[f64],
    ds: f64,
    from: u64,
    set: &Settings,
    d: usize,
) -> Option<Point> {
    let (mut lo, mut hi) = (0.0, ds);
    let mut p_lo = z[z.len() - 1];
    let mut far: Option<(Converged, f64)> = None;
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        let c = corrected(fam, sh, z, t, mid, &set.newton, d).ok()?;
        let mut rk = fam.at(c.orbit.p).ok()?;
        let sw = fam.switches(&mut rk, sh.n0, &c.orbit.xs[0], sh.periods).ok()??;
        if sw.count == from {
            lo = mid;
            p_lo = c.orbit.p;
        } else {
            hi = mid;
            far = Some((c, mid));
        }
        let p_hi = far.as_ref().map_or(f64::NAN, |f| f.0.orbit.p);
        if (p_hi - p_lo).abs() <= set.locate_tol {
            break;
        }
    }
    let (c, s) = match far {
        Some(f) => f,
        None => (corrected(fam, sh, z, t, hi, &set.newton, d).ok()?, hi),
    };
    let mut g = point(fam, sh, &c, ds).ok()?;
    g.s = s;
    g.special = Some(Special::Grazing);
    g.p_err = Some((g.p - p_lo).abs());
    Some(g)
}
