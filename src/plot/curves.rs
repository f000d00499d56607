//! Curves and tables: a runs column over an axis (`lines`, `table`), the per-bin tables
//! over the mesh phase (`mesh`), per-round wear (`wear`) and the fractal backlash.

use super::data::{axis_label, PResult};
use super::draw::{Figure, Mark, Panel, Series};
use super::{data, outputs_fix, Ctx};
use crate::model::backlash::{half_backlash, Fractal, FractalInputs};
use crate::model::mesh::{combined_stiffness, mesh_stiffness};
use crate::model::Params;
use crate::store::schema::fmt_value;
use data::Select;
use std::collections::BTreeMap;

impl Ctx<'_> {
    pub(super) fn lines(&self) -> PResult<Figure> {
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

    pub(super) fn table(&self, title: &str) -> PResult<String> {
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
    pub(super) fn over_phase(&self, default_y: &str) -> PResult<Figure> {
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

    pub(super) fn per_round(&self) -> PResult<Figure> {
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

    pub(super) fn backlash(&self) -> PResult<Figure> {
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
