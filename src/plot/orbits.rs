//! The figures of orbits: the phase portrait with its Poincaré points, the bifurcation
//! diagram (Poincaré points over an axis, with the top exponent beneath) and the 3-D
//! spectrum over an axis.

use super::data::{axis_label, err, PResult};
use super::draw::{Figure, Heat, Mark, Panel, Series};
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
