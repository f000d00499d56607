//! Binning of the contact force over the mesh phase (MODEL.md section 9) and the mesh
//! force statistics of System I's sampled period (section 11).

use super::{Observer, StepStart};
use crate::integrate::GearSystem;
use crate::model::rhs::MeshEval;
use crate::model::tables::PhaseTable;
use crate::model::State;

/// Accumulates P̄_c at step starts into N_w bins: step k of a period belongs to bin
/// ⌊k·N_w/N_s⌋; a bin's value is the mean over its steps (0 if it has none), section 9.
/// Also keeps mean, max and min of P̄ at the same step starts (section 11).
#[derive(Debug, Clone)]
pub struct ForceBins {
    ns: usize,
    sum: Vec<f64>,
    count: Vec<u64>,
    p_sum: f64,
    p_max: f64,
    p_min: f64,
    p_count: u64,
}

/// Mean, max and min of P̄ (dimensionless) at the binned step starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceStats {
    /// mean P̄
    pub mean: f64,
    /// largest P̄
    pub max: f64,
    /// smallest P̄
    pub min: f64,
}

impl ForceBins {
    /// Empty bins: `nw` bins of a period of `ns` steps.
    pub fn new(nw: usize, ns: usize) -> Self {
        ForceBins {
            ns,
            sum: vec![0.0; nw],
            count: vec![0; nw],
            p_sum: 0.0,
            p_max: f64::NEG_INFINITY,
            p_min: f64::INFINITY,
            p_count: 0,
        }
    }

    /// Forgets everything (a new round).
    pub fn reset(&mut self) {
        self.sum.iter_mut().for_each(|x| *x = 0.0);
        self.count.iter_mut().for_each(|x| *x = 0);
        self.p_sum = 0.0;
        self.p_max = f64::NEG_INFINITY;
        self.p_min = f64::INFINITY;
        self.p_count = 0;
    }

    /// The binned contact force table (dimensionless).
    pub fn table(&self) -> PhaseTable {
        PhaseTable::new(self.sum.iter().zip(&self.count).map(|(s, &c)| if c > 0 { s / c as f64 } else { 0.0 }).collect())
    }

    /// Mean, max, min of P̄; `None` before the first step.
    pub fn stats(&self) -> Option<ForceStats> {
        (self.p_count > 0).then(|| ForceStats { mean: self.p_sum / self.p_count as f64, max: self.p_max, min: self.p_min })
    }
}

impl Observer<GearSystem> for ForceBins {
    #[inline(always)]
    fn wants_tangents(&self, _k: usize) -> bool {
        false
    }
    #[inline]
    fn step(&mut self, st: &StepStart<MeshEval>, _end: &State, _: &mut [State]) {
        let j = PhaseTable::bin_of_step(st.k, self.sum.len(), self.ns);
        let e = st.eval;
        self.sum[j] += e.contact_force;
        self.count[j] += 1;
        self.p_sum += e.mesh_force;
        self.p_max = self.p_max.max(e.mesh_force);
        self.p_min = self.p_min.min(e.mesh_force);
        self.p_count += 1;
    }
}
