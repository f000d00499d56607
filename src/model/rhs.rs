//! The 18-state right-hand side s' = f(τ, φ, λ, s) of MODEL.md section 6.
//!
//! Terms of time alone ([`TimeTerms`]) and of the contact point ([`PhaseTerms`]) are
//! inputs, so that a stepper can compute them once per stage time and share them
//! between RK4's stages; [`rhs`] computes both exactly for a stand-alone evaluation.

use super::backlash::half_backlash;
use super::bearing::{capone, capone_mirrored, clearance_ecc2};
use super::geometry::friction_lever;
use super::mesh::{combined_stiffness, contact_force, mesh_force, mesh_stiffness};
use super::scalar::{F64x, Scalar};
use super::tables::PhaseTable;
use super::{Model, State, N_STATE};

/// The terms of the right-hand side that depend on τ alone (sections 4 and 6).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TimeTerms<R = f64> {
    /// k̄_h(τ) = 1 + κ·cos(Ω·τ + φ_h)
    pub kh: R,
    /// F_m + F_a·cos(Ω·τ) + e·Ω²·cos(Ω·τ + φ_e): the excitation of the Xh line
    pub drive: R,
    /// pinion unbalance m̄p·e_p·Ω1²·(cos, sin)(Ω1·τ)
    pub unb_px: R,
    pub unb_py: R,
    /// gear unbalance m̄g·e_g·Ω2²·(cos, −sin)(Ω2·τ)
    pub unb_gx: R,
    pub unb_gy: R,
    /// fractal backlash z̄(τ)
    pub z: R,
}

impl TimeTerms {
    /// The mesh-periodic part (k̄_h and the drive) from the mesh angle Ω·τ (rad).
    #[inline]
    pub fn mesh_part(m: &Model, mesh_angle: f64) -> (f64, f64) {
        let p = &m.p;
        let kh = mesh_stiffness(p.kappa, mesh_angle + p.phi_h);
        let drive = p.F_m + p.F_a * mesh_angle.cos() + m.c.te * (mesh_angle + p.phi_e).cos();
        (kh, drive)
    }

    /// All time terms evaluated directly at τ.
    pub fn exact(m: &Model, tau: f64) -> Self {
        let d = &m.d;
        let (s1, c1) = (d.omega1 * tau).sin_cos();
        let (s2, c2) = (d.omega2 * tau).sin_cos();
        let (kh, drive) = Self::mesh_part(m, m.p.Omega * tau);
        TimeTerms {
            kh,
            drive,
            unb_px: m.c.unb_p * c1,
            unb_py: m.c.unb_p * s1,
            unb_gx: m.c.unb_g * c2,
            unb_gy: -m.c.unb_g * s2,
            z: m.fractal.z(tau),
        }
    }
}

/// The terms that depend on the contact point, i.e. on the mesh phase φ (sections 3, 4, 9).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PhaseTerms<R = f64> {
    /// friction lever Γ(φ)
    pub lever: R,
    /// wear table H̄(φ) (0 in System I)
    pub wear: R,
    /// thermal compliance table c̄_Δ(φ) (0 outside System III)
    pub compliance: R,
}

impl PhaseTerms {
    /// Section 3's lever and section 9's table reads at φ. Empty tables read 0.
    pub fn at(m: &Model, phi: f64, wear: &PhaseTable, compliance: &PhaseTable) -> Self {
        PhaseTerms { lever: friction_lever(&m.d, phi), wear: wear.at(phi), compliance: compliance.at(phi) }
    }
}

/// What an evaluation learned besides the derivative.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MeshEval<R = f64> {
    /// mesh force P̄ (dimensionless, section 4)
    pub mesh_force: R,
    /// drive-flank contact force P̄_c (dimensionless, section 4)
    pub contact_force: R,
    /// the larger journal eccentricity² in clearance units (≥ 1: bearing contact)
    pub ecc2: R,
}

impl<const L: usize> MeshEval<F64x<L>> {
    /// Lane i's evaluation.
    #[inline(always)]
    pub fn lane(&self, i: usize) -> MeshEval {
        MeshEval { mesh_force: self.mesh_force.0[i], contact_force: self.contact_force.0[i], ecc2: self.ecc2.0[i] }
    }
}

/// The parameters and per-job constants the right-hand side reads (of one job, or of
/// `L` jobs in lanes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RhsCoeffs<R = f64> {
    pub b0: R,
    pub zeta_h: R,
    pub mu: R,
    pub k_i: R,
    pub clearance_ratio: R,
    pub inv_m1: R,
    pub inv_mp: R,
    pub inv_m2: R,
    pub inv_mg: R,
    pub two_z1: R,
    pub two_z2: R,
    pub two_zp: R,
    pub two_zg: R,
    pub vel1: R,
    pub vel2: R,
    pub film1: R,
    pub film2: R,
    pub w1: R,
    pub wp: R,
    pub w2: R,
    pub wg: R,
}

impl RhsCoeffs {
    /// The coefficients of a model's parameters, derived scales and constants.
    pub(crate) fn of(p: &super::Params, d: &super::Derived, c: &super::Consts) -> Self {
        RhsCoeffs {
            b0: p.b0,
            zeta_h: p.zeta_h,
            mu: p.mu,
            k_i: p.k_i,
            clearance_ratio: d.clearance_ratio,
            inv_m1: c.inv_m1,
            inv_mp: c.inv_mp,
            inv_m2: c.inv_m2,
            inv_mg: c.inv_mg,
            two_z1: c.two_z1,
            two_z2: c.two_z2,
            two_zp: c.two_zp,
            two_zg: c.two_zg,
            vel1: c.vel1,
            vel2: c.vel2,
            film1: c.film1,
            film2: c.film2,
            w1: c.w1,
            wp: c.wp,
            w2: c.w2,
            wg: c.wg,
        }
    }
}

/// Section 6's equations of motion from precomputed time and phase terms, generic in
/// the number type (f64 for the trajectory, dual numbers for the tangent, and both in
/// lanes of `L` jobs).
#[inline(always)]
pub fn rhs_core<T: Scalar>(
    c: &RhsCoeffs<T::R>,
    tt: &TimeTerms<T::R>,
    pt: &PhaseTerms<T::R>,
    lambda: T::R,
    s: &[T; N_STATE],
    ds: &mut [T; N_STATE],
) -> MeshEval<T::R> {
    let p = c;
    let b = half_backlash(p.b0, tt.z, pt.wear);
    let k = combined_stiffness(tt.kh, pt.compliance);
    let [x1, y1, xp, yp, x2, y2, xg, yg, xh, dx1, dy1, dxp, dyp, dx2, dy2, dxg, dyg, dxh] = *s;

    let pm = mesh_force(p.zeta_h, k, xh, dxh, b);
    let fric = pm * (p.mu * lambda);

    // Section 5: journal coordinates in clearance units, velocities per journal angle.
    let r = c.clearance_ratio;
    let (j1x, j1y) = (x1 * r, y1 * r);
    let (j2x, j2y) = (x2 * r, y2 * r);
    let (f1x, f1y) = capone(j1x, j1y, dx1 * c.vel1, dy1 * c.vel1);
    let (f2x, f2y) = capone_mirrored(j2x, j2y, dx2 * c.vel2, dy2 * c.vel2);

    let a1x = (-((dx1 - dxp) * c.two_z1) - (x1 - xp) * p.k_i + f1x * c.film1) * c.inv_m1;
    let a1y = (-((dy1 - dyp) * c.two_z1) - (y1 - yp) * p.k_i + f1y * c.film1 - c.w1) * c.inv_m1;
    let apx = (-(dxp * c.two_zp) - (dxp - dx1) * c.two_z1 - (xp - x1) * p.k_i + fric + tt.unb_px) * c.inv_mp;
    let apy = (-(dyp * c.two_zp) - (dyp - dy1) * c.two_z1 - (yp - y1) * p.k_i - pm + (tt.unb_py - c.wp)) * c.inv_mp;
    let a2x = (-((dx2 - dxg) * c.two_z2) - (x2 - xg) * p.k_i + f2x * c.film2) * c.inv_m2;
    let a2y = (-((dy2 - dyg) * c.two_z2) - (y2 - yg) * p.k_i + f2y * c.film2 - c.w2) * c.inv_m2;
    let agx = (-(dxg * c.two_zg) - (dxg - dx2) * c.two_z2 - (xg - x2) * p.k_i - fric + tt.unb_gx) * c.inv_mg;
    let agy = (-(dyg * c.two_zg) - (dyg - dy2) * c.two_z2 - (yg - y2) * p.k_i + pm + (tt.unb_gy - c.wg)) * c.inv_mg;
    let ahh = -(pm * (p.mu * lambda * pt.lever + 1.0)) + tt.drive + (apy - agy);

    *ds = [dx1, dy1, dxp, dyp, dx2, dy2, dxg, dyg, dxh, a1x, a1y, apx, apy, a2x, a2y, agx, agy, ahh];

    let pr = pm.re();
    let ecc2 = clearance_ecc2(j1x.re(), j1y.re(), j2x.re(), j2y.re());
    MeshEval { mesh_force: pr, contact_force: contact_force(pr, xh.re(), b), ecc2 }
}

/// Where a stand-alone right-hand side is evaluated: τ, the mesh phase φ, the friction
/// sign λ and the section 9 tables (empty = none).
#[derive(Debug, Clone, Copy)]
pub struct RhsAt<'a> {
    /// dimensionless time τ
    pub tau: f64,
    /// mesh phase φ ∈ [0, 1]
    pub phi: f64,
    /// friction sign λ = ±1 (section 3)
    pub lambda: f64,
    /// wear table H̄
    pub wear: &'a PhaseTable,
    /// thermal compliance table c̄_Δ
    pub compliance: &'a PhaseTable,
}

/// Stand-alone right-hand side f(τ, φ, λ, s) of section 6, every term computed
/// directly at τ and φ.
pub fn rhs(m: &Model, at: &RhsAt, s: &State) -> (State, MeshEval) {
    let tt = TimeTerms::exact(m, at.tau);
    let pt = PhaseTerms::at(m, at.phi, at.wear, at.compliance);
    let mut ds = [0.0; N_STATE];
    let e = rhs_core(&m.rc, &tt, &pt, at.lambda, s, &mut ds);
    (ds, e)
}
