//! Tooth-surface wear (Archard, Flodin–Andersson sliding distances), MODEL.md section 8.

use super::derived::Derived;
use super::geometry::ContactPoint;
use super::params::Params;
use super::tables::PhaseTable;
use super::thermal::is_loaded;

/// Wear depths (Δh_p, Δh_g) (m) per engagement of a pinion and a gear tooth at
/// mesh phase φ under force `force_n` (N): Δh = k_w·(P/b)·|1 − v_other/v_own| (section 8).
pub fn wear_depths(p: &Params, d: &Derived, phi: f64, force_n: f64) -> (f64, f64) {
    let c = ContactPoint::at(d, phi);
    let w = force_n / p.face;
    (p.k_w * w * (1.0 - c.v_g / c.v_p).abs(), p.k_w * w * (1.0 - c.v_p / c.v_g).abs())
}

/// ΔH̄_j = N_cycles·(Δh_p + (z_p/z_g)·Δh_g)/b_c per bin (dimensionless, section 8) from
/// binned dimensionless contact forces, with the load floor of section 7.
pub fn wear_table(p: &Params, d: &Derived, contact_bins: &[f64], n_cycles: f64) -> PhaseTable {
    let n = contact_bins.len();
    let ratio = p.z_p as f64 / p.z_g as f64;
    let values = contact_bins
        .iter()
        .enumerate()
        .map(|(j, &pc)| {
            if !is_loaded(pc, p.F_m) {
                return 0.0;
            }
            let (hp, hg) = wear_depths(p, d, PhaseTable::centre(j, n), pc * d.force_unit);
            n_cycles * (hp + ratio * hg) / p.b_c
        })
        .collect();
    PhaseTable::new(values)
}
