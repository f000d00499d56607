//! Steady-state cost per job-step of each kernel this CPU runs, on 16 System II jobs
//! with λ1 (Ω and D spread as in the bench), one thread: `cargo run --release --features dev-examples --example
//! lane_rate [periods]`. The quick counterpart of `cargo bench --bench engine -- lanes`,
//! for profiling (`perf record`) one kernel at a time: `lane_rate 400 AVX2x4`.
use gearsweep::integrate::lanes::{Isa, Kernel};
use gearsweep::job::{run_jobs, JobInput, Outputs, System};
use gearsweep::model::{Params, RunSettings};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let periods: u32 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(400);
    let only = args.get(2).cloned();
    let run = RunSettings { sample_period: periods, transient: periods / 4, record: periods / 4, ..RunSettings::default() };
    let jobs: Vec<JobInput> = (0..16)
        .map(|id| JobInput {
            job_id: id,
            system: System::II,
            params: Params { Omega: 0.5 + 3.5 * (id as f64 + 0.5) / 16.0, D: 1.1 + 0.05 * id as f64, ..Params::default() },
            run: run.clone(),
            outputs: Outputs { lyapunov: true, ..Outputs::default() },
            initial: None,
            seed: None,
            direction: None,
            level: 0,
            system_i_at: None,
            continuation: None,
        })
        .collect();
    let steps = 16.0 * (periods + periods / 2) as f64 * run.steps_per_period as f64;
    let mut kernels: Vec<(String, Option<Kernel>)> = vec![("scalar".into(), None)];
    for isa in [Isa::Baseline, Isa::Avx2, Isa::Avx512] {
        for w in [2, 4, 8] {
            if let Some(k) = Kernel::new(isa, w) {
                kernels.push((format!("{}x{w}", k.isa()), Some(k)));
            }
        }
    }
    for (name, k) in kernels {
        if only.as_ref().is_some_and(|o| *o != name) {
            continue;
        }
        let t = std::time::Instant::now();
        let r = run_jobs(&jobs, k);
        let s = t.elapsed().as_secs_f64();
        assert!(r.iter().all(|r| r.is_ok()));
        println!("{name:<12} {:.4} us per job-step ({s:.2} s)", s / steps * 1e6);
    }
}
