//! Poincaré points (MODEL.md section 11): the state at the end of every recorded period,
//! i.e. at the start of the next, τ = (n + 1)·T̄.

use super::{Observer, PeriodEnd};
use crate::integrate::{StopReason, System};
use crate::model::State;
use std::ops::ControlFlow;

/// A Poincaré point: the recorded period (or round) index k, τ and the state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoincarePoint {
    /// index of the recorded period (0 = the first one recorded)
    pub k: u32,
    /// τ of the section
    pub tau: f64,
    /// the state there
    pub state: State,
}

/// Collects one point per recorded period end.
#[derive(Debug, Clone, Default)]
pub struct Poincare {
    /// the points so far
    pub points: Vec<PoincarePoint>,
}

impl Poincare {
    /// Room for `periods` points reserved up front.
    pub fn with_capacity(periods: usize) -> Self {
        Poincare { points: Vec::with_capacity(periods) }
    }
}

impl<S: System> Observer<S> for Poincare {
    #[inline(always)]
    fn wants_tangents(&self, _k: usize) -> bool {
        false
    }
    fn period_end(&mut self, end: &PeriodEnd<S>, _: &mut [State]) -> ControlFlow<StopReason> {
        let k = self.points.len() as u32;
        self.points.push(PoincarePoint { k, tau: end.tau, state: *end.state });
        ControlFlow::Continue(())
    }
}
