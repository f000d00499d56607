//! Property tests of the spec parser and planner (issue 6): random and mutated documents
//! never panic and either plan or give a message; random valid grids give the product
//! of their axis lengths as job count, with stable ids that decode one to one.

use gearsweep::spec::Spec;
use gearsweep::sweep::plan::Plan;
use proptest::prelude::*;
use std::collections::HashSet;
use std::path::Path;

const VALID: &str = r#"name = "fuzz"
system = "III"
description = "a spec to mutate"
[params]
Omega = 1.5
mu = 0.3
[run]
rounds = 20
discard_rounds = 5
steps_per_period = 256
seed_from_previous = false
[grid]
D = [1.43, 1.5, 1.6]
mu_m = { from = 0.02, to = 0.12, step = 0.01 }
[grid.zip]
kappa = [0.1, 0.2]
e = { from = 0.05, to = 0.1, n = 2 }
[outputs]
lyapunov = true
lyapunov_spectrum = 3
spectrum = true
spectrum_max = 4.0
trajectory = 8
"#;

/// Parse and plan; every failure must carry a message naming the file.
fn parse_and_plan(text: &str) {
    match Spec::parse(Path::new("fuzz.toml"), text) {
        Ok(spec) => match Plan::new(spec, false) {
            Ok(plan) => {
                let n = plan.count;
                if n > 0 {
                    let _ = plan.job(n - 1);
                }
            }
            Err(e) => assert!(e.to_string().starts_with("fuzz.toml: ") && e.message.len() > 5, "{e}"),
        },
        Err(e) => assert!(e.to_string().starts_with("fuzz.toml: ") && e.message.len() > 5, "{e}"),
    }
}

fn tokens() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("-1".to_string()),
        Just("0".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("1e400".to_string()),
        Just("\"x\"".to_string()),
        Just("[]".to_string()),
        Just("{}".to_string()),
        Just("true".to_string()),
        Just("99999999999".to_string()),
        Just("2.5".to_string()),
        Just("[grid.zip]".to_string()),
        Just("D".to_string()),
        Just("=".to_string()),
        Just("\n".to_string()),
        "[a-zA-Z_]{1,8}",
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn mutated_specs_never_panic(cuts in proptest::collection::vec((0usize..VALID.len(), 0usize..12, tokens()), 1..4)) {
        let mut text = VALID.to_string();
        for (at, del, tok) in cuts {
            let at = at.min(text.len());
            let at = (0..=at).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0);
            let end = (at + del).min(text.len());
            let end = (end..=text.len()).find(|&i| text.is_char_boundary(i)).unwrap_or(text.len());
            text.replace_range(at..end, &tok);
        }
        parse_and_plan(&text);
    }

    #[test]
    fn random_documents_never_panic(text in "[ -~\n]{0,200}") {
        parse_and_plan(&text);
    }

    #[test]
    fn valid_grids_count_and_ids(lens in proptest::collection::vec(1usize..5, 0..4), zip in 0usize..4, seed in any::<bool>()) {
        let names = ["Omega", "D", "mu_m", "kappa"];
        let vals = |n: usize, lo: f64| (0..n).map(|i| format!("{}", lo + 0.01 * i as f64)).collect::<Vec<_>>().join(", ");
        let lows = [1.0, 1.3, 0.02, 0.1];
        let mut text = format!("name = \"g\"\nsystem = \"II\"\n[run]\nseed_from_previous = {seed}\n[grid]\n");
        for (i, &n) in lens.iter().enumerate() {
            text += &format!("{} = [{}]\n", names[i], vals(n, lows[i]));
        }
        if zip > 0 {
            text += &format!("[grid.zip]\ne_p = [{}]\ne_g = [{}]\n", vals(zip, 0.0), vals(zip, 0.02));
        }
        let plan = Plan::new(Spec::parse(Path::new("g.toml"), &text).unwrap(), false).unwrap();
        let expect: u64 = lens.iter().map(|&n| n as u64).product::<u64>() * if zip > 0 { zip as u64 } else { 1 };
        prop_assert_eq!(plan.count, expect);
        let again = Plan::new(Spec::parse(Path::new("g.toml"), &text).unwrap(), false).unwrap();
        let mut seen = HashSet::new();
        for id in 0..plan.count {
            prop_assert!(seen.insert(plan.indices(id)), "two ids decode to the same grid point");
            prop_assert_eq!(plan.params(id), again.params(id));
        }
        // Chains cover every id exactly once.
        let mut covered = HashSet::new();
        for c in 0..plan.chain_count() {
            for id in plan.chain(c) {
                prop_assert!(covered.insert(id));
            }
        }
        prop_assert_eq!(covered.len() as u64, plan.count);
    }
}

/// Names a random grid may sweep: single-field checks, fields checked together
/// (geometry, N_f against γ) and integers.
const GRID_NAMES: [(&str, &[f64]); 10] = [
    ("Omega", &[0.5, 1.0, 2.5, 0.0, -1.0]),
    ("D", &[1.2, 1.5, 1.9, 2.0, 1.0]),
    ("gamma", &[1.2, 1.5, 2.0, 3.0, 1.0]),
    ("N_f", &[0.0, 2.0, 4.0, 8.0, 12.0, 2.5]),
    ("z_p", &[5.0, 8.0, 9.0, 20.0, 30.0, 10.5]),
    ("z_g", &[6.0, 9.0, 45.0, 100.0]),
    ("alpha_deg", &[14.5, 19.0, 20.0, 25.0, 30.0, 45.0]),
    ("module", &[0.001, 0.003, 0.01, 0.0]),
    ("r_0", &[0.005, 0.02, 0.05]),
    ("mu_m", &[0.0, 0.06, 0.5, 1.0]),
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// Issue 11: a grid plans if and only if every one of its jobs passes the same
    /// validation as `[params]` (every value settable, `Params::validate` and the run
    /// settings against the job's parameters); the refusal names a value.
    #[test]
    fn random_grids_pass_the_same_validation_as_params(
        picks in proptest::collection::vec((0usize..GRID_NAMES.len(), proptest::collection::vec(0usize..6, 1..4)), 1..4),
        fixed in proptest::option::of((0usize..GRID_NAMES.len(), 0usize..6)),
    ) {
        let mut axes: Vec<(&str, Vec<f64>)> = Vec::new();
        for (n, idx) in &picks {
            let (name, vals) = GRID_NAMES[*n];
            if axes.iter().any(|(a, _)| *a == name) {
                continue;
            }
            axes.push((name, idx.iter().map(|i| vals[i % vals.len()]).collect()));
        }
        let fixed = fixed.map(|(n, i)| (GRID_NAMES[n].0, GRID_NAMES[n].1[i % GRID_NAMES[n].1.len()]))
            .filter(|(n, _)| !axes.iter().any(|(a, _)| a == n));
        let mut text = String::from("name = \"g\"\nsystem = \"II\"\n");
        if let Some((n, v)) = fixed {
            text += &format!("[params]\n{n} = {v:?}\n");
        }
        text += "[grid]\n";
        for (n, v) in &axes {
            text += &format!("{n} = [{}]\n", v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(", "));
        }
        // The reference: every job of the Cartesian product, built and validated alone.
        let mut base = gearsweep::model::Params::default();
        let run = gearsweep::model::RunSettings::default();
        let mut all_valid = true;
        if let Some((n, v)) = fixed {
            all_valid &= base.set(n, v).is_ok();
        }
        let total: usize = axes.iter().map(|(_, v)| v.len()).product();
        for job in 0..total {
            let mut p = base.clone();
            let mut rem = job;
            for (n, v) in axes.iter().rev() {
                all_valid &= p.set(n, v[rem % v.len()]).is_ok();
                rem /= v.len();
            }
            all_valid &= p.validate().is_ok() && run.validate(&p).is_ok();
        }
        let planned = Spec::parse(Path::new("g.toml"), &text).and_then(|s| Plan::new(s, false));
        match planned {
            Ok(plan) => {
                prop_assert!(all_valid, "planned a grid with an invalid job:\n{text}");
                prop_assert_eq!(plan.count as usize, total);
            }
            Err(e) => {
                prop_assert!(!all_valid, "refused a grid whose every job is valid: {e}\n{text}");
                prop_assert!(e.message.contains(" = "), "the message names no value: {e}");
            }
        }
    }
}

/// Found by the property above on CI: `[params]` alone may hold a geometry no job runs
/// (module = 1 mm with the default r_0 = 20 mm), which the grid's r_0 values repair; the
/// grid plans. The same `[params]` with no r_0 axis is refused, naming `[params]`.
#[test]
fn a_params_geometry_repaired_by_every_grid_value_plans() {
    let text = "name = \"g\"\nsystem = \"II\"\n[params]\nmodule = 0.001\n[grid]\nmu_m = [0.0, 0.1]\nr_0 = [0.005]\n";
    let plan = Plan::new(Spec::parse(Path::new("g.toml"), text).unwrap(), false).unwrap();
    assert_eq!(plan.count, 2);
    let text = "name = \"g\"\nsystem = \"II\"\n[params]\nmodule = 0.001\n[grid]\nmu_m = [0.0, 0.1]\n";
    let e = Spec::parse(Path::new("g.toml"), text).and_then(|s| Plan::new(s, false)).unwrap_err();
    assert!(e.message.starts_with("[params] r_0 = 0.02"), "{e}");
}
