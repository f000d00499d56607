//! The hook the RK4 driver calls (MODEL.md sections 9 and 11): an observer sees the start
//! and end of every completed step and the end of every period, with borrowed access to
//! the tangent vectors, and may ask the run to stop at a period end. It lives with the
//! driver that calls it, so `integrate` needs nothing of `observe`; the observers
//! themselves are in `observe/`, which re-exports these names.

use super::{StopReason, System};
use crate::model::State;
use std::ops::ControlFlow;

/// The start of a completed step: index in its period, start τ, start state and what the
/// system's first stage learned (the gear: mesh and contact force, section 9's binning point).
#[derive(Debug, Clone, Copy)]
pub struct StepStart<'a, E> {
    /// step index k in its period
    pub k: usize,
    /// τ of the step's start
    pub tau: f64,
    /// τ of the step's end (= the next step's start, computed the same way)
    pub tau_end: f64,
    /// the state at the step's start
    pub state: &'a State,
    /// the first stage's evaluation
    pub eval: &'a E,
}

/// The end of a completed period n: its τ (the Poincaré time of period n + 1's start), the
/// state there and the system, prepared for period n (half-step 2·N_s is this point).
#[derive(Debug, Clone, Copy)]
pub struct PeriodEnd<'a, S> {
    /// index of the period that ended
    pub n: u64,
    /// τ at the period end
    pub tau: f64,
    /// the state at the period end
    pub state: &'a State,
    /// the system, prepared for period n
    pub system: &'a S,
}

/// Something fed after every completed step and at every period end. Both hooks may
/// change the tangent vectors (the Lyapunov observer re-orthonormalises them); the period
/// hook may stop the run.
pub trait Observer<S: System> {
    /// A completed step: its start and its end state.
    #[inline(always)]
    fn step(&mut self, _start: &StepStart<S::Eval>, _end: &State, _tangents: &mut [State]) {}
    /// Whether [`Observer::step`] reads or changes the tangent vectors at step k (asked
    /// before the step; a lane engine hands them out only then). True unless an observer
    /// says otherwise, so one that forgets is slower, never wrong.
    #[inline(always)]
    fn wants_tangents(&self, _k: usize) -> bool {
        true
    }
    /// The end of period n; `Break` stops the run there.
    #[inline(always)]
    fn period_end(&mut self, _end: &PeriodEnd<S>, _tangents: &mut [State]) -> ControlFlow<StopReason> {
        ControlFlow::Continue(())
    }
}

impl<S: System> Observer<S> for () {
    #[inline(always)]
    fn wants_tangents(&self, _k: usize) -> bool {
        false
    }
}

impl<S: System, A: Observer<S> + ?Sized> Observer<S> for &mut A {
    #[inline(always)]
    fn step(&mut self, start: &StepStart<S::Eval>, end: &State, tangents: &mut [State]) {
        (**self).step(start, end, tangents);
    }
    #[inline(always)]
    fn wants_tangents(&self, k: usize) -> bool {
        (**self).wants_tangents(k)
    }
    #[inline(always)]
    fn period_end(&mut self, end: &PeriodEnd<S>, tangents: &mut [State]) -> ControlFlow<StopReason> {
        (**self).period_end(end, tangents)
    }
}

impl<S: System, A: Observer<S>, B: Observer<S>> Observer<S> for (A, B) {
    #[inline(always)]
    fn step(&mut self, start: &StepStart<S::Eval>, end: &State, tangents: &mut [State]) {
        self.0.step(start, end, tangents);
        self.1.step(start, end, tangents);
    }
    #[inline(always)]
    fn wants_tangents(&self, k: usize) -> bool {
        self.0.wants_tangents(k) || self.1.wants_tangents(k)
    }
    #[inline(always)]
    fn period_end(&mut self, end: &PeriodEnd<S>, tangents: &mut [State]) -> ControlFlow<StopReason> {
        self.0.period_end(end, tangents)?;
        self.1.period_end(end, tangents)
    }
}

impl<S: System, A: Observer<S>> Observer<S> for Option<A> {
    #[inline(always)]
    fn step(&mut self, start: &StepStart<S::Eval>, end: &State, tangents: &mut [State]) {
        if let Some(a) = self {
            a.step(start, end, tangents);
        }
    }
    #[inline(always)]
    fn wants_tangents(&self, k: usize) -> bool {
        self.as_ref().is_some_and(|a| a.wants_tangents(k))
    }
    #[inline(always)]
    fn period_end(&mut self, end: &PeriodEnd<S>, tangents: &mut [State]) -> ControlFlow<StopReason> {
        match self {
            Some(a) => a.period_end(end, tangents),
            None => ControlFlow::Continue(()),
        }
    }
}
