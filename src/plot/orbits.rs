//! The figures of orbits: the phase portrait with its Poincaré points, the bifurcation
//! diagram (Poincaré points over an axis, with the top exponent beneath) and the 3-D
//! spectrum over an axis.

use super::data::{axis_label, err, PResult};
use super::draw::{Figure, Heat, Mark, Panel, Series};
use super::style::{kind_color, motion_category, MOTION_CATEGORIES};
use super::{cell_edges, draw, outputs_fix, Ctx};

impl Ctx<'_> {
    pub(super) fn phase(&self) -> PResult<Figure> {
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

    pub(super) fn bifurcation(&self) -> PResult<Figure> {
        let (f, jobs, per) = self.load("poincare", &outputs_fix("poincare = true"))?;
        let xn = self.x_axis(&jobs)?;
        let yn = self.args.y.as_deref().unwrap_or("xh");
        let (xs, ys) = (self.column(&f, &xn, "poincare")?, self.column(&f, yn, "poincare")?);
        let groups = self.groups(&jobs, &xn);
        let mut top = Vec::new();
        let mut low = Vec::new();
        if self.args.color.as_deref() == Some("motion") {
            top = self.by_motion(&jobs, &per, &xs, &ys)?;
        }
        for (label, members) in &groups {
            if top.is_empty() || self.args.color.is_none() {
                let pts: Vec<(f64, f64)> = members.iter().filter_map(|j| per.get(j)).flatten().map(|&r| (xs[r], ys[r])).collect();
                let mut s = Series::new(label.clone(), pts, Mark::Points);
                if label.ends_with("up sweep") {
                    // under the down-sweep's smaller dots, so that both show where they agree
                    s.radius = 2;
                }
                top.push(s);
            }
            let mut lya: Vec<(f64, f64)> =
                members.iter().map(|j| (self.res.run_value(*j, &xn), self.res.run_value(*j, "top_lyapunov"))).collect();
            lya.sort_by(|a, b| a.0.total_cmp(&b.0));
            if lya.iter().any(|p| p.1.is_finite()) {
                let mut s = Series::new(label.clone(), lya, Mark::Lines);
                s.radius = 1;
                low.push(s);
            }
        }
        top.extend(self.transition_marks(&jobs, &xn, &top)?);
        let mut panels =
            vec![Panel { x_label: axis_label(&xn), y_label: format!("Poincaré {}", axis_label(yn)), series: top, h_line: None }];
        if !low.is_empty() {
            panels.push(Panel { x_label: axis_label(&xn), y_label: axis_label("top_lyapunov"), series: low, h_line: Some(0.0) });
        }
        Ok(Figure::Panels { panels, first_share: 0.62 })
    }

    /// The Poincaré points coloured by their job's motion (the map's categories).
    fn by_motion(&self, jobs: &[u64], per: &super::PerJob, xs: &[f64], ys: &[f64]) -> PResult<Vec<Series>> {
        let (Some(m), Some(n)) = (self.res.runs.text.get("motion"), self.res.runs.col("motion_n")) else {
            return err(format!(
                "{}: runs has no motion column (this gearsweep writes one in every run); run the spec again, or drop --color",
                self.res.dir.display()
            ));
        };
        let mut cats: Vec<Vec<(f64, f64)>> = vec![Vec::new(); MOTION_CATEGORIES.len()];
        for j in jobs {
            let r = self.res.row_of[j];
            let c = motion_category(m[r].as_deref(), n[r]);
            cats[c].extend(per.get(j).into_iter().flatten().map(|&q| (xs[q], ys[q])));
        }
        Ok(cats
            .into_iter()
            .zip(MOTION_CATEGORIES)
            .filter(|(p, _)| !p.is_empty())
            .map(|(p, (label, rgb))| {
                let mut s = Series::new(label, p, Mark::Points);
                s.rgb = Some(rgb);
                s
            })
            .collect())
    }

    /// One marker per located transition of bifurcations.parquet between the drawn
    /// jobs, along the line's x, below the drawn points: a series per kind.
    fn transition_marks(&self, jobs: &[u64], xn: &str, drawn: &[Series]) -> PResult<Vec<Series>> {
        use crate::store::rows::DERIVED;
        let path = crate::store::dir::ResultsDir::new(&self.res.dir).table(DERIVED);
        let Ok((b, _)) = crate::store::read_parquet(&path) else { return Ok(Vec::new()) };
        let v = crate::store::view::View::new(DERIVED, &b);
        let (axis, kind, loc, ja) = (v.str_opt("axis"), v.str_opt("kind"), v.f64_opt("located"), v.u64_opt("job_a"));
        let (Some(axis), Some(kind), Some(loc), Some(ja)) = (axis, kind, loc, ja) else { return Ok(Vec::new()) };
        let shown: std::collections::HashSet<u64> = jobs.iter().copied().collect();
        let (lo, hi) = match super::draw::range(drawn.iter().flat_map(|s| s.points.iter().map(|p| p.1))) {
            Some(r) => r,
            None => return Ok(Vec::new()),
        };
        let y = lo - 0.04 * (hi - lo).max(1e-12);
        let mut out = Vec::new();
        for k in crate::observe::transitions::Kind::ALL {
            let pts: Vec<(f64, f64)> = (0..b.num_rows())
                .filter(|&r| kind.value(r) == k.as_str() && axis.value(r) == xn && shown.contains(&ja.value(r)))
                .map(|r| (loc.value(r), y))
                .collect();
            if pts.is_empty() {
                continue;
            }
            let mut s = Series::new(format!("{} ({})", k.as_str().replace('_', " "), pts.len()), pts, Mark::Points);
            s.rgb = Some(kind_color(k));
            s.radius = 5;
            out.push(s);
        }
        Ok(out)
    }

    pub(super) fn spectrum3d(&self) -> PResult<Figure> {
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
}
