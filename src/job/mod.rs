//! The job pipelines of MODEL.md section 10 (Systems I, II and III), run once per grid
//! point: each composes the gear system, the RK4 driver and the observers of section 11.
//! [`run_job`] runs System I and then II or III from its final state.

use crate::integrate::rk4::{ready, OneJob, StepEngine};
use crate::integrate::{GearSystem, Rk4, Stop, StopReason};
use crate::model::tables::PhaseTable;
use crate::model::thermal::{flash_at_mean_force, ThermalTables};
use crate::model::wear::wear_table;
use crate::model::{Model, Params, RunSettings, State, N_STATE, XH};
use crate::observe::bins::ForceBins;
use crate::observe::eccentricity::MaxEccentricity;
use crate::observe::lyapunov::{random_orthonormal, seeded_rng, Lyapunov};
use crate::observe::poincare::Poincare;
use crate::observe::regime::{classify, Motion, Regime, RegimeSettings};
use crate::observe::spectrum::{amplitude_spectrum, SpectrumLine, XhRecorder};
use crate::observe::stats::{CoordStats, Moments};
use crate::observe::step_guard::{StepGuard, GUARD_LIMIT};
use crate::observe::trajectory::TrajectoryRecorder;
use crate::observe::{Observer, PeriodEnd, StepStart};
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

pub use crate::observe::poincare::PoincarePoint;

/// Why a job ended: `ok`, or why its integration stopped (section 10), or `non_finite`
/// when a reduction (wear, flash temperature, a force, an exponent) came out infinite or
/// NaN. `Panic` is never produced by a job: the sweep layer assigns it to a job that
/// panicked. `Interrupted` marks a job cancelled by a signal, never written (the job
/// runs again on `--resume`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// the job ran to its end
    Ok,
    /// a journal touched its bearing
    BearingContact,
    /// the state diverged
    Diverged,
    /// a reduction is infinite or NaN
    NonFinite,
    /// the job panicked (assigned by the sweep layer)
    Panic,
    /// cancelled by a signal (never written)
    Interrupted,
}

impl Status {
    /// The value of the `status` column.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::BearingContact => "bearing_contact",
            Status::Diverged => "diverged",
            Status::NonFinite => "non_finite",
            Status::Panic => "panic",
            Status::Interrupted => "interrupted",
        }
    }
}

impl From<StopReason> for Status {
    fn from(r: StopReason) -> Status {
        match r {
            StopReason::BearingContact => Status::BearingContact,
            StopReason::Diverged => Status::Diverged,
            StopReason::Interrupted => Status::Interrupted,
        }
    }
}

/// Which pipeline a job runs (section 10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum System {
    /// System I only: the sampled period(s)
    I,
    /// System I, then fixed initial wear (System II)
    II,
    /// System I, then rounds of wear and heat (System III)
    III,
}

impl System {
    /// The spec's spelling: I, II or III.
    pub fn as_str(self) -> &'static str {
        match self {
            System::I => "I",
            System::II => "II",
            System::III => "III",
        }
    }
    /// The system of that spelling.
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
        // the points are always kept (the motion classifier reads them); rows only if asked
        let poincare = recorded * std::mem::size_of::<PoincarePoint>() as u64 + if self.poincare { recorded * row } else { 0 };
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

/// One grid point to run.
#[derive(Debug, Clone)]
pub struct JobInput {
    /// id in the plan (0 … N−1)
    pub job_id: u64,
    /// which pipeline
    pub system: System,
    /// the job's parameters
    pub params: Params,
    /// the job's run settings
    pub run: RunSettings,
    /// which reductions to compute and keep
    pub outputs: Outputs,
    /// start state instead of section 6's initial state (x0_* axes, seed_from_previous)
    pub initial: Option<State>,
    /// the way its seed_from_previous chain walks the first axis (`None` outside chains)
    pub direction: Option<Direction>,
}

/// The way a `seed_from_previous` chain walks its first axis (hysteresis studies run
/// both).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// towards larger values
    Up,
    /// towards smaller values
    Down,
}

impl Direction {
    /// The name in the `direction` column.
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::Up => "up",
            Direction::Down => "down",
        }
    }
}

/// Per-bin tables of one stage (System I's sampled period or one System III round).
#[derive(Debug, Clone, PartialEq)]
pub struct StageTables {
    /// `None` for System I's sampled period, the round index for System III
    pub round: Option<u32>,
    /// binned contact force (N)
    pub mesh_force_n: Vec<f64>,
    /// flash temperature per bin (K)
    pub flash_k: Vec<f64>,
    /// thermal compliance c̄_Δ per bin
    pub thermal_compliance: Vec<f64>,
    /// H̄_initial (System I) or cumulative H̄_dynamic (rounds), µm
    pub wear_um: Vec<f64>,
}

/// One System III round summary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoundRow {
    /// round index, from 0
    pub round: u32,
    /// largest cumulative dynamic wear (µm)
    pub wear_max_um: f64,
    /// mean cumulative dynamic wear (µm)
    pub wear_mean_um: f64,
    /// largest flash temperature of the round (K)
    pub flash_max_k: f64,
    /// RMS of Xh over the round
    pub rms_xh: f64,
    /// Xh at the round's end
    pub xh_end: f64,
}

/// Everything a job produces. Values that do not apply are `None`.
#[derive(Debug, Clone)]
pub struct JobResult {
    /// id in the plan
    pub job_id: u64,
    /// which pipeline ran
    pub system: System,
    /// why the job ended
    pub status: Status,
    /// start τ of the failing step, when it stopped
    pub stop_tau: Option<f64>,
    /// state at the end, or before the failing step
    pub final_state: State,
    /// state the job started from
    pub initial_state: State,
    /// the way its chain walks the first axis (copied from the input)
    pub direction: Option<Direction>,
    /// periods completed from the start of the job
    pub periods_done: u64,
    /// mean mesh force of System I's sampled period(s) (N)
    pub mean_force_n: Option<f64>,
    /// largest mesh force there (N)
    pub max_force_n: Option<f64>,
    /// smallest mesh force there (N)
    pub min_force_n: Option<f64>,
    /// largest binned flash temperature of System I (K)
    pub flash_max_k: Option<f64>,
    /// mean binned flash temperature of System I (K)
    pub flash_mean_k: Option<f64>,
    /// flash temperature at the mean force (K)
    pub flash_at_mean_force_k: Option<f64>,
    /// largest initial wear depth (µm)
    pub wear_initial_max_um: Option<f64>,
    /// mean initial wear depth (µm)
    pub wear_initial_mean_um: Option<f64>,
    /// largest dynamic wear after the last round (µm, System III)
    pub wear_dynamic_max_um: Option<f64>,
    /// mean dynamic wear after the last round (µm, System III)
    pub wear_dynamic_mean_um: Option<f64>,
    /// largest journal eccentricity over every step (clearance units)
    pub max_eccentricity: f64,
    /// top Lyapunov exponent of the recorded window (1/τ)
    pub top_lyapunov: Option<f64>,
    /// the first k exponents, largest first (1/τ)
    pub lyapunov_spectrum: Option<Vec<f64>>,
    /// the motion of the recorded window (issue 13)
    pub motion: Regime,
    /// moments of the 9 coordinates over the recorded steps
    pub moments: Option<[Moments; 9]>,
    /// largest h·ρ(J) over the recorded period ends
    pub max_h_rho: Option<f64>,
    /// max_h_rho above the guard limit
    pub step_warning: bool,
    /// Poincaré points of the recorded window
    pub poincare: Vec<PoincarePoint>,
    /// amplitude spectrum lines of Xh
    pub spectrum: Vec<SpectrumLine>,
    /// per-bin tables of System I and of every round
    pub tables: Vec<StageTables>,
    /// System III round summaries
    pub rounds: Vec<RoundRow>,
    /// (recorded period index k, τ, state)
    pub trajectory: Vec<(u32, f64, State)>,
    /// why the status is not `ok` where a stop τ does not say it (a panic's message,
    /// the reduction that is not finite)
    pub message: Option<String>,
    /// wall time of the job (s)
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
            initial_state: s,
            direction: None,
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
            motion: Regime { motion: Motion::Unresolved, n: 0, spread: None, k: None },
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

/// What System I hands to System II or III: its thermal tables and initial wear table.
struct SystemI {
    thermal: ThermalTables,
    wear_initial: PhaseTable,
}

/// The analyses of the recorded window (System I's last `record` periods, System II's
/// record periods, System III's rounds after the discarded ones), one observer each.
struct Analyses {
    stats: CoordStats,
    xh: Option<XhRecorder>,
    traj: Option<TrajectoryRecorder>,
    lyapunov: Option<Lyapunov>,
    poincare: Poincare,
    guard: StepGuard,
}

impl Observer<GearSystem> for Analyses {
    #[inline]
    fn step(&mut self, st: &StepStart<crate::model::MeshEval>, end: &State, tangents: &mut [State]) {
        Observer::<GearSystem>::step(&mut self.stats, st, end, tangents);
        Observer::<GearSystem>::step(&mut self.xh, st, end, tangents);
        Observer::<GearSystem>::step(&mut self.traj, st, end, tangents);
        Observer::<GearSystem>::step(&mut self.lyapunov, st, end, tangents);
    }
    fn period_end(&mut self, end: &PeriodEnd<GearSystem>, tangents: &mut [State]) -> ControlFlow<StopReason> {
        self.poincare.period_end(end, tangents)?;
        self.guard.period_end(end, tangents)
    }
}

/// The recorded window: the tangent vectors it owns and lends to the driver, and its analyses.
struct Recorder {
    tangents: Vec<State>,
    obs: Analyses,
}

impl Recorder {
    /// The recorder of `periods` recorded periods. One tangent vector (the top exponent) is
    /// renormalised at every period end, as section 11 says. Several (the spectrum) are
    /// QR-re-orthonormalised at every bin edge (N_s/N_w steps) instead: the oil-film modes
    /// contract by e^(−8…−19) per unit τ, so over a whole period their vectors fall below
    /// round-off from the leading directions and ln|R_ii| saturates near ln(ε)/T̄ or
    /// underflows to −∞ (measured; see tests/it/lyapunov_gear.rs).
    fn new(job: &JobInput, sys: &GearSystem, periods: usize) -> Self {
        let o = &job.outputs;
        let ns = crate::integrate::System::steps_per_period(sys);
        let k = if o.lyapunov_spectrum > 0 { o.lyapunov_spectrum as usize } else { o.lyapunov as usize };
        let tangents =
            if k > 0 { random_orthonormal(k, N_STATE, &mut seeded_rng(job.run.lyapunov_seed, job.job_id)) } else { vec![] };
        let lyapunov = (k > 0).then(|| {
            if k == 1 {
                Lyapunov::new(1, N_STATE, ns, sys.model().d.period)
            } else {
                let chunk = ns / sys.bins();
                Lyapunov::new(k, N_STATE, chunk, chunk as f64 * crate::integrate::System::h(sys))
            }
        });
        let obs = Analyses {
            stats: CoordStats::default(),
            xh: o.spectrum.then(|| XhRecorder::with_capacity(periods * ns)),
            traj: (o.trajectory > 0).then(|| TrajectoryRecorder::new(o.trajectory as usize, ns, periods)),
            lyapunov,
            // always: the motion classifier reads them; the table keeps them if asked
            poincare: Poincare::with_capacity(periods),
            guard: StepGuard::default(),
        };
        Recorder { tangents, obs }
    }

    /// Moves the analyses' results into `res`.
    fn finish(self, job: &JobInput, ns: usize, res: &mut JobResult) {
        let a = self.obs;
        res.moments = a.stats.moments();
        res.max_h_rho = a.guard.max_h_rho();
        res.step_warning = res.max_h_rho.is_some_and(|x| x > GUARD_LIMIT);
        if let Some(ex) = a.lyapunov.and_then(|l| l.exponents()) {
            if job.outputs.lyapunov {
                res.top_lyapunov = Some(ex[0]);
            }
            if job.outputs.lyapunov_spectrum > 0 {
                res.lyapunov_spectrum = Some(ex);
            }
        }
        res.poincare = a.poincare.points;
        if let Some(x) = a.xh {
            res.spectrum = amplitude_spectrum(&x.samples, ns, job.outputs.spectrum_max);
        }
        if let Some(t) = a.traj {
            res.trajectory = t.samples;
        }
    }
}

/// One job's integration: the driver around the gear system, the state, the next period
/// index, the eccentricity every step feeds, the cancel flag checked before every period
/// and the engine that takes the steps (the job alone, or a lane of a batch).
struct Run<'c, E: ?Sized> {
    rk: Rk4<GearSystem>,
    s: State,
    n: u64,
    ecc: MaxEccentricity,
    cancel: Option<&'c AtomicBool>,
    engine: &'c E,
}

impl<E: StepEngine<GearSystem> + ?Sized> Run<'_, E> {
    /// Steps per period and bins per period.
    fn grid(&self) -> (usize, usize) {
        (self.rk.steps_per_period(), self.rk.system().bins())
    }

    /// Period n: `Err` (interrupted) if the cancel flag is set, else the period through the
    /// driver with `obs` and the eccentricity fed; n advances when it completes.
    #[inline]
    async fn period<O: Observer<GearSystem>>(&mut self, tangents: &mut [State], obs: &mut O) -> Result<(), Stop> {
        if self.cancel.is_some_and(|f| f.load(Ordering::Relaxed)) {
            return Err(Stop { reason: StopReason::Interrupted, tau: self.rk.period_start(self.n) });
        }
        self.rk.period_with(self.n, &mut self.s, tangents, &mut (&mut self.ecc, obs), self.engine).await?;
        self.n += 1;
        Ok(())
    }

    /// `count` periods with `obs`, no tangents.
    async fn periods<O: Observer<GearSystem>>(&mut self, count: u64, obs: &mut O) -> Result<(), Stop> {
        for _ in 0..count {
            self.period(&mut [], obs).await?;
        }
        Ok(())
    }

    /// `count` recorded periods through `rec`; its results go into `res` even on a stop.
    async fn recorded(&mut self, count: u64, mut rec: Recorder, job: &JobInput, res: &mut JobResult) -> Result<(), Stop> {
        let mut r = Ok(());
        for _ in 0..count {
            r = self.period(&mut rec.tangents, &mut rec.obs).await;
            if r.is_err() {
                break;
            }
        }
        rec.finish(job, self.grid().0, res);
        r
    }
}

/// The message of a caught panic (its `String` or `&str` payload, else "panic"): what a
/// `panic` row says, on the scalar path and in lanes alike.
pub fn panic_message(e: &(dyn std::any::Any + Send)) -> String {
    e.downcast_ref::<String>()
        .cloned()
        .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "panic".into())
}

/// Runs one job: System I, then II or III from System I's final state (section 10), with
/// the reductions of section 11.
pub fn run_job(job: &JobInput) -> JobResult {
    ready(run_job_with(job, None, &OneJob))
}

/// [`run_job`] that stops at the next period boundary once `cancel` is set, and then
/// returns `None` (a cancelled job is not a result; it runs again on `--resume`).
pub fn run_job_cancellable(job: &JobInput, cancel: &AtomicBool) -> Option<JobResult> {
    let r = ready(run_job_with(job, Some(cancel), &OneJob));
    (r.status != Status::Interrupted).then_some(r)
}

/// [`run_job`] with its steps taken by `engine` and an optional cancel flag (an
/// interrupted job comes back with status `interrupted`). On [`OneJob`] the future never
/// waits; on a lane engine it waits at every step for its batch (`sweep::lanes`).
pub async fn run_job_with<E: StepEngine<GearSystem> + ?Sized>(
    job: &JobInput,
    cancel: Option<&AtomicBool>,
    engine: &E,
) -> JobResult {
    let started = Instant::now();
    let model = Model::new(&job.params);
    let sys = GearSystem::new(&model, &job.run).expect("run settings are validated before a job is built");
    let s = job.initial.unwrap_or_else(|| model.initial_state());
    let mut run = Run { rk: Rk4::new(sys), s, n: 0, ecc: MaxEccentricity::new(&model), cancel, engine };
    let mut res = JobResult::empty(job.job_id, job.system, s);
    res.direction = job.direction;
    let outcome = match system_i(job, &mut run, &mut res).await {
        Ok(sys1) => match job.system {
            System::I => Ok(()),
            System::II => system_ii(job, &mut run, &sys1, &mut res).await,
            System::III => system_iii(job, &mut run, &sys1, &mut res).await,
        },
        Err(e) => Err(e),
    };
    if let Err(stop) = outcome {
        res.status = stop.reason.into();
        res.stop_tau = Some(stop.tau);
    }
    res.final_state = run.s;
    res.periods_done = run.n;
    res.max_eccentricity = run.ecc.max();
    if res.status == Status::Ok {
        if let Some(what) = first_non_finite(&res) {
            res.status = Status::NonFinite;
            res.message = Some(format!("{what} is not finite"));
        }
    }
    res.motion = motion(job, &res);
    if !job.outputs.poincare {
        res.poincare = Vec::new();
    }
    res.elapsed_s = started.elapsed().as_secs_f64();
    res
}

/// System I (section 10, step 1): `sample_period` periods from the initial state; the
/// last `sample_average` are binned into the contact-force table, from which the thermal
/// tables and the initial wear follow. A System I job also records its last `record`
/// periods (at most all of them) for the section 11 reductions; observing does not
/// change the trajectory. [choice] MODEL.md gives System I no recorded window; the
/// paper's Figs. 3–5 draw its phase portrait. A System I that stopped did not finish its
/// sampled period(s): its force, flash and wear reductions and tables stay null.
async fn system_i<E: StepEngine<GearSystem> + ?Sized>(
    job: &JobInput,
    run: &mut Run<'_, E>,
    res: &mut JobResult,
) -> Result<SystemI, Stop> {
    let r = &job.run;
    let (ns, nw) = run.grid();
    let sp = r.sample_period as u64;
    let first_sampled = sp - r.sample_average as u64;
    let record_from = sp - (r.record.min(r.sample_period) as u64);
    let mut bins = ForceBins::new(nw, ns);
    let mut rec = (job.system == System::I).then(|| Recorder::new(job, run.rk.system(), (sp - record_from) as usize));
    let mut outcome = Ok(());
    while run.n < sp && outcome.is_ok() {
        let n = run.n;
        let sampled = n >= first_sampled;
        outcome = match rec.as_mut() {
            Some(rec) if n >= record_from && sampled => run.period(&mut rec.tangents, &mut (&mut rec.obs, &mut bins)).await,
            Some(rec) if n >= record_from => run.period(&mut rec.tangents, &mut rec.obs).await,
            _ if sampled => run.period(&mut [], &mut bins).await,
            _ => run.period(&mut [], &mut ()).await,
        };
    }
    if let Some(rec) = rec {
        rec.finish(job, ns, res);
    }
    outcome?;
    let m = run.rk.system().model();
    let (um, fu) = (m.p.b_c * 1e6, m.d.force_unit);
    let table = bins.table();
    let thermal = ThermalTables::from_bins(&m.p, &m.d, &table.values);
    let wear_initial = wear_table(&m.p, &m.d, &table.values, m.p.N_initial);
    if let Some(st) = bins.stats() {
        res.mean_force_n = Some(st.mean * fu);
        res.max_force_n = Some(st.max * fu);
        res.min_force_n = Some(st.min * fu);
        res.flash_at_mean_force_k = Some(flash_at_mean_force(&m.p, &m.d, st.mean, nw));
    }
    let (fmax, fmean) = thermal.flash_max_mean();
    res.flash_max_k = Some(fmax);
    res.flash_mean_k = Some(fmean);
    let (wmax, wmean) = max_mean(&wear_initial.values);
    res.wear_initial_max_um = Some(wmax * um);
    res.wear_initial_mean_um = Some(wmean * um);
    if job.outputs.tables {
        res.tables.push(StageTables {
            round: None,
            mesh_force_n: table.values.iter().map(|x| x * fu).collect(),
            flash_k: thermal.flash_k.values.clone(),
            thermal_compliance: thermal.compliance.values.clone(),
            wear_um: wear_initial.values.iter().map(|x| x * um).collect(),
        });
    }
    Ok(SystemI { thermal, wear_initial })
}

/// System II (section 10, step 2): the initial wear table fixed, `transient` periods,
/// then `record` recorded periods.
async fn system_ii<E: StepEngine<GearSystem> + ?Sized>(
    job: &JobInput,
    run: &mut Run<'_, E>,
    sys1: &SystemI,
    res: &mut JobResult,
) -> Result<(), Stop> {
    run.rk.system_mut().set_tables(&sys1.wear_initial, &PhaseTable::default());
    run.periods(job.run.transient as u64, &mut ()).await?;
    let rec = Recorder::new(job, run.rk.system(), job.run.record as usize);
    run.recorded(job.run.record as u64, rec, job, res).await
}

/// System III (section 10, step 2): `rounds` rounds of one period each; after every
/// round the contact force is binned, ΔH̄·cycles_per_round is added to the dynamic wear
/// and the thermal table is rebuilt. Rounds after `discard_rounds` are recorded.
async fn system_iii<E: StepEngine<GearSystem> + ?Sized>(
    job: &JobInput,
    run: &mut Run<'_, E>,
    sys1: &SystemI,
    res: &mut JobResult,
) -> Result<(), Stop> {
    let r = &job.run;
    let model = run.rk.system().model().clone();
    let (p, d) = (&model.p, &model.d);
    let um = p.b_c * 1e6;
    let (ns, nw) = run.grid();
    let mut dynamic = vec![0.0; nw];
    let mut thermal = sys1.thermal.clone();
    let mut wear = PhaseTable::zeros(nw);
    let mut bins = ForceBins::new(nw, ns);
    let mut round_stats = CoordStats::default();
    let mut rec = Recorder::new(job, run.rk.system(), (r.rounds - r.discard_rounds) as usize);
    let mut outcome = Ok(());
    for round in 0..r.rounds {
        for ((w, &initial), &dyn_j) in wear.values.iter_mut().zip(&sys1.wear_initial.values).zip(&dynamic) {
            *w = initial + dyn_j;
        }
        run.rk.system_mut().set_tables(&wear, &thermal.compliance);
        bins.reset();
        round_stats.reset();
        outcome = if round >= r.discard_rounds {
            run.period(&mut rec.tangents, &mut (&mut rec.obs, (&mut bins, &mut round_stats))).await
        } else {
            run.period(&mut [], &mut (&mut bins, &mut round_stats)).await
        };
        if outcome.is_err() {
            break;
        }
        let table = bins.table();
        let dh = wear_table(p, d, &table.values, r.cycles_per_round);
        for (d, &dh_j) in dynamic.iter_mut().zip(&dh.values) {
            *d += dh_j;
        }
        thermal = ThermalTables::from_bins(p, d, &table.values);
        let (wmax, wmean) = max_mean(&dynamic);
        let (fmax, _) = thermal.flash_max_mean();
        res.rounds.push(RoundRow {
            round,
            wear_max_um: wmax * um,
            wear_mean_um: wmean * um,
            flash_max_k: fmax,
            rms_xh: round_stats.moments().map(|m| m[XH].rms).unwrap_or(0.0),
            xh_end: run.s[XH],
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
    rec.finish(job, ns, res);
    outcome
}

/// The motion of the recorded window from its Poincaré points (all 18 coordinates;
/// the 0-1 test on Xh) and the top exponent, if computed.
fn motion(job: &JobInput, res: &JobResult) -> Regime {
    let r = &job.run;
    let s = RegimeSettings { max_period: r.max_period as usize, motion_tol: r.motion_tol, lyapunov_tol: r.lyapunov_tol };
    let points: Vec<&[f64]> = res.poincare.iter().map(|p| &p.state[..]).collect();
    let phi: Vec<f64> = res.poincare.iter().map(|p| p.state[XH]).collect();
    let lambda = res.top_lyapunov.or_else(|| res.lyapunov_spectrum.as_ref().and_then(|v| v.first().copied()));
    classify(&points, &phi, lambda, res.stop_tau.is_some(), &s)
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
