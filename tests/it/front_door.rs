//! Issue 11: a fresh clone must just work, and the defects an adversarial pass found.
//! Each test is named after what it guards; docs/RELIABILITY.md lists the messages.

use crate::common::{bin, result_tables, run, tmp};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

const QUICK: &str = "[run]\nsample_period = 20\ntransient = 2\nrecord = 3\n";

fn spec(dir: &Path, file: &str, text: &str) -> PathBuf {
    let p = dir.join(file);
    std::fs::write(&p, text).unwrap();
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// An Ω × ζ grid of short System II jobs, run into `dir/out`.
fn omega_zeta(d: &Path) -> PathBuf {
    let sp = spec(
        d,
        "oz.toml",
        &format!("name = \"oz\"\nsystem = \"II\"\n{QUICK}[grid]\nOmega = [1.0, 2.0, 3.0]\nzeta = [0.01, 0.05]\n"),
    );
    let out = d.join("out");
    let (c, _, e) = run(&["run", s(&sp), "--out", s(&out), "--quiet"]);
    assert_eq!(c, 0, "{e}");
    out
}

fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|r| r.flatten().map(|e| e.file_name().to_string_lossy().to_string()).collect())
        .unwrap_or_default();
    v.sort();
    v
}

// ---- the newcomer path ----

#[test]
fn nothing_under_results_but_its_readme_is_committed() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let o = std::process::Command::new("git").args(["ls-files", "results"]).current_dir(root).output();
    let Ok(o) = o else {
        eprintln!("skipped: git is not installed");
        return;
    };
    if !o.status.success() {
        eprintln!("skipped: not a git checkout");
        return;
    }
    assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), "results/README.md");
}

#[test]
fn run_prints_the_plot_command_of_the_main_figure_and_a_rerun_is_not_blocked() {
    let d = tmp("fd-hint");
    let out = omega_zeta(&d);
    let sp = d.join("oz.toml");
    // The same command again: already complete, exit 0, the same hint.
    let (c, o, e) = run(&["run", s(&sp), "--out", s(&out)]);
    assert_eq!(c, 0, "{e}");
    assert!(o.contains("already complete"), "{o}");
    let line = o.lines().find(|l| l.starts_with("draw it: ")).unwrap_or_else(|| panic!("no plot hint: {o}"));
    let cmd = line.trim_start_matches("draw it: ");
    assert!(cmd.starts_with("gearsweep plot ") && cmd.contains("--kind bifurcation"), "{cmd}");
    // The printed command works as printed.
    let args: Vec<&str> = cmd.split_whitespace().skip(1).collect();
    let (c, _, e) = run(&args);
    assert_eq!(c, 0, "{cmd}: {e}");
    assert!(out.join("plots/bifurcation.png").exists());
}

// ---- plot --select ----

#[test]
fn plot_select_on_runs_columns_applies_to_lines_and_table() {
    let d = tmp("fd-select");
    let out = omega_zeta(&d);
    let (c, md, e) = run(&["plot", s(&out), "--kind", "table", "--y", "rms_xh", "--select", "Omega=2"]);
    assert_eq!(c, 0, "{e}");
    // x is now ζ (the axis that still varies): a header, a rule and two rows
    let rows: Vec<&str> = md.lines().filter(|l| l.starts_with('|')).collect();
    assert_eq!(rows.len(), 4, "{md}");
    assert!(rows[0].starts_with("| zeta"), "{md}");
    let (c, md, e) = run(&["plot", s(&out), "--kind", "table", "--y", "rms_xh", "--select", "Omega=2", "--select", "zeta=0.05"]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(md.lines().filter(|l| l.starts_with('|')).count(), 3, "{md}");
    let svg = d.join("l.svg");
    let (c, _, e) = run(&["plot", s(&out), "--kind", "lines", "--y", "rms_xh", "--select", "Omega=2", "--out", s(&svg)]);
    assert_eq!(c, 0, "{e}");
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("ζ"), "x axis is ζ once Ω is fixed");
}

#[test]
fn a_selection_that_matches_nothing_exits_2_for_every_kind() {
    let d = tmp("fd-nomatch");
    let out = omega_zeta(&d);
    for kind in ["bifurcation", "poincare", "lines", "table", "wear", "mesh", "backlash"] {
        let f = d.join(format!("{kind}.{}", if kind == "table" { "md" } else { "png" }));
        let mut args = vec!["plot", s(&out), "--kind", kind, "--select", "Omega=7", "--out", s(&f)];
        if kind == "lines" || kind == "table" {
            args.extend(["--y", "rms_xh"]);
        }
        let (c, _, e) = run(&args);
        assert_eq!(c, 2, "{kind}: {e}");
        assert!(e.contains("no run matches") && e.contains("1, 2, 3"), "{kind}: {e}");
        assert!(!f.exists(), "{kind}: wrote a file");
        // a row selection that keeps no row
        if kind == "poincare" {
            let (c, _, e) = run(&["plot", s(&out), "--kind", kind, "--select", "k=50..60", "--out", s(&f)]);
            assert_eq!(c, 2, "{e}");
            assert!(e.contains("leaves no poincare rows"), "{e}");
        }
    }
}

// ---- merge ----

fn shards(d: &Path, sp: &Path, n: u64) -> Vec<PathBuf> {
    (0..n)
        .map(|k| {
            let o = d.join(format!("s{k}"));
            let (c, _, e) = run(&["run", s(sp), "--out", s(&o), "--shard", &format!("{k}/{n}"), "--quiet"]);
            assert_eq!(c, 0, "{e}");
            o
        })
        .collect()
}

#[test]
fn merge_refuses_another_specs_results_without_force_and_leaves_no_table_from_before() {
    let d = tmp("fd-merge-other");
    // spec A is System III: rounds.parquet; spec B is System II: none.
    let a = spec(&d, "a.toml", &format!("name = \"a\"\nsystem = \"III\"\n{QUICK}rounds = 4\ndiscard_rounds = 1\n[outputs]\ntrajectory = 4\n[grid]\nOmega = [1.0, 2.0]\n"));
    let b = spec(&d, "b.toml", &format!("name = \"b\"\nsystem = \"II\"\n{QUICK}[grid]\nOmega = [1.5, 2.5, 3.5]\n"));
    let target = d.join("target");
    assert_eq!(run(&["run", s(&a), "--out", s(&target), "--quiet"]).0, 0);
    assert!(target.join("rounds.parquet").exists() && target.join("trajectory.parquet").exists());
    let before = std::fs::read(target.join("runs.parquet")).unwrap();
    let sh = shards(&d, &b, 3);
    let mut args = vec!["merge"];
    args.extend(sh.iter().map(|p| s(p)));
    args.extend(["--out", s(&target)]);
    let (c, _, e) = run(&args);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("already holds a run of another spec") && e.contains("--force"), "{e}");
    assert_eq!(std::fs::read(target.join("runs.parquet")).unwrap(), before, "untouched");
    args.push("--force");
    let (c, _, e) = run(&args);
    assert_eq!(c, 0, "{e}");
    assert!(!target.join("rounds.parquet").exists(), "spec a's rounds table is left behind");
    assert!(!target.join("trajectory.parquet").exists(), "spec a's trajectory table is left behind");
    let whole = d.join("whole");
    assert_eq!(run(&["run", s(&b), "--out", s(&whole), "--quiet"]).0, 0);
    assert_eq!(result_tables(&target), result_tables(&whole));
    assert!(!target.join(".merge").exists() && !target.join(".lock").exists());
}

#[test]
fn merge_takes_the_lock_of_its_target() {
    let d = tmp("fd-merge-lock");
    let b = spec(&d, "b.toml", &format!("name = \"b\"\nsystem = \"II\"\n{QUICK}[grid]\nOmega = [1.5, 2.5]\n"));
    let sh = shards(&d, &b, 2);
    let target = d.join("target");
    std::fs::create_dir_all(&target).unwrap();
    // a live process on this host holds it: this test itself
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap();
    std::fs::write(target.join(".lock"), format!("{} {}\n", std::process::id(), host.trim())).unwrap();
    let (c, _, e) = run(&["merge", s(&sh[0]), s(&sh[1]), "--out", s(&target)]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains(&format!("in use by process {}", std::process::id())), "{e}");
    assert_eq!(files(&target), vec![".lock"]);
}

#[test]
fn merging_an_incomplete_set_of_shards_is_refused() {
    let d = tmp("fd-merge-incomplete");
    let b =
        spec(&d, "b.toml", &format!("name = \"b\"\nsystem = \"II\"\n{QUICK}[grid]\nOmega = [1.0, 1.5, 2.0, 2.5, 3.0, 3.5]\n"));
    let sh = shards(&d, &b, 3);
    let out = d.join("merged");
    let (c, _, e) = run(&["merge", s(&sh[0]), s(&sh[2]), "--out", s(&out)]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("shards 1 of 3 are missing"), "{e}");
    assert!(!out.exists());
    let (c, _, e) = run(&["merge", s(&sh[0]), s(&sh[1]), s(&sh[1]), s(&sh[2]), "--out", s(&out)]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("both hold shard 1/3"), "{e}");
    // All three: the same tables as one run.
    let (c, _, e) = run(&["merge", s(&sh[0]), s(&sh[1]), s(&sh[2]), "--out", s(&out)]);
    assert_eq!(c, 0, "{e}");
    let whole = d.join("whole");
    assert_eq!(run(&["run", s(&b), "--out", s(&whole), "--quiet"]).0, 0);
    assert_eq!(result_tables(&out), result_tables(&whole));
    // A merge that was killed left a staging directory and temporary files: the next one
    // removes them.
    std::fs::create_dir_all(out.join(".merge")).unwrap();
    std::fs::write(out.join("runs.parquet.tmp-999999"), "x").unwrap();
    let (c, _, e) = run(&["merge", s(&sh[0]), s(&sh[1]), s(&sh[2]), "--out", s(&out)]);
    assert_eq!(c, 0, "{e}");
    assert!(!files(&out).iter().any(|f| f.contains(".tmp-") || f == ".merge"), "{:?}", files(&out));
}

#[test]
fn an_empty_shard_is_an_empty_mergeable_result() {
    let d = tmp("fd-empty-shard");
    let b = spec(&d, "b.toml", &format!("name = \"b\"\nsystem = \"II\"\n{QUICK}[grid]\nOmega = [1.5, 2.5]\n"));
    let sh = shards(&d, &b, 5);
    assert!(sh[4].join("manifest.json").exists() && !sh[4].join("runs.parquet").exists());
    let (c, o, e) = run(&["inspect", s(&sh[4])]);
    assert_eq!(c, 0, "{e}");
    assert!(o.contains("0 jobs"), "{o}");
    let out = d.join("merged");
    let mut args = vec!["merge"];
    args.extend(sh.iter().map(|p| s(p)));
    args.extend(["--out", s(&out)]);
    let (c, _, e) = run(&args);
    assert_eq!(c, 0, "{e}");
    let whole = d.join("whole");
    assert_eq!(run(&["run", s(&b), "--out", s(&whole), "--quiet"]).0, 0);
    assert_eq!(result_tables(&out), result_tables(&whole));
}

// ---- no input makes the binary panic ----

#[test]
fn no_input_makes_the_binary_panic() {
    let d = tmp("fd-panics");
    let out = d.join("out");
    for (case, body, expect) in [
        ("a fraction on an integer axis", "[grid]\nz_g = { from = 40, to = 41, n = 3 }\n", "z_g = 40.5"),
        ("N_w = 2^31", "[run]\nN_w = 2147483648\n", "steps_per_period = 256: must be a multiple of 2·N_w"),
    ] {
        let sp = spec(&d, "p.toml", &format!("name = \"p\"\nsystem = \"II\"\n{body}"));
        let (c, _, e) = run(&["run", s(&sp), "--out", s(&out), "--quiet"]);
        assert_eq!(c, 2, "{case}: {e}");
        assert!(e.contains(expect), "{case}: {e}");
        assert!(!out.exists(), "{case}");
    }
    // A short spec_hash file in .parts.
    let sp = spec(&d, "ok.toml", &format!("name = \"ok\"\nsystem = \"II\"\n{QUICK}[grid]\nOmega = [1.0]\n"));
    std::fs::create_dir_all(out.join(".parts")).unwrap();
    std::fs::write(out.join(".parts/spec.toml"), "x").unwrap();
    std::fs::write(out.join(".parts/spec_hash"), "ab").unwrap();
    let (c, _, e) = run(&["run", s(&sp), "--out", s(&out), "--resume", "--quiet"]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("is not a SHA-256 hash") && e.contains("--force"), "{e}");
    let (c, _, e) = run(&["run", s(&sp), "--out", s(&out), "--force", "--quiet"]);
    assert_eq!(c, 0, "{e}");
    // inspect into a pipe closed at once (`inspect DIR | head -0`).
    let mut child = bin().args(["inspect", s(&out)]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_ne!(o.status.code(), Some(101), "{err}");
}

// ---- bounded resources ----

#[test]
fn every_size_has_an_upper_bound_checked_before_anything_is_allocated() {
    let d = tmp("fd-bounds");
    let out = d.join("out");
    for (case, body, expect) in [
        (
            "steps_per_period = 2^32 - 2",
            "[run]\nsteps_per_period = 4294967294\n",
            "steps_per_period = 4294967294: must be at most 65536",
        ),
        ("record = 2^32 - 1", "[run]\nrecord = 4294967295\n", "record = 4294967295: must be at most 10^9"),
        ("a recording of 10^8 periods with the spectrum", "[run]\nrecord = 100000000\n[outputs]\nspectrum = true\n", "GiB"),
        (
            "10^12 jobs",
            "[grid]\nOmega = { from = 1, to = 2, n = 1000000 }\nD = { from = 1.1, to = 1.9, n = 1000000 }\n",
            "at most 10^9",
        ),
    ] {
        let sp = spec(&d, "b.toml", &format!("name = \"b\"\nsystem = \"II\"\n{body}"));
        let t = Instant::now();
        let (c, _, e) = run(&["run", s(&sp), "--out", s(&out), "--quiet", "--force"]);
        assert_eq!(c, 2, "{case}: {e}");
        assert!(e.contains(expect), "{case}: {e}");
        assert!(!out.exists(), "{case}: left {:?}", files(&out));
        assert!(t.elapsed() < Duration::from_secs(20), "{case}: refused only after {:?}", t.elapsed());
    }
    let (c, _, e) =
        run(&["single", "--system", "II", "--set", "record=100000000", "--set", "steps_per_period=65536", "--set", "N_f=2"]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("GiB"), "{e}");
}

#[test]
fn threads_above_the_cores_are_capped_with_a_warning() {
    let d = tmp("fd-threads");
    let sp = spec(&d, "t.toml", &format!("name = \"t\"\nsystem = \"II\"\n{QUICK}[grid]\nOmega = [1.0, 2.0]\n"));
    let out = d.join("out");
    let t = Instant::now();
    let (c, o, e) = run(&["run", s(&sp), "--out", s(&out), "--threads", "100000", "--quiet"]);
    assert_eq!(c, 0, "{e}");
    assert!(e.contains("warning: --threads 100000") && e.contains("using"), "{e}");
    let cores = std::thread::available_parallelism().unwrap().get();
    assert!(o.contains(&format!("on {cores} threads")), "{o}");
    assert!(t.elapsed() < Duration::from_secs(60));
}

// ---- every job's parameters are validated ----

#[test]
fn axis_combinations_and_meaningless_geometries_are_refused() {
    let d = tmp("fd-combos");
    let out = d.join("out");
    for (case, body, expect) in [
        ("a negative rolling radius (z·tan α < π)", "[params]\nz_p = 8\n", "z_p = 8: too few teeth"),
        ("too few teeth from the grid", "[grid]\nz_g = [45, 6]\n", "z_g = 6: too few teeth"),
        (
            "a combination of a fixed and a swept value",
            "[params]\nz_p = 9\nr_0 = 0.005\n[grid]\nalpha_deg = [20, 19]\n",
            "at alpha_deg = 19: z_p = 9",
        ),
        ("N_f against γ on two axes", "[grid]\nN_f = [2, 3]\ngamma = [1.5, 4.0]\n", "at N_f = 3, gamma = 4: N_f = 3"),
        ("the shaft outside the base circle", "[params]\nr_0 = 0.05\n", "r_0 = 0.05: must be smaller than both base radii"),
    ] {
        let sp = spec(&d, "c.toml", &format!("name = \"c\"\nsystem = \"II\"\n{body}"));
        let (c, _, e) = run(&["run", s(&sp), "--out", s(&out), "--quiet"]);
        assert_eq!(c, 2, "{case}: {e}");
        assert!(e.contains(expect), "{case}: {e}");
        assert!(!out.exists(), "{case}");
    }
    // A fixed value that only a swept one makes valid is accepted: z_p = 8 with α = 25°.
    let sp = spec(
        &d,
        "ok.toml",
        &format!("name = \"ok\"\nsystem = \"I\"\n{QUICK}[params]\nz_p = 8\nr_0 = 0.005\n[grid]\nalpha_deg = [25, 30]\n"),
    );
    let (c, _, e) = run(&["plan", s(&sp)]);
    assert_eq!(c, 0, "{e}");
}

// ---- corrupt or inconsistent results directories ----

/// A run of `n` short jobs stopped by the interrupt hook after `after` jobs: parts are
/// left behind, exit 130.
fn interrupted(sp: &Path, out: &Path, after: u64, extra: &[&str]) {
    let mut args = vec!["run", s(sp), "--out", s(out), "--quiet", "--threads", "1"];
    args.extend(extra);
    let o = bin().args(&args).env("GEARSWEEP_TEST_INTERRUPT_AFTER", after.to_string()).output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", String::from_utf8_lossy(&o.stderr));
}

fn many(d: &Path) -> PathBuf {
    spec(d, "m.toml", &format!("name = \"m\"\nsystem = \"II\"\n{QUICK}[grid]\nOmega = {{ from = 0.5, to = 4.0, n = 200 }}\n"))
}

#[test]
fn a_truncated_part_is_dropped_and_rerun_on_resume() {
    let d = tmp("fd-truncated");
    let sp = many(&d);
    let whole = d.join("whole");
    assert_eq!(run(&["run", s(&sp), "--out", s(&whole), "--quiet"]).0, 0);
    let out = d.join("out");
    interrupted(&sp, &out, 150, &[]);
    let part = out.join(".parts/part-000000-runs.parquet");
    let len = std::fs::metadata(&part).unwrap().len();
    let f = std::fs::OpenOptions::new().write(true).open(&part).unwrap();
    f.set_len(len / 2).unwrap();
    let (c, _, e) = run(&["run", s(&sp), "--out", s(&out), "--resume", "--quiet"]);
    assert_eq!(c, 0, "{e}");
    assert!(e.contains("unreadable part") && e.contains("dropping part 000000"), "{e}");
    assert_eq!(result_tables(&out), result_tables(&whole));
}

#[test]
fn resume_checks_the_spec_and_the_shard_of_what_it_continues() {
    let d = tmp("fd-identity");
    let sp = many(&d);
    let other = spec(
        &d,
        "o.toml",
        &format!("name = \"m\"\nsystem = \"II\"\n{QUICK}[grid]\nOmega = {{ from = 0.5, to = 4.0, n = 201 }}\n"),
    );
    // .parts/spec.toml deleted: which spec wrote the parts is unknown.
    let out = d.join("a");
    interrupted(&sp, &out, 100, &[]);
    std::fs::remove_file(out.join(".parts/spec.toml")).unwrap();
    let (c, _, e) = run(&["run", s(&other), "--out", s(&out), "--resume", "--quiet"]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("has no spec.toml") && e.contains("--force"), "{e}");
    // …and with both spec files of the other spec written in: the parts' own hash says no.
    let oh = gearsweep::spec::text_hash(&std::fs::read_to_string(&other).unwrap());
    std::fs::write(out.join(".parts/spec.toml"), std::fs::read_to_string(&other).unwrap()).unwrap();
    std::fs::write(out.join(".parts/spec_hash"), &oh).unwrap();
    let (c, _, e) = run(&["run", s(&other), "--out", s(&out), "--resume", "--quiet"]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("written by another spec"), "{e}");
    // A garbage manifest does not let another spec overwrite finished results.
    let fin = d.join("fin");
    assert_eq!(run(&["run", s(&sp), "--out", s(&fin), "--quiet"]).0, 0);
    let before = std::fs::read(fin.join("runs.parquet")).unwrap();
    std::fs::write(fin.join("manifest.json"), "{ not json").unwrap();
    for extra in [&["--resume"][..], &[][..]] {
        let mut args = vec!["run", s(&other), "--out", s(&fin), "--quiet"];
        args.extend(extra);
        let (c, _, e) = run(&args);
        assert_eq!(c, 2, "{extra:?}: {e}");
        assert!(e.contains("not a gearsweep manifest") && e.contains("--force"), "{e}");
    }
    assert_eq!(std::fs::read(fin.join("runs.parquet")).unwrap(), before);
    // --resume --shard 1/3 on a shard-0 directory, unfinished and finished.
    let s0 = d.join("s0");
    interrupted(&sp, &s0, 20, &["--shard", "0/3"]);
    let (c, _, e) = run(&["run", s(&sp), "--out", s(&s0), "--resume", "--shard", "1/3", "--quiet"]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("--shard 0/3, not --shard 1/3"), "{e}");
    let (c, _, e) = run(&["run", s(&sp), "--out", s(&s0), "--resume", "--shard", "0/3", "--quiet"]);
    assert_eq!(c, 0, "{e}");
    let (c, _, e) = run(&["run", s(&sp), "--out", s(&s0), "--resume", "--shard", "1/3", "--quiet"]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("holds the completed results of --shard 0/3"), "{e}");
    let (c, _, e) = run(&["run", s(&sp), "--out", s(&s0), "--resume", "--quiet"]);
    assert_eq!(c, 2, "{e}");
}

#[test]
fn the_interrupt_hint_repeats_the_exact_command() {
    let d = tmp("fd-hint-shard");
    let sp = many(&d);
    let out = d.join("out");
    let o = bin()
        .args(["run", s(&sp), "--out", s(&out), "--quiet", "--shard", "1/3", "--threads", "1"])
        .env("GEARSWEEP_TEST_INTERRUPT_AFTER", "10")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(130));
    let e = String::from_utf8_lossy(&o.stderr);
    let hint = e.lines().find_map(|l| l.strip_prefix("resume with: ")).unwrap_or_else(|| panic!("{e}"));
    assert_eq!(hint, format!("gearsweep run {} --out {} --shard 1/3 --threads 1 --resume", s(&sp), s(&out)));
    let args: Vec<&str> = hint.split_whitespace().skip(1).collect();
    let (c, _, e) = run(&args);
    assert_eq!(c, 0, "{e}");
}

#[test]
fn a_long_job_stops_promptly_on_sigint() {
    let d = tmp("fd-long-job");
    // one System I job of 10^6 periods (over a minute)
    let sp = spec(
        &d,
        "long.toml",
        "name = \"long\"\nsystem = \"I\"\n[run]\nsample_period = 1000000\nrecord = 0\n[grid]\nOmega = [1.0]\n",
    );
    let out = d.join("out");
    let mut child = bin().args(["run", s(&sp), "--out", s(&out), "--quiet"]).stderr(Stdio::piped()).spawn().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let t = Instant::now();
    assert!(std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap().success());
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        assert!(t.elapsed() < Duration::from_secs(10), "SIGINT did not stop the job within 10 s");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(status.code(), Some(130));
    assert!(t.elapsed() < Duration::from_secs(3), "took {:?}", t.elapsed());
    assert!(!out.join(".lock").exists());
}

// ---- job results that are not numbers ----

#[test]
fn a_job_stopped_in_system_i_reports_null_flash_and_wear_and_no_tables() {
    use gearsweep::job::{run_job, JobInput, Outputs, System};
    use gearsweep::model::{Params, RunSettings};
    // Started in bearing contact (x1 = 1 b_c = 2 clearances), as the next job of a
    // `seed_from_previous` chain starts after a job that stopped there: stops at τ = 0.
    let mut initial = [0.0; 18];
    initial[0] = 1.0;
    let run = RunSettings { sample_period: 50, ..RunSettings::default() };
    let job = JobInput {
        job_id: 0,
        system: System::II,
        params: Params::default(),
        run,
        outputs: Outputs::default(),
        initial: Some(initial),
        seed: None,
        direction: None,
        level: 0,
        system_i_at: None,
        continuation: None,
    };
    let r = run_job(&job);
    assert_eq!(r.stop_tau, Some(0.0));
    assert_ne!(r.status.as_str(), "ok", "the case must stop");
    assert!(r.periods_done < 50, "stopped in System I");
    assert_eq!((r.flash_max_k, r.flash_mean_k, r.wear_initial_max_um, r.mean_force_n), (None, None, None, None));
    assert!(r.tables.is_empty());
}

#[test]
fn an_infinite_wear_is_status_non_finite() {
    use gearsweep::job::{run_job, JobInput, Outputs, System};
    use gearsweep::model::{Params, RunSettings};
    let params = Params { k_w: 1e300, N_initial: 1e300, ..Params::default() };
    let run = RunSettings { sample_period: 20, record: 3, ..RunSettings::default() };
    let job = JobInput {
        job_id: 0,
        system: System::I,
        params,
        run,
        outputs: Outputs::default(),
        initial: None,
        seed: None,
        direction: None,
        level: 0,
        system_i_at: None,
        continuation: None,
    };
    let r = run_job(&job);
    assert!(r.wear_initial_max_um.is_some_and(f64::is_infinite));
    assert_eq!(r.status.as_str(), "non_finite");
    assert!(r.message.as_deref().is_some_and(|m| m.contains("wear_initial_max_um")), "{:?}", r.message);
}

// ---- Slurm ----

#[test]
fn slurm_names_and_flags_are_validated_and_quoted() {
    let d = tmp("fd-slurm");
    let out = d.join("out");
    let sp = spec(&d, "n.toml", &format!("name = \"a\\nb\"\nsystem = \"II\"\n{QUICK}[grid]\nOmega = [1.0, 2.0]\n"));
    let (c, _, e) = run(&["slurm", s(&sp), "--shards", "2", "--out", s(&out)]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("control characters"), "{e}");
    let sp = spec(&d, "ok.toml", &format!("name = \"my study (v2)\"\nsystem = \"II\"\n{QUICK}[grid]\nOmega = [1.0, 2.0]\n"));
    for (flag, value, expect) in [
        ("--partition", "compute\n#SBATCH --wrap=rm", "--partition"),
        ("--mem", "2G\necho", "--mem"),
        ("--time", "08:00:00\nx", "--time"),
    ] {
        let (c, _, e) = run(&["slurm", s(&sp), "--shards", "2", "--out", s(&out), flag, value]);
        assert_eq!(c, 2, "{flag}: {e}");
        assert!(e.contains(expect) && e.lines().count() == 1, "{flag}: {e}");
        assert!(!out.exists(), "{flag}");
    }
    let (c, _, e) = run(&["slurm", s(&sp), "--shards", "2", "--out", s(&out), "--partition", "compute,debug", "--mem", "2G"]);
    assert_eq!(c, 0, "{e}");
    let script = std::fs::read_to_string(out.join("slurm/array.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --job-name=gearsweep-my_study__v2_\n"), "{script}");
    let bad = d.join("with space");
    let (c, _, e) = run(&["slurm", s(&sp), "--shards", "2", "--out", s(&bad)]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("spaces"), "{e}");
}

#[test]
fn slurm_accepts_the_force_it_suggests() {
    let d = tmp("fd-slurm-force");
    let sp = spec(&d, "big.toml", "name = \"big\"\nsystem = \"II\"\n[grid]\nOmega = { from = 0.5, to = 4.0, n = 4000 }\nD = { from = 1.1, to = 1.9, n = 4000 }\n");
    let out = d.join("out");
    let (c, _, e) = run(&["slurm", s(&sp), "--shards", "4", "--out", s(&out)]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("--force"), "{e}");
    let (c, _, e) = run(&["slurm", s(&sp), "--shards", "4", "--out", s(&out), "--force"]);
    assert_eq!(c, 0, "{e}");
    let script = std::fs::read_to_string(out.join("slurm/array.sbatch")).unwrap();
    assert!(script.contains("--resume --quiet --force"), "{script}");
}

// ---- property: random truncation of a random part, then --resume ----

use proptest::prelude::*;

/// The spec, its results directory and their tables.
type Reference = (PathBuf, PathBuf, Vec<(String, arrow_array::RecordBatch)>);

fn reference() -> &'static Reference {
    static R: std::sync::OnceLock<Reference> = std::sync::OnceLock::new();
    R.get_or_init(|| {
        let d = tmp("fd-prop");
        let sp = spec(&d, "p.toml", &format!(
            "name = \"p\"\nsystem = \"III\"\n{QUICK}rounds = 3\ndiscard_rounds = 1\n[outputs]\ntrajectory = 4\n[grid]\nOmega = {{ from = 0.5, to = 4.0, n = 160 }}\n"
        ));
        let whole = d.join("whole");
        assert_eq!(run(&["run", s(&sp), "--out", s(&whole), "--quiet"]).0, 0);
        let t = result_tables(&whole);
        (d, sp, t)
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 8, ..ProptestConfig::default() })]

    /// Any part file cut at any length, then `--resume`: the tables equal an
    /// uninterrupted run's.
    #[test]
    fn random_truncation_of_a_random_part_then_resume_gives_identical_tables(
        after in 70u64..150, pick in any::<prop::sample::Index>(), cut in 0.0f64..1.0, case in any::<u32>(),
    ) {
        let (d, sp, want) = reference();
        let out = d.join(format!("case-{case}-{after}"));
        let _ = std::fs::remove_dir_all(&out);
        interrupted(sp, &out, after, &[]);
        let mut parts: Vec<PathBuf> = std::fs::read_dir(out.join(".parts")).unwrap().flatten().map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "parquet")).collect();
        parts.sort();
        prop_assert!(!parts.is_empty());
        let victim = pick.get(&parts);
        let len = std::fs::metadata(victim).unwrap().len();
        std::fs::OpenOptions::new().write(true).open(victim).unwrap().set_len((len as f64 * cut) as u64).unwrap();
        let (c, _, e) = run(&["run", s(sp), "--out", s(&out), "--resume", "--quiet"]);
        prop_assert_eq!(c, 0, "{}", e);
        prop_assert!(result_tables(&out) == *want, "tables differ after cutting {} to {:.0}%", victim.display(), cut * 100.0);
        let _ = std::fs::remove_dir_all(&out);
    }
}
