//! Every bad input a user can give a sweep (issue 6): exit code 2, one message that names
//! the file, the key and the value and says what is allowed, and nothing written.
//! docs/RELIABILITY.md lists these cases with the messages users see.

use crate::common::tmp;

use std::path::{Path, PathBuf};

/// Exit code and stderr.
fn run(args: &[&str]) -> (i32, String) {
    let (c, _, e) = crate::common::run(args);
    (c, e)
}

const HEAD: &str = "name = \"bad\"\nsystem = \"II\"\n";

/// (case, spec text after the head, expected message parts)
const CASES: &[(&str, &str, &[&str])] = &[
    ("malformed TOML", "[grid\n", &["malformed TOML"]),
    ("unknown top-level key", "grdi = 1\n", &["unknown key grdi", "did you mean grid"]),
    ("unknown [params] key", "[params]\nOmgea = 1.0\n", &["[params] Omgea", "did you mean Omega"]),
    ("unknown [run] key", "[run]\nround = 10\n", &["[run] round", "did you mean rounds"]),
    ("unknown [grid] key", "[grid]\nmu_n = [0.1]\n", &["[grid] mu_n", "did you mean mu_m"]),
    (
        "unknown [outputs] key",
        "[outputs]\nlyapunov_spectra = 2\n",
        &["[outputs] lyapunov_spectra", "did you mean lyapunov_spectrum"],
    ),
    ("wrong type (string for a number)", "[params]\nOmega = \"fast\"\n", &["[params] Omega = \"fast\"", "must be a number"]),
    ("wrong type (number for a bool)", "[outputs]\npoincare = 1\n", &["[outputs] poincare = 1", "true or false"]),
    ("wrong type (fraction for an integer)", "[run]\nrounds = 10.5\n", &["rounds = 10.5", "whole number"]),
    ("system not I/II/III", "", &["system = \"IV\"", "allowed: \"I\", \"II\", \"III\""]),
    ("D outside (1, 2)", "[params]\nD = 2.0\n", &["D = 2", "(1, 2)"]),
    ("D outside (1, 2) on an axis", "[grid]\nD = [1.5, 1.0]\n", &["[grid] D", "D = 1", "(1, 2)"]),
    ("Omega <= 0", "[grid]\nOmega = [1.0, 0.0]\n", &["Omega = 0", "> 0"]),
    ("negative damping ratio", "[params]\nzeta_h = -0.01\n", &["zeta_h = -0.01", ">= 0"]),
    ("negative mass", "[params]\nm1 = -1.0\n", &["m1 = -1", "> 0"]),
    ("negative stiffness", "[params]\nk_hm = -2.4e8\n", &["k_hm = -240000000", "> 0"]),
    ("negative clearance", "[params]\nc_b = -5e-5\n", &["c_b = -0.00005", "> 0"]),
    ("negative viscosity", "[params]\nmu_oil = -0.04\n", &["mu_oil = -0.04", ">= 0"]),
    ("mu outside [0, 1)", "[params]\nmu = 1.0\n", &["mu = 1", "[0, 1)"]),
    ("mu_m outside [0, 1)", "[grid]\nmu_m = [-0.1]\n", &["mu_m = -0.1", "[0, 1)"]),
    ("steps_per_period odd", "[run]\nsteps_per_period = 255\n", &["steps_per_period = 255", "even"]),
    ("steps_per_period under 16", "[run]\nsteps_per_period = 8\nN_w = 4\n", &["steps_per_period = 8", ">= 16"]),
    (
        "steps_per_period not a multiple of 2·N_w",
        "[run]\nsteps_per_period = 200\n",
        &["steps_per_period = 200", "multiple of 2·N_w"],
    ),
    ("N_f too high for the step", "[params]\nN_f = 14\n", &["N_f = 14", "8 steps"]),
    ("b_c <= 0", "[params]\nb_c = 0.0\n", &["b_c = 0", "> 0"]),
    ("face <= 0", "[params]\nface = -0.02\n", &["face = -0.02", "> 0"]),
    ("module <= 0", "[params]\nmodule = 0.0\n", &["module = 0", "> 0"]),
    ("NaN", "[params]\nkappa = nan\n", &["kappa = NaN", "finite"]),
    ("infinite", "[grid]\nOmega = [inf]\n", &["Omega = inf", "finite"]),
    ("empty axis", "[grid]\nOmega = []\n", &["[grid] Omega", "empty axis"]),
    (
        "step of the wrong sign",
        "[grid]\nOmega = { from = 1.0, to = 2.0, step = -0.1 }\n",
        &["Omega.step = -0.1", "non-zero and point from 1 to 2"],
    ),
    ("step zero", "[grid]\nOmega = { from = 1.0, to = 2.0, step = 0 }\n", &["Omega.step = 0", "non-zero"]),
    (
        "zip axes of unequal length",
        "[grid.zip]\nD = [1.4, 1.5]\nmu_m = [0.1]\n",
        &["[grid.zip]", "equal lengths", "D has 2", "mu_m has 1"],
    ),
    ("axis also in [params]", "[params]\nD = 1.5\n[grid]\nD = [1.4]\n", &["D is both fixed in [params] and swept"]),
    (
        "more than 10^7 jobs",
        "[grid]\nOmega = { from = 0.5, to = 4.0, n = 10000 }\nD = { from = 1.1, to = 1.9, n = 10000 }\n",
        &["10^7", "--force"],
    ),
    ("discard_rounds >= rounds", "[run]\nrounds = 10\ndiscard_rounds = 10\n", &["discard_rounds = 10", "< rounds"]),
    ("lyapunov_spectrum over 18", "[outputs]\nlyapunov_spectrum = 19\n", &["lyapunov_spectrum = 19", "[0, 18]"]),
];

#[test]
fn every_bad_spec_exits_2_names_file_key_value_and_writes_nothing() {
    let d = tmp("specs");
    let out = d.join("results");
    for (case, body, expect) in CASES {
        let text = if *case == "system not I/II/III" {
            "name = \"bad\"\nsystem = \"IV\"\n".to_string()
        } else {
            format!("{HEAD}{body}")
        };
        let spec = d.join("bad.toml");
        std::fs::write(&spec, &text).unwrap();
        let (code, err) = run(&["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
        assert_eq!(code, 2, "{case}: exit {code}: {err}");
        assert!(err.contains("bad.toml"), "{case}: the message names the file: {err}");
        for e in *expect {
            assert!(err.contains(e), "{case}: expected {e:?} in: {err}");
        }
        assert_eq!(err.trim().lines().count(), 1, "{case}: one message: {err}");
        assert!(!out.exists(), "{case}: wrote {}", out.display());
        // `plan` refuses the same spec the same way.
        let (code, _) = run(&["plan", spec.to_str().unwrap()]);
        assert_eq!(code, 2, "{case}: plan");
    }
}

fn good_spec(d: &Path) -> PathBuf {
    let p = d.join("good.toml");
    std::fs::write(&p, format!("{HEAD}[run]\nsample_period = 20\ntransient = 2\nrecord = 3\n[grid]\nOmega = [1.0, 2.0]\n"))
        .unwrap();
    p
}

#[test]
fn missing_or_unreadable_spec_files() {
    let d = tmp("files");
    let (code, err) = run(&["run", d.join("nope.toml").to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 2);
    assert!(err.contains("nope.toml") && err.contains("cannot read the spec file"), "{err}");
    let (code, err) = run(&["run", d.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("cannot read the spec file"), "{err}");
}

#[test]
fn bad_flags() {
    let d = tmp("flags");
    let spec = good_spec(&d);
    let out = d.join("out");
    for (args, expect) in [
        (vec!["--shard", "3/3"], "--shard \"3/3\": expected K/N with 0 <= K < N"),
        (vec!["--shard", "1/0"], "expected K/N"),
        (vec!["--shard", "two"], "expected K/N"),
        (vec!["--threads", "0"], "--threads 0"),
    ] {
        let mut a = vec!["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
        a.extend(args.iter().copied());
        let (code, err) = run(&a);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: {err}");
        assert!(!out.exists());
    }
}

#[test]
fn output_directory_of_another_spec_or_unwritable() {
    let d = tmp("outdir");
    let spec = good_spec(&d);
    let out = d.join("out");
    let (code, err) = run(&["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let before = std::fs::read(out.join("runs.parquet")).unwrap();
    let other = d.join("other.toml");
    std::fs::write(&other, format!("{HEAD}[run]\nsample_period = 20\ntransient = 2\nrecord = 3\n[grid]\nOmega = [3.0]\n"))
        .unwrap();
    let (code, err) = run(&["run", other.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 2);
    assert!(err.contains("already holds a run") && err.contains("--force"), "{err}");
    let (code, err) = run(&["run", other.to_str().unwrap(), "--out", out.to_str().unwrap(), "--resume", "--quiet"]);
    assert_eq!(code, 2);
    assert!(err.contains("different spec"), "{err}");
    assert_eq!(std::fs::read(out.join("runs.parquet")).unwrap(), before, "untouched");
    assert!(!out.join(".lock").exists() && !out.join(".parts").exists());
    // --force replaces it.
    let (code, err) = run(&["run", other.to_str().unwrap(), "--out", out.to_str().unwrap(), "--force", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    // A path under a regular file cannot be created.
    let file = d.join("plain-file");
    std::fs::write(&file, "x").unwrap();
    let bad = file.join("out");
    let (code, err) = run(&["run", spec.to_str().unwrap(), "--out", bad.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("cannot create the output directory"), "{err}");
}

#[test]
fn a_non_empty_directory_that_is_not_a_run_is_refused() {
    let d = tmp("nonempty");
    let spec = good_spec(&d);
    let out = d.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let (code, err) = run(&["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("exists and is not empty"), "{err}");
    let left: Vec<_> = std::fs::read_dir(&out).unwrap().flatten().map(|e| e.file_name()).collect();
    assert_eq!(left, vec![std::ffi::OsString::from("notes.txt")], "untouched");
}
