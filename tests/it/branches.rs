//! `[continue]` through the front door (issue 39): the spec table's errors, a gear
//! branch run from the end of a seeded chain, read back from `branches.parquet`, checked
//! by `inspect`, re-derived by `verify` bit for bit, drawn by `plot`, and two forgeries
//! (a value the re-derivation sees, a stated-twice column the directory check sees).

use crate::common::{bin, result_tables, run, tmp};
use crate::verify::rewrite_value;
use gearsweep::store::branches::read;
use std::path::Path;

const GEAR: &str = r#"name = "branch"
system = "II"
[params]
D = 1.5
e_p = 0.0
e_g = 0.0
[run]
seed_from_previous = true
transient = 400
record = 64
[grid]
Omega = [1.84, 1.86]
[outputs]
poincare = true
"#;

fn spec(dir: &Path, cont: &str) -> String {
    let p = dir.join("spec.toml");
    std::fs::write(&p, format!("{GEAR}[continue]\n{cont}\n")).unwrap();
    p.display().to_string()
}

#[test]
fn continue_table_errors_name_the_key_and_what_is_allowed_issue_39() {
    let d = tmp("continue-errors");
    for (cont, want) in [
        ("range = [1.8, 1.9]", "needs parameter"),
        ("parameter = \"Omegaa\"\nrange = [1.8, 1.9]", "did you mean"),
        ("parameter = \"transient\"\nrange = [1.8, 1.9]", "is a run setting"),
        ("parameter = \"Omega\"", "needs range"),
        ("parameter = \"Omega\"\nrange = [1.9, 1.8]", "must be below"),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\nfrom = \"first\"", "every_job, chain_end"),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\nds = 0.1\nds_max = 0.01", "ds_min ≤ ds ≤ ds_max"),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\nlocate_tol = 1e-5", "at most 1e-7"),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\nswitch = 9", "0 to 4"),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\nsegments = 0", "from 1 to"),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\nstep = 1", "unknown key [continue] step"),
        ("parameter = \"D\"\nrange = [1.6, 1.7]", "does not hold the start"),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\ncurve = 1", "must be a table"),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\n[continue.curve]\nrange = [1.4, 1.6]", "needs parameter"),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\n[continue.curve]\nparameter = \"Omega\"\nrange = [1.4, 1.6]", "the branch's own"),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\n[continue.curve]\nparameter = \"DD\"\nrange = [1.4, 1.6]", "did you mean"),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\n[continue.curve]\nparameter = \"D\"", "needs range"),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\n[continue.curve]\nparameter = \"D\"\nrange = [1.6, 1.7]", "does not hold the start, D = 1.5"),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\n[continue.curve]\nparameter = \"D\"\nrange = [1.4, 1.6]\ndp = -1", "must be positive"),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\n[continue.curve]\nparameter = \"D\"\nrange = [1.4, 1.6]\ndp = 0.01\ndp_min = 0.1", "dp_min ≤ dp"),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\n[continue.curve]\nparameter = \"D\"\nrange = [1.4, 1.6]\nkinds = [\"grazing\"]", "\"fold\" or \"period_doubling\""),
        ("parameter = \"Omega\"\nrange = [1.8, 1.9]\n[continue.curve]\nparameter = \"D\"\nrange = [1.4, 1.6]\nstep = 1", "unknown key [continue.curve] step"),
    ] {
        let (c, o, e) = run(&["plan", &spec(&d, cont)]);
        assert_eq!(c, 2, "{cont}: {o}{e}");
        assert!(e.contains(want), "{cont}: wanted {want:?} in {e}");
    }
    let sys_i = d.join("sys_i.toml");
    std::fs::write(
        &sys_i,
        GEAR.replace("system = \"II\"", "system = \"I\"") + "[continue]\nparameter = \"Omega\"\nrange = [1.8, 1.9]\n",
    )
    .unwrap();
    let (c, _, e) = run(&["plan", sys_i.to_str().unwrap()]);
    assert_eq!(c, 2);
    assert!(e.contains("follows System II"), "{e}");
}

#[test]
fn a_gear_branch_is_stored_checked_rederived_and_drawn_issue_39() {
    let d = tmp("continue-gear");
    let s =
        spec(&d, "parameter = \"Omega\"\nrange = [1.80, 1.95]\nfrom = \"chain_end\"\nds = 0.005\nsegments = 2\nmax_points = 4");
    let out = d.join("out");
    let o = out.to_str().unwrap();
    let (c, so, e) = run(&["run", &s, "--out", o]);
    assert_eq!(c, 0, "{so}{e}");
    let (b, _) = gearsweep::store::read_parquet(&out.join("branches.parquet")).unwrap();
    let rows = read(&b).unwrap();
    // the chain's end (job 1, Omega 1.86) alone starts a branch: 4 points from a start
    assert_eq!(rows.len(), 4, "{rows:?}");
    // each point was said on stderr as it was found, in order, with what its row says
    let said: Vec<&str> = e.lines().filter(|l| l.starts_with("job 1 branch 0 point ")).collect();
    assert_eq!(said.len(), 4, "{e}");
    for (k, (line, r)) in said.iter().zip(&rows).enumerate() {
        let p = r.point.as_ref().unwrap();
        assert!(line.starts_with(&format!("job 1 branch 0 point {k}: Omega = {:.9}, stable, |mu|max ", p.p)), "{line}");
    }
    assert!(said[0].ends_with(", start"), "{said:?}");
    assert!(e.contains("job 1 branch 0 ended after 4 points: max_points = 4 reached"), "{e}");
    assert!(rows.iter().all(|r| r.job_id == 1 && r.branch == 0 && r.parameter == "Omega"));
    let pts: Vec<_> = rows.iter().map(|r| r.point.as_ref().unwrap()).collect();
    assert_eq!(pts[0].p, 1.86);
    assert!(pts.windows(2).all(|w| w[1].p > w[0].p), "the branch goes up in Omega from the start");
    // each point is an orbit of the 256-period map, to the corrector's tolerance, stable
    // (the upper 2T branch), its state at the section the first segment's start
    for (i, p) in pts.iter().enumerate() {
        assert!(p.residual <= 1e-10, "point {i}: residual {}", p.residual);
        assert_eq!(p.xs.len(), 2);
        assert_eq!(p.unstable(), 0, "point {i}");
        assert_eq!(p.base, (i > 0).then(|| i - 1));
    }
    assert_eq!(rows[0].shooting.unwrap().periods, 256);
    let declared: Vec<_> = gearsweep::store::schema::table("branches").unwrap().fields();
    assert_eq!(b.schema().fields().iter().map(|f| f.as_ref().clone()).collect::<Vec<_>>(), declared);
    assert!(rows[3].end.as_deref().unwrap().contains("max_points = 4"), "{:?}", rows[3].end);
    let (c, so, e) = run(&["inspect", o]);
    assert_eq!(c, 0, "{so}{e}");
    assert!(so.contains("job 1 branch 0, 256 T̄: Omega 1.860000"), "{so}");
    let (c, so, e) = run(&["verify", o]);
    assert_eq!(c, 0, "{so}{e}");
    assert!(so.contains("branches  1 starts re-run; 3 of 4 points re-derived from their bases ("), "{so}");
    assert!(so.contains("located) bit for bit"), "{so}");
    assert!(so.contains("branches  1 branches of 1 jobs, 4 points"), "{so}");
    let png = d.join("b.png");
    let (c, so, e) = run(&["plot", o, "--kind", "branches", "--out", png.to_str().unwrap()]);
    assert_eq!(c, 0, "{so}{e}");
    let (c, _, e) = run(&["plot", o, "--kind", "branches", "--y", "rms_xh", "--out", png.to_str().unwrap()]);
    assert_eq!(c, 2);
    assert!(e.contains("response, mu_max, xh, wear_initial_max_um"), "{e}");

    // interrupted once the second point's checkpoint is written, then resumed: the job's
    // branch goes on from the last point it left, and every table is the same bits as the
    // run that never stopped
    let cut = d.join("cut");
    let cu = cut.to_str().unwrap();
    let o = bin().args(["run", &s, "--out", cu]).env("GEARSWEEP_TEST_INTERRUPT_AFTER_POINTS", "2").output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(cut.join(".parts/continue-000000000001-branches.parquet").exists());
    let (c, so, e) = run(&["run", &s, "--out", cu, "--resume"]);
    assert_eq!(c, 0, "{so}{e}");
    assert!(e.contains("job 1 branch 0 resumed after point "), "{e}");
    assert!(!e.contains("job 1 branch 0 point 0:"), "the start is not found again: {e}");
    assert_eq!(result_tables(&cut), result_tables(&out));

    // a forged parameter value of the start: the checksum re-stamped, the rows still in
    // order; only the re-run sees it
    let forged = d.join("forged");
    copy_dir(&out, &forged);
    let f = forged.to_str().unwrap();
    rewrite_value(&forged, "branches", "p", 1, |p| p + 1e-12, true);
    let (c, so, _) = run(&["inspect", f]);
    assert_eq!(c, 0, "{so}");
    let (c, so, _) = run(&["verify", f]);
    assert_eq!(c, 1, "{so}");
    assert!(so.contains("job 1 branch 0 start: p differ from the re-run's"), "{so}");
    // a column stated twice that disagrees: every reader refuses the directory
    let forged2 = d.join("forged2");
    copy_dir(&out, &forged2);
    rewrite_value(&forged2, "branches", "mu_max", 1, |m| m * 2.0, true);
    let (c, so, e) = run(&["inspect", forged2.to_str().unwrap()]);
    assert_eq!(c, 1, "{so}{e}");
    assert!(e.contains("unstable, mu_max or tangent_norm is not what its multipliers and tangent give"), "{e}");
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        if e.path().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

#[test]
fn plan_measures_a_newton_iteration_of_the_branches_issue_39() {
    let d = tmp("continue-plan");
    let s = spec(&d, "parameter = \"Omega\"\nrange = [1.80, 1.95]\nfrom = \"chain_end\"\nsegments = 2\nmax_points = 30");
    let (c, so, e) = run(&["plan", &s, "--threads", "2"]);
    assert_eq!(c, 0, "{so}{e}");
    assert!(so.contains("continue  1 branches in Omega over [1.8, 1.95], up to 30 points each, segments = 2"), "{so}");
    // the iteration is measured (System I once, 16 periods of the map with its tangents)
    // and is System I's time plus the larger of it and the 256-period map's tangents
    let line = so.lines().find(|l| l.contains("a Newton iteration ≈")).unwrap_or_else(|| panic!("{so}"));
    let num = |after: &str| -> f64 {
        let rest = &line[line.find(after).unwrap_or_else(|| panic!("{after} in {line}")) + after.len()..];
        rest.split_whitespace().next().unwrap().parse().unwrap()
    };
    let (it, sys, tan) = (num("a Newton iteration ≈ "), num("(System I "), num("the 256-period map's tangents "));
    assert!(sys > 0.0 && tan > 0.0, "{line}");
    assert!((it - (sys + sys.max(tan))).abs() <= 0.011, "{line}");
    assert!(line.contains("on 2 threads"), "{line}");
}
