//! Issue 39 on the gear: the upper 2T branch of System II at D = 1.5 (unbalances off, so
//! the forcing repeats after 256 T̄) continued in Ω through its end.
//! `cargo run --release --features dev-examples --example gear_branch -- [segments] [omega_start] [omega_max] [tol]`
//! follows the branch; `… -- cost` times one Newton linearisation per segment count and
//! thread count (threads: RAYON_NUM_THREADS for the branch).

use gearsweep::integrate::continuation::{follow_with, Point, Settings};
use gearsweep::integrate::floquet::modulus;
use gearsweep::integrate::shooting::{guess, newton, Newton, Shooting};
use gearsweep::integrate::shooting::{linearise, Orbit};
use gearsweep::job::orbit::GearFamily;
use gearsweep::job::{run_job, JobInput, Outputs, Seed, System};
use gearsweep::model::period::orbit_period;
use gearsweep::model::{Params, RunSettings, XH};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cost = args.get(1).is_some_and(|a| a == "cost");
    let segments: u64 = if cost { 1 } else { args.get(1).map_or(1, |s| s.parse().unwrap()) };
    let tol: f64 = args.get(4).map_or(1e-10, |s| s.parse().unwrap());
    let w0: f64 = args.get(2).map_or(1.86, |s| s.parse().unwrap());
    let wmax: f64 = args.get(3).map_or(1.95, |s| s.parse().unwrap());
    let mut params = Params { e_p: 0.0, e_g: 0.0, ..Params::default() };
    params.set("D", 1.5).unwrap();
    let run = RunSettings::default();
    let outputs = Outputs { lyapunov: false, poincare: true, floquet: false, ..Outputs::default() };
    // a seeded up-sweep onto the upper branch
    let mut seed: Option<Seed> = None;
    let mut last = None;
    let t = Instant::now();
    let mut w = 1.80;
    while w <= w0 + 1e-12 {
        params.set("Omega", w).unwrap();
        let mut job = JobInput::new(0, System::II, params.clone(), run.clone(), outputs.clone());
        job.seed = seed;
        let r = run_job(&job);
        eprintln!(
            "sweep Ω {w:.3}: {:?} {}T rms_xh {:.5} final_period {}",
            r.status,
            r.motion.n,
            r.moments.map_or(f64::NAN, |m| m[XH].rms),
            r.final_period
        );
        seed = Some(Seed { state: r.final_state, period: r.final_period });
        last = Some((job, r));
        w += 0.02;
    }
    eprintln!("sweep: {:.1} s", t.elapsed().as_secs_f64());
    let (job, r) = last.unwrap();
    let fam = GearFamily::new(&job, "Omega").unwrap();
    let n = r.motion.n.max(1) as u64;
    let periods = orbit_period(n, fam.forcing_period().unwrap()).unwrap();
    let sh = Shooting::new(r.final_period, periods, segments).unwrap();
    let nt = Newton { tol, max_iter: 12 };
    let p0 = job.params.get("Omega").unwrap();
    let t = Instant::now();
    let g = guess(&fam, &sh, p0, &r.final_state).unwrap();
    let c = newton(&fam, &sh, g, None, &nt).unwrap();
    let dist = (0..18).fold(0.0f64, |a, k| a.max((c.orbit.xs[0][k] - r.final_state[k]).abs()));
    let mu = c.lin.multipliers().unwrap();
    eprintln!(
        "newton at Ω {p0:.4}: {} iterations, residual {:.2e}, {:.2} s; orbit {periods} periods, {segments} segments; distance to the sweep's end {dist:.2e}; |μ| {:.4e} {:.4e} {:.4e}",
        c.iterations,
        c.residual,
        t.elapsed().as_secs_f64(),
        modulus(mu[0]),
        modulus(mu[1]),
        modulus(mu[2])
    );
    if cost {
        let orbit = Orbit { p: p0, xs: vec![c.orbit.xs[0]] };
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            for m in [1u64, 2, 4, 8, 16] {
                let shm = Shooting::new(r.final_period, periods, m).unwrap();
                let g = guess(&fam, &shm, p0, &orbit.xs[0]).unwrap();
                fam.system(p0).unwrap();
                fam.system(p0 + gearsweep::integrate::shooting::dp_step(p0)).unwrap();
                let t = Instant::now();
                let lin = pool.install(|| linearise(&fam, &shm, &g, true)).unwrap();
                let el = t.elapsed().as_secs_f64();
                let t = Instant::now();
                let j = lin.jacobian(Some(&vec![0.0; (m as usize) * 18 + 1]));
                let _ = gearsweep::integrate::shooting::solve(&j, &vec![1.0; (m as usize) * 18 + 1]);
                eprintln!(
                    "threads {threads} segments {m:2}: linearisation {el:.3} s, bordered solve {:.4} s",
                    t.elapsed().as_secs_f64()
                );
            }
        }
        return;
    }
    let set = Settings {
        p_min: 1.7,
        p_max: wmax,
        ds: 0.005,
        ds_min: 1e-6,
        ds_max: 0.02,
        max_points: 200,
        newton: nt,
        locate_tol: 1e-9,
        stop_at: None,
    };
    let t = Instant::now();
    let show = |p: &Point| {
        eprintln!(
            "Ω {:.9} Xh {:.6} rms {:.5} |μ1| {:.4e} μ1 ({:.4e}, {:.4e}) unstable {} it {} ds {:.1e} switches {:?} wear {:.3} {:?} {:?} [{:.0} s]",
            p.p,
            p.x[XH],
            p.response,
            modulus(p.multipliers[0]),
            p.multipliers[0].0,
            p.multipliers[0].1,
            p.unstable(),
            p.iterations,
            p.ds,
            p.switches.map(|s| (s.count, s.nearest)),
            p.outcome.unwrap_or(f64::NAN),
            p.special,
            p.p_err,
            t.elapsed().as_secs_f64()
        )
    };
    let b = follow_with(&fam, &sh, c, 1.0, &set, &mut |p| show(p));
    eprintln!("end: {}\n{} points in {:.1} s", b.end, b.points.len(), t.elapsed().as_secs_f64());
}
