//! `gearsweep plot DIR --kind KIND`: the paper's figure types from a results directory
//! (PNG, or SVG by extension) and Markdown tables of a runs column.

pub mod data;
pub mod draw;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use data::{axis_label, err, fmt_value, parse_select, Frame, PResult, PlotError, Results, Select};
use draw::{Figure, Heat, Mark, Panel, Series};

use crate::model::backlash::{half_backlash, Fractal, FractalInputs};
use crate::model::mesh::{combined_stiffness, mesh_stiffness};
use crate::model::Params;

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
pub fn plot(args: &PlotArgs) -> PResult<PlotOutput> {
    let size = parse_size(&args.size)?;
    let sel: Vec<Select> = args.select.iter().map(|s| parse_select(s)).collect::<PResult<_>>()?;
    if let Some(out) = &args.out {
        let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        let ok: &[&str] = if args.kind == Kind::Table { &["md", "markdown", "txt"] } else { &["png", "svg", "csv"] };
        if !ok.contains(&ext.as_str()) {
            return err(format!("--out {}: the file must end in .{}", out.display(), ok.join(" or .")));
        }
    }
    let res = Results::open(&args.dir)?;
    let ctx = Ctx { res: &res, args, sel: &sel };
    let title = args.title.clone().unwrap_or_else(|| {
        let s = if args.select.is_empty() { String::new() } else { format!(" ({})", args.select.join(", ")) };
        format!("{}: {}{s}", res.spec.name, args.kind.name())
    });
    if args.kind == Kind::Table {
        let md = ctx.table(&title)?;
        if let Some(out) = &args.out {
            crate::store::write_text(out, &md).map_err(|e| PlotError(e.to_string()))?;
        }
        return Ok(PlotOutput { path: args.out.clone(), markdown: Some(md), points: 0 });
    }
    let fig = match args.kind {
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
        Kind::Table => unreachable!("handled above"),
    };
    let points = match &fig {
        Figure::Panels { panels, .. } => panels.iter().flat_map(|p| &p.series).map(|s| s.points.len()).sum(),
        Figure::Heat(h) => h.cells.len(),
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::store::dir::ResultsDir::new(&res.dir).plots().join(format!("{}.png", args.kind.name())));
    if out.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
        crate::store::write_text(&out, &figure_csv(&fig)).map_err(|e| PlotError(e.to_string()))?;
    } else {
        write_figure(&out, size, &title, &fig)?;
    }
    Ok(PlotOutput { path: Some(out), markdown: None, points })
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

    fn phase(&self) -> PResult<Figure> {
        let Figure::Panels { mut panels, .. } = self.section("trajectory", "xh", "dxh", Mark::Lines)? else { unreachable!() };
        let p = self.res.table("poincare")?;
        if p.rows > 0 {
            let (_, rows) = self.res.apply(self.sel, &p, "poincare")?;
            let (xn, yn) = (self.args.x.as_deref().unwrap_or("xh"), self.args.y.as_deref().unwrap_or("dxh"));
            if let (Some(xs), Some(ys)) = (p.col(xn), p.col(yn)) {
                let mut s = Series::new("Poincaré points", rows.iter().map(|&r| (xs[r], ys[r])).collect(), Mark::Points);
                s.color = Some(draw::POINCARE_COLOR);
                s.radius = 3;
                if let [only] = panels[0].series.as_mut_slice() {
                    if only.label.is_empty() {
                        only.label = "trajectory".into();
                    }
                }
                panels[0].series.push(s);
            }
        }
        Ok(Figure::Panels { panels, first_share: 1.0 })
    }

    fn bifurcation(&self) -> PResult<Figure> {
        let (f, jobs, per) = self.load("poincare", &outputs_fix("poincare = true"))?;
        let xn = self.x_axis(&jobs)?;
        let yn = self.args.y.as_deref().unwrap_or("xh");
        let (xs, ys) = (self.column(&f, &xn, "poincare")?, self.column(&f, yn, "poincare")?);
        let groups = self.groups(&jobs, &xn);
        let mut top = Vec::new();
        let mut low = Vec::new();
        for (label, members) in &groups {
            let pts: Vec<(f64, f64)> = members.iter().filter_map(|j| per.get(j)).flatten().map(|&r| (xs[r], ys[r])).collect();
            let mut s = Series::new(label.clone(), pts, Mark::Points);
            if label.ends_with("up sweep") {
                // under the down-sweep's smaller dots, so that both show where they agree
                s.radius = 2;
            }
            top.push(s);
            let mut lya: Vec<(f64, f64)> =
                members.iter().map(|j| (self.res.run_value(*j, &xn), self.res.run_value(*j, "top_lyapunov"))).collect();
            lya.sort_by(|a, b| a.0.total_cmp(&b.0));
            if lya.iter().any(|p| p.1.is_finite()) {
                let mut s = Series::new(label.clone(), lya, Mark::Lines);
                s.radius = 1;
                low.push(s);
            }
        }
        let mut panels =
            vec![Panel { x_label: axis_label(&xn), y_label: format!("Poincaré {}", axis_label(yn)), series: top, h_line: None }];
        if !low.is_empty() {
            panels.push(Panel { x_label: axis_label(&xn), y_label: axis_label("top_lyapunov"), series: low, h_line: Some(0.0) });
        }
        Ok(Figure::Panels { panels, first_share: 0.62 })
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

    fn spectrum3d(&self) -> PResult<Figure> {
        let (f, jobs, per) = self.load("spectrum", &outputs_fix("spectrum = true"))?;
        let xn = self.x_axis(&jobs)?;
        let others = self.res.varying_axes(&jobs, &[&xn]);
        if !others.is_empty() {
            return err(format!("spectrum3d draws one axis: choose one value of {} with --select", others.join(", ")));
        }
        let (fr, amp) = (self.column(&f, "freq_ratio", "spectrum")?, self.column(&f, "amplitude", "spectrum")?);
        let mut xv: Vec<(f64, u64)> = per.keys().map(|j| (self.res.run_value(*j, &xn), *j)).collect();
        xv.sort_by(|a, b| a.0.total_cmp(&b.0));
        let peak = per.values().flatten().map(|&r| amp[r]).filter(|a| a.is_finite()).fold(0.0f64, f64::max);
        let floor = if peak > 0.0 { peak.log10() - 5.0 } else { -5.0 };
        let mut cells = Vec::new();
        let edges = cell_edges(&xv.iter().map(|(x, _)| *x).collect::<Vec<_>>());
        for ((_, job), &(x0, x1)) in xv.iter().zip(&edges) {
            let rows = &per[job];
            for (k, &r) in rows.iter().enumerate() {
                let f0 = fr[r];
                let df = if k + 1 < rows.len() {
                    fr[rows[k + 1]] - f0
                } else if k > 0 {
                    f0 - fr[rows[k - 1]]
                } else {
                    1.0
                };
                let v = if amp[r] > 0.0 { amp[r].log10().max(floor) } else { floor };
                cells.push([x0, x1, f0 - 0.5 * df, f0 + 0.5 * df, v]);
            }
        }
        Ok(Figure::Heat(Heat {
            x_label: axis_label(&xn),
            y_label: axis_label("freq_ratio"),
            value_label: "log10 amplitude of Xh".into(),
            cells,
            scale: draw::Scale::Viridis,
        }))
    }

    /// A state map: one cell per (x, y) grid point of the selected runs.
    fn map(&self) -> PResult<Figure> {
        let (jobs, _) = self.res.apply(self.sel, &self.res.runs, "runs")?;
        let varying = self.res.varying_axes(&jobs, &[]);
        let pick = |arg: &Option<String>, flag: &str, default: Option<&String>| -> PResult<String> {
            match arg {
                Some(a) => self.res.resolve(a).ok_or_else(|| {
                    PlotError(format!("{flag} {a}: not a runs column or grid axis; grid axes: {}", self.axis_labels()))
                }),
                None => default.cloned().ok_or_else(|| {
                    PlotError(format!(
                        "--kind map needs two grid axes that vary ({} here: {}); give --x and --y",
                        varying.len(),
                        self.axis_labels()
                    ))
                }),
            }
        };
        let xn = pick(&self.args.x, "--x", varying.first())?;
        let yn = pick(&self.args.y, "--y", varying.iter().find(|a| **a != xn))?;
        if xn == yn {
            return err(format!("--x and --y are both {xn}: a map needs two different axes"));
        }
        let label = |c: &String| self.res.spec.axes.iter().find(|a| a.columns[0].0 == *c).map_or(c.clone(), |a| a.label.clone());
        let others: Vec<String> = self.res.varying_axes(&jobs, &[&xn, &yn]).iter().map(label).collect();
        if !others.is_empty() {
            return err(format!(
                "a map has one job per cell, but {} also varies: choose one value with --select {}=VALUE",
                others.join(", "),
                others[0]
            ));
        }
        let color = self.args.color.clone().unwrap_or_else(|| "motion".into());
        let row = |j: &u64| self.res.row_of[j];
        let mut categories: Option<Vec<draw::Category>> = None;
        let value: Vec<f64> = if color == "motion" {
            let (Some(m), Some(n)) = (self.res.runs.text.get("motion"), self.res.runs.col("motion_n")) else {
                return err(format!(
                    "{}: runs has no motion column (written by a gearsweep from before 2026-12-15); run the spec again, or --color a runs column",
                    self.res.dir.display()
                ));
            };
            categories = Some(MOTION_CATEGORIES.iter().map(|(l, c)| (l.to_string(), *c)).collect());
            jobs.iter().map(|j| motion_category(m[row(j)].as_deref(), n[row(j)]) as f64).collect()
        } else if color == "attractor" {
            let a: Vec<f64> =
                self.res.runs.col("attractor").map(|c| jobs.iter().map(|j| c[row(j)]).collect()).unwrap_or_default();
            if a.iter().all(|x| !x.is_finite()) {
                return err(format!(
                    "{}: no attractor numbers in runs: they are computed for grids over initial conditions (x0_* axes, e.g. x0_xh and x0_dxh) with [outputs] poincare = true",
                    self.res.dir.display()
                ));
            }
            // one category per attractor, named by the motion of its first job; the
            // jobs without a record last
            let count = a.iter().filter(|x| x.is_finite()).fold(0.0f64, |m, &x| m.max(x)) as usize + 1;
            // ten colours tell attractors apart; beyond them one category holds the rest
            let shown = if count > ATTRACTORS_SHOWN { ATTRACTORS_SHOWN - 1 } else { count };
            let motion = self.res.runs.text.get("motion");
            let n = self.res.runs.col("motion_n");
            let mut cats: Vec<draw::Category> = (0..shown)
                .map(|i| {
                    let first = jobs.iter().zip(&a).find(|(_, &x)| x == i as f64).map(|(j, _)| row(j));
                    let what = match (first, motion, n) {
                        (Some(r), Some(m), Some(n)) => match m[r].as_deref() {
                            Some("periodic") => format!(": periodic {}T", n[r]),
                            Some(other) => format!(": {}", other.replace('_', "-")),
                            None => String::new(),
                        },
                        _ => String::new(),
                    };
                    (format!("attractor {i}{what}"), draw::palette(i))
                })
                .collect();
            if shown < count {
                cats.push((format!("attractors {shown} to {}", count - 1), (200, 200, 200)));
            }
            let none = cats.len() as f64;
            cats.push(("no record (not ok)".into(), (40, 40, 40)));
            categories = Some(cats);
            a.iter().map(|&x| if x.is_finite() { x.min(shown as f64) } else { none }).collect()
        } else {
            let Some(c) = self.res.runs.col(&color) else {
                let hint = data::did_you_mean(&color, self.res.runs.num.keys().map(|s| s.as_str()).chain(["motion"]));
                return err(format!("--color {color}: not motion, attractor nor a numeric runs column{hint}"));
            };
            jobs.iter().map(|j| c[row(j)]).collect()
        };
        let sorted = |col: &str| {
            let mut v: Vec<f64> = jobs.iter().map(|j| self.res.run_value(*j, col)).collect();
            v.sort_by(f64::total_cmp);
            v.dedup();
            v
        };
        let (xs, ys) = (sorted(&xn), sorted(&yn));
        let (xe, ye) = (cell_edges(&xs), cell_edges(&ys));
        let at = |v: &[f64], x: f64| v.partition_point(|&a| a < x);
        let mut cells = Vec::with_capacity(jobs.len());
        for (j, &v) in jobs.iter().zip(&value) {
            let (i, k) = (at(&xs, self.res.run_value(*j, &xn)), at(&ys, self.res.run_value(*j, &yn)));
            cells.push([xe[i].0, xe[i].1, ye[k].0, ye[k].1, v]);
        }
        let scale = if let Some(c) = categories {
            draw::Scale::Categories(c)
        } else if color.contains("lyapunov") {
            draw::Scale::Diverging
        } else {
            draw::Scale::Viridis
        };
        let value_label = if color == "motion" || color == "attractor" { color.clone() } else { axis_label(&color) };
        Ok(Figure::Heat(Heat { x_label: axis_label(&xn), y_label: axis_label(&yn), value_label, cells, scale }))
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

    fn lines(&self) -> PResult<Figure> {
        let yn = self.y_required("rms_xh, mean_force_N or flash_at_mean_force_K")?;
        let (xn, groups) = self.runs_groups()?;
        let series = groups
            .into_iter()
            .map(|(label, jobs)| {
                let pts: Vec<(f64, f64)> =
                    jobs.iter().map(|j| (self.res.run_value(*j, &xn), self.res.run_value(*j, &yn))).collect();
                // markers while they can be told apart
                let mark = if pts.len() <= 60 { Mark::LinesPoints } else { Mark::Lines };
                Series::new(label, pts, mark)
            })
            .collect();
        let panel = Panel { x_label: axis_label(&xn), y_label: axis_label(&yn), series, h_line: None };
        Ok(Figure::Panels { panels: vec![panel], first_share: 1.0 })
    }

    fn table(&self, title: &str) -> PResult<String> {
        let yn = self.y_required("mean_force_N")?;
        let (xn, groups) = self.runs_groups()?;
        let status = self.res.runs.text.get("status");
        let mut xs: Vec<f64> = groups.iter().flat_map(|(_, j)| j.iter().map(|j| self.res.run_value(*j, &xn))).collect();
        xs.sort_by(f64::total_cmp);
        xs.dedup_by(|a, b| data::Cond::Eq(*b).num(*a));
        let one = groups.len() == 1 && groups[0].0.is_empty();
        // cells[g][i]: series g at the i-th x value
        let cells: Vec<Vec<String>> = groups
            .iter()
            .map(|(_, jobs)| {
                xs.iter()
                    .map(|x| {
                        let j = jobs.iter().find(|j| data::Cond::Eq(*x).num(self.res.run_value(**j, &xn)));
                        j.map(|j| {
                            let v = fmt_value(self.res.run_value(*j, &yn));
                            match status.and_then(|s| s[self.res.row_of[j]].clone()) {
                                Some(s) if s != "ok" => format!("{v} ({s})"),
                                _ => v,
                            }
                        })
                        .unwrap_or_default()
                    })
                    .collect()
            })
            .collect();
        let series: Vec<String> = groups.iter().map(|(l, _)| if one { yn.clone() } else { l.clone() }).collect();
        let xtext: Vec<String> = xs.iter().map(|x| fmt_value(*x)).collect();
        let row = |first: &str, rest: &mut dyn Iterator<Item = &str>| {
            let mut s = format!("| {first} |");
            for c in rest {
                s.push_str(&format!(" {c} |"));
            }
            s.push('\n');
            s
        };
        let mut md = format!("Table: {title}. {} by {}.\n\n", axis_label(&yn), axis_label(&xn));
        if self.args.transpose {
            // the paper's layout: the axis values as columns, one row per series
            md.push_str(&row(&xn, &mut xtext.iter().map(|s| s.as_str())));
            md.push_str(&"|---".repeat(xs.len() + 1));
            md.push_str("|\n");
            for (g, label) in series.iter().enumerate() {
                md.push_str(&row(label, &mut cells[g].iter().map(|s| s.as_str())));
            }
        } else {
            md.push_str(&row(&xn, &mut series.iter().map(|s| s.as_str())));
            md.push_str(&"|---".repeat(groups.len() + 1));
            md.push_str("|\n");
            for (i, x) in xtext.iter().enumerate() {
                md.push_str(&row(x, &mut cells.iter().map(|c| c[i].as_str())));
            }
        }
        Ok(md)
    }

    /// A tables column over the mesh phase, one line per job (System I's sampled period
    /// unless `--select round=…` picks System III rounds).
    fn over_phase(&self, default_y: &str) -> PResult<Figure> {
        let mut sel = self.sel.to_vec();
        if !sel.iter().any(|s| s.column == "round" || s.column == "stage") {
            sel.push(Select { column: "stage".into(), cond: data::Cond::Text("system_i".into()) });
        }
        let ctx = Ctx { res: self.res, args: self.args, sel: &sel };
        let (f, jobs, per) = ctx.load("tables", &outputs_fix("tables = true"))?;
        let yn = self.args.y.as_deref().unwrap_or(default_y);
        let xn = self.args.x.as_deref().unwrap_or("phase");
        let xs = self.column(&f, xn, "tables")?;
        let ys = if yn == "stiffness" {
            // k̄(φ) = k̄_h/(1 + k̄_h·c̄_Δ(φ)) with k̄_h at the phase (sections 4 and 10:
            // Ω·τ = 2π·(n + φ) at phase φ of period n).
            let c = self.column(&f, "thermal_compliance", "tables")?;
            let ids = f.col("job_id").expect("job_id");
            let ph = self.column(&f, "phase", "tables")?;
            (0..f.rows)
                .map(|r| {
                    let j = ids[r] as u64;
                    let (kappa, phi_h) = (self.res.run_value(j, "kappa"), self.res.run_value(j, "phi_h"));
                    let kh = mesh_stiffness(kappa, 2.0 * std::f64::consts::PI * ph[r] + phi_h);
                    combined_stiffness(kh, c[r])
                })
                .collect()
        } else {
            self.column(&f, yn, "tables")?
        };
        let rounds = f.col("round");
        let mut series = Vec::new();
        let varying = self.res.varying_axes(&jobs, &[]);
        let mut n_series = 0;
        for (job, rows) in &per {
            // a job with several rounds selected gives a line per round
            let mut by_round: BTreeMap<i64, Vec<usize>> = BTreeMap::new();
            for &r in rows {
                let k = rounds.map(|c| c[r]).filter(|v| v.is_finite()).map(|v| v as i64).unwrap_or(-1);
                by_round.entry(k).or_default().push(r);
            }
            n_series += by_round.len();
            for (round, rs) in by_round {
                let mut label = self.res.label(*job, &varying);
                if round >= 0 {
                    label = if label.is_empty() { format!("round {round}") } else { format!("{label}, round {round}") };
                }
                series.push(Series::new(label, rs.iter().map(|&r| (xs[r], ys[r])).collect(), Mark::LinesPoints));
            }
        }
        self.too_many(n_series)?;
        let panel = Panel { x_label: axis_label(xn), y_label: axis_label(yn), series, h_line: None };
        Ok(Figure::Panels { panels: vec![panel], first_share: 1.0 })
    }

    fn per_round(&self) -> PResult<Figure> {
        let (f, jobs, per) = self.load("rounds", "only System III runs rounds")?;
        let yn = self.args.y.as_deref().unwrap_or("wear_max_um");
        let (xs, ys) = (self.column(&f, "round", "rounds")?, self.column(&f, yn, "rounds")?);
        self.too_many(per.len())?;
        let varying = self.res.varying_axes(&jobs, &[]);
        let series = per
            .iter()
            .map(|(job, rows)| {
                Series::new(self.res.label(*job, &varying), rows.iter().map(|&r| (xs[r], ys[r])).collect(), Mark::Lines)
            })
            .collect();
        let panel = Panel { x_label: axis_label("round"), y_label: axis_label(yn), series, h_line: None };
        Ok(Figure::Panels { panels: vec![panel], first_share: 1.0 })
    }

    fn backlash(&self) -> PResult<Figure> {
        let (jobs, _) = self.res.apply(self.sel, &self.res.runs, "runs")?;
        self.too_many(jobs.len())?;
        let varying = self.res.varying_axes(&jobs, &[]);
        let mut series = Vec::new();
        for j in &jobs {
            let mut p = Params::default();
            for n in Params::NAMES {
                let v = self.res.run_value(*j, n);
                if v.is_finite() {
                    let _ = p.set(n, v);
                }
            }
            let fr = Fractal::new(&FractalInputs::of(&p));
            // the last sampled period, n = sample_period − 1 (the paper's 2716th)
            let n0 = self.res.run_value(*j, "sample_period") - 1.0;
            let per_period = 2000usize;
            let pts = (0..=per_period)
                .map(|i| {
                    let tau = (n0 + i as f64 / per_period as f64) * fr.period;
                    (tau, half_backlash(p.b0, fr.z(tau), 0.0))
                })
                .collect();
            series.push(Series::new(self.res.label(*j, &varying), pts, Mark::Lines));
        }
        let panel = Panel { x_label: axis_label("tau"), y_label: axis_label("backlash"), series, h_line: None };
        Ok(Figure::Panels { panels: vec![panel], first_share: 1.0 })
    }
}

/// Attractors a basin map colours one by one (the palette's size).
const ATTRACTORS_SHOWN: usize = 10;

/// The motion states of a map, in legend order, with their colours.
const MOTION_CATEGORIES: [(&str, (u8, u8, u8)); 8] = [
    ("periodic 1T", (31, 119, 180)),
    ("periodic 2T", (44, 160, 44)),
    ("periodic 3T", (188, 189, 34)),
    ("periodic 4T+", (148, 103, 189)),
    ("quasi-periodic", (23, 190, 207)),
    ("chaotic", (214, 39, 40)),
    ("stopped", (40, 40, 40)),
    ("unresolved", (200, 200, 200)),
];

/// The index in [`MOTION_CATEGORIES`] of a row's motion and motion_n.
fn motion_category(motion: Option<&str>, n: f64) -> usize {
    match motion {
        Some("periodic") if n <= 1.0 => 0,
        Some("periodic") if n <= 2.0 => 1,
        Some("periodic") if n <= 3.0 => 2,
        Some("periodic") => 3,
        Some("quasi_periodic") => 4,
        Some("chaotic") => 5,
        Some("stopped") => 6,
        _ => 7,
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
