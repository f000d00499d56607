//! The job pipeline of MODEL.md section 10 and the reductions of section 11 (issue 3).

use gearsweep::job::Status;
use gearsweep::job::{run_job, JobInput, JobResult, Outputs, System};
use gearsweep::model::{Params, RunSettings};

fn job(system: System, params: Params, run: RunSettings, outputs: Outputs) -> JobResult {
    run_job(&JobInput::new(0, system, params, run, outputs))
}

fn short() -> RunSettings {
    RunSettings { sample_period: 300, transient: 20, record: 30, rounds: 30, discard_rounds: 10, ..RunSettings::default() }
}

/// System I at the defaults reproduces the golden trajectory's 10-period numbers
/// through the pipeline (force statistics in newtons).
#[test]
fn system_i_reports_forces_in_newtons_and_tables() {
    let run = RunSettings { sample_period: 10, ..RunSettings::default() };
    let r = job(System::I, Params::default(), run, Outputs::default());
    assert_eq!(r.status, Status::Ok);
    // trajectory.json case 0: mean P̄ 0.09185703865560328, force unit k_hm·b_c = 24 000 N.
    let want = 0.09185703865560328 * 24_000.0;
    assert!((r.mean_force_n.unwrap() - want).abs() < 1e-6 * want);
    assert_eq!(r.tables.len(), 1);
    let t = &r.tables[0];
    assert_eq!(t.round, None);
    assert_eq!(t.mesh_force_n.len(), 64);
    assert!(t.flash_k.iter().all(|&f| f >= 0.0) && t.flash_k.iter().any(|&f| f > 0.0));
    assert!(r.wear_initial_max_um.unwrap() > 0.0);
    assert!(r.flash_max_k.unwrap() >= r.flash_mean_k.unwrap());
    // System I's recorded window is its last min(record, sample_period) periods.
    assert_eq!(r.poincare.len(), 10);
    assert!(r.top_lyapunov.is_some() && r.moments.is_some() && r.max_h_rho.is_some());
}

/// Recording System I's last periods (Poincaré, tangent, trajectory) observes without
/// changing a bit of its trajectory or of what it samples; with record = 0 there is no
/// window and no reduction.
#[test]
fn system_i_window_observes_without_perturbing() {
    let base = RunSettings { sample_period: 120, sample_average: 30, ..RunSettings::default() };
    let none = job(System::I, Params::default(), RunSettings { record: 0, ..base.clone() }, Outputs::default());
    let out = Outputs { trajectory: 16, spectrum: true, ..Outputs::default() };
    let rec = job(System::I, Params::default(), RunSettings { record: 50, ..base }, out);
    assert_eq!(none.final_state, rec.final_state);
    assert_eq!(none.tables, rec.tables);
    assert_eq!((none.mean_force_n, none.max_force_n, none.min_force_n), (rec.mean_force_n, rec.max_force_n, rec.min_force_n));
    assert_eq!(none.wear_initial_max_um, rec.wear_initial_max_um);
    assert!(none.poincare.is_empty() && none.top_lyapunov.is_none() && none.moments.is_none());
    assert_eq!(rec.poincare.len(), 50);
    assert_eq!(rec.poincare[49].state, rec.final_state, "the last Poincaré point is the period-120 state");
    assert_eq!(rec.trajectory.len(), 50 * 16);
    assert_eq!(rec.trajectory[0].0, 0);
    assert_eq!(rec.trajectory[50 * 16 - 1].0, 49, "trajectory k counts recorded periods");
    assert!(!rec.spectrum.is_empty() && rec.top_lyapunov.is_some());
}

/// With μ_m = 0 the flash temperature and so the thermal compliance vanish; with no
/// wear per round either, System III is System II step for step.
#[test]
fn system_iii_without_heat_or_wear_is_system_ii() {
    let p = Params { mu_m: 0.0, ..Params::default() };
    let run3 = RunSettings { rounds: 40, discard_rounds: 0, cycles_per_round: 0.0, ..short() };
    let run2 = RunSettings { transient: 0, record: 40, ..run3.clone() };
    let out = Outputs { trajectory: 256, ..Outputs::default() };
    let r3 = job(System::III, p.clone(), run3, out.clone());
    let r2 = job(System::II, p, run2, out);
    assert_eq!(r3.status, Status::Ok);
    for t in r3.tables.iter().filter(|t| t.round.is_some()) {
        assert!(t.thermal_compliance.iter().all(|&c| c == 0.0), "round {:?}", t.round);
        assert!(t.flash_k.iter().all(|&c| c == 0.0));
    }
    assert_eq!(r3.trajectory.len(), 40 * 256);
    assert_eq!(r3.trajectory, r2.trajectory, "System III must reproduce System II step for step");
    assert_eq!(r3.final_state, r2.final_state);
    assert_eq!(r3.poincare, r2.poincare);
    assert_eq!(r3.top_lyapunov, r2.top_lyapunov);
}

/// With 10⁴ cycles per round the dynamic wear grows, and never decreases in any bin.
#[test]
fn dynamic_wear_never_decreases() {
    let run = RunSettings { cycles_per_round: 1e4, ..short() };
    let r = job(System::III, Params::default(), run, Outputs::default());
    assert_eq!(r.status, Status::Ok);
    let rounds: Vec<_> = r.tables.iter().filter(|t| t.round.is_some()).collect();
    assert_eq!(rounds.len(), 30);
    for w in rounds.windows(2) {
        for (a, b) in w[0].wear_um.iter().zip(&w[1].wear_um) {
            assert!(b >= a, "round {:?} → {:?}: wear fell from {a} to {b}", w[0].round, w[1].round);
        }
    }
    let last = rounds.last().unwrap();
    assert!(last.wear_um.iter().any(|&w| w > 0.0));
    assert!(r.rounds.windows(2).all(|w| w[1].wear_max_um >= w[0].wear_max_um));
    assert!((r.wear_dynamic_max_um.unwrap() - r.rounds.last().unwrap().wear_max_um).abs() < 1e-12);
    // The first discard_rounds rounds feed no reduction.
    assert_eq!(r.poincare.len(), 20);
}

/// The reductions of section 11 are present and consistent.
#[test]
fn system_ii_reductions() {
    let out = Outputs { spectrum: true, lyapunov_spectrum: 3, ..Outputs::default() };
    let r = job(System::II, Params::default(), short(), out);
    assert_eq!(r.status, Status::Ok);
    assert_eq!(r.poincare.len(), 30);
    assert_eq!(r.poincare[0].k, 0);
    let m = r.moments.unwrap();
    for c in m {
        assert!(c.rms >= c.mean.abs() - 1e-12 && (c.rms * c.rms - (c.mean * c.mean + c.std * c.std)).abs() < 1e-9);
    }
    let spec = r.lyapunov_spectrum.unwrap();
    assert_eq!(spec.len(), 3);
    assert_eq!(r.top_lyapunov.unwrap(), spec[0]);
    assert!(spec[0] >= spec[1] && spec[1] >= spec[2]);
    // Spectrum: 30 periods → resolution 1/30 of the mesh frequency, up to 4×.
    assert_eq!(r.spectrum.len(), 4 * 30 + 1);
    let peak = r.spectrum.iter().skip(1).max_by(|a, b| a.amplitude.total_cmp(&b.amplitude)).unwrap();
    assert!(peak.amplitude > 0.0);
    assert!(r.max_h_rho.unwrap() > 0.0 && !r.step_warning);
}

/// Top exponent from the single seeded vector and from the spectrum are the same.
#[test]
fn lyapunov_is_reproducible_and_seeded() {
    let a = job(System::II, Params::default(), short(), Outputs::default());
    let b = job(System::II, Params::default(), short(), Outputs::default());
    assert_eq!(a.top_lyapunov, b.top_lyapunov);
    let c = job(System::II, Params::default(), RunSettings { lyapunov_seed: 2, ..short() }, Outputs::default());
    assert_ne!(a.top_lyapunov, c.top_lyapunov);
    assert_eq!(a.final_state, c.final_state, "the seed affects only the tangent");
    let d = job(System::II, Params::default(), short(), Outputs { lyapunov: false, ..Outputs::default() });
    assert_eq!(a.final_state, d.final_state, "the tangent does not perturb the trajectory");
    assert!(d.top_lyapunov.is_none());
}

/// A System I that touches the bearing stops there and runs no System II.
#[test]
fn stopped_system_i_runs_no_system_ii() {
    let p = Params { Omega: 0.3, F_m: 0.4, N_f: 2, ..Params::default() };
    let run = RunSettings { steps_per_period: 32, N_w: 8, ..RunSettings::default() };
    let r = job(System::II, p, run, Outputs::default());
    assert_eq!(r.status, Status::BearingContact);
    let tau = r.stop_tau.unwrap();
    assert!(tau > 0.0 && r.periods_done < 2716);
    assert!(r.poincare.is_empty() && r.top_lyapunov.is_none() && r.moments.is_none());
}

/// Section 11's step-size guard: a case pushed to high journal eccentricity is flagged at
/// 256 steps per period and not at 2048, and its max eccentricity converges as the step
/// shrinks. (Ω = 0.5, F_m = 0.4 reaches only h·ρ = 1.5 at 256 steps with this model's
/// defaults, so the case runs at Ω = 0.3.)
#[test]
fn step_guard_flags_coarse_steps_at_high_eccentricity() {
    let p = Params { Omega: 0.3, F_m: 0.4, ..Params::default() };
    let out = Outputs { lyapunov: false, poincare: false, tables: false, ..Outputs::default() };
    let mut ecc = vec![];
    for ns in [256, 512, 1024, 2048, 4096] {
        let run = RunSettings { steps_per_period: ns, ..RunSettings::default() };
        let r = job(System::II, p.clone(), run, out.clone());
        assert_eq!(r.status, Status::Ok);
        eprintln!("{ns}: max h·rho {:.3}, max eccentricity {:.5}", r.max_h_rho.unwrap(), r.max_eccentricity);
        match ns {
            256 => assert!(r.step_warning, "256 steps must be flagged"),
            2048 | 4096 => assert!(!r.step_warning, "{ns} steps must not be flagged"),
            _ => {}
        }
        ecc.push(r.max_eccentricity);
    }
    let d: Vec<f64> = ecc.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    assert!(d.windows(2).all(|w| w[1] < w[0]), "max eccentricity does not converge: {ecc:?}");
    assert!(d[3] < 0.01, "{ecc:?}");
}
