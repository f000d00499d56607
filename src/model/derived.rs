//! Derived scales of MODEL.md sections 2, 3 and 5: masses, the time scale, speeds,
#![allow(non_snake_case)]
//! gear geometry and the bearing load number. Computed once per job.

use super::params::Params;
use std::f64::consts::PI;

/// Scales derived from [`Params`] (SI units unless marked dimensionless).
#[derive(Debug, Clone, PartialEq)]
pub struct Derived {
    /// pitch radii r_p, r_g (m, section 3)
    pub r_p: f64,
    pub r_g: f64,
    /// base radii r_bp, r_bg (m, section 3)
    pub r_bp: f64,
    pub r_bg: f64,
    /// addendum radii r_ap, r_ag (m, section 3)
    pub r_ap: f64,
    pub r_ag: f64,
    /// base pitch p_b (m, section 3)
    pub p_b: f64,
    /// pressure angle α (rad)
    pub alpha: f64,
    /// gear masses m_p, m_g (kg) and inertias I_p, I_g (kg·m²), solid discs (section 2 [choice])
    pub m_p: f64,
    pub m_g: f64,
    pub I_p: f64,
    pub I_g: f64,
    /// equivalent torsional mass m_e (kg, section 2)
    pub m_e: f64,
    /// mesh natural frequency ω_n (rad/s, section 2)
    pub omega_n: f64,
    /// dimensionless masses m̄1, m̄p, m̄2, m̄g (section 2)
    pub m1_bar: f64,
    pub mp_bar: f64,
    pub m2_bar: f64,
    pub mg_bar: f64,
    /// bearing load number σ̄_b (dimensionless, section 5)
    pub sigma_b_bar: f64,
    /// r = b_c/c_b (section 5)
    pub clearance_ratio: f64,
    /// mesh period T̄ = 2π/Ω (τ units, section 2)
    pub period: f64,
    /// shaft speeds Ω1 = Ω/z_p, Ω2 = Ω/z_g (per unit τ, section 2)
    pub omega1: f64,
    pub omega2: f64,
    /// dimensional shaft speeds ω_p, ω_g (rad/s, section 2)
    pub omega_p: f64,
    pub omega_g: f64,
    /// force unit k_hm·b_c (N, section 2)
    pub force_unit: f64,
}

impl Derived {
    /// Sections 2, 3 and 5 from the parameters.
    pub fn new(p: &Params) -> Self {
        let alpha = p.alpha_deg.to_radians();
        let z_p = p.z_p as f64;
        let z_g = p.z_g as f64;
        let r_p = p.module * z_p / 2.0;
        let r_g = p.module * z_g / 2.0;
        let r_bp = r_p * alpha.cos();
        let r_bg = r_g * alpha.cos();
        let m_p = p.rho * PI * r_p * r_p * p.face;
        let m_g = p.rho * PI * r_g * r_g * p.face;
        let I_p = m_p * r_p * r_p / 2.0;
        let I_g = m_g * r_g * r_g / 2.0;
        let m_e = I_p * I_g / (I_p * r_bg * r_bg + I_g * r_bp * r_bp);
        let omega_n = (p.k_hm / m_e).sqrt();
        let sigma_b_bar = p.mu_oil * p.R * p.L.powi(3) / (4.0 * p.c_b * p.c_b) * omega_n / (p.k_hm * p.b_c);
        Derived {
            r_p,
            r_g,
            r_bp,
            r_bg,
            r_ap: r_p + p.module,
            r_ag: r_g + p.module,
            p_b: PI * p.module * alpha.cos(),
            alpha,
            m_p,
            m_g,
            I_p,
            I_g,
            m_e,
            omega_n,
            m1_bar: p.m1 / m_e,
            mp_bar: m_p / m_e,
            m2_bar: p.m2 / m_e,
            mg_bar: m_g / m_e,
            sigma_b_bar,
            clearance_ratio: p.b_c / p.c_b,
            period: 2.0 * PI / p.Omega,
            omega1: p.Omega / z_p,
            omega2: p.Omega / z_g,
            omega_p: p.Omega * omega_n / z_p,
            omega_g: p.Omega * omega_n / z_g,
            force_unit: p.k_hm * p.b_c,
        }
    }
}
