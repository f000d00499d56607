//! Issue 25's oracles for the Floquet multipliers and the transition finder, through the
//! production `Rk4`, `floquet::monodromy`, the classifier and `transitions::find`:
//!
//! - the damped Mathieu equation x'' + 2ζx' + (δ + ε cos t)x = 0: det M = exp(−4πζ)
//!   (Liouville), converging at RK4's fourth order; at ζ = 0 the edges of the first two
//!   instability tongues, located along δ by refining the finder's brackets, against
//!   the expansions δ = 1/4 ∓ ε/2 − ε²/8 (a multiplier through −1, a 2T solution on the
//!   curve) and δ = 1 − ε²/12, 1 + 5ε²/12 (through +1, a T solution): what is left is
//!   the expansion's next term (Nayfeh & Mook 1979 §5.2; Abramowitz & Stegun 20.2.25 in
//!   the variables a = 4δ, q = −2ε);
//! - the hardening Duffing oscillator of tests/it/hysteresis.rs: the jump of its up
//!   sweep located as a fold against the harmonic-balance fold, and its multiplier
//!   going to +1 there;
//! - the double-well Duffing oscillator: its first period doubling located, typed by a
//!   multiplier through −1.

use crate::common::oscillator::Oscillator;
use gearsweep::integrate::floquet::{determinant, modulus, monodromy, multipliers};
use gearsweep::integrate::oracles::Mathieu;
use gearsweep::integrate::{Rk4, System};
use gearsweep::model::{State, N_STATE};
use gearsweep::observe::poincare::Poincare;
use gearsweep::observe::regime::{classify_with, spreads, Motion, RegimeSettings};
use gearsweep::observe::transitions::{find, Kind, Sample, Walk};
use std::f64::consts::PI;

fn mathieu_monodromy(zeta: f64, delta: f64, eps: f64, steps: usize) -> Vec<State> {
    monodromy(&mut Rk4::new(Mathieu::new(zeta, delta, eps, steps)), 0, &[0.0; N_STATE], 1, 2).unwrap()
}

#[test]
fn mathieu_det_m_is_exp_minus_4_pi_zeta_at_fourth_order() {
    for &(zeta, delta, eps) in &[(0.05, 0.3, 0.3), (0.01, 1.0, 0.5), (0.2, 0.7, 1.0), (0.0, 0.25, 0.1)] {
        let want = (-4.0 * PI * zeta).exp();
        let err = |steps| (determinant(&mathieu_monodromy(zeta, delta, eps, steps)) - want).abs();
        let fine = err(4000);
        assert!(fine < 1e-10, "ζ = {zeta}, δ = {delta}, ε = {eps}: |det M − e^(−4πζ)| = {fine:e}");
        // halving the step divides the error by about 2^4 = 16: the observed order
        let (e1, e2) = (err(400), err(800));
        let order = (e1 / e2).log2();
        // (undamped, det M = 1 is kept to a higher order: e2 is at round-off)
        assert!(e2 < 1e-12 || (order - 4.0).abs() < 0.4, "ζ = {zeta}, δ = {delta}, ε = {eps}: {e1:e} / {e2:e}: order {order}");
    }
}

/// The sample of the zero solution at δ: periodic 1T, with its multipliers.
fn mathieu_sample(delta: f64, eps: f64, job: u64) -> Sample {
    let f = multipliers(&mathieu_monodromy(0.0, delta, eps, 4000)).unwrap();
    Sample {
        x: delta,
        job,
        level: 0,
        status: "ok".into(),
        motion: Motion::Periodic,
        period: Some(1),
        groups: None,
        lambda: None,
        spreads: vec![0.0],
        floquet: Some(f),
        response: None,
        motion_tol: 1e-9,
        lyapunov_tol: 0.0,
        settled: Some(true),
        system_i: None,
        forcing_period: Some(1),
        seeded: None,
        floquet_err: None,
    }
}

/// Refines the finder's brackets (the midpoint of each, `levels` times) on `line`.
fn refine(mut line: Vec<Sample>, levels: usize, at: impl Fn(f64, u64) -> Sample) -> Vec<Sample> {
    for _ in 0..levels {
        let brackets: Vec<(f64, f64)> = find(&line).iter().map(|t| (line[t.a].x, line[t.b].x)).collect();
        for (a, b) in brackets {
            let n = line.len() as u64;
            line.push(at(0.5 * (a + b), n));
        }
        line.sort_by(|p, q| p.x.total_cmp(&q.x));
    }
    line
}

/// The Poincaré sequence of the Mathieu equation from `start` over `periods` periods,
/// classified by the production classifier.
fn mathieu_motion(delta: f64, eps: f64, start: State, periods: usize) -> (Motion, u32) {
    let mut rk = Rk4::new(Mathieu::new(0.0, delta, eps, 4000));
    let mut s = start;
    let mut p = Poincare::with_capacity(periods);
    for n in 0..periods as u64 {
        rk.period(n, &mut s, &mut [], &mut p).unwrap();
    }
    let pts: Vec<&[f64]> = p.points.iter().map(|q| &q.state[..2]).collect();
    let phi: Vec<f64> = p.points.iter().map(|q| q.state[0]).collect();
    // (the unit solution drifts by about periods·√(distance to the curve) in phase)
    let set = RegimeSettings { max_period: 8, motion_tol: 1e-4, lyapunov_tol: 0.0 };
    let g = classify_with(&spreads(&pts, 8), &pts, &phi, None, false, &set);
    (g.motion, g.n)
}

#[test]
fn mathieu_tongues_are_located_along_delta_to_the_order_of_their_expansions() {
    for eps in [0.1, 0.2] {
        let grid: Vec<Sample> = (0..=1200).map(|i| mathieu_sample(0.1 + 0.001 * i as f64, eps, i)).collect();
        let line = refine(grid, 36, |d, j| mathieu_sample(d, eps, j));
        let found = find(&line);
        let kinds: Vec<Kind> = found.iter().map(|t| t.kind).collect();
        assert_eq!(kinds, [Kind::PeriodDoubling, Kind::PeriodDoubling, Kind::Fold, Kind::Fold], "ε = {eps}: {found:#?}");
        let e2 = eps * eps;
        // (the expansion to the issue's order, its next term)
        let curves = [
            (0.25 - eps / 2.0 - e2 / 8.0, eps.powi(3) / 32.0),
            (0.25 + eps / 2.0 - e2 / 8.0, -eps.powi(3) / 32.0),
            (1.0 - e2 / 12.0, 5.0 * e2 * e2 / 3456.0),
            (1.0 + 5.0 * e2 / 12.0, -763.0 * e2 * e2 / 3456.0),
        ];
        for (t, (want, next)) in found.iter().zip(curves) {
            let (a, b) = (&line[t.a], &line[t.b]);
            assert!(b.x - a.x < 1e-12, "ε = {eps}: bracket [{}, {}]", a.x, b.x);
            let located = 0.5 * (a.x + b.x);
            let rest = located - want;
            assert!(
                (rest / next - 1.0).abs() < 0.2,
                "ε = {eps}: δ = {located}, expansion {want}, left {rest:e}, next term {next:e}"
            );
            // on the curve: the multiplier at ±1, and a solution of period 2T (first
            // tongue) or T (second) that the classifier recognises
            let m = t.multiplier.unwrap();
            let (target, period) = if t.kind == Kind::PeriodDoubling { (-1.0, 2) } else { (1.0, 1) };
            assert!((m.0 - target).abs() < 1e-3 && m.1 == 0.0, "ε = {eps}: {m:?}");
            let cols = mathieu_monodromy(0.0, located, eps, 4000);
            let mu = multipliers(&cols).unwrap();
            let mu = mu.iter().min_by(|p, q| (p.0 - target).abs().total_cmp(&(q.0 - target).abs())).unwrap().0;
            // the eigenvector of M for μ: (M01, μ − M00)
            let mut v = [0.0; N_STATE];
            v[0] = cols[1][0];
            v[1] = mu - cols[0][0];
            let norm = v[0].hypot(v[1]);
            v[0] /= norm;
            v[1] /= norm;
            assert_eq!(mathieu_motion(located, eps, v, 40), (Motion::Periodic, period), "ε = {eps}, δ = {located}");
        }
    }
}

/// The line of an oscillator's periodic responses along its forcing parameter: each
/// point from `start` (or the previous point's end, `chain`), its verdict, its
/// multipliers and its response (the Poincaré x's spread over the record, max − min).
fn oscillator_sample_after(sys: Oscillator, x: f64, start: State, job: u64, transient: u64) -> (Sample, State) {
    let mut rk = Rk4::new(sys);
    let mut s = start;
    for n in 0..transient {
        rk.period(n, &mut s, &mut [], &mut ()).unwrap();
    }
    let mut p = Poincare::with_capacity(64);
    for n in transient..transient + 64 {
        rk.period(n, &mut s, &mut [], &mut p).unwrap();
    }
    let pts: Vec<&[f64]> = p.points.iter().map(|q| &q.state[..2]).collect();
    let phi: Vec<f64> = p.points.iter().map(|q| q.state[0]).collect();
    let set = RegimeSettings { max_period: 8, motion_tol: 1e-4, lyapunov_tol: 0.0 };
    let sp = spreads(&pts, 8);
    let g = classify_with(&sp, &pts, &phi, None, false, &set);
    let period = (g.motion == Motion::Periodic).then_some(g.n);
    let end = transient + 64;
    let floquet = period.map(|n| multipliers(&monodromy(&mut rk, end, &s, n as u64, 2).unwrap()).unwrap());
    // the amplitude of x over the last period, sampled on its steps
    let mut y = s;
    let mut obs = MaxAbs(0.0);
    rk.period(end, &mut y, &mut [], &mut obs).unwrap();
    let amp = obs.0;
    let sample = Sample {
        x,
        job,
        level: 0,
        status: "ok".into(),
        motion: g.motion,
        period,
        groups: None,
        lambda: None,
        spreads: sp,
        floquet,
        response: Some(amp),
        motion_tol: set.motion_tol,
        lyapunov_tol: 0.0,
        settled: Some(true),
        system_i: None,
        forcing_period: Some(1),
        seeded: Some(Walk::Up),
        floquet_err: None,
    };
    (sample, s)
}

/// The largest |x| over the steps of a period.
struct MaxAbs(f64);
impl<S: System> gearsweep::integrate::observer::Observer<S> for MaxAbs {
    fn step(&mut self, _: &gearsweep::integrate::observer::StepStart<S::Eval>, end: &State, _: &mut [State]) {
        self.0 = self.0.max(end[0].abs());
    }
}

#[test]
fn the_hardening_duffing_jump_is_a_fold_at_the_harmonic_balance_fold() {
    use crate::hysteresis::harmonic_balance;
    // up sweep, each ω from the previous end (the large branch followed to its end)
    let mut s = [0.0; N_STATE];
    let mut line: Vec<(Sample, State)> = (0..=50)
        .map(|i| {
            let w = 1.0 + 0.02 * i as f64;
            let (p, end) = oscillator_sample_after(Oscillator::hardening(w), w, s, i, 1500);
            s = end;
            (p, end)
        })
        .collect();
    let samples = |l: &[(Sample, State)]| l.iter().map(|p| p.0.clone()).collect::<Vec<_>>();
    let coarse = find(&samples(&line));
    assert_eq!(coarse.len(), 1, "{coarse:#?}");
    assert_eq!(coarse[0].kind, Kind::Fold, "{coarse:#?}");
    // the [refine] rule of an up sweep: the midpoint of the bracket, seeded from the
    // end of its lower point (the neighbour the chain comes from), level after level
    // (near the fold a point may also see its multiplier at +1 before the jump: a second
    // fold row beside the jump's, one bracket away)
    let jump_row = |l: &[(Sample, State)]| {
        let t = find(&samples(l));
        assert!(t.iter().all(|t| t.kind == Kind::Fold) && t.len() <= 2, "{t:#?}");
        let j = t.iter().find(|t| t.reason.contains("jumps")).cloned().unwrap_or_else(|| panic!("no jump: {t:#?}"));
        assert!(t.iter().all(|u| u.a.abs_diff(j.a) <= 1), "{t:#?}");
        j
    };
    for level in 0..12 {
        let t = jump_row(&line);
        let m = 0.5 * (line[t.a].0.x + line[t.b].0.x);
        let (p, end) = oscillator_sample_after(Oscillator::hardening(m), m, line[t.a].1, 100 + level, 1500);
        line.insert(t.b, (p, end));
    }
    let t = [jump_row(&line)];
    let (a, b) = (line[t[0].a].0.x, line[t[0].b].0.x);
    assert!(b - a < 1e-5, "bracket [{a}, {b}]");
    let last = line[t[0].a].0.clone();
    // harmonic balance: the top of the band of three responses, where the large one ends
    let mut lo3 = (0..60).map(|i| 1.2 + 0.01 * i as f64).find(|&w| harmonic_balance(w).len() == 3).unwrap();
    let mut hi3 = 2.0;
    assert_eq!(harmonic_balance(hi3).len(), 1);
    for _ in 0..40 {
        let m = 0.5 * (lo3 + hi3);
        if harmonic_balance(m).len() == 3 {
            lo3 = m;
        } else {
            hi3 = m;
        }
    }
    let fold = 0.5 * (lo3 + hi3);
    let located = 0.5 * (a + b);
    eprintln!("hardening Duffing: fold located at ω = {located:.5}, harmonic balance {fold:.5}");
    assert!((located - fold).abs() / fold < 0.01, "located {located}, harmonic balance {fold}");
    // approaching the fold the large branch's multiplier tends to +1
    let mu = last.floquet.unwrap();
    assert!(mu[0].1.abs() < 1e-12 && (mu[0].0 - 1.0).abs() < 0.1, "{mu:?}");
}

#[test]
fn the_double_well_duffings_first_doubling_is_typed_by_a_multiplier_through_minus_one() {
    // x'' + 0.3x' − x + x³ = γ cos 1.2t: period 1 at γ = 0.20, period 2 by γ = 0.28
    let at = |g: f64, job: u64| {
        let mut start = [0.0; N_STATE];
        start[0] = 1.0;
        oscillator_sample_after(Oscillator::duffing(g), g, start, job, 3000).0
    };
    let grid: Vec<Sample> = (0..=8).map(|i| at(0.20 + 0.01 * i as f64, i)).collect();
    let line = refine(grid, 14, at);
    let found = find(&line);
    let pd: Vec<_> = found.iter().filter(|t| line[t.a].period == Some(1) && line[t.b].period == Some(2)).collect();
    assert_eq!(pd.len(), 1, "{found:#?}");
    assert_eq!(pd[0].kind, Kind::PeriodDoubling, "{found:#?}");
    let m = pd[0].multiplier.unwrap();
    eprintln!("double-well Duffing: 1T → 2T at γ = {:.6}, μ = {:.4}", 0.5 * (line[pd[0].a].x + line[pd[0].b].x), m.0);
    assert!((m.0 + 1.0).abs() < 0.05 && m.1 == 0.0, "{m:?}");
    assert!(line[pd[0].b].x - line[pd[0].a].x < 1e-5);
    // and the 2T orbit past it has its own multipliers inside the unit circle
    assert!(modulus(line[pd[0].b].floquet.as_ref().unwrap()[0]) < 1.0);
}

/// A small gear sweep around the quickstart's first split, with its multipliers and one
/// refinement level.
const GEAR: &str = r#"
name = "floquet-small"
system = "II"
[params]
D = 1.5
[run]
sample_period = 60
transient = 60
record = 60
[grid]
Omega = { from = 1.76, to = 1.90, n = 8 }
[refine]
levels = 1
[outputs]
lyapunov = true
poincare = true
floquet = true
tables = false
"#;

fn runs_of(dir: &std::path::Path) -> arrow_array::RecordBatch {
    gearsweep::store::read_parquet(&dir.join("runs.parquet")).unwrap().0
}

/// Issue 25 end to end: the columns, the table, the commands, and verify's re-derivation.
#[test]
fn a_gear_sweep_writes_its_multipliers_and_transitions_and_verify_derives_them_issue_25() {
    use arrow_array::cast::AsArray;
    use arrow_array::types::{Float64Type, UInt32Type};
    use arrow_array::Array;
    let d = crate::common::tmp("floquet-gear");
    let spec = d.join("s.toml");
    std::fs::write(&spec, GEAR).unwrap();
    let out = d.join("out");
    let (c, _, e) = crate::common::run(&["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(c, 0, "{e}");
    let b = runs_of(&out);
    let motion = b.column_by_name("motion").unwrap().as_string::<i32>().clone();
    let n = b.column_by_name("motion_n").unwrap().as_primitive::<UInt32Type>().clone();
    let groups = b.column_by_name("motion_groups").unwrap().as_primitive::<UInt32Type>().clone();
    let fre = b.column_by_name("floquet_re").unwrap().as_list::<i32>().clone();
    let fmax = b.column_by_name("floquet_max").unwrap().as_primitive::<Float64Type>().clone();
    let spreads = b.column_by_name("poincare_spreads").unwrap().as_list::<i32>().clone();
    let err = b.column_by_name("top_lyapunov_err").unwrap().as_primitive::<Float64Type>().clone();
    let msg = b.column_by_name("message").unwrap().as_string::<i32>().clone();
    let mut periodic = 0;
    for i in 0..b.num_rows() {
        let m = motion.value(i);
        assert_eq!(n.is_valid(i), m == "periodic", "row {i}: {m}");
        assert_eq!(groups.is_valid(i), m == "quasi_periodic", "row {i}: {m}");
        // a periodic row has the orbit's multipliers, or says why not (its period too long)
        let no_mu = msg.is_valid(i) && msg.value(i).starts_with("no multipliers: ");
        assert_eq!(fre.is_valid(i), m == "periodic" && !no_mu, "row {i}: {m}");
        assert_eq!(msg.is_valid(i), m == "unresolved" || no_mu, "row {i}: {m}");
        if m == "unresolved" {
            assert!(msg.value(i).contains("K = ") && msg.value(i).contains("longer record"), "{}", msg.value(i));
        }
        // spread(n) for n = 1 … max_period (32) of 60 points
        assert_eq!(spreads.value(i).len(), 32);
        assert!(err.value(i) > 0.0 && err.value(i) < 0.05, "row {i}: {}", err.value(i));
        if m == "periodic" {
            periodic += 1;
            if no_mu {
                continue;
            }
            // the resolved multipliers only: the oil-film modes are below round-off
            let mu = fre.value(i);
            assert!((1..=18).contains(&mu.len()), "row {i}: {} multipliers", mu.len());
            // a periodic row found by integrating forward is stable
            assert!(fmax.value(i) < 1.0 + 1e-6, "row {i}: |μ| = {}", fmax.value(i));
        }
    }
    assert!(periodic >= 4, "{periodic} periodic rows");
    // two independent estimates of one number: on a periodic orbit λ1 = ln|μ1| / (n·T̄),
    // λ1 from the recorded window's tangent vector, μ1 from the monodromy after it
    let omega = b.column_by_name("Omega").unwrap().as_primitive::<Float64Type>().clone();
    let lambda = b.column_by_name("top_lyapunov").unwrap().as_primitive::<Float64Type>().clone();
    let agree = (0..b.num_rows())
        .filter(|&i| fmax.is_valid(i))
        .filter(|&i| {
            let t = 2.0 * std::f64::consts::PI / omega.value(i);
            let from_mu = fmax.value(i).ln() / (n.value(i) as f64 * t);
            (lambda.value(i) - from_mu).abs() <= 3.0 * err.value(i)
        })
        .count();
    eprintln!("{agree} of {periodic} periodic rows have λ1 = ln|μ1|/(nT̄) within 3 errors");
    assert_eq!(agree, periodic, "λ1 = ln|μ1|/(nT̄) within 3 errors on every periodic row");
    // the table: one row per neighbouring pair whose verdicts differ, a kind each
    let (t, _) = gearsweep::store::read_parquet(&out.join("bifurcations.parquet")).unwrap();
    assert!(t.num_rows() >= 1);
    let (c, o, e) = crate::common::run(&["bifurcations", out.to_str().unwrap(), "--reasons"]);
    assert_eq!(c, 0, "{e}");
    assert!(o.contains(&format!("{} transitions", t.num_rows())), "{o}");
    let (c, o, _) = crate::common::run(&["inspect", out.to_str().unwrap()]);
    assert_eq!(c, 0);
    assert!(o.contains(&format!("transitions {} (", t.num_rows())) && o.contains("motion    periodic"), "{o}");
    let (c, o, e) = crate::common::run(&["verify", out.to_str().unwrap()]);
    assert_eq!(c, 0, "{o}{e}");
    assert!(o.contains(&format!("bifurcations the {} transitions follow from the stored runs rows", t.num_rows())), "{o}");
    // the same sweep without floquet: every other column the same
    let off = d.join("off");
    std::fs::write(d.join("off.toml"), GEAR.replace("floquet = true\n", "")).unwrap();
    let (c, _, e) = crate::common::run(&["run", d.join("off.toml").to_str().unwrap(), "--out", off.to_str().unwrap(), "--quiet"]);
    assert_eq!(c, 0, "{e}");
    let without = runs_of(&off);
    for f in b.schema().fields() {
        let name = f.name();
        let a = b.column_by_name(name).unwrap();
        let z = without.column_by_name(name).unwrap();
        if name.starts_with("floquet_") && name != "floquet_periods" {
            assert_eq!(z.null_count(), z.len(), "{name} without floquet");
        } else if name != "elapsed_s" {
            assert_eq!(a, z, "{name} differs with floquet off");
        }
    }
    // a tampered table with its checksum fixed: verify derives it again and refuses it
    let p = out.join("bifurcations.parquet");
    let (tb, meta) = gearsweep::store::read_parquet(&p).unwrap();
    let k = tb.schema().index_of("kind").unwrap();
    let kinds: arrow_array::StringArray = (0..tb.num_rows())
        .map(|i| Some(if i == 0 { "neimark_sacker_x" } else { tb.column(k).as_string::<i32>().value(i) }))
        .collect();
    let mut cols = tb.columns().to_vec();
    cols[k] = std::sync::Arc::new(kinds);
    gearsweep::store::write_parquet(&p, &arrow_array::RecordBatch::try_new(tb.schema(), cols).unwrap(), &meta).unwrap();
    crate::verify::restamp(&out, "bifurcations");
    let (c, o, _) = crate::common::run(&["verify", out.to_str().unwrap()]);
    assert_eq!(c, 1, "{o}");
    assert!(o.contains("DIFFERENT bifurcations.parquet: its"), "{o}");
    // mistakes a user can make: exit 2, the allowed values named
    let (c, _, e) = crate::common::run(&["bifurcations", out.to_str().unwrap(), "--kind", "hopf"]);
    assert!(c == 2 && e.contains("allowed: period_doubling, fold"), "{e}");
    let (c, _, e) = crate::common::run(&["plot", off.to_str().unwrap(), "--kind", "bifurcation", "--color", "rms_xh"]);
    assert!(c == 2 && e.contains("--color motion"), "{e}");
    std::fs::write(d.join("bad.toml"), GEAR.replace("floquet = true", "floquet = 1")).unwrap();
    let (c, _, e) = crate::common::run(&["plan", d.join("bad.toml").to_str().unwrap()]);
    assert!(c == 2 && e.contains("[outputs] floquet = 1: must be true or false"), "{e}");
    let (c, _, e) = crate::common::run(&["bifurcations", d.to_str().unwrap()]);
    assert!(c == 2 && e.contains("no manifest.json, so not a results directory"), "{e}");
    // the figure with its marks and motion colours
    let png = d.join("bif.png");
    let (c, _, e) = crate::common::run(&[
        "plot",
        off.to_str().unwrap(),
        "--kind",
        "bifurcation",
        "--color",
        "motion",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{e}");
    assert!(png.exists());
}

/// The gear's orbit at D 1.5, Ω 1.8 without unbalance (the forcing repeats after 256 T̄):
/// its multipliers are those of the 256-period map, whichever phase it is taken at, so
/// a record ending 37 periods later gives the same ones; and they agree with λ1.
#[test]
fn the_orbits_multipliers_do_not_depend_on_the_phase_they_are_taken_at() {
    use gearsweep::job::{run_job, JobInput, Outputs, System};
    use gearsweep::model::{Params, RunSettings};
    let at = |transient: u32| {
        let params = Params { D: 1.5, Omega: 1.8, e_p: 0.0, e_g: 0.0, ..Params::default() };
        let run = RunSettings { transient, record: 100, ..RunSettings::default() };
        let outputs = Outputs { floquet: true, ..Outputs::default() };
        let job = JobInput::new(0, System::II, params, run, outputs);
        run_job(&job)
    };
    let (a, b) = (at(2000), at(2037));
    assert_eq!((a.motion.motion, a.motion.n), (Motion::Periodic, 2), "{:?}", a.motion);
    assert_eq!((b.motion.motion, b.motion.n), (Motion::Periodic, 2), "{:?}", b.motion);
    assert_eq!((a.forcing_period, a.floquet_window, a.floquet_err), (Some(256), Some(256), None));
    let (ma, mb) = (a.floquet.unwrap(), b.floquet.unwrap());
    eprintln!("phase 0: {:?}\nphase 37: {:?}", &ma[..2], &mb[..2]);
    // conjugate maps have one spectrum; what differs is the orbit's own settling
    // (2000 periods at |μ| ≈ 0.9 per 2T: 0.9^1000 ≈ 10⁻⁴⁶) and the eigenvalue's round-off
    // (an 18×18 product of 256 maps: 10⁻¹⁰ relative, RESOLVED)
    for (x, y) in ma.iter().zip(&mb).take(2) {
        assert!(modulus((x.0 - y.0, x.1 - y.1)) < 1e-8, "{x:?} vs {y:?}");
    }
    let t = 2.0 * PI / 1.8;
    let from_mu = modulus(ma[0]).ln() / (2.0 * t);
    let (l, e) = (a.top_lyapunov.unwrap(), a.top_lyapunov_err.unwrap());
    assert!((l - from_mu).abs() <= 3.0 * e, "λ1 = {l} ± {e}, ln|μ1|/(2T̄) = {from_mu}");
    assert!(modulus(ma[0]) < 1.0 && l < 0.0);
}
