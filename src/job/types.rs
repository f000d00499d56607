//! A job's input and its result: the system, the outputs asked for, the start state and
//! direction, and everything one run of the pipeline produces (its runs row, its
//! Poincaré points, tables, rounds, spectrum and trajectory), with the status it ended in.

use crate::integrate::StopReason;
use crate::model::{Params, RunSettings, State};
use crate::observe::poincare::PoincarePoint;
use crate::observe::regime::{Motion, Regime};
use crate::observe::spectrum::SpectrumLine;
use crate::observe::stats::Moments;
use serde::{Deserialize, Serialize};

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
    /// Floquet multipliers of the n-period map of a periodic row; not written
    /// to a manifest when off, so specs without it keep their manifests
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub floquet: bool,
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
            floquet: false,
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
    /// System I's start state instead of section 6's initial state (the x0_* axes)
    pub initial: Option<State>,
    /// with seed_from_previous: where the job continues its predecessor. The
    /// continued stage (System II or III; System I in a System I job) starts from the
    /// predecessor's final state at the mesh period the predecessor ended at; a System II
    /// or III job's System I still runs from `initial` at period 0, for its tables.
    pub seed: Option<Seed>,
    /// the way its seed_from_previous chain walks the first axis (`None` outside chains)
    pub direction: Option<Direction>,
    /// the `[refine]` level that made the job (0: the grid)
    pub level: u32,
    /// `[system_i]`: the parameters System I runs at (the job's with the reference
    /// point's values), from section 6's initial state; `None`: the job's own parameters
    /// from `initial`
    pub system_i_at: Option<ReferencePoint>,
    /// `[continue]`: after its run, the job follows the orbit it ended on in one
    /// parameter (`None`: a sweep job)
    pub continuation: Option<crate::job::branch::Continuation>,
}

/// `[system_i]`'s reference point for one job.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferencePoint {
    /// the job's parameters with the reference values
    pub params: Params,
    /// the reference values as the spec gives them ("Omega = 1.82, D = 1.5"): the
    /// `system_i_at` column
    pub label: String,
}

/// Where a `seed_from_previous` job starts: its predecessor's final state, at the mesh
/// period its predecessor ended at. Every non-autonomous term of the model is
/// a function of the mesh cycle count τ/T̄ = n + (k + c)/N_s (sections 4, 6 and 10: the
/// mesh phase Ω·τ, the fractal cosines 2π·γⁿ·τ/T̄, the shaft angles Ω1·τ and Ω2·τ), so
/// starting at the predecessor's period count continues its forcing where it ended, even
/// when Ω (and with it T̄) changes between the two: what is carried is the gears'
/// angle in mesh cycles, not τ. Velocities are per unit τ = ω_n·t, which Ω does not scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seed {
    /// the predecessor's final state
    pub state: State,
    /// the mesh period the predecessor ended at
    pub period: u64,
}

impl JobInput {
    /// A job that starts afresh: section 6's initial state, no seed, no chain, level 0,
    /// its own System I (what `single`, the tests and the benches run).
    pub fn new(job_id: u64, system: System, params: Params, run: RunSettings, outputs: Outputs) -> Self {
        JobInput {
            job_id,
            system,
            params,
            run,
            outputs,
            initial: None,
            seed: None,
            direction: None,
            level: 0,
            system_i_at: None,
            continuation: None,
        }
    }

    /// This job continuing `seed` (the one rule every seeding path follows: chains up and
    /// down, and their re-runs in `verify`); `None` leaves it as it is.
    pub fn seeded(mut self, seed: Option<Seed>) -> Self {
        if seed.is_some() {
            self.seed = seed;
        }
        self
    }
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
    /// the `[refine]` level that made the job (copied from the input)
    pub level: u32,
    /// periods completed from the start of the job
    pub periods_done: u64,
    /// the mesh period its continued stage started at: its seed's, else 0
    pub initial_period: u64,
    /// the mesh period its final state is at: where the next job of its chain continues
    pub final_period: u64,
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
    /// the standard error of top_lyapunov by batch means (1/τ)
    pub top_lyapunov_err: Option<f64>,
    /// the first k exponents, largest first (1/τ)
    pub lyapunov_spectrum: Option<Vec<f64>>,
    /// the motion of the recorded window
    pub motion: Regime,
    /// spread(n) of the recorded Poincaré points for n = 1 … max_period
    pub spreads: Vec<f64>,
    /// the multipliers of a periodic row's orbit (its map over `floquet_window` mesh
    /// periods), per motion_n periods, largest modulus first, the resolved ones only
    pub floquet: Option<Vec<crate::integrate::floquet::Multiplier>>,
    /// the mesh periods of the map the multipliers are of (the orbit's period, or the
    /// backlash's exact part of it)
    pub floquet_window: Option<u64>,
    /// with the backlash's window: how far the leading multiplier of the next window is
    /// from this one's (null for the orbit's whole period, which is exact)
    pub floquet_err: Option<f64>,
    /// T̄_F / T̄, the forcing's period in mesh periods (null: quasi-periodic forcing)
    pub forcing_period: Option<u64>,
    /// λ1 and its error over the first and the second half of the record (1/τ)
    pub lyapunov_halves: Option<[(f64, f64); 2]>,
    /// the verdict judged on the two halves of the record: `Some(true)` when they
    /// agree, `Some(false)` when not (the note says how), `None` when not judged
    pub settled: Option<bool>,
    /// why a row is unsettled, or why it was not judged
    pub settle_note: Option<String>,
    /// `[system_i]`: the reference values System I ran at ("Omega = 1.82, D = 1.5")
    pub system_i_at: Option<String>,
    /// `[run] settle_extend`: the further records run (`None` without the setting)
    pub extra_records: Option<u32>,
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
    /// `[continue]`: the job's branches (empty for a sweep job)
    pub branches: Vec<crate::job::branch::JobBranch>,
    /// `[continue.curve]`: the two-parameter curves of the branches' special points
    pub curves: Vec<crate::job::curve::JobCurve>,
    /// why the status is not `ok` where a stop τ does not say it (a panic's message,
    /// the reduction that is not finite), or why an `ok` row's motion is `unresolved`
    pub message: Option<String>,
    /// wall time of the job (s)
    pub elapsed_s: f64,
}

impl JobResult {
    /// The seed this job hands the next job of its chain: its final state at the period it
    /// ended at (for a job that stopped, the state before the failing step, at the start
    /// of the period it stopped in: not a period boundary of the trajectory).
    pub fn seed(&self) -> Seed {
        Seed { state: self.final_state, period: self.final_period }
    }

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
            level: 0,
            periods_done: 0,
            initial_period: 0,
            final_period: 0,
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
            top_lyapunov_err: None,
            lyapunov_spectrum: None,
            motion: Regime { motion: Motion::Unresolved, n: 0, spread: None, k: None },
            spreads: Vec::new(),
            floquet: None,
            floquet_window: None,
            floquet_err: None,
            forcing_period: None,
            lyapunov_halves: None,
            settled: None,
            settle_note: None,
            system_i_at: None,
            extra_records: None,
            moments: None,
            max_h_rho: None,
            step_warning: false,
            poincare: Vec::new(),
            spectrum: Vec::new(),
            tables: Vec::new(),
            rounds: Vec::new(),
            trajectory: Vec::new(),
            branches: Vec::new(),
            curves: Vec::new(),
            message: None,
            elapsed_s: 0.0,
        }
    }
}

/// Where a long job (a `[continue]` job's branches and curves) says how far it has come,
/// a line at a time; the sweep's writer hands the lines to its report.
pub type Progress<'a> = &'a (dyn Fn(String) + Sync);

/// Where a `[continue]` job leaves its branches and curves so far ([`Hooks::checkpoint`]).
pub type Keep<'a> = &'a (dyn Fn(&[crate::job::branch::JobBranch], &[crate::job::curve::JobCurve]) + Sync);

/// What an interrupted run of a `[continue]` job left: its branches and curves as its
/// last checkpoint held them (an unfinished one's `end` is empty).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Left {
    /// the branches so far
    pub branches: Vec<crate::job::branch::JobBranch>,
    /// the curves so far (only once every branch is whole)
    pub curves: Vec<crate::job::curve::JobCurve>,
}

/// What a sweep hands a `[continue]` job besides its input and cancel flag: where it
/// says how far it has come, where it leaves what resumes it, and what an interrupted run
/// of it left. The default hands nothing (a job run alone, `verify`'s re-runs).
#[derive(Clone, Copy, Default)]
pub struct Hooks<'a> {
    /// each point's line as it is found, and each branch's end
    pub progress: Option<Progress<'a>>,
    /// the job's branches and curves so far, after each regular point of a branch, each
    /// point of a curve, and once they are whole; never once the job is cancelled, so what
    /// it holds is what an uninterrupted run makes
    pub checkpoint: Option<Keep<'a>>,
    /// the last checkpoint of an interrupted run of this job: a whole branch or curve is
    /// taken as it is, an unfinished one is followed on from its last point
    /// (`integrate::continuation::{follow_on, curve_on}`), the same bits as a run that
    /// never stopped
    pub resume: Option<&'a Left>,
}
