//! Issue 39 on oracles with known answers: periodic orbits by shooting and their
//! pseudo-arclength continuation (`gearsweep::integrate::{shooting, continuation}`)
//! through the production `Rk4` and its exact tangent.
//!
//! - The hardening Duffing oscillator x'' + 0.1x' + x + 0.3x³ = 0.5·cos(ωt): the branch
//!   of period-1 responses goes round two folds; between them it is unstable. First-order
//!   harmonic balance gives the amplitudes and the folds (`hysteresis.rs`), the sweep's
//!   hysteresis oracle the upper fold to its bracket, and a direct simulation the
//!   stable responses.
//! - The damped Mathieu equation x'' + 2ζx' + (δ + ε·cos t)x = 0: its rest state loses
//!   stability where a multiplier passes −1, at the first tongue's boundaries
//!   δ = 1/4 ± √(ε²/4 − ζ²) + O(ε²) (first-order harmonic balance on cos(t/2), sin(t/2)).
//! - The double-well Duffing oscillator x'' + 0.3x' − x + x³ = γ·cos(1.2t): its period-1
//!   orbit in a well doubles as γ grows; the switch onto the doubled branch is checked
//!   against a direct simulation that settles on the doubled orbit.

use crate::common::oscillator::{Oscillator, HARDENING};
use gearsweep::integrate::continuation::{
    curve, curve_on, curve_point_again, follow, follow_on, from_guess, switch_at_doubling, Branch, CurveSettings, CurveStep,
    Settings, Special,
};
use gearsweep::integrate::floquet::modulus;
use gearsweep::integrate::oracles::Mathieu;
use gearsweep::integrate::shooting::{flow, guess, newton, Family, Newton, Orbit, Shooting};
use gearsweep::integrate::Rk4;
use gearsweep::model::{State, N_STATE};

struct Hardening;
impl Family for Hardening {
    type Sys = Oscillator;
    fn at(&self, p: f64) -> Result<Rk4<Oscillator>, String> {
        Ok(Rk4::new(Oscillator::hardening(p)))
    }
}

struct DoubleWell;
impl Family for DoubleWell {
    type Sys = Oscillator;
    fn at(&self, p: f64) -> Result<Rk4<Oscillator>, String> {
        Ok(Rk4::new(Oscillator::duffing(p)))
    }
}

struct MathieuDelta {
    zeta: f64,
    eps: f64,
}
impl Family for MathieuDelta {
    type Sys = Mathieu;
    fn at(&self, p: f64) -> Result<Rk4<Mathieu>, String> {
        Ok(Rk4::new(Mathieu::new(self.zeta, p, self.eps, 200)))
    }
}

fn settings(p_min: f64, p_max: f64, ds: f64, ds_max: f64) -> Settings {
    Settings {
        p_min,
        p_max,
        ds,
        ds_min: 1e-6,
        ds_max,
        max_points: 400,
        newton: Newton { tol: 1e-11, max_iter: 12 },
        locate_tol: 1e-9,
        stop_at: None,
    }
}

/// The state after `periods` periods from `x`.
fn settle<F: Family>(fam: &F, p: f64, x: [f64; 2], periods: u64) -> State {
    let mut s = [0.0; N_STATE];
    s[..2].copy_from_slice(&x);
    flow(&mut fam.at(p).unwrap(), 0, &s, periods).unwrap()
}

fn specials(b: &Branch, kind: Special) -> Vec<f64> {
    b.points.iter().filter(|p| p.special == Some(kind)).map(|p| p.p).collect()
}

fn describe(b: &Branch) -> String {
    let mut s = String::new();
    for p in &b.points {
        s += &format!(
            "p {:.9} x ({:.6}, {:.6}) |mu|max {:.4} it {} ds {:.3e} {:?}\n",
            p.p,
            p.x[0],
            p.x[1],
            p.multipliers.iter().map(|&m| modulus(m)).fold(0.0, f64::max),
            p.iterations,
            p.ds,
            p.special
        );
    }
    s + &b.end
}

/// The harmonic-balance folds of the hardening oscillator: the ends of the band of ω
/// with three amplitudes (bisection on the count of roots).
fn harmonic_balance_folds() -> (f64, f64) {
    use crate::hysteresis::harmonic_balance;
    let three = |w: f64| harmonic_balance(w).len() == 3;
    let inside = (0..100).map(|i| 1.2 + 0.01 * i as f64).find(|&w| three(w)).expect("a band of three responses");
    let edge = |mut a: f64, mut b: f64| {
        // a inside, b outside
        for _ in 0..50 {
            let m = 0.5 * (a + b);
            if three(m) {
                a = m;
            } else {
                b = m;
            }
        }
        0.5 * (a + b)
    };
    (edge(inside, 1.0), edge(inside, 2.5))
}

/// The amplitude of a near-harmonic response from its section state (x, x') at t = 0.
fn amplitude(x: &State, omega: f64) -> f64 {
    (x[0] * x[0] + (x[1] / omega).powi(2)).sqrt()
}

#[test]
fn the_hardening_duffing_branch_goes_round_both_harmonic_balance_folds_issue_39() {
    let sh = Shooting::new(0, 1, 1).unwrap();
    let x = settle(&Hardening, 1.0, [0.0, 0.0], 400);
    let b = from_guess(&Hardening, &sh, 1.0, &x, 1.0, &settings(0.8, 2.2, 0.02, 0.1)).unwrap();
    let folds = specials(&b, Special::Fold);
    assert_eq!(folds.len(), 2, "{}", describe(&b));
    assert!(b.end.starts_with("left the range"), "{}", b.end);
    let (lo, hi) = harmonic_balance_folds();
    let (upper, lower) = (folds[0], folds[1]);
    eprintln!("hardening Duffing: folds at ω = {upper:.9} and {lower:.9}; harmonic balance {hi:.6} and {lo:.6}");
    // first-order harmonic balance neglects the third harmonic: its folds are good to ~1 %
    assert!((upper - hi).abs() / hi < 0.01 && (lower - lo).abs() / lo < 0.01, "{upper} {lower} against {hi} {lo}");
    let fold_pts: Vec<_> = b.points.iter().filter(|p| p.special == Some(Special::Fold)).collect();
    for f in &fold_pts {
        // located: a real multiplier at +1 to the tolerance of the location
        let near = f.multipliers.iter().map(|m| (m.0 - 1.0).hypot(m.1)).fold(f64::INFINITY, f64::min);
        assert!(near < 1e-6, "fold at {}: multipliers {:?}", f.p, f.multipliers);
        assert!(f.p_err.unwrap() <= 1e-7, "fold at {}: located to {:?}", f.p, f.p_err);
    }
    // stable outside the folds, one multiplier outside the circle between them, and the
    // three amplitudes where harmonic balance has three
    let i_up = b.points.iter().position(|p| p.special == Some(Special::Fold)).unwrap();
    let i_lo = b.points.iter().rposition(|p| p.special == Some(Special::Fold)).unwrap();
    for (i, p) in b.points.iter().enumerate() {
        if i < i_up || i > i_lo {
            assert!(p.stable(), "ω = {}: {:?}", p.p, p.multipliers);
        } else if i > i_up && i < i_lo {
            assert_eq!(p.unstable(), 1, "ω = {}: {:?}", p.p, p.multipliers);
            assert!(p.multipliers[0].1 == 0.0 && p.multipliers[0].0 > 1.0, "ω = {}: {:?}", p.p, p.multipliers);
        }
        let hb = crate::hysteresis::harmonic_balance(p.p);
        let a = amplitude(&p.x, p.p);
        let want = match hb.len() {
            // between harmonic balance's fold and the true one (0.3 % apart) the two
            // count different responses: nothing to compare
            1 if (i <= i_lo && p.p > lo) || (i >= i_up && p.p < hi) => continue,
            1 => hb[0],
            _ if i < i_up => hb[2],
            _ if i > i_lo => hb[0],
            _ => hb[1],
        };
        // within 10 % as in the hysteresis oracle (harmonic balance's folds sit ~0.3 % off)
        assert!((a - want).abs() < 0.1 * want, "ω = {}: amplitude {a}, harmonic balance {want} of {hb:?}", p.p);
        // the RMS of x over the orbit is A/√2 for a harmonic response: to 1 % where the
        // response is small (nearly linear), to 10 % where the cubic term's harmonics count
        let tol = if a < 0.5 { 0.01 } else { 0.1 };
        assert!((p.response - a / 2f64.sqrt()).abs() < tol * a, "ω = {}: response {}, amplitude {a}", p.p, p.response);
    }
    // a direct simulation: the large response persists just below the upper fold and is
    // gone just above it (the sweep's hysteresis jump, located by the fold)
    let top = &b.points[i_up];
    let large = |w: f64| {
        let end = settle(&Hardening, w, [top.x[0], top.x[1]], 6000);
        amplitude(&end, w) > 0.5 * amplitude(&top.x, top.p)
    };
    assert!(large(upper - 2e-4), "below the fold the large response is there");
    assert!(!large(upper + 2e-4), "above the fold it is gone");
    // the stable branches are the attractors a direct simulation settles on
    for p in b.points.iter().filter(|p| p.stable() && p.special.is_none()).step_by(7) {
        let end = settle(&Hardening, p.p, [p.x[0] + 1e-3, p.x[1]], 3000);
        let d = (end[0] - p.x[0]).abs().max((end[1] - p.x[1]).abs());
        assert!(d < 1e-8, "ω = {}: the simulation ends {d:.1e} from the orbit", p.p);
    }
}

/// Harmonic balance's middle amplitude at ω (0 outside the band).
fn hb_mid(w: f64) -> f64 {
    let hb = crate::hysteresis::harmonic_balance(w);
    if hb.len() == 3 {
        hb[1]
    } else {
        0.0
    }
}

#[test]
fn the_mathieu_rest_state_doubles_on_the_first_tongue_s_boundaries_issue_39() {
    // x'' + 2ζx' + (δ + ε·cos t)x = 0; δ = 1/4 ± √(ε²/4 − ζ²) − ε²/8 + O(ε³): first-order
    // harmonic balance on cos(t/2), sin(t/2), with the undamped second-order term
    // −ε²/8 (Nayfeh & Mook 1979, §5.2.1)
    let (zeta, eps) = (0.002, 0.01);
    let fam = MathieuDelta { zeta, eps };
    let sh = Shooting::new(0, 1, 1).unwrap();
    let b = from_guess(&fam, &sh, 0.24, &[0.0; N_STATE], 1.0, &settings(0.24, 0.26, 0.001, 0.001)).unwrap();
    let pd = specials(&b, Special::PeriodDoubling);
    assert_eq!(pd.len(), 2, "{}", describe(&b));
    let half = (eps * eps / 4.0 - zeta * zeta).sqrt();
    let centre = 0.25 - eps * eps / 8.0;
    eprintln!(
        "Mathieu ζ {zeta} ε {eps}: −1 at δ = {:.9}, {:.9}; expansion {:.9}, {:.9}",
        pd[0],
        pd[1],
        centre - half,
        centre + half
    );
    assert!((pd[0] - (centre - half)).abs() < 1e-6 && (pd[1] - (centre + half)).abs() < 1e-6, "{pd:?}");
    // without the second-order term the first-order boundaries are off by ε²/8
    assert!((pd[0] - (0.25 - half)).abs() > 1e-5);
    // inside the tongue the rest state is unstable (a real multiplier below −1)
    for p in b.points.iter().filter(|p| p.special != Some(Special::PeriodDoubling)) {
        let inside = p.p > pd[0] && p.p < pd[1];
        assert_eq!(!p.stable(), inside, "δ = {}: {:?}", p.p, p.multipliers);
        if inside {
            assert!(p.multipliers[0].0 < -1.0 && p.multipliers[0].1 == 0.0, "δ = {}: {:?}", p.p, p.multipliers);
        }
    }
    // Liouville: the product of the multipliers is exp(−2ζ·2π) everywhere
    for p in &b.points {
        let prod = p.multipliers[0].0 * p.multipliers[1].0 - p.multipliers[0].1 * p.multipliers[1].1;
        assert!((prod - (-4.0 * std::f64::consts::PI * zeta).exp()).abs() < 1e-9, "δ = {}: {prod}", p.p);
    }
}

#[test]
fn the_double_well_duffing_orbit_doubles_and_the_switch_finds_the_doubled_orbit_issue_39() {
    let sh = Shooting::new(0, 1, 1).unwrap();
    let nt = Newton { tol: 1e-11, max_iter: 12 };
    let x = settle(&DoubleWell, 0.2, [1.0, 0.0], 400);
    let b = from_guess(&DoubleWell, &sh, 0.2, &x, 1.0, &settings(0.2, 0.3, 0.005, 0.01)).unwrap();
    let pd: Vec<_> = b.points.iter().filter(|p| p.special == Some(Special::PeriodDoubling)).collect();
    assert_eq!(pd.len(), 1, "{}", describe(&b));
    let pd = pd[0];
    let near = pd.multipliers.iter().map(|m| (m.0 + 1.0).hypot(m.1)).fold(f64::INFINITY, f64::min);
    assert!(near < 1e-6 && pd.p_err.unwrap() <= 1e-7, "{pd:?}");
    // past the doubling the period-1 orbit is unstable
    assert!(b.points.iter().filter(|p| p.p > pd.p + 1e-6).all(|p| !p.stable()));
    let (sh2, c) = switch_at_doubling(&DoubleWell, &sh, pd, 1e-3, &nt).unwrap();
    assert_eq!(sh2.periods, 2);
    let b2 = follow(&DoubleWell, &sh2, c, 1.0, &settings(0.2, 0.3, 0.002, 0.005));
    eprintln!(
        "double-well Duffing: period doubling at γ = {:.9}; the doubled branch from γ = {:.9}\n{}",
        pd.p,
        b2.points[0].p,
        describe(&b2)
    );
    // the doubled orbit: its two laps differ, and the difference closes like
    // √(γ − γ*) towards the doubling
    let lap = |p: &gearsweep::integrate::continuation::Point| (p.xs[0][0] - p.xs[1][0]).hypot(p.xs[0][1] - p.xs[1][1]);
    let near: Vec<_> = b2.points.iter().filter(|p| p.special.is_none() && p.p - pd.p < 0.004).collect();
    assert!(near.len() >= 2, "{}", describe(&b2));
    for q in &near {
        let ratio = lap(q) / (q.p - pd.p).sqrt();
        let r0 = lap(near[0]) / (near[0].p - pd.p).sqrt();
        assert!((ratio / r0 - 1.0).abs() < 0.15, "γ = {}: lap {} ({ratio} against {r0})", q.p, lap(q));
    }
    // the doubled orbit is the attractor: a direct simulation from the unstable period-1
    // orbit, nudged, settles on it (one of its two laps)
    let mid = b2.points.iter().find(|p| p.special.is_none() && p.stable() && p.p > pd.p + 0.005).expect("a stable doubled point");
    let p1 = newton(&DoubleWell, &sh, guess(&DoubleWell, &sh, mid.p, &pd.x).unwrap(), None, &nt).unwrap();
    let mut s = p1.orbit.xs[0];
    s[0] += 1e-6;
    let end = flow(&mut DoubleWell.at(mid.p).unwrap(), 0, &s, 4000).unwrap();
    let d = |a: &State| (end[0] - a[0]).abs().max((end[1] - a[1]).abs());
    let dist = d(&mid.xs[0]).min(d(&mid.xs[1]));
    assert!(dist < 1e-8, "γ = {}: the simulation ends {dist:.1e} from the doubled orbit", mid.p);
    // and the doubled branch meets the next doubling (period 4) before γ = 0.3
    assert_eq!(specials(&b2, Special::PeriodDoubling).len(), 1, "{}", describe(&b2));
}

#[test]
fn multiple_shooting_finds_the_same_unstable_orbit_and_multipliers_issue_39() {
    // the middle (unstable) response of the hardening oscillator at ω = 1.5
    let (w, a) = (1.5, hb_mid(1.5));
    assert!(a > 0.0);
    let one = Shooting::new(0, 4, 1).unwrap();
    let four = Shooting::new(0, 4, 4).unwrap();
    let nt = Newton { tol: 1e-12, max_iter: 20 };
    let b = from_guess(
        &Hardening,
        &Shooting::new(0, 1, 1).unwrap(),
        1.0,
        &settle(&Hardening, 1.0, [0.0, 0.0], 400),
        1.0,
        &settings(0.8, 2.2, 0.02, 0.1),
    )
    .unwrap();
    let i_up = b.points.iter().position(|p| p.special == Some(Special::Fold)).unwrap();
    let mid = b.points[i_up..].iter().min_by(|p, q| (p.p - w).abs().total_cmp(&(q.p - w).abs())).unwrap();
    assert!((amplitude(&mid.x, mid.p) - a).abs() < 0.1 * a);
    let c1 = newton(&Hardening, &one, guess(&Hardening, &one, mid.p, &mid.x).unwrap(), None, &nt).unwrap();
    let c4 = newton(&Hardening, &four, guess(&Hardening, &four, mid.p, &mid.x).unwrap(), None, &nt).unwrap();
    let d = (0..2).fold(0.0f64, |m, k| m.max((c1.orbit.xs[0][k] - c4.orbit.xs[0][k]).abs()));
    assert!(d < 1e-10, "single and multiple shooting {d:.1e} apart");
    let (m1, m4) = (c1.lin.multipliers().unwrap(), c4.lin.multipliers().unwrap());
    for (a, b) in m1.iter().zip(&m4) {
        assert!((a.0 - b.0).abs() < 1e-8 * a.0.abs().max(1.0) && (a.1 - b.1).abs() < 1e-8, "{m1:?} {m4:?}");
    }
    // the map over four periods: its multipliers are the fourth powers of the one-period map's
    assert!((m1[0].0 - mid.multipliers[0].0.powi(4)).abs() < 1e-7 * m1[0].0, "{m1:?} {:?}", mid.multipliers);
    assert!(m1[0].0 > 1.0, "the middle response is unstable: {m1:?}");
    // the four segments start where the orbit is after each period
    let mut rk = Hardening.at(mid.p).unwrap();
    for i in 1..4 {
        let s = flow(&mut rk, 0, &c4.orbit.xs[i - 1], 1).unwrap();
        let d = (s[0] - c4.orbit.xs[i][0]).abs().max((s[1] - c4.orbit.xs[i][1]).abs());
        assert!(d < 1e-11, "segment {i} starts {d:.1e} from where segment {} ends", i - 1);
    }
}

#[test]
fn a_branch_is_the_same_bits_on_one_thread_and_on_two_issue_39() {
    let sh = Shooting::new(0, 2, 2).unwrap();
    let x = settle(&Hardening, 1.6, [0.0, 0.0], 400);
    let set = Settings { max_points: 12, ..settings(0.8, 2.2, 0.05, 0.1) };
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| from_guess(&Hardening, &sh, 1.6, &x, -1.0, &set).unwrap())
    };
    let (a, b) = (on(1), on(2));
    assert_eq!(a.points.len(), 12);
    for (p, q) in a.points.iter().zip(&b.points) {
        assert_eq!(p.p.to_bits(), q.p.to_bits());
        assert!(p.xs.iter().flatten().zip(q.xs.iter().flatten()).all(|(u, v)| u.to_bits() == v.to_bits()));
        assert!(p
            .multipliers
            .iter()
            .zip(&q.multipliers)
            .all(|(u, v)| u.0.to_bits() == v.0.to_bits() && u.1.to_bits() == v.1.to_bits()));
    }
    assert_eq!(a, b);
}

#[test]
fn every_point_is_rederived_from_its_base_bit_for_bit_issue_39() {
    // the hardening Duffing branch through both folds: each point again from what it
    // keeps (its base's state and tangent, its arclength), located folds included
    use gearsweep::integrate::continuation::{point_again, start_again};
    use gearsweep::store::branches::same_bits;
    let sh = Shooting::new(0, 1, 1).unwrap();
    let x = settle(&Hardening, 1.0, [0.0, 0.0], 400);
    let set = settings(0.8, 2.2, 0.02, 0.1);
    let b = from_guess(&Hardening, &sh, 1.0, &x, 1.0, &set).unwrap();
    let folds = b.points.iter().filter(|p| p.special == Some(Special::Fold)).count();
    assert_eq!(folds, 2, "{}", describe(&b));
    let start = start_again(&Hardening, &sh, 1.0, &x, 1.0, &set.newton).unwrap();
    same_bits(&b.points[0], &start).unwrap();
    for (i, p) in b.points.iter().enumerate().skip(1) {
        let base = &b.points[p.base.expect("a point after the start has a base")];
        assert!(p.base.unwrap() < i && base.tangent.is_some());
        let again = point_again(&Hardening, &sh, base, p.s, p.ds, p.tangent.is_some(), &set.newton).unwrap();
        same_bits(p, &again).unwrap_or_else(|e| panic!("point {i} ({:?}): {e}", p.special));
    }
    // and a changed arclength is seen
    let p = &b.points[3];
    let off = point_again(&Hardening, &sh, &b.points[p.base.unwrap()], p.s * (1.0 + 1e-9), p.ds, true, &set.newton).unwrap();
    assert!(same_bits(p, &off).is_err());
}

#[test]
fn newton_says_why_it_fails_issue_39() {
    // no orbit near a guess far out (the state diverges), and a segments count that does
    // not divide the period
    let sh = Shooting::new(0, 1, 1).unwrap();
    let mut far = [0.0; N_STATE];
    far[0] = 1e4;
    let e = newton(
        &Hardening,
        &sh,
        guess(&Hardening, &sh, 1.0, &far).unwrap_or(gearsweep::integrate::shooting::Orbit { p: 1.0, xs: vec![far] }),
        None,
        &Newton::default(),
    )
    .unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("diverged") || msg.contains("did not converge") || msg.contains("stopped"), "{msg}");
    assert!(Shooting::new(0, 256, 3).unwrap_err().contains("must divide"));
    assert!(Shooting::new(0, 256, 0).unwrap_err().contains("must divide"));
}

/// x'' − 0.6x' + x = cos(1.3t): negative damping, so its one periodic orbit is unstable,
/// its multipliers per period e^{0.6π/1.3} ≈ 4.3 in modulus.
struct AntiDamped;
impl Family for AntiDamped {
    type Sys = Oscillator;
    fn at(&self, p: f64) -> Result<Rk4<Oscillator>, String> {
        Ok(Rk4::new(Oscillator::linear(-0.3, 1.0, p, 200, 2.0 * std::f64::consts::PI / p / 200.0)))
    }
}

#[test]
fn an_unstable_orbit_converges_at_its_round_off_floor_issue_39() {
    // over 16 periods one segment grows errors ~1.5e10-fold: the residual of single
    // shooting cannot get below about 1e-16 times that, far above tol, though the orbit
    // is fixed (the step Newton asks for is far below tol). 16 one-period segments grow
    // errors only 4.3-fold: there the plain test holds, and gives the orbit to compare.
    let nt = Newton { tol: 1e-11, max_iter: 20 };
    // the orbit is the forced response, unstable: (1 − ω²)A − 0.6ωB = 1, (1 − ω²)B + 0.6ωA = 0
    let (w, z) = (1.3f64, -0.3f64);
    let det = (1.0 - w * w).powi(2) + (2.0 * z * w).powi(2);
    let (a, b) = ((1.0 - w * w) / det, 2.0 * z * w / det);
    // started on the continuous orbit (its period-1 points, which every segment shares),
    // about RK4's error (1e-7) from the discrete one: over 16 periods that grows to 1e3,
    // and from further off the state would leave the 1e6 a run may reach
    let mut x0 = [0.0; N_STATE];
    (x0[0], x0[1]) = (a, b * w);
    let orbit = |m: usize| Orbit { p: w, xs: vec![x0; m] };
    let one = Shooting::new(0, 16, 1).unwrap();
    let many = Shooting::new(0, 16, 16).unwrap();
    let c1 = newton(&AntiDamped, &one, orbit(1), None, &nt).unwrap();
    let c16 = newton(&AntiDamped, &many, orbit(16), None, &nt).unwrap();
    let growth = c1.lin.growth();
    assert!(growth > 1e9, "one segment over 16 periods grows {growth:.1e}-fold");
    assert!(c1.residual > nt.tol && c1.residual <= nt.tol * growth, "residual {:.1e}, growth {growth:.1e}", c1.residual);
    assert!(c16.residual <= nt.tol && c16.lin.growth() < 10.0, "{} {}", c16.residual, c16.lin.growth());
    let d = (0..2).fold(0.0f64, |m, k| m.max((c1.orbit.xs[0][k] - c16.orbit.xs[0][k]).abs()));
    assert!(d < 1e-10, "single and multiple shooting {d:.1e} apart");
    assert!((c16.orbit.xs[0][0] - a).abs() < 1e-5, "x(0) = {} against {a} (RK4 at 200 steps per period)", c16.orbit.xs[0][0]);
    let m = c16.lin.multipliers().unwrap();
    assert!((modulus(m[0]) - (-z * 2.0 * std::f64::consts::PI / w * 16.0).exp()).abs() < 1e-3 * modulus(m[0]), "{m:?}");
}

/// The hardening oscillator at forcing amplitude `f` over ω.
struct HardeningAt(f64);
impl Family for HardeningAt {
    type Sys = Oscillator;
    fn at(&self, p: f64) -> Result<Rk4<Oscillator>, String> {
        let (c, b, _) = HARDENING;
        Ok(Rk4::new(Oscillator::new(c, 1.0, b, [(self.0, p), (0.0, 1.0)], 200)))
    }
}

#[test]
fn the_mathieu_doubling_curve_follows_the_tongue_boundary_to_its_tip_issue_39() {
    // the lower boundary of the first tongue as a curve in (δ, ε), from ε = 0.01 down to
    // the tip, where the damped tongue closes: ε = 2ζ to first order
    let zeta = 0.002;
    let sh = Shooting::new(0, 1, 1).unwrap();
    let fam = MathieuDelta { zeta, eps: 0.01 };
    let b = from_guess(
        &fam,
        &sh,
        0.24,
        &[0.0; N_STATE],
        1.0,
        &Settings { stop_at: Some(Special::PeriodDoubling), ..settings(0.24, 0.26, 0.001, 0.001) },
    )
    .unwrap();
    let n = b.points.len();
    let start = b.points[n - 1].clone();
    let before = b.points[..n - 1].iter().rev().find(|p| start.p - p.p >= 1e-4).unwrap().clone();
    assert_eq!(start.special, Some(Special::PeriodDoubling), "{}", describe(&b));
    let set = CurveSettings { p2_end: 0.0, dp2: 0.001, dp2_min: 1e-5, slice: settings(0.0, 1.0, 1e-4, 1e-3) };
    let c = curve(|eps| Ok(MathieuDelta { zeta, eps }), &sh, &before, &start, 0.01, &set, &mut |_| {});
    eprintln!("Mathieu −1 curve: {} points, {}", c.points.len(), c.end);
    assert!(c.points.len() >= 6, "{c:?}");
    for q in &c.points {
        let eps = q.p2;
        let want = 0.25 - eps * eps / 8.0 - (eps * eps / 4.0 - zeta * zeta).sqrt();
        // the expansion's next terms are O(ε³) and O(ζ²)
        assert!((q.point.p - want).abs() < 2e-6, "ε = {eps}: δ = {}, expansion {want}", q.point.p);
    }
    // every point again from the points before it, as verify re-derives a stored curve
    for k in 1..c.points.len() {
        let again = curve_point_again(
            |eps| Ok(MathieuDelta { zeta, eps }),
            &sh,
            Special::PeriodDoubling,
            &c.points[k.saturating_sub(2)..k],
            c.points[k].p2,
            &set.slice,
        )
        .unwrap();
        assert_eq!(again, c.points[k], "point {k} again");
    }
    let lowest = c.points.last().unwrap().p2;
    assert!(c.end.contains("the curve ends"), "{}", c.end);
    assert!(lowest > 2.0 * zeta && lowest < 2.0 * zeta * 1.05, "the curve ends at ε = {lowest}, the tip is at {}", 2.0 * zeta);
}

#[test]
fn the_hardening_duffing_folds_meet_in_a_cusp_near_harmonic_balance_s_issue_39() {
    use gearsweep::integrate::continuation::Point;
    // harmonic balance: the smallest F with three responses somewhere in ω
    let (c, b, f0) = HARDENING;
    let three = |f: f64| {
        (0..600).any(|i| {
            let w = 0.9 + 0.001 * i as f64;
            let g = |a: f64| ((1.0 - w * w) * a + 0.75 * b * a.powi(3)).powi(2) + (c * w * a).powi(2) - f * f;
            let signs = (1..4000).filter(|&k| (g(k as f64 * 1e-3) < 0.0) != (g((k + 1) as f64 * 1e-3) < 0.0)).count();
            signs == 3
        })
    };
    let (mut lo, mut hi) = (0.01, f0);
    for _ in 0..30 {
        let m = 0.5 * (lo + hi);
        if three(m) {
            hi = m;
        } else {
            lo = m;
        }
    }
    let cusp_hb = 0.5 * (lo + hi);
    let sh = Shooting::new(0, 1, 1).unwrap();
    let x = settle(&Hardening, 1.0, [0.0, 0.0], 400);
    let br = from_guess(&Hardening, &sh, 1.0, &x, 1.0, &settings(0.8, 2.2, 0.02, 0.1)).unwrap();
    let i = br.points.iter().position(|p| p.special == Some(Special::Fold)).unwrap();
    let upper: &Point = &br.points[i];
    let before: &Point = br.points[..i].iter().rev().find(|p| upper.p - p.p >= 2e-3).unwrap();
    let set = CurveSettings { p2_end: 0.0, dp2: 0.05, dp2_min: 2e-4, slice: settings(0.0, 3.0, 2e-3, 0.05) };
    // issue 39: the first step has the fold's own slope, so it
    // is taken at dp2 without a miss to learn it (before, the slope was 0 there)
    let (mut found, mut missed_first) = (0, 0);
    let cv = curve(|f| Ok(HardeningAt(f)), &sh, before, upper, f0, &set, &mut |step| match step {
        CurveStep::Found(_) => found += 1,
        CurveStep::Missed { .. } if found == 1 => missed_first += 1,
        CurveStep::Missed { .. } => {}
    });
    assert_eq!(missed_first, 0, "the first slice missed");
    assert_eq!(cv.points[1].p2.to_bits(), (f0 - set.dp2).to_bits(), "the first step is dp2");
    let last = cv.points.last().unwrap().p2;
    eprintln!(
        "hardening Duffing fold curve: {} points, ends at F = {last:.5} ({}); harmonic balance's cusp F = {cusp_hb:.5}",
        cv.points.len(),
        cv.end
    );
    assert!(cv.end.contains("the curve ends"), "{}", cv.end);
    assert!((last - cusp_hb).abs() < 0.1 * cusp_hb, "the fold curve ends at F = {last}, harmonic balance's cusp at {cusp_hb}");
    for k in 1..cv.points.len() {
        let q = &cv.points[k];
        let again =
            curve_point_again(|f| Ok(HardeningAt(f)), &sh, Special::Fold, &cv.points[k.saturating_sub(2)..k], q.p2, &set.slice);
        assert_eq!(again.as_ref(), Ok(q), "point {k} again");
    }
    // along the curve each point is a fold: a multiplier at +1
    for q in &cv.points {
        let near = q.point.multipliers.iter().map(|m| (m.0 - 1.0).hypot(m.1)).fold(f64::INFINITY, f64::min);
        assert!(near < 1e-5, "F = {}: {:?}", q.p2, q.point.multipliers);
    }
    // a curve cut after any of its points and followed on from there (what a resumed run
    // does) is the same bits as the curve that never stopped
    assert!(cv.points.len() >= 4, "{} points", cv.points.len());
    for cut in [1, 2, cv.points.len() - 1] {
        let on = curve_on(|f| Ok(HardeningAt(f)), &sh, Special::Fold, cv.points[..cut].to_vec(), &set, &mut |_| {});
        assert_eq!(on, cv, "the curve followed on after point {}", cut - 1);
    }
    // and so is the branch cut after any regular point (one that keeps its tangent)
    let regular: Vec<usize> = (0..br.points.len()).filter(|&k| br.points[k].tangent.is_some()).collect();
    assert!(regular.len() > 10);
    for &cut in [regular[0], regular[1], regular[regular.len() / 2], regular[regular.len() - 2]].iter() {
        let on = follow_on(&Hardening, &sh, br.points[..=cut].to_vec(), &settings(0.8, 2.2, 0.02, 0.1), &mut |_| {});
        assert_eq!(on, br, "the branch followed on after point {cut}");
    }
}
