//! Lyapunov exponents of the gear model (issue 3): the spectrum against Liouville's
//! formula, and the tangent method against a two-trajectory estimate.

use gearsweep::integrate::{GearSystem, Rk4};
use gearsweep::job::{run_job, JobInput, Outputs, System};
use gearsweep::model::rhs::MeshEval;
use gearsweep::model::rhs::{rhs, RhsAt};
use gearsweep::model::tables::PhaseTable;
use gearsweep::model::thermal::is_loaded;
use gearsweep::model::wear::wear_table;
use gearsweep::model::{Model, Params, RunSettings, State, N_STATE};
use gearsweep::observe::bins::ForceBins;
use gearsweep::observe::lyapunov::{random_orthonormal, seeded_rng, Lyapunov};
use gearsweep::observe::{Observer, StepStart};

/// tr J at every step start by central differences of the stand-alone right-hand side
/// (independent of the dual-number tangent).
struct TraceFd<'a> {
    m: &'a Model,
    ns: usize,
    sum: f64,
    n: u64,
}

impl Observer<GearSystem> for TraceFd<'_> {
    fn step(&mut self, st: &StepStart<MeshEval>, _end: &State, _: &mut [State]) {
        let phi = st.k as f64 / self.ns as f64;
        let lambda = if st.k < self.ns / 2 { -1.0 } else { 1.0 };
        let none = PhaseTable::default();
        let mut tr = 0.0;
        for i in 0..N_STATE {
            let eps = 1e-7 * st.state[i].abs().max(1e-3);
            let (mut sp, mut sm) = (*st.state, *st.state);
            sp[i] += eps;
            sm[i] -= eps;
            let (fp, _) = rhs(self.m, &RhsAt { tau: st.tau, phi, lambda, wear: &none, compliance: &none }, &sp);
            let (fm, _) = rhs(self.m, &RhsAt { tau: st.tau, phi, lambda, wear: &none, compliance: &none }, &sm);
            tr += (fp[i] - fm[i]) / (2.0 * eps);
        }
        self.sum += tr;
        self.n += 1;
    }
}

#[test]
fn spectrum_sum_equals_mean_jacobian_trace() {
    let m = Model::new(&Params::default());
    let mut st = Rk4::new(GearSystem::new(&m, &RunSettings::default()).unwrap());
    let mut s = m.initial_state();
    for n in 0..300 {
        st.period(n, &mut s, &mut [], &mut ()).unwrap();
    }
    // The schedule the jobs use for a spectrum: QR at every bin edge.
    let mut tangents = random_orthonormal(18, N_STATE, &mut seeded_rng(1, 0));
    let chunk = st.steps_per_period() / st.system().bins();
    let mut lya = Lyapunov::new(18, N_STATE, chunk, chunk as f64 * st.h());
    let mut tr = TraceFd { m: &m, ns: st.steps_per_period(), sum: 0.0, n: 0 };
    for n in 300..400 {
        st.period(n, &mut s, &mut tangents, &mut (&mut lya, &mut tr)).unwrap();
    }
    let ex = lya.exponents().unwrap();
    eprintln!("exponents {ex:?}");
    let sum: f64 = ex.iter().sum();
    let trace = tr.sum / tr.n as f64;
    assert!(trace < 0.0);
    assert!(((sum - trace) / trace).abs() <= 1e-3, "sum of 18 exponents {sum} vs mean trace {trace}");
}

/// Top exponent from two trajectories d0 = 1e-9 apart, rescaled every period, over the
/// same System II window as `run_job`.
fn two_trajectory(p: &Params, run: &RunSettings) -> f64 {
    let m = Model::new(p);
    let mut st = Rk4::new(GearSystem::new(&m, run).unwrap());
    let mut s = m.initial_state();
    let mut bins = ForceBins::new(st.system().bins(), st.steps_per_period());
    let sp = run.sample_period as u64;
    for n in 0..sp {
        if n + 1 == sp {
            st.period(n, &mut s, &mut [], &mut bins).unwrap();
        } else {
            st.period(n, &mut s, &mut [], &mut ()).unwrap();
        }
    }
    let table = bins.table();
    assert!(table.values.iter().any(|&b| is_loaded(b, p.F_m)));
    st.system_mut().set_tables(&wear_table(&m.p, &m.d, &table.values, p.N_initial), &PhaseTable::default());
    let mut n = sp;
    for _ in 0..run.transient {
        st.period(n, &mut s, &mut [], &mut ()).unwrap();
        n += 1;
    }
    let d0 = 1e-9;
    let dir = 1.0 / (N_STATE as f64).sqrt();
    let mut q = s;
    q.iter_mut().for_each(|x| *x += d0 * dir);
    let mut log_sum = 0.0;
    for _ in 0..run.record {
        st.period(n, &mut s, &mut [], &mut ()).unwrap();
        st.period(n, &mut q, &mut [], &mut ()).unwrap();
        let d = (0..N_STATE).map(|i| (q[i] - s[i]).powi(2)).sum::<f64>().sqrt();
        log_sum += (d / d0).ln();
        for i in 0..N_STATE {
            q[i] = s[i] + (q[i] - s[i]) * (d0 / d);
        }
        n += 1;
    }
    log_sum / (run.record as f64 * m.d.period)
}

/// Periodic (Ω = 2.9: exponent < 0), quasi-periodic (Ω = 1.9: ≈ 0) and chaotic
/// (Ω = 0.7: > 0) points of the default model, System II.
#[test]
fn tangent_top_exponent_matches_two_trajectory_estimate() {
    let run = RunSettings::default();
    for (omega, kind) in [(2.9, "periodic"), (1.9, "quasi-periodic"), (0.7, "chaotic")] {
        let p = Params { Omega: omega, ..Params::default() };
        let job = JobInput {
            job_id: 3,
            system: System::II,
            params: p.clone(),
            run: run.clone(),
            outputs: Outputs::default(),
            initial: None,
            seed: None,
            direction: None,
            level: 0,
            system_i_at: None,
            continuation: None,
        };
        let r = run_job(&job);
        let tangent = r.top_lyapunov.unwrap();
        let two = two_trajectory(&p, &run);
        eprintln!("Omega = {omega} ({kind}): tangent {tangent:.5}, two-trajectory {two:.5}");
        assert!((tangent - two).abs() <= 0.01, "Omega = {omega} ({kind}): tangent {tangent} vs two-trajectory {two}");
        match kind {
            "periodic" => assert!(tangent < -0.005, "{kind}: {tangent}"),
            "quasi-periodic" => assert!(tangent.abs() < 0.005, "{kind}: {tangent}"),
            _ => assert!(tangent > 0.01, "{kind}: {tangent}"),
        }
    }
}
