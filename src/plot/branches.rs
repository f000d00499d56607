//! `--kind branches`: a `[continue]` run's branches over their parameter, stable parts
//! solid and unstable parts dashed, each located special point marked in its kind's
//! colour, over the sweep's own rows (its RMS of Xh per job) when the y column is the
//! response.

use super::data::{err, PResult};
use super::draw::{Figure, Mark, Panel, Series};
use super::style::special_color;
use super::Ctx;
use crate::integrate::continuation::{Point, Special};
use crate::store::branches::{read, BranchRow};
use crate::store::dir::ResultsDir;
use std::collections::BTreeMap;

/// The y values a branch figure may draw, from each point.
const Y_COLUMNS: [&str; 4] = ["response", "mu_max", "xh", "wear_initial_max_um"];

fn y_of(p: &Point, y: &str) -> f64 {
    match y {
        "response" => p.response,
        "mu_max" => p.multipliers.first().map_or(f64::NAN, |&m| crate::integrate::floquet::modulus(m)),
        "xh" => p.x[crate::model::XH],
        _ => p.outcome.unwrap_or(f64::NAN),
    }
}

impl Ctx<'_> {
    pub(super) fn branches(&self) -> PResult<Figure> {
        let y = self.args.y.clone().unwrap_or_else(|| "response".into());
        if !Y_COLUMNS.contains(&y.as_str()) {
            return err(format!("--y {y}: a branch figure draws one of {}", Y_COLUMNS.join(", ")));
        }
        if self.args.x.is_some() {
            return err("--x: a branch figure's horizontal axis is the branch's parameter; drop --x".to_string());
        }
        let path = ResultsDir::new(&self.res.dir).table("branches");
        if !path.exists() {
            return err(format!(
                "{}: no branches.parquet; a spec with a [continue] table writes it (see GUIDE.md, continuation)",
                self.res.dir.display()
            ));
        }
        let (b, _) = crate::store::read_parquet(&path).map_err(|e| super::data::PlotError(e.to_string()))?;
        let rows = read(&b).map_err(|e| super::data::PlotError(format!("branches.parquet: {e}")))?;
        // --select chooses jobs (runs columns, grid axes)
        let (jobs, _) = self.res.apply(self.sel, &self.res.runs, "runs")?;
        let keep = |r: &BranchRow| jobs.binary_search(&r.job_id).is_ok();
        let mut by: BTreeMap<(u64, u32), Vec<&Point>> = BTreeMap::new();
        let mut parameter = String::new();
        for r in rows.iter().filter(|r| keep(r)) {
            parameter.clone_from(&r.parameter);
            if let Some(p) = r.point.as_ref() {
                by.entry((r.job_id, r.branch)).or_default().push(p);
            }
        }
        if by.is_empty() {
            return err(format!("{}: no branch points (after the selection)", self.res.dir.display()));
        }
        let mut series = Vec::new();
        // the sweep's own jobs under the branches: their RMS of Xh at their parameter
        if y == "response" {
            let pts: Vec<(f64, f64)> =
                jobs.iter().map(|&j| (self.res.run_value(j, &parameter), self.res.run_value(j, "rms_xh"))).collect();
            let mut s = Series::new("sweep (rms_xh of each job)", pts, Mark::Points);
            s.rgb = Some((160, 160, 160));
            s.radius = 3;
            series.push(s);
        }
        for (k, ((job, br), pts)) in by.iter().enumerate() {
            // runs of equal stability, each sharing its first point with the run before
            let mut start = 0;
            let mut first = true;
            for i in 1..=pts.len() {
                if i < pts.len() && (pts[i].unstable() > 0) == (pts[start].unstable() > 0) {
                    continue;
                }
                let stable = pts[start].unstable() == 0;
                let from = start.saturating_sub(1);
                let run: Vec<(f64, f64)> = pts[from..i].iter().map(|p| (p.p, y_of(p, &y))).collect();
                let label = if first { format!("job {job} branch {br} (stable solid, unstable dashed)") } else { String::new() };
                first = false;
                let mut s = Series::new(label, run, if stable { Mark::Lines } else { Mark::Dashed });
                s.color = Some(k);
                series.push(s);
                start = i;
            }
        }
        let mut kinds: BTreeMap<&str, Vec<(f64, f64)>> = BTreeMap::new();
        for p in by.values().flatten() {
            if let Some(sp) = p.special.filter(|s| !matches!(s, Special::Start | Special::End)) {
                kinds.entry(sp.as_str()).or_default().push((p.p, y_of(p, &y)));
            }
        }
        for (kind, pts) in kinds {
            let mut s = Series::new(kind, pts, Mark::Points);
            s.rgb = Some(special_color(kind));
            s.radius = 6;
            series.push(s);
        }
        let y_label = crate::store::schema::table("branches")
            .and_then(|t| t.column(&y).map(|c| c.axis_label()))
            .unwrap_or_else(|| y.clone());
        let panel = Panel { x_label: super::data::axis_label(&parameter), y_label, series, h_line: None };
        Ok(Figure::Panels { panels: vec![panel], first_share: 1.0 })
    }
}
