//! Benchmarks of the engine core: one right-hand-side evaluation, one mesh period
//! (256 RK4 steps at the defaults), one System I job (2716 periods).
//! `cargo bench --bench engine`; per-step time = period time / 256.

use criterion::{criterion_group, criterion_main, Criterion};
use gearsweep::integrate::{GearSystem, Rk4, System};
use gearsweep::model::rhs::{rhs_core, PhaseTerms, TimeTerms};
use gearsweep::model::tables::PhaseTable;
use gearsweep::model::{Model, Params, RunSettings};
use std::hint::black_box;

fn bench_rhs(c: &mut Criterion) {
    let m = Model::new(&Params::default());
    let tt = TimeTerms::exact(&m, 123.4);
    let pt = PhaseTerms::at(&m, 0.3, &PhaseTable::default(), &PhaseTable::default());
    let mut s = m.initial_state();
    s[0] = 0.05;
    s[1] = -0.1;
    s[4] = 0.04;
    s[5] = -0.1;
    s[9] = 1e-3;
    let mut ds = [0.0; 18];
    c.bench_function("rhs_eval", |b| {
        b.iter(|| {
            rhs_core(&m.rc, black_box(&tt), black_box(&pt), -1.0, black_box(&s), &mut ds);
            black_box(&ds);
        })
    });
    let mut sys = GearSystem::new(&m, &RunSettings::default()).unwrap();
    sys.prepare(480);
    c.bench_function("rhs_eval_tangent_jvp", |b| {
        b.iter(|| black_box(gearsweep::integrate::tangent::jvp(&sys, 76, 153, black_box(&s), black_box(&s))))
    });
}

fn bench_period(c: &mut Criterion) {
    let m = Model::new(&Params::default());
    let run = RunSettings::default();
    let mut st = Rk4::new(GearSystem::new(&m, &run).unwrap());
    let mut s = m.initial_state();
    // settle onto the attractor first
    for n in 0..200 {
        st.period(n, &mut s, &mut [], &mut ()).unwrap();
    }
    let mut n = 200;
    c.bench_function("period_256_steps", |b| {
        b.iter(|| {
            st.period(n, &mut s, &mut [], &mut ()).unwrap();
            n += 1;
        })
    });
    let mut v = [[0.0; 18]];
    v[0][8] = 1.0;
    c.bench_function("period_256_steps_with_tangent", |b| {
        b.iter(|| {
            st.period(n, &mut s, &mut v, &mut ()).unwrap();
            let nv = v[0].iter().map(|x| x * x).sum::<f64>().sqrt();
            v[0].iter_mut().for_each(|x| *x /= nv);
            n += 1;
        })
    });
}

criterion_group!(benches, bench_rhs, bench_period);

fn bench_fill(c: &mut Criterion) {
    let m = Model::new(&Params::default());
    let mut st = GearSystem::new(&m, &RunSettings::default()).unwrap();
    let mut n = 0;
    c.bench_function("fill_period_time_terms", |b| {
        b.iter(|| {
            n += 1;
            black_box(st.stage_terms(n, 3))
        })
    });
}
criterion_group!(fill, bench_fill);

/// Whole jobs at the defaults: System I (2716 periods) and System II (2716 + 200 + 200)
/// with and without the top Lyapunov exponent; the ratio of the last two is the cost of
/// the exponent.
fn bench_jobs(c: &mut Criterion) {
    use gearsweep::job::{run_job, JobInput, Outputs, System};
    let mk = |system, lyapunov| JobInput {
        job_id: 0,
        system,
        params: Params::default(),
        run: RunSettings::default(),
        outputs: Outputs { lyapunov, ..Outputs::default() },
        initial: None,
        seed: None,
        direction: None,
        level: 0,
        system_i_at: None,
        continuation: None,
    };
    let mut g = c.benchmark_group("job");
    g.sample_size(10);
    let j1 = mk(System::I, false);
    g.bench_function("system_i_2716_periods", |b| b.iter(|| black_box(run_job(&j1))));
    let j2 = mk(System::II, false);
    g.bench_function("system_ii_no_lyapunov", |b| b.iter(|| black_box(run_job(&j2))));
    let j2l = mk(System::II, true);
    g.bench_function("system_ii_with_lyapunov", |b| b.iter(|| black_box(run_job(&j2l))));
    // issue 25: the same job with its Floquet multipliers (its motion is periodic, so
    // the multipliers are computed: n more periods with 18 tangents)
    let j2f = JobInput { outputs: Outputs { floquet: true, ..j2l.outputs.clone() }, ..j2l.clone() };
    let r = run_job(&j2f);
    assert!(r.floquet.is_some(), "the default System II job is periodic ({:?})", r.motion);
    g.bench_function("system_ii_with_lyapunov_floquet", |b| b.iter(|| black_box(run_job(&j2f))));
    let j3 = mk(System::III, true);
    g.bench_function("system_iii_with_lyapunov", |b| b.iter(|| black_box(run_job(&j3))));
    g.finish();
}
criterion_group!(jobs, bench_jobs);

/// Lanes (issue 14): the same 64 jobs of System I, II (with λ1) and III, at Ω and D spread
/// over the paper's ranges, run on one thread at 1 (scalar), 4 and 8 lanes and on what
/// `auto` picks. Throughput is counted in job-steps (RK4 steps of one job), so criterion's
/// elements/s inverted is the cost per job-step. `cargo bench --bench engine -- lanes`.
fn bench_lanes(c: &mut Criterion) {
    use criterion::Throughput;
    use gearsweep::integrate::lanes::Lanes;
    use gearsweep::job::run_jobs;
    use gearsweep::job::{JobInput, Outputs, System};
    let mut u = uniform(0x1405);
    let run =
        RunSettings { sample_period: 20, transient: 5, record: 15, rounds: 15, discard_rounds: 5, ..RunSettings::default() };
    let jobs = |system: System, lyapunov: bool, u: &mut dyn FnMut() -> f64| -> Vec<JobInput> {
        (0..64)
            .map(|id| JobInput {
                job_id: id,
                system,
                params: Params { Omega: 0.5 + 3.5 * u(), D: 1.1 + 0.8 * u(), ..Params::default() },
                run: run.clone(),
                outputs: Outputs { lyapunov, ..Outputs::default() },
                initial: None,
                seed: None,
                direction: None,
                level: 0,
                system_i_at: None,
                continuation: None,
            })
            .collect()
    };
    let periods = |system: System| match system {
        System::I => run.sample_period,
        System::II => run.sample_period + run.transient + run.record,
        System::III => run.sample_period + run.rounds,
    } as u64;
    let mut g = c.benchmark_group("lanes");
    g.sample_size(10);
    for (name, system, lyapunov) in
        [("system_i", System::I, false), ("system_ii_lyapunov", System::II, true), ("system_iii", System::III, true)]
    {
        let js = jobs(system, lyapunov, &mut u);
        g.throughput(Throughput::Elements(64 * periods(system) * run.steps_per_period as u64));
        for (l, lanes) in [("1", Lanes::Fixed(1)), ("4", Lanes::Fixed(4)), ("8", Lanes::Fixed(8)), ("auto", Lanes::Auto)] {
            let k = lanes.kernel();
            g.bench_function(format!("{name}_64_jobs_lanes_{l}"), |b| b.iter(|| black_box(run_jobs(&js, k))));
        }
    }
    g.finish();
}
criterion_group!(lanes, bench_lanes);

/// A xorshift stream of uniform numbers in [0, 1) from `seed` (bench data only).
fn uniform(mut rng: u64) -> impl FnMut() -> f64 {
    move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `gearsweep plot` rendering: 10⁵ Poincaré-like points in a bifurcation diagram with its
/// exponent panel, and a 350 × 500-cell spectrum heat map, PNG 1200×800.
fn bench_plot(c: &mut Criterion) {
    use gearsweep::plot::draw::{render, Figure, Heat, Mark, Panel, Series};
    let dir = std::env::temp_dir().join(format!("gearsweep-bench-plot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut next = uniform(0x2545_f491_4f6c_dd1d);
    let pts: Vec<(f64, f64)> = (0..100_000).map(|i| (0.5 + 3.5 * (i / 200) as f64 / 500.0, next() * 2.0 - 1.0)).collect();
    let lya: Vec<(f64, f64)> = (0..500).map(|i| (0.5 + 3.5 * i as f64 / 500.0, next() * 0.1 - 0.05)).collect();
    let fig = Figure::Panels {
        panels: vec![
            Panel { x_label: "Ω".into(), y_label: "Xh".into(), series: vec![Series::new("", pts, Mark::Points)], h_line: None },
            Panel {
                x_label: "Ω".into(),
                y_label: "λ1".into(),
                series: vec![Series::new("", lya, Mark::Lines)],
                h_line: Some(0.0),
            },
        ],
        first_share: 0.62,
    };
    let mut g = c.benchmark_group("plot");
    g.sample_size(10);
    let png = dir.join("bif.png");
    g.bench_function("bifurcation_1e5_points_png", |b| b.iter(|| render(&png, (1200, 800), "bench", &fig).unwrap()));
    let cells: Vec<[f64; 5]> = (0..350 * 500)
        .map(|i| {
            let (x, y) = ((i / 500) as f64 * 0.01, (i % 500) as f64 * 0.005);
            [x, x + 0.01, y, y + 0.005, -5.0 * next()]
        })
        .collect();
    let heat = Figure::Heat(Heat {
        x_label: "Ω".into(),
        y_label: "f/f_m".into(),
        value_label: "log10 a".into(),
        cells,
        scale: Default::default(),
    });
    g.bench_function("spectrum3d_175k_cells_png", |b| b.iter(|| render(&png, (1200, 800), "bench", &heat).unwrap()));
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}
criterion_group!(plot, bench_plot);
/// Basin-map numbering (`sweep::basin::number_attractors`, run once per compaction of an
/// `x0_*` grid): 625 jobs of 200 Poincaré points in 18 coordinates, (a) on two period-2
/// orbits drawn as thin bands (the 25 × 25 map of sweeps/paper/basin_xh_dxh.toml finds
/// that), (b) all samples of one chaotic cloud (each job is compared with attractor 0).
fn bench_basin(c: &mut Criterion) {
    use gearsweep::sweep::basin::{number_attractors, Recorded};
    let mut next = uniform(0x9e37_79b9_7f4a_7c15);
    let (jobs, points) = (625, 200);
    let mut periodic: Vec<Vec<[f64; 18]>> = Vec::with_capacity(jobs);
    let mut chaotic: Vec<Vec<[f64; 18]>> = Vec::with_capacity(jobs);
    for j in 0..jobs {
        let orbit = if j % 3 == 0 { 1.0 } else { 0.0 };
        periodic.push(
            (0..points)
                .map(|k| {
                    let mut p = [0.0; 18];
                    for (i, x) in p.iter_mut().enumerate() {
                        let centre = if (k + j) % 2 == 0 { 1.0 } else { -1.0 } * (1.0 + orbit) * (i as f64 + 1.0) / 18.0;
                        *x = centre + 1e-3 * (next() - 0.5);
                    }
                    p
                })
                .collect(),
        );
        chaotic.push((0..points).map(|_| std::array::from_fn(|_| next())).collect());
    }
    fn as_jobs(sets: &[Vec<[f64; 18]>]) -> Vec<Vec<&[f64]>> {
        sets.iter().map(|s| s.iter().map(|p| p.as_slice()).collect()).collect()
    }
    let (pv, cv) = (as_jobs(&periodic), as_jobs(&chaotic));
    let pj: Vec<Recorded> = pv.iter().map(|v| Some((Some(2), v.clone()))).collect();
    let cj: Vec<Recorded> = cv.iter().map(|v| Some((None, v.clone()))).collect();
    assert_eq!(number_attractors(&pj, 0.05).iter().flatten().max(), Some(&1));
    // samples of one cloud are one attractor
    assert_eq!(number_attractors(&cj, 0.05).iter().flatten().max(), Some(&0));
    let mut g = c.benchmark_group("basin");
    g.sample_size(10);
    g.bench_function("number_attractors_625_jobs_two_period_2", |b| b.iter(|| black_box(number_attractors(&pj, 0.05))));
    g.bench_function("number_attractors_625_jobs_one_cloud", |b| b.iter(|| black_box(number_attractors(&cj, 0.05))));
    g.finish();
}
criterion_group!(basin, bench_basin);
/// Issue 26: the Lorenz system through the lane engine, 64 jobs of 20 periods of 100 RK4
/// steps (h = 0.01, no observer), one thread, scalar and at every kernel this CPU runs;
/// throughput in RK4 steps. `cargo bench --bench engine -- lorenz`.
fn bench_lorenz(c: &mut Criterion) {
    use criterion::Throughput;
    use gearsweep::integrate::lanes::{run_batch, Batch, Isa, Kernel};
    use gearsweep::integrate::oracles::Lorenz;
    use gearsweep::integrate::rk4::{ready, OneJob, StepEngine};
    use gearsweep::model::State;
    const PERIODS: u64 = 20;
    async fn lorenz<E: StepEngine<Lorenz>>(s0: State, e: &E) -> State {
        let mut rk = Rk4::new(Lorenz { h: 0.01, steps: 100 });
        let mut s = s0;
        for n in 0..PERIODS {
            rk.period_with(n, &mut s, &mut [], &mut (), e).await.expect("Lorenz stays bounded");
        }
        s
    }
    fn lanes<const L: usize>(k: Kernel, starts: &[State]) -> Vec<State> {
        let batch = Batch::<Lorenz, L>::default();
        run_batch(k, &batch, starts.len(), |i, e| {
            Box::pin(async move {
                let e = &e;
                lorenz(starts[i], e).await
            })
        })
    }
    let starts: Vec<State> = (0..64)
        .map(|i| {
            let mut s = [0.0; 18];
            (s[0], s[1], s[2]) = (1.0 + 0.01 * i as f64, 1.0, 20.0);
            s
        })
        .collect();
    let mut g = c.benchmark_group("lorenz");
    g.sample_size(10);
    g.throughput(Throughput::Elements(64 * PERIODS * 100));
    g.bench_function("scalar", |b| b.iter(|| black_box(starts.iter().map(|s| ready(lorenz(*s, &OneJob))).collect::<Vec<_>>())));
    for isa in [Isa::Baseline, Isa::Avx2, Isa::Avx512] {
        for w in [2, 4, 8] {
            let Some(k) = Kernel::new(isa, w) else { continue };
            let run = match w {
                2 => lanes::<2>,
                4 => lanes::<4>,
                _ => lanes::<8>,
            };
            g.bench_function(format!("{}x{w}", k.isa()), |b| b.iter(|| black_box(run(k, &starts))));
        }
    }
    g.finish();
}
criterion_group!(lorenz_lanes, bench_lorenz);

criterion_main!(benches, fill, jobs, plot, basin, lanes, lorenz_lanes);
