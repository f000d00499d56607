//! The period of the forcing, MODEL.md section 6 ("Period of the forcing"): the
//! right-hand side repeats after T̄_F = lcm(q^N_f, z_p, z_g)·T̄, where γ = p/q in lowest
//! terms (section 4) and an unbalance's period counts only when it is there (e_p, e_g
//! not zero). A periodic response is an orbit of a multiple of T̄_F.

use super::Params;

/// How close a float γ must be to a fraction p/q to be read as it: a few ulps of γ, so
/// `1.5`, `1.3333333333333333` and `1.25` are 3/2, 4/3 and 5/4, while a γ that is a
/// fraction only to 10⁻¹⁰ (a rounded irrational) is not.
pub const RATIO_TOL: f64 = 8.0 * f64::EPSILON;

/// The largest denominator q tried: beyond it a γ is taken as irrational.
pub const MAX_DENOMINATOR: u64 = 1_000_000;

/// The longest forcing period (in T̄) that is a period at all for a sweep: a q^N_f or an
/// lcm beyond it (2²⁴ ≈ 1.7·10⁷ mesh periods, days of integration per orbit) is treated
/// as no period, the forcing as quasi-periodic.
pub const MAX_FORCING_PERIODS: u64 = 1 << 24;

/// γ as p/q in lowest terms, by its continued fraction: the first convergent within
/// [`RATIO_TOL`] of γ with q ≤ [`MAX_DENOMINATOR`], or `None` (γ irrational to the
/// precision it is given).
pub fn ratio(gamma: f64) -> Option<(u64, u64)> {
    if !gamma.is_finite() || gamma <= 0.0 {
        return None;
    }
    let (mut h0, mut h1) = (0u64, 1u64); // numerators p_{k-2}, p_{k-1}
    let (mut k0, mut k1) = (1u64, 0u64); // denominators
    let mut x = gamma;
    for _ in 0..64 {
        let a = x.floor();
        if a > 1e15 {
            return None;
        }
        let a = a as u64;
        let h = a.checked_mul(h1)?.checked_add(h0)?;
        let k = a.checked_mul(k1)?.checked_add(k0)?;
        if k > MAX_DENOMINATOR {
            return None;
        }
        if (h as f64 / k as f64 - gamma).abs() <= RATIO_TOL * gamma {
            return Some((h, k));
        }
        let frac = x - a as f64;
        if frac <= 0.0 {
            return None;
        }
        x = 1.0 / frac;
        (h0, h1, k0, k1) = (h1, h, k1, k);
    }
    None
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// lcm(a, b), `None` past [`MAX_FORCING_PERIODS`].
fn lcm(a: u64, b: u64) -> Option<u64> {
    let l = (a / gcd(a, b)).checked_mul(b)?;
    (l <= MAX_FORCING_PERIODS).then_some(l)
}

/// The forcing's periods, in mesh periods T̄.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ForcingPeriod {
    /// the backlash's q^N_f (`None`: γ irrational, or q^N_f too long to be a period)
    pub backlash: Option<u64>,
    /// T̄_F / T̄: the backlash's with the unbalances' z_p and z_g (`None` as above)
    pub full: Option<u64>,
}

impl ForcingPeriod {
    /// The periods of the forcing of `p` (section 6).
    pub fn of(p: &Params) -> ForcingPeriod {
        let backlash = ratio(p.gamma).and_then(|(_, q)| {
            let mut b = 1u64;
            for _ in 0..p.N_f {
                b = b.checked_mul(q).filter(|&b| b <= MAX_FORCING_PERIODS)?;
            }
            Some(b)
        });
        let full = backlash.and_then(|b| {
            let b = if p.e_p != 0.0 { lcm(b, p.z_p as u64)? } else { b };
            if p.e_g != 0.0 {
                lcm(b, p.z_g as u64)
            } else {
                Some(b)
            }
        });
        ForcingPeriod { backlash, full }
    }
}

/// The period of an orbit whose response repeats after `n` mesh periods under a forcing
/// of period `forcing` (both in T̄): lcm(n, forcing), `None` past [`MAX_FORCING_PERIODS`].
pub fn orbit_period(n: u64, forcing: u64) -> Option<u64> {
    lcm(n.max(1), forcing)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_repeat_after_11520_mesh_periods_and_256_without_unbalance() {
        let p = Params::default();
        assert_eq!(ForcingPeriod::of(&p), ForcingPeriod { backlash: Some(256), full: Some(11520) });
        let p0 = Params { e_p: 0.0, e_g: 0.0, ..Params::default() };
        assert_eq!(ForcingPeriod::of(&p0).full, Some(256));
        let pp = Params { e_g: 0.0, ..Params::default() };
        assert_eq!(ForcingPeriod::of(&pp).full, Some(3840), "lcm(256, 30)");
    }

    #[test]
    fn a_float_gamma_is_read_as_the_fraction_it_is_to_a_few_ulps() {
        assert_eq!(ratio(1.5), Some((3, 2)));
        assert_eq!(ratio(4.0 / 3.0), Some((4, 3)));
        assert_eq!(ratio(1.25), Some((5, 4)));
        assert_eq!(ratio(2.0), Some((2, 1)));
        assert_eq!(ratio(std::f64::consts::SQRT_2), None);
        assert_eq!(ratio((1.0 + 5f64.sqrt()) / 2.0), None);
        assert_eq!(ratio(1.5 + 1e-10), None, "a fraction only to 1e-10 is not one");
    }

    #[test]
    fn a_period_too_long_to_integrate_is_none() {
        // γ = 4/3: 3^8 = 6561; γ = 11/7: 7^8 ≈ 5.8·10⁶; γ = 13/11: 11^8 ≈ 2.1·10⁸ > 2^24
        let at = |gamma: f64| ForcingPeriod::of(&Params { gamma, e_p: 0.0, e_g: 0.0, ..Params::default() }).full;
        assert_eq!(at(4.0 / 3.0), Some(6561));
        assert_eq!(at(11.0 / 7.0), Some(5_764_801));
        assert_eq!(at(13.0 / 11.0), None);
        assert_eq!(orbit_period(3, 256), Some(768));
        assert_eq!(orbit_period(2, 11520), Some(11520));
    }
}
