//! Known oracles for the tangent and Lyapunov machinery (issue 3): the dual-number
//! Jacobian–vector product against finite differences, Lorenz's exponents, the damped
//! oscillator, and the inlined arc tangent against libm.

use gearsweep::integrate::generic::{rk4_step, OdeSystem};
use gearsweep::integrate::tangent::jvp;
use gearsweep::model::rhs::{rhs, PhaseTerms, TimeTerms};
use gearsweep::model::scalar::{atan, Scalar};
use gearsweep::model::tables::PhaseTable;
use gearsweep::model::{Model, Params, State, N_STATE};
use gearsweep::observe::lyapunov::{seeded_rng, TangentSet};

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

/// The exact Jacobian–vector product equals a central finite difference of the
/// stand-alone right-hand side at random states away from the backlash kinks.
#[test]
fn jvp_matches_central_difference_at_random_states() {
    let mut g = Lcg(42);
    let mut checked = 0;
    let mut tries = 0;
    while checked < 30 {
        tries += 1;
        assert!(tries < 10_000);
        let mut p = Params::default();
        p.Omega = 0.5 + 3.5 * g.next();
        p.D = 1.3 + 0.4 * g.next();
        let m = Model::new(&p);
        let wear = PhaseTable::new((0..64).map(|_| 0.5 * g.next()).collect());
        let comp = PhaseTable::new((0..64).map(|_| 0.3 * g.next()).collect());
        let tau = 1000.0 * g.next();
        let phi = g.next();
        let lambda = if phi < 0.5 { -1.0 } else { 1.0 };
        let mut s = [0.0; N_STATE];
        for i in 0..8 {
            s[i] = g.sym(0.3);
            s[9 + i] = g.sym(0.02);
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
        let jv = jvp(&m, &tt, &pt, lambda, &s, &v);
        let eps = 1e-6;
        let mut sp = s;
        let mut sm = s;
        for i in 0..N_STATE {
            sp[i] += eps * v[i];
            sm[i] -= eps * v[i];
        }
        let (fp, _) = rhs(&m, tau, phi, lambda, &sp, &wear, &comp);
        let (fm, _) = rhs(&m, tau, phi, lambda, &sm, &wear, &comp);
        let fd: Vec<f64> = (0..N_STATE).map(|i| (fp[i] - fm[i]) / (2.0 * eps)).collect();
        let diff: f64 = (0..N_STATE).map(|i| (jv[i] - fd[i]).powi(2)).sum::<f64>().sqrt();
        let size: f64 = jv.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!(diff <= 1e-6 * size, "state {checked}: |Jv - FD| = {diff:e}, |Jv| = {size:e}");
        checked += 1;
    }
}

struct Lorenz;
impl OdeSystem for Lorenz {
    fn dim(&self) -> usize {
        3
    }
    fn eval<T: Scalar>(&self, _t: f64, s: &[T; N_STATE], ds: &mut [T; N_STATE]) {
        let (x, y, z) = (s[0], s[1], s[2]);
        ds[0] = (y - x) * 10.0;
        ds[1] = x * (-z + 28.0) - y;
        ds[2] = x * y - z * (8.0 / 3.0);
    }
}

struct Damped(f64);
impl OdeSystem for Damped {
    fn dim(&self) -> usize {
        2
    }
    fn eval<T: Scalar>(&self, _t: f64, s: &[T; N_STATE], ds: &mut [T; N_STATE]) {
        ds[0] = s[1];
        ds[1] = -(s[1] * (2.0 * self.0)) - s[0];
    }
}

/// Exponents of `sys` from `k` tangent vectors over `periods` renormalisation intervals
/// of `steps` RK4 steps of size `h`, after `transient` intervals.
fn exponents<S: OdeSystem>(sys: &S, s0: State, k: usize, h: f64, steps: usize, transient: usize, periods: usize) -> Vec<f64> {
    let mut s = s0;
    let mut t = 0.0;
    let mut n = 0u64;
    for _ in 0..transient * steps {
        rk4_step(sys, t, h, &mut s, &mut []);
        n += 1;
        t = n as f64 * h;
    }
    let mut rng = seeded_rng(1, 0);
    let mut ts = TangentSet::new(k, sys.dim(), &mut rng);
    for _ in 0..periods {
        for _ in 0..steps {
            rk4_step(sys, t, h, &mut s, &mut ts.vectors);
            n += 1;
            t = n as f64 * h;
        }
        ts.renormalise(steps as f64 * h, sys.dim());
    }
    ts.exponents().unwrap()
}

#[test]
fn lorenz_top_exponent_and_spectrum_sum() {
    let mut s0 = [0.0; N_STATE];
    s0[0] = 1.0;
    s0[1] = 1.0;
    s0[2] = 20.0;
    let top = exponents(&Lorenz, s0, 1, 0.01, 100, 20, 5000)[0];
    assert!((top - 0.906).abs() <= 0.02, "Lorenz top exponent {top}");
    let full = exponents(&Lorenz, s0, 3, 0.01, 100, 20, 2000);
    let sum: f64 = full.iter().sum();
    assert!((sum + 13.667).abs() <= 0.01, "Lorenz spectrum {full:?} sums to {sum}");
    assert!((full[0] - 0.906).abs() <= 0.03 && full[1].abs() < 0.03, "Lorenz spectrum {full:?}");
}

#[test]
fn damped_oscillator_exponent() {
    let mut s0 = [0.0; N_STATE];
    s0[0] = 1.0;
    let top = exponents(&Damped(0.05), s0, 1, 0.01, 628, 0, 400)[0];
    assert!((top + 0.05).abs() <= 1e-3, "damped oscillator exponent {top}");
    let both = exponents(&Damped(0.05), s0, 2, 0.01, 628, 0, 400);
    assert!((both[0] + both[1] + 0.1).abs() <= 1e-6, "sum of both = trace = -2ζ: {both:?}");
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
