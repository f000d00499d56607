//! Classical RK4 with a fixed number of steps per mesh period, MODEL.md section 10.
//!
//! Stage c ∈ {0, ½, ½, 1} of step k of period n sits at τ = ((n·N_s + k) + c)·h,
//! φ = (k + c)/N_s and λ = −1 for k < N_s/2, else +1. Those stage points form a grid of
//! 2·N_s + 1 half-steps per period, so the time terms are filled once per period on
//! that grid (the fractal cosines and shaft angles by phasor rotation, re-anchored from
//! exact values at every period start; the mesh-periodic terms from a per-job table) and
//! the phase terms once per table change. The stepper stores no trajectory: it feeds an
//! observer the start and end of every step.

use crate::integrate::tangent::{jvp, rk4_tangent};
use crate::model::params::RunSettings;
use crate::model::rhs::{rhs_core, MeshEval, PhaseTerms, TimeTerms};
use crate::model::tables::PhaseTable;
use crate::model::{Model, State, N_STATE};
use crate::observe::{StepObserver, StepStart};
use std::f64::consts::PI;

/// Why a run ended (section 10). `Panic` is assigned by the sweep executor; `NonFinite`
/// by the job when a reduction (wear, flash temperature, a force, an exponent) came out
/// infinite or NaN; `Interrupted` marks a job cancelled by a signal, never written (the
/// job runs again on `--resume`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Ok,
    BearingContact,
    Diverged,
    NonFinite,
    Panic,
    Interrupted,
}

impl Status {
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::BearingContact => "bearing_contact",
            Status::Diverged => "diverged",
            Status::NonFinite => "non_finite",
            Status::Panic => "panic",
            Status::Interrupted => "interrupted",
        }
    }
}

/// A stopped run: its status and the start τ of the step that failed (section 10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stop {
    pub status: Status,
    pub tau: f64,
}

/// Divergence bound of section 10.
pub const DIVERGENCE_BOUND: f64 = 1e6;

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

/// The fixed-step RK4 integrator of section 10 for one job.
#[derive(Debug, Clone)]
pub struct Stepper {
    model: Model,
    ns: usize,
    nw: usize,
    h: f64,
    /// (k̄_h, drive) on the half-step grid of a period, fixed for the job
    mesh_terms: Vec<(f64, f64)>,
    /// all time terms on the half-step grid of `filled` period
    time: Vec<TimeTerms>,
    filled: Option<u64>,
    /// Γ, H̄, c̄_Δ on the half-step grid
    phase: Vec<PhaseTerms>,
    /// fractal phasors (cos, sin) and their half-step rotations, structure of arrays
    fr_c: Vec<f64>,
    fr_s: Vec<f64>,
    fr_rc: Vec<f64>,
    fr_rs: Vec<f64>,
    shaft1: Phasor,
    shaft2: Phasor,
    max_ecc2: f64,
    steps: u64,
}

/// A step-count error: N_s must be even, ≥ 16 and a multiple of 2·N_w (section 10).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("steps_per_period = {ns}: must be an even whole number >= 16 and a multiple of 2·N_w = {}", 2 * nw)]
pub struct StepCountError {
    pub ns: usize,
    pub nw: usize,
}

impl Stepper {
    /// A stepper for `model` with `run.steps_per_period` steps per period and
    /// `run.N_w` bins; tables start empty (System I).
    pub fn new(model: &Model, run: &RunSettings) -> Result<Self, StepCountError> {
        let ns = run.steps_per_period as usize;
        let nw = run.N_w as usize;
        if nw == 0 || ns < 16 || ns % (2 * nw) != 0 {
            return Err(StepCountError { ns, nw });
        }
        let h = model.d.period / ns as f64;
        let grid = 2 * ns + 1;
        let mesh_terms = (0..grid).map(|i| TimeTerms::mesh_part(model, 2.0 * PI * i as f64 / (2 * ns) as f64)).collect();
        let nt = model.fractal.gamma_n.len();
        let (fr_rs, fr_rc): (Vec<f64>, Vec<f64>) = (0..nt).map(|n| model.fractal.phase(n, 0.5 * h).sin_cos()).unzip();
        let mut st = Stepper {
            model: model.clone(),
            ns,
            nw,
            h,
            mesh_terms,
            time: vec![TimeTerms::default(); grid],
            filled: None,
            phase: vec![PhaseTerms::default(); grid],
            fr_c: vec![1.0; nt],
            fr_s: vec![0.0; nt],
            fr_rc,
            fr_rs,
            shaft1: Phasor::new(model.d.omega1 * 0.5 * h),
            shaft2: Phasor::new(model.d.omega2 * 0.5 * h),
            max_ecc2: 0.0,
            steps: 0,
        };
        st.set_tables(&PhaseTable::default(), &PhaseTable::default());
        Ok(st)
    }

    pub fn model(&self) -> &Model {
        &self.model
    }
    /// Steps per period N_s.
    pub fn steps_per_period(&self) -> usize {
        self.ns
    }
    /// Bins per period N_w.
    pub fn bins(&self) -> usize {
        self.nw
    }
    /// Step h = T̄/N_s (τ units).
    pub fn h(&self) -> f64 {
        self.h
    }
    /// Largest journal eccentricity (clearance units) over the end states of every step so far.
    pub fn max_eccentricity(&self) -> f64 {
        self.max_ecc2.sqrt()
    }
    /// Completed steps so far.
    pub fn steps_taken(&self) -> u64 {
        self.steps
    }
    /// τ of the start of period n (the Poincaré time, section 11).
    pub fn period_start(&self, n: u64) -> f64 {
        ((n * self.ns as u64) as f64) * self.h
    }

    /// Sets the wear table H̄ and the thermal compliance table c̄_Δ (section 9; empty = none).
    pub fn set_tables(&mut self, wear: &PhaseTable, compliance: &PhaseTable) {
        let grid = 2 * self.ns;
        for i in 0..=grid {
            let phi = i as f64 / grid as f64;
            self.phase[i] = PhaseTerms::at(&self.model, phi, wear, compliance);
        }
    }

    /// The time terms and phase terms at half-step i of period n.
    pub fn stage_terms(&mut self, n: u64, i: usize) -> (TimeTerms, PhaseTerms) {
        self.fill_period(n);
        (self.time[i], self.phase[i])
    }

    fn fill_period(&mut self, n: u64) {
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
    }

    /// Integrates period n (steps k = 0 … N_s − 1) from `s`, feeding `obs` after every
    /// completed step and carrying each tangent vector in `tangents` along (RK4 on the
    /// variational equation with the same stages). On a stop, `s` and the tangents hold the
    /// state before the failing step.
    pub fn period<O: StepObserver + ?Sized>(
        &mut self,
        n: u64,
        s: &mut State,
        tangents: &mut [State],
        obs: &mut O,
    ) -> Result<(), Stop> {
        self.steps(n, 0..self.ns, s, tangents, obs)
    }

    /// Integrates steps `ks` (a sub-range of 0 … N_s − 1) of period n; see [`Self::period`].
    pub fn steps<O: StepObserver + ?Sized>(
        &mut self,
        n: u64,
        ks: std::ops::Range<usize>,
        s: &mut State,
        tangents: &mut [State],
        obs: &mut O,
    ) -> Result<(), Stop> {
        assert!(ks.end <= self.ns, "step range {ks:?} outside the period of {} steps", self.ns);
        self.fill_period(n);
        let ns = self.ns;
        let h = self.h;
        let hh = 0.5 * h;
        let h6 = h / 6.0;
        let base = n * ns as u64;
        let m = &self.model;
        for k in ks {
            let lambda = if k < ns / 2 { -1.0 } else { 1.0 };
            let tau0 = ((base + k as u64) as f64) * h;
            let i = 2 * k;
            let (t0, t1, t2) = (&self.time[i], &self.time[i + 1], &self.time[i + 2]);
            let (p0, p1, p2) = (&self.phase[i], &self.phase[i + 1], &self.phase[i + 2]);
            let stop = |e: &MeshEval| e.ecc2 >= 1.0;
            let bearing = Err(Stop { status: Status::BearingContact, tau: tau0 });

            let mut k1 = [0.0; N_STATE];
            let mut k2 = [0.0; N_STATE];
            let mut k3 = [0.0; N_STATE];
            let mut k4 = [0.0; N_STATE];
            let mut s2 = [0.0; N_STATE];
            let mut s3 = [0.0; N_STATE];
            let mut s4 = [0.0; N_STATE];
            let e0 = rhs_core(m, t0, p0, lambda, s, &mut k1);
            if stop(&e0) {
                return bearing;
            }
            for j in 0..N_STATE {
                s2[j] = s[j] + hh * k1[j];
            }
            if stop(&rhs_core(m, t1, p1, lambda, &s2, &mut k2)) {
                return bearing;
            }
            for j in 0..N_STATE {
                s3[j] = s[j] + hh * k2[j];
            }
            if stop(&rhs_core(m, t1, p1, lambda, &s3, &mut k3)) {
                return bearing;
            }
            for j in 0..N_STATE {
                s4[j] = s[j] + h * k3[j];
            }
            if stop(&rhs_core(m, t2, p2, lambda, &s4, &mut k4)) {
                return bearing;
            }
            let mut next = [0.0; N_STATE];
            let mut bad = false;
            for j in 0..N_STATE {
                next[j] = s[j] + h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
                bad |= !(next[j].abs() <= DIVERGENCE_BOUND);
            }
            if bad {
                return Err(Stop { status: Status::Diverged, tau: tau0 });
            }
            let stages = [(t0, p0, &*s), (t1, p1, &s2), (t1, p1, &s3), (t2, p2, &s4)];
            for v in tangents.iter_mut() {
                rk4_tangent(v, h, |c, w| {
                    let (tt, pt, sc) = stages[c];
                    jvp(m, tt, pt, lambda, sc, w)
                });
            }
            let tau_end = ((base + k as u64 + 1) as f64) * h;
            let start = StepStart { k, tau: tau0, tau_end, state: s, mesh_force: e0.mesh_force, contact_force: e0.contact_force };
            obs.step(&start, &next);
            *s = next;
            self.max_ecc2 = self.max_ecc2.max(m.ecc2(s));
            self.steps += 1;
        }
        Ok(())
    }
}
