//! Integration on a fixed step grid (MODEL.md sections 10–11): the [`System`] trait for a
//! non-autonomous ODE whose stage terms live on a grid of half-steps per period, the one
//! classical RK4 driver [`Rk4`] that advances any such system with its tangent vectors,
//! and the gear-bearing system itself ([`GearSystem`]).

pub mod continuation;
pub mod floquet;
pub mod gear;
pub mod lanes;
pub mod observer;
pub mod oracles;
pub mod rk4;
pub mod shooting;
pub mod tangent;

pub use gear::{GearSystem, StepCountError};
pub use rk4::Rk4;

use crate::model::scalar::{F64x, Real, Scalar};
use crate::model::N_STATE;

/// Why an integration stopped (section 10). The integrator knows nothing of panics or of
/// reductions that are not finite: those are the job's and the sweep's statuses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StopReason {
    /// the system's stop test fired (the gear: a journal touched its bearing, ε ≥ 1)
    BearingContact,
    /// a state entry left [−bound, bound] or became NaN
    Diverged,
    /// the run was cancelled at a period boundary (SIGINT / SIGTERM)
    Interrupted,
}

/// A stopped integration: why, and the start τ of the step that failed (section 10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stop {
    /// why the integration stopped
    pub reason: StopReason,
    /// start τ of the failing step (the period start for an interruption)
    pub tau: f64,
}

/// Divergence bound of section 10.
pub const DIVERGENCE_BOUND: f64 = 1e6;

/// A non-autonomous ODE s' = f(τ, s) integrated on a fixed grid: `steps_per_period` RK4
/// steps of size `h` per period, stage c ∈ {0, ½, ½, 1} of step k sitting on half-step
/// i = 2k + 2c of the period. The state is always [`N_STATE`] long; a smaller system uses
/// its first [`System::dim`] entries and leaves the rest zero.
pub trait System {
    /// What one evaluation learned besides the derivative (the gear: mesh and contact force, ε²).
    type Eval: Copy;
    /// Entries of the state that belong to the system (≤ [`N_STATE`]).
    fn dim(&self) -> usize {
        N_STATE
    }
    /// Steps per period N_s.
    fn steps_per_period(&self) -> usize;
    /// Step size h (τ units).
    fn h(&self) -> f64;
    /// Makes the stage terms of the 2·N_s + 1 half-steps of period n current (cheap when
    /// they already are).
    fn prepare(&mut self, n: u64);
    /// The stage terms at half-step i of the prepared period for step k (the gear: its time
    /// and phase terms and λ), looked up once per stage point and shared by the trajectory
    /// and the tangent.
    type Stage<'a>: Copy
    where
        Self: 'a;
    /// The stage terms of half-step i for step k.
    fn stage(&self, k: usize, i: usize) -> Self::Stage<'_>;
    /// The right-hand side with the terms of one stage, generic in the number type (f64
    /// for the trajectory, dual numbers for the tangent).
    fn eval_at<T: Scalar<R = f64>>(&self, stage: Self::Stage<'_>, s: &[T; N_STATE], ds: &mut [T; N_STATE]) -> Self::Eval;
    /// The right-hand side at half-step i of the prepared period for step k.
    #[inline(always)]
    fn eval<T: Scalar<R = f64>>(&self, k: usize, i: usize, s: &[T; N_STATE], ds: &mut [T; N_STATE]) -> Self::Eval {
        self.eval_at(self.stage(k, i), s, ds)
    }
    /// Why a step whose stage evaluated to `e` must stop, if it must.
    fn stop(&self, e: &Self::Eval) -> Option<StopReason>;
    /// Largest |s_j| a finite trajectory may reach before it counts as diverged.
    fn bound(&self) -> f64 {
        DIVERGENCE_BOUND
    }
    /// τ of the start of period n (the Poincaré time, section 11).
    #[inline]
    fn period_start(&self, n: u64) -> f64 {
        ((n * self.steps_per_period() as u64) as f64) * self.h()
    }
}

/// A [`System`] whose jobs run in lanes (`integrate::lanes`): its right-hand side written
/// once over any number type, from per-job constants and per-half-step terms that the
/// lane engine keeps in its batch's columns, one lane per job. Its scalar
/// [`System::eval_at`] calls the same [`LaneSystem::eval_terms`], so a job gives the same
/// bits in a lane as alone.
pub trait LaneSystem: System {
    /// The job's constants over a real type (the gear: the coefficients of section 6).
    type Consts<R: Real>: Copy;
    /// The terms of one half-step over a real type (the gear: its time and phase terms).
    type Terms<R: Real>: Copy;
    /// What an evaluation learned, over a real type (the gear: the mesh forces and ε²).
    type Learned<R: Real>: Copy;
    /// The stop [`LaneSystem::stops`] stands for.
    const STOP: StopReason = StopReason::BearingContact;

    /// This job's constants.
    fn consts(&self) -> Self::Consts<f64>;
    /// Half-steps of the prepared period's terms (2·N_s + 1).
    fn half_steps(&self) -> usize {
        2 * self.steps_per_period() + 1
    }
    /// The terms at half-step i of the prepared period.
    fn terms(&self, i: usize) -> Self::Terms<f64>;
    /// Which fill of its constants and terms the system holds: equal stamps, equal values,
    /// so the engine copies them only when this changes. `None`: copied at every period.
    fn stamp(&self) -> Option<(u64, u64)> {
        None
    }
    /// The right-hand side of step k from constants `c` and half-step terms `t`, over any
    /// number type (f64 and dual numbers alone; `F64x<L>` and its duals in lanes).
    fn eval_terms<T: Scalar>(
        c: &Self::Consts<T::R>,
        t: &Self::Terms<T::R>,
        k: usize,
        s: &[T; N_STATE],
        ds: &mut [T; N_STATE],
    ) -> Self::Learned<T::R>;
    /// Lanes whose evaluation says stop (with [`LaneSystem::STOP`]).
    fn stops<R: Real>(e: &Self::Learned<R>) -> R::Mask;
    /// Lane l of a lane evaluation, as one job's.
    fn learned_lane<const L: usize>(e: &Self::Learned<F64x<L>>, l: usize) -> Self::Eval;
    /// Every lane `v` (for lanes no job has used).
    fn splat_consts<const L: usize>(v: &Self::Consts<f64>) -> Self::Consts<F64x<L>>;
    /// Every lane `v`.
    fn splat_terms<const L: usize>(v: &Self::Terms<f64>) -> Self::Terms<F64x<L>>;
    /// Writes one job's constants into lane l.
    fn set_consts<const L: usize>(dst: &mut Self::Consts<F64x<L>>, l: usize, v: &Self::Consts<f64>);
    /// Writes one job's half-step terms into lane l.
    fn set_terms<const L: usize>(dst: &mut Self::Terms<F64x<L>>, l: usize, v: &Self::Terms<f64>);
}
