//! Known oracles for the integrator, the tangent and the Lyapunov machinery (issues 3
//! and 12): the dual-number Jacobian–vector product against finite differences, Lorenz's
//! exponents, the damped oscillator, the forced linear oscillator's exact steady state,
//! and the inlined arc tangent against libm. Every system here runs through the
//! production driver (`Rk4<S: System>`), the production Lyapunov observer and the
//! production Poincaré observer, as ChaosTools' tests do.

use crate::common::oscillator::Oscillator;
use gearsweep::integrate::oracles::Lorenz;
use gearsweep::integrate::tangent::jvp;
use gearsweep::integrate::{GearSystem, Rk4, System};
use gearsweep::model::rhs::{rhs, PhaseTerms, RhsAt, TimeTerms};
use gearsweep::model::scalar::atan;
use gearsweep::model::tables::PhaseTable;
use gearsweep::model::{Model, Params, RunSettings, State, N_STATE};
use gearsweep::observe::lyapunov::{random_orthonormal, seeded_rng, Lyapunov};
use gearsweep::observe::poincare::Poincare;

/// A small deterministic generator for test inputs.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn sym(&mut self, a: f64) -> f64 {
        a * (2.0 * self.next() - 1.0)
    }
}

#[test]
fn inlined_atan_matches_libm_within_two_ulps() {
    let mut g = Lcg(7);
    let mut worst: f64 = 0.0;
    for i in 0..2_000_000 {
        let x = if i % 2 == 0 { g.sym(4.0) } else { 10f64.powf(g.sym(20.0)) * if g.next() < 0.5 { -1.0 } else { 1.0 } };
        let (a, b) = (atan(x), x.atan());
        worst = worst.max((a - b).abs() / (b.abs() * f64::EPSILON));
    }
    assert!(worst <= 2.0, "worst error {worst} ulps");
    assert_eq!(atan(0.0).to_bits(), 0.0f64.to_bits());
    assert_eq!(atan(-0.0).to_bits(), (-0.0f64).to_bits());
    assert_eq!(atan(f64::INFINITY), std::f64::consts::FRAC_PI_2);
    assert!(atan(f64::NAN).is_nan());
}

/// The exact Jacobian–vector product of the production gear system equals a central
/// finite difference of the stand-alone right-hand side at random states away from the
/// backlash kinks, at random stages of random periods with random tables.
#[test]
fn jvp_matches_central_difference_at_random_states() {
    let mut g = Lcg(42);
    let mut checked = 0;
    let mut tries = 0;
    let run = RunSettings::default();
    let ns = run.steps_per_period as usize;
    while checked < 30 {
        tries += 1;
        assert!(tries < 10_000);
        let omega = 0.5 + 3.5 * g.next();
        let p = Params { Omega: omega, D: 1.3 + 0.4 * g.next(), ..Params::default() };
        let m = Model::new(&p);
        let wear = PhaseTable::new((0..64).map(|_| 0.5 * g.next()).collect());
        let comp = PhaseTable::new((0..64).map(|_| 0.3 * g.next()).collect());
        let mut sys = GearSystem::new(&m, &run).unwrap();
        sys.set_tables(&wear, &comp);
        let n = (g.next() * 2000.0) as u64;
        let k = ((g.next() * ns as f64) as usize).min(ns - 1);
        let i = 2 * k + (g.next() * 3.0) as usize % 3;
        sys.prepare(n);
        let tau = sys.period_start(n) + i as f64 * 0.5 * sys.h();
        let phi = i as f64 / (2 * ns) as f64;
        let lambda = if k < ns / 2 { -1.0 } else { 1.0 };
        let mut s = [0.0; N_STATE];
        for j in 0..8 {
            s[j] = g.sym(0.3);
            s[9 + j] = g.sym(0.02);
        }
        s[8] = g.sym(2.5);
        s[17] = g.sym(0.5);
        // Away from the kinks of f_b: |Xh ∓ b̄| > 0.05.
        let tt = TimeTerms::exact(&m, tau);
        let pt = PhaseTerms::at(&m, phi, &wear, &comp);
        let b = (p.b0 + tt.z + pt.wear).max(0.0);
        if (s[8].abs() - b).abs() < 0.05 || m.ecc2(&s) > 0.8 {
            continue;
        }
        let mut v = [0.0; N_STATE];
        for x in v.iter_mut() {
            *x = g.sym(1.0);
        }
        let jv = jvp(&sys, k, i, &s, &v);
        let eps = 1e-6;
        let mut sp = s;
        let mut sm = s;
        for j in 0..N_STATE {
            sp[j] += eps * v[j];
            sm[j] -= eps * v[j];
        }
        let (fp, _) = rhs(&m, &RhsAt { tau, phi, lambda, wear: &wear, compliance: &comp }, &sp);
        let (fm, _) = rhs(&m, &RhsAt { tau, phi, lambda, wear: &wear, compliance: &comp }, &sm);
        let fd: Vec<f64> = (0..N_STATE).map(|j| (fp[j] - fm[j]) / (2.0 * eps)).collect();
        let diff: f64 = (0..N_STATE).map(|j| (jv[j] - fd[j]).powi(2)).sum::<f64>().sqrt();
        let size: f64 = jv.iter().map(|x| x * x).sum::<f64>().sqrt();
        // The grid's phasor-rotated terms agree with the exact ones to round-off, so the
        // tolerance also covers the grid against TimeTerms::exact.
        assert!(diff <= 1e-6 * size, "state {checked}: |Jv - FD| = {diff:e}, |Jv| = {size:e}");
        checked += 1;
    }
}

/// Exponents of `sys` from `k` tangent vectors renormalised at every period end over
/// `periods` periods after `transient` periods, through the production driver and the
/// production Lyapunov observer.
fn exponents<S: System>(sys: S, s0: State, k: usize, transient: u64, periods: u64) -> Vec<f64> {
    let dim = sys.dim();
    let mut rk = Rk4::new(sys);
    let (steps, dt) = (rk.steps_per_period(), rk.steps_per_period() as f64 * rk.h());
    let mut s = s0;
    for n in 0..transient {
        rk.period(n, &mut s, &mut [], &mut ()).unwrap();
    }
    let mut tangents = random_orthonormal(k, dim, &mut seeded_rng(1, 0));
    let mut lya = Lyapunov::new(k, dim, steps, dt);
    for n in transient..transient + periods {
        rk.period(n, &mut s, &mut tangents, &mut lya).unwrap();
    }
    lya.exponents().unwrap()
}

#[test]
fn lorenz_top_exponent_and_spectrum_sum() {
    let mut s0 = [0.0; N_STATE];
    s0[0] = 1.0;
    s0[1] = 1.0;
    s0[2] = 20.0;
    let lorenz = || Lorenz { h: 0.01, steps: 100 };
    let top = exponents(lorenz(), s0, 1, 20, 5000)[0];
    assert!((top - 0.906).abs() <= 0.02, "Lorenz top exponent {top}");
    let full = exponents(lorenz(), s0, 3, 20, 2000);
    let sum: f64 = full.iter().sum();
    assert!((sum + 13.667).abs() <= 0.01, "Lorenz spectrum {full:?} sums to {sum}");
    assert!((full[0] - 0.906).abs() <= 0.03 && full[1].abs() < 0.03, "Lorenz spectrum {full:?}");
}

/// Issue 25: `top_lyapunov_err`, the batch-means standard error, on the Lorenz system
/// (λ1 = 0.9056, Sprott 2003): over 20 consecutive windows of 1000 time units the
/// estimates scatter about the known value as their errors say (about 95 % within two
/// errors), and the error of a window 4× longer is about half.
#[test]
fn lorenz_top_exponent_error_covers_the_known_value() {
    let mut s = [0.0; N_STATE];
    s[0] = 1.0;
    s[1] = 1.0;
    s[2] = 20.0;
    let mut rk = Rk4::new(Lorenz { h: 0.01, steps: 100 });
    for n in 0..20 {
        rk.period(n, &mut s, &mut [], &mut ()).unwrap();
    }
    let mut n0 = 20;
    let mut window = |periods: u64| -> (f64, f64) {
        let mut tangents = random_orthonormal(1, 3, &mut seeded_rng(1, n0));
        let mut lya = Lyapunov::with_error(1, 3, 100, 1.0, periods as usize);
        for n in n0..n0 + periods {
            rk.period(n, &mut s, &mut tangents, &mut lya).unwrap();
        }
        n0 += periods;
        (lya.exponents().unwrap()[0], lya.top_error().unwrap())
    };
    let runs: Vec<(f64, f64)> = (0..20).map(|_| window(1000)).collect();
    let within = runs.iter().filter(|(l, e)| (l - 0.9056).abs() <= 2.0 * e).count();
    let mean_err = runs.iter().map(|r| r.1).sum::<f64>() / 20.0;
    let scatter = (runs.iter().map(|r| (r.0 - 0.9056).powi(2)).sum::<f64>() / 20.0).sqrt();
    eprintln!("Lorenz: {within} of 20 windows within 2 errors; mean error {mean_err:.4}, rms deviation {scatter:.4}");
    assert!(within >= 16, "{runs:?}");
    // the error estimates the actual scatter (to within the noise of 20 windows)
    assert!(scatter / mean_err > 0.6 && scatter / mean_err < 1.6, "rms deviation {scatter}, mean error {mean_err}");
    let long = window(4000);
    assert!((long.0 - 0.9056).abs() <= 3.0 * long.1, "{long:?}");
    assert!(mean_err / long.1 > 1.4 && mean_err / long.1 < 2.9, "error {mean_err} over 1000, {} over 4000", long.1);
}

#[test]
fn damped_oscillator_exponent() {
    let mut s0 = [0.0; N_STATE];
    s0[0] = 1.0;
    let free = || Oscillator::linear(0.05, 0.0, 1.0, 628, 0.01);
    let top = exponents(free(), s0, 1, 0, 400)[0];
    assert!((top + 0.05).abs() <= 1e-3, "damped oscillator exponent {top}");
    let both = exponents(free(), s0, 2, 0, 400);
    assert!((both[0] + both[1] + 0.1).abs() <= 1e-6, "sum of both = trace = -2ζ: {both:?}");
}

/// The forced linear oscillator settles on x(t) = A·cos(ω·t − δ) with
/// A = F/√((1 − ω²)² + (2ζω)²), tan δ = 2ζω/(1 − ω²): its Poincaré points (production
/// observer, one per forcing period) converge to (A·cos δ, A·ω·sin δ) at fourth order in
/// h, and both exponents are −ζ (the forcing does not change the linear flow).
#[test]
fn forced_oscillator_poincare_points_hit_the_exact_steady_state() {
    let (zeta, force, omega): (f64, f64, f64) = (0.1, 0.7, 1.3);
    let amp = force / ((1.0 - omega * omega).powi(2) + (2.0 * zeta * omega).powi(2)).sqrt();
    let delta = (2.0 * zeta * omega).atan2(1.0 - omega * omega);
    let exact = [amp * delta.cos(), amp * omega * delta.sin()];
    let period = 2.0 * std::f64::consts::PI / omega;
    let mut errs = vec![];
    for steps in [32usize, 64, 128] {
        let mut rk = Rk4::new(Oscillator::linear(zeta, force, omega, steps, period / steps as f64));
        let mut s = [0.0; N_STATE];
        // e^(−ζ·t) over 400 periods is 1e-84: only the steady state is left.
        for n in 0..400 {
            rk.period(n, &mut s, &mut [], &mut ()).unwrap();
        }
        let mut p = Poincare::default();
        for n in 400..410 {
            rk.period(n, &mut s, &mut [], &mut p).unwrap();
        }
        assert_eq!(p.points.len(), 10);
        let last = p.points.last().unwrap();
        assert!((last.tau - 410.0 * steps as f64 * (period / steps as f64)).abs() < 1e-9);
        let spread = p.points.iter().map(|q| (q.state[0] - last.state[0]).abs()).fold(0.0, f64::max);
        assert!(spread < 1e-12, "{steps} steps: Poincaré points not periodic ({spread:e})");
        errs.push(((last.state[0] - exact[0]).powi(2) + (last.state[1] - exact[1]).powi(2)).sqrt());
    }
    let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("forced oscillator errors {errs:?}, orders {orders:?}");
    assert!(errs[2] < 2e-7, "error at 128 steps {:e}", errs[2]);
    for o in &orders {
        assert!((o - 4.0).abs() <= 0.3, "observed order {o} (errors {errs:?})");
    }
    let both = exponents(Oscillator::linear(zeta, force, omega, 128, period / 128.0), [0.0; N_STATE], 2, 0, 200);
    assert!(both.iter().all(|l| (l + zeta).abs() < 1e-3), "exponents {both:?}, expected −ζ twice");
}

/// A cosine of amplitude a at a multiple of the mesh frequency shows a peak of a there
/// (Hann window, single-sided 2|X_k|/Σw), and a constant offset shows nothing.
#[test]
fn spectrum_of_a_cosine_peaks_at_its_amplitude() {
    use gearsweep::observe::spectrum::amplitude_spectrum;
    let (ns, periods) = (64usize, 50usize);
    let x: Vec<f64> = (0..ns * periods)
        .map(|i| {
            let t = i as f64 / ns as f64; // in mesh periods
            3.0 + 0.7 * (2.0 * std::f64::consts::PI * 1.5 * t).cos() + 0.2 * (2.0 * std::f64::consts::PI * 2.0 * t + 0.3).cos()
        })
        .collect();
    let spec = amplitude_spectrum(&x, ns, 4.0);
    assert!((spec.last().unwrap().freq_ratio - 4.0).abs() < 1e-12);
    let at = |f: f64| spec.iter().find(|l| (l.freq_ratio - f).abs() < 1e-9).unwrap().amplitude;
    assert!((at(1.5) - 0.7).abs() < 1e-9, "{}", at(1.5));
    assert!((at(2.0) - 0.2).abs() < 1e-9, "{}", at(2.0));
    assert!(at(0.0) < 1e-9, "mean removed");
    assert!(at(3.0) < 1e-9);
}
