//! Seeded chains continue the trajectory (issue 29): a `seed_from_previous` job starts
//! from its predecessor's final state *at the mesh period its predecessor ended at*, so
//! every time term of the model (mesh phase, fractal cosines, shaft angles) goes on where
//! it stopped instead of restarting at τ = 0.

use crate::common::{result_tables, run, tmp};
use arrow_array::{Array, Float64Array, ListArray, RecordBatch, StringArray, UInt64Array};
use gearsweep::job::{run_job, Outputs, System};
use gearsweep::spec::Spec;
use gearsweep::sweep::plan::Plan;
use std::path::Path;

fn runs(dir: &Path) -> RecordBatch {
    result_tables(dir).into_iter().find(|(n, _)| n == "runs").expect("a runs table").1
}

fn u64s(b: &RecordBatch, name: &str) -> Vec<u64> {
    b.column_by_name(name).unwrap().as_any().downcast_ref::<UInt64Array>().unwrap().values().to_vec()
}

fn f64s(b: &RecordBatch, name: &str) -> Vec<f64> {
    let a = b.column_by_name(name).unwrap().as_any().downcast_ref::<Float64Array>().unwrap();
    (0..a.len()).map(|i| a.value(i)).collect()
}

fn state(b: &RecordBatch, name: &str, row: usize) -> Vec<f64> {
    let l = b.column_by_name(name).unwrap().as_any().downcast_ref::<ListArray>().unwrap();
    let v = l.value(row);
    v.as_any().downcast_ref::<Float64Array>().unwrap().values().to_vec()
}

/// A chain of k System I jobs at the same dynamics is one trajectory: the last job's final
/// state equals, bit for bit, that of one job run for the chain's total periods. (The
/// chain's axis is μ_m, which only the flash temperature reads, so every job integrates
/// the same equations; the step sequence is the same, so the comparison is exact.) At
/// every lane width.
#[test]
fn a_seeded_chain_is_one_trajectory_issue_29() {
    let text = r#"
name = "chain-one-trajectory"
system = "I"
[params]
D = 1.5
Omega = 1.9
[run]
sample_period = 37
record = 10
seed_from_previous = true
[grid]
mu_m = [0.02, 0.05, 0.08, 0.1]
[outputs]
lyapunov = false
"#;
    let d = tmp("chain-one-trajectory");
    let spec_path = d.join("chain.toml");
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(&spec_path, text).unwrap();
    let plan = Plan::new(Spec::parse(&spec_path, text).unwrap(), false).unwrap();
    let mut long = plan.job(0);
    long.run.sample_period = 4 * 37;
    long.outputs = Outputs { lyapunov: false, ..Outputs::default() };
    assert_eq!(long.system, System::I);
    let want = run_job(&long);
    for lanes in ["1", "4", "8"] {
        let out = d.join(format!("lanes{lanes}"));
        let (c, _, e) = run(&["run", spec_path.to_str().unwrap(), "--out", out.to_str().unwrap(), "--lanes", lanes, "--quiet"]);
        assert_eq!(c, 0, "{e}");
        let b = runs(&out);
        assert_eq!(u64s(&b, "initial_period"), vec![0, 37, 74, 111], "lanes {lanes}");
        assert_eq!(u64s(&b, "periods_done"), vec![37; 4], "lanes {lanes}");
        assert_eq!(u64s(&b, "final_period"), vec![37, 74, 111, 148], "lanes {lanes}");
        for row in 1..4 {
            let (prev, this) = (state(&b, "final_state", row - 1), state(&b, "initial_state", row));
            assert!(prev.iter().zip(&this).all(|(a, b)| a.to_bits() == b.to_bits()), "lanes {lanes}: row {row}'s seed");
        }
        let last = state(&b, "final_state", 3);
        for (k, (a, w)) in last.iter().zip(&want.final_state).enumerate() {
            assert_eq!(a.to_bits(), w.to_bits(), "lanes {lanes}: entry {k} of the final state: chain {a} against one job {w}");
        }
    }
    // verify re-runs a job of the chain alone from what its row says
    let (c, o, e) = run(&["verify", d.join("lanes1").to_str().unwrap(), "--all"]);
    assert_eq!(c, 0, "{o}{e}");
    assert!(o.contains("chains    3 links checked"), "{o}");
    assert!(o.contains("3 of them from their stored chain seed"), "{o}");
}

/// A chain of System II jobs at the same parameters is one System II trajectory: each job
/// runs its System I from section 6's start (the same for all: its tables), and its System
/// II continues the previous job's, so the last job's final state is that of one job whose
/// transient covers the chain (k·transient + (k − 1)·record), bit for bit.
#[test]
fn a_seeded_system_ii_chain_continues_system_ii_issue_29() {
    let text = r#"
name = "chain-system-ii"
system = "II"
[params]
D = 1.5
[run]
sample_period = 20
transient = 3
record = 4
seed_from_previous = true
[grid]
Omega = [1.9, 1.9, 1.9]
[outputs]
lyapunov = false
"#;
    let d = tmp("chain-system-ii");
    std::fs::create_dir_all(&d).unwrap();
    let spec_path = d.join("chain.toml");
    std::fs::write(&spec_path, text).unwrap();
    let plan = Plan::new(Spec::parse(&spec_path, text).unwrap(), false).unwrap();
    let mut long = plan.job(0);
    long.run.transient = 3 * 3 + 2 * 4;
    let want = run_job(&long);
    let out = d.join("run");
    let (c, _, e) = run(&["run", spec_path.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(c, 0, "{e}");
    let b = runs(&out);
    // System I 0 … 20, then System II 20 … 27, 27 … 34, 34 … 41
    assert_eq!(u64s(&b, "initial_period"), vec![0, 27, 34]);
    assert_eq!(u64s(&b, "final_period"), vec![27, 34, 41]);
    assert_eq!(u64s(&b, "periods_done"), vec![27; 3]);
    // every job's System I is the same (its tables do not depend on the chain)
    let force = f64s(&b, "mean_force_N");
    assert!(force.iter().all(|f| f.to_bits() == force[0].to_bits()), "{force:?}");
    let last = state(&b, "final_state", 2);
    assert_eq!(want.final_period, 41);
    for (k, (a, w)) in last.iter().zip(&want.final_state).enumerate() {
        assert_eq!(a.to_bits(), w.to_bits(), "entry {k} of the final state: chain {a} against one job {w}");
    }
}

/// The chains of `dir` (up and down) as rms_xh over the speeds, in the order each walks.
fn chains(dir: &Path) -> (Vec<f64>, Vec<f64>) {
    let b = runs(dir);
    let rms = f64s(&b, "rms_xh");
    let dirs = b.column_by_name("direction").unwrap().as_any().downcast_ref::<StringArray>().unwrap();
    let omega = f64s(&b, "Omega");
    let mut up: Vec<(f64, f64)> = Vec::new();
    let mut down: Vec<(f64, f64)> = Vec::new();
    for i in 0..b.num_rows() {
        match dirs.value(i) {
            "up" => up.push((omega[i], rms[i])),
            _ => down.push((omega[i], rms[i])),
        }
    }
    up.sort_by(|a, b| a.0.total_cmp(&b.0));
    down.sort_by(|a, b| a.0.total_cmp(&b.0));
    (up.into_iter().map(|x| x.1).collect(), down.into_iter().map(|x| x.1).collect())
}

/// Jumps of a chain walked in speed order: neighbouring speeds (0.002 apart) whose rms_xh
/// differ by more than 3 %, far more than a branch changes over one step. The two
/// coexisting responses here differ by 5 % (rms_xh about 1.24 and 1.18).
fn jumps(rms: &[f64]) -> usize {
    rms.windows(2).filter(|w| (w[1] - w[0]).abs() > 0.03 * w[0].abs()).count()
}

/// The issue's case: System II, D = 1.5, Ω 3.20 → 3.26 in steps of 0.002, both ways, with
/// a job's period count 4 mod 8 (transient = 100) and 0 mod 8 (transient = 104). Before
/// issue 29 the first alternated between the two responses at almost every step (23 and
/// 22 jumps in 31 speeds) and the second did not, so the two up-chains agreed at only 61 %
/// of the speeds. Now neither chain jumps back and forth, and the two agree.
#[test]
fn the_period_count_mod_8_no_longer_changes_a_chain_issue_29() {
    let d = tmp("continuation-mod8");
    let spec = |t: u64| Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("sweeps/paper/checks/continuation_t{t}.toml"));
    let mut ups = Vec::new();
    for t in [100, 104] {
        let out = d.join(format!("t{t}"));
        let (c, _, e) = run(&["run", spec(t).to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
        assert_eq!(c, 0, "{e}");
        let (up, down) = chains(&out);
        assert_eq!((up.len(), down.len()), (31, 31));
        for (way, c) in [("up", &up), ("down", &down)] {
            let j = jumps(c);
            assert!(j <= 2, "transient {t}, {way}-chain: {j} jumps between neighbouring speeds: {c:?}");
        }
        ups.push(up);
    }
    let agree = ups[0].iter().zip(&ups[1]).filter(|(a, b)| (*a - *b).abs() <= 0.01 * a.abs()).count();
    assert!(agree * 10 >= 9 * 31, "the up-chains of transient 100 and 104 agree at {agree} of 31 speeds");
}
