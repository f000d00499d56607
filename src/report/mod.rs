//! `gearsweep report DIR`: one self-contained, interactive HTML page of a results
//! directory. This module writes data and a template, nothing more: the page
//! (`assets/report/report.js`) draws with uPlot, vendored under `assets/report/uplot/`
//! with its licence, and every script, style and datum is inline, so the file opens
//! anywhere without a network.
//!
//! The data: every numeric column of `runs`, `poincare` and `spectrum` (the tables the
//! page draws), as little-endian f64 columns, gzip-compressed and base64-encoded in one
//! `<script type="application/octet-stream">` (the page inflates it with the browser's
//! own `DecompressionStream`); the text columns, the study (from the manifest), the
//! located transitions of `bifurcations.parquet` and the view as JSON. Values keep
//! every bit: what the page shows on hover is the runs row.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use base64::Engine;
use serde_json::{json, Value};

use crate::model::{Params, RunSettings, STATE_NAMES};
use crate::plot::data::{axis_label, err, symbol, Frame, PResult, PlotError, Results};
use crate::plot::PlotFailure;
use crate::spec::initial_index;
use crate::store::manifest::Manifest;

const TEMPLATE: &str = include_str!("../../assets/report/report.html");
const APP: &str = include_str!("../../assets/report/report.js");
const STYLE: &str = include_str!("../../assets/report/report.css");
const UPLOT_JS: &str = include_str!("../../assets/report/uplot/uPlot.iife.min.js");
const UPLOT_CSS: &str = include_str!("../../assets/report/uplot/uPlot.min.css");
/// The vendored uPlot (`assets/report/uplot/`, MIT licence).
pub const UPLOT_VERSION: &str = "1.6.32";

/// The file `report` writes without `--out`, at the top of the results directory
/// (`verify` accepts it there, `archive` packs it).
pub const REPORT_FILE: &str = crate::store::dir::ResultsDir::REPORT;

#[derive(clap::Args, Debug, Clone)]
pub struct ReportArgs {
    /// results directory (of `gearsweep run` or `merge`), or an archive of one
    pub dir: PathBuf,
    /// output file, .html [default: DIR/report.html; required for an archive]
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// What `report` wrote.
pub struct ReportOutput {
    pub path: PathBuf,
    /// size of the page
    pub bytes: u64,
    /// the main view: bifurcation, map, lines or poincare
    pub view: String,
    pub jobs: usize,
    /// the main view's Poincaré rows (all of its selections), or its cells
    pub points: usize,
}

/// Numeric columns packed into one byte string, and where each lies.
#[derive(Default)]
struct Blob {
    bytes: Vec<u8>,
    index: Vec<Value>,
}

impl Blob {
    fn push(&mut self, table: &str, name: &str, v: &[f64]) {
        let offset = self.bytes.len() / 8;
        self.bytes.reserve(v.len() * 8);
        for x in v {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
        self.index.push(json!({ "table": table, "name": name, "offset": offset, "len": v.len() }));
    }

    fn frame(&mut self, table: &str, f: &Frame, skip: &[&str]) {
        for (name, v) in &f.num {
            if !skip.contains(&name.as_str()) {
                self.push(table, name, v);
            }
        }
    }

    /// gzip, then base64.
    fn encode(&self) -> Result<String, String> {
        let mut z = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::new(6));
        z.write_all(&self.bytes).and_then(|()| z.flush()).map_err(|e| e.to_string())?;
        let gz = z.finish().map_err(|e| e.to_string())?;
        Ok(base64::engine::general_purpose::STANDARD.encode(gz))
    }
}

/// A number as JSON: null where not finite.
fn num(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

/// Writes the report of the results directory `dir` to `out`.
pub fn report(dir: &Path, out: &Path) -> Result<ReportOutput, PlotFailure> {
    let usage = |e: PlotError| PlotFailure::Usage(e.0);
    let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ext != "html" && ext != "htm" {
        return Err(PlotFailure::Usage(format!("--out {}: the file must end in .html", out.display())));
    }
    let res = Results::open(dir).map_err(usage)?;
    let manifest = Manifest::read(dir).map_err(PlotFailure::Usage)?;
    let page = build(&res, manifest.as_ref()).map_err(usage)?;
    let html = fill(&page.meta, &page.data).map_err(PlotFailure::Storage)?;
    let parent = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !parent.is_dir() {
        return Err(PlotFailure::Usage(format!("--out {}: the directory {} does not exist", out.display(), parent.display())));
    }
    crate::store::write_text(out, &html).map_err(|e| PlotFailure::Storage(e.to_string()))?;
    Ok(ReportOutput {
        path: out.to_path_buf(),
        bytes: html.len() as u64,
        view: page.view,
        jobs: res.runs.rows,
        points: page.points,
    })
}

struct Page {
    meta: Value,
    data: String,
    view: String,
    points: usize,
}

/// The template with its styles, scripts and data in place.
fn fill(meta: &Value, data: &str) -> Result<String, String> {
    // inside <script>, "</" would end the element: JSON may write it as "<\/"
    let meta = serde_json::to_string(meta).map_err(|e| e.to_string())?.replace("</", "<\\/");
    let mut html = TEMPLATE.to_string();
    for (key, value) in [
        ("/*GS:UPLOT_CSS*/", UPLOT_CSS),
        ("/*GS:STYLE*/", STYLE),
        ("/*GS:UPLOT_JS*/", UPLOT_JS),
        ("/*GS:APP*/", APP),
        ("GS:META", meta.as_str()),
        ("GS:DATA", data),
    ] {
        let Some(at) = html.find(key) else {
            return Err(format!("the report template has no {key}"));
        };
        html.replace_range(at..at + key.len(), value);
    }
    Ok(html)
}

/// The grid axes a view may use: the first column of each axis with more than one value.
fn varying(res: &Results) -> Vec<String> {
    let jobs: Vec<u64> = res.row_of.keys().copied().collect();
    res.varying_axes(&jobs, &[])
}

fn build(res: &Results, manifest: Option<&Manifest>) -> PResult<Page> {
    if res.runs.rows == 0 {
        return err(format!("{}: runs.parquet has no rows", res.dir.display()));
    }
    let spec = &res.spec;
    let poincare = res.table("poincare")?;
    let spectrum = res.table("spectrum")?;
    let bif = res.table("bifurcations")?;
    let varying = varying(res);
    let initial: Vec<String> = varying.iter().filter(|c| initial_index(c).is_some()).cloned().collect();
    let direction = res.runs.text.get("direction");
    let both = |d: &str| direction.is_some_and(|v| v.iter().any(|x| x.as_deref() == Some(d)));
    let hysteresis = both("up") && both("down");
    let has_poincare = poincare.rows > 0;
    // the main view: the choice `run` prints as "draw it"
    let (view, map_axes): (&str, Option<(String, String)>) = if initial.len() >= 2 {
        ("map", Some((initial[0].clone(), initial[1].clone())))
    } else if varying.len() >= 2 && !has_poincare {
        ("map", Some((varying[0].clone(), varying[1].clone())))
    } else if has_poincare && !varying.is_empty() {
        ("bifurcation", (varying.len() >= 2).then(|| (varying[0].clone(), varying[1].clone())))
    } else if has_poincare {
        ("poincare", None)
    } else if !varying.is_empty() {
        ("lines", (varying.len() >= 2).then(|| (varying[0].clone(), varying[1].clone())))
    } else {
        ("table", None)
    };
    let mut blob = Blob::default();
    blob.frame("runs", &res.runs, &[]);
    if let Some((x, y)) = &map_axes {
        let jobs: Vec<u64> = res.runs.col("job_id").unwrap_or(&[]).iter().map(|&j| j as u64).collect();
        let (cx, cy) = (crate::plot::job_cells(res, &jobs, x), crate::plot::job_cells(res, &jobs, y));
        blob.push("cells", "x_lo", &cx.iter().map(|c| c.0).collect::<Vec<_>>());
        blob.push("cells", "x_hi", &cx.iter().map(|c| c.1).collect::<Vec<_>>());
        blob.push("cells", "y_lo", &cy.iter().map(|c| c.0).collect::<Vec<_>>());
        blob.push("cells", "y_hi", &cy.iter().map(|c| c.1).collect::<Vec<_>>());
    }
    blob.frame("poincare", &poincare, &[]);
    blob.frame("spectrum", &spectrum, &[]);
    let data = blob.encode().map_err(|e| PlotError(format!("the report's data: {e}")))?;

    let mut labels = BTreeMap::new();
    for name in res.runs.num.keys().chain(poincare.num.keys()).chain(spectrum.num.keys()) {
        labels.insert(name.clone(), json!({ "symbol": symbol(name), "label": axis_label(name) }));
    }
    let text: BTreeMap<&str, &Vec<Option<String>>> = ["motion", "status", "direction", "message", "system"]
        .into_iter()
        .filter_map(|c| res.runs.text.get(c).map(|v| (c, v)))
        .collect();
    let axes: Vec<Value> = spec
        .axes
        .iter()
        .map(|a| {
            json!({
                "label": a.label,
                "column": a.columns[0].0,
                "columns": a.columns.iter().map(|(n, _)| n).collect::<Vec<_>>(),
                "values": a.columns[0].1.iter().map(|&x| num(x)).collect::<Vec<_>>(),
                "varies": varying.contains(&a.columns[0].0),
            })
        })
        .collect();
    let study = match manifest {
        Some(m) => json!({
            "name": m.spec_name,
            "description": m.description,
            "system": m.system,
            "spec_toml": m.spec_toml,
            "spec_hash": m.spec_hash,
            "engine_version": m.engine_version,
            "git_commit": m.git_commit,
            "model_version": m.model_version,
            "jobs": m.jobs,
            "shard": m.shard,
            "status_counts": m.status_counts,
            "wall_time_s": m.wall_time_s,
            "threads": m.threads,
            "command": m.command,
        }),
        None => json!({
            "name": spec.name, "description": spec.description, "system": spec.system.as_str(),
            "spec_toml": spec.text, "spec_hash": spec.hash, "jobs": res.runs.rows,
        }),
    };
    let profile = spec.profile.as_ref().map(|p| p.name.clone());
    let points = match view {
        "map" => res.runs.rows,
        "bifurcation" | "poincare" => poincare.rows,
        _ => res.runs.rows,
    };
    let meta = json!({
        "format": 1,
        "study": study,
        "profile": profile,
        "view": view,
        "map_axes": map_axes.as_ref().map(|(x, y)| [x, y]),
        "hysteresis": hysteresis,
        "refined": spec.refine.is_some(),
        "axes": axes,
        "columns": blob.index,
        "rows": { "runs": res.runs.rows, "poincare": poincare.rows, "spectrum": spectrum.rows },
        "text": text,
        "labels": labels,
        "state": STATE_NAMES,
        "motion_categories": crate::plot::MOTION_CATEGORIES.iter().map(|(l, c)| json!([l, [c.0, c.1, c.2]])).collect::<Vec<_>>(),
        "palette": (0..10).map(|i| { let c = crate::plot::draw::palette(i); json!([c.0, c.1, c.2]) }).collect::<Vec<_>>(),
        "bifurcations": frame_rows(&bif),
        "rerun": rerun(res),
        "uplot": UPLOT_VERSION,
        "generator": format!("gearsweep {}", env!("CARGO_PKG_VERSION")),
    });
    Ok(Page { meta, data, view: view.to_string(), points })
}

/// A small table as a list of row objects (numbers null where not finite).
fn frame_rows(f: &Frame) -> Vec<Value> {
    (0..f.rows)
        .map(|r| {
            let mut o = serde_json::Map::new();
            for (k, v) in &f.num {
                o.insert(k.clone(), num(v[r]));
            }
            for (k, v) in &f.text {
                o.insert(k.clone(), v[r].clone().map_or(Value::Null, Value::String));
            }
            Value::Object(o)
        })
        .collect()
}

/// What re-runs one job alone: `gearsweep single --system S` with `--set NAME=VALUE`
/// for every parameter and run setting that differs from the built-in default, those
/// equal in every job (`base`) and those that vary (`vary`, whose values the page reads
/// from the job's runs row), and the spec's output flags.
fn rerun(res: &Results) -> Value {
    let p = Params::default();
    let r = RunSettings::default();
    let mut base = Vec::new();
    let mut vary = Vec::new();
    let names = Params::NAMES.iter().map(|&n| (n, p.get(n))).chain(RunSettings::NAMES.iter().map(|&n| (n, r.get(n))));
    for (name, default) in names {
        let Some(col) = res.runs.col(name) else { continue };
        let first = col[0];
        if col.iter().all(|x| x.to_bits() == first.to_bits()) {
            if Some(first) != default && first.is_finite() {
                base.push(format!("--set {name}={first}"));
            }
        } else {
            vary.push(name);
        }
    }
    let o = &res.spec.outputs;
    let mut flags = Vec::new();
    if !o.lyapunov {
        flags.push("--no-lyapunov".to_string());
    }
    if o.lyapunov_spectrum > 0 {
        flags.push(format!("--lyapunov-spectrum {}", o.lyapunov_spectrum));
    }
    json!({
        "system": res.spec.system.as_str(),
        "base": base,
        "vary": vary,
        "flags": flags,
        "seeded": res.spec.seed_from_previous,
    })
}
