//! Mesh stiffness and mesh force, MODEL.md section 4.

use super::backlash::backlash_fn;
use super::scalar::{Real, Scalar};

/// Time-varying mesh stiffness k̄_h = 1 + κ·cos(θ), θ = Ω·τ + φ_h, dimensionless
/// (section 4). The one place k̄_h is computed.
#[inline]
pub fn mesh_stiffness(kappa: f64, theta: f64) -> f64 {
    1.0 + kappa * theta.cos()
}

/// Mesh stiffness in series with the thermal stiffness held as compliance c̄_Δ:
/// k̄ = k̄_h / (1 + k̄_h·c̄_Δ), dimensionless (section 4). c̄_Δ = 0 gives k̄_h.
#[inline(always)]
pub fn combined_stiffness<R: Real>(kh: R, compliance: R) -> R {
    // Without a thermal table this is k̄_h exactly; skip the division.
    R::select_with(compliance.eq(R::splat(0.0)), || kh, || kh / (kh * compliance + 1.0))
}

/// Dimensionless mesh force P̄ = 2ζ_h·Xh' + k̄·f_b(Xh, b̄) (section 4, paper Eq. 7).
/// Multiply by k_hm·b_c for newtons.
#[inline(always)]
pub fn mesh_force<T: Scalar>(zeta_h: T::R, k: T::R, xh: T, dxh: T, b: T::R) -> T {
    dxh * (zeta_h * 2.0) + backlash_fn(xh, b) * k
}

/// Drive-flank contact force P̄_c = max(P̄, 0) if Xh > b̄, else 0 (section 4 [choice]):
/// the force that heats and wears the teeth.
#[inline(always)]
pub fn contact_force<R: Real>(p: R, xh: R, b: R) -> R {
    R::select(xh.gt(b), p.max(R::splat(0.0)), R::splat(0.0))
}
