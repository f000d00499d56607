//! Issue 38: trust, round two. Archives are bounded before the tar library reads them,
//! pages and derived tables cannot be forged past `inspect`, `report`, `plot`,
//! `bifurcations`, `archive`, `merge` or `--base`, and every reader of a results
//! directory refuses what `inspect` refuses. Each finding has a test named after the
//! issue (`…_issue_38`); the last one packs random hostile entries into a real archive
//! and asserts that `verify` stays inside a memory and time bound and never verifies it.

use crate::common::{run, tmp};
use crate::verify::{copy_dir, copy_of, edit_manifest, manifest, reference, restamp, verify};
use proptest::prelude::*;
use std::path::{Path, PathBuf};

/// A 512-byte tar header: `name` (its first 100 bytes), `kind`, `size`, checksum set.
fn raw_header(name: &[u8], kind: tar::EntryType, size: u64) -> Vec<u8> {
    let mut h = tar::Header::new_gnu();
    let n = name.len().min(99);
    h.as_old_mut().name[..n].copy_from_slice(&name[..n]);
    h.set_mode(0o644);
    h.set_size(size);
    h.set_mtime(0);
    h.set_entry_type(kind);
    h.set_cksum();
    h.as_bytes().to_vec()
}

/// An entry: its header and `data` padded to 512 bytes.
fn raw_entry(name: &[u8], kind: tar::EntryType, data: &[u8]) -> Vec<u8> {
    let mut v = raw_header(name, kind, data.len() as u64);
    v.extend_from_slice(data);
    v.resize(v.len().div_ceil(512) * 512, 0);
    v
}

/// The bytes as a `.tar.zst` file at `path`.
fn write_zst(path: &Path, tar_bytes: &[u8]) {
    std::fs::write(path, zstd::stream::encode_all(tar_bytes, 3).unwrap()).unwrap();
}

/// The entries of a genuine single-directory archive of the reference: (header kind,
/// path, data), in order.
fn genuine_entries() -> Vec<(tar::EntryType, String, Vec<u8>)> {
    let d = reference();
    let mut v = vec![(tar::EntryType::Directory, "x/".to_string(), Vec::new())];
    v.push((tar::EntryType::Regular, "x/manifest.json".into(), std::fs::read(d.join("manifest.json")).unwrap()));
    for f in manifest(d)["files"].as_array().unwrap() {
        let p = f["path"].as_str().unwrap();
        v.push((tar::EntryType::Regular, format!("x/{p}"), std::fs::read(d.join(p)).unwrap()));
    }
    v
}

fn tar_of(entries: &[(tar::EntryType, String, Vec<u8>)]) -> Vec<u8> {
    let mut t = Vec::new();
    for (k, p, data) in entries {
        t.extend(raw_entry(p.as_bytes(), *k, data));
    }
    t.extend([0u8; 1024]);
    t
}

/// `verify ARCHIVE` under a 2 GiB address-space cap and a 120 s limit: (exit code,
/// stdout + stderr). 124 is the time limit, 134 (or 139) an abort.
fn bounded_verify(archive: &Path) -> (i32, String) {
    let bin = env!("CARGO_BIN_EXE_gearsweep");
    let o = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v 2097152; exec timeout 120 '{bin}' verify '{}' --jobs 1", archive.display()))
        .output()
        .unwrap();
    (o.status.code().unwrap_or(-1), format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr)))
}

#[test]
fn extension_headers_are_bounded_before_they_are_read_issue_38() {
    let root = tmp("trust2-ext");
    let mut good = genuine_entries();
    // a declared 256 MB GNU long name, and a 1 GB PAX header: refused at the header, in a
    // few KB of memory, whatever follows
    for (kind, size, want) in [
        (tar::EntryType::GNULongName, 256u64 << 20, "a GNU long-name header of 268435456 bytes"),
        (tar::EntryType::XHeader, 1 << 30, "a PAX extension header of 1073741824 bytes; gearsweep archives hold none"),
        (tar::EntryType::XGlobalHeader, 100, "a PAX extension header of 100 bytes"),
        (tar::EntryType::GNULongLink, 100, "a GNU long-link header of 100 bytes"),
    ] {
        let mut t = tar_of(&good[..2]);
        t.truncate(t.len() - 1024);
        t.extend(raw_header(b"././@LongLink", kind, size));
        t.extend(vec![b'a'; 64 << 10]);
        let a = root.join(format!("ext-{size}.tar.zst"));
        write_zst(&a, &t);
        let (c, o) = bounded_verify(&a);
        assert_eq!(c, 2, "{o}");
        assert!(o.contains(want), "{o}");
        assert!(o.len() < 4096, "the message is bounded: {} bytes", o.len());
    }
    // a long name the archive's records allow (a figure's) is read and honoured
    let name = format!("x/plots/{}.png", "f".repeat(150));
    let mut t = tar_of(&good);
    t.truncate(t.len() - 1024);
    let mut long = name.clone().into_bytes();
    long.push(0);
    t.extend(raw_entry(b"././@LongLink", tar::EntryType::GNULongName, &long));
    t.extend(raw_entry(&name.as_bytes()[..99], tar::EntryType::Regular, b"png"));
    t.extend([0u8; 1024]);
    let a = root.join("long-ok.tar.zst");
    write_zst(&a, &t);
    let (c, o) = bounded_verify(&a);
    assert_eq!(c, 0, "{o}");
    // and one that names something unrecorded is refused under its long name
    good.push((tar::EntryType::Regular, "x/notes.txt".into(), b"hi".to_vec()));
    let mut t = tar_of(&good[..good.len() - 1]);
    t.truncate(t.len() - 1024);
    let name = format!("x/{}.txt", "n".repeat(120));
    t.extend(raw_entry(b"././@LongLink", tar::EntryType::GNULongName, name.as_bytes()));
    t.extend(raw_entry(&name.as_bytes()[..99], tar::EntryType::Regular, b"hi"));
    t.extend([0u8; 1024]);
    let a = root.join("long-bad.tar.zst");
    write_zst(&a, &t);
    let (c, o) = bounded_verify(&a);
    assert_eq!(c, 2, "{o}");
    assert!(o.contains(&format!("{name}: not recorded")), "{o}");
}

#[test]
fn empty_folders_are_refused_and_never_written_issue_38() {
    let root = tmp("trust2-folders");
    let good = genuine_entries();
    // a flood of folders under plots/
    let mut e = good.clone();
    for i in 0..1000 {
        e.push((tar::EntryType::Directory, format!("x/plots/d{i}/"), Vec::new()));
    }
    let a = root.join("flood.tar.zst");
    write_zst(&a, &tar_of(&e));
    let (c, o) = bounded_verify(&a);
    assert_eq!(c, 2, "{o}");
    assert!(o.contains("more than 64 folders with no file in them yet"), "{o}");
    // one empty folder
    let mut e = good.clone();
    e.push((tar::EntryType::Directory, "x/plots/".into(), Vec::new()));
    let a = root.join("empty.tar.zst");
    write_zst(&a, &tar_of(&e));
    let (c, o) = bounded_verify(&a);
    assert_eq!(c, 2, "{o}");
    assert!(o.contains("x/plots/: an empty folder, which no record of the archive covers"), "{o}");
    // archive writes no empty folder: a directory with empty folders under plots/ (and a
    // figure in one) archives and verifies
    let d = copy_of("trust2-folders-dir");
    std::fs::create_dir_all(d.join("plots/empty/deeper")).unwrap();
    std::fs::create_dir_all(d.join("plots/figs")).unwrap();
    std::fs::write(d.join("plots/figs/a.png"), b"png").unwrap();
    let a = root.join("made.tar.zst");
    let (c, _, e) = run(&["archive", d.to_str().unwrap(), "--out", a.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    let (c, o) = bounded_verify(&a);
    assert_eq!(c, 0, "{o}");
    let mut ar = tar::Archive::new(zstd::stream::read::Decoder::new(std::fs::File::open(&a).unwrap()).unwrap());
    let listing: Vec<String> = ar.entries().unwrap().map(|e| e.unwrap().path().unwrap().display().to_string()).collect();
    assert!(listing.iter().any(|p| p.ends_with("plots/figs/a.png")), "{listing:?}");
    assert!(!listing.iter().any(|p| p.contains("empty")), "{listing:?}");
}

/// A copy of a run of the quick fig02 spec, which has transitions (made once).
fn fig02(name: &str) -> PathBuf {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    let base = DIR.get_or_init(|| {
        let out = tmp("trust2-fig02").join("run");
        let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/paper/quick/fig02_bifurcation.toml");
        let (c, _, e) = run(&["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
        assert_eq!(c, 0, "{e}");
        out
    });
    let d = tmp(name).join("fig02");
    copy_dir(base, &d);
    d
}

#[test]
fn a_page_is_the_one_report_writes_or_it_is_not_vouched_for_issue_38() {
    let d = fig02("trust2-page");
    let (c, _, e) = run(&["report", d.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    let (c, o, _) = verify(&[d.to_str().unwrap(), "--jobs", "1"]);
    assert_eq!(c, 0, "{o}");
    assert!(o.contains("page      report.html: the page gearsweep report writes from these tables, byte for byte"), "{o}");
    // a figure is never vouched for: verified, but NOT CHECKED in the summary
    std::fs::create_dir_all(d.join("plots")).unwrap();
    std::fs::write(d.join("plots/a.svg"), "<svg><script>alert(1)</script></svg>").unwrap();
    let (c, o, _) = verify(&[d.to_str().unwrap(), "--jobs", "1"]);
    assert_eq!(c, 0, "{o}");
    assert!(o.contains("result    verified") && o.contains("NOT CHECKED: 1 figures under plots/"), "{o}");
    // a page with script added, at the top or under plots/: a difference; archive refuses
    for page in ["report.html", "plots/copy.html"] {
        let mut html = std::fs::read_to_string(d.join("report.html")).unwrap();
        html.push_str("<script>alert(1)</script>");
        let keep = std::fs::read(d.join("report.html")).unwrap();
        std::fs::write(d.join(page), html).unwrap();
        let (c, o, _) = verify(&[d.to_str().unwrap(), "--jobs", "1"]);
        assert_eq!(c, 1, "{o}");
        assert!(o.contains(&format!("DIFFERENT {page}: not the page gearsweep report writes")), "{o}");
        let a = d.parent().unwrap().join("a.tar.zst");
        let (c, _, e) = run(&["archive", d.to_str().unwrap(), "--out", a.to_str().unwrap()]);
        assert_eq!(c, 1, "{e}");
        assert!(e.contains("not the page gearsweep report writes") && e.contains("nothing was archived"), "{e}");
        assert!(!a.exists());
        if page == "report.html" {
            std::fs::write(d.join(page), keep).unwrap();
        } else {
            std::fs::remove_file(d.join(page)).unwrap();
        }
    }
}

#[test]
fn a_study_refuses_the_names_its_index_uses_issue_38() {
    for name in ["study.json", "PROVENANCE.md", "files"] {
        let root = tmp(&format!("trust2-names-{}", name.replace('.', "-")));
        let d = root.join(name);
        copy_dir(reference(), &d);
        let other = root.join("other");
        copy_dir(reference(), &other);
        let a = root.join("s.tar.zst");
        let (c, _, e) = run(&["archive", d.to_str().unwrap(), other.to_str().unwrap(), "--out", a.to_str().unwrap()]);
        assert_eq!(c, 2, "{name}: {e}");
        assert!(e.contains(&format!("would be named {name:?}, a name the study's own index uses")) && e.contains("mv "), "{e}");
        assert!(!a.exists());
    }
}

#[test]
fn an_included_file_verify_would_call_a_bomb_is_refused_at_archive_time_issue_38() {
    let root = tmp("trust2-include");
    let log = root.join("big.log");
    // 80 MiB of zeros (sparse: no disk used), which zstd packs into a few kB
    std::fs::File::create(&log).unwrap().set_len(80 << 20).unwrap();
    let a = root.join("s.tar.zst");
    let (c, _, e) =
        run(&["archive", reference().to_str().unwrap(), "--include", log.to_str().unwrap(), "--out", a.to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("which verify refuses as a decompression bomb") && e.contains("compress it first"), "{e}");
    assert!(!a.exists() && std::fs::read_dir(&root).unwrap().count() == 1, "something was left");
    // a compressible file under the bound is packed and verifies
    std::fs::write(root.join("notes.txt"), "a note\n".repeat(1000)).unwrap();
    let (c, _, e) = run(&[
        "archive",
        reference().to_str().unwrap(),
        "--include",
        root.join("notes.txt").to_str().unwrap(),
        "--out",
        a.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{e}");
    let (c, o, _) = verify(&[a.to_str().unwrap(), "--jobs", "1"]);
    assert_eq!(c, 0, "{o}");
}

#[test]
fn bifurcations_of_a_shard_is_refused_without_blaming_the_version_issue_38() {
    let root = tmp("trust2-shard");
    let spec = root.join("s.toml");
    std::fs::write(&spec, crate::verify::SPEC).unwrap();
    let out = root.join("shard0");
    let (c, _, e) = run(&["run", spec.to_str().unwrap(), "--shard", "0/2", "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(c, 0, "{e}");
    let (c, o, e) = run(&["bifurcations", out.to_str().unwrap()]);
    assert_eq!(c, 2, "{o}{e}");
    assert!(e.contains("shard 0/2 of a run, whose lines are not whole") && e.contains("gearsweep merge"), "{e}");
    assert!(!e.contains("before 2026") && !o.contains("before 2026"), "{o}{e}");
}

/// Runs `args` with the directory last: (exit code, stderr).
fn reader(cmd: &[&str], d: &Path) -> (i32, String) {
    let mut a = cmd.to_vec();
    a.push(d.to_str().unwrap());
    let (c, _, e) = run(&a);
    (c, e)
}

const READERS: [&[&str]; 5] = [
    &["inspect"],
    &["bifurcations"],
    &["report", "--out", "/dev/null/never.html"],
    &["plot", "--kind", "bifurcation", "--out", "/dev/null/never.png"],
    &["verify", "--jobs", "1"],
];

#[test]
fn a_forged_transition_table_is_refused_by_every_reader_issue_38() {
    let d = fig02("trust2-forged");
    let p = d.join("bifurcations.parquet");
    let (b, mut meta) = gearsweep::store::read_parquet(&p).unwrap();
    assert!(b.num_rows() >= 2, "fig02 has transitions");
    meta.retain(|(k, _)| k != "ARROW:schema");
    let plain = std::sync::Arc::new(b.schema().as_ref().clone().with_metadata(std::collections::HashMap::new()));
    let cut = arrow_array::RecordBatch::try_new(plain, b.columns().to_vec()).unwrap().slice(0, b.num_rows() - 1);
    gearsweep::store::write_parquet(&p, &cut, &meta).unwrap();
    restamp(&d, "bifurcations");
    for cmd in READERS {
        let (c, e) = reader(cmd, &d);
        if cmd[0] == "verify" {
            assert_eq!(c, 1, "{cmd:?}");
            continue;
        }
        assert_eq!(c, 1, "{cmd:?}: {e}");
        assert!(e.contains("bifurcations.parquet: its") && e.contains("differ from the"), "{cmd:?}: {e}");
    }
    let a = d.parent().unwrap().join("a.tar.zst");
    let (c, _, e) = run(&["archive", d.to_str().unwrap(), "--out", a.to_str().unwrap()]);
    assert!(c == 1 && e.contains("bifurcations.parquet: its"), "{e}");
    // a merge takes it as an input no more than a base
    let m = d.parent().unwrap().join("merged");
    let (c, _, e) = run(&["merge", d.to_str().unwrap(), "--out", m.to_str().unwrap()]);
    assert!(c != 0 && e.contains("bifurcations.parquet: its"), "{e}");
    // deleted, with its manifest entry: damage, not an old engine
    let d = fig02("trust2-deleted");
    std::fs::remove_file(d.join("bifurcations.parquet")).unwrap();
    edit_manifest(&d, |m| m["files"].as_array_mut().unwrap().retain(|f| f["path"] != "bifurcations.parquet"));
    for cmd in READERS {
        let (c, e) = reader(cmd, &d);
        assert_eq!(c, 1, "{cmd:?}: {e}");
        if cmd[0] != "verify" {
            assert!(e.contains("bifurcations.parquet: missing, and manifest.json does not record it"), "{cmd:?}: {e}");
        }
    }
}

#[test]
fn every_reader_refuses_what_inspect_refuses_issue_38() {
    // a table changed on disk
    let d = fig02("trust2-damaged");
    let p = d.join("spectrum.parquet");
    let mut bytes = std::fs::read(&p).unwrap();
    let k = bytes.len() / 2;
    bytes[k] ^= 1;
    std::fs::write(&p, bytes).unwrap();
    for cmd in READERS {
        let (c, e) = reader(cmd, &d);
        assert_eq!(c, 1, "{cmd:?}: {e}");
        if cmd[0] != "verify" {
            assert!(e.contains("spectrum.parquet: changed"), "{cmd:?}: {e}");
        }
    }
    // the manifest deleted: nothing vouches for the tables
    let d = fig02("trust2-no-manifest");
    std::fs::remove_file(d.join("manifest.json")).unwrap();
    for cmd in READERS {
        let (c, e) = reader(cmd, &d);
        if cmd[0] == "verify" {
            assert_eq!(c, 2, "{e}");
            assert!(e.contains("no manifest.json"), "{e}");
            continue;
        }
        assert_eq!(c, 1, "{cmd:?}: {e}");
        assert!(e.contains("holds runs.parquet but no manifest.json, so nothing vouches for its tables"), "{cmd:?}: {e}");
    }
}

#[test]
fn hostile_names_keep_the_page_whole_issue_38() {
    let root = tmp("trust2-hostile-page");
    let spec = root.join("s.toml");
    let text = crate::verify::SPEC.replace(
        "name = \"verify-small\"",
        "name = \"GS:DATA <!--<script> GS:META\"\ndescription = \"</script><!--<script>GS:DATA /*GS:APP*/ & <b>\"",
    );
    std::fs::write(&spec, text).unwrap();
    let out = root.join("run");
    let (c, _, e) = run(&["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(c, 0, "{e}");
    let (c, _, e) = run(&["report", out.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let plain = copy_of("trust2-plain-page");
    let (c, _, e) = run(&["report", plain.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    let clean = std::fs::read_to_string(plain.join("report.html")).unwrap();
    assert_eq!(html.matches("<script").count(), clean.matches("<script").count(), "a script element too many or too few");
    assert!(!html.contains("<!--<script>"), "the name reached the page unescaped");
    let (meta, _) = crate::report::read_page(&out.join("report.html"));
    assert_eq!(meta["study"]["name"], "GS:DATA <!--<script> GS:META");
    assert_eq!(meta["study"]["description"], "</script><!--<script>GS:DATA /*GS:APP*/ & <b>");
    // the page verifies as the page report writes
    let (c, o, _) = verify(&[out.to_str().unwrap(), "--jobs", "1"]);
    assert!(c == 0 && o.contains("page      report.html: the page"), "{o}");
    // --out replaces a file only with --force
    let page = root.join("page.html");
    std::fs::write(&page, "mine").unwrap();
    let (c, _, e) = run(&["report", out.to_str().unwrap(), "--out", page.to_str().unwrap()]);
    assert!(c == 2 && e.contains("exists; choose another file or pass --force"), "{e}");
    assert_eq!(std::fs::read_to_string(&page).unwrap(), "mine");
    let (c, _, e) = run(&["report", out.to_str().unwrap(), "--out", page.to_str().unwrap(), "--force"]);
    assert_eq!(c, 0, "{e}");
    // and nothing is written into the directory but under plots/ or as its page
    for (cmd, file) in [("report", "other.html"), ("plot", "figure.png")] {
        let o = out.join(file);
        let mut a = vec![cmd, out.to_str().unwrap(), "--out", o.to_str().unwrap()];
        if cmd == "plot" {
            a.extend(["--kind", "bifurcation"]);
        }
        let (c, _, e) = run(&a);
        assert!(c == 2 && e.contains("inside the results directory") && e.contains("plots/"), "{e}");
        assert!(!o.exists());
    }
}

#[test]
fn a_refined_plan_is_held_to_the_limits_from_its_worst_case_issue_38() {
    let root = tmp("trust2-refine");
    let spec = root.join("s.toml");
    std::fs::write(
        &spec,
        "name = \"wide\"\nsystem = \"II\"\n[grid]\nOmega = { from = 1.0, to = 3.0, n = 101 }\nD = { from = 1.4, to = 1.6, n = 101 }\n[refine]\nlevels = 6\n",
    )
    .unwrap();
    let (c, _, e) = run(&["plan", spec.to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("[refine] levels = 6: if every interval splits at every level the run reaches 40972801 jobs (10201 of them on the grid), more than 10^7"), "{e}");
    let (c, o, e) = run(&["plan", spec.to_str().unwrap(), "--force"]);
    assert_eq!(c, 0, "{o}{e}");
}

#[test]
fn smaller_messages_of_the_same_pass_issue_38() {
    // /dev/null is neither a directory nor an archive
    let (c, _, e) = verify(&["/dev/null"]);
    assert!(c == 2 && e.contains("not a results directory (a directory) nor an archive of one"), "{e}");
    // a name that is only an extension
    let d = fig02("trust2-messages");
    let (c, _, e) = run(&["plot", d.to_str().unwrap(), "--kind", "bifurcation", "--out", "/tmp/.csv"]);
    assert!(c == 2 && e.contains("--out /tmp/.csv: names no file"), "{e}");
    // merge's level messages name no flag merge lacks (the shared function says "the base")
    let root = tmp("trust2-resume");
    let spec = root.join("s.toml");
    std::fs::write(&spec, crate::verify::SPEC).unwrap();
    let out = root.join("run");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_gearsweep"))
        .args(["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--lanes", "2", "--quiet"])
        .env("GEARSWEEP_TEST_INTERRUPT_AFTER", "3")
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--lanes 2 --resume"), "the resume hint keeps --lanes: {e}");
}

/// One hostile entry, inserted into a genuine archive.
#[derive(Debug, Clone)]
enum Hostile {
    /// an extension header (L, K, x, g) declaring `size` bytes, `have` of them present
    Extension(u8, u64, usize),
    /// a folder with no file, under plots/ or beside it
    Folder(String),
    /// `n` folders
    Flood(usize),
    /// an entry of another kind (link, device, FIFO, sparse)
    Kind(u8, String),
    /// a file the records do not allow, under a name
    File(String, usize),
}

fn name() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("x/notes.txt".to_string()),
        Just("x/plots/".to_string()),
        Just("x/study.json".to_string()),
        Just("x/../escape".to_string()),
        Just("/abs".to_string()),
        Just("y/other".to_string()),
        "[a-z]{1,200}".prop_map(|s| format!("x/plots/{s}")),
        "[a-z]{1,8}".prop_map(|s| format!("x/{s}/{s}")),
    ]
}

fn hostile() -> impl Strategy<Value = Hostile> {
    prop_oneof![
        (prop::sample::select(vec![b'L', b'K', b'x', b'g']), 0u64..(1 << 34), 0usize..4096)
            .prop_map(|(k, s, h)| Hostile::Extension(k, s, h)),
        name().prop_map(Hostile::Folder),
        (65usize..3000).prop_map(Hostile::Flood),
        (prop::sample::select(vec![b'1', b'2', b'3', b'4', b'6', b'S', b'V', b'M']), name())
            .prop_map(|(k, n)| Hostile::Kind(k, n)),
        (name(), 0usize..10000).prop_map(|(n, s)| Hostile::File(n, s)),
    ]
}

fn insert(entries: &mut Vec<u8>, at_entry: usize, h: &Hostile, sizes: &[usize]) {
    let at: usize = sizes[..at_entry.min(sizes.len())].iter().sum();
    let mut add = Vec::new();
    match h {
        Hostile::Extension(k, size, have) => {
            add.extend(raw_header(b"././@LongLink", tar::EntryType::new(*k), *size));
            add.extend(vec![b'z'; *have]);
            add.resize(add.len().div_ceil(512) * 512, 0);
        }
        Hostile::Folder(n) => {
            add.extend(raw_entry(format!("{}/", n.trim_end_matches('/')).as_bytes(), tar::EntryType::Directory, b""))
        }
        Hostile::Flood(n) => {
            for i in 0..*n {
                add.extend(raw_entry(format!("x/plots/f{i}/").as_bytes(), tar::EntryType::Directory, b""));
            }
        }
        Hostile::Kind(k, n) => add.extend(raw_entry(n.as_bytes(), tar::EntryType::new(*k), b"")),
        Hostile::File(n, size) => add.extend(raw_entry(n.as_bytes(), tar::EntryType::Regular, &vec![7u8; *size])),
    }
    entries.splice(at..at, add);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
    /// Hostile entries anywhere after the index of a genuine archive: verify answers in
    /// bounded memory (2 GiB address space) and time (120 s), never panics or aborts,
    /// and never verifies the archive. Figures under plots/ are allowed files, so a
    /// "file" named like a figure is left out of the mix.
    #[test]
    fn hostile_archives_are_bounded_and_never_verify_issue_38(
        hs in prop::collection::vec(hostile(), 1..4),
        at in prop::collection::vec(2usize..9, 4),
    ) {
        let good = genuine_entries();
        let sizes: Vec<usize> = good.iter().map(|(_, _, d)| 512 + d.len().div_ceil(512) * 512).collect();
        let mut t = tar_of(&good);
        let mut hs = hs;
        hs.retain(|h| !matches!(h, Hostile::File(n, _) if n.starts_with("x/plots/") && gearsweep::sweep::check::is_figure(n)));
        prop_assume!(!hs.is_empty());
        for (h, &a) in hs.iter().zip(&at).rev() {
            insert(&mut t, a, h, &sizes);
        }
        let root = tmp("trust2-prop");
        let a = root.join(format!("h-{}.tar.zst", std::process::id()));
        write_zst(&a, &t);
        let (c, o) = bounded_verify(&a);
        prop_assert!(c == 1 || c == 2, "exit {c}: {hs:?}\n{o}");
        prop_assert!(!o.contains("result    verified"), "{hs:?}\n{o}");
        prop_assert!(!o.contains("panicked"), "{o}");
    }
}

#[test]
fn a_complete_run_resumes_on_a_read_only_file_system_issue_38() {
    if !crate::faults::root_or_skip("a_complete_run_resumes_on_a_read_only_file_system_issue_38", "mounting a tmpfs read-only") {
        return;
    }
    let root = tmp("trust2-readonly");
    let spec = root.join("s.toml");
    std::fs::write(&spec, crate::verify::SPEC).unwrap();
    let mnt = root.join("ro");
    std::fs::create_dir_all(&mnt).unwrap();
    let mount = |opts: &str| {
        let st = std::process::Command::new("mount").args(["-t", "tmpfs", "-o", opts, "tmpfs", mnt.to_str().unwrap()]).output();
        assert!(st.unwrap().status.success(), "cannot mount a test tmpfs as root");
    };
    mount("size=64m");
    let out = mnt.join("run");
    let (c, _, e) = run(&["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(c, 0, "{e}");
    let st = std::process::Command::new("mount").args(["-o", "remount,ro", mnt.to_str().unwrap()]).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let (c, o, e) = run(&["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--resume"]);
    let _ = std::process::Command::new("umount").arg(&mnt).status();
    assert_eq!(c, 0, "{o}{e}");
    assert!(o.contains("already complete: nothing to run"), "{o}{e}");
}

#[test]
fn a_hand_edited_profile_table_is_refused_issue_38() {
    let d = tmp("trust2-profile");
    std::fs::create_dir_all(d.join("profiles")).unwrap();
    std::fs::write(d.join("profiles/p.toml"), "description = \"a test\"\n[params]\nkappa = 0.3\nmu_m = 0.02\n").unwrap();
    let spec = d.join("s.toml");
    std::fs::write(&spec, "profile = \"p\"\nname = \"s\"\nsystem = \"II\"\n").unwrap();
    let s = gearsweep::spec::Spec::load(&spec).unwrap();
    assert!(s.profile.as_ref().unwrap().vouched, "a resolved profile's values carry their digest");
    assert!(s.text.contains("# values sha256 "), "{}", s.text);
    // the stored text parses anywhere, with no profile file
    let again = gearsweep::spec::Spec::parse(Path::new("elsewhere/manifest.json"), &s.text).unwrap();
    assert_eq!(again.hash, s.hash);
    // a value edited by hand: provenance would credit it to the profile file
    let edited = s.text.replace("kappa = 0.3", "kappa = 0.31");
    let e = gearsweep::spec::Spec::parse(Path::new("edited.toml"), &edited).unwrap_err().to_string();
    assert!(e.contains("[profile_values]: its values are not the ones gearsweep wrote for profile \"p\""), "{e}");
    let added = format!("{}gamma = 0.7\n", s.text);
    assert!(gearsweep::spec::Spec::parse(Path::new("added.toml"), &added).is_err(), "a value added by hand");
    // a table from before the digests parses, and nothing vouches for it
    let old: String = s.text.lines().filter(|l| !l.starts_with("# values sha256 ")).map(|l| format!("{l}\n")).collect();
    let o = gearsweep::spec::Spec::parse(Path::new("old.toml"), &old).unwrap();
    assert!(!o.profile.as_ref().unwrap().vouched);
}

#[test]
fn a_full_disk_under_merge_is_a_storage_failure_issue_38() {
    if !crate::faults::root_or_skip("a_full_disk_under_merge_is_a_storage_failure_issue_38", "mounting a size-limited tmpfs") {
        return;
    }
    let root = tmp("trust2-full-merge");
    let spec = root.join("s.toml");
    std::fs::write(&spec, crate::verify::SPEC).unwrap();
    let mut shards = Vec::new();
    for k in 0..2 {
        let out = root.join(format!("s{k}"));
        let (c, _, e) =
            run(&["run", spec.to_str().unwrap(), "--shard", &format!("{k}/2"), "--out", out.to_str().unwrap(), "--quiet"]);
        assert_eq!(c, 0, "{e}");
        shards.push(out.display().to_string());
    }
    let mnt = root.join("full");
    std::fs::create_dir_all(&mnt).unwrap();
    let st = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=1m", "tmpfs", mnt.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(st.status.success(), "cannot mount a test tmpfs as root");
    // fill it
    let _ = std::fs::write(mnt.join("filler"), vec![1u8; 2 << 20]);
    let out = mnt.join("merged");
    let mut a: Vec<&str> = vec!["merge"];
    a.extend(shards.iter().map(String::as_str));
    a.extend(["--out", out.to_str().unwrap()]);
    let (c, _, e) = run(&a);
    let _ = std::process::Command::new("umount").arg(&mnt).status();
    assert_eq!(c, 1, "a full disk is a storage failure, not the user's: {e}");
    assert!(e.contains("No space left on device"), "{e}");
}
