//! Flash temperature and thermal stiffness, MODEL.md section 7 (paper Eqs. 1–6, 9).

use super::derived::Derived;
use super::geometry::ContactPoint;
use super::params::Params;
use super::tables::PhaseTable;
use std::f64::consts::PI;

/// The load floor of section 7 [choice]: a bin is loaded when P̄_c > 0 and
/// P̄_c ≥ 0.01·F_m. Unloaded bins have Δ_f = 0, c̄_Δ = 0 and no wear.
#[inline]
// written so that a NaN floor (NaN F_m) leaves the bin loaded, as MODEL.md's ≥ test reads
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub fn is_loaded(p_contact: f64, f_m: f64) -> bool {
    p_contact > 0.0 && !(p_contact < 0.01 * f_m)
}

/// Flash temperature Δ_f (K) at mesh phase φ under mesh force `force_n` (N), Blok's
/// formula of section 7 with the Hertz half-width a_H = sqrt(4·w·R'/(π·E*)).
pub fn flash_temperature(p: &Params, d: &Derived, phi: f64, force_n: f64) -> f64 {
    let c = ContactPoint::at(d, phi);
    let r_eff = c.rho_p * c.rho_g / (c.rho_p + c.rho_g);
    let e_star = p.E / (2.0 * (1.0 - p.nu * p.nu));
    let w = force_n / p.face;
    let a_h = (4.0 * w * r_eff / (PI * e_star)).sqrt();
    let k = p.g_t * p.rho * p.c_heat;
    p.u_f * p.mu_m * w * (c.v_p - c.v_g).abs() / (((k * c.v_p).sqrt() + (k * c.v_g).sqrt()) * a_h.sqrt())
}

/// Involute function inv x = tan x − x.
fn inv(x: f64) -> f64 {
    x.tan() - x
}

/// Steady base-circle expansion u_bi (m) of a gear of base radius `r_b`, section 7 (Eq. 5).
pub fn base_expansion(p: &Params, r_b: f64) -> f64 {
    let nu = p.nu;
    p.lam_f * r_b * p.dT_0
        + (1.0 + nu) * p.lam_f / (1.0 - nu) * r_b * (r_b * r_b * (1.0 - 2.0 * nu) - p.r_0 * p.r_0) / (r_b * r_b - p.r_0 * p.r_0)
            * (p.dT_M - p.dT_0)
}

/// Thermal profile change σ_i (m) of a gear with base radius `r_b`, addendum radius
/// `r_a` and `z` teeth under flash temperature `flash` (K), section 7 (Eq. 4), with the
/// bracket read as the tip tooth-thickness angle π/z − 2(inv α_a − inv α) [choice].
pub fn profile_change(p: &Params, d: &Derived, flash: f64, r_b: f64, r_a: f64, z: f64) -> f64 {
    let u_b = base_expansion(p, r_b);
    let cos_aa = r_b / r_a;
    let alpha_a = cos_aa.acos();
    let num = -flash * p.lam_f * r_b * (r_b + u_b);
    let den = 2.0 * (r_b + u_b * cos_aa + flash * p.lam_f * r_b * (1.0 - cos_aa));
    num / den * (PI / z - 2.0 * (inv(alpha_a) - inv(d.alpha)))
}

/// Thermal compliance c̄_Δ = k_hm·(|σ_p| + |σ_g|)/P (dimensionless; 0 = no softening) of
/// a bin under force `force_n` (N) and flash temperature `flash` (K), sections 7 and 9.
pub fn thermal_compliance(p: &Params, d: &Derived, flash: f64, force_n: f64) -> f64 {
    let s_p = profile_change(p, d, flash, d.r_bp, d.r_ap, p.z_p as f64);
    let s_g = profile_change(p, d, flash, d.r_bg, d.r_ag, p.z_g as f64);
    p.k_hm * (s_p.abs() + s_g.abs()) / force_n
}

/// Flash temperature (K) and thermal compliance tables from a table of binned
/// dimensionless contact forces P̄_c,j (sections 7 and 9), with the load floor.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ThermalTables {
    pub flash_k: PhaseTable,
    pub compliance: PhaseTable,
}

impl ThermalTables {
    pub fn from_bins(p: &Params, d: &Derived, contact_bins: &[f64]) -> Self {
        let n = contact_bins.len();
        let mut flash = vec![0.0; n];
        let mut comp = vec![0.0; n];
        for (j, &pc) in contact_bins.iter().enumerate() {
            if !is_loaded(pc, p.F_m) {
                continue;
            }
            let phi = PhaseTable::centre(j, n);
            let force = pc * d.force_unit;
            flash[j] = flash_temperature(p, d, phi, force);
            comp[j] = thermal_compliance(p, d, flash[j], force);
        }
        ThermalTables { flash_k: PhaseTable::new(flash), compliance: PhaseTable::new(comp) }
    }

    /// Max over bins and mean over loaded bins of Δ_f (K); (0, 0) when no bin is loaded
    /// (section 11).
    pub fn flash_max_mean(&self) -> (f64, f64) {
        let loaded: Vec<f64> = self.flash_k.values.iter().copied().filter(|&f| f > 0.0).collect();
        if loaded.is_empty() {
            return (0.0, 0.0);
        }
        let max = loaded.iter().copied().fold(f64::MIN, f64::max);
        (max, loaded.iter().sum::<f64>() / loaded.len() as f64)
    }
}

/// Δ_f at the mean force: every bin given the period's mean P̄ (with the same load
/// floor), max over bins (K) — the paper's Fig. 16 quantity (section 11).
pub fn flash_at_mean_force(p: &Params, d: &Derived, mean_force: f64, n_w: usize) -> f64 {
    if !is_loaded(mean_force, p.F_m) {
        return 0.0;
    }
    (0..n_w).map(|j| flash_temperature(p, d, PhaseTable::centre(j, n_w), mean_force * d.force_unit)).fold(0.0, f64::max)
}
