//! `gearsweep report` (issue 28): one self-contained page per results directory, for
//! every quick spec's kind; its data is the tables' rows bit for bit; verify accepts it,
//! archive packs it and a report of an archive works; bad requests exit 2 and write
//! nothing. The page in a real browser: `tests/browser/report_test.py` (run by `.ci/run`).

use crate::common::{bin, tmp};
use crate::plot::dir;
use base64::Engine;
use gearsweep::plot::data::Frame;
use gearsweep::store::read_parquet;
use serde_json::Value;
use std::io::Read;
use std::path::Path;

fn report(args: &[&str]) -> (i32, String) {
    let o = bin().arg("report").args(args).output().unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// The text between `open` and the next `</script>`.
fn element<'a>(html: &'a str, open: &str) -> &'a str {
    let a = html.find(open).unwrap_or_else(|| panic!("no {open}")) + open.len();
    let b = html[a..].find("</script>").expect("a closing tag") + a;
    &html[a..b]
}

/// The page's meta JSON and its columns, (table, name) → values.
pub(crate) fn read_page(path: &Path) -> (Value, std::collections::BTreeMap<(String, String), Vec<f64>>) {
    let html = std::fs::read_to_string(path).unwrap();
    // self-contained: nothing fetched, nothing linked
    for bad in ["<script src", "<link", "@import", "src=\"http", "href=\"http", "url(http", "fetch(", "XMLHttpRequest"] {
        assert!(!html.contains(bad), "{}: holds {bad:?}", path.display());
    }
    let meta: Value = serde_json::from_str(element(&html, "<script type=\"application/json\" id=\"gs-meta\">")).unwrap();
    let b64 = element(&html, "<script type=\"application/octet-stream\" id=\"gs-data\">").trim();
    let gz = base64::engine::general_purpose::STANDARD.decode(b64).unwrap();
    let mut raw = Vec::new();
    flate2::read::GzDecoder::new(&gz[..]).read_to_end(&mut raw).unwrap();
    assert_eq!(raw.len() % 8, 0);
    let all: Vec<f64> = raw.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect();
    let mut cols = std::collections::BTreeMap::new();
    for c in meta["columns"].as_array().unwrap() {
        let (o, n) = (c["offset"].as_u64().unwrap() as usize, c["len"].as_u64().unwrap() as usize);
        cols.insert((c["table"].as_str().unwrap().to_string(), c["name"].as_str().unwrap().to_string()), all[o..o + n].to_vec());
    }
    (meta, cols)
}

/// A copy of a quick spec's results (its files), so that writing a report into it does
/// not race the plot tests reading the shared directory.
fn copy_of(name: &str) -> std::path::PathBuf {
    let to = tmp(&format!("report-{name}"));
    for e in std::fs::read_dir(dir(name)).unwrap() {
        let e = e.unwrap();
        let n = e.file_name();
        if e.file_type().unwrap().is_file() && !n.to_string_lossy().contains(".tmp-") && n != "report.html" {
            std::fs::copy(e.path(), to.join(n)).unwrap();
        }
    }
    to
}

fn frame(d: &Path, table: &str) -> Frame {
    let p = d.join(format!("{table}.parquet"));
    if !p.exists() {
        return Frame::default();
    }
    Frame::from_batch(&read_parquet(&p).unwrap().0)
}

/// Every quick spec: the report is written, names the main view of its kind, and holds
/// every numeric column of runs, poincare and spectrum bit for bit (NaN where null).
#[test]
fn every_quick_spec_reports_its_tables_bit_for_bit() {
    let views = [
        ("basin_xh_dxh", "map"),
        ("fig02_bifurcation", "bifurcation"),
        ("fig10_12_system_iii_D", "bifurcation"),
        ("fig13_15_wear_rounds", "poincare"),
        ("fig16_flash_speed", "map"),
        ("fig18_rms_mu_m", "map"),
        ("fig19_22_damping", "bifurcation"),
        ("hysteresis_omega", "bifurcation"),
        ("map_omega_D", "map"),
        ("map_omega_D_refined", "map"),
        ("system_i_D", "bifurcation"),
        ("table1_mean_force", "bifurcation"),
    ];
    for (name, view) in views {
        let d = &copy_of(name);
        let out = d.join("report.html");
        let _ = std::fs::remove_file(&out);
        let (code, msg) = report(&[d.to_str().unwrap()]);
        assert_eq!(code, 0, "{name}: {msg}");
        assert!(msg.contains(&format!("{view} view")), "{name}: {msg}");
        let (meta, cols) = read_page(&out);
        assert_eq!(meta["view"], view, "{name}");
        for table in ["runs", "poincare", "spectrum"] {
            let f = frame(d, table);
            assert_eq!(meta["rows"][table].as_u64().unwrap() as usize, f.rows, "{name}: {table} rows");
            for (col, want) in &f.num {
                let got = cols.get(&(table.to_string(), col.clone())).unwrap_or_else(|| panic!("{name}: no {table}.{col}"));
                assert_eq!(got.len(), want.len(), "{name}: {table}.{col}");
                for (g, w) in got.iter().zip(want) {
                    assert!(g.to_bits() == w.to_bits() || (g.is_nan() && w.is_nan()), "{name}: {table}.{col}: {g} ≠ {w}");
                }
            }
        }
        let runs = frame(d, "runs");
        for t in ["motion", "status"] {
            let page: Vec<Option<String>> = serde_json::from_value(meta["text"][t].clone()).unwrap();
            assert_eq!(&page, runs.text.get(t).unwrap(), "{name}: {t}");
        }
        let bif = frame(d, "bifurcations");
        assert_eq!(meta["bifurcations"].as_array().unwrap().len(), bif.rows, "{name}: bifurcations rows");
        if view == "map" {
            // a cell per job, holding its grid point
            let [x, y] = [0, 1].map(|i| meta["map_axes"][i].as_str().unwrap().to_string());
            for (c, lo, hi) in [(&x, "x_lo", "x_hi"), (&y, "y_lo", "y_hi")] {
                let (lo, hi) = (&cols[&("cells".into(), lo.into())], &cols[&("cells".into(), hi.into())]);
                // (the x0_* columns of a basin are the initial_state entries, as plot reads them)
                let runs = gearsweep::plot::data::Results::open(d).unwrap().runs;
                for (r, v) in runs.col(c).unwrap().iter().enumerate() {
                    assert!(lo[r] < *v && *v < hi[r], "{name}: job row {r}: {c} = {v} outside its cell [{}, {}]", lo[r], hi[r]);
                }
            }
        }
        assert_eq!(meta["hysteresis"], name == "hysteresis_omega", "{name}");
    }
}

/// verify accepts the page beside the tables, archive packs it, verify reads the
/// archive, and a report of the archive needs --out (the default would be inside it).
#[test]
fn a_report_verifies_archives_and_reports_an_archive() {
    let d = &copy_of("fig02_bifurcation");
    let (code, msg) = report(&[d.to_str().unwrap()]);
    assert_eq!(code, 0, "{msg}");
    let o = bin().args(["verify", d.to_str().unwrap(), "--jobs", "2"]).output().unwrap();
    assert!(o.status.success(), "verify: {}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    let t = tmp("report-archive");
    let archive = t.join("f2.tar.zst");
    let o = bin().args(["archive", d.to_str().unwrap(), "--out", archive.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "archive: {}", String::from_utf8_lossy(&o.stderr));
    let names: Vec<String> = {
        let f = std::fs::File::open(&archive).unwrap();
        let mut a = tar::Archive::new(zstd::Decoder::new(f).unwrap());
        a.entries().unwrap().map(|e| e.unwrap().path().unwrap().to_string_lossy().into_owned()).collect()
    };
    assert!(names.iter().any(|n| n.ends_with("/report.html")), "{names:?}");
    let o = bin().args(["verify", archive.to_str().unwrap(), "--jobs", "2"]).output().unwrap();
    assert!(o.status.success(), "verify archive: {}", String::from_utf8_lossy(&o.stdout));
    let (code, msg) = report(&[archive.to_str().unwrap()]);
    assert_eq!(code, 2, "{msg}");
    assert!(msg.contains("an archive") && msg.contains("--out FILE.html"), "{msg}");
    let page = t.join("f2.html");
    let (code, msg) = report(&[archive.to_str().unwrap(), "--out", page.to_str().unwrap()]);
    assert_eq!(code, 0, "{msg}");
    let (meta, _) = read_page(&page);
    assert_eq!(meta["view"], "bifurcation");
    assert_eq!(meta["study"]["name"], "fig02_bifurcation_quick");
    // a directory where the page would go is not a report: verify names it
    std::fs::remove_file(d.join("report.html")).unwrap();
    std::fs::create_dir(d.join("report.html")).unwrap();
    let fake = d;
    let o = bin().args(["verify", fake.to_str().unwrap(), "--jobs", "1"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stdout).contains("report.html: not recorded"), "{}", String::from_utf8_lossy(&o.stdout));
}

#[test]
fn bad_report_requests_exit_2_and_write_nothing() {
    let d = dir("system_i_D");
    let t = tmp("report-bad");
    let cases: [(Vec<String>, &str); 4] = [
        (vec![t.join("nothing").display().to_string()], "not a results directory"),
        (vec![d.display().to_string(), "--out".into(), t.join("r.png").display().to_string()], "must end in .html"),
        (vec![d.display().to_string(), "--out".into(), t.join("no/such/r.html").display().to_string()], "does not exist"),
        (vec![t.display().to_string()], "not a results directory"),
    ];
    for (args, says) in cases {
        let a: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
        let (code, msg) = report(&a);
        assert_eq!(code, 2, "{args:?}: {msg}");
        assert!(msg.contains(says), "{args:?}: {msg:?} lacks {says:?}");
    }
    let left: Vec<_> = std::fs::read_dir(&t).unwrap().collect();
    assert!(left.is_empty(), "{left:?}");
}
