//! Gear geometry along the path of contact, MODEL.md section 3.

use super::derived::Derived;

/// Where the representative tooth pair touches at mesh phase φ, and how fast the
/// surfaces move there (section 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactPoint {
    /// distance from the pitch point along the LOA, y = p_b·(φ − ½) (m)
    pub y: f64,
    /// rolling radii ρ_p = r_bp·tan α + y, ρ_g = r_bg·tan α − y (m)
    pub rho_p: f64,
    pub rho_g: f64,
    /// surface speeds v_p = ω_p·ρ_p, v_g = ω_g·ρ_g (m/s)
    pub v_p: f64,
    pub v_g: f64,
}

impl ContactPoint {
    /// Section 3 at mesh phase `phi` ∈ [0, 1].
    pub fn at(d: &Derived, phi: f64) -> Self {
        let y = d.p_b * (phi - 0.5);
        let t = d.alpha.tan();
        let rho_p = d.r_bp * t + y;
        let rho_g = d.r_bg * t - y;
        ContactPoint { y, rho_p, rho_g, v_p: d.omega_p * rho_p, v_g: d.omega_g * rho_g }
    }
}

/// Friction lever Γ(φ) = m_e·(r_bp·ρ_p/I_p + r_bg·ρ_g/I_g), dimensionless (section 3 [choice]).
pub fn friction_lever(d: &Derived, phi: f64) -> f64 {
    let c = ContactPoint::at(d, phi);
    d.m_e * (d.r_bp * c.rho_p / d.I_p + d.r_bg * c.rho_g / d.I_g)
}
