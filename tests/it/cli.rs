//! End-to-end runs of the `gearsweep` binary.

use crate::common::run;

fn field<'a>(stdout: &'a str, key: &str) -> &'a str {
    stdout.lines().find(|l| l.starts_with(key)).unwrap_or_else(|| panic!("no {key:?} line in\n{stdout}"))[key.len()..].trim()
}

#[test]
fn single_runs_system_i_on_defaults() {
    let (code, out, err) = run(&["single", "--set", "sample_period=50"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(field(&out, "status"), "ok");
    assert_eq!(field(&out, "system"), "I");
    let mean: f64 = field(&out, "mesh force mean").trim_end_matches(" N").parse().unwrap();
    assert!(mean > 1000.0 && mean < 5000.0, "{mean}");
    assert!(field(&out, "final tau").contains("(50 periods completed)"));
    assert!(out.contains("max eccentricity") && out.contains("wall time"));
}

#[test]
fn single_systems_ii_and_iii() {
    let (code, out, err) =
        run(&["single", "--system", "II", "--set", "sample_period=50", "--set", "record=20", "--set", "transient=5"]);
    assert_eq!(code, 0, "{err}");
    assert!(field(&out, "top Lyapunov").ends_with("per unit tau"));
    let (code, out, err) =
        run(&["single", "--system", "III", "--set", "sample_period=50", "--set", "rounds=20", "--set", "discard_rounds=5"]);
    assert_eq!(code, 0, "{err}");
    assert!(field(&out, "wear dynamic max").ends_with("um"));
    assert!(field(&out, "final tau").contains("(70 periods completed)"));
}

#[test]
fn unknown_name_lists_close_matches_and_exits_2() {
    let (code, out, err) = run(&["single", "--set", "Omgea=2"]);
    assert_eq!(code, 2);
    assert!(out.is_empty());
    assert!(err.contains("Omgea") && err.contains("did you mean Omega"), "{err}");
}

#[test]
fn bad_values_exit_2_with_the_allowed_range() {
    for (arg, expect) in [
        ("D=2.5", "D = 2.5: must lie in (1, 2)"),
        ("Omega=0", "Omega = 0: must be > 0"),
        ("steps_per_period=100", "multiple of 2·N_w"),
        ("steps_per_period=255", "even whole number"),
        ("z_p=30.5", "whole number"),
        ("mu=nan", "finite"),
        ("Omega", "expected NAME=VALUE"),
        ("Omega=fast", "not a number"),
        ("N_f=40", "N_f = 40: too high"),
        ("discard_rounds=150", "must be < rounds"),
    ] {
        let (code, _, err) = run(&["single", "--set", arg]);
        assert_eq!(code, 2, "--set {arg}: {err}");
        assert!(err.contains(expect), "--set {arg}: {err}");
    }
    let (code, _, err) = run(&["single", "--lyapunov-spectrum", "19", "--system", "II"]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn list_shows_every_name() {
    let (code, out, _) = run(&["single", "--list"]);
    assert_eq!(code, 0);
    for name in gearsweep::model::Params::NAMES.iter().chain(gearsweep::model::RunSettings::NAMES) {
        assert!(out.lines().any(|l| l.trim_start().starts_with(&format!("{name} "))), "{name} missing");
    }
}
