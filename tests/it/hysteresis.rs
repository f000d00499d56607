//! Issue 13, parts 4 and 5 on an oracle with a known answer: the hardening Duffing
//! oscillator x'' + c·x' + x + b·x³ = F·cos(ωt) (c = 0.1, b = 0.3, F = 0.5), whose
//! resonance bends towards higher ω. First-order harmonic balance (Nayfeh & Mook,
//! "Nonlinear Oscillations", Wiley 1979, §4.1; Jordan & Smith, "Nonlinear Ordinary
//! Differential Equations", 4th ed., OUP 2007, §7.3) gives the amplitude A of the
//! periodic response from [(1 − ω²)·A + ¾·b·A³]² + (c·ω·A)² = F²: three roots (two
//! stable responses and an unstable one between them) inside a band of ω, one outside.
//! An up-sweep rides the large response to the band's top and jumps down; a down-sweep
//! rides the small one to the band's bottom and jumps up.
//!
//! Each point is integrated by the production stepper (`Rk4`) with the production
//! Poincaré observer and classified by the production `classify`; a chain seeds each
//! point with the previous point's final state at the period it ended at, as
//! `seed_from_previous` does (issue 29; the forcing here is exactly periodic, so the
//! period only changes round-off); the basin
//! map is numbered by the production `number_attractors`.

use crate::common::oscillator::{Oscillator, HARDENING};
use gearsweep::integrate::Rk4;
use gearsweep::model::{State, N_STATE};
use gearsweep::observe::poincare::Poincare;
use gearsweep::observe::regime::{classify, Motion, RegimeSettings};
use gearsweep::sweep::basin::{number_attractors, Recorded};

const SETTINGS: RegimeSettings = RegimeSettings { max_period: 8, motion_tol: 1e-4, lyapunov_tol: 0.005 };
const TRANSIENT: u64 = 150;
const RECORD: u64 = 60;

/// The harmonic-balance amplitudes at ω, smallest first (1 or 3 of them).
pub(crate) fn harmonic_balance(omega: f64) -> Vec<f64> {
    let (c, b, f) = HARDENING;
    let g = |a: f64| ((1.0 - omega * omega) * a + 0.75 * b * a.powi(3)).powi(2) + (c * omega * a).powi(2) - f * f;
    // bracket the sign changes of g on a fine grid, then bisect
    let (n, top) = (20_000, 5.0);
    let mut roots = Vec::new();
    for i in 0..n {
        let (mut lo, mut hi) = (top * i as f64 / n as f64, top * (i + 1) as f64 / n as f64);
        if g(lo).signum() == g(hi).signum() {
            continue;
        }
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if g(lo).signum() == g(mid).signum() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        roots.push(0.5 * (lo + hi));
    }
    roots
}

/// One point from `start` at period `n0`: the recorded Poincaré points (x, x'), the end
/// state and the period it ends at.
fn run_from(omega: f64, start: [f64; 2], n0: u64) -> (Vec<[f64; 2]>, [f64; 2], u64) {
    let mut rk = Rk4::new(Oscillator::hardening(omega));
    let mut s: State = [0.0; N_STATE];
    s[..2].copy_from_slice(&start);
    for n in n0..n0 + TRANSIENT {
        rk.period(n, &mut s, &mut [], &mut ()).unwrap();
    }
    let mut p = Poincare::with_capacity(RECORD as usize);
    for n in n0 + TRANSIENT..n0 + TRANSIENT + RECORD {
        rk.period(n, &mut s, &mut [], &mut p).unwrap();
    }
    (p.points.iter().map(|q| [q.state[0], q.state[1]]).collect(), [s[0], s[1]], n0 + TRANSIENT + RECORD)
}

/// One point from `start` at period 0 (a basin map's start).
fn run(omega: f64, start: [f64; 2]) -> (Vec<[f64; 2]>, [f64; 2]) {
    let (p, s, _) = run_from(omega, start, 0);
    (p, s)
}

/// The response amplitude from a Poincaré point of a near-harmonic response.
fn amplitude(p: [f64; 2], omega: f64) -> f64 {
    (p[0] * p[0] + (p[1] / omega).powi(2)).sqrt()
}

/// A seeded chain over `omegas`, in their order: (ω, amplitude) of each point, which
/// must be periodic with period 1.
fn chain(omegas: &[f64]) -> Vec<(f64, f64)> {
    let (mut start, mut n0) = ([0.0, 0.0], 0);
    omegas
        .iter()
        .map(|&w| {
            let (pts, end, n_end) = run_from(w, start, n0);
            n0 = n_end;
            let refs: Vec<&[f64]> = pts.iter().map(|p| p.as_slice()).collect();
            let phi: Vec<f64> = pts.iter().map(|p| p[0]).collect();
            let g = classify(&refs, &phi, None, false, &SETTINGS);
            assert_eq!((g.motion, g.n), (Motion::Periodic, 1), "ω = {w}: {g:?}");
            start = end;
            (w, amplitude(*pts.last().unwrap(), w))
        })
        .collect()
}

#[test]
fn up_and_down_sweeps_differ_inside_the_hysteresis_band_and_agree_outside() {
    let omegas: Vec<f64> = (0..=70).map(|i| 0.8 + 0.02 * i as f64).collect();
    let band: Vec<f64> = omegas.iter().copied().filter(|&w| harmonic_balance(w).len() == 3).collect();
    let (lo, hi) = (band[0], *band.last().unwrap());
    assert!(lo > 1.2 && hi < 1.8 && hi - lo > 0.3, "harmonic balance band [{lo}, {hi}]");
    let up = chain(&omegas);
    let down_order: Vec<f64> = omegas.iter().rev().copied().collect();
    let mut down = chain(&down_order);
    down.reverse();
    let margin = 0.05;
    let (mut inside, mut outside) = (0, 0);
    let mut worst: f64 = 0.0;
    for (&(w, a_up), &(_, a_down)) in up.iter().zip(&down) {
        let hb = harmonic_balance(w);
        if w > lo + margin && w < hi - margin {
            worst = worst.max(((a_up - hb[2]) / hb[2]).abs()).max(((a_down - hb[0]) / hb[0]).abs());
            // the up-sweep on the large response, the down-sweep on the small one
            let (small, large) = (hb[0], hb[2]);
            assert!((a_up - large).abs() < 0.1 * large, "ω = {w}: up {a_up}, harmonic balance {large}");
            assert!((a_down - small).abs() < 0.1 * small, "ω = {w}: down {a_down}, harmonic balance {small}");
            assert!(a_up > 2.0 * a_down, "ω = {w}: up {a_up}, down {a_down}");
            inside += 1;
        } else if w < lo - margin || w > hi + margin {
            // one response: the two sweeps meet it
            assert!((a_up - a_down).abs() < 1e-6 * a_up.max(1.0), "ω = {w}: up {a_up}, down {a_down}");
            assert!((a_up - hb[0]).abs() < 0.1 * hb[0], "ω = {w}: {a_up}, harmonic balance {}", hb[0]);
            outside += 1;
        }
    }
    eprintln!(
        "band [{lo}, {hi}], {inside} inside, {outside} outside; largest relative distance to harmonic balance inside: {worst:.4}"
    );
    assert!(inside >= 12 && outside >= 40, "{inside} points inside the band, {outside} outside");
}

#[test]
fn a_basin_map_inside_the_band_finds_both_responses() {
    let hb = harmonic_balance(1.5);
    assert_eq!(hb.len(), 3, "ω = 1.5 lies in the band: {hb:?}");
    let grid: Vec<f64> = (0..12).map(|i| -3.0 + 6.0 * i as f64 / 11.0).collect();
    let mut runs = Vec::new();
    for &x0 in &grid {
        for &v0 in &grid {
            runs.push(run(1.5, [x0, v0]).0);
        }
    }
    let jobs: Vec<Recorded> = runs
        .iter()
        .map(|pts| {
            let refs: Vec<&[f64]> = pts.iter().map(|p| p.as_slice()).collect();
            let phi: Vec<f64> = pts.iter().map(|p| p[0]).collect();
            let g = classify(&refs, &phi, None, false, &SETTINGS);
            assert_eq!((g.motion, g.n), (Motion::Periodic, 1), "{g:?}");
            Some((Some(1), refs))
        })
        .collect();
    let labels = number_attractors(&jobs, SETTINGS.motion_tol);
    let mut amp = [Vec::new(), Vec::new()];
    for (l, pts) in labels.iter().zip(&runs) {
        let l = l.expect("every job has a record") as usize;
        assert!(l < 2, "a third attractor: label {l}");
        amp[l].push(amplitude(pts[0], 1.5));
    }
    // each attractor is one of the two stable harmonic-balance responses, all its
    // jobs on the same one
    let mut found = Vec::new();
    for a in &amp {
        assert!(!a.is_empty(), "both attractors are reached: {:?}", amp.iter().map(Vec::len).collect::<Vec<_>>());
        let spread = a.iter().fold(0.0f64, |m, x| m.max((x - a[0]).abs()));
        assert!(spread < 1e-5, "one attractor, amplitudes {spread} apart");
        let which = if (a[0] - hb[0]).abs() < 0.1 * hb[0] {
            0
        } else if (a[0] - hb[2]).abs() < 0.1 * hb[2] {
            2
        } else {
            panic!("amplitude {} is neither response of {hb:?}", a[0])
        };
        found.push(which);
    }
    eprintln!(
        "basin: {} and {} jobs, amplitudes {:.4} and {:.4}, harmonic balance {hb:?}",
        amp[0].len(),
        amp[1].len(),
        amp[0][0],
        amp[1][0]
    );
    found.sort();
    assert_eq!(found, [0, 2]);
}
