//! Job results as table rows, in the column order [`super::schema`] declares (column
//! names are part of the interface: docs/OUTPUTS.md, `gearsweep columns`).

use super::schema::{self, TableSchema};
use super::{Columns, SchemaError};
use crate::integrate::continuation::Point;
use crate::integrate::floquet::modulus;
use crate::job::JobResult;
use crate::model::{Params, RunSettings, State, COORDS, N_COORDS, N_STATE, XH};
use crate::observe::regime::Motion;

/// The tables of a results directory, in writing order (`runs` last: a part is complete
/// once its runs file exists).
pub const TABLES: [&str; 8] = ["poincare", "spectrum", "tables", "rounds", "trajectory", "branches", "curves", "runs"];

/// The table derived from the runs rows once a run or merge is whole.
pub const DERIVED: &str = "bifurcations";

/// Every table file a results directory may hold: [`TABLES`], then [`DERIVED`].
pub const FILES: [&str; 9] = ["poincare", "spectrum", "tables", "rounds", "trajectory", "branches", "curves", "runs", DERIVED];

/// The state columns: 9 positions then 9 velocities `d<coord>`.
pub fn state_columns() -> Vec<String> {
    COORDS.iter().map(|c| c.to_string()).chain(COORDS.iter().map(|c| format!("d{c}"))).collect()
}

/// Rows of every table for a set of job results, keyed by table name.
#[derive(Debug)]
pub struct TableRows {
    tables: Vec<Columns>,
}

impl Default for TableRows {
    fn default() -> Self {
        Self::new()
    }
}

/// A tangent's norm over the arclength's entries: the section's 18 and the parameter.
pub fn arc_norm(t: &[f64]) -> f64 {
    let n = t.len();
    (t[..N_STATE.min(n - 1)].iter().map(|v| v * v).sum::<f64>() + t[n - 1] * t[n - 1]).sqrt()
}

/// The orbit's columns (schema's `ORBIT`) of a point, or nulls.
fn orbit_columns(t: &mut Columns, pt: Option<&Point>) -> Result<(), SchemaError> {
    t.u32("unstable", pt.map(|p| p.unstable() as u32))?;
    t.f64("mu_max", pt.and_then(|p| p.multipliers.first()).map(|&m| modulus(m)))?;
    t.list("mu_re", pt.map(|p| p.multipliers.iter().map(|m| m.0).collect()))?;
    t.list("mu_im", pt.map(|p| p.multipliers.iter().map(|m| m.1).collect()))?;
    t.f64("response", pt.map(|p| p.response))?;
    t.u32("switches", pt.and_then(|p| p.switches).map(|s| s.count as u32))?;
    t.f64("gap_min", pt.and_then(|p| p.switches).map(|s| s.nearest))?;
    t.f64("wear_initial_max_um", pt.and_then(|p| p.outcome))?;
    t.u32("iterations", pt.map(|p| p.iterations))?;
    t.f64("residual", pt.map(|p| p.residual))?;
    Ok(())
}

fn state_nulls(t: &mut Columns, names: &[String]) -> Result<(), SchemaError> {
    for n in names {
        t.f64(n, None)?;
    }
    t.end_row()
}

fn state_row(t: &mut Columns, names: &[String], s: &State) -> Result<(), SchemaError> {
    for (i, n) in names.iter().enumerate() {
        t.f64(n, Some(s[i]))?;
    }
    t.end_row()
}

impl TableRows {
    /// Empty tables, one per declared schema.
    pub fn new() -> Self {
        TableRows { tables: schema::tables().iter().map(Columns::new).collect() }
    }
    /// Rows held over all tables.
    pub fn total_rows(&self) -> usize {
        self.tables.iter().map(Columns::rows).sum()
    }
    /// The table of that name (one of [`TABLES`]).
    pub fn get(&mut self, name: &str) -> &mut Columns {
        self.tables.iter_mut().find(|c| c.schema().name == name).expect("TABLES and the schema list the same tables")
    }
    /// Every table with its schema, in writing order.
    pub fn iter(&self) -> impl Iterator<Item = (&'static TableSchema, &Columns)> {
        self.tables.iter().map(|c| (c.schema(), c))
    }

    /// A `[continue]` job's branches: one row per point, one `failed` row for a branch
    /// without points.
    fn push_branches(&mut self, r: &JobResult, names: &[String]) -> Result<(), SchemaError> {
        let t = self.get("branches");
        for b in &r.branches {
            let last = b.points.len().saturating_sub(1);
            let rows = b.points.iter().map(Some).enumerate().collect::<Vec<_>>();
            let rows = if rows.is_empty() { vec![(0, None)] } else { rows };
            for (i, pt) in rows {
                t.u64("job_id", r.job_id)?;
                t.u32("branch", Some(b.branch))?;
                t.u32("point", pt.map(|_| i as u32))?;
                t.u32("parent_branch", b.parent.map(|p| p.0))?;
                t.u32("parent_point", b.parent.map(|p| p.1))?;
                t.str("parameter", Some(b.parameter.as_str()))?;
                t.f64("p", Some(pt.map_or(b.p0, |p| p.p)))?;
                t.str("status", Some(if pt.is_some() { "ok" } else { "failed" }))?;
                t.str("special", pt.and_then(|p| p.special).map(|k| k.as_str()))?;
                t.f64("p_err", pt.and_then(|p| p.p_err))?;
                let sh = b.shooting;
                t.u32("periods", sh.map(|s| s.periods as u32))?;
                t.u32("segments", sh.map(|s| s.segments as u32))?;
                t.u64("section_period", sh.map_or(r.final_period, |s| s.n0))?;
                orbit_columns(t, pt)?;
                t.f64("ds", pt.map(|p| p.ds))?;
                t.f64("s", pt.map(|p| p.s))?;
                t.u32("base", pt.and_then(|p| p.base).map(|b| b as u32))?;
                t.str("end", (pt.is_none() || i == last).then_some(b.end.as_str()))?;
                t.list("xs", pt.map(|p| p.xs.iter().flatten().copied().collect()))?;
                t.list("tangent", pt.and_then(|p| p.tangent.clone()))?;
                t.f64("tangent_norm", pt.and_then(|p| p.tangent.as_ref()).map(|v| arc_norm(v)))?;
                match pt {
                    Some(p) => state_row(t, names, &p.x)?,
                    None => state_nulls(t, names)?,
                }
            }
        }
        Ok(())
    }

    /// The `branches` and `curves` rows of job `job_id`'s branches and curves so far alone
    /// (a checkpoint of an unfinished `[continue]` job: `sweep::parts::write_checkpoint`),
    /// as its rows in a part would hold them.
    pub fn left_only(job_id: u64, left: &crate::job::Left) -> Result<[arrow_array::RecordBatch; 2], SchemaError> {
        let mut r = JobResult::empty(job_id, crate::job::System::II, [f64::NAN; crate::model::N_STATE]);
        r.branches = left.branches.clone();
        r.curves = left.curves.clone();
        let mut rows = TableRows::new();
        rows.push_branches(&r, &state_columns())?;
        rows.push_curves(&r)?;
        Ok([rows.get("branches").batch()?, rows.get("curves").batch()?])
    }

    /// A job's two-parameter curves: one row per point, one `failed` row for a curve
    /// without points.
    fn push_curves(&mut self, r: &JobResult) -> Result<(), SchemaError> {
        let t = self.get("curves");
        for c in &r.curves {
            let last = c.points.len().saturating_sub(1);
            let rows = c.points.iter().map(Some).enumerate().collect::<Vec<_>>();
            let rows = if rows.is_empty() { vec![(0, None)] } else { rows };
            for (i, cp) in rows {
                let pt = cp.map(|c| &c.point);
                t.u64("job_id", r.job_id)?;
                t.u32("curve", Some(c.curve))?;
                t.u32("branch", Some(c.branch))?;
                t.u32("point", Some(c.point))?;
                t.str("kind", Some(c.kind.as_str()))?;
                t.str("parameter", Some(c.parameter.as_str()))?;
                t.f64("towards", Some(c.towards))?;
                t.u32("k", cp.map(|_| i as u32))?;
                t.f64("p2", cp.map(|c| c.p2))?;
                t.str("status", Some(if cp.is_some() { "ok" } else { "failed" }))?;
                t.f64("p", pt.map(|p| p.p))?;
                t.f64("p_err", pt.and_then(|p| p.p_err))?;
                orbit_columns(t, pt)?;
                t.f64("s", pt.map(|p| p.s))?;
                t.list("xs", pt.map(|p| p.xs.iter().flatten().copied().collect()))?;
                t.f64("before_p", cp.map(|c| c.before.p))?;
                t.list("before_xs", cp.map(|c| c.before.xs.iter().flatten().copied().collect()))?;
                t.str("end", (cp.is_none() || i == last).then_some(c.end.as_str()))?;
                t.end_row()?;
            }
        }
        Ok(())
    }

    /// Appends one job's rows; `params` and `run` are the job's own values.
    pub fn push(&mut self, r: &JobResult, params: &Params, run: &RunSettings) -> Result<(), SchemaError> {
        let id = r.job_id;
        let runs = self.get("runs");
        runs.u64("job_id", id)?;
        for n in Params::NAMES {
            runs.f64(n, params.get(n))?;
        }
        for n in RunSettings::NAMES {
            runs.f64(n, run.get(n))?;
        }
        runs.str("system", Some(r.system.as_str()))?;
        runs.str("status", Some(r.status.as_str()))?;
        runs.f64("stop_tau", r.stop_tau)?;
        runs.f64("top_lyapunov", r.top_lyapunov)?;
        runs.f64("top_lyapunov_err", r.top_lyapunov_err)?;
        runs.list("lyapunov_spectrum", r.lyapunov_spectrum.clone())?;
        let m = r.motion.motion;
        runs.str("motion", Some(m.as_str()))?;
        runs.u32("motion_n", (m == Motion::Periodic).then_some(r.motion.n))?;
        runs.u32("motion_groups", (m == Motion::QuasiPeriodic).then_some(r.motion.n))?;
        runs.f64("poincare_spread", r.motion.spread)?;
        runs.list("poincare_spreads", (!r.spreads.is_empty()).then(|| r.spreads.clone()))?;
        runs.f64("test01_K", r.motion.k)?;
        let fl = r.floquet.as_ref();
        runs.list("floquet_re", fl.map(|f| f.iter().map(|m| m.0).collect()))?;
        runs.list("floquet_im", fl.map(|f| f.iter().map(|m| m.1).collect()))?;
        runs.f64("floquet_max", fl.and_then(|f| f.first()).map(|&m| modulus(m)))?;
        runs.u32("floquet_window", r.floquet_window.map(|w| w as u32))?;
        runs.f64("floquet_err", r.floquet_err)?;
        runs.str("settled", r.settled.map(|b| if b { "yes" } else { "no" }))?;
        runs.str("settle_note", r.settle_note.as_deref())?;
        runs.u32("extra_records", r.extra_records)?;
        runs.u32("forcing_period", r.forcing_period.map(|w| w as u32))?;
        runs.str("system_i_at", r.system_i_at.as_deref())?;
        // the basin label is computed over the whole sweep when it is compacted
        runs.u32("attractor", None)?;
        runs.str("direction", r.direction.map(|d| d.as_str()))?;
        runs.u32("level", Some(r.level))?;
        runs.list("initial_state", Some(r.initial_state.to_vec()))?;
        runs.u64("initial_period", r.initial_period)?;
        let m = r.moments;
        runs.f64("rms_xh", m.map(|m| m[XH].rms))?;
        runs.f64("std_xh", m.map(|m| m[XH].std))?;
        runs.f64("mean_xh", m.map(|m| m[XH].mean))?;
        for (i, c) in COORDS.iter().enumerate().take(N_COORDS - 1) {
            runs.f64(&format!("rms_{c}"), m.map(|m| m[i].rms))?;
        }
        runs.f64("mean_force_N", r.mean_force_n)?;
        runs.f64("max_force_N", r.max_force_n)?;
        runs.f64("min_force_N", r.min_force_n)?;
        runs.f64("flash_max_K", r.flash_max_k)?;
        runs.f64("flash_mean_K", r.flash_mean_k)?;
        runs.f64("flash_at_mean_force_K", r.flash_at_mean_force_k)?;
        runs.f64("wear_initial_max_um", r.wear_initial_max_um)?;
        runs.f64("wear_initial_mean_um", r.wear_initial_mean_um)?;
        runs.f64("wear_dynamic_max_um", r.wear_dynamic_max_um)?;
        runs.f64("wear_dynamic_mean_um", r.wear_dynamic_mean_um)?;
        runs.f64("max_eccentricity", Some(r.max_eccentricity))?;
        runs.f64("max_h_rho", r.max_h_rho)?;
        runs.bool("step_warning", r.step_warning)?;
        runs.u64("periods_done", r.periods_done)?;
        runs.u64("final_period", r.final_period)?;
        runs.list("final_state", Some(r.final_state.to_vec()))?;
        runs.str("message", r.message.as_deref())?;
        runs.f64("elapsed_s", Some(r.elapsed_s))?;
        runs.end_row()?;

        let names = state_columns();
        self.push_branches(r, &names)?;
        self.push_curves(r)?;
        let p = self.get("poincare");
        for pt in &r.poincare {
            p.u64("job_id", id)?;
            p.u32("k", Some(pt.k))?;
            p.f64("tau", Some(pt.tau))?;
            state_row(p, &names, &pt.state)?;
        }
        let s = self.get("spectrum");
        for l in &r.spectrum {
            s.u64("job_id", id)?;
            s.f64("freq_ratio", Some(l.freq_ratio))?;
            s.f64("amplitude", Some(l.amplitude))?;
            s.end_row()?;
        }
        let t = self.get("tables");
        let nw = run.N_w as usize;
        for st in &r.tables {
            for j in 0..st.mesh_force_n.len() {
                t.u64("job_id", id)?;
                t.str("stage", Some(if st.round.is_some() { "round" } else { "system_i" }))?;
                t.u32("round", st.round)?;
                t.u32("bin", Some(j as u32))?;
                t.f64("phase", Some((j as f64 + 0.5) / nw as f64))?;
                t.f64("mesh_force_N", Some(st.mesh_force_n[j]))?;
                t.f64("flash_K", Some(st.flash_k[j]))?;
                t.f64("thermal_compliance", Some(st.thermal_compliance[j]))?;
                t.f64("wear_um", Some(st.wear_um[j]))?;
                t.end_row()?;
            }
        }
        let ro = self.get("rounds");
        for row in &r.rounds {
            ro.u64("job_id", id)?;
            ro.u32("round", Some(row.round))?;
            ro.f64("wear_max_um", Some(row.wear_max_um))?;
            ro.f64("wear_mean_um", Some(row.wear_mean_um))?;
            ro.f64("flash_max_K", Some(row.flash_max_k))?;
            ro.f64("rms_xh", Some(row.rms_xh))?;
            ro.f64("xh_end", Some(row.xh_end))?;
            ro.end_row()?;
        }
        let tr = self.get("trajectory");
        for (k, tau, state) in &r.trajectory {
            tr.u64("job_id", id)?;
            tr.u32("k", Some(*k))?;
            tr.f64("tau", Some(*tau))?;
            state_row(tr, &names, state)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::job::{run_job, JobInput, Outputs, System};

    /// A System III job with every output fills every column of every table: no value is
    /// out of its declared order, and the Arrow batches build.
    #[test]
    fn a_full_job_fills_every_declared_column() {
        let run = RunSettings { sample_period: 40, rounds: 4, discard_rounds: 1, ..RunSettings::default() };
        let outputs = Outputs { lyapunov_spectrum: 3, spectrum: true, trajectory: 4, ..Outputs::default() };
        let job = JobInput::new(7, System::III, Params::default(), run, outputs);
        let r = run_job(&job);
        let mut rows = TableRows::new();
        rows.push(&r, &job.params, &job.run).unwrap();
        // branches and curves need a [continue] job: the next test fills them
        for (schema, cols) in rows.iter().filter(|(s, _)| s.name != "branches" && s.name != "curves") {
            assert!(cols.rows() > 0, "{} has no rows", schema.name);
            let b = cols.batch().unwrap();
            assert_eq!(b.num_columns(), schema.columns.len());
        }
    }

    /// A job's branches fill every declared column of `branches`, and its curves every
    /// column of `curves`: a point and a branch (a curve) without points.
    #[test]
    fn branches_and_curves_fill_every_declared_column() {
        use crate::integrate::continuation::{Point, Special};
        use crate::integrate::shooting::{Shooting, Switches};
        use crate::job::branch::JobBranch;
        let mut r = JobResult::empty(3, System::II, [0.0; N_STATE]);
        let pt = Point {
            p: 1.5,
            x: [0.1; N_STATE],
            xs: vec![[0.1; N_STATE]],
            multipliers: vec![(0.5, 0.1), (0.5, -0.1)],
            response: 1.2,
            switches: Some(Switches { count: 3, nearest: 1e-4 }),
            outcome: Some(36.0),
            special: Some(Special::Start),
            p_err: None,
            iterations: 1,
            residual: 1e-15,
            ds: 0.0,
            base: None,
            s: 0.0,
            tangent: Some(vec![0.0; N_STATE + 1]),
        };
        let sh = Shooting::new(10, 256, 1).unwrap();
        let located = Point { special: Some(Special::Fold), p_err: Some(1e-9), tangent: None, ..pt.clone() };
        let cp = crate::integrate::continuation::CurvePoint { p2: 1.5, point: located, before: pt.clone() };
        let curve = |n, points| crate::job::curve::JobCurve {
            curve: n,
            branch: 0,
            point: 0,
            parameter: "D".into(),
            kind: Special::Fold,
            towards: 1.55,
            points,
            end: "reached the end".into(),
        };
        r.curves = vec![curve(0, vec![cp]), curve(1, vec![])];
        r.branches = vec![
            JobBranch {
                branch: 0,
                parent: None,
                parameter: "Omega".into(),
                p0: 1.5,
                shooting: Some(sh),
                points: vec![pt],
                end: "max_points = 1 reached".into(),
            },
            JobBranch {
                branch: 1,
                parent: Some((0, 0)),
                parameter: "Omega".into(),
                p0: 1.5,
                shooting: None,
                points: vec![],
                end: "no orbit".into(),
            },
        ];
        let mut rows = TableRows::new();
        rows.push(&r, &Params::default(), &RunSettings::default()).unwrap();
        for name in ["branches", "curves"] {
            let t = rows.get(name);
            assert_eq!(t.rows(), 2, "{name}");
            assert_eq!(t.batch().unwrap().num_columns(), schema::table(name).unwrap().columns.len(), "{name}");
        }
    }

    #[test]
    fn a_value_out_of_order_is_an_error_not_a_drop() {
        let mut c = Columns::new(schema::table("spectrum").unwrap());
        c.u64("job_id", 1).unwrap();
        let e = c.f64("amplitude", Some(1.0)).unwrap_err();
        assert!(e.problem.contains("freq_ratio"), "{e}");
        let mut c = Columns::new(schema::table("spectrum").unwrap());
        assert!(c.f64("job_id", Some(1.0)).is_err(), "wrong type");
        c.u64("job_id", 1).unwrap();
        assert!(c.end_row().is_err(), "row with missing columns");
    }
}
