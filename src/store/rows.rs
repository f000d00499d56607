//! Job results as table rows. Column names are part of the interface (README).

use super::Columns;
use crate::job::JobResult;
use crate::model::{Params, RunSettings, COORDS};

/// The tables of a results directory, in writing order (`runs` last: a part is complete
/// once its runs file exists).
pub const TABLES: [&str; 6] = ["poincare", "spectrum", "tables", "rounds", "trajectory", "runs"];

/// The state columns: 9 positions then 9 velocities `d<coord>`.
pub fn state_columns() -> Vec<String> {
    COORDS.iter().map(|c| c.to_string()).chain(COORDS.iter().map(|c| format!("d{c}"))).collect()
}

/// Rows of every table for a set of job results, keyed by table name.
#[derive(Debug, Default)]
pub struct TableRows {
    pub tables: Vec<(&'static str, Columns)>,
}

impl TableRows {
    pub fn new() -> Self {
        TableRows { tables: TABLES.iter().map(|t| (*t, Columns::new())).collect() }
    }
    /// Rows held over all tables.
    pub fn total_rows(&self) -> usize {
        self.tables.iter().map(|(_, c)| c.rows()).sum()
    }
    pub fn get(&mut self, name: &str) -> &mut Columns {
        &mut self.tables.iter_mut().find(|(n, _)| *n == name).expect("known table").1
    }

    /// Appends one job's rows; `params` and `run` are the job's own values.
    pub fn push(&mut self, r: &JobResult, params: &Params, run: &RunSettings) {
        let id = r.job_id;
        let runs = self.get("runs");
        runs.u64("job_id", id);
        for n in Params::NAMES {
            runs.f64(n, params.get(n));
        }
        for n in RunSettings::NAMES {
            runs.f64(n, run.get(n));
        }
        runs.str("system", Some(r.system.as_str()));
        runs.str("status", Some(r.status.as_str()));
        runs.f64("stop_tau", r.stop_tau);
        runs.f64("top_lyapunov", r.top_lyapunov);
        runs.list("lyapunov_spectrum", r.lyapunov_spectrum.clone());
        let m = r.moments;
        runs.f64("rms_xh", m.map(|m| m[8].rms));
        runs.f64("std_xh", m.map(|m| m[8].std));
        runs.f64("mean_xh", m.map(|m| m[8].mean));
        for (i, c) in COORDS.iter().enumerate().take(8) {
            runs.f64(&format!("rms_{c}"), m.map(|m| m[i].rms));
        }
        runs.f64("mean_force_N", r.mean_force_n);
        runs.f64("max_force_N", r.max_force_n);
        runs.f64("min_force_N", r.min_force_n);
        runs.f64("flash_max_K", r.flash_max_k);
        runs.f64("flash_mean_K", r.flash_mean_k);
        runs.f64("flash_at_mean_force_K", r.flash_at_mean_force_k);
        runs.f64("wear_initial_max_um", r.wear_initial_max_um);
        runs.f64("wear_initial_mean_um", r.wear_initial_mean_um);
        runs.f64("wear_dynamic_max_um", r.wear_dynamic_max_um);
        runs.f64("max_eccentricity", Some(r.max_eccentricity));
        runs.f64("max_h_rho", r.max_h_rho);
        runs.bool("step_warning", r.step_warning);
        runs.u64("periods_done", r.periods_done);
        runs.list("final_state", Some(r.final_state.to_vec()));
        runs.str("message", r.message.as_deref());
        runs.f64("elapsed_s", Some(r.elapsed_s));

        let names = state_columns();
        let p = self.get("poincare");
        for pt in &r.poincare {
            p.u64("job_id", id);
            p.u32("k", Some(pt.k));
            p.f64("tau", Some(pt.tau));
            for (i, n) in names.iter().enumerate() {
                p.f64(n, Some(pt.state[i]));
            }
        }
        let s = self.get("spectrum");
        for l in &r.spectrum {
            s.u64("job_id", id);
            s.f64("freq_ratio", Some(l.freq_ratio));
            s.f64("amplitude", Some(l.amplitude));
        }
        let t = self.get("tables");
        let nw = run.N_w as usize;
        for st in &r.tables {
            for j in 0..st.mesh_force_n.len() {
                t.u64("job_id", id);
                t.str("stage", Some(if st.round.is_some() { "round" } else { "system_i" }));
                t.u32("round", st.round);
                t.u32("bin", Some(j as u32));
                t.f64("phase", Some((j as f64 + 0.5) / nw as f64));
                t.f64("mesh_force_N", Some(st.mesh_force_n[j]));
                t.f64("flash_K", Some(st.flash_k[j]));
                t.f64("thermal_compliance", Some(st.thermal_compliance[j]));
                t.f64("wear_um", Some(st.wear_um[j]));
            }
        }
        let ro = self.get("rounds");
        for row in &r.rounds {
            ro.u64("job_id", id);
            ro.u32("round", Some(row.round));
            ro.f64("wear_max_um", Some(row.wear_max_um));
            ro.f64("wear_mean_um", Some(row.wear_mean_um));
            ro.f64("flash_max_K", Some(row.flash_max_k));
            ro.f64("rms_xh", Some(row.rms_xh));
            ro.f64("xh_end", Some(row.xh_end));
        }
        let tr = self.get("trajectory");
        for (k, tau, state) in &r.trajectory {
            tr.u64("job_id", id);
            tr.u32("k", Some(*k));
            tr.f64("tau", Some(*tau));
            for (i, n) in names.iter().enumerate() {
                tr.f64(n, Some(state[i]));
            }
        }
    }
}
