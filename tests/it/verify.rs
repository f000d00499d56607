//! Issue 15: `gearsweep verify` and `gearsweep archive` end to end through the binary —
//! a run verifies clean; a flipped byte, a deleted table, an extra file and one
//! rewritten value each fail naming the file or the job and column; archives round-trip;
//! shards and their merge verify; a manifest from before checksums says so and is still
//! re-derived.

use crate::common::{result_tables, run, tmp};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

pub(crate) const SPEC: &str = r#"
name = "verify-small"
system = "II"
[run]
sample_period = 60
transient = 5
record = 10
[grid]
Omega = { from = 1.0, to = 3.0, n = 6 }
D = [1.43, 1.6]
[outputs]
lyapunov = true
spectrum = true
trajectory = 8
tables = true
"#;

/// One completed run of [`SPEC`], made once; tests copy it before they change it.
pub(crate) fn reference() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = tmp("verify-ref");
        let spec = d.join("spec.toml");
        std::fs::write(&spec, SPEC).unwrap();
        let out = d.join("run");
        let (c, _, e) = run(&["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--threads", "2"]);
        assert_eq!(c, 0, "{e}");
        out
    })
}

pub(crate) fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

pub(crate) fn copy_of(name: &str) -> PathBuf {
    let d = tmp(name).join("copy");
    copy_dir(reference(), &d);
    d
}

pub(crate) fn verify(args: &[&str]) -> (i32, String, String) {
    let mut a = vec!["verify"];
    a.extend_from_slice(args);
    run(&a)
}

pub(crate) fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap()
}

/// Rewrites `dir/manifest.json` with `edit` applied.
pub(crate) fn edit_manifest(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut m = manifest(dir);
    edit(&mut m);
    std::fs::write(dir.join("manifest.json"), serde_json::to_string_pretty(&m).unwrap()).unwrap();
}

#[test]
fn a_run_verifies_clean_with_every_column_compared() {
    let d = reference();
    let m = manifest(d);
    let files = m["files"].as_array().expect("the manifest records the files");
    let names: Vec<&str> = files.iter().map(|f| f["path"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        ["poincare.parquet", "spectrum.parquet", "tables.parquet", "trajectory.parquet", "runs.parquet", "bifurcations.parquet"]
    );
    for f in files {
        let p = d.join(f["path"].as_str().unwrap());
        assert_eq!(std::fs::metadata(&p).unwrap().len(), f["bytes"].as_u64().unwrap());
        assert_eq!(gearsweep::store::manifest::sha256_file(&p).unwrap().1, f["sha256"].as_str().unwrap());
    }
    assert!(m["command"].as_str().unwrap().starts_with("gearsweep run "), "{m}");

    let (c, o, e) = verify(&[d.to_str().unwrap()]);
    assert_eq!(c, 0, "{o}{e}");
    assert!(o.contains("files     6 of 6 table files match"), "{o}");
    assert!(o.contains("8 of 12 jobs"), "{o}");
    assert!(o.contains("identical bit for bit"), "{o}");
    // every declared column but elapsed_s, of every table the run wrote
    let declared: usize = ["runs", "poincare", "spectrum", "tables", "trajectory"]
        .iter()
        .map(|t| gearsweep::store::schema::table(t).unwrap().columns.len())
        .sum::<usize>()
        - 1;
    assert!(o.contains(&format!("{declared} columns")), "want {declared} columns compared:\n{o}");

    let (c, o, e) = verify(&[d.to_str().unwrap(), "--all", "--threads", "1"]);
    assert_eq!(c, 0, "{o}{e}");
    assert!(o.contains("12 of 12 jobs (all"), "{o}");
    // the sample depends on the seed only
    let (_, a, _) = verify(&[d.to_str().unwrap(), "--jobs", "4", "--seed", "3"]);
    let (_, b, _) = verify(&[d.to_str().unwrap(), "--jobs", "4", "--seed", "3", "--threads", "1"]);
    let sample = |s: &str| s.lines().find(|l| l.starts_with("compare")).unwrap().to_string();
    assert_eq!(sample(&a), sample(&b));
}

#[test]
fn a_flipped_byte_fails_naming_the_file() {
    let d = copy_of("verify-flip");
    let p = d.join("poincare.parquet");
    let mut bytes = std::fs::read(&p).unwrap();
    let i = bytes.len() / 2;
    bytes[i] ^= 0x01;
    std::fs::write(&p, bytes).unwrap();
    let (c, o, _) = verify(&[d.to_str().unwrap()]);
    assert_eq!(c, 1, "{o}");
    assert!(o.contains("DIFFERENT poincare.parquet: changed ("), "{o}");
    assert!(o.contains("NOT verified"), "{o}");
}

#[test]
fn a_deleted_table_and_an_extra_file_fail_naming_them() {
    let d = copy_of("verify-delete");
    std::fs::remove_file(d.join("spectrum.parquet")).unwrap();
    std::fs::write(d.join("notes.parquet"), b"not ours").unwrap();
    let (c, o, _) = verify(&[d.to_str().unwrap()]);
    assert_eq!(c, 1, "{o}");
    assert!(o.contains("DIFFERENT spectrum.parquet: missing"), "{o}");
    assert!(o.contains("DIFFERENT notes.parquet: not recorded in manifest.json"), "{o}");
    // the re-run still writes spectrum rows, which have no stored table
    assert!(o.contains("spectrum.parquet: missing, but the re-run jobs write"), "{o}");
}

/// Rewrites one value of one row of `table` (a valid Parquet file, same metadata) and,
/// with `fix_sum`, the manifest's checksum of it too, as a careful forger would.
pub(crate) fn rewrite_value(dir: &Path, table: &str, column: &str, job: u64, f: impl Fn(f64) -> f64, fix_sum: bool) {
    use arrow_array::{Array, Float64Array, RecordBatch};
    let p = dir.join(format!("{table}.parquet"));
    let (b, meta) = gearsweep::store::read_parquet(&p).unwrap();
    let ids = gearsweep::store::job_ids(&b).unwrap().clone();
    let idx = b.schema().index_of(column).unwrap();
    let col = b.column(idx).as_any().downcast_ref::<Float64Array>().unwrap();
    let mut done = false;
    let new: Float64Array = (0..col.len())
        .map(|i| {
            if !done && ids.value(i) == job {
                done = true;
                Some(f(col.value(i)))
            } else {
                col.is_valid(i).then(|| col.value(i))
            }
        })
        .collect();
    assert!(done, "job {job} has no row in {table}");
    let mut cols = b.columns().to_vec();
    cols[idx] = std::sync::Arc::new(new);
    let b = RecordBatch::try_new(b.schema(), cols).unwrap();
    gearsweep::store::write_parquet(&p, &b, &meta).unwrap();
    if fix_sum {
        restamp(dir, table);
    }
}

/// Writes `table`'s new size and SHA-256 into the manifest (damage a checksum cannot see).
pub(crate) fn restamp(dir: &Path, table: &str) {
    let p = dir.join(format!("{table}.parquet"));
    let (bytes, sha) = gearsweep::store::manifest::sha256_file(&p).unwrap();
    edit_manifest(dir, |m| {
        for f in m["files"].as_array_mut().unwrap() {
            if f["path"] == format!("{table}.parquet") {
                f["bytes"] = bytes.into();
                f["sha256"] = sha.clone().into();
            }
        }
    });
}

/// Sets the metadata `key` of `table` to `value` (the rows unchanged) and fixes the
/// manifest's checksum.
pub(crate) fn edit_meta(dir: &Path, table: &str, key: &str, value: &str) {
    let p = dir.join(format!("{table}.parquet"));
    let (b, mut meta) = gearsweep::store::read_parquet(&p).unwrap();
    meta.retain(|(k, _)| k != "ARROW:schema");
    let plain = std::sync::Arc::new(b.schema().as_ref().clone().with_metadata(std::collections::HashMap::new()));
    let b = arrow_array::RecordBatch::try_new(plain, b.columns().to_vec()).unwrap();
    for (k, v) in meta.iter_mut() {
        if k == key {
            *v = value.to_string();
        }
    }
    gearsweep::store::write_parquet(&p, &b, &meta).unwrap();
    restamp(dir, table);
}

/// Rewrites the u64 `column` of `job`'s row in `table` and fixes the manifest's checksum.
fn rewrite_u64(dir: &Path, table: &str, column: &str, job: u64, f: impl Fn(u64) -> u64) {
    use arrow_array::{Array, RecordBatch, UInt64Array};
    let p = dir.join(format!("{table}.parquet"));
    let (b, meta) = gearsweep::store::read_parquet(&p).unwrap();
    let ids = gearsweep::store::job_ids(&b).unwrap().clone();
    let idx = b.schema().index_of(column).unwrap();
    let col = b.column(idx).as_any().downcast_ref::<UInt64Array>().unwrap();
    let new: UInt64Array =
        (0..col.len()).map(|i| Some(if ids.value(i) == job { f(col.value(i)) } else { col.value(i) })).collect();
    let mut cols = b.columns().to_vec();
    cols[idx] = std::sync::Arc::new(new);
    let b = RecordBatch::try_new(b.schema(), cols).unwrap();
    gearsweep::store::write_parquet(&p, &b, &meta).unwrap();
    restamp(dir, table);
}

#[test]
fn one_rewritten_value_fails_naming_the_job_and_column() {
    // with the checksum fixed up too: the re-derivation alone catches it
    let d = copy_of("verify-value");
    rewrite_value(&d, "runs", "rms_xh", 0, |x| x * (1.0 + 1e-12), true);
    let (c, o, _) = verify(&[d.to_str().unwrap()]);
    assert_eq!(c, 1, "{o}");
    assert!(o.contains("files     6 of 6 table files match"), "{o}");
    assert!(o.contains("DIFFERENT job 0, runs.parquet, column rms_xh: stored "), "{o}");
    // a value of a table of many rows per job names the row within the job
    let d = copy_of("verify-value-poincare");
    let last = (0..12u64).max().unwrap();
    rewrite_value(&d, "poincare", "xh", last, |x| x + 1e-9, false);
    let (c, o, _) = verify(&[d.to_str().unwrap()]);
    assert_eq!(c, 1, "{o}");
    assert!(o.contains("DIFFERENT poincare.parquet: changed"), "{o}");
    assert!(o.contains(&format!("DIFFERENT job {last}, poincare.parquet, column xh (row 0 of the job): stored ")), "{o}");

    // --tolerance bounds round-off: 1e-12 relative passes at 1e-10 and fails at 1e-13
    let d = copy_of("verify-tolerance");
    rewrite_value(&d, "runs", "rms_xh", 0, |x| x * (1.0 + 1e-12), true);
    let (c, o, _) = verify(&[d.to_str().unwrap(), "--tolerance", "1e-10"]);
    assert_eq!(c, 0, "{o}");
    assert!(o.contains("within relative 1e-10"), "{o}");
    let (c, o, _) = verify(&[d.to_str().unwrap(), "--tolerance", "1e-13"]);
    assert_eq!(c, 1, "{o}");
    assert!(o.contains("runs.parquet, column rms_xh: largest relative difference"), "{o}");
}

#[test]
fn another_engine_is_named_first_and_still_compared() {
    let d = copy_of("verify-engine");
    // another engine wrote the manifest and every table's metadata
    let other = "0123456789abcdef0123456789abcdef01234567";
    edit_manifest(&d, |m| m["git_commit"] = other.into());
    for t in ["runs", "poincare", "spectrum", "tables", "trajectory", "bifurcations"] {
        edit_meta(&d, t, "git_commit", other);
    }
    let (c, o, _) = verify(&[d.to_str().unwrap()]);
    assert_eq!(c, 0, "{o}");
    let first = o.lines().nth(1).unwrap();
    assert!(first.starts_with("engine    DIFFERENT git commit: stored 0123456789abcdef"), "{o}");
    assert!(o.contains("--tolerance REL"), "{o}");
    // an edited spec no longer hashes to its hash: refused as evidence
    edit_manifest(&d, |m| m["spec_toml"] = m["spec_toml"].as_str().unwrap().replace("record = 10", "record = 11").into());
    let (c, o, _) = verify(&[d.to_str().unwrap()]);
    assert_eq!(c, 1, "{o}");
    assert!(o.contains("spec_toml does not hash to its spec_hash"), "{o}");
}

#[test]
fn a_manifest_without_checksums_is_refused_with_the_command_that_reruns_it() {
    let d = copy_of("verify-old");
    edit_manifest(&d, |m| {
        m.as_object_mut().unwrap().remove("files");
        m.as_object_mut().unwrap().remove("command");
    });
    let (c, o, _) = verify(&[d.to_str().unwrap()]);
    assert_eq!(c, 1, "{o}");
    assert!(o.contains("DIFFERENT manifest.json: records no checksums"), "{o}");
    assert!(o.contains("gearsweep run SPEC --out"), "{o}");
    // such a directory is neither archived nor merged: its tables cannot be vouched for
    let (c, _, e) = run(&["archive", d.to_str().unwrap(), "--out", d.with_extension("tar.zst").to_str().unwrap()]);
    assert_eq!(c, 1, "{e}");
    assert!(e.contains("records no checksums"), "{e}");
    assert!(!d.with_extension("tar.zst").exists());
    let (c, _, e) = run(&["merge", d.to_str().unwrap(), "--out", d.with_extension("merged").to_str().unwrap()]);
    assert_eq!(c, 1, "{e}");
    assert!(e.contains("records no checksums"), "{e}");
}

#[test]
fn an_archive_round_trips_and_verifies() {
    let d = copy_of("verify-archive");
    std::fs::create_dir_all(d.join("plots")).unwrap();
    let (c, _, e) = run(&["plot", d.to_str().unwrap(), "--kind", "bifurcation"]);
    assert_eq!(c, 0, "{e}");
    let a = d.parent().unwrap().join("study.tar.zst");
    let (c, o, e) = run(&["archive", d.to_str().unwrap(), "--out", a.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    assert!(o.contains("check it with: gearsweep verify"), "{o}");
    // the same directory gives the same bytes; an existing --out needs --force
    let a2 = d.parent().unwrap().join("again.tar.zst");
    let (c, _, e) = run(&["archive", d.to_str().unwrap(), "--out", a2.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&a2).unwrap(), "archives of one directory differ");
    let (c, _, e) = run(&["archive", d.to_str().unwrap(), "--out", a.to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("pass --force"), "{e}");

    let (c, o, e) = verify(&[a.to_str().unwrap()]);
    assert_eq!(c, 0, "{o}{e}");
    assert!(o.contains("unpacked into a temporary directory"), "{o}");
    assert!(o.contains("files     6 of 6"), "{o}");

    // unpacked: the same tables, byte for byte, and the provenance
    let u = gearsweep::verify::unpack::unpack(&a, &|| None).unwrap();
    for t in ["runs", "poincare", "spectrum", "tables", "trajectory"] {
        let f = format!("{t}.parquet");
        assert_eq!(std::fs::read(u.root().join(&f)).unwrap(), std::fs::read(d.join(&f)).unwrap(), "{f}");
    }
    assert_eq!(result_tables(u.root()), result_tables(&d));
    assert_eq!(std::fs::read(u.root().join("manifest.json")).unwrap(), std::fs::read(d.join("manifest.json")).unwrap());
    assert!(u.root().join("plots/bifurcation.png").is_file());
    let m = manifest(&d);
    assert_eq!(std::fs::read_to_string(u.root().join("spec.toml")).unwrap(), m["spec_toml"].as_str().unwrap());
    let prov = std::fs::read_to_string(u.root().join("PROVENANCE.md")).unwrap();
    for want in [m["git_commit"].as_str().unwrap(), "gearsweep verify copy.tar.zst", "gearsweep run copy/spec.toml", "ok 12"] {
        assert!(prov.contains(want), "PROVENANCE.md lacks {want:?}:\n{prov}");
    }
    let root = u.root().to_path_buf();
    drop(u);
    assert!(!root.exists(), "the temporary directory stays");

    // inspect and plot read the archive directly
    let (c, o, e) = run(&["inspect", a.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    assert!(o.contains("12 jobs"), "{o}");
    let png = d.parent().unwrap().join("from-archive.png");
    let (c, _, e) = run(&["plot", a.to_str().unwrap(), "--kind", "bifurcation", "--out", png.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    assert!(png.is_file());
    let (c, _, e) = run(&["plot", a.to_str().unwrap(), "--kind", "bifurcation"]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("--out"), "{e}");

    // a damaged archive is refused, and a table changed before archiving is not archived
    let mut bytes = std::fs::read(&a).unwrap();
    bytes.truncate(bytes.len() / 2);
    let cut = d.parent().unwrap().join("cut.tar.zst");
    std::fs::write(&cut, bytes).unwrap();
    let (c, _, e) = verify(&[cut.to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("cut.tar.zst"), "{e}");
    let p = d.join("runs.parquet");
    let mut bytes = std::fs::read(&p).unwrap();
    let i = bytes.len() / 2;
    bytes[i] ^= 0x80;
    std::fs::write(&p, bytes).unwrap();
    let bad = d.parent().unwrap().join("bad.tar.zst");
    let (c, _, e) = run(&["archive", d.to_str().unwrap(), "--out", bad.to_str().unwrap()]);
    assert_eq!(c, 1, "{e}");
    assert!(e.contains("does not match its manifest: runs.parquet: changed (SHA-256"), "{e}");
    assert!(e.contains("nothing was archived"), "{e}");
    assert!(!bad.exists(), "a refused archive is left behind");
    assert!(std::fs::read_dir(d.parent().unwrap())
        .unwrap()
        .flatten()
        .all(|e| !e.file_name().to_string_lossy().contains(".tmp-")));
}

#[test]
fn shards_and_their_merge_verify_and_chain_jobs_rerun_alone_from_their_rows_issue_29() {
    let d = tmp("verify-shards");
    let spec = d.join("spec.toml");
    let text = SPEC.replace("[run]\n", "[run]\nseed_from_previous = true\n");
    std::fs::write(&spec, &text).unwrap();
    let mut dirs = vec![];
    for k in 0..2 {
        let out = d.join(format!("shard{k}"));
        let (c, _, e) =
            run(&["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--shard", &format!("{k}/2"), "--quiet"]);
        assert_eq!(c, 0, "{e}");
        dirs.push(out.to_str().unwrap().to_string());
    }
    let merged = d.join("merged");
    let (c, _, e) = run(&["merge", &dirs[0], &dirs[1], "--out", merged.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    let m = manifest(&merged);
    assert_eq!(m["files"].as_array().unwrap().len(), 6, "{m}");
    assert_eq!(m["threads"].as_u64().unwrap(), 2 * manifest(Path::new(&dirs[0]))["threads"].as_u64().unwrap());
    let (c, o, e) = verify(&[merged.to_str().unwrap(), "--jobs", "3"]);
    assert_eq!(c, 0, "{o}{e}");
    // chains of 6 (the Omega axis) over D: every chain job is re-run alone from the start its
    // row records, and every link is checked against the row before it
    assert!(o.contains("of them from their stored chain seed"), "{o}");
    assert!(o.contains("chains    10 links checked"), "{o}");
    // a link whose seed is not its predecessor's end fails, naming the job (job 2 is the
    // second of chain 0), even with its checksum fixed up
    let tampered = d.join("tampered");
    copy_dir(&merged, &tampered);
    rewrite_u64(&tampered, "runs", "initial_period", 2, |n| n + 1);
    let (c, o, _) = verify(&[tampered.to_str().unwrap(), "--jobs", "1"]);
    assert_eq!(c, 1, "{o}");
    assert!(o.contains("job 2's initial_state and initial_period are not the final_state and final_period"), "{o}");
    let (c, o, e) = verify(&[&dirs[1]]);
    assert_eq!(c, 0, "{o}{e}");
    assert!(o.contains("(shard 1/2)"), "{o}");
}

#[test]
fn what_cannot_be_verified_exits_2_and_writes_nothing() {
    let d = tmp("verify-bad");
    let (c, _, e) = verify(&[d.join("nothing").to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("no such file or directory, so not a results directory"), "{e}");
    let (c, _, e) = verify(&[d.to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("no manifest.json"), "{e}");
    std::fs::create_dir_all(d.join("run/.parts")).unwrap();
    let (c, _, e) = verify(&[d.join("run").to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("--resume"), "{e}");
    let f = d.join("notes.txt");
    std::fs::write(&f, "hello").unwrap();
    let (c, _, e) = verify(&[f.to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("not a .tar.zst archive"), "{e}");
    let r = reference().to_str().unwrap();
    for (args, want) in [
        (vec![r, "--jobs", "0"], "--jobs 0"),
        (vec![r, "--tolerance=-1"], "--tolerance -1"),
        (vec![r, "--tolerance", "nan"], "--tolerance NaN"),
        (vec![r, "--threads", "0"], "--threads 0"),
    ] {
        let (c, _, e) = verify(&args);
        assert_eq!(c, 2, "{args:?}: {e}");
        assert!(e.contains(want), "{args:?}: {e}");
    }
    let (c, _, e) = run(&["archive", d.to_str().unwrap(), "--out", d.join("x.tar.zst").to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(!d.join("x.tar.zst").exists());
    let (c, _, e) = run(&["archive", r, "--out", d.to_str().unwrap(), "--force"]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("is a directory"), "{e}");
    assert_eq!(std::fs::read_dir(reference()).unwrap().count(), 7, "verify wrote into the directory it checked");
}
