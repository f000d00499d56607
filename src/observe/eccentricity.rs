//! The largest journal eccentricity over the end states of every step (MODEL.md
//! section 11's `max_eccentricity`), fed in every period of a job.

use super::{Observer, StepStart};
use crate::integrate::GearSystem;
use crate::model::bearing::eccentricity2;
use crate::model::rhs::MeshEval;
use crate::model::{Model, State};

/// Running maximum of ε² (clearance units).
#[derive(Debug, Clone, Copy)]
pub struct MaxEccentricity {
    clearance_ratio: f64,
    max2: f64,
}

impl MaxEccentricity {
    /// Nothing seen yet (the maximum starts at 0).
    pub fn new(model: &Model) -> Self {
        MaxEccentricity { clearance_ratio: model.d.clearance_ratio, max2: 0.0 }
    }
    /// The largest eccentricity seen (clearance units).
    pub fn max(&self) -> f64 {
        self.max2.sqrt()
    }
}

impl Observer<GearSystem> for MaxEccentricity {
    #[inline(always)]
    fn wants_tangents(&self, _k: usize) -> bool {
        false
    }
    #[inline(always)]
    fn step(&mut self, _: &StepStart<MeshEval>, end: &State, _: &mut [State]) {
        self.max2 = self.max2.max(eccentricity2(self.clearance_ratio, end));
    }
}
