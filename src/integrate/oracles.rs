//! Systems with known answers that the tests and the benchmarks run through the
//! production engine, alone and in lanes: forced oscillators (linear, Duffing), the
//! damped Mathieu equation and the Lorenz system. Each writes its right-hand side once,
//! over any number type ([`LaneSystem::eval_terms`]); its scalar [`System::eval_at`]
//! calls it, so a job gives the same bits in a lane as alone.
//!
//! Stage time of half-step i of period n is t = (n·steps + i/2)·h, the grid the gear's
//! time terms live on.

use super::{LaneSystem, StopReason, System};
use crate::model::scalar::{F64x, Real, Scalar};
use crate::model::N_STATE;
use std::f64::consts::PI;

/// A struct of named constants over a real type, with what a lane batch asks of it:
/// every field splat to all lanes (`splat`), or set in lane l (`set`).
macro_rules! lane_consts {
    ($(#[$m:meta])* $name:ident { $($f:ident),+ }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy)]
        pub struct $name<R> {
            $($f: R),+
        }
        impl $name<f64> {
            fn splat<const L: usize>(&self) -> $name<F64x<L>> {
                $name { $($f: F64x::splat(self.$f)),+ }
            }
        }
        impl<const L: usize> $name<F64x<L>> {
            fn set(&mut self, l: usize, v: &$name<f64>) {
                $(self.$f.0[l] = v.$f;)+
            }
        }
    };
}

/// The `LaneSystem` methods of a system with one real term per half-step, nothing
/// learned and no stop: its `consts` struct is made by [`lane_consts!`].
macro_rules! one_term_no_stop {
    ($consts:ident) => {
        fn stops<R: Real>(_: &()) -> R::Mask {
            never::<R>()
        }
        fn learned_lane<const L: usize>(_: &(), _: usize) {}
        fn splat_consts<const L: usize>(v: &$consts<f64>) -> $consts<F64x<L>> {
            v.splat()
        }
        fn splat_terms<const L: usize>(v: &f64) -> F64x<L> {
            F64x::splat(*v)
        }
        fn set_consts<const L: usize>(dst: &mut $consts<F64x<L>>, l: usize, v: &$consts<f64>) {
            dst.set(l, v)
        }
        fn set_terms<const L: usize>(dst: &mut F64x<L>, l: usize, v: &f64) {
            dst.0[l] = *v;
        }
    };
}

/// Lanes of no system stop: the all-false mask.
#[inline(always)]
fn never<R: Real>() -> R::Mask {
    R::splat(1.0).lt(R::splat(0.0))
}

/// x'' + c·x' + a·x + b·x³ = F1·cos(ω1·t) + F2·cos(ω2·t) on `steps` steps per Poincaré
/// period 2π/ω1.
#[derive(Debug, Clone)]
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
    fn eval_at<T: Scalar<R = f64>>(&self, f: f64, s: &[T; N_STATE], ds: &mut [T; N_STATE]) {
        Self::eval_terms(&self.consts(), &f, 0, s, ds)
    }
    fn stop(&self, _: &()) -> Option<StopReason> {
        None
    }
}

lane_consts! {
    /// The oscillator's constants (c, a, b) over a real type.
    OscillatorConsts { c, a, b }
}

impl LaneSystem for Oscillator {
    type Consts<R: Real> = OscillatorConsts<R>;
    type Terms<R: Real> = R;
    type Learned<R: Real> = ();
    fn consts(&self) -> OscillatorConsts<f64> {
        OscillatorConsts { c: self.c, a: self.a, b: self.b }
    }
    fn terms(&self, i: usize) -> f64 {
        self.f[i]
    }
    #[inline(always)]
    fn eval_terms<T: Scalar>(c: &OscillatorConsts<T::R>, f: &T::R, _: usize, s: &[T; N_STATE], ds: &mut [T; N_STATE]) {
        ds[0] = s[1];
        ds[1] = -(s[1] * c.c) - s[0] * c.a - s[0] * s[0] * s[0] * c.b + *f;
    }
    one_term_no_stop!(OscillatorConsts);
}

/// The damped Mathieu equation x'' + 2ζx' + (δ + ε cos t)x = 0, `steps` RK4 steps per
/// period 2π.
#[derive(Debug, Clone)]
pub struct Mathieu {
    zeta: f64,
    delta: f64,
    eps: f64,
    steps: usize,
    cos: Vec<f64>,
}

impl Mathieu {
    /// ζ, δ, ε, steps per period 2π.
    pub fn new(zeta: f64, delta: f64, eps: f64, steps: usize) -> Self {
        let h = 2.0 * PI / steps as f64;
        // cos t on the half-steps of any period (2π-periodic)
        let cos = (0..=2 * steps).map(|i| (i as f64 * 0.5 * h).cos()).collect();
        Mathieu { zeta, delta, eps, steps, cos }
    }
}

impl System for Mathieu {
    type Eval = ();
    type Stage<'a> = f64;
    fn dim(&self) -> usize {
        2
    }
    fn steps_per_period(&self) -> usize {
        self.steps
    }
    fn h(&self) -> f64 {
        2.0 * PI / self.steps as f64
    }
    fn prepare(&mut self, _: u64) {}
    fn stage(&self, _: usize, i: usize) -> f64 {
        self.cos[i]
    }
    fn eval_at<T: Scalar<R = f64>>(&self, c: f64, s: &[T; N_STATE], ds: &mut [T; N_STATE]) {
        Self::eval_terms(&self.consts(), &c, 0, s, ds)
    }
    fn stop(&self, _: &()) -> Option<StopReason> {
        None
    }
}

lane_consts! {
    /// The Mathieu equation's constants (2ζ, δ, ε) over a real type.
    MathieuConsts { two_zeta, delta, eps }
}

impl LaneSystem for Mathieu {
    type Consts<R: Real> = MathieuConsts<R>;
    type Terms<R: Real> = R;
    type Learned<R: Real> = ();
    fn consts(&self) -> MathieuConsts<f64> {
        MathieuConsts { two_zeta: 2.0 * self.zeta, delta: self.delta, eps: self.eps }
    }
    fn terms(&self, i: usize) -> f64 {
        self.cos[i]
    }
    fn stamp(&self) -> Option<(u64, u64)> {
        // constants and the cos table are fixed for the job
        Some((0, 0))
    }
    #[inline(always)]
    fn eval_terms<T: Scalar>(c: &MathieuConsts<T::R>, cos: &T::R, _: usize, s: &[T; N_STATE], ds: &mut [T; N_STATE]) {
        ds[0] = s[1];
        ds[1] = -(s[1] * c.two_zeta) - s[0] * (c.delta + c.eps * *cos);
    }
    one_term_no_stop!(MathieuConsts);
}

/// The Lorenz system (σ = 10, ρ = 28, β = 8/3) on a grid of `steps` steps of size h per
/// "period" (the renormalisation interval of its exponents).
#[derive(Debug, Clone)]
pub struct Lorenz {
    /// the step
    pub h: f64,
    /// steps per period
    pub steps: usize,
}

impl System for Lorenz {
    type Eval = ();
    fn dim(&self) -> usize {
        3
    }
    fn steps_per_period(&self) -> usize {
        self.steps
    }
    fn h(&self) -> f64 {
        self.h
    }
    fn prepare(&mut self, _: u64) {}
    type Stage<'a> = ();
    fn stage(&self, _: usize, _: usize) {}
    fn eval_at<T: Scalar<R = f64>>(&self, _: (), s: &[T; N_STATE], ds: &mut [T; N_STATE]) {
        Self::eval_terms(&(), &(), 0, s, ds)
    }
    fn stop(&self, _: &()) -> Option<StopReason> {
        None
    }
}

impl LaneSystem for Lorenz {
    type Consts<R: Real> = ();
    type Terms<R: Real> = ();
    type Learned<R: Real> = ();
    fn consts(&self) {}
    fn terms(&self, _: usize) {}
    fn stamp(&self) -> Option<(u64, u64)> {
        Some((0, 0))
    }
    #[inline(always)]
    fn eval_terms<T: Scalar>(_: &(), _: &(), _: usize, s: &[T; N_STATE], ds: &mut [T; N_STATE]) {
        let (x, y, z) = (s[0], s[1], s[2]);
        ds[0] = (y - x) * 10.0;
        ds[1] = x * (-z + 28.0) - y;
        ds[2] = x * y - z * (8.0 / 3.0);
    }
    fn stops<R: Real>(_: &()) -> R::Mask {
        never::<R>()
    }
    fn learned_lane<const L: usize>(_: &(), _: usize) {}
    fn splat_consts<const L: usize>(_: &()) {}
    fn splat_terms<const L: usize>(_: &()) {}
    fn set_consts<const L: usize>(_: &mut (), _: usize, _: &()) {}
    fn set_terms<const L: usize>(_: &mut (), _: usize, _: &()) {}
}
