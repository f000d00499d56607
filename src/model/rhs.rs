//! The 18-state right-hand side s' = f(τ, φ, λ, s) of MODEL.md section 6.
//!
//! Terms of time alone ([`TimeTerms`]) and of the contact point ([`PhaseTerms`]) are
//! inputs, so that a stepper can compute them once per stage time and share them
//! between RK4's stages; [`rhs`] computes both exactly for a stand-alone evaluation.

use super::backlash::half_backlash;
use super::bearing::{capone, capone_mirrored, clearance_ecc2};
use super::geometry::friction_lever;
use super::mesh::{combined_stiffness, contact_force, mesh_force, mesh_stiffness};
use super::scalar::Scalar;
use super::tables::PhaseTable;
use super::{Model, State, N_STATE};

/// The terms of the right-hand side that depend on τ alone (sections 4 and 6).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TimeTerms {
    /// k̄_h(τ) = 1 + κ·cos(Ω·τ + φ_h)
    pub kh: f64,
    /// F_m + F_a·cos(Ω·τ) + e·Ω²·cos(Ω·τ + φ_e): the excitation of the Xh line
    pub drive: f64,
    /// pinion unbalance m̄p·e_p·Ω1²·(cos, sin)(Ω1·τ)
    pub unb_px: f64,
    pub unb_py: f64,
    /// gear unbalance m̄g·e_g·Ω2²·(cos, −sin)(Ω2·τ)
    pub unb_gx: f64,
    pub unb_gy: f64,
    /// fractal backlash z̄(τ)
    pub z: f64,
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
pub struct PhaseTerms {
    /// friction lever Γ(φ)
    pub lever: f64,
    /// wear table H̄(φ) (0 in System I)
    pub wear: f64,
    /// thermal compliance table c̄_Δ(φ) (0 outside System III)
    pub compliance: f64,
}

impl PhaseTerms {
    /// Section 3's lever and section 9's table reads at φ. Empty tables read 0.
    pub fn at(m: &Model, phi: f64, wear: &PhaseTable, compliance: &PhaseTable) -> Self {
        PhaseTerms { lever: friction_lever(&m.d, phi), wear: wear.at(phi), compliance: compliance.at(phi) }
    }
}

/// What an evaluation learned besides the derivative.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MeshEval {
    /// mesh force P̄ (dimensionless, section 4)
    pub mesh_force: f64,
    /// drive-flank contact force P̄_c (dimensionless, section 4)
    pub contact_force: f64,
    /// the larger journal eccentricity² in clearance units (≥ 1: bearing contact)
    pub ecc2: f64,
}

/// Section 6's equations of motion from precomputed time and phase terms, generic in
/// the number type (f64 for the trajectory, dual numbers for the tangent).
#[inline(always)]
pub fn rhs_core<T: Scalar>(
    m: &Model,
    tt: &TimeTerms,
    pt: &PhaseTerms,
    lambda: f64,
    s: &[T; N_STATE],
    ds: &mut [T; N_STATE],
) -> MeshEval {
    let p = &m.p;
    let c = &m.c;
    let b = half_backlash(p.b0, tt.z, pt.wear);
    let k = combined_stiffness(tt.kh, pt.compliance);
    let [x1, y1, xp, yp, x2, y2, xg, yg, xh, dx1, dy1, dxp, dyp, dx2, dy2, dxg, dyg, dxh] = *s;

    let pm = mesh_force(p.zeta_h, k, xh, dxh, b);
    let fric = pm * (p.mu * lambda);

    // Section 5: journal coordinates in clearance units, velocities per journal angle.
    let r = m.d.clearance_ratio;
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
    let ahh = -(pm * (1.0 + p.mu * lambda * pt.lever)) + tt.drive + (apy - agy);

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
    let e = rhs_core(m, &tt, &pt, at.lambda, s, &mut ds);
    (ds, e)
}
