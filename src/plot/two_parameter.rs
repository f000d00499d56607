//! `--kind curves`: a `[continue.curve]` run's two-parameter curves, the branch's
//! parameter across and the second up, each curve a line in its kind's colour, the
//! branch's own located points (where the curves start) marked.

use super::data::{err, PResult};
use super::draw::{Figure, Mark, Panel, Series};
use super::style::special_color;
use super::Ctx;
use crate::store::curves::read;
use crate::store::dir::ResultsDir;
use std::collections::BTreeMap;

/// A curve's kind and its points (p, p2).
type Curve<'a> = (&'a str, Vec<(f64, f64)>);

impl Ctx<'_> {
    pub(super) fn two_parameter(&self) -> PResult<Figure> {
        if self.args.x.is_some() || self.args.y.is_some() {
            return err(
                "--x, --y: a curve figure draws the branch's parameter across and the curve's second parameter up; drop them"
                    .to_string(),
            );
        }
        let path = ResultsDir::new(&self.res.dir).table("curves");
        if !path.exists() {
            return err(format!(
                "{}: no curves.parquet; a spec with a [continue.curve] table writes it (see GUIDE.md, continuation)",
                self.res.dir.display()
            ));
        }
        let (b, _) = crate::store::read_parquet(&path).map_err(|e| super::data::PlotError(e.to_string()))?;
        let rows = read(&b).map_err(|e| super::data::PlotError(format!("curves.parquet: {e}")))?;
        let (jobs, _) = self.res.apply(self.sel, &self.res.runs, "runs")?;
        let mut by: BTreeMap<(u64, u32), Curve> = BTreeMap::new();
        let mut second = String::new();
        for r in rows.iter().filter(|r| jobs.binary_search(&r.job_id).is_ok()) {
            second.clone_from(&r.parameter);
            if let Some(q) = r.at.as_ref() {
                by.entry((r.job_id, r.curve)).or_insert((r.kind.as_str(), Vec::new())).1.push((q.point.p, q.p2));
            }
        }
        if by.is_empty() {
            return err(format!("{}: no curve points (after the selection)", self.res.dir.display()));
        }
        let first = self.spec_continuation_parameter().unwrap_or_else(|| "p".into());
        let mut series = Vec::new();
        let mut starts: BTreeMap<&str, Vec<(f64, f64)>> = BTreeMap::new();
        for ((job, cv), (kind, pts)) in &by {
            let mut s = Series::new(format!("job {job} curve {cv}: {kind}"), pts.clone(), Mark::Lines);
            s.rgb = Some(special_color(kind));
            series.push(s);
            starts.entry(kind).or_default().push(pts[0]);
        }
        for (kind, pts) in starts {
            let mut s = Series::new(format!("{kind} located on the branch"), pts, Mark::Points);
            s.rgb = Some(special_color(kind));
            s.radius = 6;
            series.push(s);
        }
        let panel =
            Panel { x_label: super::data::axis_label(&first), y_label: super::data::axis_label(&second), series, h_line: None };
        Ok(Figure::Panels { panels: vec![panel], first_share: 1.0 })
    }

    /// The `[continue]` parameter of the results' spec.
    fn spec_continuation_parameter(&self) -> Option<String> {
        let (b, _) = crate::store::read_parquet(&ResultsDir::new(&self.res.dir).table("branches")).ok()?;
        crate::store::branches::read(&b).ok()?.first().map(|r| r.parameter.clone())
    }
}
