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
use serde::Serialize;
use serde_json::Value;

use crate::model::{Params, RunSettings, STATE_NAMES};
use crate::observe::transitions::Kind;
use crate::plot::data::{axis_label, err, symbol, Frame, PResult, PlotError, Results};
use crate::plot::{style, PlotFailure};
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
    /// replace an existing --out file (DIR/report.html, the directory's own page, is
    /// always written again)
    #[arg(long)]
    pub force: bool,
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
    index: Vec<ColumnAt>,
}

/// Where one column lies in the blob (in f64s).
#[derive(Serialize)]
struct ColumnAt {
    table: &'static str,
    name: String,
    offset: usize,
    len: usize,
}

impl Blob {
    fn push(&mut self, table: &'static str, name: &str, v: &[f64]) {
        let offset = self.bytes.len() / 8;
        self.bytes.reserve(v.len() * 8);
        for x in v {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
        self.index.push(ColumnAt { table, name: name.to_string(), offset, len: v.len() });
    }

    fn frame(&mut self, table: &'static str, f: &Frame, skip: &[&str]) {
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
    finite(x).map_or(Value::Null, Value::from)
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

fn rgb(c: style::Rgb) -> [u8; 3] {
    [c.0, c.1, c.2]
}

/// The page's metadata: everything `assets/report/report.js` reads as `meta`, so the
/// contract between this module and the page is this type (the numbers are in the blob).
#[derive(Serialize)]
struct Meta<'a> {
    format: u32,
    study: Study<'a>,
    profile: Option<&'a str>,
    /// the main view: map, bifurcation, poincare, lines, table or branches
    view: &'a str,
    map_axes: Option<[&'a str; 2]>,
    /// the runs hold an up and a down sweep
    hysteresis: bool,
    refined: bool,
    axes: Vec<Axis<'a>>,
    /// where each numeric column lies in the blob
    columns: &'a [ColumnAt],
    rows: Rows,
    /// the text columns of runs
    text: BTreeMap<&'a str, &'a Vec<Option<String>>>,
    labels: BTreeMap<String, Label>,
    state: &'a [&'a str],
    /// the motion categories in legend order, and each runs row's category
    motion_categories: Vec<(&'a str, [u8; 3])>,
    motion_category: Vec<usize>,
    /// the marker colour of each transition kind
    kind_colours: BTreeMap<&'a str, [u8; 3]>,
    palette: Vec<[u8; 3]>,
    none_colours: NoneColours,
    /// the rows of bifurcations.parquet
    bifurcations: Vec<Value>,
    /// each runs row's leading orbit multipliers (re, im), at most [`PANEL_MULTIPLIERS`]
    /// (null where the row has none)
    multipliers: Vec<Option<Vec<[f64; 2]>>>,
    /// `[continue]`: the branches' and curves' text columns and parameters (their numbers
    /// are in the blob); null without them
    continuation: Option<Continuation<'a>>,
    rerun: Rerun<'a>,
    uplot: &'a str,
    generator: String,
}

/// The study: from the manifest, or from the spec where there is none.
#[derive(Serialize)]
struct Study<'a> {
    name: &'a str,
    description: Option<&'a str>,
    system: &'a str,
    spec_toml: &'a str,
    spec_hash: &'a str,
    jobs: u64,
    #[serde(flatten)]
    run: Option<RunFacts<'a>>,
}

/// What only a manifest knows.
#[derive(Serialize)]
struct RunFacts<'a> {
    engine_version: &'a str,
    git_commit: &'a str,
    model_version: &'a str,
    shard: Option<&'a str>,
    status_counts: &'a BTreeMap<String, u64>,
    wall_time_s: f64,
    threads: usize,
    command: Option<&'a str>,
}

#[derive(Serialize)]
struct Axis<'a> {
    label: &'a str,
    column: &'a str,
    columns: Vec<&'a str>,
    values: Vec<Option<f64>>,
    varies: bool,
}

#[derive(Serialize)]
struct Rows {
    runs: usize,
    poincare: usize,
    spectrum: usize,
    branches: usize,
    curves: usize,
}

/// What the branch and curve views read besides the blob's numbers.
#[derive(Serialize)]
struct Continuation<'a> {
    /// the branches' parameter and the curves' second one
    parameter: &'a str,
    second: Option<&'a str>,
    /// each branch row's `special` (null for a regular point)
    special: &'a [Option<String>],
    /// each curve row's `kind`
    kind: &'a [Option<String>],
    /// the marker colour of each special kind
    colours: BTreeMap<&'static str, [u8; 3]>,
}

/// The numeric columns of `branches` and `curves` the page draws from.
const BRANCH_COLUMNS: [&str; 7] = ["job_id", "branch", "point", "p", "response", "mu_max", "unstable"];
const CURVE_COLUMNS: [&str; 5] = ["job_id", "curve", "k", "p", "p2"];

/// The special kinds the branch view colours.
const SPECIAL_KINDS: [&str; 5] = ["fold", "branch_point", "period_doubling", "neimark_sacker", "grazing"];

#[derive(Serialize)]
struct Label {
    symbol: String,
    label: String,
}

/// The greys of categories without a colour of their own.
#[derive(Serialize)]
struct NoneColours {
    rest: [u8; 3],
    none: [u8; 3],
    no_direction: [u8; 3],
}

/// What re-runs one job alone (see [`rerun`]).
#[derive(Serialize)]
struct Rerun<'a> {
    system: &'a str,
    base: Vec<String>,
    vary: Vec<&'static str>,
    flags: Vec<String>,
    seeded: bool,
}

/// Writes the report of the results directory `dir` to `out`.
pub fn report(dir: &Path, out: &Path) -> Result<ReportOutput, PlotFailure> {
    let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ext != "html" && ext != "htm" {
        return Err(PlotFailure::Usage(format!("--out {}: the file must end in .html", out.display())));
    }
    crate::plot::out_allowed(out, dir, true).map_err(PlotFailure::Usage)?;
    let (html, res, page) = page_of(dir)?;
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

/// The page of the results directory `dir`, as `report` writes it: a pure function of
/// its tables and manifest (so `verify` can write it again and compare).
pub fn page(dir: &Path) -> Result<String, PlotFailure> {
    page_of(dir).map(|(html, _, _)| html)
}

fn page_of(dir: &Path) -> Result<(String, Results, Page), PlotFailure> {
    let usage = |e: PlotError| PlotFailure::Usage(e.0);
    let res = Results::open(dir).map_err(usage)?;
    let manifest = Manifest::read(dir).map_err(PlotFailure::Usage)?;
    let page = build(&res, manifest.as_ref()).map_err(usage)?;
    let html = fill(&page.meta, &page.data).map_err(PlotFailure::Storage)?;
    Ok((html, res, page))
}

struct Page {
    meta: Value,
    data: String,
    view: String,
    points: usize,
}

/// The template with its styles, scripts and data in place, filled in one pass: each
/// marker is looked for in the template after the one before, never in what was put in
/// (a spec named `GS:DATA` is text, not a place for the data).
fn fill(meta: &Value, data: &str) -> Result<String, String> {
    // inside <script>, "</script" ends the element and "<!--" followed by "<script" makes
    // the parser swallow every script after it: the JSON writes every "<" as \u003c, which
    // JSON.parse reads back as "<" (it can only stand in a string)
    let meta = serde_json::to_string(meta).map_err(|e| e.to_string())?.replace('<', "\\u003c");
    let mut html = String::with_capacity(
        TEMPLATE.len() + UPLOT_CSS.len() + STYLE.len() + UPLOT_JS.len() + APP.len() + meta.len() + data.len(),
    );
    let mut rest = TEMPLATE;
    for (key, value) in [
        ("/*GS:UPLOT_CSS*/", UPLOT_CSS),
        ("/*GS:STYLE*/", STYLE),
        ("GS:META", meta.as_str()),
        ("GS:DATA", data),
        ("/*GS:UPLOT_JS*/", UPLOT_JS),
        ("/*GS:APP*/", APP),
    ] {
        let Some(at) = rest.find(key) else {
            return Err(format!("the report template has no {key} after the markers before it"));
        };
        html.push_str(&rest[..at]);
        html.push_str(value);
        rest = &rest[at + key.len()..];
    }
    html.push_str(rest);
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
    let (view, map_axes) = main_view(&varying, &initial, has_poincare);
    // a [continue] run opens on its branches
    let view = if res.table("branches")?.rows > 0 { "branches" } else { view };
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
    let branches = res.table("branches")?;
    let curves = res.table("curves")?;
    for (table, f, cols) in [("branches", &branches, &BRANCH_COLUMNS[..]), ("curves", &curves, &CURVE_COLUMNS[..])] {
        for c in cols {
            if let Some(v) = f.num.get(*c) {
                blob.push(table, c, v);
            }
        }
    }
    let no_text = Vec::new();
    let first_text = |f: &'_ Frame, c: &str| f.text.get(c).and_then(|v| v.iter().flatten().next().cloned());
    let (parameter, second) = (first_text(&branches, "parameter"), first_text(&curves, "parameter"));
    let continuation = (branches.rows > 0).then(|| Continuation {
        parameter: parameter.as_deref().unwrap_or("p"),
        second: second.as_deref(),
        special: branches.text.get("special").unwrap_or(&no_text),
        kind: curves.text.get("kind").unwrap_or(&no_text),
        colours: SPECIAL_KINDS.iter().map(|&k| (k, rgb(style::special_color(k)))).collect(),
    });
    let data = blob.encode().map_err(|e| PlotError(format!("the report's data: {e}")))?;

    let labels = res
        .runs
        .num
        .keys()
        .chain(poincare.num.keys())
        .chain(spectrum.num.keys())
        .map(|name| (name.clone(), Label { symbol: symbol(name), label: axis_label(name) }))
        .collect();
    let text: BTreeMap<&str, &Vec<Option<String>>> =
        ["motion", "status", "direction", "message", "system", "settled", "settle_note", "system_i_at"]
            .into_iter()
            .filter_map(|c| res.runs.text.get(c).map(|v| (c, v)))
            .collect();
    let axes = spec
        .axes
        .iter()
        .map(|a| Axis {
            label: &a.label,
            column: &a.columns[0].0,
            columns: a.columns.iter().map(|(n, _)| n.as_str()).collect(),
            values: a.columns[0].1.iter().map(|&x| finite(x)).collect(),
            varies: varying.contains(&a.columns[0].0),
        })
        .collect();
    let study = study(res, manifest);
    let points = match view {
        "map" => res.runs.rows,
        "branches" => branches.rows,
        "bifurcation" | "poincare" => poincare.rows,
        _ => res.runs.rows,
    };
    let motion_n = res.runs.col("motion_n");
    let motion = res.runs.text.get("motion");
    let meta = Meta {
        format: 1,
        study,
        profile: spec.profile.as_ref().map(|p| p.name.as_str()),
        view,
        map_axes: map_axes.as_ref().map(|(x, y)| [x.as_str(), y.as_str()]),
        hysteresis,
        refined: spec.refine.is_some(),
        axes,
        columns: &blob.index,
        rows: Rows {
            runs: res.runs.rows,
            poincare: poincare.rows,
            spectrum: spectrum.rows,
            branches: branches.rows,
            curves: curves.rows,
        },
        text,
        labels,
        state: &STATE_NAMES,
        motion_categories: style::MOTION_CATEGORIES.iter().map(|&(l, c)| (l, rgb(c))).collect(),
        motion_category: (0..res.runs.rows)
            .map(|r| style::motion_category(motion.and_then(|m| m[r].as_deref()), motion_n.map_or(f64::NAN, |n| n[r])))
            .collect(),
        kind_colours: Kind::ALL.iter().map(|&k| (k.as_str(), rgb(style::kind_color(k)))).collect(),
        palette: (0..style::PALETTE_LEN).map(|i| rgb(style::palette(i))).collect(),
        none_colours: NoneColours { rest: rgb(style::REST), none: rgb(style::NONE), no_direction: rgb(style::NO_DIRECTION) },
        bifurcations: frame_rows(&bif),
        multipliers: multipliers(res)?,
        continuation,
        rerun: rerun(res),
        uplot: UPLOT_VERSION,
        generator: format!("gearsweep {}", env!("CARGO_PKG_VERSION")),
    };
    let meta = serde_json::to_value(&meta).map_err(|e| PlotError(format!("the report's metadata: {e}")))?;
    Ok(Page { meta, data, view: view.to_string(), points })
}

/// How many of a row's multipliers the page's panel lists (largest modulus first): the
/// ones a kind rests on are the leading ones.
pub const PANEL_MULTIPLIERS: usize = 6;

/// Each runs row's leading multipliers, in the order of `res.runs`.
fn multipliers(res: &Results) -> PResult<Vec<Option<Vec<[f64; 2]>>>> {
    let path = res.dir.join("runs.parquet");
    let (b, _) = crate::store::read_parquet(&path).map_err(|e| PlotError(e.to_string()))?;
    let v = crate::store::view::View::runs(&b);
    let lists = v.list("floquet_re").and_then(|re| Ok((re, v.list("floquet_im")?)));
    let Ok((re, im)) = lists else { return Ok(vec![None; b.num_rows()]) };
    let row = |i: usize| {
        use crate::store::view::View;
        let (r, m) = (View::list_values(re, i)?, View::list_values(im, i)?);
        Some(r.into_iter().zip(m).take(PANEL_MULTIPLIERS).map(|(a, b)| [a, b]).collect())
    };
    Ok((0..b.num_rows()).map(row).collect())
}

/// The main view (the choice `run` prints as "draw it") and the axes of its map.
fn main_view(varying: &[String], initial: &[String], has_poincare: bool) -> (&'static str, Option<(String, String)>) {
    let pair = |v: &[String]| (v[0].clone(), v[1].clone());
    if initial.len() >= 2 {
        ("map", Some(pair(initial)))
    } else if varying.len() >= 2 && !has_poincare {
        ("map", Some(pair(varying)))
    } else if has_poincare && !varying.is_empty() {
        ("bifurcation", (varying.len() >= 2).then(|| pair(varying)))
    } else if has_poincare {
        ("poincare", None)
    } else if !varying.is_empty() {
        ("lines", (varying.len() >= 2).then(|| pair(varying)))
    } else {
        ("table", None)
    }
}

/// The study: from the manifest, or from the spec where there is none.
fn study<'a>(res: &'a Results, manifest: Option<&'a Manifest>) -> Study<'a> {
    let spec = &res.spec;
    match manifest {
        Some(m) => Study {
            name: &m.spec_name,
            description: m.description.as_deref(),
            system: &m.system,
            spec_toml: &m.spec_toml,
            spec_hash: &m.spec_hash,
            jobs: m.jobs,
            run: Some(RunFacts {
                engine_version: &m.engine_version,
                git_commit: &m.git_commit,
                model_version: &m.model_version,
                shard: m.shard.as_deref(),
                status_counts: &m.status_counts,
                wall_time_s: m.wall_time_s,
                threads: m.threads,
                command: m.command.as_deref(),
            }),
        },
        None => Study {
            name: &spec.name,
            description: spec.description.as_deref(),
            system: spec.system.as_str(),
            spec_toml: &spec.text,
            spec_hash: &spec.hash,
            jobs: res.runs.rows as u64,
            run: None,
        },
    }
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
fn rerun(res: &Results) -> Rerun<'_> {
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
    Rerun { system: res.spec.system.as_str(), base, vary, flags, seeded: res.spec.seed_from_previous }
}
