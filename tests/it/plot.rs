//! The paper's quick specs (sweeps/paper/quick) run, and every plot kind renders from
//! them (issue 5): the PNG decodes, has the asked size and is not blank; SVG by extension;
//! the Markdown table equals the Parquet values; bad plot requests exit 2 and write nothing.

use crate::common::bin;

use arrow_array::Array;
use gearsweep::store::read_parquet;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs every quick spec once (shared by the tests of this file); name → results dir.
fn quick() -> &'static BTreeMap<String, PathBuf> {
    static DIRS: OnceLock<BTreeMap<String, PathBuf>> = OnceLock::new();
    DIRS.get_or_init(|| {
        let base = std::env::temp_dir().join(format!("gearsweep-plot-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let mut out = BTreeMap::new();
        let mut specs: Vec<PathBuf> = std::fs::read_dir(root().join("sweeps/paper/quick"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        specs.sort();
        assert!(specs.len() >= 12, "expected a quick spec per study, found {}", specs.len());
        for spec in specs {
            let name = spec.file_stem().unwrap().to_string_lossy().to_string();
            let dir = base.join(&name);
            let o = bin().args(["run", spec.to_str().unwrap(), "--out", dir.to_str().unwrap(), "--quiet"]).output().unwrap();
            assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
            // every job of a paper study must finish
            let (runs, _) = read_parquet(&dir.join("runs.parquet")).unwrap();
            let st = runs.column_by_name("status").unwrap();
            let st = st.as_any().downcast_ref::<arrow_array::StringArray>().unwrap();
            for i in 0..st.len() {
                assert_eq!(st.value(i), "ok", "{name}: job {i} stopped");
            }
            out.insert(name, dir);
        }
        out
    })
}

pub(crate) fn dir(name: &str) -> &'static Path {
    quick().get(name).unwrap_or_else(|| panic!("no quick spec {name}"))
}

fn plot(d: &Path, args: &[&str]) -> Output {
    bin().arg("plot").arg(d).args(args).output().unwrap()
}

/// Renders and checks a PNG: exists, decodes, has the asked size, is not blank.
fn png(d: &Path, file: &str, args: &[&str]) {
    let out = d.join("plots").join("figs").join(file);
    let mut a: Vec<&str> = args.to_vec();
    let o = out.to_str().unwrap().to_string();
    a.extend(["--out", &o, "--size", "640x480"]);
    let r = plot(d, &a);
    assert!(r.status.success(), "plot {args:?}: {}", String::from_utf8_lossy(&r.stderr));
    let img = image::open(&out).unwrap_or_else(|e| panic!("{file}: does not decode: {e}")).to_rgb8();
    assert_eq!(img.dimensions(), (640, 480), "{file}");
    let white = img.pixels().filter(|p| p.0 == [255, 255, 255]).count();
    let coloured = img.pixels().filter(|p| {
        let [r, g, b] = p.0;
        r.abs_diff(g) > 40 || g.abs_diff(b) > 40 || r.abs_diff(b) > 40
    });
    let n = img.pixels().count();
    assert!(white < n * 99 / 100, "{file}: blank ({white} of {n} white)");
    assert!(coloured.count() > 200, "{file}: no data drawn (no coloured pixels)");
}

#[test]
fn every_kind_renders_from_the_quick_specs() {
    let sid = dir("system_i_D");
    png(sid, "backlash.png", &["--kind", "backlash"]);
    png(sid, "phase.png", &["--kind", "phase", "--select", "D=1.43"]);
    png(sid, "mesh.png", &["--kind", "mesh"]);
    png(sid, "flash.png", &["--kind", "mesh", "--y", "flash_K"]);
    png(sid, "stiffness.png", &["--kind", "mesh", "--y", "stiffness"]);
    png(sid, "wear.png", &["--kind", "wear"]);
    let f2 = dir("fig02_bifurcation");
    png(f2, "bif.png", &["--kind", "bifurcation"]);
    png(f2, "spec3d.png", &["--kind", "spectrum3d"]);
    let f10 = dir("fig10_12_system_iii_D");
    png(f10, "poincare.png", &["--kind", "poincare"]);
    png(f10, "timeseries.png", &["--kind", "timeseries", "--select", "D=1.6"]);
    let f13 = dir("fig13_15_wear_rounds");
    png(f13, "rounds.png", &["--kind", "wear", "--x", "round"]);
    png(f13, "phase_k.png", &["--kind", "phase", "--select", "k=0..10"]);
    let f16 = dir("fig16_flash_speed");
    png(f16, "lines.png", &["--kind", "lines", "--y", "flash_at_mean_force_K"]);
    let f18 = dir("fig18_rms_mu_m");
    png(f18, "rms.png", &["--kind", "lines", "--x", "mu_m", "--y", "rms_xh"]);
    let f19 = dir("fig19_22_damping");
    png(f19, "bif_zeta.png", &["--kind", "bifurcation", "--select", "zeta=0.05"]);
    png(f19, "poincare_zeta.png", &["--kind", "poincare", "--select", "Omega=2.5"]);
}

#[test]
fn svg_by_extension_with_embedded_text() {
    let d = dir("fig18_rms_mu_m");
    let out = d.join("plots").join("rms.svg");
    let r = plot(d, &["--kind", "lines", "--x", "mu_m", "--y", "rms_xh", "--out", out.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(svg.starts_with("<svg"), "not an SVG");
    assert!(svg.contains("fig18_rms_mu_m_quick: lines"), "title missing");
    assert!(svg.contains("D = 1.43") && svg.contains("D = 1.6"), "legend missing");
}

#[test]
fn selection_narrows_series_and_rows() {
    // One D of three: the legend disappears (one series), so the figure differs.
    let d = dir("system_i_D");
    let one = d.join("plots").join("sel_one.png");
    let all = d.join("plots").join("sel_all.png");
    assert!(plot(d, &["--kind", "poincare", "--select", "D=1.5", "--out", one.to_str().unwrap()]).status.success());
    assert!(plot(d, &["--kind", "poincare", "--out", all.to_str().unwrap()]).status.success());
    assert_ne!(std::fs::read(&one).unwrap(), std::fs::read(&all).unwrap());
    // the reported point counts: 60 recorded periods per job in the quick spec
    let r = plot(d, &["--kind", "poincare", "--select", "D=1.5", "--select", "k=10..20", "--out", one.to_str().unwrap()]);
    let msg = String::from_utf8_lossy(&r.stderr);
    assert!(msg.contains(": 10 points"), "{msg}");
    let r = plot(d, &["--kind", "poincare", "--out", all.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&r.stderr).contains(": 180 points"));
}

/// Parses a Markdown table (rows starting with '|', after the header and rule).
fn parse_md(md: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let rows: Vec<Vec<String>> = md
        .lines()
        .filter(|l| l.starts_with('|'))
        .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect())
        .collect();
    (rows[0].clone(), rows[2..].to_vec())
}

fn runs_column(d: &Path, name: &str) -> Vec<f64> {
    let (runs, _) = read_parquet(&d.join("runs.parquet")).unwrap();
    let c = runs.column_by_name(name).unwrap();
    let c = c.as_any().downcast_ref::<arrow_array::Float64Array>().unwrap();
    (0..c.len()).map(|i| c.value(i)).collect()
}

#[test]
fn markdown_table_matches_parquet() {
    let d = dir("table1_mean_force");
    let r = plot(d, &["--kind", "table", "--y", "mean_force_N"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let md = String::from_utf8(r.stdout).unwrap();
    let (head, rows) = parse_md(&md);
    assert_eq!(head, ["Omega", "mean_force_N"]);
    let (omega, force) = (runs_column(d, "Omega"), runs_column(d, "mean_force_N"));
    assert_eq!(rows.len(), omega.len());
    for (row, (o, f)) in rows.iter().zip(omega.iter().zip(&force)) {
        let (ro, rf): (f64, f64) = (row[0].parse().unwrap(), row[1].parse().unwrap());
        assert!((ro - o).abs() <= 1e-9, "{ro} vs {o}");
        assert!((rf - f).abs() <= 1e-5 * f.abs(), "{rf} vs {f} (6 significant digits)");
    }
    // --transpose: the paper's layout, one column per Ω, the same values.
    let r = plot(d, &["--kind", "table", "--y", "mean_force_N", "--transpose"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (head, rows) = parse_md(&String::from_utf8(r.stdout).unwrap());
    assert_eq!(head.len(), omega.len() + 1);
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0][0], "mean_force_N");
    for (i, (o, f)) in omega.iter().zip(&force).enumerate() {
        let (ho, cf): (f64, f64) = (head[i + 1].parse().unwrap(), rows[0][i + 1].parse().unwrap());
        assert!((ho - o).abs() <= 1e-9 && (cf - f).abs() <= 1e-5 * f.abs(), "{ho} {cf} vs {o} {f}");
    }
    // A second axis becomes the columns; --out writes the same Markdown.
    let d = dir("fig18_rms_mu_m");
    let out = d.join("plots").join("rms.md");
    let r = plot(d, &["--kind", "table", "--x", "mu_m", "--y", "rms_xh", "--out", out.to_str().unwrap()]);
    assert!(r.status.success());
    let md = std::fs::read_to_string(&out).unwrap();
    let printed = plot(d, &["--kind", "table", "--x", "mu_m", "--y", "rms_xh"]).stdout;
    assert_eq!(md, String::from_utf8(printed).unwrap());
    let (head, rows) = parse_md(&md);
    assert_eq!(head, ["mu_m", "D = 1.43", "D = 1.5", "D = 1.6"]);
    let (dd, mu, rms) = (runs_column(d, "D"), runs_column(d, "mu_m"), runs_column(d, "rms_xh"));
    for i in 0..dd.len() {
        let col = 1 + [1.43, 1.5, 1.6].iter().position(|x| (x - dd[i]).abs() < 1e-12).unwrap();
        let row = rows.iter().find(|r| (r[0].parse::<f64>().unwrap() - mu[i]).abs() < 1e-9).unwrap();
        let v: f64 = row[col].parse().unwrap();
        assert!((v - rms[i]).abs() <= 1e-5 * rms[i].abs(), "{v} vs {}", rms[i]);
    }
}

/// A bad request exits 2 with one message naming the problem, and writes no file.
fn refused(d: &Path, args: &[&str], says: &[&str]) {
    let out = d.join("plots").join("refused.png");
    let _ = std::fs::remove_file(&out);
    let mut a: Vec<&str> = args.to_vec();
    let o = out.to_str().unwrap().to_string();
    if !args.contains(&"--out") {
        a.extend(["--out", &o]);
    }
    let r = plot(d, &a);
    let msg = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{args:?}: {msg}");
    for s in says {
        assert!(msg.contains(s), "{args:?}: message {msg:?} lacks {s:?}");
    }
    assert!(!out.exists(), "{args:?} wrote a file");
    let leftovers: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

#[test]
fn bad_plot_requests_exit_2_and_write_nothing() {
    let d = dir("system_i_D");
    refused(d, &["--kind", "scatter"], &["invalid value", "bifurcation"]);
    refused(d, &["--kind", "poincare", "--select", "Dd=1.43"], &["no column Dd", "did you mean D"]);
    refused(d, &["--kind", "poincare", "--select", "D=1.44"], &["no run matches", "1.43, 1.5, 1.6"]);
    refused(d, &["--kind", "poincare", "--select", "D"], &["COLUMN=VALUE"]);
    refused(d, &["--kind", "poincare", "--select", "k=5..2"], &["LOW < HIGH"]);
    refused(d, &["--kind", "lines"], &["needs --y"]);
    refused(d, &["--kind", "lines", "--y", "rms_hx"], &["no numeric runs column rms_hx", "did you mean"]);
    refused(d, &["--kind", "poincare", "--y", "zz"], &["no numeric column zz"]);
    refused(d, &["--kind", "spectrum3d"], &["no spectrum rows", "set spectrum = true"]);
    refused(d, &["--kind", "wear", "--x", "round"], &["no rounds rows", "only System III"]);
    refused(d, &["--kind", "poincare", "--size", "10x10"], &["--size 10x10", "WIDTHxHEIGHT"]);
    refused(d, &["--kind", "poincare", "--out", "x.jpg"], &["must end in .png or .svg"]);
    refused(d, &["--kind", "poincare", "--x", "zz", "--out", "x.gif"], &["must end in"]);
    let f19 = dir("fig19_22_damping");
    refused(f19, &["--kind", "poincare"], &["45 runs would each be a series", "--select"]);
    refused(f19, &["--kind", "spectrum3d"], &["no spectrum rows"]);
    let f2 = dir("fig02_bifurcation");
    refused(f2, &["--kind", "bifurcation", "--x", "Omegaa"], &["--x Omegaa", "grid axes: Omega"]);
    let empty = std::env::temp_dir().join(format!("gearsweep-plot-empty-{}", std::process::id()));
    std::fs::create_dir_all(&empty).unwrap();
    refused(&empty, &["--kind", "poincare"], &["not a results directory"]);
}

/// `--out FILE.csv` writes the data behind the figure: every plotted point once, in
/// full precision (the runs values come back bit for bit), and one row per map cell.
#[test]
fn csv_output_is_the_plotted_data() {
    let d = dir("fig18_rms_mu_m");
    let out = d.join("plots").join("rms.csv");
    let r = plot(d, &["--kind", "lines", "--x", "mu_m", "--y", "rms_xh", "--out", out.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("panel,x_label,y_label,series,x,y"));
    // the last two fields of a row are x and y (labels are quoted and may hold commas)
    let mut got: Vec<(u64, u64)> = lines
        .map(|l| {
            let f: Vec<&str> = l.rsplitn(3, ',').collect();
            (f[1].parse::<f64>().unwrap().to_bits(), f[0].parse::<f64>().unwrap().to_bits())
        })
        .collect();
    let (runs, _) = read_parquet(&d.join("runs.parquet")).unwrap();
    let col = |n: &str| runs.column_by_name(n).unwrap().as_any().downcast_ref::<arrow_array::Float64Array>().unwrap().clone();
    let (mu, rms) = (col("mu_m"), col("rms_xh"));
    let mut want: Vec<(u64, u64)> = (0..runs.num_rows()).map(|i| (mu.value(i).to_bits(), rms.value(i).to_bits())).collect();
    got.sort_unstable();
    want.sort_unstable();
    assert_eq!(got, want, "every job's (μm, rms) once, bit for bit");
    // a map: one row per job
    let map = d.join("plots").join("map.csv");
    let r = plot(d, &["--kind", "map", "--x", "mu_m", "--y", "D", "--color", "rms_xh", "--out", map.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(&map).unwrap();
    assert!(text.starts_with("x_low,x_high,y_low,y_high,value\n"));
    assert_eq!(text.lines().count(), runs.num_rows() + 1);
}
