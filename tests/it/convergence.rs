//! Observed order of the RK4 stepper on the gear model (issue 3).
//!
//! Fixed-step RK4 is fourth order only where the right-hand side is smooth along the
//! step. The friction reversal, the tooth change and the table bins sit on step
//! boundaries by construction; the backlash kink f_b (Xh = ±b̄) does not. At the
//! defaults, Ω = 3.0, D = 1.6 separates in about 10 % of its steps and its error falls
//! irregularly (orders 1–3.5 measured), so the test raises the mean load to F_m = 0.2,
//! where that periodic orbit stays in drive-flank contact, and checks that it does.

use gearsweep::integrate::{GearSystem, Rk4};
use gearsweep::model::backlash::half_backlash;
use gearsweep::model::rhs::MeshEval;
use gearsweep::model::{Model, Params, RunSettings, State};
use gearsweep::observe::{Observer, StepStart};

/// Counts step starts in separation or back-side contact (Xh ≤ b̄ with no wear table).
struct Separations<'a>(&'a Model, u64);
impl Observer<GearSystem> for Separations<'_> {
    fn step(&mut self, st: &StepStart<MeshEval>, _: &State, _: &mut [State]) {
        let b = half_backlash(self.0.p.b0, self.0.fractal.z(st.tau), 0.0);
        if st.state[8] <= b {
            self.1 += 1;
        }
    }
}

fn stepper(m: &Model, ns: u32) -> Rk4<GearSystem> {
    Rk4::new(GearSystem::new(m, &RunSettings { steps_per_period: ns, N_w: 16, ..RunSettings::default() }).unwrap())
}

fn dist(a: &State, b: &State) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

/// The Poincaré point after 20 periods from a state on the orbit: its error against 2048
/// steps per period shrinks about 16× per halving of the step from 128 to 256 to 512.
#[test]
fn rk4_observed_order_is_four() {
    let p = Params { Omega: 3.0, D: 1.6, F_m: 0.2, ..Params::default() };
    let m = Model::new(&p);
    let (n0, periods) = (300u64, 20u64);
    let mut start = m.initial_state();
    let mut fine = stepper(&m, 2048);
    for n in 0..n0 {
        fine.period(n, &mut start, &mut [], &mut ()).unwrap();
    }
    let run = |ns: u32| {
        let mut st = stepper(&m, ns);
        let mut s = start;
        let mut sep = Separations(&m, 0);
        for n in n0..n0 + periods {
            st.period(n, &mut s, &mut [], &mut sep).unwrap();
        }
        assert_eq!(sep.1, 0, "{ns} steps per period: the orbit left drive-flank contact");
        s
    };
    let reference = run(2048);
    let errs: Vec<f64> = [128, 256, 512].iter().map(|&ns| dist(&run(ns), &reference)).collect();
    let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("errors {errs:?}, observed orders {orders:?}");
    for o in &orders {
        assert!((o - 4.0).abs() <= 0.5, "observed order {o} (errors {errs:?})");
    }
}
