//! The step-size guard of MODEL.md section 11: h·ρ(J) at the end of every recorded
//! period, ρ the spectral radius of the Jacobian there (φ = 1, λ = +1 for the gear).
//!
//! MODEL.md asks for "a few power iterations"; measured here, 40 of them from a fixed
//! start underestimated ρ by up to 2.7× where two real eigenvalues (−41, −16) were close
//! and the start vector was nearly orthogonal to the dominant one, so the guard computes
//! ρ exactly: the full Jacobian from N_STATE Jacobian–vector products, then its
//! eigenvalues (faer), about 30 µs per recorded period, under 2 % of a default job.

use super::{Observer, PeriodEnd};
use crate::integrate::tangent::jacobian;
use crate::integrate::{StopReason, System};
use crate::model::{State, N_STATE};
use std::ops::ControlFlow;

/// h·ρ(J) above which a row is flagged `step_warning` (section 11).
pub const GUARD_LIMIT: f64 = 2.5;

/// The largest h·ρ(J) over the recorded period ends.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepGuard {
    max_h_rho: f64,
    periods: u64,
}

impl StepGuard {
    /// The largest h·ρ(J) seen, `None` before the first period end.
    pub fn max_h_rho(&self) -> Option<f64> {
        (self.periods > 0).then_some(self.max_h_rho)
    }
}

/// ρ(J) of `sys` at the end of its prepared period (half-step 2·N_s, last step's λ);
/// infinite where the Jacobian is not finite or its eigenvalues do not converge.
pub fn spectral_radius<S: System>(sys: &S, s: &State) -> f64 {
    let ns = sys.steps_per_period();
    let cols = jacobian(sys, ns - 1, 2 * ns, s);
    if cols.iter().flatten().any(|x| !x.is_finite()) {
        return f64::INFINITY;
    }
    let jac = faer::Mat::<f64>::from_fn(N_STATE, N_STATE, |i, j| cols[j][i]);
    match jac.as_ref().eigenvalues() {
        Ok(ev) => ev.iter().map(|z| z.re.hypot(z.im)).fold(0.0, f64::max),
        Err(_) => f64::INFINITY,
    }
}

impl<S: System> Observer<S> for StepGuard {
    #[inline(always)]
    fn wants_tangents(&self, _k: usize) -> bool {
        false
    }
    fn period_end(&mut self, end: &PeriodEnd<S>, _: &mut [State]) -> ControlFlow<StopReason> {
        let rho = spectral_radius(end.system, end.state);
        self.max_h_rho = self.max_h_rho.max(end.system.h() * rho);
        self.periods += 1;
        ControlFlow::Continue(())
    }
}
