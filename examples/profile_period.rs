//! Times default periods, best of several repetitions (this VM's timings are noisy):
//! `cargo run --release --features dev-examples --example profile_period [PERIODS] [REPS]`.
use gearsweep::integrate::{GearSystem, Rk4};
use gearsweep::model::{Model, Params, RunSettings};
fn main() {
    let m = Model::new(&Params::default());
    let mut st = Rk4::new(GearSystem::new(&m, &RunSettings::default()).unwrap());
    let mut s = m.initial_state();
    let mut args = std::env::args().skip(1);
    let n_periods: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(300);
    let reps: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(10);
    let mut best = f64::MAX;
    let mut n = 0;
    for _ in 0..reps {
        let t = std::time::Instant::now();
        for _ in 0..n_periods {
            st.period(n, &mut s, &mut [], &mut ()).unwrap();
            n += 1;
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    println!("best of {reps} x {n_periods} periods: {:.1} ns/step (xh = {})", best * 1e9 / (n_periods as f64 * 256.0), s[8]);
}
