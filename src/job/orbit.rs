//! The gear's System II as a one-parameter family of systems for shooting and
//! continuation (`integrate::{shooting, continuation}`, issue 39): at each value of the
//! parameter, System I runs from the job's start (section 10) and System II is the gear
//! system with its initial wear table. System I's outcome is part of the system: where
//! it jumps between neighbouring values (a `model_change`, as in the transitions), the
//! two sides are different systems and a branch cannot be continued across.
//!
//! The orbit's period is a multiple of the forcing's T̄_F (MODEL.md section 6); a
//! parameter that changes T̄_F (γ, N_f, an unbalance switched off) is refused.

use crate::integrate::observer::{Observer, PeriodEnd, StepStart};
use crate::integrate::shooting::{Family, Switches};
use crate::integrate::{GearSystem, Rk4, Stop, StopReason};
use crate::model::period::ForcingPeriod;
use crate::model::{State, XH};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use super::{system_ii_system, JobInput};

/// How many systems the family keeps (the corrector asks for p and p + δ in turn).
const CACHED: usize = 4;

/// System II of `job` over the parameter `axis`.
pub struct GearFamily<'c> {
    job: JobInput,
    axis: String,
    forcing: ForcingPeriod,
    /// the systems last built: (p's bits, the system, System I's largest initial wear)
    cache: Mutex<Vec<(u64, GearSystem, f64)>>,
    /// once set, no system is given (the corrector stops at its next linearisation)
    cancel: Option<&'c AtomicBool>,
}

/// What [`GearFamily::at`] says once the run is cancelled.
pub const CANCELLED: &str = "interrupted";

impl<'c> GearFamily<'c> {
    /// The same family, giving no system once `cancel` is set.
    pub fn cancelled_by(self, cancel: Option<&AtomicBool>) -> GearFamily<'_> {
        GearFamily { job: self.job, axis: self.axis, forcing: self.forcing, cache: self.cache, cancel }
    }

    /// The family of `job`'s System II over `axis` (a name of `Params`); `Err` names what
    /// is wrong.
    pub fn new(job: &JobInput, axis: &str) -> Result<GearFamily<'static>, String> {
        if job.params.get(axis).is_none() {
            return Err(format!("{axis} is not a parameter of the model"));
        }
        if job.system_i_at.is_some() {
            return Err("[system_i] is not supported by continue: its reference point would have to follow the parameter".into());
        }
        Ok(GearFamily {
            job: job.clone(),
            axis: axis.to_string(),
            forcing: ForcingPeriod::of(&job.params),
            cache: Mutex::new(Vec::new()),
            cancel: None,
        })
    }

    /// The forcing period T̄_F / T̄ of the family (`None`: quasi-periodic forcing).
    pub fn forcing_period(&self) -> Option<u64> {
        self.forcing.full
    }

    /// The system at `p` and System I's largest initial wear there (µm).
    pub fn system(&self, p: f64) -> Result<(GearSystem, f64), String> {
        let key = p.to_bits();
        if let Some((_, s, w)) = self.cache.lock().expect("no panic holds the cache").iter().find(|c| c.0 == key) {
            return Ok((s.clone(), *w));
        }
        let mut job = self.job.clone();
        job.params.set(&self.axis, p).map_err(|e| format!("{} = {p}: {e}", self.axis))?;
        job.params.validate().map_err(|e| e.to_string())?;
        job.run.validate(&job.params).map_err(|e| e.to_string())?;
        if ForcingPeriod::of(&job.params) != self.forcing {
            return Err(format!("{} = {p} changes the forcing's period (MODEL.md section 6)", self.axis));
        }
        let (sys, wear) = system_ii_system(&job).map_err(|s| format!("System I stopped at τ = {:.6} ({:?})", s.tau, s.reason))?;
        let mut cache = self.cache.lock().expect("no panic holds the cache");
        if cache.len() >= CACHED {
            cache.remove(0);
        }
        cache.push((key, sys.clone(), wear));
        Ok((sys, wear))
    }
}

impl Family for GearFamily<'_> {
    type Sys = GearSystem;
    fn at(&self, p: f64) -> Result<Rk4<GearSystem>, String> {
        if self.cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            return Err(CANCELLED.into());
        }
        self.system(p).map(|(s, _)| Rk4::new(s))
    }
    fn response_index(&self) -> usize {
        XH
    }
    fn switches(&self, rk: &mut Rk4<GearSystem>, n0: u64, x: &State, periods: u64) -> Result<Option<Switches>, Stop> {
        let mut obs =
            Contacts { xh: Vec::with_capacity(rk.steps_per_period()), first: None, last: None, count: 0, nearest: f64::INFINITY };
        let mut s = *x;
        for n in n0..n0 + periods {
            rk.period(n, &mut s, &mut [], &mut obs)?;
        }
        if let (Some(a), Some(b)) = (obs.first, obs.last) {
            obs.count += u64::from(a != b);
        }
        Ok(Some(Switches { count: obs.count, nearest: obs.nearest }))
    }
    fn outcome(&self, p: f64) -> Option<f64> {
        self.system(p).ok().map(|(_, w)| w)
    }
}

/// The mesh's contact state at a step end: back flank (Xh < −b̄), free (|Xh| ≤ b̄),
/// drive flank (Xh > b̄).
fn contact(xh: f64, b: f64) -> i8 {
    if xh > b {
        1
    } else if xh < -b {
        -1
    } else {
        0
    }
}

/// Counts the changes of the contact state over the step ends of an orbit, and the
/// nearest a step end comes to Xh = ±b̄.
struct Contacts {
    /// Xh at the step ends of the current period
    xh: Vec<f64>,
    first: Option<i8>,
    last: Option<i8>,
    count: u64,
    nearest: f64,
}

impl Observer<GearSystem> for Contacts {
    #[inline(always)]
    fn step(&mut self, _: &StepStart<crate::model::rhs::MeshEval>, end: &State, _: &mut [State]) {
        self.xh.push(end[XH]);
    }
    fn wants_tangents(&self, _k: usize) -> bool {
        false
    }
    fn period_end(&mut self, end: &PeriodEnd<GearSystem>, _: &mut [State]) -> ControlFlow<StopReason> {
        for (k, &xh) in self.xh.iter().enumerate() {
            // the end of step k is half-step 2k + 2 of the period
            let b = end.system.backlash_at(2 * k + 2);
            let c = contact(xh, b);
            self.nearest = self.nearest.min((xh - b).abs()).min((xh + b).abs());
            if let Some(l) = self.last {
                self.count += u64::from(l != c);
            } else {
                self.first = Some(c);
            }
            self.last = Some(c);
        }
        self.xh.clear();
        ControlFlow::Continue(())
    }
}
