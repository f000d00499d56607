//! Classical RK4 with a fixed number of steps per period, MODEL.md section 10, for any
//! [`System`]. Stage c ∈ {0, ½, ½, 1} of step k of period n sits at
//! τ = ((n·N_s + k) + c)·h, i.e. on half-step 2k + 2c of the period, where the system
//! keeps its stage terms. The driver stores no trajectory: it feeds an [`Observer`] the
//! start and end of every step and the end of every period, and carries the tangent
//! vectors along with RK4 on the variational equation at the same stages.

use super::tangent::{jvp_at, rk4_tangent};
use super::{Stop, StopReason, System};
use crate::model::{State, N_STATE};
use crate::observe::{Observer, PeriodEnd, StepStart};
use std::ops::ControlFlow;

/// The fixed-step RK4 integrator of section 10 around one system.
#[derive(Debug, Clone)]
pub struct Rk4<S> {
    sys: S,
}

impl<S: System> Rk4<S> {
    /// The integrator of `sys`.
    pub fn new(sys: S) -> Self {
        Rk4 { sys }
    }
    /// The system.
    pub fn system(&self) -> &S {
        &self.sys
    }
    /// The system, to change its tables between periods.
    pub fn system_mut(&mut self) -> &mut S {
        &mut self.sys
    }
    /// Steps per period N_s.
    pub fn steps_per_period(&self) -> usize {
        self.sys.steps_per_period()
    }
    /// Step size h.
    pub fn h(&self) -> f64 {
        self.sys.h()
    }
    /// τ of the start of period n.
    pub fn period_start(&self, n: u64) -> f64 {
        self.sys.period_start(n)
    }

    /// Integrates period n (steps k = 0 … N_s − 1) from `s`, feeding `obs` after every
    /// completed step and at the period end, carrying each vector of `tangents` along. On
    /// a stop, `s` and the tangents hold the state before the failing step; an observer's
    /// stop at the period end leaves them at the end of the period.
    // `!(|x| <= bound)` is true for NaN too: a NaN state diverged.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn period<O: Observer<S> + ?Sized>(
        &mut self,
        n: u64,
        s: &mut State,
        tangents: &mut [State],
        obs: &mut O,
    ) -> Result<(), Stop> {
        self.sys.prepare(n);
        let ns = self.sys.steps_per_period();
        let h = self.sys.h();
        let hh = 0.5 * h;
        let h6 = h / 6.0;
        let bound = self.sys.bound();
        let base = n * ns as u64;
        let sys = &self.sys;
        for k in 0..ns {
            let tau0 = ((base + k as u64) as f64) * h;
            let i = 2 * k;
            let fail = |reason| Err(Stop { reason, tau: tau0 });

            let mut k1 = [0.0; N_STATE];
            let mut k2 = [0.0; N_STATE];
            let mut k3 = [0.0; N_STATE];
            let mut k4 = [0.0; N_STATE];
            let mut s2 = [0.0; N_STATE];
            let mut s3 = [0.0; N_STATE];
            let mut s4 = [0.0; N_STATE];
            let (st0, st1, st2) = (sys.stage(k, i), sys.stage(k, i + 1), sys.stage(k, i + 2));
            let e0 = sys.eval_at(st0, s, &mut k1);
            if let Some(r) = sys.stop(&e0) {
                return fail(r);
            }
            for j in 0..N_STATE {
                s2[j] = s[j] + hh * k1[j];
            }
            if let Some(r) = sys.stop(&sys.eval_at(st1, &s2, &mut k2)) {
                return fail(r);
            }
            for j in 0..N_STATE {
                s3[j] = s[j] + hh * k2[j];
            }
            if let Some(r) = sys.stop(&sys.eval_at(st1, &s3, &mut k3)) {
                return fail(r);
            }
            for j in 0..N_STATE {
                s4[j] = s[j] + h * k3[j];
            }
            if let Some(r) = sys.stop(&sys.eval_at(st2, &s4, &mut k4)) {
                return fail(r);
            }
            let mut next = [0.0; N_STATE];
            let mut bad = false;
            for j in 0..N_STATE {
                next[j] = s[j] + h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
                bad |= !(next[j].abs() <= bound);
            }
            if bad {
                return fail(StopReason::Diverged);
            }
            let stages = [(st0, &*s), (st1, &s2), (st1, &s3), (st2, &s4)];
            for v in tangents.iter_mut() {
                rk4_tangent(v, h, |c, w| {
                    let (sc, xc) = stages[c];
                    jvp_at(sys, sc, xc, w)
                });
            }
            let tau_end = ((base + k as u64 + 1) as f64) * h;
            let start = StepStart { k, tau: tau0, tau_end, state: s, eval: &e0 };
            obs.step(&start, &next, tangents);
            *s = next;
        }
        let end = PeriodEnd { n, tau: self.sys.period_start(n + 1), state: s, system: &self.sys };
        match obs.period_end(&end, tangents) {
            ControlFlow::Continue(()) => Ok(()),
            ControlFlow::Break(reason) => Err(Stop { reason, tau: end.tau }),
        }
    }
}
