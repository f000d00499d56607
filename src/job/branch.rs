//! A job's continuation (`[continue]`): from the state its System II ended on, the
//! periodic orbit there by (multiple) shooting over the forcing's period, followed in one
//! parameter by pseudo-arclength (`integrate::continuation`), and with `switch` the
//! doubled branches at its period doublings. Every point keeps what re-derives it (its
//! base, arclength and the base's tangent), so `verify` re-derives sampled points bit for
//! bit ([`point_again`], [`start_again`], [`switched_again`]).

use super::orbit::{GearFamily, CANCELLED};
use super::{JobInput, JobResult, Status};
use crate::integrate::continuation::{
    away, follow_with, point_again, start_again, switch_at_doubling, switched_again, Point, Settings, Special,
};
use crate::integrate::shooting::{guess, newton, Shooting};
use crate::model::period::orbit_period;
use crate::observe::regime::Motion;
use std::sync::atomic::{AtomicBool, Ordering};

/// A validated `[continue]` table: what to follow and how.
#[derive(Debug, Clone, PartialEq)]
pub struct Continuation {
    /// the parameter followed (a name of `Params`)
    pub parameter: String,
    /// the continuation's range, steps, corrector and location tolerance
    pub settings: Settings,
    /// +1: the parameter first increases from the start; −1: it first decreases
    pub sign: f64,
    /// the shooting segments the orbit's period is cut into
    pub segments: u64,
    /// how many levels of doubled branches to switch onto at period doublings (0: none)
    pub switch: u32,
    /// where a switched branch's Newton starts: this far past the doubling in the parameter
    pub switch_delta: f64,
    /// `[continue.curve]`: the branches' folds and doublings followed in a second parameter
    pub curve: Option<TwoParameter>,
}

/// A validated `[continue.curve]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct TwoParameter {
    /// the second parameter (a name of `Params`, not the branch's)
    pub parameter: String,
    /// its range: a curve runs from the job's value to each end
    pub range: (f64, f64),
    /// the largest step of the second parameter
    pub dp: f64,
    /// the smallest: where no point is found at it, the curve ends
    pub dp_min: f64,
    /// how far before the special point (in the first parameter) each slice starts
    pub margin: f64,
    /// the kinds followed (fold, period doubling)
    pub kinds: Vec<Special>,
}

/// One followed branch of a job.
#[derive(Debug, Clone, PartialEq)]
pub struct JobBranch {
    /// 0 for the branch through the job's orbit, then the switched ones in order
    pub branch: u32,
    /// a switched branch's origin: (branch, point) of the period doubling
    pub parent: Option<(u32, u32)>,
    /// the parameter it follows
    pub parameter: String,
    /// where it starts (the job's value, or the doubling's)
    pub p0: f64,
    /// how its orbits are shot (`None` when it could not be set up)
    pub shooting: Option<Shooting>,
    /// its points (empty when the start did not converge)
    pub points: Vec<Point>,
    /// why it ended (or why it has no points)
    pub end: String,
}

/// The period multiple n the orbit is shot over: the job's verdict's period when its
/// record is periodic, else 1 (Newton then says whether a 1T orbit is near).
fn period_n(res: &JobResult) -> u64 {
    if res.motion.motion == Motion::Periodic {
        u64::from(res.motion.n.max(1))
    } else {
        1
    }
}

/// The shooting of a job's branch 0: the orbit's period (n·T̄ and the forcing's period,
/// MODEL.md section 6) from the period the job ended at, in `c.segments` segments.
pub fn job_shooting(fam: &GearFamily, res: &JobResult, c: &Continuation) -> Result<Shooting, String> {
    let forcing = fam.forcing_period().ok_or("the forcing is quasi-periodic (MODEL.md section 6): no period to shoot over")?;
    let periods = orbit_period(period_n(res), forcing).ok_or("the orbit's period overflows")?;
    Shooting::new(res.final_period, periods, c.segments).map_err(|e| e.to_string())
}

/// The branches of job `job` whose run gave `res`: branch 0 from the job's final state,
/// then (with `switch`) the doubled branches at each period doubling, level by level.
/// `None` when `cancel` was set before they were whole (the job runs again on resume).
pub fn continue_job(job: &JobInput, res: &JobResult, c: &Continuation, cancel: Option<&AtomicBool>) -> Option<Vec<JobBranch>> {
    let p0 = job.params.get(&c.parameter).unwrap_or(f64::NAN);
    let parameter = c.parameter.clone();
    let failed = |end: String| {
        Some(vec![JobBranch {
            branch: 0,
            parent: None,
            parameter: parameter.clone(),
            p0,
            shooting: None,
            points: Vec::new(),
            end,
        }])
    };
    if res.status != Status::Ok {
        return failed(format!("the job's run ended {}: no orbit to start from", res.status.as_str()));
    }
    let fam = match GearFamily::new(job, &c.parameter) {
        Ok(f) => f.cancelled_by(cancel),
        Err(e) => return failed(e),
    };
    let sh = match job_shooting(&fam, res, c) {
        Ok(sh) => sh,
        Err(e) => return failed(e),
    };
    let cancelled = || cancel.is_some_and(|f| f.load(Ordering::Relaxed));
    let start = guess(&fam, &sh, p0, &res.final_state).and_then(|g| newton(&fam, &sh, g, None, &c.settings.newton));
    let first = match start {
        Ok(conv) => follow_with(&fam, &sh, conv, c.sign, &c.settings, &mut |_| {}),
        Err(e) => {
            return (!cancelled()).then(|| {
                vec![JobBranch {
                    shooting: Some(sh),
                    end: format!("no orbit: {e}"),
                    ..failed(String::new()).expect("a branch").remove(0)
                }]
            })
        }
    };
    let mut out = vec![JobBranch {
        shooting: Some(sh),
        points: first.points,
        end: first.end,
        ..failed(String::new()).expect("a branch").remove(0)
    }];
    // the doubled branches, level by level, in the order of their doublings
    let mut level = (0, 1);
    for _ in 0..c.switch {
        for b in level.0..level.1 {
            let Some(sh) = out[b].shooting else { continue };
            let doublings: Vec<(u32, Point)> = out[b]
                .points
                .iter()
                .enumerate()
                .filter(|(_, p)| p.special == Some(Special::PeriodDoubling))
                .map(|(i, p)| (i as u32, p.clone()))
                .collect();
            for (i, pd) in doublings {
                let parent = Some((out[b].branch, i));
                let branch = out.len() as u32;
                let found = switch_at_doubling(&fam, &sh, &pd, c.switch_delta, &c.settings.newton);
                let next = match found {
                    Ok((doubled, conv)) => {
                        let sign = away(conv.orbit.p, pd.p);
                        let b2 = follow_with(&fam, &doubled, conv, sign, &c.settings, &mut |_| {});
                        JobBranch {
                            branch,
                            parent,
                            parameter: parameter.clone(),
                            p0: pd.p,
                            shooting: Some(doubled),
                            points: b2.points,
                            end: b2.end,
                        }
                    }
                    Err(e) => JobBranch {
                        branch,
                        parent,
                        parameter: parameter.clone(),
                        p0: pd.p,
                        shooting: Some(sh.doubled()),
                        points: Vec::new(),
                        end: e,
                    },
                };
                out.push(next);
            }
        }
        level = (level.1, out.len());
    }
    (!cancelled() && !out.iter().any(|b| b.end.contains(CANCELLED))).then_some(out)
}

/// What a stored point is re-derived from.
pub enum Lineage<'a> {
    /// branch 0's start: Newton from the job's final state
    Start,
    /// a switched branch's start: the switch at this period doubling of the parent branch
    /// (shot by `parent`)
    Switched {
        /// the doubling point
        doubling: &'a Point,
        /// the parent branch's shooting
        parent: Shooting,
    },
    /// a later point: one corrector from its base
    From(&'a Point),
}

/// A stored point again from what made it, with the job's family: `verify`'s check of
/// sampled continuation points. `res` is the job's run again (its final state and
/// period), `sh` the branch's shooting, `stored` the point as stored.
pub fn point_of(
    job: &JobInput,
    res: &JobResult,
    c: &Continuation,
    sh: &Shooting,
    lineage: Lineage,
    stored: &Point,
) -> Result<Point, String> {
    let fam = GearFamily::new(job, &c.parameter)?;
    match lineage {
        Lineage::Start => {
            let p0 = job.params.get(&c.parameter).ok_or("no such parameter")?;
            let own = job_shooting(&fam, res, c)?;
            if own != *sh {
                return Err(format!("the branch is shot over {sh:?}, the job's run gives {own:?}"));
            }
            start_again(&fam, sh, p0, &res.final_state, c.sign, &c.settings.newton)
        }
        Lineage::Switched { doubling, parent } => {
            let (doubled, p) = switched_again(&fam, &parent, doubling, c.switch_delta, &c.settings.newton)?;
            if doubled != *sh {
                return Err(format!("the branch is shot over {sh:?}, the switch gives {doubled:?}"));
            }
            Ok(p)
        }
        Lineage::From(base) => point_again(&fam, sh, base, stored.s, stored.ds, stored.tangent.is_some(), &c.settings.newton),
    }
}
