//! A job's continuation (`[continue]`): from the state its System II ended on, the
//! periodic orbit there by (multiple) shooting over the forcing's period, followed in one
//! parameter by pseudo-arclength (`integrate::continuation`), and with `switch` the
//! doubled branches at its period doublings. Every point keeps what re-derives it (its
//! base, arclength and the base's tangent), so `verify` re-derives sampled points bit for
//! bit ([`point_again`], [`start_again`], [`switched_again`]).

use super::orbit::{GearFamily, CANCELLED};
use super::{Hooks, JobInput, JobResult, Status};
use crate::integrate::continuation::{
    away, follow_on, follow_with, point_again, start_again, switch_at_doubling, switched_again, Point, Settings, Special,
};
use crate::integrate::shooting::{guess, newton, spectral_radius, Converged, Shooting};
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

/// What one corrector (Newton) iteration of a `[continue]` job costs on this machine,
/// measured by [`iteration_cost`]: `plan`'s estimate of a branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationCost {
    /// System I at one value of the parameter (a linearisation builds the system at p
    /// and at p + δ, the second beside the segments), s
    pub system_i_s: f64,
    /// one period of the orbit's map with its exact tangents, on one thread, s
    pub tangent_period_s: f64,
    /// the forcing's period T̄_F / T̄ (the shortest period an orbit is shot over)
    pub periods: u64,
}

impl IterationCost {
    /// One iteration with `segments` segments on `threads` threads: System I at the new
    /// p, then the segments' tangents beside System I at p + δ.
    pub fn iteration_s(&self, segments: u64, threads: usize) -> f64 {
        let par = segments.min(threads as u64).max(1) as f64;
        self.system_i_s + self.system_i_s.max(self.periods as f64 * self.tangent_period_s / par)
    }
}

/// [`IterationCost`] of job `job`'s continuation `c`, measured once: System I at the
/// job's value of the parameter, and `probe` periods of the map with its tangents (and
/// the parameter column) from the model's start state on one thread. `Err`: why the
/// job's family has no period to shoot over.
pub fn iteration_cost(job: &JobInput, c: &Continuation, probe: u64) -> Result<IterationCost, String> {
    let fam = GearFamily::new(job, &c.parameter)?;
    let periods = fam.forcing_period().ok_or("the forcing is quasi-periodic (MODEL.md section 6): no period to shoot over")?;
    let p = job.params.get(&c.parameter).ok_or("no such parameter")?;
    let t = std::time::Instant::now();
    fam.system(p)?;
    let system_i_s = t.elapsed().as_secs_f64();
    let sh = Shooting::new(0, probe.max(1), 1).map_err(|e| e.to_string())?;
    let x0 = crate::model::Model::new(&job.params).initial_state();
    let orbit = crate::integrate::shooting::Orbit { p, xs: vec![x0] };
    let t = std::time::Instant::now();
    // System I at p is cached above: this is the probe's tangents alone
    crate::integrate::shooting::linearise(&fam, &sh, &orbit, false).map_err(|e| e.to_string())?;
    let tangent_period_s = t.elapsed().as_secs_f64() / probe.max(1) as f64;
    Ok(IterationCost { system_i_s, tangent_period_s, periods })
}

/// The branches of job `job` whose run gave `res`: branch 0 from the job's final state,
/// then (with `switch`) the doubled branches at each period doubling, level by level.
/// `None` when `cancel` was set before they were whole (the job runs again on resume,
/// from what `hooks.checkpoint` last took).
pub fn continue_job(
    job: &JobInput,
    res: &JobResult,
    c: &Continuation,
    cancel: Option<&AtomicBool>,
    hooks: Hooks<'_>,
) -> Option<Vec<JobBranch>> {
    let p0 = job.params.get(&c.parameter).unwrap_or(f64::NAN);
    let meta = JobBranch {
        branch: 0,
        parent: None,
        parameter: c.parameter.clone(),
        p0,
        shooting: None,
        points: Vec::new(),
        end: String::new(),
    };
    let failed = |end: String| Some(vec![JobBranch { end, ..meta.clone() }]);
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
    let start = || {
        let conv = guess(&fam, &sh, p0, &res.final_state).and_then(|g| newton(&fam, &sh, g, None, &c.settings.newton));
        conv.map(|conv| (sh, conv, c.sign)).map_err(|e| format!("no orbit: {e}"))
    };
    let b0 = JobBranch { shooting: Some(sh), ..meta.clone() };
    let mut out = vec![branch_of(job, &fam, c, b0, &[], start, cancel, hooks)];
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
                let next = JobBranch {
                    branch: out.len() as u32,
                    parent: Some((out[b].branch, i)),
                    p0: pd.p,
                    shooting: Some(sh.doubled()),
                    ..meta.clone()
                };
                let start = || {
                    let (doubled, conv) = switch_at_doubling(&fam, &sh, &pd, c.switch_delta, &c.settings.newton)?;
                    let sign = away(conv.orbit.p, pd.p);
                    Ok((doubled, conv, sign))
                };
                let next = branch_of(job, &fam, c, next, &out, start, cancel, hooks);
                out.push(next);
            }
        }
        level = (level.1, out.len());
    }
    let whole = !cancelled() && !out.iter().any(|b| b.end.contains(CANCELLED));
    if let Some(keep) = hooks.checkpoint.filter(|_| whole) {
        keep(&out, &[]);
    }
    whole.then_some(out)
}

/// Branch `meta` (no points yet) of a job whose branches before it are `done`: as an
/// interrupted run left it when that holds it whole, else followed on from the last
/// point it left, else followed from the orbit `start` converges (its shooting, the
/// converged orbit and the parameter's first direction; `Err`: why there is none).
#[allow(clippy::too_many_arguments)]
fn branch_of(
    job: &JobInput,
    fam: &GearFamily,
    c: &Continuation,
    meta: JobBranch,
    done: &[JobBranch],
    start: impl FnOnce() -> Result<(Shooting, Converged, f64), String>,
    cancel: Option<&AtomicBool>,
    hooks: Hooks<'_>,
) -> JobBranch {
    let left = hooks.resume.and_then(|r| {
        r.branches
            .iter()
            .find(|x| x.branch == meta.branch && x.parent == meta.parent && x.shooting == meta.shooting && !x.points.is_empty())
    });
    let say = |line: String| hooks.progress.inspect(|p| p(line));
    if let Some(whole) = left.filter(|l| !l.end.is_empty()) {
        say(format!(
            "job {} branch {} taken whole from the interrupted run: {} points",
            job.job_id,
            meta.branch,
            whole.points.len()
        ));
        return whole.clone();
    }
    let mut tell = tell(job, &meta, done, left.map_or(&[][..], |l| &l.points), cancel, hooks);
    let b = match left {
        Some(l) => {
            let last = l.points.last().expect("a left branch holds points");
            say(format!(
                "job {} branch {} resumed after point {}: {} = {:.9}",
                job.job_id,
                meta.branch,
                l.points.len() - 1,
                meta.parameter,
                last.p
            ));
            follow_on(fam, &l.shooting.expect("matched on its shooting"), l.points.clone(), &c.settings, &mut tell)
        }
        None => match start() {
            Ok((sh, conv, sign)) => follow_with(fam, &sh, conv, sign, &c.settings, &mut tell),
            Err(end) => return JobBranch { end, ..meta },
        },
    };
    say(format!("job {} branch {} ended after {} points: {}", job.job_id, meta.branch, b.points.len(), b.end));
    JobBranch { shooting: Some(b.shooting), points: b.points, end: b.end, ..meta }
}

/// The progress line of point `k` of branch `branch` of `job`: where it is, whether it
/// is stable, its leading multiplier's modulus and what is special about it.
pub fn point_line(job: u64, branch: u32, k: usize, parameter: &str, p: &Point) -> String {
    let kind = p.special.map(|s| format!(", {}", s.as_str())).unwrap_or_default();
    let stability = if p.stable() { "stable" } else { "unstable" };
    let mu = spectral_radius(&p.multipliers);
    format!("job {job} branch {branch} point {k}: {parameter} = {:.9}, {stability}, |mu|max {mu:.4e}{kind}", p.p)
}

/// A branch's progress after the points an interrupted run `left` of it: each point's
/// [`point_line`], and after each regular point (one that keeps its tangent) the job's
/// branches so far (`done`, then this one unfinished) to the checkpoint, unless the job is cancelled (a point made
/// while it stops may stand for a failure the stop caused).
fn tell<'a>(
    job: &'a JobInput,
    meta: &JobBranch,
    done: &'a [JobBranch],
    left: &[Point],
    cancel: Option<&'a AtomicBool>,
    hooks: Hooks<'a>,
) -> impl FnMut(&Point) + 'a {
    let mut k = left.len();
    let mut so_far = JobBranch { points: left.to_vec(), ..meta.clone() };
    move |p: &Point| {
        if let Some(say) = hooks.progress {
            say(point_line(job.job_id, so_far.branch, k, &so_far.parameter, p));
        }
        k += 1;
        let Some(keep) = hooks.checkpoint else { return };
        so_far.points.push(p.clone());
        if p.tangent.is_some() && !cancel.is_some_and(|f| f.load(Ordering::Relaxed)) {
            let mut all = done.to_vec();
            all.push(so_far.clone());
            keep(&all, &[]);
        }
    }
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
