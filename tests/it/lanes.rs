//! Lanes (issue 14): jobs advanced together in SIMD lanes give the scalar path's results
//! bit for bit, whatever the width, the instruction set, the threads, the shards, and
//! whichever jobs share a batch, stopped and panicking jobs included.

use crate::common::{bin, result_tables, run, tmp};
use gearsweep::integrate::floquet::monodromy_with;
use gearsweep::integrate::lanes::{run_batch, Batch, Isa, Kernel};
use gearsweep::integrate::oracles::{Lorenz, Mathieu, Oscillator};
use gearsweep::integrate::rk4::{ready, OneJob, StepEngine};
use gearsweep::integrate::Rk4;
use gearsweep::job::{run_jobs, JobInput, JobResult, Outputs, System};
use gearsweep::model::scalar::{atan, F64x, Real};
use gearsweep::model::State;
use gearsweep::model::{Params, RunSettings, XH};
use gearsweep::observe::lyapunov::Lyapunov;
use gearsweep::observe::poincare::Poincare;
use std::path::Path;

/// A deterministic stream of uniform draws in [0, 1) (xorshift64*).
struct Draws(u64);

impl Draws {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// Every kernel this machine can run, with its name: the baseline at widths 2, 4, 8
/// always, AVX2 and AVX-512F at widths 4 and 8 where the CPU has them.
fn kernels() -> Vec<(String, Option<Kernel>)> {
    let mut k = vec![("scalar".to_string(), None)];
    for isa in [Isa::Baseline, Isa::Avx2, Isa::Avx512] {
        for n in [2, 4, 8] {
            if isa != Isa::Baseline && n == 2 {
                continue;
            }
            if let Some(kern) = Kernel::new(isa, n) {
                k.push((format!("{} x{n}", kern.isa()), Some(kern)));
            }
        }
    }
    k
}

/// A result with its wall time removed, every number printed to round-trip (so equal
/// text is equal bits, the sign of zero included).
fn fingerprint(r: &JobResult) -> String {
    let mut r = r.clone();
    r.elapsed_s = 0.0;
    format!("{r:?}")
}

fn job(id: u64, system: System, p: Params, run: RunSettings, outputs: Outputs) -> JobInput {
    JobInput::new(id, system, p, run, outputs)
}

/// Short run settings: every pipeline stage, a few periods each.
fn short() -> RunSettings {
    RunSettings {
        sample_period: 30,
        sample_average: 2,
        transient: 5,
        record: 12,
        rounds: 8,
        discard_rounds: 3,
        ..Default::default()
    }
}

#[test]
fn lane_atan_is_the_scalar_atan_bit_for_bit() {
    let mut d = Draws(0x9E37_79B9);
    let mut xs: Vec<f64> = vec![
        0.0,
        -0.0,
        0.66,
        -0.66,
        0.660_000_000_000_000_1,
        2.414_213_562_373_095,
        2.414_213_562_373_096,
        1e-300,
        5e-324,
        1e300,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        1.0,
        -1.0,
    ];
    for _ in 0..20_000 {
        let e = d.range(-30.0, 30.0);
        xs.push(d.range(-1.0, 1.0) * 10f64.powf(e / 3.0));
    }
    for c in xs.chunks(8) {
        let mut v = [0.0; 8];
        v[..c.len()].copy_from_slice(c);
        let lanes = atan(F64x(v));
        for (i, &x) in v.iter().enumerate() {
            let s = atan(x);
            assert!(lanes.0[i].to_bits() == s.to_bits() || (s.is_nan() && lanes.0[i].is_nan()), "atan({x:e})");
        }
    }
    // and a select takes its lane's arm only
    let m = F64x([1.0, -1.0, 2.0, -2.0]).gt(F64x::splat(0.0));
    assert_eq!(F64x::select(m, F64x::splat(1.0), F64x::splat(f64::NAN)).0[..1], [1.0]);
    assert!(F64x::select(m, F64x::splat(1.0), F64x::splat(f64::NAN)).0[1].is_nan());
}

/// A batch of unlike jobs, run through every kernel, gives each job's scalar result: all
/// three systems, one and several tangent vectors, spectra, trajectories, jobs that stop
/// at once (bearing contact), jobs that diverge (a start state beyond the bound, a NaN
/// start) and jobs that finish, sharing batches in every arrangement.
#[test]
fn every_kernel_gives_every_job_its_scalar_result() {
    let mut d = Draws(14);
    let mut jobs = vec![];
    for id in 0..23u64 {
        let system = [System::I, System::II, System::III][id as usize % 3];
        let mut p = Params { Omega: d.range(0.6, 3.8), D: d.range(1.2, 1.8), mu: d.range(0.05, 0.4), ..Params::default() };
        p.zeta_h = d.range(0.005, 0.08);
        let mut outputs = Outputs { spectrum: id % 4 == 1, trajectory: if id % 5 == 2 { 3 } else { 0 }, ..Outputs::default() };
        if id % 6 == 4 {
            outputs.lyapunov_spectrum = 3;
        }
        if id % 7 == 3 {
            outputs.lyapunov = false;
        }
        if id == 5 || id == 17 {
            p.c_b = 1.0e-5; // the journal touches its bearing in the first step
        }
        let mut j = job(id, system, p, short(), outputs);
        if id == 8 {
            let mut s = gearsweep::model::initial_state(&j.params);
            s[XH] = 2.0e6; // beyond the divergence bound after one step
            j.initial = Some(s);
        }
        if id == 11 {
            j.initial = Some([f64::NAN; 18]);
        }
        jobs.push(j);
    }
    let kernels = kernels();
    let want: Vec<String> = run_jobs(&jobs, None).iter().map(|r| fingerprint(r.as_ref().expect("no panic"))).collect();
    let statuses: Vec<&str> = run_jobs(&jobs, None).iter().map(|r| r.as_ref().unwrap().status.as_str()).collect();
    assert!(statuses.contains(&"bearing_contact") && statuses.contains(&"diverged") && statuses.contains(&"ok"), "{statuses:?}");
    for (name, k) in &kernels[1..] {
        let got = run_jobs(&jobs, *k);
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(&fingerprint(g.as_ref().expect("no panic")), w, "job {i} differs on {name}");
        }
        // the same jobs in another order share batches differently
        let rev: Vec<JobInput> = jobs.iter().rev().cloned().collect();
        let got = run_jobs(&rev, *k);
        for (g, w) in got.iter().rev().zip(&want) {
            assert_eq!(&fingerprint(g.as_ref().unwrap()), w, "reversed order differs on {name}");
        }
    }
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// A random 200-job System III sweep ([grid.zip] of random Ω, D, μ, ζ_h, μm and c_b,
/// some of whose jobs touch a bearing), with the Lyapunov spectrum, spectra and tables.
fn random_system_iii() -> String {
    let mut d = Draws(200);
    let mut cols: Vec<(&str, Vec<String>)> =
        ["Omega", "D", "mu", "zeta_h", "mu_m", "c_b"].iter().map(|&n| (n, Vec::with_capacity(200))).collect();
    for _ in 0..200 {
        let v = [
            d.range(0.5, 4.0),
            d.range(1.1, 1.9),
            d.range(0.0, 0.4),
            d.range(0.005, 0.1),
            d.range(0.02, 0.12),
            if d.next() < 0.1 { 1.1e-5 } else { d.range(3e-5, 8e-5) },
        ];
        for (c, x) in cols.iter_mut().zip(v) {
            c.1.push(format!("{x:e}"));
        }
    }
    let zip: String = cols.iter().map(|(n, v)| format!("{n} = [{}]\n", v.join(", "))).collect();
    format!(
        "name = \"random-iii\"\nsystem = \"III\"\n[run]\nsample_period = 24\nrounds = 6\ndiscard_rounds = 2\n\
         [grid.zip]\n{zip}[outputs]\nlyapunov_spectrum = 2\nspectrum = true\ntrajectory = 2\n"
    )
}

#[test]
fn random_system_iii_sweep_is_identical_for_every_width_thread_count_and_shard() {
    let d = tmp("lanes-iii");
    let spec = write(&d, "iii.toml", &random_system_iii());
    let reference = d.join("lanes1");
    let (c, out, e) = run(&["run", &spec, "--out", reference.to_str().unwrap(), "--lanes", "1", "--threads", "1", "--quiet"]);
    assert_eq!(c, 0, "{e}");
    assert!(out.contains("200 jobs") && out.contains("bearing_contact"), "{out}");
    let want = result_tables(&reference);
    for (lanes, threads) in [("2", "2"), ("4", "1"), ("4", "2"), ("8", "1"), ("8", "2"), ("auto", "2")] {
        let o = d.join(format!("l{lanes}t{threads}"));
        let (c, _, e) = run(&["run", &spec, "--out", o.to_str().unwrap(), "--lanes", lanes, "--threads", threads, "--quiet"]);
        assert_eq!(c, 0, "{e}");
        assert!(result_tables(&o) == want, "--lanes {lanes} --threads {threads} differs from --lanes 1");
    }
    let mut dirs = vec![];
    for k in 0..3 {
        let o = d.join(format!("s{k}"));
        let (c, _, e) = run(&["run", &spec, "--out", o.to_str().unwrap(), "--shard", &format!("{k}/3"), "--quiet"]);
        assert_eq!(c, 0, "{e}");
        dirs.push(o.to_str().unwrap().to_string());
    }
    let merged = d.join("merged");
    let mut args = vec!["merge"];
    args.extend(dirs.iter().map(|s| s.as_str()));
    args.extend(["--out", merged.to_str().unwrap()]);
    let (c, _, e) = run(&args);
    assert_eq!(c, 0, "{e}");
    assert!(result_tables(&merged) == want, "3 shards merged (lanes auto) differ from --lanes 1");
}

#[test]
fn chains_in_lanes_and_a_panic_in_a_lane_keep_every_other_job() {
    let d = tmp("lanes-chain");
    let text =
        "name = \"chain\"\nsystem = \"II\"\n[run]\nseed_from_previous = true\nsample_period = 30\ntransient = 4\nrecord = 8\n\
                [grid]\nOmega = { from = 1.0, to = 3.0, n = 6 }\nD = [1.3, 1.5, 1.7]\n[outputs]\nspectrum = true\n";
    let spec = write(&d, "chain.toml", text);
    let (a, b) = (d.join("a"), d.join("b"));
    assert_eq!(run(&["run", &spec, "--out", a.to_str().unwrap(), "--lanes", "1", "--quiet"]).0, 0);
    assert_eq!(run(&["run", &spec, "--out", b.to_str().unwrap(), "--lanes", "8", "--threads", "1", "--quiet"]).0, 0);
    assert!(result_tables(&a) == result_tables(&b), "seeded chains differ in lanes");
    // A job that panics in a lane is a `panic` row; its chain goes on from its seed, and
    // every table is the scalar path's with the same panic.
    let (pa, pb) = (d.join("pa"), d.join("pb"));
    for (o, lanes) in [(&pa, "1"), (&pb, "4")] {
        let r = bin()
            .args(["run", &spec, "--out", o.to_str().unwrap(), "--lanes", lanes, "--threads", "1", "--quiet"])
            .env("GEARSWEEP_TEST_PANIC_JOB", "4")
            .output()
            .unwrap();
        assert_eq!(r.status.code(), Some(0), "{}", String::from_utf8_lossy(&r.stderr));
        let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(o.join("manifest.json")).unwrap()).unwrap();
        assert_eq!(m["status_counts"]["panic"], 1, "--lanes {lanes}");
        assert_eq!(m["panics"][0]["job_id"], 4);
    }
    assert!(result_tables(&pa) == result_tables(&pb), "a panic in a lane changed other jobs");
}

#[test]
fn lanes_flag_is_checked_and_shown() {
    let d = tmp("lanes-flag");
    let spec = write(&d, "s.toml", "name = \"s\"\nsystem = \"I\"\n[run]\nsample_period = 20\n[grid]\nOmega = [1.0, 2.0]\n");
    for cmd in [vec!["run", spec.as_str()], vec!["plan", spec.as_str()], vec!["single"]] {
        let mut args = cmd.clone();
        args.extend(["--lanes", "3"]);
        let (c, _, e) = run(&args);
        assert_eq!(c, 2, "{cmd:?}: {e}");
        assert!(e.contains("auto, 1, 2, 4 or 8"), "{e}");
    }
    let (c, out, e) = run(&["plan", &spec, "--lanes", "4"]);
    assert_eq!(c, 0, "{e}");
    assert!(out.contains("lanes     4 ("), "{out}");
    let (c1, o1, _) = run(&["single", "--set", "sample_period=40", "--lanes", "1"]);
    let (c8, o8, _) = run(&["single", "--set", "sample_period=40", "--lanes", "8"]);
    assert_eq!((c1, c8), (0, 0));
    let strip = |s: &str| s.lines().filter(|l| !l.starts_with("wall time")).collect::<Vec<_>>().join("\n");
    assert_eq!(strip(&o1), strip(&o8));
    assert!(!d.join("results").exists());
}

/// `$n` runs of `$body` (an async expression of job `$i` on engine `$e`, a `&impl
/// StepEngine`): scalar for `None`, else in one batch of the kernel's width.
macro_rules! each_engine {
    ($k:expr, $sys:ty, $n:expr, |$i:ident, $e:ident| $body:expr) => {
        match $k {
            None => (0..$n)
                .map(|$i| {
                    let $e = &OneJob;
                    ready($body)
                })
                .collect::<Vec<_>>(),
            Some(k) => {
                macro_rules! width {
                    ($w:literal) => {{
                        let batch = Batch::<$sys, $w>::default();
                        run_batch(k, &batch, $n, |$i, e| {
                            Box::pin(async move {
                                let $e = &e;
                                $body.await
                            })
                        })
                    }};
                }
                match k.width() {
                    2 => width!(2),
                    4 => width!(4),
                    _ => width!(8),
                }
            }
        }
    };
}

/// Lorenz from `s0`: 20 periods of 100 steps of 0.01, then the top exponent over 300
/// periods (the production Lyapunov observer), and the end state.
async fn lorenz_run<E: StepEngine<Lorenz>>(s0: State, e: &E) -> (Vec<f64>, State) {
    let mut rk = Rk4::new(Lorenz { h: 0.01, steps: 100 });
    let mut s = s0;
    for n in 0..20 {
        rk.period_with(n, &mut s, &mut [], &mut (), e).await.unwrap();
    }
    let mut tangents = vec![[0.0; 18]; 1];
    tangents[0][0] = 1.0;
    let mut lya = Lyapunov::new(1, 3, 100, 1.0);
    for n in 20..320 {
        rk.period_with(n, &mut s, &mut tangents, &mut lya, e).await.unwrap();
    }
    (lya.exponents().unwrap(), s)
}

/// The double-well Duffing oscillator at γ: 200 periods, then 100 Poincaré points.
async fn duffing_run<E: StepEngine<Oscillator>>(gamma: f64, e: &E) -> Vec<State> {
    let mut rk = Rk4::new(Oscillator::duffing(gamma));
    let mut s = [0.0; 18];
    s[0] = 1.0;
    for n in 0..200 {
        rk.period_with(n, &mut s, &mut [], &mut (), e).await.unwrap();
    }
    let mut p = Poincare::default();
    for n in 200..300 {
        rk.period_with(n, &mut s, &mut [], &mut p, e).await.unwrap();
    }
    p.points.iter().map(|q| q.state).collect()
}

/// The damped Mathieu equation's monodromy (ζ = 0.05, ε = 0.3) at δ, 400 steps per period.
async fn mathieu_run<E: StepEngine<Mathieu>>(delta: f64, e: &E) -> Vec<State> {
    let mut rk = Rk4::new(Mathieu::new(0.05, delta, 0.3, 400));
    let mut cols = vec![[0.0; 18]; 2];
    monodromy_with(&mut rk, 0, &[0.0; 18], 1, &mut cols, e).await.unwrap();
    cols
}

/// Issue 26: the oracle systems run through the lane engine, at every width and
/// instruction set this CPU has, and give each job its scalar bits: Lorenz's top
/// exponent and end state, the Duffing oscillator's Poincaré points, the Mathieu
/// equation's monodromy (whose determinant is e^(−4πζ)). Eight jobs each, so widths 2
/// and 4 run several batches' worth of jobs through one batch.
#[test]
fn oracle_systems_in_lanes_give_their_scalar_bits() {
    let starts: Vec<State> = (0..8)
        .map(|i| {
            let mut s = [0.0; 18];
            (s[0], s[1], s[2]) = (1.0 + 0.1 * i as f64, 1.0, 20.0 - i as f64);
            s
        })
        .collect();
    let gammas: Vec<f64> = (0..8).map(|i| 0.2 + 0.02 * i as f64).collect();
    let deltas: Vec<f64> = (0..8).map(|i| 0.1 + 0.15 * i as f64).collect();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let (starts, gammas, deltas) = (&starts, &gammas, &deltas);
    let lorenz = |k: Option<Kernel>| each_engine!(k, Lorenz, 8, |i, e| lorenz_run(starts[i], e));
    let duffing = |k: Option<Kernel>| each_engine!(k, Oscillator, 8, |i, e| duffing_run(gammas[i], e));
    let mathieu = |k: Option<Kernel>| each_engine!(k, Mathieu, 8, |i, e| mathieu_run(deltas[i], e));
    let (l0, d0, m0) = (lorenz(None), duffing(None), mathieu(None));
    for (lam, _) in &l0 {
        assert!((lam[0] - 0.906).abs() < 0.15, "Lorenz top exponent over 300 time units: {}", lam[0]);
    }
    for m in &m0 {
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        assert!((det - (-4.0 * std::f64::consts::PI * 0.05).exp()).abs() < 1e-8, "det M = {det}");
    }
    assert!(d0.iter().all(|p| p.len() == 100));
    for (name, k) in &kernels()[1..] {
        let (l, d, m) = (lorenz(*k), duffing(*k), mathieu(*k));
        for i in 0..8 {
            assert_eq!(bits(&l[i].0), bits(&l0[i].0), "Lorenz job {i}: exponent on {name}");
            assert_eq!(bits(&l[i].1), bits(&l0[i].1), "Lorenz job {i}: end state on {name}");
            assert_eq!(
                d[i].iter().map(|s| bits(s)).collect::<Vec<_>>(),
                d0[i].iter().map(|s| bits(s)).collect::<Vec<_>>(),
                "Duffing job {i} on {name}"
            );
            assert_eq!(
                m[i].iter().map(|s| bits(s)).collect::<Vec<_>>(),
                m0[i].iter().map(|s| bits(s)).collect::<Vec<_>>(),
                "Mathieu job {i} on {name}"
            );
        }
    }
}

/// The orbit's multipliers (the tangents of a 256-period window) in lanes: every kernel
/// gives every job its scalar multipliers, bit for bit.
#[test]
fn the_orbits_multipliers_in_lanes_are_the_scalar_ones() {
    let run = RunSettings { sample_period: 60, transient: 60, record: 12, floquet_periods: 256, ..Default::default() };
    let outputs = Outputs { floquet: true, ..Outputs::default() };
    let jobs: Vec<JobInput> = (0..5u64)
        .map(|id| {
            let p = Params { Omega: 3.3 + 0.1 * id as f64, e_p: 0.0, e_g: 0.0, ..Params::default() };
            job(id, System::II, p, run.clone(), outputs.clone())
        })
        .collect();
    let want: Vec<String> = run_jobs(&jobs, None).iter().map(|r| fingerprint(r.as_ref().expect("no panic"))).collect();
    let with_mu = run_jobs(&jobs, None).iter().filter(|r| r.as_ref().unwrap().floquet.is_some()).count();
    assert!(with_mu >= 2, "{with_mu} of 5 jobs have multipliers");
    for (name, k) in &kernels()[1..] {
        for (i, (g, w)) in run_jobs(&jobs, *k).iter().zip(&want).enumerate() {
            assert_eq!(&fingerprint(g.as_ref().expect("no panic")), w, "job {i} differs on {name}");
        }
    }
}
