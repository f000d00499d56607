//! The gear-bearing model of MODEL.md sections 1–9 as a [`System`] on the RK4 grid of
//! section 10.
//!
//! Step k of a period has λ = −1 for k < N_s/2, else +1; its stages sit at φ = (k + c)/N_s.
//! Those stage points form a grid of 2·N_s + 1 half-steps per period, so the time terms
//! are filled once per period on that grid (the fractal cosines and shaft angles by
//! phasor rotation, re-anchored from exact values at every period start; the
//! mesh-periodic terms from a per-job table) and the phase terms once per table change.

use super::{LaneSystem, StopReason, System};
use crate::model::params::RunSettings;
use crate::model::rhs::{rhs_core, MeshEval, PhaseTerms, RhsCoeffs, TimeTerms};
use crate::model::scalar::{F64x, Real, Scalar};
use crate::model::tables::PhaseTable;
use crate::model::{Model, N_STATE};
use std::f64::consts::PI;

/// A rotating unit phasor (cos θ, sin θ) advanced by a fixed angle.
#[derive(Debug, Clone, Copy, Default)]
struct Phasor {
    c: f64,
    s: f64,
    rc: f64,
    rs: f64,
}

impl Phasor {
    fn new(step: f64) -> Self {
        let (rs, rc) = step.sin_cos();
        Phasor { c: 1.0, s: 0.0, rc, rs }
    }
    fn anchor(&mut self, theta: f64) {
        let (s, c) = theta.sin_cos();
        self.c = c;
        self.s = s;
    }
    #[inline(always)]
    fn advance(&mut self) {
        let c = self.c * self.rc - self.s * self.rs;
        self.s = self.s * self.rc + self.c * self.rs;
        self.c = c;
    }
}

/// A fresh table stamp (never 0, which no fill has).
fn next_stamp() -> u64 {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
    NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

/// The gear-bearing system of one job: the model and its time and phase terms on the
/// half-step grid of the current period.
#[derive(Debug, Clone)]
pub struct GearSystem {
    model: Model,
    ns: usize,
    /// N_s/2, the first step with λ = +1 (kept so no step divides)
    half: usize,
    nw: usize,
    h: f64,
    /// (k̄_h, drive) on the half-step grid of a period, fixed for the job
    mesh_terms: Vec<(f64, f64)>,
    /// all time terms on the half-step grid of `filled` period
    time: Vec<TimeTerms>,
    filled: Option<u64>,
    /// Γ, H̄, c̄_Δ on the half-step grid
    phase: Vec<PhaseTerms>,
    /// which fill of `time` and of `phase` they hold, unique in the process (so the lane
    /// engine copies a table into its batch only when it changed)
    time_stamp: u64,
    phase_stamp: u64,
    /// fractal phasors (cos, sin) and their half-step rotations, structure of arrays
    fr_c: Vec<f64>,
    fr_s: Vec<f64>,
    fr_rc: Vec<f64>,
    fr_rs: Vec<f64>,
    shaft1: Phasor,
    shaft2: Phasor,
}

/// A step-count error: N_s must be even, ≥ 16 and a multiple of 2·N_w (section 10).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("steps_per_period = {ns}: must be an even whole number >= 16 and a multiple of 2·N_w = {}", 2 * nw)]
pub struct StepCountError {
    /// the steps per period asked for
    pub ns: usize,
    /// the bins per period asked for
    pub nw: usize,
}

impl StepCountError {
    /// `Err` unless N_s is even, ≥ 16 and a multiple of 2·N_w: the one place that rule is written.
    pub fn check(ns: u64, nw: u64) -> Result<(), StepCountError> {
        if nw == 0 || ns < 16 || ns % (2 * nw) != 0 {
            return Err(StepCountError { ns: ns as usize, nw: nw as usize });
        }
        Ok(())
    }
}

impl GearSystem {
    /// The system of `model` with `run.steps_per_period` steps per period and `run.N_w`
    /// bins; tables start empty (System I).
    pub fn new(model: &Model, run: &RunSettings) -> Result<Self, StepCountError> {
        StepCountError::check(run.steps_per_period as u64, run.N_w as u64)?;
        let ns = run.steps_per_period as usize;
        let nw = run.N_w as usize;
        let h = model.d.period / ns as f64;
        let grid = 2 * ns + 1;
        let mesh_terms = (0..grid).map(|i| TimeTerms::mesh_part(model, 2.0 * PI * i as f64 / (2 * ns) as f64)).collect();
        let nt = model.fractal.gamma_n.len();
        let (fr_rs, fr_rc): (Vec<f64>, Vec<f64>) = (0..nt).map(|n| model.fractal.phase(n, 0.5 * h).sin_cos()).unzip();
        let mut g = GearSystem {
            model: model.clone(),
            ns,
            half: ns / 2,
            nw,
            h,
            mesh_terms,
            time: vec![TimeTerms::default(); grid],
            filled: None,
            phase: vec![PhaseTerms::default(); grid],
            time_stamp: 0,
            phase_stamp: 0,
            fr_c: vec![1.0; nt],
            fr_s: vec![0.0; nt],
            fr_rc,
            fr_rs,
            shaft1: Phasor::new(model.d.omega1 * 0.5 * h),
            shaft2: Phasor::new(model.d.omega2 * 0.5 * h),
        };
        g.set_tables(&PhaseTable::default(), &PhaseTable::default());
        Ok(g)
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }
    /// Bins per period N_w.
    pub fn bins(&self) -> usize {
        self.nw
    }

    /// Sets the wear table H̄ and the thermal compliance table c̄_Δ (section 9; empty = none).
    pub fn set_tables(&mut self, wear: &PhaseTable, compliance: &PhaseTable) {
        let grid = 2 * self.ns;
        for i in 0..=grid {
            let phi = i as f64 / grid as f64;
            self.phase[i] = PhaseTerms::at(&self.model, phi, wear, compliance);
        }
        self.phase_stamp = next_stamp();
    }

    /// The half backlash b̄ = max(b̄0 + z̄ + H̄, 0) at half-step i of the prepared period
    /// (section 4): where the mesh's contact state changes (Xh = ±b̄).
    pub fn backlash_at(&self, i: usize) -> f64 {
        crate::model::backlash::half_backlash(self.model.rc.b0, self.time[i].z, self.phase[i].wear)
    }

    /// λ of every step before `half()`: −1; from it on: +1.
    pub fn half(&self) -> usize {
        self.half
    }

    /// The time terms and phase terms at half-step i of period n.
    pub fn stage_terms(&mut self, n: u64, i: usize) -> (TimeTerms, PhaseTerms) {
        self.prepare(n);
        (self.time[i], self.phase[i])
    }

    /// λ of step k: −1 before the pitch point, +1 after (section 3).
    #[inline(always)]
    fn lambda(&self, k: usize) -> f64 {
        if k < self.half {
            -1.0
        } else {
            1.0
        }
    }
}

impl System for GearSystem {
    type Eval = MeshEval;

    fn steps_per_period(&self) -> usize {
        self.ns
    }
    fn h(&self) -> f64 {
        self.h
    }

    fn prepare(&mut self, n: u64) {
        if self.filled == Some(n) {
            return;
        }
        let tau0 = self.period_start(n);
        let f = &self.model.fractal;
        for j in 0..self.fr_c.len() {
            (self.fr_s[j], self.fr_c[j]) = f.phase(j, tau0).sin_cos();
        }
        self.shaft1.anchor(self.model.d.omega1 * tau0);
        self.shaft2.anchor(self.model.d.omega2 * tau0);
        let c = &self.model.c;
        let nt = self.fr_c.len();
        let (fc, fs) = (&mut self.fr_c[..nt], &mut self.fr_s[..nt]);
        let (rc, rs, w) = (&self.fr_rc[..nt], &self.fr_rs[..nt], &f.weight[..nt]);
        for (slot, &(kh, drive)) in self.time.iter_mut().zip(&self.mesh_terms) {
            let mut z = 0.0;
            for j in 0..nt {
                z += w[j] * fc[j];
            }
            for j in 0..nt {
                let c = fc[j] * rc[j] - fs[j] * rs[j];
                fs[j] = fs[j] * rc[j] + fc[j] * rs[j];
                fc[j] = c;
            }
            *slot = TimeTerms {
                kh,
                drive,
                unb_px: c.unb_p * self.shaft1.c,
                unb_py: c.unb_p * self.shaft1.s,
                unb_gx: c.unb_g * self.shaft2.c,
                unb_gy: -c.unb_g * self.shaft2.s,
                z: f.amplitude * z,
            };
            self.shaft1.advance();
            self.shaft2.advance();
        }
        self.filled = Some(n);
        self.time_stamp = next_stamp();
    }

    type Stage<'a> = (&'a TimeTerms, &'a PhaseTerms, f64);

    #[inline(always)]
    fn stage(&self, k: usize, i: usize) -> Self::Stage<'_> {
        (&self.time[i], &self.phase[i], self.lambda(k))
    }

    #[inline(always)]
    fn eval_at<T: Scalar<R = f64>>(
        &self,
        (tt, pt, lambda): Self::Stage<'_>,
        s: &[T; N_STATE],
        ds: &mut [T; N_STATE],
    ) -> MeshEval {
        rhs_core(&self.model.rc, tt, pt, lambda, s, ds)
    }

    #[inline(always)]
    fn stop(&self, e: &MeshEval) -> Option<StopReason> {
        (e.ecc2 >= 1.0).then_some(StopReason::BearingContact)
    }
}

// Lane columns of the right-hand side's structs: each field one `F64x<L>`.
macro_rules! soa_columns {
    ($name:ident { $($f:ident),* }) => {
        impl<const L: usize> $name<F64x<L>> {
            /// Writes one job's values into lane l.
            #[inline(always)]
            pub(crate) fn set_lane(&mut self, l: usize, v: &$name) {
                $(self.$f.0[l] = v.$f;)*
            }
        }
        impl $name {
            /// These values in every lane.
            pub(crate) fn splat<const L: usize>(&self) -> $name<F64x<L>> {
                $name { $($f: F64x::splat(self.$f)),* }
            }
        }
    };
}
soa_columns!(TimeTerms { kh, drive, unb_px, unb_py, unb_gx, unb_gy, z });
soa_columns!(PhaseTerms { lever, wear, compliance });
soa_columns!(RhsCoeffs {
    b0,
    zeta_h,
    mu,
    k_i,
    clearance_ratio,
    inv_m1,
    inv_mp,
    inv_m2,
    inv_mg,
    two_z1,
    two_z2,
    two_zp,
    two_zg,
    vel1,
    vel2,
    film1,
    film2,
    w1,
    wp,
    w2,
    wg
});

/// The terms of one half-step in lanes: the period's time terms and the contact point's
/// phase terms.
#[derive(Debug, Clone, Copy)]
pub struct GearTerms<R = f64> {
    /// the time terms
    pub tt: TimeTerms<R>,
    /// the phase terms
    pub pt: PhaseTerms<R>,
}

/// The job's constants in lanes: the right-hand side's coefficients and N_s/2 (λ = −1 for
/// the steps before it).
#[derive(Debug, Clone, Copy)]
pub struct GearConsts<R = f64> {
    /// section 6's coefficients
    pub rc: RhsCoeffs<R>,
    /// N_s/2 as a real
    pub half: R,
}

impl LaneSystem for GearSystem {
    type Consts<R: Real> = GearConsts<R>;
    type Terms<R: Real> = GearTerms<R>;
    type Learned<R: Real> = MeshEval<R>;

    fn consts(&self) -> GearConsts {
        GearConsts { rc: self.model.rc, half: self.half as f64 }
    }
    fn terms(&self, i: usize) -> GearTerms {
        GearTerms { tt: self.time[i], pt: self.phase[i] }
    }
    fn stamp(&self) -> Option<(u64, u64)> {
        Some((self.time_stamp, self.phase_stamp))
    }
    #[inline(always)]
    fn eval_terms<T: Scalar>(
        c: &GearConsts<T::R>,
        t: &GearTerms<T::R>,
        k: usize,
        s: &[T; N_STATE],
        ds: &mut [T; N_STATE],
    ) -> MeshEval<T::R> {
        // λ of section 3: −1 before the pitch point (k < N_s/2), +1 after; exact either way
        let before = <T::R as Real>::splat(k as f64).lt(c.half);
        let lambda = <T::R as Real>::select(before, <T::R as Real>::splat(-1.0), <T::R as Real>::splat(1.0));
        rhs_core(&c.rc, &t.tt, &t.pt, lambda, s, ds)
    }
    #[inline(always)]
    fn stops<R: Real>(e: &MeshEval<R>) -> R::Mask {
        e.ecc2.ge(R::splat(1.0))
    }
    #[inline(always)]
    fn learned_lane<const L: usize>(e: &MeshEval<F64x<L>>, l: usize) -> MeshEval {
        MeshEval { mesh_force: e.mesh_force.0[l], contact_force: e.contact_force.0[l], ecc2: e.ecc2.0[l] }
    }
    fn splat_consts<const L: usize>(v: &GearConsts) -> GearConsts<F64x<L>> {
        GearConsts { rc: v.rc.splat(), half: F64x::splat(v.half) }
    }
    fn splat_terms<const L: usize>(v: &GearTerms) -> GearTerms<F64x<L>> {
        GearTerms { tt: v.tt.splat(), pt: v.pt.splat() }
    }
    #[inline(always)]
    fn set_consts<const L: usize>(dst: &mut GearConsts<F64x<L>>, l: usize, v: &GearConsts) {
        dst.rc.set_lane(l, &v.rc);
        dst.half.0[l] = v.half;
    }
    #[inline(always)]
    fn set_terms<const L: usize>(dst: &mut GearTerms<F64x<L>>, l: usize, v: &GearTerms) {
        dst.tt.set_lane(l, &v.tt);
        dst.pt.set_lane(l, &v.pt);
    }
}
