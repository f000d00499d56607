//! Issue 13: the motion classifier on oracles with known answers, each integrated by the
//! production stepper (`Rk4`) with the production Poincaré and Lyapunov observers, then
//! classified by the same `classify` the jobs call:
//!
//! - the forced double-well Duffing oscillator x'' + δx' − x + x³ = γ·cos(ωt) at δ = 0.3,
//!   ω = 1.2 (Guckenheimer & Holmes, "Nonlinear Oscillations, Dynamical Systems, and
//!   Bifurcations of Vector Fields", Springer 1983, §2.2; Jordan & Smith, "Nonlinear
//!   Ordinary Differential Equations", 4th ed., OUP 2007, §13.3): period 1 at γ = 0.20,
//!   period 2 at γ = 0.28, period 5 at γ = 0.37 (the window of period ≥ 3), chaos at
//!   γ = 0.50 — each checked here with a long run;
//! - a linear oscillator forced at two incommensurate frequencies: quasi-periodic, one
//!   closed curve, λ1 = −ζω0;
//! - the damped free oscillator: a fixed point of the map (period 1), λ1 = −ζ.

use crate::common::oscillator::Oscillator;
use gearsweep::integrate::Rk4;
use gearsweep::model::{State, N_STATE};
use gearsweep::observe::lyapunov::{random_orthonormal, seeded_rng, Lyapunov};
use gearsweep::observe::poincare::Poincare;
use gearsweep::observe::regime::{classify, Motion, Regime, RegimeSettings};

/// `transient` periods, then `record` periods through the Poincaré and Lyapunov
/// observers; the verdict with the tolerances given.
fn regime(sys: Oscillator, x0: [f64; 2], transient: u64, record: u64, s: &RegimeSettings) -> (Regime, f64) {
    let mut rk = Rk4::new(sys);
    let (steps, dt) = (rk.steps_per_period(), rk.steps_per_period() as f64 * rk.h());
    let mut state: State = [0.0; N_STATE];
    state[..2].copy_from_slice(&x0);
    for n in 0..transient {
        rk.period(n, &mut state, &mut [], &mut ()).unwrap();
    }
    let mut tangents = random_orthonormal(1, 2, &mut seeded_rng(1, 0));
    let mut obs = (Lyapunov::new(1, 2, steps, dt), Poincare::with_capacity(record as usize));
    for n in transient..transient + record {
        rk.period(n, &mut state, &mut tangents, &mut obs).unwrap();
    }
    let lambda = obs.0.exponents().unwrap()[0];
    let points: Vec<&[f64]> = obs.1.points.iter().map(|p| &p.state[..2]).collect();
    let phi: Vec<f64> = obs.1.points.iter().map(|p| p.state[0]).collect();
    (classify(&points, &phi, Some(lambda), false, s), lambda)
}

const SETTINGS: RegimeSettings = RegimeSettings { max_period: 32, motion_tol: 1e-4, lyapunov_tol: 0.005 };

#[test]
fn duffing_period_1_2_5_and_chaos() {
    for (gamma, motion, n) in
        [(0.20, Motion::Periodic, 1), (0.28, Motion::Periodic, 2), (0.37, Motion::Periodic, 5), (0.50, Motion::Chaotic, 0)]
    {
        let (g, lambda) = regime(Oscillator::duffing(gamma), [1.0, 0.0], 1000, 1000, &SETTINGS);
        assert_eq!((g.motion, g.n), (motion, n), "γ = {gamma}: {g:?}, λ1 = {lambda}");
        let k = g.k.unwrap();
        if motion == Motion::Chaotic {
            assert!(lambda > 0.05 && k > 0.9, "γ = {gamma}: λ1 = {lambda}, K = {k}");
        } else {
            assert!(lambda < 0.0 && k.abs() < 0.2, "γ = {gamma}: λ1 = {lambda}, K = {k}");
            assert!(g.spread.unwrap() < 1e-8, "γ = {gamma}: {g:?}");
        }
    }
}

#[test]
fn two_incommensurate_frequencies_are_quasi_periodic_on_one_curve() {
    // x'' + 2ζω0·x' + ω0²·x = cos(t) + cos(√2·t), ζ = 0.05, ω0 = 1.5
    let (zeta, w0) = (0.05, 1.5);
    let sys = Oscillator::new(2.0 * zeta * w0, w0 * w0, 0.0, [(1.0, 1.0), (1.0, 2f64.sqrt())], 200);
    let (g, lambda) = regime(sys, [0.0, 0.0], 300, 1000, &SETTINGS);
    assert_eq!((g.motion, g.n), (Motion::QuasiPeriodic, 1), "{g:?}, λ1 = {lambda}");
    assert!((lambda + zeta * w0).abs() < 1e-3, "λ1 = {lambda}, want {}", -zeta * w0);
    assert!(g.k.unwrap().abs() < 0.2, "{g:?}");
}

#[test]
fn the_damped_free_oscillator_is_a_fixed_point() {
    let zeta = 0.1;
    let sys = Oscillator::new(2.0 * zeta, 1.0, 0.0, [(0.0, 1.0), (0.0, 1.0)], 100);
    let (g, lambda) = regime(sys, [1.0, 0.0], 200, 200, &SETTINGS);
    assert_eq!((g.motion, g.n), (Motion::Periodic, 1), "{g:?}");
    assert_eq!(g.k, Some(0.0), "{g:?}");
    assert!((lambda + zeta).abs() < 1e-3, "λ1 = {lambda}");
}

/// End to end through the binary: a System II sweep across chaotic, periodic and
/// quasi-periodic speeds. Read back from Parquet, independently of the classifier:
/// every `periodic` row's Poincaré points repeat with period `motion_n` within
/// `motion_tol` in all 18 coordinates, and no smaller period does; every `chaotic` row
/// has λ1 > `lyapunov_tol` and K > 0.5; a run without Poincaré rows gets the same verdicts.
#[test]
fn sweep_rows_carry_verdicts_that_the_poincare_table_bears_out() {
    use arrow_array::{Array, Float64Array, StringArray, UInt32Array, UInt64Array};
    let d = std::env::temp_dir().join(format!("gearsweep-{}-regimes", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let spec = |poincare: bool| {
        format!(
            "name = \"regimes\"\nsystem = \"II\"\n[params]\nD = 1.5\n[run]\ntransient = 100\nrecord = 100\n[grid]\n\
             Omega = [0.6, 1.05, 1.3, 1.41, 1.76, 1.8, 2.0, 3.15, 3.5]\n[outputs]\nlyapunov = true\npoincare = {poincare}\n"
        )
    };
    let bin = env!("CARGO_BIN_EXE_gearsweep");
    let mut verdicts = vec![];
    for poincare in [true, false] {
        let (sp, out) = (d.join(format!("spec-{poincare}.toml")), d.join(format!("out-{poincare}")));
        std::fs::write(&sp, spec(poincare)).unwrap();
        let o = std::process::Command::new(bin)
            .args(["run", sp.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let (runs, _) = gearsweep::store::read_parquet(&out.join("runs.parquet")).unwrap();
        let col = |n: &str| runs.column_by_name(n).unwrap().clone();
        let motion = col("motion");
        let motion = motion.as_any().downcast_ref::<StringArray>().unwrap();
        let n = col("motion_n");
        let n = n.as_any().downcast_ref::<UInt32Array>().unwrap();
        let f = |name: &str| col(name).as_any().downcast_ref::<Float64Array>().unwrap().clone();
        let (lambda, k, tol, ltol) = (f("top_lyapunov"), f("test01_K"), f("motion_tol"), f("lyapunov_tol"));
        let v: Vec<(String, u32)> = (0..runs.num_rows()).map(|i| (motion.value(i).to_string(), n.value(i))).collect();
        if poincare {
            let (pts, _) = gearsweep::store::read_parquet(&out.join("poincare.parquet")).unwrap();
            let ids = pts.column_by_name("job_id").unwrap().as_any().downcast_ref::<UInt64Array>().unwrap().clone();
            let names = gearsweep::store::rows::state_columns();
            let coords: Vec<Float64Array> = names
                .iter()
                .map(|c| pts.column_by_name(c).unwrap().as_any().downcast_ref::<Float64Array>().unwrap().clone())
                .collect();
            let spread = |job: u64, n: usize| {
                let rows: Vec<usize> = (0..pts.num_rows()).filter(|&r| ids.value(r) == job).collect();
                (0..rows.len() - n)
                    .map(|j| coords.iter().map(|c| (c.value(rows[j + n]) - c.value(rows[j])).powi(2)).sum::<f64>().sqrt())
                    .fold(0.0, f64::max)
            };
            for (i, (m, per)) in v.iter().enumerate() {
                match m.as_str() {
                    "periodic" => {
                        let per = *per as usize;
                        assert!(spread(i as u64, per) <= tol.value(i), "job {i}: not {per}-periodic within motion_tol");
                        for smaller in 1..per {
                            assert!(spread(i as u64, smaller) > tol.value(i), "job {i}: {smaller}-periodic already");
                        }
                    }
                    "chaotic" => assert!(
                        lambda.value(i) > ltol.value(i) && k.value(i) > 0.5,
                        "job {i}: chaotic with λ1 {} K {}",
                        lambda.value(i),
                        k.value(i)
                    ),
                    _ => {}
                }
            }
        } else {
            assert!(!out.join("poincare.parquet").exists());
        }
        verdicts.push(v);
    }
    assert_eq!(verdicts[0], verdicts[1], "the verdicts depend on whether Poincaré rows are kept");
    let kinds: std::collections::BTreeSet<&str> = verdicts[0].iter().map(|(m, _)| m.as_str()).collect();
    assert!(kinds.contains("periodic") && kinds.contains("chaotic"), "{:?}", verdicts[0]);
    let periods: std::collections::BTreeSet<u32> = verdicts[0].iter().filter(|(m, _)| m == "periodic").map(|(_, n)| *n).collect();
    assert!(periods.len() >= 3, "want several periods among {:?}", verdicts[0]);
    let _ = std::fs::remove_dir_all(&d);
}

/// `plot --kind map`: a motion chart and a λ1 chart over two grid axes render; what a
/// map cannot draw exits 2 with the reason.
#[test]
fn state_maps_render_and_refuse_what_they_cannot_draw() {
    let d = std::env::temp_dir().join(format!("gearsweep-{}-maps", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let sp = d.join("map.toml");
    std::fs::write(
        &sp,
        "name = \"map\"\nsystem = \"II\"\n[run]\ntransient = 40\nrecord = 60\n[grid]\nOmega = [1.0, 2.5, 3.5]\nD = [1.4, 1.6]\n\
         zeta = [0.01, 0.02]\n[outputs]\nlyapunov = true\npoincare = false\n",
    )
    .unwrap();
    let bin = env!("CARGO_BIN_EXE_gearsweep");
    let run = |args: &[&str]| {
        let o = std::process::Command::new(bin).args(args).output().unwrap();
        (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let out = d.join("out");
    let (c, e) = run(&["run", sp.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(c, 0, "{e}");
    let o = out.to_str().unwrap();
    for (color, file) in [("motion", "motion.png"), ("top_lyapunov", "lyapunov.svg"), ("rms_xh", "rms.png")] {
        let f = d.join(file);
        let (c, e) = run(&["plot", o, "--kind", "map", "--select", "zeta=0.01", "--color", color, "--out", f.to_str().unwrap()]);
        assert_eq!(c, 0, "{color}: {e}");
        assert!(e.contains("6 points"), "{color}: {e}");
        assert!(std::fs::metadata(&f).unwrap().len() > 1000);
    }
    let svg = std::fs::read_to_string(d.join("lyapunov.svg")).unwrap();
    assert!(svg.contains("top Lyapunov exponent"), "the colour bar is labelled");
    let png = d.join("motion.png");
    let (c, e) =
        run(&["plot", o, "--kind", "map", "--x", "Omega", "--y", "zeta", "--select", "D=1.4", "--out", png.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    for (args, want) in [
        (
            vec!["--select", "zeta=0.01", "--color", "rms_xx"],
            "--color rms_xx: not motion, attractor nor a numeric runs column (did you mean ",
        ),
        (vec![], "a map has one job per cell, but zeta also varies: choose one value with --select zeta=VALUE"),
        (vec!["--x", "Omega", "--y", "Omega"], "--x and --y are both Omega"),
        (vec!["--select", "zeta=0.01", "--select", "D=1.4"], "--kind map needs two grid axes that vary"),
    ] {
        let mut a = vec!["plot", o, "--kind", "map", "--out", png.to_str().unwrap()];
        a.extend(args.iter());
        let (c, e) = run(&a);
        assert_eq!(c, 2, "{args:?}: {e}");
        assert!(e.contains(want), "{args:?}: {e}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
