//! Classical RK4 with a fixed number of steps per period, MODEL.md section 10, for any
//! [`System`]. Stage c ∈ {0, ½, ½, 1} of step k of period n sits at
//! τ = ((n·N_s + k) + c)·h, i.e. on half-step 2k + 2c of the period, where the system
//! keeps its stage terms. The driver stores no trajectory: it feeds an [`Observer`] the
//! start and end of every step and the end of every period, and carries the tangent
//! vectors along with RK4 on the variational equation at the same stages.

use super::observer::{Observer, PeriodEnd, StepStart};
use super::tangent::{jvp_at, rk4_tangent};
use super::{Stop, StopReason, System};
use crate::model::scalar::Real;
use crate::model::{State, N_STATE};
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
    pub fn period<O: Observer<S> + ?Sized>(
        &mut self,
        n: u64,
        s: &mut State,
        tangents: &mut [State],
        obs: &mut O,
    ) -> Result<(), Stop> {
        ready(self.period_with(n, s, tangents, obs, &OneJob))
    }

    /// [`Rk4::period`] with the steps taken by `engine`: [`OneJob`] steps this job alone,
    /// a lane engine (`integrate::lanes`) hands each step to a batch of jobs advanced
    /// together and waits for it. Everything else, the observers included, is this code.
    pub async fn period_with<O: Observer<S> + ?Sized, E: StepEngine<S> + ?Sized>(
        &mut self,
        n: u64,
        s: &mut State,
        tangents: &mut [State],
        obs: &mut O,
        engine: &E,
    ) -> Result<(), Stop> {
        self.sys.prepare(n);
        let ns = self.sys.steps_per_period();
        let h = self.sys.h();
        let base = n * ns as u64;
        let sys = &self.sys;
        engine.begin(sys, s, tangents);
        for k in 0..ns {
            let tau0 = ((base + k as u64) as f64) * h;
            let lend = obs.wants_tangents(k);
            let (next, e0) = engine.step(sys, k, s, tangents, lend).await.map_err(|reason| Stop { reason, tau: tau0 })?;
            let tau_end = ((base + k as u64 + 1) as f64) * h;
            let start = StepStart { k, tau: tau0, tau_end, state: s, eval: &e0 };
            obs.step(&start, &next, tangents);
            if lend {
                engine.put_tangents(tangents);
            }
            *s = next;
        }
        engine.end(tangents);
        let end = PeriodEnd { n, tau: self.sys.period_start(n + 1), state: s, system: &self.sys };
        match obs.period_end(&end, tangents) {
            ControlFlow::Continue(()) => Ok(()),
            ControlFlow::Break(reason) => Err(Stop { reason, tau: end.tau }),
        }
    }
}

/// What one RK4 step produced: the end state and the first stage's evaluation, or why
/// it stopped (the state and tangents are then left as they were).
pub type StepResult<E> = Result<(State, E), StopReason>;

/// Who takes a step of period `n`: the job itself ([`OneJob`]) or a batch of jobs in lanes.
///
/// A period is `begin`, its steps, `end`. Between `begin` and `end` an engine may keep the
/// job's state and tangent vectors itself (a lane engine keeps them in its batch's
/// columns): `s` is then what the job last saw, and `tangents` is current only after
/// `end`, after a failed step, and after a step asked with `lend` (the observer reads
/// them there), whose changes `put_tangents` hands back.
#[allow(async_fn_in_trait)]
pub trait StepEngine<S: System> {
    /// The period starts from `s` with `tangents` (prepared: its stage terms are current).
    #[inline(always)]
    fn begin(&self, _sys: &S, _s: &State, _tangents: &[State]) {}
    /// Step k of the prepared period from `s`, the tangents carried along; with `lend`,
    /// `tangents` holds them after it.
    async fn step(&self, sys: &S, k: usize, s: &State, tangents: &mut [State], lend: bool) -> StepResult<S::Eval>;
    /// The tangents an observer changed after a step asked with `lend`.
    #[inline(always)]
    fn put_tangents(&self, _tangents: &[State]) {}
    /// The period's steps are done: `tangents` gets their values.
    #[inline(always)]
    fn end(&self, _tangents: &mut [State]) {}
}

/// The scalar engine: the step is computed at once by [`scalar_step`], in place.
#[derive(Debug, Clone, Copy, Default)]
pub struct OneJob;

impl<S: System> StepEngine<S> for OneJob {
    #[inline(always)]
    async fn step(&self, sys: &S, k: usize, s: &State, tangents: &mut [State], _lend: bool) -> StepResult<S::Eval> {
        scalar_step(sys, k, s, tangents)
    }
}

/// Runs a future that never waits (a job on [`OneJob`]) to its end.
pub fn ready<F: std::future::Future>(f: F) -> F::Output {
    let mut f = std::pin::pin!(f);
    match f.as_mut().poll(&mut std::task::Context::from_waker(std::task::Waker::noop())) {
        std::task::Poll::Ready(v) => v,
        std::task::Poll::Pending => unreachable!("a scalar step never waits"),
    }
}

/// The stage states of one RK4 step and its end state.
#[derive(Debug, Clone)]
pub struct Rk4Stages<R> {
    /// the states of stages 0–3 (s, s + h/2·k1, s + h/2·k2, s + h·k3)
    pub x: [[R; N_STATE]; 4],
    /// s + h/6·(k1 + 2·k2 + 2·k3 + k4)
    pub next: [R; N_STATE],
}

/// One classical RK4 step of size h from `s` into `out`, the one RK4 formula of the
/// code base, generic in the real type so lanes of jobs run it too: `f(c, x, dx)`
/// evaluates stage c ∈ {0, 1, 2, 3} at x, and a `Break` ends the step (false).
#[inline(always)]
pub fn rk4_step<R: Real>(
    s: &[R; N_STATE],
    h: R,
    out: &mut Rk4Stages<R>,
    mut f: impl FnMut(usize, &[R; N_STATE], &mut [R; N_STATE]) -> ControlFlow<()>,
) -> bool {
    let hh = h * 0.5;
    let h6 = h / 6.0;
    let z = [R::splat(0.0); N_STATE];
    let (mut k1, mut k2, mut k3, mut k4) = (z, z, z, z);
    let [x0, s2, s3, s4] = &mut out.x;
    *x0 = *s;
    if f(0, s, &mut k1).is_break() {
        return false;
    }
    crate::each_state!(j => {
        s2[j] = s[j] + k1[j] * hh;
    });
    if f(1, s2, &mut k2).is_break() {
        return false;
    }
    crate::each_state!(j => {
        s3[j] = s[j] + k2[j] * hh;
    });
    if f(2, s3, &mut k3).is_break() {
        return false;
    }
    crate::each_state!(j => {
        s4[j] = s[j] + k3[j] * h;
    });
    if f(3, s4, &mut k4).is_break() {
        return false;
    }
    crate::each_state!(j => {
        out.next[j] = s[j] + (k1[j] + k2[j] * 2.0 + k3[j] * 2.0 + k4[j]) * h6;
    });
    true
}

/// Half-step offset of stage c within its step: stages 1 and 2 share the midpoint.
pub const STAGE_HALF_STEP: [usize; 4] = [0, 1, 1, 2];

/// Step k of the prepared period of `sys` from `s`, with its tangents: the trajectory by
/// [`rk4_step`] (stopping at the first stage the system's stop test rejects, then at a
/// state entry outside the bound), then each tangent vector through RK4 on the
/// variational equation at the same stages.
// `!(|x| <= bound)` is true for NaN too: a NaN state diverged.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
#[inline(always)]
pub fn scalar_step<S: System>(sys: &S, k: usize, s: &State, tangents: &mut [State]) -> StepResult<S::Eval> {
    let h = sys.h();
    let i = 2 * k;
    let st = [sys.stage(k, i), sys.stage(k, i + 1), sys.stage(k, i + 2)];
    let mut e0 = None;
    let mut stop = None;
    let mut out = Rk4Stages { x: [[0.0; N_STATE]; 4], next: [0.0; N_STATE] };
    let done = rk4_step(s, h, &mut out, |c, x, dx| {
        let e = sys.eval_at(st[STAGE_HALF_STEP[c]], x, dx);
        if c == 0 {
            e0 = Some(e);
        }
        match sys.stop(&e) {
            Some(r) => {
                stop = Some(r);
                ControlFlow::Break(())
            }
            None => ControlFlow::Continue(()),
        }
    });
    if !done {
        return Err(stop.expect("a step ends early only on a stop"));
    }
    let bound = sys.bound();
    let mut bad = false;
    for x in out.next {
        bad |= !(x.abs() <= bound);
    }
    if bad {
        return Err(StopReason::Diverged);
    }
    for v in tangents.iter_mut() {
        rk4_tangent(v, h, |c, w| jvp_at(sys, st[STAGE_HALF_STEP[c]], &out.x[c], w));
    }
    Ok((out.next, e0.expect("stage 0 ran")))
}
