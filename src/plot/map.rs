//! The state map: a heat map of a runs column (or the motion class, or the attractor of
//! a basin) over two grid axes, one cell per job.

use super::data::{axis_label, err, PResult};
use super::draw::{Figure, Heat};
use super::style::{self, motion_category, MOTION_CATEGORIES};
use super::{cell_edges, data, draw, Ctx};
use data::PlotError;

impl Ctx<'_> {
    /// A state map: one cell per (x, y) grid point of the selected runs.
    pub(super) fn map(&self) -> PResult<Figure> {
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
        for (flag, c) in [("--x", &xn), ("--y", &yn)] {
            if !self.res.spec.axes.iter().any(|a| a.columns[0].0 == *c) {
                return err(format!(
                    "{flag} {c}: a runs column, not a grid axis; a map's axes are grid axes ({}); colour the cells by it with --color {c}",
                    self.axis_labels()
                ));
            }
        }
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
        if let Some(d) = self.res.runs.text.get("direction") {
            let dirs: std::collections::BTreeSet<&str> = jobs.iter().filter_map(|j| d[self.res.row_of[j]].as_deref()).collect();
            if dirs.len() > 1 {
                return err(format!(
                    "a map has one job per cell, but these runs swept both directions ({}; direction = \"both\"), one job of each per cell: choose one with --select direction=up or --select direction=down",
                    dirs.into_iter().collect::<Vec<_>>().join(" and ")
                ));
            }
        }
        let color = self.args.color.clone().unwrap_or_else(|| "motion".into());
        let row = |j: &u64| self.res.row_of[j];
        let mut categories: Option<Vec<draw::Category>> = None;
        let value: Vec<f64> = if color == "motion" {
            let (Some(m), Some(n)) = (self.res.runs.text.get("motion"), self.res.runs.col("motion_n")) else {
                return err(format!(
                    "{}: runs has no motion column (this gearsweep writes one in every run); run the spec again, or --color a runs column",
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
            let shown = if count > style::PALETTE_LEN { style::PALETTE_LEN - 1 } else { count };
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
                cats.push((format!("attractors {shown} to {}", count - 1), style::REST));
            }
            let none = cats.len() as f64;
            cats.push(("no record (not ok)".into(), style::NONE));
            categories = Some(cats);
            a.iter().map(|&x| if x.is_finite() { x.min(shown as f64) } else { none }).collect()
        } else {
            let Some(c) = self.res.runs.col(&color) else {
                let hint = data::did_you_mean(&color, self.res.runs.num.keys().map(|s| s.as_str()).chain(["motion"]));
                return err(format!("--color {color}: not motion, attractor nor a numeric runs column{hint}"));
            };
            jobs.iter().map(|j| c[row(j)]).collect()
        };
        let (cx, cy) = (job_cells(self.res, &jobs, &xn), job_cells(self.res, &jobs, &yn));
        let cells = (0..jobs.len()).map(|i| [cx[i].0, cx[i].1, cy[i].0, cy[i].1, value[i]]).collect();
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
}

/// The cell of each of `jobs` along the grid column `c`: halfway to its neighbours among
/// the jobs' values of `c` (as wide on the outer side as on the inner). With `[refine]`
///, a job of level L on a refined axis stands for the cell of the grid's
/// spacing / 2^L around it, so refined runs draw as a quadtree (small cells along the
/// boundaries, drawn after the coarse ones they cover); the chart's edges are half the
/// finest spacing beyond the axis's first and last values. `gearsweep plot --kind map`
/// and `gearsweep report` draw these cells.
pub(crate) fn job_cells(res: &data::Results, jobs: &[u64], c: &str) -> Vec<(f64, f64)> {
    let mut v: Vec<f64> = jobs.iter().map(|j| res.run_value(*j, c)).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    let e = cell_edges(&v);
    let at = |x: f64| v.partition_point(|&a| a < x);
    let refined = res.spec.refine.as_ref().and_then(|r| {
        let a = res.spec.axes.iter().position(|a| a.columns[0].0 == c).filter(|&a| a < r.dims)?;
        let v = &res.spec.axes[a].columns[0].1;
        let h = 0.5 * (v[1] - v[0]).abs();
        let fine = h / 2f64.powi(r.levels as i32);
        let (lo, hi) = (v[0].min(v[v.len() - 1]), v[0].max(v[v.len() - 1]));
        Some((h, lo - fine, hi + fine))
    });
    jobs.iter()
        .map(|&j| {
            let x = res.run_value(j, c);
            match refined {
                Some((h, lo, hi)) => {
                    let h = h / 2f64.powi(res.run_value(j, "level").max(0.0) as i32);
                    ((x - h).max(lo), (x + h).min(hi))
                }
                None => e.get(at(x)).copied().unwrap_or((f64::NAN, f64::NAN)),
            }
        })
        .collect()
}
