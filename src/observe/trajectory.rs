//! Trajectory recording: `per_period` samples of the state per mesh period, taken at the
//! end of steps ⌊(i+1)·N_s/per_period⌋ − 1 (so the last sample is the period end).
//! Only this observer stores a trajectory.

use super::{Observer, StepStart};
use crate::integrate::System;
use crate::model::State;

#[derive(Debug, Clone, Default)]
/// Records `per_period` state samples per period of the recorded window.
pub struct TrajectoryRecorder {
    ns: usize,
    per_period: usize,
    next: usize,
    period: u32,
    started: bool,
    /// (recorded period index, τ, state)
    pub samples: Vec<(u32, f64, State)>,
}

impl TrajectoryRecorder {
    /// A recorder of `per_period` samples (at most `ns`) over `periods` periods, room reserved.
    pub fn new(per_period: usize, ns: usize, periods: usize) -> Self {
        let per_period = per_period.min(ns);
        TrajectoryRecorder {
            ns,
            per_period,
            next: 0,
            period: 0,
            started: false,
            samples: Vec::with_capacity(per_period * periods),
        }
    }
    fn target(&self, i: usize) -> usize {
        (i + 1) * self.ns / self.per_period - 1
    }
}

impl<S: System> Observer<S> for TrajectoryRecorder {
    #[inline(always)]
    fn wants_tangents(&self, _k: usize) -> bool {
        false
    }
    #[inline]
    fn step(&mut self, st: &StepStart<S::Eval>, end: &State, _: &mut [State]) {
        if self.per_period == 0 {
            return;
        }
        if st.k == 0 {
            if self.started {
                self.period += 1;
            }
            self.started = true;
            self.next = 0;
        }
        if self.next < self.per_period && st.k == self.target(self.next) {
            self.samples.push((self.period, st.tau_end, *end));
            self.next += 1;
        }
    }
}
