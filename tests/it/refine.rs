//! Refinement (issue 24): `[refine]` levels end to end through the binary, the rule
//! checked against the Parquet it wrote by an independent re-implementation, and every
//! determinism property (threads, lanes, shards + merge per level, interruption and
//! kill -9 + --resume at any level), verify's re-derivation, the seeds of refinement
//! jobs, the spec's errors and the quadtree map.

use crate::common::{bin, result_tables, run, tmp};
use crate::verify::{edit_manifest, restamp};
use arrow_array::{Array, Float64Array, ListArray, RecordBatch, StringArray, UInt32Array, UInt64Array};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// 1-D: 6 grid points over a range with several motion changes, halved up to 3 times;
/// short records (fast, and noisy verdicts: boundaries at every level).
pub(crate) const LINE: &str = r#"
name = "refine-line"
system = "II"
[params]
D = 1.5
[run]
sample_period = 60
transient = 50
record = 50
[grid]
Omega = { from = 0.5, to = 4.0, n = 6 }
[refine]
levels = 3
[outputs]
lyapunov = false
poincare = false
tables = false
"#;

/// 2-D: a 4 × 3 grid over Omega and D, cells halved up to twice, one list axis (two
/// independent charts).
const MAP: &str = r#"
name = "refine-map"
system = "II"
[run]
sample_period = 60
transient = 50
record = 50
[grid]
Omega = { from = 2.0, to = 3.5, n = 4 }
D = { from = 1.3, to = 1.7, n = 3 }
mu_m = [0.05, 0.1]
[refine]
levels = 2
on = ["motion", "motion_n", "motion_groups"]
[outputs]
lyapunov = false
poincare = false
tables = false
"#;

fn spec(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn ok(args: &[&str]) -> String {
    let (c, o, e) = run(args);
    assert_eq!(c, 0, "gearsweep {args:?} failed:\n{o}\n{e}");
    o
}

/// One runs row as the tests read it.
#[derive(Debug, Clone)]
struct Row {
    id: u64,
    level: u32,
    omega: f64,
    d: f64,
    mu: f64,
    verdict: (String, Option<u32>, Option<u32>),
    direction: Option<String>,
    start: (Vec<f64>, u64),
    end: (Vec<f64>, u64),
}

fn rows(dir: &Path) -> Vec<Row> {
    let (b, _) = gearsweep::store::read_parquet(&dir.join("runs.parquet")).unwrap();
    let f = |n: &str| b.column_by_name(n).unwrap().as_any().downcast_ref::<Float64Array>().unwrap().clone();
    let u = |n: &str| b.column_by_name(n).unwrap().as_any().downcast_ref::<UInt64Array>().unwrap().clone();
    let l = |n: &str| b.column_by_name(n).unwrap().as_any().downcast_ref::<ListArray>().unwrap().clone();
    let s = |n: &str| b.column_by_name(n).unwrap().as_any().downcast_ref::<StringArray>().unwrap().clone();
    let level = b.column_by_name("level").unwrap().as_any().downcast_ref::<UInt32Array>().unwrap().clone();
    let n = b.column_by_name("motion_n").unwrap().as_any().downcast_ref::<UInt32Array>().unwrap().clone();
    let g = b.column_by_name("motion_groups").unwrap().as_any().downcast_ref::<UInt32Array>().unwrap().clone();
    let (ids, om, d, mu, motion, dir_) = (u("job_id"), f("Omega"), f("D"), f("mu_m"), s("motion"), s("direction"));
    let (is, ip, fs, fp) = (l("initial_state"), u("initial_period"), l("final_state"), u("final_period"));
    let list = |a: &ListArray, i: usize| a.value(i).as_any().downcast_ref::<Float64Array>().unwrap().values().to_vec();
    (0..b.num_rows())
        .map(|i| Row {
            id: ids.value(i),
            level: level.value(i),
            omega: om.value(i),
            d: d.value(i),
            mu: mu.value(i),
            verdict: (motion.value(i).to_string(), n.is_valid(i).then(|| n.value(i)), g.is_valid(i).then(|| g.value(i))),
            direction: dir_.is_valid(i).then(|| dir_.value(i).to_string()),
            start: (list(&is, i), ip.value(i)),
            end: (list(&fs, i), fp.value(i)),
        })
        .collect()
}

/// A lattice coordinate: the value in units of the finest spacing from the start.
fn lat(x: f64, from: f64, finest: f64) -> i64 {
    let k = (x - from) / finest;
    assert!((k - k.round()).abs() < 1e-6, "{x} is not on the lattice of {finest} from {from}");
    k.round() as i64
}

#[test]
fn a_refined_line_halves_exactly_the_intervals_whose_ends_differ_issue_24() {
    let d = tmp("refine-line");
    let s = spec(&d, "line", LINE);
    let out = d.join("out");
    let o = ok(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    let rs = rows(&out);
    // ids: level 0 keeps 0 … 5, each level numbers its points after all earlier ones, in
    // the order of their position
    assert!(rs.iter().take(6).all(|r| r.level == 0) && rs.iter().skip(6).all(|r| r.level > 0));
    for (i, r) in rs.iter().enumerate() {
        assert_eq!(r.id, i as u64, "rows in job-id order");
    }
    for w in rs.windows(2).skip(6) {
        assert!((w[0].level, w[0].omega) < (w[1].level, w[1].omega), "a level's ids follow position: {w:?}");
    }
    // The rule, re-implemented on the rows: a point of level k is the midpoint of two
    // neighbours (levels < k) that differ, and in the end every pair of neighbours that
    // differ is one finest step apart, unless ... it always is (levels are not exhausted
    // before the finest spacing only when the rule stops finding boundaries).
    let finest = 0.7 / 8.0;
    let pos: BTreeMap<i64, &Row> = rs.iter().map(|r| (lat(r.omega, 0.5, finest), r)).collect();
    assert_eq!(pos.len(), rs.len(), "two jobs at one point");
    for r in rs.iter().filter(|r| r.level > 0) {
        let half = 1i64 << (3 - r.level);
        let p = lat(r.omega, 0.5, finest);
        let (a, b) = (pos[&(p - half)], pos[&(p + half)]);
        assert!(a.level < r.level && b.level < r.level, "job {} is not between two earlier points", r.id);
        assert_ne!(a.verdict, b.verdict, "job {} halves an interval whose ends agree", r.id);
    }
    let mut pairs = 0;
    for ((p, a), (q, b)) in pos.iter().zip(pos.iter().skip(1)) {
        if a.verdict != b.verdict {
            pairs += 1;
            assert_eq!(q - p, 1, "jobs {} and {} differ but their interval was not halved to the finest step", a.id, b.id);
        }
    }
    let levels: BTreeSet<u32> = rs.iter().map(|r| r.level).collect();
    assert!(levels.len() == 4 && pairs > 0, "the test needs boundaries refined at every level: levels {levels:?}");
    assert!(o.contains(&format!("{} jobs", rs.len())), "{o}");
    // verify re-derives the levels and re-runs a sample
    let (c, v, e) = run(&["verify", out.to_str().unwrap(), "--all"]);
    assert_eq!(c, 0, "{v}{e}");
    assert!(v.contains("refine    every level re-derived from the rows"), "{v}");
}

/// Every level-k point of a 2-D chart: the centre or an edge midpoint of a cell of the
/// level before, whose four corners are earlier points that do not all agree.
fn check_map_rule(rs: &[Row]) {
    let (fo, fd) = (0.5 / 4.0, 0.2 / 4.0);
    let mut at: BTreeMap<(u64, i64, i64), &Row> = BTreeMap::new();
    for r in rs {
        let key = ((r.mu * 100.0).round() as u64, lat(r.omega, 2.0, fo), lat(r.d, 1.3, fd));
        assert!(at.insert(key, r).is_none(), "two jobs at one point");
    }
    for r in rs.iter().filter(|r| r.level > 0) {
        let h = 1i64 << (2 - r.level); // half the side of the parent cell
        let (c, x, y) = ((r.mu * 100.0).round() as u64, lat(r.omega, 2.0, fo), lat(r.d, 1.3, fd));
        // the parent cells it can belong to: corners on the lattice of spacing 2h
        let mut justified = false;
        for x0 in [x - x.rem_euclid(2 * h), x - 2 * h].into_iter().filter(|v| v.rem_euclid(2 * h) == 0 && *v <= x) {
            for y0 in [y - y.rem_euclid(2 * h), y - 2 * h].into_iter().filter(|v| v.rem_euclid(2 * h) == 0 && *v <= y) {
                if x > x0 + 2 * h || y > y0 + 2 * h || (x == x0 || x == x0 + 2 * h) && (y == y0 || y == y0 + 2 * h) {
                    continue;
                }
                let corners: Option<Vec<&Row>> = [(x0, y0), (x0 + 2 * h, y0), (x0, y0 + 2 * h), (x0 + 2 * h, y0 + 2 * h)]
                    .iter()
                    .map(|k| at.get(&(c, k.0, k.1)).copied())
                    .collect();
                if let Some(cs) = corners {
                    if cs.iter().all(|k| k.level < r.level) && cs.iter().any(|k| k.verdict != cs[0].verdict) {
                        justified = true;
                    }
                }
            }
        }
        assert!(
            justified,
            "job {} (level {}) is not the centre or an edge midpoint of a cell whose corners differ",
            r.id, r.level
        );
    }
}

/// Runs `spec` as `n` shards per level, each level merged with its base, through level
/// `levels`, under `root` (`L{level}-{k}` shards, `M{level}` merges); returns the last merge.
fn sharded(sp: &str, n: u64, levels: u32, root: &Path) -> PathBuf {
    let shard_dirs = |level: u32| (0..n).map(|k| root.join(format!("L{level}-{k}"))).collect::<Vec<_>>();
    for (k, o) in shard_dirs(0).iter().enumerate() {
        ok(&["run", sp, "--shard", &format!("{k}/{n}"), "--out", o.to_str().unwrap(), "--quiet"]);
    }
    let mut base = root.join("M0");
    let mut args: Vec<String> = vec!["merge".into()];
    args.extend(shard_dirs(0).iter().map(|p| p.display().to_string()));
    args.extend(["--out".into(), base.display().to_string()]);
    ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    for level in 1..=levels {
        for (k, o) in shard_dirs(level).iter().enumerate() {
            let (shard, l) = (format!("{k}/{n}"), level.to_string());
            ok(&[
                "run",
                sp,
                "--shard",
                &shard,
                "--level",
                &l,
                "--base",
                base.to_str().unwrap(),
                "--out",
                o.to_str().unwrap(),
                "--quiet",
            ]);
        }
        let next = root.join(format!("M{level}"));
        let mut args: Vec<String> = vec!["merge".into(), base.display().to_string()];
        args.extend(shard_dirs(level).iter().map(|p| p.display().to_string()));
        args.extend(["--out".into(), next.display().to_string()]);
        ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
        base = next;
    }
    base
}

#[test]
fn a_refinement_that_ends_early_merges_through_its_empty_levels_issue_24() {
    // records too short to resolve anything: every verdict agrees, level 1 adds nothing
    let d = tmp("refine-empty");
    let text = LINE.replace("transient = 50", "transient = 5").replace("record = 50", "record = 10");
    let s = spec(&d, "line", &text);
    let sp = s.to_str().unwrap();
    let whole = d.join("whole");
    ok(&["run", sp, "--out", whole.to_str().unwrap(), "--quiet"]);
    assert!(rows(&whole).iter().all(|r| r.level == 0), "the test needs a refinement that ends at level 0");
    let last = sharded(sp, 2, 3, &d.join("shards"));
    assert!(result_tables(&last) == result_tables(&whole), "merged through empty levels: tables differ");
    let m = crate::verify::manifest(&last);
    assert_eq!(m["levels"], crate::verify::manifest(&whole)["levels"], "a whole run and the merge record the same levels");
    let (c, v, e) = run(&["verify", last.to_str().unwrap()]);
    assert_eq!(c, 0, "{v}{e}");
}

#[test]
fn a_refined_map_is_the_same_for_any_threads_lanes_shards_and_interruption_issue_24() {
    let d = tmp("refine-map");
    let s = spec(&d, "map", MAP);
    let sp = s.to_str().unwrap();
    let whole = d.join("whole");
    ok(&["run", sp, "--out", whole.to_str().unwrap(), "--quiet", "--threads", "1", "--lanes", "1"]);
    let rs = rows(&whole);
    check_map_rule(&rs);
    let levels: BTreeSet<u32> = rs.iter().map(|r| r.level).collect();
    assert_eq!(levels.len(), 3, "the test needs points at both levels: {levels:?}");
    let reference = result_tables(&whole);
    let same =
        |dir: &Path, what: &str| assert!(result_tables(dir) == reference, "{what}: tables differ from --threads 1 --lanes 1");

    // threads and lanes
    for (t, l) in [("2", "auto"), ("2", "4"), ("1", "8")] {
        let o = d.join(format!("t{t}-l{l}"));
        ok(&["run", sp, "--out", o.to_str().unwrap(), "--quiet", "--threads", t, "--lanes", l]);
        same(&o, &format!("--threads {t} --lanes {l}"));
    }

    // --shard K/N per level, each level merged with its base (2 and 3 shards)
    for n in [2u64, 3] {
        let root = d.join(format!("shards{n}"));
        let base = sharded(sp, n, 2, &root);
        same(&base, &format!("{n} shards per level, merged"));
        let (c, v, e) = run(&["verify", base.to_str().unwrap()]);
        assert_eq!(c, 0, "{v}{e}");
        // a merge between levels is not a finished refinement
        let (c, v, _) = run(&["verify", root.join("M0").to_str().unwrap()]);
        assert_eq!(c, 1, "{v}");
        assert!(v.contains("the refinement is not finished"), "{v}");
    }

    // interrupted (the SIGINT hook) in level 0, 1 and 2, then resumed
    let count0 = rs.iter().filter(|r| r.level == 0).count();
    let count1 = rs.iter().filter(|r| r.level == 1).count();
    for after in [count0 / 2, count0 + 1, count0 + count1 + 1] {
        let o = d.join(format!("cut{after}"));
        let st = bin()
            .args(["run", sp, "--out", o.to_str().unwrap(), "--quiet", "--threads", "1"])
            .env("GEARSWEEP_TEST_INTERRUPT_AFTER", after.to_string())
            .status()
            .unwrap();
        assert_eq!(st.code(), Some(130), "the interrupt hook after {after} jobs");
        assert!(!o.join("manifest.json").exists());
        let out = ok(&["run", sp, "--out", o.to_str().unwrap(), "--quiet", "--resume"]);
        assert!(!out.contains(" 0 resumed"), "{out}");
        same(&o, &format!("interrupted after {after} jobs and resumed"));
    }

    // a level-1 shard verifies on its own (its points are re-run once merged), and its
    // level merges only with its base
    let root = d.join("shards2");
    let (c, v, e) = run(&["verify", root.join("L1-0").to_str().unwrap()]);
    assert_eq!(c, 0, "{v}{e}");
    assert!(v.contains("a shard of refinement level 1"), "{v}");
    let (c, _, e) = run(&[
        "merge",
        root.join("L1-0").to_str().unwrap(),
        root.join("L1-1").to_str().unwrap(),
        "--out",
        d.join("nobase").to_str().unwrap(),
    ]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("merge with their base"), "{e}");
    let (c, _, e) = run(&[
        "merge",
        root.join("M1").to_str().unwrap(),
        root.join("L1-0").to_str().unwrap(),
        root.join("L1-1").to_str().unwrap(),
        "--out",
        d.join("wrongbase").to_str().unwrap(),
    ]);
    assert_eq!(c, 2, "{e}");
    assert!(!d.join("nobase").exists() && !d.join("wrongbase").exists());

    // a shard of level 1 interrupted and resumed
    let base = d.join("shards2").join("M0");
    let o = d.join("cut-shard");
    let args =
        ["run", sp, "--shard", "1/2", "--level", "1", "--base", base.to_str().unwrap(), "--out", o.to_str().unwrap(), "--quiet"];
    let st = bin().args(args).env("GEARSWEEP_TEST_INTERRUPT_AFTER", "2").status().unwrap();
    assert_eq!(st.code(), Some(130));
    let mut resume = args.to_vec();
    resume.push("--resume");
    ok(&resume);
    assert!(result_tables(&o) == result_tables(&d.join("shards2").join("L1-1")), "a resumed level-1 shard differs");
}

#[test]
fn kill_9_in_a_later_level_then_resume_gives_the_same_tables_issue_24() {
    let d = tmp("refine-kill");
    // longer jobs so that the kill lands inside a level after the grid
    let text = LINE.replace("transient = 50", "transient = 400").replace("record = 50", "record = 400");
    let s = spec(&d, "line", &text);
    let whole = d.join("whole");
    ok(&["run", s.to_str().unwrap(), "--out", whole.to_str().unwrap(), "--quiet"]);
    let total = rows(&whole).len();
    let cut = d.join("cut");
    let mut child =
        bin().args(["run", s.to_str().unwrap(), "--out", cut.to_str().unwrap(), "--quiet", "--threads", "1"]).spawn().unwrap();
    // kill -9 once the parts hold a job of level 1 or later (id ≥ 6)
    let parts = cut.join(".parts");
    let t0 = std::time::Instant::now();
    let later = || -> bool {
        std::fs::read_dir(&parts).into_iter().flatten().flatten().any(|e| {
            let n = e.file_name().to_string_lossy().to_string();
            n.ends_with("-runs.parquet")
                && gearsweep::store::read_parquet(&e.path())
                    .map(|(b, _)| gearsweep::store::job_ids(&b).unwrap().values().iter().any(|&id| id >= 6))
                    .unwrap_or(false)
        })
    };
    while t0.elapsed().as_secs() < 120 && !later() {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!cut.join("manifest.json").exists(), "the run finished before it was killed");
    let out = ok(&["run", s.to_str().unwrap(), "--out", cut.to_str().unwrap(), "--quiet", "--resume"]);
    assert!(out.contains(&format!("{total} jobs")), "{out}");
    assert!(result_tables(&cut) == result_tables(&whole), "killed in a later level and resumed: tables differ");
}

#[test]
fn refinement_jobs_of_a_chained_sweep_start_from_the_neighbour_the_chain_comes_from_issue_24() {
    let d = tmp("refine-seed");
    let text = LINE.replace("[run]\n", "[run]\nseed_from_previous = true\ndirection = \"both\"\n");
    let s = spec(&d, "line", &text);
    let out = d.join("out");
    ok(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    let rs = rows(&out);
    let finest = 0.7 / 8.0;
    let by: BTreeMap<(String, i64), &Row> =
        rs.iter().map(|r| ((r.direction.clone().unwrap(), lat(r.omega, 0.5, finest)), r)).collect();
    let mut checked = 0;
    for r in rs.iter().filter(|r| r.level > 0) {
        let dir = r.direction.clone().unwrap();
        let half = 1i64 << (3 - r.level);
        let p = lat(r.omega, 0.5, finest);
        // up: the lower neighbour; down: the upper one
        let from = by[&(dir.clone(), if dir == "up" { p - half } else { p + half })];
        assert!(from.level < r.level);
        assert_eq!(r.start, from.end, "job {} ({dir}) does not start from the end of job {}", r.id, from.id);
        assert!(r.start.1 > 0, "a seeded job continues its neighbour's forcing phase (period > 0)");
        checked += 1;
    }
    assert!(checked > 0 && rs.iter().any(|r| r.level > 0 && r.direction.as_deref() == Some("down")));
    let (c, v, e) = run(&["verify", out.to_str().unwrap(), "--all"]);
    assert_eq!(c, 0, "{v}{e}");
}

/// Rewrites the motion of one job's runs row and fixes the checksum (a careful forger).
fn rewrite_motion(dir: &Path, job: u64, motion: &str) {
    let p = dir.join("runs.parquet");
    let (b, meta) = gearsweep::store::read_parquet(&p).unwrap();
    let ids = gearsweep::store::job_ids(&b).unwrap().clone();
    let idx = b.schema().index_of("motion").unwrap();
    let col = b.column(idx).as_any().downcast_ref::<StringArray>().unwrap();
    let new: StringArray = (0..col.len()).map(|i| Some(if ids.value(i) == job { motion } else { col.value(i) })).collect();
    let mut cols = b.columns().to_vec();
    cols[idx] = std::sync::Arc::new(new);
    gearsweep::store::write_parquet(&p, &RecordBatch::try_new(b.schema(), cols).unwrap(), &meta).unwrap();
    restamp(dir, "runs");
}

#[test]
fn verify_refuses_a_job_set_the_stored_rows_do_not_plan_issue_24() {
    let d = tmp("refine-verify");
    let s = spec(&d, "line", LINE);
    let out = d.join("out");
    ok(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    let rs = rows(&out);
    // a level-0 verdict changed (checksum fixed): the stored refinement no longer follows
    let copy = d.join("forged");
    crate::verify::copy_dir(&out, &copy);
    let flip = rs.iter().find(|r| r.level == 0).unwrap();
    rewrite_motion(&copy, flip.id, if flip.verdict.0 == "chaotic" { "periodic" } else { "chaotic" });
    let (c, v, _) = run(&["verify", copy.to_str().unwrap()]);
    assert_eq!(c, 1, "{v}");
    assert!(v.contains("the stored rows plan") || v.contains("not in the plan"), "{v}");
    // the manifest's level counts edited
    let copy2 = d.join("levels");
    crate::verify::copy_dir(&out, &copy2);
    edit_manifest(&copy2, |m| {
        let l = m["levels"].as_array_mut().unwrap();
        let last = l.len() - 1;
        l[last] = (l[last].as_u64().unwrap() + 1).into();
        m["jobs"] = (m["jobs"].as_u64().unwrap() + 1).into();
    });
    let (c, v, _) = run(&["verify", copy2.to_str().unwrap()]);
    assert_eq!(c, 1, "{v}");
    assert!(v.contains("levels = "), "{v}");
}

#[test]
fn bad_refine_tables_exit_2_naming_the_key_issue_24() {
    let d = tmp("refine-bad");
    let base = "name = \"x\"\nsystem = \"II\"\n[grid]\nOmega = { from = 1.0, to = 2.0, n = 3 }\n";
    for (text, expect) in [
        (format!("{base}[refine]\nlevels = 13\n"), "[refine] levels = 13: must be a whole number in [0, 12]"),
        (format!("{base}[refine]\n"), "missing levels"),
        (format!("{base}[refine]\nlevels = 2\nlevel = 3\n"), "unknown key [refine] level"),
        (format!("{base}[refine]\nlevels = 2\non = [\"top_lyapunov\"]\n"), "a numeric column marks a boundary with a threshold"),
        (format!("{base}[refine]\nlevels = 2\non = [\"motoin\"]\n"), "did you mean motion"),
        (format!("{base}[refine]\nlevels = 2\non = [\"attractor\"]\n"), "cannot mark a boundary"),
        (format!("{base}[refine]\nlevels = 2\non = [\"elapsed_s\"]\n"), "timing"),
        (
            format!("{base}[refine]\nlevels = 2\non = [{{ column = \"motion\", above = 1 }}]\n"),
            "a threshold needs a numeric column",
        ),
        (format!("{base}[refine]\nlevels = 2\non = []\n"), "non-empty list"),
        ("name = \"x\"\nsystem = \"II\"\n[grid]\nOmega = [1.0, 2.0]\n[refine]\nlevels = 1\n".to_string(), "is a list"),
        ("name = \"x\"\nsystem = \"II\"\n[refine]\nlevels = 1\n".to_string(), "needs a [grid]"),
        (
            "name = \"x\"\nsystem = \"I\"\n[grid]\nN_f = { from = 10, to = 20, n = 3 }\n[refine]\nlevels = 1\n".to_string(),
            "takes whole numbers only",
        ),
    ] {
        let s = spec(&d, "bad", &text);
        let out = d.join("out");
        let (c, _, e) = run(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
        assert_eq!(c, 2, "{text}: {e}");
        assert!(e.contains(expect), "{text}: expected {expect:?} in {e}");
        assert!(!out.exists(), "{text}: wrote {}", out.display());
    }
    // --level without --base or a base of another spec
    let s = spec(&d, "line", LINE);
    let (c, _, e) = run(&["run", s.to_str().unwrap(), "--shard", "0/2", "--level", "1"]);
    assert_eq!(c, 2, "{e}");
    let other = d.join("other");
    ok(&["run", spec(&d, "map", MAP).to_str().unwrap(), "--out", other.to_str().unwrap(), "--quiet"]);
    let (c, _, e) = run(&[
        "run",
        s.to_str().unwrap(),
        "--shard",
        "0/2",
        "--level",
        "1",
        "--base",
        other.to_str().unwrap(),
        "--out",
        d.join("o").to_str().unwrap(),
    ]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("another spec"), "{e}");
}

#[test]
fn the_map_of_a_refined_chart_draws_each_job_as_the_cell_of_its_level_issue_24() {
    let d = tmp("refine-plot");
    let text = MAP.replace("mu_m = [0.05, 0.1]\n", "");
    let s = spec(&d, "map", &text);
    let out = d.join("out");
    ok(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    let rs = rows(&out);
    let csv = d.join("map.csv");
    ok(&["plot", out.to_str().unwrap(), "--kind", "map", "--out", csv.to_str().unwrap()]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let cells: Vec<Vec<f64>> = text.lines().skip(1).map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert_eq!(cells.len(), rs.len());
    // a cell of the grid's spacing / 2^level around its job, cut at the chart's edges
    // (half the finest spacing beyond the first and last values)
    let cut =
        |x: f64, w: f64, lo: f64, hi: f64, fine: f64| ((x - w / 2.0).max(lo - fine / 2.0), (x + w / 2.0).min(hi + fine / 2.0));
    let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
    for (c, r) in cells.iter().zip(&rs) {
        let (wx, wy) = (0.5 / f64::powi(2.0, r.level as i32), 0.2 / f64::powi(2.0, r.level as i32));
        let ((x0, x1), (y0, y1)) = (cut(r.omega, wx, 2.0, 3.5, 0.125), cut(r.d, wy, 1.3, 1.7, 0.05));
        assert!(
            close(c[0], x0) && close(c[1], x1) && close(c[2], y0) && close(c[3], y1),
            "job {}: cell {c:?} at level {}",
            r.id,
            r.level
        );
    }
    assert!(cells.iter().zip(&rs).any(|(c, r)| r.level == 2 && close(c[1] - c[0], 0.125)), "no finest cell drawn");
    let png = d.join("map.png");
    ok(&["plot", out.to_str().unwrap(), "--kind", "map", "--out", png.to_str().unwrap()]);
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    // the plan names level 0 and the worst case
    let p = ok(&["plan", s.to_str().unwrap()]);
    assert!(p.contains("jobs      12 at level 0") && p.contains("at most 117 jobs"), "{p}");
}

/// With `[outputs] floquet` the default `on` also refines where the orbit's leading
/// multiplier crosses the unit circle (issue 37, point 5).
#[test]
fn with_multipliers_the_default_on_also_takes_the_circle() {
    use gearsweep::spec::{OnRule, Spec, DEFAULT_ON_FLOQUET};
    let text = |floquet: bool| {
        format!("name = \"r\"\nsystem = \"II\"\n[grid]\nOmega = {{ from = 1.8, to = 1.9, n = 3 }}\n[refine]\nlevels = 2\n[outputs]\nfloquet = {floquet}\n")
    };
    let on = |floquet: bool| Spec::parse(std::path::Path::new("r.toml"), &text(floquet)).unwrap().refine.unwrap().on;
    let circle = OnRule::Above { column: DEFAULT_ON_FLOQUET.0.to_string(), above: DEFAULT_ON_FLOQUET.1 };
    assert!(on(true).contains(&circle), "{:?}", on(true));
    assert!(!on(false).contains(&circle), "{:?}", on(false));
    assert_eq!(on(true).len(), on(false).len() + 1);
}

/// Issue 40: `plan --base DIR` of a refined line: the level after the base's is the jobs
/// its rows plan, exactly as the whole run made it, and the levels after that are
/// expected by the model (`Lattice::growth` of the level's flagged intervals); a base holding every level leaves nothing; a
/// shard, another spec's results and a spec without `[refine]` are refused (exit 2).
#[test]
fn plan_with_a_base_expects_the_next_level_exactly_issue_40() {
    let d = tmp("refine-plan-base");
    let s = spec(&d, "line", LINE);
    let sp = s.to_str().unwrap();
    let whole = d.join("whole");
    ok(&["run", sp, "--out", whole.to_str().unwrap(), "--quiet"]);
    let counts: Vec<u64> =
        crate::verify::manifest(&whole)["levels"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    assert_eq!(counts.len(), 4, "the test needs every level: {counts:?}");
    let m0 = sharded(sp, 1, 0, &d.join("shards"));
    let out = ok(&["plan", sp, "--base", m0.to_str().unwrap(), "--threads", "2"]);
    let line = out.lines().find(|l| l.starts_with("expected")).unwrap_or_else(|| panic!("{out}"));
    let n1 = counts[1];
    assert!(line.contains(&format!("level 1: {n1} jobs, planned from its rows")), "{line}");
    assert!(line.contains("holds levels 0 … 0, 6 jobs") && line.contains("levels 2 … 3 about "), "{line}");
    let left = |line: &str| -> u64 { line["expected  ".len()..].split_whitespace().next().unwrap().parse().unwrap() };
    let growth = |line: &str| -> f64 {
        let t = line.split("each the one before times ").nth(1).unwrap_or_else(|| panic!("{line}"));
        let g: f64 = t[..t.find(',').unwrap()].parse().unwrap();
        let bands: f64 = t.split("the larger of ").nth(1).unwrap().split(',').next().unwrap().parse().unwrap();
        let f: f64 = t.split("f = ").nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap();
        assert!((g - bands.max(1.0 + f)).abs() <= 1e-3, "{line}");
        g
    };
    // the model: each later level the growth times the one before (1 … 2 in 1-D: the
    // mean of max(1, flagged neighbours)), capped at what a level can add (5·2^(j−1))
    let g = growth(line);
    assert!((1.0..=2.0).contains(&g), "{line}");
    assert!(line.contains("the mean over level 1's flagged intervals of max(1, its flagged neighbours)"), "{line}");
    assert!(line.contains(&format!("f = {:.3} = {n1} of the 5 level 1 could add", n1 as f64 / 5.0)), "{line}");
    let (l2, l3) = ((n1 as f64 * g).min(10.0), (n1 as f64 * g * g).min(20.0));
    assert!((left(line) as f64 - (n1 as f64 + l2 + l3)).abs() <= 0.5 + 0.01 * left(line) as f64, "{line}");
    // after level 1: level 2 exact, level 3 from level 2's own flagged intervals
    let m1 = sharded(sp, 1, 1, &d.join("shards1"));
    let out = ok(&["plan", sp, "--base", m1.to_str().unwrap(), "--threads", "2"]);
    let line = out.lines().find(|l| l.starts_with("expected")).unwrap_or_else(|| panic!("{out}"));
    let n2 = counts[2];
    assert!(line.contains(&format!("level 2: {n2} jobs, planned from its rows")), "{line}");
    let g = growth(line);
    assert!((1.0..=2.0).contains(&g), "{line}");
    let l3 = (n2 as f64 * g).min(20.0);
    assert!((left(line) as f64 - (n2 as f64 + l3)).abs() <= 0.5 + 0.01 * left(line) as f64, "{line}");
    let out = ok(&["plan", sp, "--base", whole.to_str().unwrap()]);
    assert!(out.contains(&format!("expected  nothing left: {} holds every level, {counts:?} jobs", whole.display())), "{out}");
    let shard = d.join("shards").join("L0-0");
    let (c, _, e) = run(&["plan", sp, "--base", shard.to_str().unwrap()]);
    assert!(c == 2 && e.contains("holds one shard; --base needs a whole run or the merge"), "{c} {e}");
    let other = spec(&d, "other", &LINE.replace("levels = 3", "levels = 2"));
    let (c, _, e) = run(&["plan", other.to_str().unwrap(), "--base", whole.to_str().unwrap()]);
    assert!(c == 2 && e.contains("results of another spec"), "{c} {e}");
    let plain = spec(&d, "plain", &LINE.replace("[refine]\nlevels = 3\n", ""));
    let (c, _, e) = run(&["plan", plain.to_str().unwrap(), "--base", whole.to_str().unwrap()]);
    assert!(c == 2 && e.contains("--base: the spec has no [refine] table"), "{c} {e}");
}
