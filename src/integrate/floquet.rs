//! Floquet multipliers of an n-period map: the monodromy matrix M = ∂Pⁿ/∂s
//! of the Poincaré map P (one forcing period, τ → τ + T̄) iterated n times from a state
//! on the section, and its eigenvalues. M's columns are the tangent vectors e_1 … e_d
//! carried over the n periods by the production [`Rk4`] with the exact Jacobian–vector
//! product (the same variational step the Lyapunov exponents use), so M is the
//! derivative of the discrete map the integrator computes, not of an approximation.
//!
//! For a periodic forcing and a periodic orbit these are the orbit's Floquet
//! multipliers: |μ| < 1 for all of them means it is stable; a real μ through −1 is a
//! period doubling, through +1 a fold (or a pitchfork), a complex pair through the unit
//! circle a Neimark–Sacker bifurcation. The gear's fractal backlash makes its forcing
//! almost periodic (section 4), so for the gear M is the linearisation of the n-period
//! map along the orbit the job found, at the period it ended at: a multiplier within a
//! few 10⁻³ of the unit circle is on the circle to the precision the forcing defines it.
//! The oil-film modes contract by e^(−8…−19) per unit τ; their multipliers are below
//! round-off of M's norm and come out as ~10⁻¹⁵ noise, which is what they are.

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
    for (j, c) in cols.iter_mut().enumerate() {
        *c = [0.0; N_STATE];
        c[j] = 1.0;
    }
    let mut x = *s;
    for n in n0..n0 + periods {
        rk.period_with(n, &mut x, cols, &mut (), engine).await?;
    }
    Ok(())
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
