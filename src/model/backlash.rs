//! Fractal backlash (Weierstrass–Mandelbrot in time), the half backlash and the
//! backlash function, MODEL.md section 4.

use std::f64::consts::PI;

/// The constants of z̄(τ) for one job: amplitude Ḡ^(D−1)·T̄^(2−D), the weights γ^((D−2)n)
/// and the angular frequencies 2π·γ^n/T̄ (per unit τ), n = 0 … N_f (section 4).
#[derive(Debug, Clone, PartialEq)]
pub struct Fractal {
    pub amplitude: f64,
    pub weight: Vec<f64>,
    /// γ^n
    pub gamma_n: Vec<f64>,
    /// mesh period T̄
    pub period: f64,
}

/// What the fractal backlash depends on (section 4): Ω, D, Ḡ, γ and N_f.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FractalInputs {
    /// relative speed Ω
    pub omega: f64,
    /// fractal dimension D
    pub d: f64,
    /// scale Ḡ
    pub g: f64,
    /// frequency density γ
    pub gamma: f64,
    /// highest term N_f
    pub n_f: u32,
}

impl FractalInputs {
    /// The inputs of a parameter set.
    pub fn of(p: &crate::model::Params) -> Self {
        FractalInputs { omega: p.Omega, d: p.D, g: p.G, gamma: p.gamma, n_f: p.N_f }
    }
}

impl Fractal {
    /// Section 4 constants for Ω, D, Ḡ, γ and N_f.
    pub fn new(inputs: &FractalInputs) -> Self {
        let FractalInputs { omega, d, g, gamma, n_f } = *inputs;
        let period = 2.0 * PI / omega;
        let gamma_n: Vec<f64> = (0..=n_f).map(|n| gamma.powf(n as f64)).collect();
        let weight = (0..=n_f).map(|n| gamma.powf((d - 2.0) * n as f64)).collect();
        Fractal { amplitude: g.powf(d - 1.0) * period.powf(2.0 - d), weight, gamma_n, period }
    }

    /// Phase 2π·γ^n·τ/T̄ of term n at time τ (rad).
    #[inline]
    pub fn phase(&self, n: usize, tau: f64) -> f64 {
        2.0 * PI * self.gamma_n[n] * tau / self.period
    }

    /// z̄(τ) = Ḡ^(D−1)·T̄^(2−D)·Σ γ^((D−2)n)·cos(2π·γ^n·τ/T̄), dimensionless (section 4).
    pub fn z(&self, tau: f64) -> f64 {
        let s: f64 = (0..self.weight.len()).map(|n| self.weight[n] * self.phase(n, tau).cos()).sum();
        self.amplitude * s
    }
}

/// Half backlash b̄ = max(0, b̄0 + z̄ + H̄), dimensionless (section 4).
#[inline(always)]
pub fn half_backlash<R: super::scalar::Real>(b0: R, z: R, wear: R) -> R {
    (b0 + z + wear).max(R::splat(0.0))
}

/// Backlash function f_b(x, b): x − b on the drive side, 0 in separation, x + b on
/// the back side, dimensionless (section 4). Generic so that its slope (1 or 0) carries
/// into the tangent.
#[inline(always)]
pub fn backlash_fn<T: super::scalar::Scalar>(x: T, b: T::R) -> T {
    use super::scalar::Real;
    let (xr, zero) = (x.re(), T::cst(0.0));
    T::select(xr.gt(b), x - b, T::select(xr.lt(-b), x + b, zero))
}
