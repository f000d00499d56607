//! Sweeps end to end (issue 4): spec expansion, the binary's run/plan/inspect/merge,
//! Parquet read back, determinism across threads and shards, resume after kill -9.

use crate::common::result_tables;
use crate::common::{bin, run, tmp};
use gearsweep::spec::Spec;
use gearsweep::store::read_parquet;
use gearsweep::sweep::plan::Plan;
use std::path::{Path, PathBuf};
use std::process::Command;

const SMALL: &str = r#"
name = "small"
system = "II"
[run]
sample_period = 60
transient = 5
record = 10
[grid]
Omega = { from = 1.0, to = 3.0, n = 5 }
D = [1.43, 1.6]
[outputs]
spectrum = true
trajectory = 8
"#;

fn write_spec(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("spec.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn spec_expansion_products_zip_and_zeta() {
    let text = r#"
name = "x"
system = "III"
[grid]
Omega = [1.0, 2.0, 3.0]
zeta = [0.01, 0.05]
[grid.zip]
D = [1.43, 1.5, 1.6, 1.7]
mu_m = { from = 0.02, to = 0.08, step = 0.02 }
"#;
    let spec = Spec::parse(Path::new("x.toml"), text).unwrap();
    let plan = Plan::new(spec, false).unwrap();
    assert_eq!(plan.count, 3 * 2 * 4);
    // First axis slowest; zip axes advance together.
    let p = plan.params(0);
    assert_eq!((p.Omega, p.zeta_h, p.D, p.mu_m), (1.0, 0.01, 1.43, 0.02));
    let p = plan.params(5);
    assert_eq!((p.Omega, p.zeta_g, p.D, p.mu_m), (1.0, 0.05, 1.5, 0.04));
    let p = plan.params(23);
    assert_eq!((p.Omega, p.zeta_1, p.zeta_2, p.zeta_p, p.zeta_h, p.D, p.mu_m), (3.0, 0.05, 0.05, 0.05, 0.05, 1.7, 0.08));
    // Ids are stable: a second expansion gives the same parameters for every id.
    let again = Plan::new(Spec::parse(Path::new("x.toml"), text).unwrap(), false).unwrap();
    for id in 0..plan.count {
        assert_eq!(plan.params(id), again.params(id));
    }
}

#[test]
fn large_plan_expands_quickly_and_counts() {
    let text = "name = \"big\"\nsystem = \"I\"\n[grid]\nOmega = { from = 0.5, to = 4.0, n = 1000 }\nD = { from = 1.3, to = 1.7, n = 100 }\n";
    let plan = Plan::new(Spec::parse(Path::new("big.toml"), text).unwrap(), false).unwrap();
    assert_eq!(plan.count, 100_000);
    let p = plan.params(99_999);
    assert_eq!((p.Omega, p.D), (4.0, 1.7));
}

#[test]
fn run_writes_every_table_with_metadata_and_identical_across_threads() {
    let d = tmp("threads");
    let spec = write_spec(&d, SMALL);
    let (a, b) = (d.join("a"), d.join("b"));
    let (c1, _, e1) = run(&["run", spec.to_str().unwrap(), "--out", a.to_str().unwrap(), "--threads", "1", "--quiet"]);
    assert_eq!(c1, 0, "{e1}");
    let (c2, out, e2) = run(&["run", spec.to_str().unwrap(), "--out", b.to_str().unwrap(), "--threads", "2", "--quiet"]);
    assert_eq!(c2, 0, "{e2}");
    assert!(out.contains("10 jobs") && out.contains("ok 10"), "{out}");
    let (ta, tb) = (result_tables(&a), result_tables(&b));
    let names: Vec<&str> = ta.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["runs", "poincare", "spectrum", "tables", "trajectory", "bifurcations"]);
    assert_eq!(ta, tb, "tables differ between 1 and 2 threads");
    let (runs, meta) = read_parquet(&a.join("runs.parquet")).unwrap();
    assert_eq!(runs.num_rows(), 10);
    for k in ["engine_version", "git_commit", "spec_toml", "spec_hash", "model_version"] {
        assert!(meta.iter().any(|(n, v)| n == k && !v.is_empty()), "metadata {k} missing");
    }
    assert!(meta.iter().any(|(n, v)| n == "spec_toml" && v == SMALL));
    for col in [
        "job_id",
        "Omega",
        "D",
        "mu_m",
        "N_initial",
        "system",
        "status",
        "stop_tau",
        "top_lyapunov",
        "lyapunov_spectrum",
        "rms_xh",
        "std_xh",
        "mean_xh",
        "rms_x1",
        "rms_yg",
        "mean_force_N",
        "max_force_N",
        "min_force_N",
        "flash_max_K",
        "flash_mean_K",
        "flash_at_mean_force_K",
        "wear_initial_max_um",
        "wear_initial_mean_um",
        "wear_dynamic_max_um",
        "max_eccentricity",
        "max_h_rho",
        "step_warning",
        "elapsed_s",
    ] {
        assert!(runs.schema().index_of(col).is_ok(), "runs lacks {col}");
    }
    let (p, _) = read_parquet(&a.join("poincare.parquet")).unwrap();
    assert_eq!(p.num_rows(), 10 * 10);
    for col in ["job_id", "k", "tau", "x1", "xh", "dx1", "dxh"] {
        assert!(p.schema().index_of(col).is_ok(), "poincare lacks {col}");
    }
    let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(a.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["status_counts"]["ok"], 10);
    assert_eq!(m["threads"], 1);
    assert!(!a.join(".parts").exists());
    // inspect and plan
    let (c, out, _) = run(&["inspect", a.to_str().unwrap()]);
    assert_eq!(c, 0);
    assert!(out.contains("10 jobs") && out.contains("top_lyapunov"), "{out}");
    let (c, out, _) = run(&["plan", spec.to_str().unwrap()]);
    assert_eq!(c, 0);
    assert!(out.contains("jobs      10") && out.contains("Omega") && out.contains("estimate"), "{out}");
    // A second run of the same spec into its finished directory, and --resume of it, are
    // no-ops that say so (issue 11: the README's command must never block itself).
    let (c, o, e) = run(&["run", spec.to_str().unwrap(), "--out", a.to_str().unwrap(), "--quiet"]);
    assert_eq!(c, 0, "{e}");
    assert!(o.contains("already complete"), "{o}");
    let (c, _, e) = run(&["run", spec.to_str().unwrap(), "--out", a.to_str().unwrap(), "--resume", "--quiet"]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(result_tables(&a), tb);
}

#[test]
fn shards_merged_equal_the_unsharded_run() {
    let d = tmp("shards");
    let spec = write_spec(&d, SMALL);
    let s = spec.to_str().unwrap();
    let whole = d.join("whole");
    assert_eq!(run(&["run", s, "--out", whole.to_str().unwrap(), "--quiet"]).0, 0);
    let mut dirs = vec![];
    for k in 0..3 {
        let o = d.join(format!("s{k}"));
        let (c, _, e) = run(&["run", s, "--out", o.to_str().unwrap(), "--shard", &format!("{k}/3"), "--quiet"]);
        assert_eq!(c, 0, "{e}");
        dirs.push(o.to_str().unwrap().to_string());
    }
    let merged = d.join("merged");
    let mut args = vec!["merge"];
    args.extend(dirs.iter().map(|s| s.as_str()));
    args.extend(["--out", merged.to_str().unwrap()]);
    let (c, _, e) = run(&args);
    assert_eq!(c, 0, "{e}");
    assert_eq!(result_tables(&merged), result_tables(&whole));
}

#[test]
fn resume_after_kill_gives_identical_tables() {
    let d = tmp("resume");
    let text = SMALL.replace("n = 5", "n = 100").replace("sample_period = 60", "sample_period = 150");
    let spec = write_spec(&d, &text);
    let s = spec.to_str().unwrap();
    let whole = d.join("whole");
    assert_eq!(run(&["run", s, "--out", whole.to_str().unwrap(), "--quiet"]).0, 0);
    let cut = d.join("cut");
    let mut child = bin().args(["run", s, "--out", cut.to_str().unwrap(), "--quiet"]).spawn().unwrap();
    // Let it flush at least one part, then kill -9.
    let parts = cut.join(".parts");
    let t0 = std::time::Instant::now();
    while t0.elapsed().as_secs() < 60 {
        let n = std::fs::read_dir(&parts)
            .map(|r| r.flatten().filter(|e| e.file_name().to_string_lossy().ends_with("-runs.parquet")).count())
            .unwrap_or(0);
        if n >= 1 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!cut.join("manifest.json").exists(), "the run finished before it was killed; make the spec longer");
    let (c, out, e) = run(&["run", s, "--out", cut.to_str().unwrap(), "--resume", "--quiet"]);
    assert_eq!(c, 0, "{e}");
    assert!(!out.contains("0 resumed"), "{out}");
    assert_eq!(result_tables(&cut), result_tables(&whole));
}

#[test]
fn bad_specs_exit_2_and_write_nothing() {
    let d = tmp("bad");
    for (text, expect) in [
        ("name = \"x\"\nsystem = \"IV\"\n", "allowed: \"I\", \"II\", \"III\""),
        ("name = \"x\"\nsystem = \"I\"\n[grid]\nOmgea = [1.0]\n", "did you mean Omega"),
        ("name = \"x\"\nsystem = \"I\"\n[params]\nD = 2.5\n", "D = 2.5"),
        ("name = \"x\"\nsystem = \"I\"\n[grid]\nD = []\n", "empty axis"),
        ("name = \"x\"\nsystem = \"I\"\n[grid]\nD = { from = 1.4, to = 1.6, step = -0.1 }\n", "step"),
        ("name = \"x\"\nsystem = \"I\"\n[params]\nD = 1.5\n[grid]\nD = [1.4]\n", "both fixed"),
        ("name = \"x\"\nsystem = \"I\"\n[grid.zip]\nD = [1.4, 1.5]\nmu_m = [0.1]\n", "equal lengths"),
        ("name = \"x\"\nsystem = \"III\"\n[run]\ndiscard_rounds = 200\n", "must be < rounds"),
        ("name = \"x\"\nsystem = \"I\"\n[outputs]\nlyapunov_spectrum = 19\n", "lyapunov_spectrum"),
        ("name = \"x\"\nsystem = [\n", "malformed TOML"),
    ] {
        let spec = write_spec(&d, text);
        let out = d.join("out");
        let (c, _, e) = run(&["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
        assert_eq!(c, 2, "{text}: {e}");
        assert!(e.contains(expect), "{text}: {e}");
        assert!(e.contains("spec.toml"), "names the file: {e}");
        assert!(!out.exists(), "{text}: wrote {}", out.display());
    }
    let spec = write_spec(&d, SMALL);
    for args in [vec!["--shard", "3/3"], vec!["--shard", "1/0"], vec!["--shard", "x"], vec!["--threads", "0"]] {
        let out = d.join("out2");
        let mut a = vec!["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
        a.extend(args.iter().copied());
        let (c, _, e) = run(&a);
        assert_eq!(c, 2, "{args:?}: {e}");
        assert!(!out.exists());
    }
}

#[test]
fn a_panicking_job_is_a_row_and_the_sweep_goes_on() {
    let d = tmp("panic");
    let spec = write_spec(&d, SMALL);
    let out = d.join("out");
    let o = bin()
        .args(["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        .env("GEARSWEEP_TEST_PANIC_JOB", "3")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["status_counts"]["panic"], 1);
    assert_eq!(m["status_counts"]["ok"], 9);
    assert_eq!(m["panics"][0]["job_id"], 3);
}

#[test]
fn seed_from_previous_chains_are_deterministic_across_threads_and_shards() {
    let d = tmp("seed");
    let text = SMALL.replace("record = 10", "record = 10\nseed_from_previous = true");
    let spec = write_spec(&d, &text);
    let s = spec.to_str().unwrap();
    let (a, b, plain) = (d.join("a"), d.join("b"), d.join("plain"));
    assert_eq!(run(&["run", s, "--out", a.to_str().unwrap(), "--threads", "1", "--quiet"]).0, 0);
    assert_eq!(run(&["run", s, "--out", b.to_str().unwrap(), "--threads", "2", "--quiet"]).0, 0);
    assert_eq!(result_tables(&a), result_tables(&b));
    let mut dirs = vec![];
    for k in 0..2 {
        let o = d.join(format!("s{k}"));
        assert_eq!(run(&["run", s, "--out", o.to_str().unwrap(), "--shard", &format!("{k}/2"), "--quiet"]).0, 0);
        dirs.push(o.to_str().unwrap().to_string());
    }
    let merged = d.join("merged");
    let (c, _, e) = run(&["merge", &dirs[0], &dirs[1], "--out", merged.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(result_tables(&merged), result_tables(&a));
    // Seeding changes the result: the second Omega point starts from the first one's end.
    let spec2 = write_spec(&d, SMALL);
    assert_eq!(run(&["run", spec2.to_str().unwrap(), "--out", plain.to_str().unwrap(), "--quiet"]).0, 0);
    assert_ne!(result_tables(&a)[0], result_tables(&plain)[0]);
}

#[test]
fn sigint_and_sigterm_flush_and_exit_130_and_143_then_resume_completes() {
    let d = tmp("signal");
    let text = SMALL.replace("n = 5", "n = 200").replace("sample_period = 60", "sample_period = 200");
    let spec = write_spec(&d, &text);
    let s = spec.to_str().unwrap();
    let whole = d.join("whole");
    assert_eq!(run(&["run", s, "--out", whole.to_str().unwrap(), "--quiet"]).0, 0);
    for (sig, code) in [("INT", 130), ("TERM", 143)] {
        let out = d.join(format!("cut-{sig}"));
        let child = bin()
            .args(["run", s, "--out", out.to_str().unwrap(), "--quiet"])
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(700));
        let st = Command::new("kill").args([&format!("-{sig}"), &child.id().to_string()]).status().unwrap();
        assert!(st.success());
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "SIG{sig}: {err}");
        assert!(err.contains("--resume"), "SIG{sig}: no resume hint in {err}");
        assert!(!out.join("manifest.json").exists());
        let (c, _, e) = run(&["run", s, "--out", out.to_str().unwrap(), "--resume", "--quiet"]);
        assert_eq!(c, 0, "{e}");
        assert_eq!(result_tables(&out), result_tables(&whole));
    }
}

/// Axes run in the order the file writes them, the first slowest (not alphabetically:
/// `zeta` sorts after `Omega`).
#[test]
fn axes_run_in_file_order() {
    let text = "name = \"x\"\nsystem = \"II\"\n[grid]\nzeta = [0.01, 0.05]\nOmega = [1.0, 2.0, 3.0]\n";
    let plan = Plan::new(Spec::parse(Path::new("x.toml"), text).unwrap(), false).unwrap();
    let p: Vec<(f64, f64)> = (0..6).map(|i| (plan.params(i).zeta_h, plan.params(i).Omega)).collect();
    assert_eq!(p, [(0.01, 1.0), (0.01, 2.0), (0.01, 3.0), (0.05, 1.0), (0.05, 2.0), (0.05, 3.0)]);
    assert_eq!(plan.spec.axes[0].label, "zeta");
}

/// A directory written before the plan order was part of the spec hash (axes then
/// alphabetical) is refused by --resume and merge, finished or interrupted, with a
/// message saying why; --force starts it over.
#[test]
fn directories_of_the_old_plan_order_are_refused() {
    use sha2::{Digest, Sha256};
    let dir = tmp("old-order");
    let spec = write_spec(&dir, SMALL);
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let (code, _, err) = run(&["run", spec.to_str().unwrap(), "--out", o, "--quiet"]);
    assert_eq!(code, 0, "{err}");
    // Make it look finished by the old engine: the hash of the text alone.
    let text = std::fs::read_to_string(&spec).unwrap();
    let old: String = Sha256::digest(text.as_bytes()).iter().map(|b| format!("{b:02x}")).collect();
    let mp = out.join("manifest.json");
    let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&mp).unwrap()).unwrap();
    m["spec_hash"] = serde_json::Value::String(old);
    std::fs::write(&mp, serde_json::to_string(&m).unwrap()).unwrap();
    for args in [vec!["--resume"], vec![]] {
        let mut a = vec!["run", spec.to_str().unwrap(), "--out", o, "--quiet"];
        a.extend(args);
        let (code, _, err) = run(&a);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("alphabetical order") && err.contains("--force"), "{err}");
    }
    let (code, _, err) = run(&["merge", o, "--out", dir.join("merged").to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("alphabetical order"), "{err}");
    assert!(!dir.join("merged").exists());
    // Interrupted by the old engine: parts with a spec.toml but no spec_hash file.
    let (code, _, err) = run(&["run", spec.to_str().unwrap(), "--out", o, "--quiet", "--force"]);
    assert_eq!(code, 0, "{err}");
    std::fs::create_dir_all(out.join(".parts")).unwrap();
    std::fs::write(out.join(".parts/spec.toml"), &text).unwrap();
    std::fs::remove_file(&mp).unwrap();
    let (code, _, err) = run(&["run", spec.to_str().unwrap(), "--out", o, "--quiet", "--resume"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("alphabetical order"), "{err}");
}

/// Issue 40: a run large enough for `plan`'s probe to cost at most 1 % of it calibrates
/// at its start, prints the estimate of the jobs it ran against the time they took, and
/// stores it in the manifest beside `wall_time_s`; a run as small as the probe does not.
#[test]
fn a_run_stores_plans_estimate_beside_its_wall_time_issue_40() {
    let d = tmp("run-estimate");
    std::fs::create_dir_all(&d).unwrap();
    // 200 jobs of 30 periods on the scalar path: 6000 job-periods, 100 × the probe's
    // 2 × 3 × 10 (sample_period 10 is the probe's length)
    let spec = d.join("many.toml");
    std::fs::write(
        &spec,
        "name = \"many\"\nsystem = \"II\"\n[run]\nsample_period = 10\ntransient = 10\nrecord = 10\n[grid]\nOmega = { from = 1.0, to = 3.0, n = 200 }\n",
    )
    .unwrap();
    let out = d.join("many");
    let (c, so, e) =
        run(&["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--lanes", "1", "--threads", "1", "--quiet"]);
    assert_eq!(c, 0, "{e}");
    let line = so.lines().find(|l| l.starts_with("estimate")).unwrap_or_else(|| panic!("{so}"));
    assert!(line.contains("for these 200 jobs (gearsweep plan's calibration at the start); took "), "{line}");
    let m = crate::verify::manifest(&out);
    let est = &m["estimate"];
    let (per_job, seconds) = (est["per_job_s"].as_f64().unwrap(), est["seconds"].as_f64().unwrap());
    assert_eq!((est["jobs"].as_u64(), est["threads_used"].as_u64()), (Some(200), Some(1)), "{est}");
    assert!(per_job > 0.0 && (seconds - per_job * 200.0).abs() <= 1e-12 * seconds, "{est}");
    assert!(
        est["calibration"].as_str().unwrap().contains("probes of 10 plain and 10 recorded periods of job 0 on 1 (scalar)"),
        "{est}"
    );
    let ratio: f64 = line.rsplit("took ").next().unwrap().trim_end_matches("× that").parse().unwrap();
    let wall = m["wall_time_s"].as_f64().unwrap();
    assert!((ratio - wall / seconds).abs() <= 0.006 * ratio.max(1.0), "{ratio} against {wall} / {seconds}");
    // the same spec with 100 jobs: the probe would be 2 % of it
    std::fs::write(&spec, std::fs::read_to_string(&spec).unwrap().replace("n = 200", "n = 100")).unwrap();
    let small = d.join("fewer");
    let (c, so, e) = run(&["run", spec.to_str().unwrap(), "--out", small.to_str().unwrap(), "--lanes", "1", "--quiet"]);
    assert_eq!(c, 0, "{e}");
    assert!(!so.lines().any(|l| l.starts_with("estimate")), "{so}");
    assert!(crate::verify::manifest(&small).get("estimate").is_none());
}

/// Issue 40: `plan`'s estimate is its parts: the plain periods (System I's
/// `sample_period` and the transient) at the measured plain rate and the recorded ones at
/// the recorded rate (the Lyapunov tangents), as printed; and a seeded
/// spec of one chain is estimated on the one thread a chain uses.
#[test]
fn plan_estimates_a_job_from_its_plain_and_recorded_periods_issue_40() {
    let d = tmp("plan-estimate");
    std::fs::create_dir_all(&d).unwrap();
    let spec = d.join("small.toml");
    std::fs::write(&spec, SMALL).unwrap();
    let (c, out, e) = run(&["plan", spec.to_str().unwrap(), "--threads", "2"]);
    assert_eq!(c, 0, "{e}");
    let line = out.lines().find(|l| l.starts_with("estimate")).unwrap_or_else(|| panic!("{out}"));
    let num = |before: &str| -> f64 {
        let head = &line[..line.find(before).unwrap_or_else(|| panic!("{before} in {line}"))];
        head.split_whitespace().last().unwrap().parse().unwrap()
    };
    let (per_job, plain, recorded) = (num(" s per job"), num(" µs a period"), num(" recorded"));
    assert!(plain >= 0.0 && recorded >= plain, "{line}");
    // SMALL: sample_period 60 + transient 5 plain, record 10 recorded
    let parts = (60.0 + 5.0) * plain * 1e-6 + 10.0 * recorded * 1e-6;
    assert!((per_job - parts).abs() <= 0.006 + 0.01 * parts, "{per_job} against {parts}: {line}");
    assert!(line.contains("best of 3 calibrations of 60 periods"), "{line}");
    assert!(!line.contains("used: one per chain"), "5 jobs use both threads: {line}");
    let chained = d.join("chain.toml");
    let one_chain = SMALL.replace("[grid]", "seed_from_previous = true\n[grid]").replace("D = [1.43, 1.6]\n", "");
    std::fs::write(&chained, one_chain).unwrap();
    let (c, out, e) = run(&["plan", chained.to_str().unwrap(), "--threads", "2"]);
    assert_eq!(c, 0, "{e}");
    assert!(out.contains("on 2 threads (1 used: one per chain)"), "{out}");
}
