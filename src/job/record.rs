//! The recorder of a job: the observers of a recorded window (section 11's reductions:
//! Poincaré points, statistics, the top exponent, spectrum, trajectory, step guard) and
//! the loop that runs one stage of the pipeline through the stepper.

use crate::integrate::rk4::StepEngine;
use crate::integrate::{GearSystem, Rk4, Stop, StopReason};
use crate::model::tables::PhaseTable;
use crate::model::thermal::ThermalTables;
use crate::model::{State, N_STATE};
use crate::observe::eccentricity::MaxEccentricity;
use crate::observe::lyapunov::{random_orthonormal, seeded_rng, Lyapunov};
use crate::observe::poincare::Poincare;
use crate::observe::spectrum::{amplitude_spectrum, XhRecorder};
use crate::observe::stats::CoordStats;
use crate::observe::step_guard::{StepGuard, GUARD_LIMIT};
use crate::observe::trajectory::TrajectoryRecorder;
use crate::observe::{Observer, PeriodEnd, StepStart};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};

use super::{JobInput, JobResult};

pub(super) fn max_mean(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    (v.iter().copied().fold(f64::MIN, f64::max), v.iter().sum::<f64>() / v.len() as f64)
}

/// What System I hands to System II or III: its thermal tables and initial wear table.
pub(super) struct SystemI {
    pub(super) thermal: ThermalTables,
    pub(super) wear_initial: PhaseTable,
}

/// The analyses of the recorded window (System I's last `record` periods, System II's
/// record periods, System III's rounds after the discarded ones), one observer each.
pub(super) struct Analyses {
    pub(super) stats: CoordStats,
    pub(super) xh: Option<XhRecorder>,
    pub(super) traj: Option<TrajectoryRecorder>,
    pub(super) lyapunov: Option<Lyapunov>,
    pub(super) poincare: Poincare,
    pub(super) guard: StepGuard,
}

impl Observer<GearSystem> for Analyses {
    #[inline]
    fn step(&mut self, st: &StepStart<crate::model::MeshEval>, end: &State, tangents: &mut [State]) {
        Observer::<GearSystem>::step(&mut self.stats, st, end, tangents);
        Observer::<GearSystem>::step(&mut self.xh, st, end, tangents);
        Observer::<GearSystem>::step(&mut self.traj, st, end, tangents);
        Observer::<GearSystem>::step(&mut self.lyapunov, st, end, tangents);
    }
    #[inline(always)]
    fn wants_tangents(&self, k: usize) -> bool {
        Observer::<GearSystem>::wants_tangents(&self.lyapunov, k)
    }
    fn period_end(&mut self, end: &PeriodEnd<GearSystem>, tangents: &mut [State]) -> ControlFlow<StopReason> {
        self.poincare.period_end(end, tangents)?;
        self.guard.period_end(end, tangents)
    }
}

/// The recorded window: the tangent vectors it owns and lends to the driver, and its analyses.
pub(super) struct Recorder {
    pub(super) tangents: Vec<State>,
    pub(super) obs: Analyses,
}

impl Recorder {
    /// The recorder of `periods` recorded periods. One tangent vector (the top exponent) is
    /// renormalised at every period end, as section 11 says. Several (the spectrum) are
    /// QR-re-orthonormalised at every bin edge (N_s/N_w steps) instead: the oil-film modes
    /// contract by e^(−8…−19) per unit τ, so over a whole period their vectors fall below
    /// round-off from the leading directions and ln|R_ii| saturates near ln(ε)/T̄ or
    /// underflows to −∞ (measured; see tests/it/lyapunov_gear.rs).
    pub(super) fn new(job: &JobInput, sys: &GearSystem, periods: usize) -> Self {
        let o = &job.outputs;
        let ns = crate::integrate::System::steps_per_period(sys);
        let k = if o.lyapunov_spectrum > 0 { o.lyapunov_spectrum as usize } else { o.lyapunov as usize };
        let tangents =
            if k > 0 { random_orthonormal(k, N_STATE, &mut seeded_rng(job.run.lyapunov_seed, job.job_id)) } else { vec![] };
        let lyapunov = (k > 0).then(|| {
            if k == 1 {
                Lyapunov::with_error(1, N_STATE, ns, sys.model().d.period, periods)
            } else {
                let chunk = ns / sys.bins();
                Lyapunov::with_error(k, N_STATE, chunk, chunk as f64 * crate::integrate::System::h(sys), periods * sys.bins())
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
    pub(super) fn finish(self, job: &JobInput, ns: usize, res: &mut JobResult) {
        let a = self.obs;
        res.moments = a.stats.moments();
        res.max_h_rho = a.guard.max_h_rho();
        res.step_warning = res.max_h_rho.is_some_and(|x| x > GUARD_LIMIT);
        let err = a.lyapunov.as_ref().and_then(|l| l.top_error());
        if job.outputs.lyapunov {
            res.lyapunov_halves = a.lyapunov.as_ref().and_then(|l| l.top_halves());
        }
        if let Some(ex) = a.lyapunov.and_then(|l| l.exponents()) {
            if job.outputs.lyapunov {
                res.top_lyapunov = Some(ex[0]);
                res.top_lyapunov_err = err;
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
pub(super) struct Run<'c, E: ?Sized> {
    pub(super) rk: Rk4<GearSystem>,
    pub(super) s: State,
    pub(super) n: u64,
    /// periods this job has completed (System I's and the continued stage's)
    pub(super) completed: u64,
    pub(super) ecc: MaxEccentricity,
    pub(super) cancel: Option<&'c AtomicBool>,
    pub(super) engine: &'c E,
}

impl<E: StepEngine<GearSystem> + ?Sized> Run<'_, E> {
    /// Periods completed by this job.
    pub(super) fn done(&self) -> u64 {
        self.completed
    }

    /// Steps per period and bins per period.
    pub(super) fn grid(&self) -> (usize, usize) {
        (self.rk.steps_per_period(), self.rk.system().bins())
    }

    /// Period n: `Err` (interrupted) if the cancel flag is set, else the period through the
    /// driver with `obs` and the eccentricity fed; n advances when it completes.
    #[inline]
    pub(super) async fn period<O: Observer<GearSystem>>(&mut self, tangents: &mut [State], obs: &mut O) -> Result<(), Stop> {
        if self.cancel.is_some_and(|f| f.load(Ordering::Relaxed)) {
            return Err(Stop { reason: StopReason::Interrupted, tau: self.rk.period_start(self.n) });
        }
        self.rk.period_with(self.n, &mut self.s, tangents, &mut (&mut self.ecc, obs), self.engine).await?;
        self.n += 1;
        self.completed += 1;
        Ok(())
    }

    /// `count` periods with `obs`, no tangents.
    pub(super) async fn periods<O: Observer<GearSystem>>(&mut self, count: u64, obs: &mut O) -> Result<(), Stop> {
        for _ in 0..count {
            self.period(&mut [], obs).await?;
        }
        Ok(())
    }

    /// `count` recorded periods through `rec`; its results go into `res` even on a stop.
    pub(super) async fn recorded(
        &mut self,
        count: u64,
        mut rec: Recorder,
        job: &JobInput,
        res: &mut JobResult,
    ) -> Result<(), Stop> {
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
