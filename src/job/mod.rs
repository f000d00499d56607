//! The job pipeline of MODEL.md section 10 (Systems I, II and III) and the reductions
//! of section 11, run once per grid point. [`run_job`] owns the loop over periods; the
//! stepper advances the state and observers reduce it.

use crate::integrate::tangent::jvp;
use crate::integrate::{Status, Stepper, Stop};
use crate::model::tables::PhaseTable;
use crate::model::thermal::{flash_at_mean_force, ThermalTables};
use crate::model::wear::wear_table;
use crate::model::{Model, Params, RunSettings, State, N_STATE};
use crate::observe::bins::ForceBins;
use crate::observe::lyapunov::{seeded_rng, TangentSet};
use crate::observe::spectrum::{amplitude_spectrum, SpectrumLine, XhRecorder};
use crate::observe::stats::{CoordStats, Moments};
use crate::observe::trajectory::TrajectoryRecorder;
use crate::observe::StepObserver;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Which pipeline a job runs (section 10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum System {
    I,
    II,
    III,
}

impl System {
    pub fn as_str(self) -> &'static str {
        match self {
            System::I => "I",
            System::II => "II",
            System::III => "III",
        }
    }
    pub fn parse(s: &str) -> Option<System> {
        match s {
            "I" => Some(System::I),
            "II" => Some(System::II),
            "III" => Some(System::III),
            _ => None,
        }
    }
}

/// Which reductions a job computes and keeps (the `[outputs]` of a sweep spec).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Outputs {
    /// top Lyapunov exponent
    pub lyapunov: bool,
    /// k > 0: also the first k exponents (k ≤ 18)
    pub lyapunov_spectrum: u32,
    /// Poincaré points at every recorded period end
    pub poincare: bool,
    /// amplitude spectrum of Xh
    pub spectrum: bool,
    /// highest frequency kept, in multiples of the mesh frequency
    pub spectrum_max: f64,
    /// per-bin tables (force, flash temperature, compliance, wear)
    pub tables: bool,
    /// > 0: that many state samples per period of the recorded window
    pub trajectory: u32,
}

impl Default for Outputs {
    fn default() -> Self {
        Outputs {
            lyapunov: true,
            lyapunov_spectrum: 0,
            poincare: true,
            spectrum: false,
            spectrum_max: 4.0,
            tables: true,
            trajectory: 0,
        }
    }
}

/// Most memory one job may need for its recording and its output rows (2 GiB).
pub const MAX_JOB_BYTES: u64 = 2 << 30;

impl Outputs {
    /// Bytes one job of `system` needs at most for its stepper grids, its recorded window
    /// and its output rows (a bound, computed before anything is allocated). Rows are
    /// counted at about 400 bytes (a Poincaré row has 22 columns).
    pub fn job_bytes(&self, system: System, run: &RunSettings) -> u64 {
        let ns = run.steps_per_period as u64;
        let nw = run.N_w as u64;
        let recorded = match system {
            System::I => run.record.min(run.sample_period) as u64,
            System::II => run.record as u64,
            System::III => run.rounds.saturating_sub(run.discard_rounds) as u64,
        };
        let stages = match system {
            System::III => run.rounds as u64 + 1,
            _ => 1,
        };
        let row = 400u64;
        let stepper = (2 * ns + 1) * (std::mem::size_of::<crate::model::rhs::TimeTerms>() as u64 + 64);
        let poincare = if self.poincare { recorded * (std::mem::size_of::<PoincarePoint>() as u64 + row) } else { 0 };
        // samples, the FFT's complex buffer, and the lines kept
        let spectrum = if self.spectrum {
            recorded * ns * (8 + 16) + (self.spectrum_max.min(1e9) * recorded as f64) as u64 * row
        } else {
            0
        };
        let trajectory = recorded * self.trajectory as u64 * (160 + row);
        let tables = if self.tables { stages * nw * (32 + row) } else { 0 };
        let rounds = if system == System::III { run.rounds as u64 * row } else { 0 };
        stepper
            .saturating_add(poincare)
            .saturating_add(spectrum)
            .saturating_add(trajectory)
            .saturating_add(tables)
            .saturating_add(rounds)
    }

    /// Refuses settings whose one job would need more than [`MAX_JOB_BYTES`].
    pub fn check_size(&self, system: System, run: &RunSettings) -> Result<(), String> {
        let b = self.job_bytes(system, run);
        if b > MAX_JOB_BYTES {
            return Err(format!(
                "one job would need about {:.1} GiB for its recording and output rows (record = {}, steps_per_period = {}, rounds = {}, \
                 spectrum = {}, trajectory = {}); at most 2 GiB: lower record, rounds or steps_per_period, or turn off spectrum or trajectory",
                b as f64 / (1u64 << 30) as f64,
                run.record,
                run.steps_per_period,
                run.rounds,
                self.spectrum,
                self.trajectory
            ));
        }
        Ok(())
    }
}

/// h·ρ(J) above which a row is flagged `step_warning` (section 11).
pub const GUARD_LIMIT: f64 = 2.5;

/// One grid point to run.
#[derive(Debug, Clone)]
pub struct JobInput {
    pub job_id: u64,
    pub system: System,
    pub params: Params,
    pub run: RunSettings,
    pub outputs: Outputs,
    /// start state instead of section 6's initial state (seed_from_previous)
    pub initial: Option<State>,
}

/// Per-bin tables of one stage (System I's sampled period or one System III round).
#[derive(Debug, Clone, PartialEq)]
pub struct StageTables {
    /// `None` for System I's sampled period, the round index for System III
    pub round: Option<u32>,
    /// binned contact force (N)
    pub mesh_force_n: Vec<f64>,
    pub flash_k: Vec<f64>,
    pub thermal_compliance: Vec<f64>,
    /// H̄_initial (System I) or cumulative H̄_dynamic (rounds), µm
    pub wear_um: Vec<f64>,
}

/// One System III round summary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoundRow {
    pub round: u32,
    pub wear_max_um: f64,
    pub wear_mean_um: f64,
    pub flash_max_k: f64,
    pub rms_xh: f64,
    pub xh_end: f64,
}

/// A Poincaré point: the recorded period (or round) index k, τ and the state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoincarePoint {
    pub k: u32,
    pub tau: f64,
    pub state: State,
}

/// Everything a job produces. Values that do not apply are `None`.
#[derive(Debug, Clone)]
pub struct JobResult {
    pub job_id: u64,
    pub system: System,
    pub status: Status,
    pub stop_tau: Option<f64>,
    pub final_state: State,
    /// periods completed from the start of the job
    pub periods_done: u64,
    pub mean_force_n: Option<f64>,
    pub max_force_n: Option<f64>,
    pub min_force_n: Option<f64>,
    pub flash_max_k: Option<f64>,
    pub flash_mean_k: Option<f64>,
    pub flash_at_mean_force_k: Option<f64>,
    pub wear_initial_max_um: Option<f64>,
    pub wear_initial_mean_um: Option<f64>,
    pub wear_dynamic_max_um: Option<f64>,
    pub wear_dynamic_mean_um: Option<f64>,
    pub max_eccentricity: f64,
    pub top_lyapunov: Option<f64>,
    pub lyapunov_spectrum: Option<Vec<f64>>,
    /// moments of the 9 coordinates over the recorded steps
    pub moments: Option<[Moments; 9]>,
    pub max_h_rho: Option<f64>,
    pub step_warning: bool,
    pub poincare: Vec<PoincarePoint>,
    pub spectrum: Vec<SpectrumLine>,
    pub tables: Vec<StageTables>,
    pub rounds: Vec<RoundRow>,
    /// (recorded period index k, τ, state)
    pub trajectory: Vec<(u32, f64, State)>,
    /// why the status is not `ok` where a stop τ does not say it (a panic's message,
    /// the reduction that is not finite)
    pub message: Option<String>,
    pub elapsed_s: f64,
}

impl JobResult {
    /// A result with nothing computed yet (status `ok`), at state `s`.
    pub fn empty(job_id: u64, system: System, s: State) -> Self {
        JobResult {
            job_id,
            system,
            status: Status::Ok,
            stop_tau: None,
            final_state: s,
            periods_done: 0,
            mean_force_n: None,
            max_force_n: None,
            min_force_n: None,
            flash_max_k: None,
            flash_mean_k: None,
            flash_at_mean_force_k: None,
            wear_initial_max_um: None,
            wear_initial_mean_um: None,
            wear_dynamic_max_um: None,
            wear_dynamic_mean_um: None,
            max_eccentricity: 0.0,
            top_lyapunov: None,
            lyapunov_spectrum: None,
            moments: None,
            max_h_rho: None,
            step_warning: false,
            poincare: Vec::new(),
            spectrum: Vec::new(),
            tables: Vec::new(),
            rounds: Vec::new(),
            trajectory: Vec::new(),
            message: None,
            elapsed_s: 0.0,
        }
    }
}

fn max_mean(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    (v.iter().copied().fold(f64::MIN, f64::max), v.iter().sum::<f64>() / v.len() as f64)
}

/// Reductions over the recorded window (System I's last `record` periods, System II's
/// record periods, System III's rounds after the discarded ones).
struct Recorder {
    stats: CoordStats,
    xh: Option<XhRecorder>,
    traj: Option<TrajectoryRecorder>,
    tangents: Option<TangentSet>,
    poincare: Option<Vec<PoincarePoint>>,
    max_h_rho: f64,
    recorded: u32,
}

impl StepObserver for Recorder {
    #[inline]
    fn step(&mut self, st: &crate::observe::StepStart, end: &State) {
        self.stats.step(st, end);
        self.xh.step(st, end);
        self.traj.step(st, end);
    }
}

impl Recorder {
    fn new(job: &JobInput, stepper: &Stepper, periods: usize) -> Self {
        let o = &job.outputs;
        let ns = stepper.steps_per_period();
        let k = if o.lyapunov_spectrum > 0 { o.lyapunov_spectrum as usize } else { o.lyapunov as usize };
        let tangents = (k > 0).then(|| {
            let mut rng = seeded_rng(job.run.lyapunov_seed, job.job_id);
            TangentSet::new(k, N_STATE, &mut rng)
        });
        Recorder {
            stats: CoordStats::default(),
            xh: o.spectrum.then(|| XhRecorder::with_capacity(periods * ns)),
            traj: (o.trajectory > 0).then(|| TrajectoryRecorder::new(o.trajectory as usize, ns, periods)),
            tangents,
            poincare: o.poincare.then(|| Vec::with_capacity(periods)),
            max_h_rho: 0.0,
            recorded: 0,
        }
    }

    /// End of recorded period n: Poincaré point and step guard.
    fn period_end(&mut self, stepper: &mut Stepper, n: u64, s: &State) {
        let tau = stepper.period_start(n + 1);
        if let Some(p) = self.poincare.as_mut() {
            p.push(PoincarePoint { k: self.recorded, tau, state: *s });
        }
        let rho = spectral_radius(stepper, n, s);
        self.max_h_rho = self.max_h_rho.max(stepper.h() * rho);
        self.recorded += 1;
    }
}

/// ρ(J) at the end of period n (φ = 1, λ = +1), section 11's step-size guard: the
/// full Jacobian from 18 Jacobian–vector products, then its eigenvalues (faer).
/// MODEL.md asks for "a few power iterations"; measured here, 40 of them from a fixed
/// start underestimated ρ by up to 2.7× where two real eigenvalues (−41, −16) were
/// close and the start vector was nearly orthogonal to the dominant one, so the guard
/// computes ρ exactly (about 30 µs per recorded period, under 2 % of a default job).
pub fn spectral_radius(stepper: &mut Stepper, n: u64, s: &State) -> f64 {
    let ns = stepper.steps_per_period();
    let (tt, pt) = stepper.stage_terms(n, 2 * ns);
    let m = stepper.model();
    let mut cols = [[0.0; N_STATE]; N_STATE];
    for (j, col) in cols.iter_mut().enumerate() {
        let mut e = [0.0; N_STATE];
        e[j] = 1.0;
        *col = jvp(m, &tt, &pt, 1.0, s, &e);
    }
    if cols.iter().flatten().any(|x| !x.is_finite()) {
        return f64::INFINITY;
    }
    let jac = faer::Mat::<f64>::from_fn(N_STATE, N_STATE, |i, j| cols[j][i]);
    match jac.as_ref().eigenvalues() {
        Ok(ev) => ev.iter().map(|z| z.re.hypot(z.im)).fold(0.0, f64::max),
        Err(_) => f64::INFINITY,
    }
}

/// The System I stage: tables and force statistics of the sampled period(s).
struct SystemI {
    thermal: ThermalTables,
    wear_initial: PhaseTable,
}

/// A flag that cancels a running job at the next period boundary (SIGINT / SIGTERM).
#[derive(Clone, Copy)]
struct Cancel<'a>(Option<&'a AtomicBool>);

impl Cancel<'_> {
    /// `Err` (status `interrupted`) once the flag is set; checked before every period.
    #[inline]
    fn check(&self, stepper: &Stepper, n: u64) -> Result<(), Stop> {
        match self.0 {
            Some(f) if f.load(Ordering::Relaxed) => Err(Stop { status: Status::Interrupted, tau: stepper.period_start(n) }),
            _ => Ok(()),
        }
    }
}

/// Runs one job: System I, then II or III from System I's final state (section 10), with
/// the reductions of section 11.
pub fn run_job(job: &JobInput) -> JobResult {
    run_job_inner(job, Cancel(None))
}

/// [`run_job`] that stops at the next period boundary once `cancel` is set, and then
/// returns `None` (a cancelled job is not a result; it runs again on `--resume`).
pub fn run_job_cancellable(job: &JobInput, cancel: &AtomicBool) -> Option<JobResult> {
    let r = run_job_inner(job, Cancel(Some(cancel)));
    (r.status != Status::Interrupted).then_some(r)
}

fn run_job_inner(job: &JobInput, cancel: Cancel) -> JobResult {
    let started = Instant::now();
    let model = Model::new(&job.params);
    let mut stepper = Stepper::new(&model, &job.run).expect("run settings are validated before a job is built");
    let run = &job.run;
    let ns = stepper.steps_per_period();
    let nw = stepper.bins();
    let um = model.p.b_c * 1e6;
    let fu = model.d.force_unit;
    let mut s = job.initial.unwrap_or_else(|| model.initial_state());
    let mut res = JobResult::empty(job.job_id, job.system, s);

    // System I (section 10, step 1).
    let sp = run.sample_period as u64;
    let first_sampled = sp - run.sample_average as u64;
    let mut bins = ForceBins::new(nw, ns);
    // A System I job records its last `record` periods (at most all of them) for the
    // section 11 reductions; observing does not change the trajectory. [choice] MODEL.md
    // gives System I no recorded window; the paper's Figs. 3–5 draw its phase portrait.
    let record_from = sp - (run.record.min(run.sample_period) as u64);
    let mut rec = (job.system == System::I).then(|| Recorder::new(job, &stepper, (sp - record_from) as usize));
    let mut n = 0u64;
    let mut stopped = None;
    while n < sp {
        let sampled = n >= first_sampled;
        if let Err(stop) = cancel.check(&stepper, n) {
            stopped = Some(stop);
            break;
        }
        let r = match rec.as_mut() {
            Some(rec) if n >= record_from => {
                if sampled {
                    recorded_period(&mut stepper, n, &mut s, rec, &mut bins)
                } else {
                    recorded_period(&mut stepper, n, &mut s, rec, &mut ())
                }
            }
            _ if sampled => stepper.period(n, &mut s, &mut [], &mut bins),
            _ => stepper.period(n, &mut s, &mut [], &mut ()),
        };
        if let Err(stop) = r {
            stopped = Some(stop);
            break;
        }
        n += 1;
    }
    let sys1 = {
        let table = bins.table();
        let thermal = ThermalTables::from_bins(&model.p, &model.d, &table.values);
        let wear_initial = wear_table(&model.p, &model.d, &table.values, model.p.N_initial);
        // A System I that stopped did not finish its sampled period(s): its force, flash
        // and wear reductions and tables are unknown (null), not the zeros of empty bins.
        let complete = stopped.is_none();
        if let Some(st) = bins.stats().filter(|_| complete) {
            res.mean_force_n = Some(st.mean * fu);
            res.max_force_n = Some(st.max * fu);
            res.min_force_n = Some(st.min * fu);
            res.flash_at_mean_force_k = Some(flash_at_mean_force(&model.p, &model.d, st.mean, nw));
        }
        if complete {
            let (fmax, fmean) = thermal.flash_max_mean();
            res.flash_max_k = Some(fmax);
            res.flash_mean_k = Some(fmean);
            let (wmax, wmean) = max_mean(&wear_initial.values);
            res.wear_initial_max_um = Some(wmax * um);
            res.wear_initial_mean_um = Some(wmean * um);
        }
        if job.outputs.tables && complete {
            res.tables.push(StageTables {
                round: None,
                mesh_force_n: table.values.iter().map(|x| x * fu).collect(),
                flash_k: thermal.flash_k.values.clone(),
                thermal_compliance: thermal.compliance.values.clone(),
                wear_um: wear_initial.values.iter().map(|x| x * um).collect(),
            });
        }
        SystemI { thermal, wear_initial }
    };
    if let Some(rec) = rec {
        finish_recorder(rec, ns, job, &mut res);
    }

    if stopped.is_none() {
        stopped = match job.system {
            System::I => None,
            System::II => run_system_ii(job, &mut stepper, &mut s, &mut n, &sys1, &mut res, cancel),
            System::III => run_system_iii(job, &mut stepper, &mut s, &mut n, &sys1, &mut res, cancel),
        };
    }
    if let Some(stop) = stopped {
        res.status = stop.status;
        res.stop_tau = Some(stop.tau);
    }
    res.final_state = s;
    res.periods_done = n;
    res.max_eccentricity = stepper.max_eccentricity();
    if res.status == Status::Ok {
        if let Some(what) = first_non_finite(&res) {
            res.status = Status::NonFinite;
            res.message = Some(format!("{what} is not finite"));
        }
    }
    res.elapsed_s = started.elapsed().as_secs_f64();
    res
}

/// The first reduction of a result that is infinite or NaN, by column name.
fn first_non_finite(r: &JobResult) -> Option<&'static str> {
    let scalars = [
        ("mean_force_N", r.mean_force_n),
        ("max_force_N", r.max_force_n),
        ("min_force_N", r.min_force_n),
        ("flash_max_K", r.flash_max_k),
        ("flash_mean_K", r.flash_mean_k),
        ("flash_at_mean_force_K", r.flash_at_mean_force_k),
        ("wear_initial_max_um", r.wear_initial_max_um),
        ("wear_initial_mean_um", r.wear_initial_mean_um),
        ("wear_dynamic_max_um", r.wear_dynamic_max_um),
        ("wear_dynamic_mean_um", r.wear_dynamic_mean_um),
        ("top_lyapunov", r.top_lyapunov),
        ("max_eccentricity", Some(r.max_eccentricity)),
        ("max_h_rho", r.max_h_rho),
    ];
    if let Some((n, _)) = scalars.iter().find(|(_, v)| v.is_some_and(|x| !x.is_finite())) {
        return Some(n);
    }
    if r.lyapunov_spectrum.as_ref().is_some_and(|s| s.iter().any(|x| !x.is_finite())) {
        return Some("lyapunov_spectrum");
    }
    if r.moments.is_some_and(|m| m.iter().any(|c| !(c.rms.is_finite() && c.mean.is_finite() && c.std.is_finite()))) {
        return Some("rms_xh");
    }
    let tables = r.tables.iter().any(|t| {
        [&t.mesh_force_n, &t.flash_k, &t.thermal_compliance, &t.wear_um].iter().any(|v| v.iter().any(|x| !x.is_finite()))
    });
    tables.then_some("tables")
}

fn finish_recorder(rec: Recorder, ns: usize, job: &JobInput, res: &mut JobResult) {
    res.moments = rec.stats.moments();
    if rec.recorded > 0 {
        res.max_h_rho = Some(rec.max_h_rho);
        res.step_warning = rec.max_h_rho > GUARD_LIMIT;
    }
    if let Some(t) = rec.tangents {
        if let Some(ex) = t.exponents() {
            if job.outputs.lyapunov {
                res.top_lyapunov = Some(ex[0]);
            }
            if job.outputs.lyapunov_spectrum > 0 {
                res.lyapunov_spectrum = Some(ex);
            }
        }
    }
    if let Some(p) = rec.poincare {
        res.poincare = p;
    }
    if let Some(x) = rec.xh {
        res.spectrum = amplitude_spectrum(&x.samples, ns, job.outputs.spectrum_max);
    }
    if let Some(t) = rec.traj {
        res.trajectory = t.samples;
    }
}

/// Runs recorded period n with the recorder, tangent vectors carried along. One vector
/// (the top exponent) is renormalised at the period end, as section 11 says. Several
/// (the spectrum) are QR-re-orthonormalised at every bin edge (N_s/N_w steps) instead:
/// the oil-film modes contract by e^(−8…−19) per unit τ, so over a whole period their
/// vectors fall below round-off from the leading directions and ln|R_ii| saturates
/// near ln(ε)/T̄ or underflows to −∞ (measured; see tests/lyapunov_gear.rs).
fn recorded_period(
    stepper: &mut Stepper,
    n: u64,
    s: &mut State,
    rec: &mut Recorder,
    extra: &mut impl StepObserver,
) -> Result<(), crate::integrate::Stop> {
    let ns = stepper.steps_per_period();
    let period = stepper.model().d.period;
    // The tangent vectors live inside `rec`, which is also the observer: lend them out.
    let mut tangents = rec.tangents.take();
    let r = match tangents.as_mut() {
        None => stepper.period(n, s, &mut [], &mut (&mut *rec, &mut *extra)),
        Some(t) if t.len() == 1 => {
            let r = stepper.period(n, s, &mut t.vectors, &mut (&mut *rec, &mut *extra));
            if r.is_ok() {
                t.renormalise(period, N_STATE);
            }
            r
        }
        Some(t) => {
            let chunk = ns / stepper.bins();
            let mut r = Ok(());
            for c in 0..stepper.bins() {
                r = stepper.steps(n, c * chunk..(c + 1) * chunk, s, &mut t.vectors, &mut (&mut *rec, &mut *extra));
                if r.is_err() {
                    break;
                }
                t.renormalise(chunk as f64 * stepper.h(), N_STATE);
            }
            r
        }
    };
    rec.tangents = tangents;
    r?;
    rec.period_end(stepper, n, s);
    Ok(())
}

fn run_system_ii(
    job: &JobInput,
    stepper: &mut Stepper,
    s: &mut State,
    n: &mut u64,
    sys1: &SystemI,
    res: &mut JobResult,
    cancel: Cancel,
) -> Option<crate::integrate::Stop> {
    let run = &job.run;
    stepper.set_tables(&sys1.wear_initial, &PhaseTable::default());
    for _ in 0..run.transient {
        if let Err(e) = cancel.check(stepper, *n).and_then(|()| stepper.period(*n, s, &mut [], &mut ())) {
            return Some(e);
        }
        *n += 1;
    }
    let mut rec = Recorder::new(job, stepper, run.record as usize);
    let mut stop = None;
    for _ in 0..run.record {
        if let Err(e) = cancel.check(stepper, *n).and_then(|()| recorded_period(stepper, *n, s, &mut rec, &mut ())) {
            stop = Some(e);
            break;
        }
        *n += 1;
    }
    finish_recorder(rec, stepper.steps_per_period(), job, res);
    stop
}

fn run_system_iii(
    job: &JobInput,
    stepper: &mut Stepper,
    s: &mut State,
    n: &mut u64,
    sys1: &SystemI,
    res: &mut JobResult,
    cancel: Cancel,
) -> Option<crate::integrate::Stop> {
    let run = &job.run;
    let model = stepper.model().clone();
    let (p, d) = (&model.p, &model.d);
    let um = p.b_c * 1e6;
    let nw = stepper.bins();
    let ns = stepper.steps_per_period();
    let mut dynamic = vec![0.0; nw];
    let mut thermal = sys1.thermal.clone();
    let mut wear = PhaseTable::zeros(nw);
    let mut bins = ForceBins::new(nw, ns);
    let mut round_stats = CoordStats::default();
    let recorded_rounds = (run.rounds - run.discard_rounds) as usize;
    let mut rec = Recorder::new(job, stepper, recorded_rounds);
    let mut stop = None;
    for round in 0..run.rounds {
        for j in 0..nw {
            wear.values[j] = sys1.wear_initial.values[j] + dynamic[j];
        }
        stepper.set_tables(&wear, &thermal.compliance);
        bins.reset();
        round_stats.reset();
        if let Err(e) = cancel.check(stepper, *n) {
            stop = Some(e);
            break;
        }
        let r = if round >= run.discard_rounds {
            recorded_period(stepper, *n, s, &mut rec, &mut (&mut bins, &mut round_stats))
        } else {
            stepper.period(*n, s, &mut [], &mut (&mut bins, &mut round_stats))
        };
        if let Err(e) = r {
            stop = Some(e);
            break;
        }
        *n += 1;
        // Section 10, step 2 (III): bin, add ΔH̄·cycles_per_round, rebuild the thermal table.
        let table = bins.table();
        let dh = wear_table(p, d, &table.values, run.cycles_per_round);
        for j in 0..nw {
            dynamic[j] += dh.values[j];
        }
        thermal = ThermalTables::from_bins(p, d, &table.values);
        let (wmax, wmean) = max_mean(&dynamic);
        let (fmax, _) = thermal.flash_max_mean();
        let rms_xh = round_stats.moments().map(|m| m[8].rms).unwrap_or(0.0);
        res.rounds.push(RoundRow {
            round,
            wear_max_um: wmax * um,
            wear_mean_um: wmean * um,
            flash_max_k: fmax,
            rms_xh,
            xh_end: s[8],
        });
        if job.outputs.tables {
            res.tables.push(StageTables {
                round: Some(round),
                mesh_force_n: table.values.iter().map(|x| x * d.force_unit).collect(),
                flash_k: thermal.flash_k.values.clone(),
                thermal_compliance: thermal.compliance.values.clone(),
                wear_um: dynamic.iter().map(|x| x * um).collect(),
            });
        }
    }
    let (wmax, wmean) = max_mean(&dynamic);
    res.wear_dynamic_max_um = Some(wmax * um);
    res.wear_dynamic_mean_um = Some(wmean * um);
    finish_recorder(rec, ns, job, res);
    stop
}
