//! Issue 16, parameter profiles: `profile = "NAME"` in a spec (or `--profile NAME`)
//! applies `profiles/NAME.toml` after MODEL.md's defaults and before `[params]` and
//! `[grid]`; the resolved values are appended to the stored spec text, so the hash moves
//! with them, `--resume` refuses a changed profile and `verify` needs no profile file.

use crate::common::{run, tmp};
use gearsweep::model::Params;
use gearsweep::spec::Spec;
use std::path::{Path, PathBuf};

const PROFILE: &str = "description = \"a test profile\"\n[params]\nkappa = 0.3 # a comment\nc_b = 4e-5\nN_f = 6\nmu_m = 0.02\n";

/// A tree `d/sweeps/profiles/test.toml` and `d/sweeps/study/NAME.toml`.
fn tree(name: &str, spec_body: &str) -> (PathBuf, PathBuf) {
    let d = tmp(name);
    std::fs::create_dir_all(d.join("sweeps/profiles")).unwrap();
    std::fs::create_dir_all(d.join("sweeps/study")).unwrap();
    std::fs::write(d.join("sweeps/profiles/test.toml"), PROFILE).unwrap();
    let spec = d.join("sweeps/study/s.toml");
    std::fs::write(&spec, spec_body).unwrap();
    (d, spec)
}

const BODY: &str = "name = \"s\"\nsystem = \"I\"\n[params]\nmu_m = 0.05\n[run]\nsample_period = 40\n[grid]\nN_f = [4, 5]\n[outputs]\ntables = true\n";

#[test]
fn a_profile_sits_between_the_defaults_and_the_spec() {
    let (_d, spec) = tree("profile-order", &format!("profile = \"test\"\n{BODY}"));
    let s = Spec::load(&spec).unwrap();
    let def = Params::default();
    assert_eq!(s.params.kappa, 0.3, "the profile sets what the spec leaves");
    assert_eq!(s.params.c_b, 4e-5);
    assert_eq!(s.params.mu_m, 0.05, "[params] overrides the profile");
    assert_eq!(s.params.mu, def.mu, "the rest keeps MODEL.md's defaults");
    let p = s.profile.as_ref().unwrap();
    assert_eq!(p.name, "test");
    assert_eq!(p.values, vec![("kappa".into(), 0.3), ("c_b".into(), 4e-5), ("N_f".into(), 6.0), ("mu_m".into(), 0.02)]);
    // the grid overrides the profile too: every job carries its axis value
    let plan = gearsweep::sweep::plan::Plan::new(s.clone(), false).unwrap();
    assert_eq!((plan.job(0).params.N_f, plan.job(1).params.N_f), (4, 5));
    assert_eq!(plan.job(1).params.kappa, 0.3);

    // The stored text holds the values: it parses to the same spec with no profile file.
    assert!(s.text.contains("[profile_values]") && s.text.starts_with("profile = \"test\""));
    let again = Spec::parse(Path::new("elsewhere/manifest.json"), &s.text).unwrap();
    assert_eq!((again.hash.as_str(), again.params.kappa, again.params.c_b), (s.hash.as_str(), 0.3, 4e-5));

    // --profile is the same as naming it in the spec, byte for byte
    let plain = spec.with_file_name("plain.toml");
    std::fs::write(&plain, BODY).unwrap();
    let by_flag = Spec::load_with_profile(&plain, Some("test")).unwrap();
    assert_eq!(by_flag.hash, s.hash);
    assert_eq!(by_flag.text, s.text);
    let none = Spec::load(&plain).unwrap();
    assert_ne!(none.hash, s.hash, "the profile is part of the spec hash");
    assert_eq!(none.text, BODY, "a spec without a profile keeps its text verbatim");
    assert!(none.profile.is_none());

    // editing the profile file changes the hash (the block names its SHA-256)
    let prof = spec.parent().unwrap().parent().unwrap().join("profiles/test.toml");
    std::fs::write(&prof, PROFILE.replace("0.3 # a comment", "0.31")).unwrap();
    let edited = Spec::load(&spec).unwrap();
    assert_eq!(edited.params.kappa, 0.31);
    assert_ne!(edited.hash, s.hash);
}

#[test]
fn profile_mistakes_exit_2_with_the_reason() {
    let (d, spec) = tree("profile-errors", BODY);
    let sp = spec.to_str().unwrap();
    let write = |name: &str, body: &str| {
        let p = d.join("sweeps/study").join(format!("{name}.toml"));
        std::fs::write(&p, body).unwrap();
        p.to_str().unwrap().to_string()
    };
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["plan".into(), sp.into(), "--profile".into(), "nope".into()], "no profiles/nope.toml"),
        (vec!["plan".into(), sp.into(), "--profile".into(), "nope".into()], "profiles there: test"),
        (vec!["plan".into(), sp.into(), "--profile".into(), "../test".into()], "not a path"),
        (
            vec!["plan".into(), write("twice", &format!("profile = \"test\"\n{BODY}")), "--profile".into(), "test".into()],
            "names its own profile",
        ),
        (vec!["plan".into(), write("num", &format!("profile = 3\n{BODY}"))], "must be a profile name"),
        (vec!["plan".into(), write("bare", &format!("{BODY}[profile_values]\nkappa = 0.3\n"))], "without profile"),
        (vec!["single".into(), "--profile".into(), "nope".into()], "no profiles/nope.toml"),
    ];
    for (args, want) in cases {
        let a: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
        let (c, out, e) = run(&a);
        assert_eq!(c, 2, "{a:?}: {out}{e}");
        assert!(e.contains(want), "{a:?}: {e:?} lacks {want:?}");
    }
    // a bad profile file: an unknown parameter, a bad value, an unknown key
    for (body, want) in [
        ("[params]\nkapa = 0.3\n", "unknown key [params] kapa"),
        ("[params]\nkappa = 1.5\n", "kappa"),
        ("[params]\nN_f = 2.5\n", "N_f"),
        ("name = \"x\"\n[params]\nkappa = 0.3\n", "unknown key name"),
        ("description = \"no params\"\n", "missing [params]"),
    ] {
        std::fs::write(d.join("sweeps/profiles/bad.toml"), body).unwrap();
        let (c, _, e) = run(&["plan", sp, "--profile", "bad"]);
        assert_eq!(c, 2, "{body}: {e}");
        assert!(e.contains("bad.toml") && e.contains(want), "{body}: {e:?} lacks {want:?}");
    }
}

#[test]
fn a_profiled_run_verifies_without_its_profile_and_refuses_a_changed_one() {
    let (d, spec) = tree("profile-run", BODY);
    let sp = spec.to_str().unwrap();
    let out = d.join("out");
    let o = out.to_str().unwrap();
    let (c, _, e) = run(&["run", sp, "--profile", "test", "--out", o, "--quiet", "--threads", "1"]);
    assert_eq!(c, 0, "{e}");
    let runs = gearsweep::store::read_parquet(&out.join("runs.parquet")).unwrap().0;
    let kappa = runs.column_by_name("kappa").unwrap().as_any().downcast_ref::<arrow_array::Float64Array>().unwrap();
    assert!(kappa.values().iter().all(|&k| k == 0.3), "every job ran under the profile");
    let (c, i, e) = run(&["inspect", o]);
    assert_eq!(c, 0, "{e}");
    assert!(i.contains("profile   test (kappa = 0.3, c_b = 0.00004, N_f = 6, mu_m = 0.02)"), "{i}");
    // a resume under an edited profile is refused: the hash moved
    let prof = d.join("sweeps/profiles/test.toml");
    std::fs::write(&prof, PROFILE.replace("c_b = 4e-5", "c_b = 4.5e-5")).unwrap();
    let (c, _, e) = run(&["run", sp, "--profile", "test", "--out", o, "--resume", "--quiet"]);
    assert_eq!(c, 2, "{e}");
    // verify re-runs from the stored text: no profile file needed
    std::fs::remove_file(&prof).unwrap();
    let (c, v, e) = run(&["verify", o, "--all"]);
    assert_eq!(c, 0, "{v}{e}");
    assert!(v.contains("identical bit for bit"), "{v}");
    // `single --profile` reads the same values (found from the current directory)
    std::fs::write(&prof, PROFILE).unwrap();
    let s = crate::common::bin()
        .current_dir(&d)
        .args(["single", "--profile", "test", "--set", "sample_period=10", "--no-lyapunov"])
        .output()
        .unwrap();
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
}
