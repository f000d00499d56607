//! RMS, mean and population standard deviation of the 9 coordinates over the end
//! states of every recorded step (MODEL.md section 11).

use super::{Observer, StepStart};
use crate::integrate::System;
use crate::model::State;

/// Running sums of each coordinate and its square.
#[derive(Debug, Clone, Default)]
pub struct CoordStats {
    n: u64,
    sum: [f64; 9],
    sq: [f64; 9],
}

/// RMS, mean and standard deviation of one coordinate (dimensionless).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Moments {
    /// root mean square
    pub rms: f64,
    /// mean
    pub mean: f64,
    /// population standard deviation
    pub std: f64,
}

impl CoordStats {
    /// Forgets every state seen (a new round).
    pub fn reset(&mut self) {
        *self = CoordStats::default();
    }
    /// Number of states seen.
    pub fn count(&self) -> u64 {
        self.n
    }
    /// Moments of every coordinate; `None` before the first step.
    pub fn moments(&self) -> Option<[Moments; 9]> {
        if self.n == 0 {
            return None;
        }
        let n = self.n as f64;
        let mut out = [Moments::default(); 9];
        for (i, o) in out.iter_mut().enumerate() {
            let mean = self.sum[i] / n;
            let ms = self.sq[i] / n;
            *o = Moments { rms: ms.sqrt(), mean, std: (ms - mean * mean).max(0.0).sqrt() };
        }
        Some(out)
    }
}

impl<S: System> Observer<S> for CoordStats {
    #[inline(always)]
    fn wants_tangents(&self, _k: usize) -> bool {
        false
    }
    #[inline]
    fn step(&mut self, _: &StepStart<S::Eval>, end: &State, _: &mut [State]) {
        self.n += 1;
        for (i, &x) in end.iter().take(9).enumerate() {
            self.sum[i] += x;
            self.sq[i] += x * x;
        }
    }
}
