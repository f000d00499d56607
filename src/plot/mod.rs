//! `gearsweep plot DIR --kind KIND`: the paper's figure types from a results directory
//! (PNG, or SVG by extension) and Markdown tables of a runs column. This module parses
//! the request and hands it to the kind's module (`orbits`: phase, Poincaré, bifurcation,
//! 3-D spectrum; `map`: state maps; `curves`: lines, tables, mesh, wear, backlash;
//! `branches` and `two_parameter`: continuation), which
//! read the tables through `data` and draw through `draw` in the colours of `style`.

mod branches;
mod curves;
pub mod data;
pub mod draw;
mod map;
mod orbits;
pub mod style;
mod two_parameter;

pub(crate) use map::job_cells;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use data::{axis_label, err, parse_select, Frame, PResult, PlotError, Results, Select};
use draw::{Figure, Mark, Panel, Series};

/// A series label and the job ids it draws.
type Group = (String, Vec<u64>);

/// What to draw.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Poincaré points (--y, default xh) over a swept axis (--x), top exponent beneath
    Bifurcation,
    /// Poincaré section (--x xh, --y dxh by default), one series per run
    Poincare,
    /// phase portrait from the trajectory table, Poincaré points in red
    Phase,
    /// a coordinate (--y, default xh) over τ from the trajectory table
    Timeseries,
    /// heat map of the Xh amplitude spectrum over a swept axis
    Spectrum3d,
    /// a runs column (--y) over a swept axis (--x), one line per value of --series
    Lines,
    /// wear along the path of contact (tables), or per round with --x round (rounds)
    Wear,
    /// a tables column over the mesh phase (--y: mesh_force_N, flash_K, stiffness, …)
    Mesh,
    /// the half backlash b̄0 + z̄(τ) over System I's last sampled period
    Backlash,
    /// Markdown table of a runs column (--y) over a swept axis (--x)
    Table,
    /// a state map over two grid axes (--x, --y), cells coloured by --color (motion, or a runs column)
    Map,
    /// [continue]'s branches over their parameter (--y response, mu_max, xh, wear_initial_max_um): stable solid, unstable dashed, special points marked, the sweep's rms_xh beneath
    Branches,
    /// [continue.curve]'s two-parameter curves of folds and doublings: the branch's parameter across, the second up
    Curves,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Bifurcation => "bifurcation",
            Kind::Poincare => "poincare",
            Kind::Phase => "phase",
            Kind::Timeseries => "timeseries",
            Kind::Spectrum3d => "spectrum3d",
            Kind::Lines => "lines",
            Kind::Wear => "wear",
            Kind::Mesh => "mesh",
            Kind::Backlash => "backlash",
            Kind::Table => "table",
            Kind::Map => "map",
            Kind::Branches => "branches",
            Kind::Curves => "curves",
        }
    }
}

#[derive(clap::Args, Debug, Clone)]
pub struct PlotArgs {
    /// results directory (of `gearsweep run` or `merge`)
    pub dir: PathBuf,
    /// figure type
    #[arg(long, value_enum)]
    pub kind: Kind,
    /// output file, PNG or SVG by extension [default: DIR/plots/KIND.png; a table goes to
    /// stdout]
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// keep runs (a runs column or grid axis) or rows (a column of the plotted table, e.g.
    /// k or round) with COLUMN=VALUE or COLUMN=LOW..HIGH (LOW ≤ x < HIGH); repeatable
    #[arg(long = "select", value_name = "COLUMN=VALUE")]
    pub select: Vec<String>,
    /// column on the horizontal axis (default per kind)
    #[arg(long)]
    pub x: Option<String>,
    /// column on the vertical axis (default per kind)
    #[arg(long)]
    pub y: Option<String>,
    /// lines, table: the column whose values make the series [default: the other axes]
    #[arg(long)]
    pub series: Option<String>,
    /// image size in pixels, WIDTHxHEIGHT
    #[arg(long, default_value = "1200x800")]
    pub size: String,
    /// table: the axis values as columns and one row per series (the paper's Table 1)
    #[arg(long)]
    pub transpose: bool,
    /// title [default: spec name, kind and selection]
    #[arg(long)]
    pub title: Option<String>,
    /// map: what colours the cells, `motion` (the motion states) or a numeric runs column
    /// (top_lyapunov on a diverging scale centred at 0) [default: motion]
    #[arg(long)]
    pub color: Option<String>,
}

/// What a plot command produced.
pub struct PlotOutput {
    /// the file written, `None` for a table printed to stdout
    pub path: Option<PathBuf>,
    /// the Markdown of a table kind
    pub markdown: Option<String>,
    pub points: usize,
}

fn parse_size(s: &str) -> PResult<(u32, u32)> {
    let bad = || PlotError(format!("--size {s}: expected WIDTHxHEIGHT with each between 200 and 8000 pixels"));
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (w.trim().parse().map_err(|_| bad())?, h.trim().parse().map_err(|_| bad())?);
    if !(200..=8000).contains(&w) || !(200..=8000).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

/// Runs `gearsweep plot`.
pub fn plot(args: &PlotArgs) -> Result<PlotOutput, PlotFailure> {
    let usage = |e: PlotError| PlotFailure::Usage(e.0);
    match (&args.color, args.kind) {
        (None, _) | (Some(_), Kind::Map) => {}
        (Some(c), Kind::Bifurcation) if c == "motion" => {}
        (Some(c), Kind::Bifurcation) => {
            return Err(PlotFailure::Usage(format!(
                "--color {c}: --kind bifurcation colours its points by motion only (--color motion); drop --color, or draw --kind map"
            )))
        }
        (Some(c), k) => {
            return Err(PlotFailure::Usage(format!(
                "--color {c}: only --kind map colours by a column (and --kind bifurcation by motion); --kind {} has fixed colours (one per series); drop --color, or draw --kind map",
                k.name()
            )))
        }
    }
    let size = parse_size(&args.size).map_err(usage)?;
    let sel: Vec<Select> = args.select.iter().map(|s| parse_select(s)).collect::<PResult<_>>().map_err(usage)?;
    if let Some(out) = &args.out {
        out_allowed(out, &args.dir, false).map_err(PlotFailure::Usage)?;
        let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        let ok: &[&str] = if args.kind == Kind::Table { &["md", "markdown", "txt"] } else { &["png", "svg", "csv"] };
        if !ok.contains(&ext.as_str()) {
            return Err(PlotFailure::Usage(format!("--out {}: the file must end in .{}", out.display(), ok.join(" or ."))));
        }
    }
    let res = Results::open(&args.dir).map_err(usage)?;
    let ctx = Ctx { res: &res, args, sel: &sel };
    let title = args.title.clone().unwrap_or_else(|| {
        let s = if args.select.is_empty() { String::new() } else { format!(" ({})", args.select.join(", ")) };
        format!("{}: {}{s}", res.spec.name, args.kind.name())
    });
    if args.kind == Kind::Table {
        let md = ctx.table(&title).map_err(usage)?;
        if let Some(out) = &args.out {
            crate::store::write_text(out, &md).map_err(|e| PlotFailure::Storage(e.to_string()))?;
        }
        return Ok(PlotOutput { path: args.out.clone(), markdown: Some(md), points: 0 });
    }
    let fig = ctx.figure().map_err(usage)?;
    let points = match &fig {
        Figure::Panels { panels, .. } => panels.iter().flat_map(|p| &p.series).map(|s| s.points.len()).sum(),
        Figure::Heat(h) => h.cells.len(),
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::store::dir::ResultsDir::new(&res.dir).plots().join(format!("{}.png", args.kind.name())));
    let dir = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_path_buf();
    let made = !dir.exists();
    let r = if out.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
        std::fs::create_dir_all(&dir)
            .map_err(|e| PlotError(format!("{}: cannot create: {e}", dir.display())))
            .and_then(|()| crate::store::write_text(&out, &figure_csv(&fig)).map_err(|e| PlotError(e.to_string())))
    } else {
        write_figure(&out, size, &title, &fig)
    };
    if let Err(e) = r {
        if made {
            // a directory made for this figure alone goes with it
            let _ = std::fs::remove_dir(&dir);
        }
        return Err(PlotFailure::Storage(e.0));
    }
    Ok(PlotOutput { path: Some(out), markdown: None, points })
}

/// Whether `--out` may be written: a file with a name (not `.csv` alone), and inside the
/// results directory `dir` only under `plots/` (or, for a `page`, as `report.html`), so a
/// figure never makes the directory hold what its manifest does not record.
pub fn out_allowed(out: &Path, dir: &Path, page: bool) -> Result<(), String> {
    let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    if name.is_empty() || (name.starts_with('.') && !name[1..].contains('.')) {
        return Err(format!(
            "--out {}: names no file (a name before the extension, e.g. figure{})",
            out.display(),
            if name.starts_with('.') { name.clone() } else { ".png".into() }
        ));
    }
    let parent = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let (Ok(parent), Ok(dir)) = (std::fs::canonicalize(parent), std::fs::canonicalize(dir)) else { return Ok(()) };
    let Ok(rel) = parent.join(&name).strip_prefix(&dir).map(Path::to_path_buf) else { return Ok(()) };
    // under plots/ only what the directory check takes for a figure
    let plots = rel.starts_with(crate::store::dir::ResultsDir::PLOTS)
        && rel.components().count() > 1
        && crate::store::dir::is_figure(&name);
    if plots || (page && rel == Path::new(crate::store::dir::ResultsDir::REPORT)) {
        return Ok(());
    }
    Err(format!(
        "--out {}: inside the results directory {}, which holds only what its manifest records, figures under plots/ and the page report.html; write it under {}/plots/ or outside the directory",
        out.display(),
        dir.display(),
        dir.display()
    ))
}

/// Why `plot` wrote nothing.
#[derive(Debug)]
pub enum PlotFailure {
    /// the request cannot be drawn from these results (exit 2)
    Usage(String),
    /// the figure could not be written (exit 1)
    Storage(String),
}

impl Ctx<'_> {
    /// The figure of the requested kind.
    fn figure(&self) -> PResult<Figure> {
        let ctx = self;
        let args = self.args;
        Ok(match args.kind {
            Kind::Bifurcation => ctx.bifurcation()?,
            Kind::Poincare => ctx.section("poincare", "xh", "dxh", Mark::Points)?,
            Kind::Phase => ctx.phase()?,
            Kind::Timeseries => ctx.section("trajectory", "tau", "xh", Mark::Lines)?,
            Kind::Spectrum3d => ctx.spectrum3d()?,
            Kind::Lines => ctx.lines()?,
            Kind::Wear => {
                if args.x.as_deref() == Some("round") {
                    ctx.per_round()?
                } else {
                    ctx.over_phase("wear_um")?
                }
            }
            Kind::Mesh => ctx.over_phase("mesh_force_N")?,
            Kind::Backlash => ctx.backlash()?,
            Kind::Map => ctx.map()?,
            Kind::Branches => ctx.branches()?,
            Kind::Curves => ctx.two_parameter()?,
            Kind::Table => unreachable!("handled above"),
        })
    }
}

/// The data behind a figure as CSV (`--out FILE.csv`): one row per plotted point,
/// `panel,x_label,y_label,series,x,y`, or one row per heat-map cell,
/// `x_low,x_high,y_low,y_high,value`. Values print in full precision.
fn figure_csv(fig: &Figure) -> String {
    let quote = |s: &str| format!("\"{}\"", s.replace('"', "\"\""));
    let mut out = String::new();
    match fig {
        Figure::Panels { panels, .. } => {
            out.push_str("panel,x_label,y_label,series,x,y\n");
            for (k, p) in panels.iter().enumerate() {
                let head = format!("{k},{},{}", quote(&p.x_label), quote(&p.y_label));
                for s in &p.series {
                    let label = quote(&s.label);
                    for (x, y) in &s.points {
                        out.push_str(&format!("{head},{label},{x:e},{y:e}\n"));
                    }
                }
            }
        }
        Figure::Heat(h) => {
            out.push_str("x_low,x_high,y_low,y_high,value\n");
            for c in &h.cells {
                out.push_str(&format!("{:e},{:e},{:e},{:e},{:e}\n", c[0], c[1], c[2], c[3], c[4]));
            }
        }
    }
    out
}

/// Renders into a temporary file beside `out` and renames it: no half-written figure.
fn write_figure(out: &Path, size: (u32, u32), title: &str, fig: &Figure) -> PResult<()> {
    let dir = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| PlotError(format!("{}: cannot create: {e}", dir.display())))?;
    let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("png").to_string();
    let stem = out.file_stem().and_then(|s| s.to_str()).unwrap_or("plot");
    let tmp = dir.join(format!(".{stem}.tmp-{}.{ext}", std::process::id()));
    // A signal during rendering is handled after it: the temporary file is removed and
    // the process exits 130 / 143 without a figure (never a half-written one).
    let signals = crate::signals::Signals::register();
    // plotters panics on some backend failures; keep them as messages.
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| draw::render(&tmp, size, title, fig)))
        .unwrap_or_else(|_| Err("the renderer panicked".into()));
    if let Some(sig) = signals.raised() {
        let _ = std::fs::remove_file(&tmp);
        let _ = std::io::Write::write_all(
            &mut std::io::stderr(),
            format!("interrupted by signal {sig}; no figure written\n").as_bytes(),
        );
        std::process::exit(128 + sig);
    }
    let r = r.and_then(|()| std::fs::rename(&tmp, out).map_err(|e| e.to_string()));
    if let Err(e) = r {
        let _ = std::fs::remove_file(&tmp);
        return err(format!("{}: cannot write the figure: {e}", out.display()));
    }
    Ok(())
}

fn outputs_fix(setting: &str) -> String {
    format!("set {setting} in the spec's [outputs] and run it again")
}

struct Ctx<'a> {
    res: &'a Results,
    args: &'a PlotArgs,
    sel: &'a [Select],
}

/// Rows of a table grouped per job, in job order.
type PerJob = BTreeMap<u64, Vec<usize>>;

impl Ctx<'_> {
    /// A table's rows after the selection, per job; `fix` says how to get the table.
    fn load(&self, table: &str, fix: &str) -> PResult<(Frame, Vec<u64>, PerJob)> {
        let f = self.res.table(table)?;
        if f.rows == 0 {
            return err(format!("{}: no {table} rows; {fix}", self.res.dir.display()));
        }
        let (jobs, rows) = self.res.apply(self.sel, &f, table)?;
        let ids = f.col("job_id").expect("tables have job_id");
        let mut per: PerJob = BTreeMap::new();
        for r in rows {
            per.entry(ids[r] as u64).or_default().push(r);
        }
        if per.is_empty() {
            return err(format!("{}: the selection leaves no {table} rows", self.res.dir.display()));
        }
        Ok((f, jobs, per))
    }

    /// A column of `f` or, joined on job_id, of runs.
    fn column(&self, f: &Frame, name: &str, table: &str) -> PResult<Vec<f64>> {
        if let Some(c) = f.col(name) {
            return Ok(c.to_vec());
        }
        if let Some(col) = self.res.resolve(name) {
            if let Some(ids) = f.col("job_id") {
                return Ok(ids.iter().map(|j| self.res.run_value(*j as u64, &col)).collect());
            }
        }
        let mut allowed: Vec<&str> = f.num.keys().map(|s| s.as_str()).collect();
        allowed.extend(self.res.runs.num.keys().map(|s| s.as_str()));
        let hint = data::did_you_mean(name, allowed);
        err(format!(
            "no numeric column {name} in {table} or runs{hint}; {table} has: {}",
            f.num.keys().cloned().collect::<Vec<_>>().join(", ")
        ))
    }

    /// The swept column on the horizontal axis: --x, else the first grid axis that varies
    /// over the selected runs (so `--select zeta=0.05` leaves Ω), else the first axis.
    fn x_axis(&self, jobs: &[u64]) -> PResult<String> {
        if let Some(x) = &self.args.x {
            return self
                .res
                .resolve(x)
                .ok_or_else(|| PlotError(format!("--x {x}: not a runs column or grid axis; grid axes: {}", self.axis_labels())));
        }
        let varying = self.res.varying_axes(jobs, &[]);
        varying
            .into_iter()
            .next()
            .or_else(|| self.res.first_axis())
            .ok_or_else(|| PlotError(format!("spec {} has no grid axis: give --x COLUMN", self.res.spec.name)))
    }

    fn axis_labels(&self) -> String {
        self.res.spec.axes.iter().map(|a| a.label.as_str()).collect::<Vec<_>>().join(", ")
    }

    /// One series per job: Poincaré sections and trajectories.
    fn section(&self, table: &str, dx: &str, dy: &str, mark: Mark) -> PResult<Figure> {
        let why =
            if table == "poincare" { outputs_fix("poincare = true") } else { outputs_fix("trajectory = N (samples per period)") };
        let (f, jobs, per) = self.load(table, &why)?;
        let (xn, yn) = (self.args.x.as_deref().unwrap_or(dx), self.args.y.as_deref().unwrap_or(dy));
        let (xs, ys) = (self.column(&f, xn, table)?, self.column(&f, yn, table)?);
        self.too_many(per.len())?;
        let varying = self.res.varying_axes(&jobs, &[]);
        let mut series = Vec::new();
        for (job, rows) in &per {
            let mut s = Series::new(self.res.label(*job, &varying), rows.iter().map(|&r| (xs[r], ys[r])).collect(), mark);
            s.radius = 2;
            series.push(s);
        }
        let panel = Panel { x_label: axis_label(xn), y_label: axis_label(yn), series, h_line: None };
        Ok(Figure::Panels { panels: vec![panel], first_share: 1.0 })
    }

    fn too_many(&self, n: usize) -> PResult<()> {
        if n > 10 {
            return err(format!(
                "{n} runs would each be a series (at most 10): choose some with --select, e.g. --select {}=VALUE; grid axes: {}",
                self.res.first_axis().unwrap_or_else(|| "job_id".into()),
                self.axis_labels()
            ));
        }
        Ok(())
    }

    /// Jobs grouped by the values of the axes other than `x` (or of --series).
    fn groups(&self, jobs: &[u64], x: &str) -> Vec<(String, Vec<u64>)> {
        let cols = match &self.args.series {
            Some(s) => vec![self.res.resolve(s).unwrap_or_else(|| s.clone())],
            None => self.res.varying_axes(jobs, &[x]),
        };
        // the up- and down-sweeps of a hysteresis study are series of their own
        let direction = self.res.runs.text.get("direction");
        let dir_of = |j: &u64| direction.and_then(|d| d[self.res.row_of[j]].clone());
        let both =
            jobs.iter().any(|j| dir_of(j).as_deref() == Some("up")) && jobs.iter().any(|j| dir_of(j).as_deref() == Some("down"));
        let mut out: Vec<(String, Vec<u64>)> = Vec::new();
        for j in jobs {
            let mut key = self.res.label(*j, &cols);
            if both {
                let d = format!("{} sweep", dir_of(j).unwrap_or_default());
                key = if key.is_empty() { d } else { format!("{key}, {d}") };
            }
            match out.iter_mut().find(|(k, _)| *k == key) {
                Some((_, v)) => v.push(*j),
                None => out.push((key, vec![*j])),
            }
        }
        out
    }

    fn y_required(&self, example: &str) -> PResult<String> {
        let Some(y) = &self.args.y else {
            return err(format!("--kind {} needs --y COLUMN, a runs column such as {example}", self.args.kind.name()));
        };
        if self.res.runs.col(y).is_none() {
            let hint = data::did_you_mean(y, self.res.runs.num.keys().map(|s| s.as_str()));
            return err(format!("--y {y}: no numeric runs column {y}{hint}"));
        }
        Ok(y.clone())
    }

    /// Jobs of the selection, sorted by x, grouped into series.
    /// The x column and the selected runs grouped into series, each sorted by x.
    fn runs_groups(&self) -> PResult<(String, Vec<Group>)> {
        let (jobs, _) = self.res.apply(self.sel, &self.res.runs, "runs")?;
        let xn = self.x_axis(&jobs)?;
        let mut g = self.groups(&jobs, &xn);
        for (_, v) in g.iter_mut() {
            v.sort_by(|a, b| self.res.run_value(*a, &xn).total_cmp(&self.res.run_value(*b, &xn)));
        }
        Ok((xn, g))
    }
}

/// The cell of each of the sorted values `v`: halfway to its neighbours, and as wide on
/// the outer side as on the inner (a single value gets ±0.5).
fn cell_edges(v: &[f64]) -> Vec<(f64, f64)> {
    (0..v.len())
        .map(|i| {
            let left = if i > 0 { 0.5 * (v[i] - v[i - 1]) } else { f64::NAN };
            let right = if i + 1 < v.len() { 0.5 * (v[i + 1] - v[i]) } else { f64::NAN };
            let half = |a: f64, b: f64| {
                if a.is_finite() {
                    a
                } else if b.is_finite() {
                    b
                } else {
                    0.5
                }
            };
            (v[i] - half(left, right), v[i] + half(right, left))
        })
        .collect()
}
