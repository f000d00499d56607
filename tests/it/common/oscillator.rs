//! Forced oscillators as `System`s for the oracle tests (tests/it/oracles.rs,
//! tests/it/regimes.rs): stage time of half-step i of period n is t = (n·steps + i/2)·h,
//! the same grid the gear's time terms live on.

use gearsweep::integrate::{StopReason, System};
use gearsweep::model::scalar::Scalar;
use gearsweep::model::N_STATE;

/// x'' + c·x' + a·x + b·x³ = F1·cos(ω1·t) + F2·cos(ω2·t) on `steps` steps per Poincaré
/// period 2π/ω1.
#[derive(Clone)]
pub struct Oscillator {
    c: f64,
    a: f64,
    b: f64,
    forces: [(f64, f64); 2],
    steps: usize,
    h: f64,
    /// the forcing on the half-steps of the prepared period
    f: Vec<f64>,
}

impl Oscillator {
    /// `steps` per period 2π/ω1 of the first forcing.
    pub fn new(c: f64, a: f64, b: f64, forces: [(f64, f64); 2], steps: usize) -> Self {
        let h = 2.0 * std::f64::consts::PI / forces[0].1 / steps as f64;
        Oscillator::with_h(c, a, b, forces, steps, h)
    }
    /// `steps` steps of `h` per Poincaré period.
    pub fn with_h(c: f64, a: f64, b: f64, forces: [(f64, f64); 2], steps: usize, h: f64) -> Self {
        Oscillator { c, a, b, forces, steps, h, f: vec![0.0; 2 * steps + 1] }
    }
    /// x'' + 2ζx' + x = F·cos(ω·t) with `steps` steps of `h` per period (F = 0: free).
    pub fn linear(zeta: f64, force: f64, omega: f64, steps: usize, h: f64) -> Self {
        Oscillator::with_h(2.0 * zeta, 1.0, 0.0, [(force, omega), (0.0, 1.0)], steps, h)
    }
    /// The double-well Duffing oscillator x'' + 0.3x' − x + x³ = γ·cos(1.2t), 200 steps per period.
    pub fn duffing(gamma: f64) -> Self {
        Oscillator::new(0.3, -1.0, 1.0, [(gamma, 1.2), (0.0, 1.0)], 200)
    }
    /// The hardening Duffing oscillator x'' + 0.1x' + x + 0.3x³ = 0.5·cos(ω·t), 200 steps
    /// per period: one resonance bent to the right, with a band of two stable periodic
    /// responses (jumps, hysteresis).
    pub fn hardening(omega: f64) -> Self {
        Oscillator::new(HARDENING.0, 1.0, HARDENING.1, [(HARDENING.2, omega), (0.0, 1.0)], 200)
    }
}

/// (c, b, F) of [`Oscillator::hardening`].
pub const HARDENING: (f64, f64, f64) = (0.1, 0.3, 0.5);

impl System for Oscillator {
    type Eval = ();
    type Stage<'a> = f64;
    fn dim(&self) -> usize {
        2
    }
    fn steps_per_period(&self) -> usize {
        self.steps
    }
    fn h(&self) -> f64 {
        self.h
    }
    fn prepare(&mut self, n: u64) {
        let t0 = self.period_start(n);
        for (i, f) in self.f.iter_mut().enumerate() {
            let t = t0 + i as f64 * 0.5 * self.h;
            *f = self.forces.iter().map(|&(a, w)| a * (w * t).cos()).sum();
        }
    }
    fn stage(&self, _: usize, i: usize) -> f64 {
        self.f[i]
    }
    fn eval_at<T: Scalar>(&self, f: f64, s: &[T; N_STATE], ds: &mut [T; N_STATE]) {
        ds[0] = s[1];
        ds[1] = -(s[1] * self.c) - s[0] * self.a - s[0] * s[0] * s[0] * self.b + f;
    }
    fn stop(&self, _: &()) -> Option<StopReason> {
        None
    }
}
