//! Journal bearings: the short-bearing (Capone) oil-film force, MODEL.md section 5.

use super::scalar::{Real, Scalar};
use super::{State, X1, X2, Y1, Y2};
use std::f64::consts::FRAC_PI_2;

/// The larger journal eccentricity² in clearance units from the journal positions
/// (x1, y1), (x2, y2) (state units) and the clearance ratio r (section 10's stop test:
/// ≥ 1 is bearing contact). The one place ε² is computed.
#[inline(always)]
pub fn journal_ecc2(r: f64, x1: f64, y1: f64, x2: f64, y2: f64) -> f64 {
    let e1 = (x1 * x1 + y1 * y1) * (r * r);
    let e2 = (x2 * x2 + y2 * y2) * (r * r);
    e1.max(e2)
}

/// The same ε² from journal positions already in clearance units (x·r, y·r): the stop
/// test of `rhs_core`, which has those coordinates and squares them for the bearing
/// force too, so the compiler shares the products (measured: 16 fewer instructions per
/// evaluation than [`journal_ecc2`]). The two agree to round-off; `max_eccentricity`
/// has always used [`journal_ecc2`], and keeping both keeps every table bit-identical.
#[inline(always)]
pub fn clearance_ecc2<R: Real>(j1x: R, j1y: R, j2x: R, j2y: R) -> R {
    let e1 = j1x * j1x + j1y * j1y;
    let e2 = j2x * j2x + j2y * j2y;
    e1.max(e2)
}

/// [`journal_ecc2`] of a state.
#[inline(always)]
pub fn eccentricity2(r: f64, s: &State) -> f64 {
    journal_ecc2(r, s[X1], s[Y1], s[X2], s[Y2])
}

/// Capone's short-bearing force (f_x, f_y) for a journal turning counter-clockwise,
/// section 5. Inputs in clearance units: position (x, y) and velocity (ẋ, ẏ) per unit
/// journal angle. Output dimensionless (multiply by σ̄_b·Ω_i).
///
/// The attitude angle a = atan2(−(y + 2ẋ), −(x − 2ẏ)) enters only through cos a and
/// sin a, which are the atan2 arguments over their norm; that norm is also −W·(1 − x² − y²).
/// Where W = 0 the force is (0, 0). Requires x² + y² < 1 (else NaN).
#[inline(always)]
pub fn capone<T: Scalar>(x: T, y: T, xd: T, yd: T) -> (T, T) {
    let ax = -(x - yd * 2.0);
    let ay = -(y + xd * 2.0);
    let n2 = ax * ax + ay * ay;
    // W = 0: no force (the lanes where it holds compute NaN below and select 0)
    let none = n2.re().eq(T::R::splat(0.0));
    // Three divisions per call: 1/n, 1/sqrt(1 − x² − y²) (its square is 1/(1 − x² − y²))
    // and S's denominator.
    let n = n2.sqrt();
    let inv_n = T::cst(1.0) / n;
    let ca = ax * inv_n;
    let sa = ay * inv_n;
    let om = -(x * x + y * y) + 1.0;
    let inv_sq = T::cst(1.0) / om.sqrt();
    let inv_om = inv_sq * inv_sq;
    let t = y * ca - x * sa;
    let g = inv_sq * ((t * inv_sq).atan() + FRAC_PI_2) * 2.0;
    let v = (t * g + 2.0) * inv_om;
    let u = x * ca + y * sa;
    let s = u / (-(u * u) + 1.0);
    let w = -(n * inv_om);
    let fx = w * (x * v * 3.0 - sa * g - ca * s * 2.0);
    let fy = w * (y * v * 3.0 + ca * g - sa * s * 2.0);
    (T::select(none, T::cst(0.0), fx), T::select(none, T::cst(0.0), fy))
}

/// Journal 2 turns clockwise: its force is the mirror image, (−f_x, f_y)(−x, y, −ẋ, ẏ)
/// (section 5).
#[inline(always)]
pub fn capone_mirrored<T: Scalar>(x: T, y: T, xd: T, yd: T) -> (T, T) {
    let (fx, fy) = capone(-x, y, -xd, yd);
    (-fx, fy)
}
