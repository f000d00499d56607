//! Issue 23: `verify`, `merge` and `archive` certify only what holds. Each defect the
//! issue lists has a test named after it (`…_issue_23`); the last one applies random
//! damage to a small results directory and asserts that `verify` refuses every damaged
//! copy and accepts the untouched one.

use crate::common::{bin, run, tmp};
use crate::verify::{copy_dir, copy_of, edit_manifest, edit_meta, manifest, reference, restamp, verify};
use arrow_array::{Array, ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt32Array, UInt64Array};
use proptest::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Rewrites `table` through `f` (same metadata) and, with `fix`, its manifest checksum.
fn edit_rows(dir: &Path, table: &str, fix: bool, f: impl FnOnce(RecordBatch) -> RecordBatch) {
    let p = dir.join(format!("{table}.parquet"));
    let (b, mut meta) = gearsweep::store::read_parquet(&p).unwrap();
    meta.retain(|(k, _)| k != "ARROW:schema");
    let b = f(b);
    let plain = Arc::new(b.schema().as_ref().clone().with_metadata(std::collections::HashMap::new()));
    let b = RecordBatch::try_new(plain, b.columns().to_vec()).unwrap();
    gearsweep::store::write_parquet(&p, &b, &meta).unwrap();
    if fix {
        restamp(dir, table);
    }
}

fn ids(b: &RecordBatch) -> Vec<u64> {
    gearsweep::store::job_ids(b).unwrap().values().to_vec()
}

/// The batch without the rows of job `id`.
fn without_job(b: RecordBatch, id: u64) -> RecordBatch {
    let keep: BooleanArray = ids(&b).iter().map(|&j| Some(j != id)).collect();
    arrow_select::filter::filter_record_batch(&b, &keep).unwrap()
}

/// The batch with row `i` repeated right after itself.
fn with_row_twice(b: RecordBatch, i: usize) -> RecordBatch {
    let n = b.num_rows();
    arrow_select::concat::concat_batches(&b.schema(), &[b.slice(0, i + 1), b.slice(i, 1), b.slice(i + 1, n - i - 1)]).unwrap()
}

/// The batch with the job id of row `i` set to `id`.
fn with_job_id(b: RecordBatch, i: usize, id: u64) -> RecordBatch {
    let mut v = ids(&b);
    v[i] = id;
    let c = b.schema().index_of("job_id").unwrap();
    let mut cols = b.columns().to_vec();
    cols[c] = Arc::new(UInt64Array::from(v));
    RecordBatch::try_new(b.schema(), cols).unwrap()
}

/// The status counts of the manifest set to those of `runs.parquet` as it is now.
fn recount(dir: &Path) {
    let (b, _) = gearsweep::store::read_parquet(&dir.join("runs.parquet")).unwrap();
    let st = b.column_by_name("status").unwrap().as_any().downcast_ref::<StringArray>().unwrap().clone();
    edit_manifest(dir, |m| {
        let mut c = serde_json::Map::new();
        for s in st.iter().flatten() {
            let n = c.get(s).and_then(|v| v.as_u64()).unwrap_or(0);
            c.insert(s.to_string(), (n + 1).into());
        }
        m["status_counts"] = serde_json::Value::Object(c);
    });
}

fn refused(dir: &Path, want: &[&str]) {
    let (c, o, e) = verify(&["--all", dir.to_str().unwrap()]);
    assert_eq!(c, 1, "{o}{e}");
    for w in want {
        assert!(o.contains(w), "verify does not say {w:?}:\n{o}");
    }
    assert!(o.contains("NOT verified"), "{o}");
}

#[test]
fn verify_takes_the_job_set_from_the_plan_issue_23() {
    // one job's runs row deleted, the checksum and the status counts re-stamped
    let d = copy_of("trust-missing-row");
    edit_rows(&d, "runs", true, |b| without_job(b, 5));
    refused(
        &d,
        &["11 of the 12 jobs of the plan have a row; no row for jobs 5", "status_counts ok 12, but runs.parquet holds ok 11"],
    );
    recount(&d);
    refused(&d, &["no row for jobs 5", "rows of jobs that have no runs row: 5"]);

    // rows of a job outside the plan in every other table
    for t in ["poincare", "spectrum", "tables", "trajectory"] {
        let d = copy_of(&format!("trust-outside-{t}"));
        edit_rows(&d, t, true, |b| {
            let n = b.num_rows();
            with_job_id(b, n - 1, 99)
        });
        refused(&d, &[&format!("{t}.parquet: rows of jobs that are not in the plan: 99")]);
    }

    // a runs row twice
    let d = copy_of("trust-twice");
    edit_rows(&d, "runs", true, |b| with_row_twice(b, 3));
    recount(&d);
    refused(&d, &["runs.parquet: more than one row for jobs 3"]);

    // "jobs": 4 and no runs table: not an empty shard
    let d = copy_of("trust-no-runs");
    std::fs::remove_file(d.join("runs.parquet")).unwrap();
    edit_manifest(&d, |m| {
        m["jobs"] = 4.into();
        m["status_counts"] = serde_json::json!({});
        m["files"].as_array_mut().unwrap().retain(|f| f["path"] != "runs.parquet");
    });
    refused(&d, &["manifest.json: jobs = 4, but its spec plans 12"]);
    edit_manifest(&d, |m| m["jobs"] = 12.into());
    refused(&d, &["runs.parquet: missing, but the plan has 12 jobs"]);
    // inspect no longer counts a damaged directory
    let (c, _, e) = run(&["inspect", d.to_str().unwrap()]);
    assert_eq!(c, 1, "{e}");
    assert!(e.contains("does not match its manifest") && e.contains("runs.parquet: missing"), "{e}");
}

/// Two shards of the verify reference spec, made once.
fn shards() -> (PathBuf, PathBuf) {
    let d = tmp("trust-shards");
    let spec = d.join("spec.toml");
    std::fs::write(&spec, manifest(reference())["spec_toml"].as_str().unwrap()).unwrap();
    let s: Vec<PathBuf> = (0..2).map(|k| d.join(format!("s{k}"))).collect();
    for (k, out) in s.iter().enumerate() {
        let (c, _, e) =
            run(&["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--shard", &format!("{k}/2")]);
        assert_eq!(c, 0, "{e}");
    }
    (s[0].clone(), s[1].clone())
}

#[test]
fn merge_checks_every_input_against_its_manifest_issue_23() {
    let (s0, s1) = shards();
    let root = s0.parent().unwrap().to_path_buf();
    let merge = |a: &Path, b: &Path, out: &str| {
        let out = root.join(out);
        let r = run(&["merge", a.to_str().unwrap(), b.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        (r, out)
    };
    // the untouched shards merge and verify
    let ((c, _, e), out) = merge(&s0, &s1, "good");
    assert_eq!(c, 0, "{e}");
    let (c, o, _) = verify(&[out.to_str().unwrap()]);
    assert_eq!(c, 0, "{o}");

    // an edited table whose checksum was not fixed: refused, not laundered
    let bad = root.join("edited");
    copy_dir(&s0, &bad);
    crate::verify::rewrite_value(&bad, "runs", "rms_xh", 0, |x| x * 2.0, false);
    let ((c, _, e), out) = merge(&bad, &s1, "m-edited");
    assert_eq!(c, 1, "{e}");
    assert!(e.contains("does not match its manifest: runs.parquet: changed") && e.contains("nothing was merged"), "{e}");
    assert!(!out.exists(), "a refused merge leaves {}", out.display());

    // a shard missing a job's rows (checksum and counts fixed up)
    let bad = root.join("short");
    copy_dir(&s0, &bad);
    edit_rows(&bad, "runs", true, |b| without_job(b, 2));
    recount(&bad);
    let ((c, _, e), out) = merge(&bad, &s1, "m-short");
    assert_eq!(c, 1, "{e}");
    assert!(e.contains("of the 6 jobs of shard 0/2 of the plan have a row; no row for jobs 2"), "{e}");
    assert!(!out.exists());

    // a shard without runs.parquet
    let bad = root.join("no-runs");
    copy_dir(&s0, &bad);
    std::fs::remove_file(bad.join("runs.parquet")).unwrap();
    let ((c, _, e), _) = merge(&bad, &s1, "m-no-runs");
    assert_eq!(c, 1, "{e}");
    assert!(e.contains("runs.parquet: missing"), "{e}");

    // --out inside an input
    let inside = s1.join("merged");
    let (c, _, e) = run(&["merge", s0.to_str().unwrap(), s1.to_str().unwrap(), "--out", inside.to_str().unwrap(), "--force"]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("lies inside the input"), "{e}");
    assert!(!inside.exists());
}

#[test]
fn archive_never_writes_inside_what_it_archives_issue_23() {
    let d = copy_of("trust-archive-out");
    let before = std::fs::read(d.join("manifest.json")).unwrap();
    for out in [d.join("manifest.json"), d.join("runs.parquet"), d.join("plots/a.tar.zst"), d.join("new.tar.zst")] {
        let (c, _, e) = run(&["archive", d.to_str().unwrap(), "--out", out.to_str().unwrap(), "--force"]);
        assert_eq!(c, 2, "{}: {e}", out.display());
        assert!(e.contains("lies inside the input"), "{e}");
    }
    assert_eq!(std::fs::read(d.join("manifest.json")).unwrap(), before);
    assert!(!d.join("new.tar.zst").exists() && !d.join("plots").exists());
    let (c, o, _) = verify(&[d.to_str().unwrap()]);
    assert_eq!(c, 0, "{o}");
}

#[test]
fn paths_in_a_manifest_stay_inside_the_directory_issue_23() {
    let outside = tmp("trust-paths-host").join("secret.parquet");
    std::fs::write(&outside, b"host file").unwrap();
    for path in [outside.display().to_string(), "../secret.parquet".to_string(), "plots/../runs.parquet".to_string()] {
        let d = copy_of("trust-paths");
        edit_manifest(&d, |m| {
            m["files"].as_array_mut().unwrap().push(serde_json::json!({"path": path, "bytes": 9, "sha256": "00"}));
        });
        refused(&d, &[&format!("files entry {path:?} is not a table file of a results directory"), "it was not read"]);
        let a = d.parent().unwrap().join("a.tar.zst");
        let (c, _, e) = run(&["archive", d.to_str().unwrap(), "--out", a.to_str().unwrap()]);
        assert_eq!(c, 1, "{e}");
        assert!(e.contains("is not a table file") && e.contains("nothing was archived"), "{e}");
        assert!(!a.exists());
    }
}

/// An archive of `entries` (path, bytes) in this order, each a regular file.
fn craft(path: &Path, entries: &[(&str, Vec<u8>)]) {
    let f = std::fs::File::create(path).unwrap();
    let mut t = tar::Builder::new(zstd::stream::write::Encoder::new(f, 3).unwrap());
    for (p, data) in entries {
        let mut h = tar::Header::new_gnu();
        h.set_size(data.len() as u64);
        h.set_mode(0o644);
        h.set_entry_type(tar::EntryType::Regular);
        h.set_cksum();
        t.append_data(&mut h, p, data.as_slice()).unwrap();
    }
    t.into_inner().unwrap().finish().unwrap();
}

#[test]
fn unpacking_takes_only_what_the_records_allow_issue_23() {
    let d = reference();
    let root = tmp("trust-unpack");
    let m = std::fs::read(d.join("manifest.json")).unwrap();
    let runs = std::fs::read(d.join("runs.parquet")).unwrap();
    let try_one = |name: &str, entries: &[(&str, Vec<u8>)], want: &str| {
        let a = root.join(name);
        craft(&a, entries);
        let (c, o, e) = verify(&[a.to_str().unwrap()]);
        assert_eq!(c, 2, "{name}: {o}{e}");
        assert!(e.contains(want), "{name}: {e}");
    };
    // an entry the manifest does not record
    try_one(
        "extra.tar.zst",
        &[("x/manifest.json", m.clone()), ("x/runs.parquet", runs.clone()), ("x/notes.txt", b"hello".to_vec())],
        "x/notes.txt: not recorded in the archive's manifest.json",
    );
    // a recorded table bigger than its recorded size
    let mut big = runs.clone();
    big.extend_from_slice(&[0u8; 4096]);
    try_one(
        "bigger.tar.zst",
        &[("x/manifest.json", m.clone()), ("x/runs.parquet", big)],
        "but the archive's records allow at most",
    );
    // the index first
    try_one(
        "order.tar.zst",
        &[("x/runs.parquet", runs.clone()), ("x/manifest.json", m.clone())],
        "the archive's first file is runs.parquet",
    );
    // a decompression bomb: a manifest that records 200 MB of zeros
    let mut mm: serde_json::Value = serde_json::from_slice(&m).unwrap();
    let zeros = vec![0u8; 200 << 20];
    mm["files"] = serde_json::json!([{"path": "trajectory.parquet", "bytes": zeros.len(), "sha256": "00"}]);
    try_one(
        "bomb.tar.zst",
        &[("x/manifest.json", serde_json::to_vec(&mm).unwrap()), ("x/trajectory.parquet", zeros)],
        "refused as a decompression bomb",
    );
    // what an unpack of a dead process left in the temporary directory is removed
    let stale = std::env::temp_dir().join("gearsweep-unpack-99999999-1");
    std::fs::create_dir_all(stale.join("x")).unwrap();
    let a = root.join("good.tar.zst");
    let (c, _, e) = run(&["archive", d.to_str().unwrap(), "--out", a.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    let (c, o, _) = verify(&[a.to_str().unwrap()]);
    assert_eq!(c, 0, "{o}");
    assert!(!stale.exists(), "the stale unpack stays");
}

/// `n` bytes of xorshift noise from `seed` (neither zstd nor a disk shrinks them).
fn noise(n: usize, seed: u64) -> Vec<u8> {
    let mut x = seed;
    (0..n / 8)
        .flat_map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x.to_le_bytes()
        })
        .collect()
}

/// A copy of the reference with a 128 MiB figure of random bytes (it neither compresses
/// nor hashes in an instant).
fn with_big_figure(name: &str) -> PathBuf {
    let d = copy_of(name);
    std::fs::create_dir_all(d.join("plots")).unwrap();
    let bytes = noise(128 << 20, 0x9e3779b97f4a7c15);
    std::fs::write(d.join("plots/big.png"), bytes).unwrap();
    d
}

/// Spawns the binary, waits until `ready` holds, sends `signal`; returns the exit code.
fn interrupt(args: &[&str], signal: &str, ready: &dyn Fn() -> bool) -> i32 {
    let mut child = bin().args(args).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null()).spawn().unwrap();
    let t = std::time::Instant::now();
    while !ready() && t.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let _ = std::process::Command::new("kill").args([signal, &child.id().to_string()]).status();
    child.wait().unwrap().code().unwrap_or(-1)
}

#[test]
fn signals_stop_archive_and_verify_and_leave_nothing_behind_issue_23() {
    let d = with_big_figure("trust-signals");
    let out = d.parent().unwrap().join("s.tar.zst");
    let parent = d.parent().unwrap().to_path_buf();
    let tmp_exists =
        || std::fs::read_dir(&parent).unwrap().flatten().any(|e| e.file_name().to_string_lossy().starts_with("s.tar.zst.tmp-"));
    let code = interrupt(&["archive", d.to_str().unwrap(), "--out", out.to_str().unwrap()], "-TERM", &tmp_exists);
    assert_eq!(code, 143);
    assert!(!out.exists() && !tmp_exists(), "an interrupted archive leaves a file");

    // verify of the archive, stopped while it unpacks: the temporary copy goes
    let (c, _, e) = run(&["archive", d.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    let tdir = tmp("trust-signals-tmp");
    let unpacking =
        || std::fs::read_dir(&tdir).unwrap().flatten().any(|e| e.file_name().to_string_lossy().starts_with("gearsweep-unpack-"));
    let mut child = bin()
        .args(["verify", out.to_str().unwrap()])
        .env("TMPDIR", &tdir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t = std::time::Instant::now();
    while !unpacking() && t.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let _ = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    assert_eq!(child.wait().unwrap().code(), Some(130));
    assert!(!unpacking(), "the temporary directory stays after SIGINT");
}

#[test]
fn what_verify_never_compared_is_compared_issue_23() {
    // an archive unpacked as a user would: spec.toml and PROVENANCE.md are checked
    let a = tmp("trust-never").join("copy.tar.zst");
    let (c, _, e) = run(&["archive", reference().to_str().unwrap(), "--out", a.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    let unpacked = |name: &str| {
        let u = gearsweep::verify::unpack::unpack(&a, &|| None).unwrap();
        let d = tmp(name).join("copy");
        copy_dir(u.root(), &d);
        d
    };
    let d = unpacked("trust-never-clean");
    let (c, o, _) = verify(&[d.to_str().unwrap()]);
    assert_eq!(c, 0, "{o}");

    let d = unpacked("trust-never-spec");
    std::fs::write(d.join("spec.toml"), "name = \"other\"\n").unwrap();
    refused(&d, &["spec.toml: differs from the spec manifest.json records"]);

    let d = unpacked("trust-never-prov");
    let p = std::fs::read_to_string(d.join("PROVENANCE.md")).unwrap();
    std::fs::write(d.join("PROVENANCE.md"), p.replace("| threads |", "| threads | 64 |")).unwrap();
    refused(&d, &["PROVENANCE.md: differs from the one manifest.json gives"]);

    // table metadata other than spec_hash, and the status counts
    let d = copy_of("trust-never-meta");
    edit_meta(&d, "poincare", "spec_name", "someone-else");
    refused(&d, &["poincare.parquet: metadata spec_name is \"someone-else\", manifest.json says \"verify-small\""]);
    let d = copy_of("trust-never-counts");
    edit_manifest(&d, |m| m["status_counts"] = serde_json::json!({"ok": 11, "diverged": 1}));
    refused(&d, &["manifest.json: status_counts diverged 1, ok 11, but runs.parquet holds ok 12"]);
}

#[test]
fn a_study_archive_holds_several_directories_and_files_and_verifies_each_issue_23() {
    let root = tmp("trust-study");
    let (s0, s1) = shards();
    let notes = root.join("notes.md");
    std::fs::write(&notes, "# what we did\n").unwrap();
    std::fs::create_dir_all(root.join("scripts")).unwrap();
    std::fs::write(root.join("scripts/fig.py"), "print('figure')\n").unwrap();
    let a = root.join("study.tar.zst");
    let out = bin()
        .current_dir(&root)
        .args(["archive", reference().to_str().unwrap(), s0.to_str().unwrap(), s1.to_str().unwrap()])
        .args(["--include", "notes.md", "--include", "scripts", "--out", a.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let (c, o, e) = verify(&[a.to_str().unwrap()]);
    assert_eq!(c, 0, "{o}{e}");
    for want in [
        "study     ",
        "3 results directories and 2 included files",
        "2 of 2 included files match study.json",
        "study.tar.zst: run/",
        "study.tar.zst: s0/",
        "study.tar.zst: s1/",
        "study     verified: all 3 directories and 2 included files",
    ] {
        assert!(o.contains(want), "verify does not say {want:?}:\n{o}");
    }
    let u = gearsweep::verify::unpack::unpack(&a, &|| None).unwrap();
    let prov = std::fs::read_to_string(u.root().join("PROVENANCE.md")).unwrap();
    for want in ["`run/`", "`s0/`", "`s1/`", "files/notes.md", "files/scripts/fig.py"] {
        assert!(prov.contains(want), "PROVENANCE.md lacks {want}:\n{prov}");
    }
    // unpacked, an edited note or an added file is named
    let d = root.join("unpacked");
    copy_dir(u.root(), &d);
    drop(u);
    let (c, o, _) = verify(&[d.to_str().unwrap()]);
    assert_eq!(c, 0, "{o}");
    std::fs::write(d.join("files/notes.md"), "# what we did not do\n").unwrap();
    std::fs::write(d.join("files/later.txt"), "x").unwrap();
    let (c, o, _) = verify(&[d.to_str().unwrap()]);
    assert_eq!(c, 1, "{o}");
    assert!(o.contains("files/notes.md: changed") && o.contains("files/later.txt: not recorded in study.json"), "{o}");
    // inspect and plot name the directories of a study instead of guessing one
    let (c, _, e) = run(&["inspect", a.to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("a study archive of 3 results directories (run, s0, s1)"), "{e}");
    // two directories of one name are refused
    let (c, _, e) =
        run(&["archive", s0.to_str().unwrap(), s0.to_str().unwrap(), "--out", root.join("twice.tar.zst").to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("a second directory named \"s0\""), "{e}");
}

#[test]
fn maps_of_both_directions_are_refused_issue_23() {
    let d = tmp("trust-map-both");
    let spec = d.join("both.toml");
    std::fs::write(
        &spec,
        "name = \"both\"\nsystem = \"II\"\n[run]\nsample_period = 60\ntransient = 5\nrecord = 10\nseed_from_previous = true\ndirection = \"both\"\n[grid]\nOmega = { from = 1.0, to = 2.0, n = 3 }\nD = [1.43, 1.6]\n",
    )
    .unwrap();
    let out = d.join("r");
    let (c, _, e) = run(&["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(c, 0, "{e}");
    let png = d.join("m.png");
    let (c, _, e) = run(&["plot", out.to_str().unwrap(), "--kind", "map", "--out", png.to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("swept both directions") && e.contains("--select direction=up"), "{e}");
    assert!(!png.exists());
    let (c, _, e) =
        run(&["plot", out.to_str().unwrap(), "--kind", "map", "--select", "direction=down", "--out", png.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    // a runs column as a map axis is named as such
    let (c, _, e) = run(&["plot", out.to_str().unwrap(), "--kind", "map", "--x", "rms_xh", "--out", png.to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("--x rms_xh: a runs column, not a grid axis"), "{e}");
    // --color does nothing outside a map and a bifurcation diagram: refused
    let (c, _, e) = run(&["plot", out.to_str().unwrap(), "--kind", "lines", "--color", "motion", "--out", png.to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("--color motion: only --kind map colours by a column"), "{e}");
    // ... and a bifurcation diagram colours its points by motion (issue 25)
    let (c, _, e) =
        run(&["plot", out.to_str().unwrap(), "--kind", "bifurcation", "--color", "motion", "--out", png.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
}

#[test]
fn run_force_clears_another_specs_slurm_layout_issue_23() {
    let d = tmp("trust-slurm-force");
    let a = d.join("a.toml");
    let b = d.join("b.toml");
    let body = "system = \"II\"\n[run]\nsample_period = 60\ntransient = 5\nrecord = 10\n[grid]\nOmega = [1.0, 2.0]\n";
    std::fs::write(&a, format!("name = \"a\"\n{body}")).unwrap();
    std::fs::write(&b, format!("name = \"b\"\n{body}")).unwrap();
    let out = d.join("r");
    let (c, _, e) = run(&["slurm", a.to_str().unwrap(), "--shards", "2", "--out", out.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    assert!(out.join("slurm").is_dir());
    std::fs::create_dir_all(out.join("shards/0")).unwrap();
    let (c, _, e) = run(&["run", b.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--force"]);
    assert_eq!(c, 0, "{e}");
    assert!(!out.join("slurm").exists() && !out.join("shards").exists(), "the other spec's Slurm layout stays");
    let (c, o, e) = run(&["inspect", out.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    assert!(!o.contains("sharded run") && o.contains("spec b"), "{o}");
}

#[test]
fn smaller_defects_of_the_same_pass_issue_23() {
    let d = tmp("trust-smaller");
    let spec = |name: &str, run_extra: &str| {
        let p = d.join(format!("{name}.toml"));
        std::fs::write(
            &p,
            format!("name = \"{name}\"\nsystem = \"II\"\n[run]\nsample_period = 60\ntransient = 5\nrecord = 10\n{run_extra}\n[grid]\nOmega = [1.0, 2.0]\n"),
        )
        .unwrap();
        p
    };
    // a [run] setting is blamed on [run], not on a grid axis
    let p = spec("maxp", "max_period = 0");
    let (c, _, e) = run(&["plan", p.to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("[run] max_period = 0: must lie in [1, 1024]") && !e.contains("[grid]"), "{e}");
    // profiles: a value the profile set is named as the profile's; a directory or a FIFO
    // where the profile file should be is named as such
    let pd = d.join("sweeps/profiles");
    std::fs::create_dir_all(&pd).unwrap();
    std::fs::write(pd.join("nf.toml"), "description = \"too many teeth\"\n[params]\nN_f = 14\n").unwrap();
    std::fs::create_dir_all(pd.join("dir.toml")).unwrap();
    let fifo = std::process::Command::new("mkfifo").arg(pd.join("fifo.toml")).status().unwrap();
    assert!(fifo.success());
    for (name, want) in [
        ("nf", "(N_f = 14 is set by profile \"nf\", profiles/nf.toml"),
        ("dir", "profiles/dir.toml is a directory; a profile is a TOML file"),
        ("fifo", "profiles/fifo.toml is not a regular file"),
    ] {
        let p = d.join(format!("sweeps/p-{name}.toml"));
        std::fs::write(
            &p,
            format!("name = \"p\"\nsystem = \"II\"\nprofile = \"{name}\"\n[run]\nsample_period = 60\ntransient = 5\nrecord = 10\n[grid]\nOmega = [1.0, 2.0]\n"),
        )
        .unwrap();
        let (c, _, e) = run(&["plan", p.to_str().unwrap()]);
        assert_eq!(c, 2, "{e}");
        assert!(e.contains(want), "{name}: {e}");
    }
    // a figure that cannot be written is a storage failure (exit 1), and no directory stays
    let r = copy_of("trust-smaller-plot");
    let blocker = d.join("a-file");
    std::fs::write(&blocker, "x").unwrap();
    let (c, _, e) =
        run(&["plot", r.to_str().unwrap(), "--kind", "bifurcation", "--out", blocker.join("x.png").to_str().unwrap()]);
    assert_eq!(c, 1, "{e}");
    assert!(e.contains("cannot"), "{e}");
}

/// One kind of damage to a results directory.
#[derive(Debug, Clone)]
enum Damage {
    /// drop row `row` (mod rows) of a table; restamp the checksum or not
    DropRow { table: usize, row: usize, fix: bool },
    /// repeat a row
    DuplicateRow { table: usize, row: usize, fix: bool },
    /// change one value (not elapsed_s, the one column verify excludes)
    EditValue { table: usize, row: usize, column: usize, fix: bool },
    /// cut a file to a fraction of its length
    Truncate { file: usize, permille: u32, fix: bool },
    /// rename a table to a name it may not have
    Rename { table: usize, to: usize },
    /// add a file the manifest does not record
    AddFile { which: usize },
    /// change a table's metadata value
    EditMeta { table: usize, key: usize },
    /// change a field of manifest.json that the tables or the plan determine
    EditManifest { field: usize },
    /// delete a table (and its manifest entry, or not)
    Delete { table: usize, entry: bool },
}

const DAMAGE_TABLES: [&str; 5] = ["runs", "poincare", "spectrum", "tables", "trajectory"];

fn damage() -> impl Strategy<Value = Damage> {
    let t = 0..DAMAGE_TABLES.len();
    prop_oneof![
        (t.clone(), any::<usize>(), any::<bool>()).prop_map(|(table, row, fix)| Damage::DropRow { table, row, fix }),
        (t.clone(), any::<usize>(), any::<bool>()).prop_map(|(table, row, fix)| Damage::DuplicateRow { table, row, fix }),
        (t.clone(), any::<usize>(), any::<usize>(), any::<bool>()).prop_map(|(table, row, column, fix)| Damage::EditValue {
            table,
            row,
            column,
            fix
        }),
        (0..6usize, 0..1000u32, any::<bool>()).prop_map(|(file, permille, fix)| Damage::Truncate { file, permille, fix }),
        (t.clone(), 0..4usize).prop_map(|(table, to)| Damage::Rename { table, to }),
        (0..4usize).prop_map(|which| Damage::AddFile { which }),
        (t.clone(), 0..7usize).prop_map(|(table, key)| Damage::EditMeta { table, key }),
        (0..8usize).prop_map(|field| Damage::EditManifest { field }),
        (t, any::<bool>()).prop_map(|(table, entry)| Damage::Delete { table, entry }),
    ]
}

/// A changed copy of one cell of column `c` at row `r` (None: the column is a list, which
/// this generator leaves alone).
fn edited(col: &ArrayRef, r: usize) -> Option<ArrayRef> {
    let a = col.as_any();
    if let Some(x) = a.downcast_ref::<Float64Array>() {
        let v: Float64Array = (0..x.len())
            .map(|i| match (i == r, x.is_valid(i)) {
                (true, true) => Some(f64::from_bits(x.value(i).to_bits() ^ 1)),
                (true, false) => Some(1.0),
                (false, ok) => ok.then(|| x.value(i)),
            })
            .collect();
        return Some(Arc::new(v));
    }
    if let Some(x) = a.downcast_ref::<UInt64Array>() {
        let v: UInt64Array = (0..x.len()).map(|i| Some(if i == r { x.value(i).wrapping_add(1) } else { x.value(i) })).collect();
        return Some(Arc::new(v));
    }
    if let Some(x) = a.downcast_ref::<UInt32Array>() {
        let v: UInt32Array = (0..x.len())
            .map(|i| {
                if i == r {
                    Some(if x.is_valid(i) { x.value(i).wrapping_add(1) } else { 0 })
                } else {
                    x.is_valid(i).then(|| x.value(i))
                }
            })
            .collect();
        return Some(Arc::new(v));
    }
    if let Some(x) = a.downcast_ref::<StringArray>() {
        let v: StringArray = (0..x.len())
            .map(|i| {
                if i == r {
                    Some(format!("{}x", if x.is_valid(i) { x.value(i) } else { "" }))
                } else {
                    x.is_valid(i).then(|| x.value(i).to_string())
                }
            })
            .collect();
        return Some(Arc::new(v));
    }
    if let Some(x) = a.downcast_ref::<BooleanArray>() {
        let v: BooleanArray = (0..x.len()).map(|i| Some(if i == r { !x.value(i) } else { x.value(i) })).collect();
        return Some(Arc::new(v));
    }
    None
}

/// Applies `d` to the results directory `dir`; false when the damage does not apply (a
/// list column), so the case is skipped.
fn apply(dir: &Path, d: &Damage) -> bool {
    let tname = |t: usize| DAMAGE_TABLES[t];
    match *d {
        Damage::DropRow { table, row, fix } => edit_rows(dir, tname(table), fix, |b| {
            let r = row % b.num_rows();
            let keep: BooleanArray = (0..b.num_rows()).map(|i| Some(i != r)).collect();
            arrow_select::filter::filter_record_batch(&b, &keep).unwrap()
        }),
        Damage::DuplicateRow { table, row, fix } => edit_rows(dir, tname(table), fix, |b| {
            let r = row % b.num_rows();
            with_row_twice(b, r)
        }),
        Damage::EditValue { table, row, column, fix } => {
            let p = dir.join(format!("{}.parquet", tname(table)));
            let (b, _) = gearsweep::store::read_parquet(&p).unwrap();
            let cols: Vec<usize> = (0..b.num_columns()).filter(|&i| b.schema().field(i).name() != "elapsed_s").collect();
            let c = cols[column % cols.len()];
            let r = row % b.num_rows();
            let Some(new) = edited(b.column(c), r) else { return false };
            edit_rows(dir, tname(table), fix, |b| {
                let mut v = b.columns().to_vec();
                v[c] = new;
                RecordBatch::try_new(b.schema(), v).unwrap()
            });
        }
        Damage::Truncate { file, permille, fix } => {
            let name = if file == 5 { "manifest.json".to_string() } else { format!("{}.parquet", tname(file)) };
            let p = dir.join(&name);
            let len = std::fs::metadata(&p).unwrap().len();
            let f = std::fs::OpenOptions::new().write(true).open(&p).unwrap();
            f.set_len(len * permille as u64 / 1000).unwrap();
            if fix && file < 5 {
                restamp(dir, tname(file));
            }
        }
        Damage::Rename { table, to } => {
            let names = ["runz.parquet", "rounds.parquet", "RUNS.parquet", "runs.parquet.bak"];
            std::fs::rename(dir.join(format!("{}.parquet", tname(table))), dir.join(names[to])).unwrap();
        }
        Damage::AddFile { which } => {
            let (p, body): (&str, &[u8]) =
                [("notes.txt", &b"x"[..]), ("rounds.parquet", b"PAR1"), ("plots/notes.txt", b"x"), ("slurm", b"not a directory")]
                    [which];
            let p = dir.join(p);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, body).unwrap();
        }
        Damage::EditMeta { table, key } => {
            let keys = ["engine_version", "git_commit", "model_version", "spec_name", "spec_hash", "spec_toml", "table"];
            let p = dir.join(format!("{}.parquet", tname(table)));
            let meta = gearsweep::store::read_meta(&p).unwrap();
            let v = meta.iter().find(|(k, _)| k == keys[key]).map(|(_, v)| v.clone()).unwrap();
            edit_meta(dir, tname(table), keys[key], &format!("{v}x"));
        }
        Damage::EditManifest { field } => edit_manifest(dir, |m| match field {
            0 => m["jobs"] = 13.into(),
            1 => m["status_counts"]["ok"] = 11.into(),
            2 => m["spec_name"] = "other".into(),
            3 => m["system"] = "III".into(),
            4 => m["shard"] = "0/2".into(),
            5 => m["engine_version"] = "0.0.9".into(),
            6 => m["files"].as_array_mut().unwrap().truncate(1),
            _ => m["panics"] = serde_json::json!([{"job_id": 3, "message": "boom"}]),
        }),
        Damage::Delete { table, entry } => {
            let name = format!("{}.parquet", tname(table));
            std::fs::remove_file(dir.join(&name)).unwrap();
            if entry {
                edit_manifest(dir, |m| m["files"].as_array_mut().unwrap().retain(|f| f["path"] != name.as_str()));
            }
        }
    }
    true
}

fn verified(dir: &Path) -> bool {
    let opts = gearsweep::verify::VerifyOptions { sample: gearsweep::verify::Sample::All, seed: 0, threads: 1, tolerance: None };
    matches!(gearsweep::verify::verify(dir, &opts, &mut |_| {}), Ok(o) if o.verified)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 240, ..ProptestConfig::default() })]

    /// Any one damage (or two) to a small results directory: `verify --all` refuses
    /// the damaged copy; the untouched reference verifies.
    #[test]
    fn random_damage_is_always_refused_issue_23(first in damage(), second in proptest::option::of(damage())) {
        static CASE: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = CASE.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        if n == 0 {
            prop_assert!(verified(reference()), "the untouched reference does not verify");
        }
        let d = tmp(&format!("trust-damage-{n}")).join("copy");
        copy_dir(reference(), &d);
        let mut applied = apply(&d, &first);
        if let Some(s) = &second {
            // the second damage may find its file gone; skip it then
            let needs: Option<&str> = match s {
                Damage::DropRow { table, .. } | Damage::DuplicateRow { table, .. } | Damage::EditValue { table, .. }
                | Damage::Rename { table, .. } | Damage::EditMeta { table, .. } | Damage::Delete { table, .. } => Some(DAMAGE_TABLES[*table]),
                _ => None,
            };
            let readable = needs.is_none_or(|t| gearsweep::store::read_parquet(&d.join(format!("{t}.parquet"))).is_ok())
                && std::fs::read(d.join("manifest.json")).ok().and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok()).is_some();
            if readable {
                // a second damage may find what it needs gone (a truncated file): then it
                // does not apply
                applied |= std::panic::catch_unwind(|| apply(&d, s)).unwrap_or(false);
            }
        }
        if applied {
            prop_assert!(!verified(&d), "verify accepted {first:?} then {second:?}");
        }
        let _ = std::fs::remove_dir_all(d.parent().unwrap());
    }
}

#[test]
fn a_full_disk_names_the_archive_and_the_unpack_with_their_cause_issue_23() {
    if !crate::faults::root_or_skip(
        "a_full_disk_names_the_archive_and_the_unpack_with_their_cause_issue_23",
        "mounting a size-limited tmpfs",
    ) {
        return;
    }
    // an 8 MiB figure of random bytes does not fit a 2 MiB disk, compressed or not
    let d = copy_of("trust-full");
    std::fs::create_dir_all(d.join("plots")).unwrap();
    let bytes = noise(8 << 20, 0x2545f4914f6cdd1d);
    std::fs::write(d.join("plots/big.png"), bytes).unwrap();
    let mnt = d.parent().unwrap().join("small");
    std::fs::create_dir_all(&mnt).unwrap();
    let st = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=2m", "tmpfs", mnt.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(st.status.success(), "cannot mount a test tmpfs as root: {}", String::from_utf8_lossy(&st.stderr));
    let out = mnt.join("study.tar.zst");
    let (c, _, e) = run(&["archive", d.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let leftovers: Vec<_> = std::fs::read_dir(&mnt).unwrap().flatten().map(|e| e.file_name()).collect();
    // the archive on a big disk, unpacked onto the small one
    let a = d.parent().unwrap().join("big.tar.zst");
    let (c2, _, e2) = run(&["archive", d.to_str().unwrap(), "--out", a.to_str().unwrap()]);
    let v = bin().args(["verify", a.to_str().unwrap()]).env("TMPDIR", &mnt).output().unwrap();
    let left_after_verify: Vec<_> = std::fs::read_dir(&mnt).unwrap().flatten().map(|e| e.file_name()).collect();
    let _ = std::process::Command::new("umount").arg(&mnt).status();
    assert_eq!(c, 1, "{e}");
    assert!(e.contains(&format!("{}: cannot write the archive: No space left on device", out.display())), "{e}");
    assert!(leftovers.is_empty(), "a full disk leaves {leftovers:?}");
    assert_eq!(c2, 0, "{e2}");
    let e = String::from_utf8_lossy(&v.stderr);
    assert_eq!(v.status.code(), Some(1), "a storage failure (issue 38): {e}");
    assert!(e.contains("cannot unpack into") && e.contains("No space left on device") && e.contains("TMPDIR"), "{e}");
    assert!(left_after_verify.is_empty(), "a failed unpack leaves {left_after_verify:?}");
}
