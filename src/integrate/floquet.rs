//! Floquet multipliers of an n-period map: the monodromy matrix M = ∂Pⁿ/∂s
//! of the Poincaré map P (one forcing period, τ → τ + T̄) iterated n times from a state
//! on the section, and its eigenvalues. M's columns are the tangent vectors e_1 … e_d
//! carried over the n periods by the production [`Rk4`] with the exact Jacobian–vector
//! product (the same variational step the Lyapunov exponents use), so M is the
//! derivative of the discrete map the integrator computes, not of an approximation.
//!
//! For a periodic forcing and a periodic orbit of its period these are the orbit's
//! Floquet multipliers: |μ| < 1 for all of them means it is stable; a real μ through −1
//! is a period doubling, through +1 a fold (or a pitchfork), a complex pair through the
//! unit circle a Neimark–Sacker bifurcation. The gear's forcing repeats only after
//! T̄_F (MODEL.md section 6: 256 or 11520 mesh periods), so its orbits' maps are long
//! products: [`scaled_monodromy_with`] keeps them in range by exact powers of two and
//! [`orbit_multipliers`] reports them per n periods with the orbit map's sign and
//! phase. A map over fewer periods than the orbit's is only a local linearisation,
//! whose eigenvalues change with the phase it is taken at.

use super::rk4::{ready, OneJob, StepEngine};
use super::{Rk4, Stop, System};
use crate::model::{State, N_STATE};

/// Carries the columns of the identity (the first `cols.len()` unit vectors) from `s`
/// at period `n0` over `periods` periods of `rk`'s system, with `engine` taking the
/// steps: afterwards `cols[j]` is M·e_j. `s` is not changed (the trajectory is
/// integrated on a copy and not observed).
pub async fn monodromy_with<S: System, E: StepEngine<S> + ?Sized>(
    rk: &mut Rk4<S>,
    n0: u64,
    s: &State,
    periods: u64,
    cols: &mut [State],
    engine: &E,
) -> Result<(), Stop> {
    let e = scaled_monodromy_with(rk, n0, s, periods, cols, engine).await?;
    unscale(cols, e);
    Ok(())
}

/// Undoes the exact power-of-two scaling of a monodromy's columns (M = 2^e·A): the
/// first `cols.len()` entries of each column times 2^e (e clamped to ±2000).
pub fn unscale(cols: &mut [State], e: i64) {
    if e != 0 {
        let f = 2f64.powi(e.clamp(-2000, 2000) as i32);
        let d = cols.len();
        cols.iter_mut().for_each(|c| c[..d].iter_mut().for_each(|v| *v *= f));
    }
}

/// [`monodromy_with`] on this thread: the columns of M for a `dim`-dimensional system.
pub fn monodromy<S: System>(rk: &mut Rk4<S>, n0: u64, s: &State, periods: u64, dim: usize) -> Result<Vec<State>, Stop> {
    let mut cols = vec![[0.0; N_STATE]; dim];
    ready(monodromy_with(rk, n0, s, periods, &mut cols, &OneJob))?;
    Ok(cols)
}

/// A multiplier μ = re + i·im.
pub type Multiplier = (f64, f64);

/// The modulus of a multiplier.
pub fn modulus(m: Multiplier) -> f64 {
    m.0.hypot(m.1)
}

/// The eigenvalues of the matrix whose columns are `cols` (each `cols.len()` entries
/// long), by faer, sorted by modulus, largest first (of a conjugate pair, +im first);
/// `None` when an entry is not finite or the eigenvalue iteration does not converge.
pub fn multipliers(cols: &[State]) -> Option<Vec<Multiplier>> {
    let d = cols.len();
    if d == 0 || cols.iter().any(|c| c[..d].iter().any(|x| !x.is_finite())) {
        return None;
    }
    let m = faer::Mat::<f64>::from_fn(d, d, |i, j| cols[j][i]);
    let ev = m.eigenvalues().ok()?;
    let mut mu: Vec<Multiplier> = ev.iter().map(|z| (z.re, z.im)).collect();
    mu.sort_by(|a, b| modulus(*b).total_cmp(&modulus(*a)).then(b.1.total_cmp(&a.1)));
    Some(mu)
}

/// The determinant of the matrix whose columns are `cols` (the product of the
/// multipliers; Liouville: exp of the integral of the trace of the Jacobian).
pub fn determinant(cols: &[State]) -> f64 {
    let d = cols.len();
    faer::Mat::<f64>::from_fn(d, d, |i, j| cols[j][i]).as_ref().determinant()
}

/// Columns larger than 2^±[`RESCALE`] are brought back to 1 by an exact power of two.
const RESCALE: i32 = 64;

/// [`monodromy_with`] over a long window: after every period the columns are scaled by
/// one power of two (exact in binary floating point, so the columns are bit for bit
/// those of the unscaled product times 2^−e wherever that is representable) whenever
/// their largest entry leaves 2^±64. Returns e: M = 2^e·A with A the columns. The
/// product of 10⁴ periods neither overflows nor underflows in its leading directions;
/// directions that contract faster than the leading one by more than the 53 bits of a
/// double are lost to round-off, as they are in any product of the period maps.
pub async fn scaled_monodromy_with<S: System, E: StepEngine<S> + ?Sized>(
    rk: &mut Rk4<S>,
    n0: u64,
    s: &State,
    periods: u64,
    cols: &mut [State],
    engine: &E,
) -> Result<i64, Stop> {
    scaled_flow_with(rk, n0, s, periods, cols, engine).await.map(|(_, e)| e)
}

/// [`scaled_monodromy_with`] that also returns where the trajectory ends: (Φ(s), e), the
/// state after `periods` periods and the exponent of the columns' scale (M = 2^e·A).
/// The shooting Newton (`integrate::shooting`) takes a segment's end and its derivative
/// from this one pass.
pub async fn scaled_flow_with<S: System, E: StepEngine<S> + ?Sized>(
    rk: &mut Rk4<S>,
    n0: u64,
    s: &State,
    periods: u64,
    cols: &mut [State],
    engine: &E,
) -> Result<(State, i64), Stop> {
    let d = cols.len();
    for (j, c) in cols.iter_mut().enumerate() {
        *c = [0.0; N_STATE];
        c[j] = 1.0;
    }
    let mut x = *s;
    let mut e: i64 = 0;
    let mut lost = false;
    for n in n0..n0 + periods {
        if lost {
            // the columns are gone (not finite, or all zero): the trajectory goes on alone
            rk.period_with(n, &mut x, &mut [], &mut (), engine).await?;
            continue;
        }
        rk.period_with(n, &mut x, cols, &mut (), engine).await?;
        let big = cols.iter().flat_map(|c| c[..d].iter()).fold(0.0f64, |m, v| m.max(v.abs()));
        if !big.is_finite() || big == 0.0 {
            lost = true;
            continue;
        }
        let k = big.log2().floor() as i32;
        if k.abs() > RESCALE {
            let f = 2f64.powi(-k);
            for c in cols.iter_mut() {
                for v in &mut c[..d] {
                    *v *= f;
                }
            }
            e += k as i64;
        }
    }
    Ok((x, e))
}

/// Multipliers of the scaled product `cols` (M = 2^e·A) no smaller than this fraction
/// of the largest are resolved; below it an eigenvalue of A is round-off of its
/// largest entries (a double's 53 bits, less the conditioning of the eigenproblem).
pub const RESOLVED: f64 = 1e-9;

/// The multipliers of an orbit of `window` mesh periods, reported per `per` mesh
/// periods: μ_per = |μ|^(per/window)·e^(i·arg μ), the modulus the map over `per`
/// periods would have if the orbit contracted evenly, the sign and phase those of the
/// orbit's own map over its whole period (a real −1 stays −1, a real +1 stays +1, a
/// complex pair stays a pair). ln|μ_per|/(per·T̄) is the orbit's exponent. Largest
/// modulus first; only the resolved ones ([`RESOLVED`]); `None` when the eigenvalues
/// cannot be had.
pub fn orbit_multipliers(cols: &[State], e: i64, window: u64, per: u64) -> Option<Vec<Multiplier>> {
    let raw = multipliers(cols)?;
    let top = modulus(*raw.first()?);
    if top.is_nan() || top <= 0.0 {
        return None;
    }
    let scale = per as f64 / window as f64;
    Some(
        raw.into_iter()
            .filter(|&m| modulus(m) >= RESOLVED * top)
            .map(|m| {
                let ln = (modulus(m).ln() + e as f64 * std::f64::consts::LN_2) * scale;
                let r = ln.exp();
                if m.1 == 0.0 {
                    (r.copysign(m.0), 0.0)
                } else {
                    let th = m.1.atan2(m.0);
                    (r * th.cos(), r * th.sin())
                }
            })
            .collect(),
    )
}
