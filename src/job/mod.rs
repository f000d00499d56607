//! The job pipelines of MODEL.md section 10 (Systems I, II and III), run once per grid
//! point: each composes the gear system, the RK4 driver and the observers of section 11.
//! [`run_job`] runs System I and then II or III from its final state.
//! The types are in `types` (re-exported here), the recorder in `record`.

pub mod branch;
pub mod curve;
pub mod orbit;
mod record;
mod types;

use crate::integrate::lanes::{drive, Batch, Kernel, LaneEngine, LaneTask};
use std::cell::RefCell;
use std::ops::ControlFlow;

use crate::integrate::floquet::{modulus, orbit_multipliers, scaled_monodromy_with, Multiplier};
use crate::integrate::rk4::{ready, OneJob, StepEngine};
use crate::integrate::{GearSystem, Rk4, Stop};
use crate::model::period::{orbit_period, ForcingPeriod};
use crate::model::tables::PhaseTable;
use crate::model::thermal::{flash_at_mean_force, ThermalTables};
use crate::model::wear::wear_table;
use crate::model::N_STATE;
use crate::model::{Model, XH};
use crate::observe::bins::ForceBins;
use crate::observe::eccentricity::MaxEccentricity;
use crate::observe::regime::{classify_with, spreads, unresolved_reason, Motion, RegimeSettings, MIN_POINTS_TEST01};

/// How many standard errors of their difference the λ1 of a record's two halves may
/// differ by in a settled row: a 3σ test per row flags about one settled row in 370 by
/// chance.
pub const SETTLE_SIGMAS: f64 = 3.0;
use crate::observe::stats::CoordStats;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use record::{max_mean, Recorder, Run, SystemI};
pub use types::*;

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
    ready(run_job_with(job, None, Hooks::default(), &OneJob))
}

/// [`run_job`] that stops at the next period boundary once `cancel` is set, and then
/// returns `None` (a cancelled job is not a result; it runs again on `--resume`). A
/// continuation job reports to, checkpoints to and resumes from `hooks`.
pub fn run_job_cancellable(job: &JobInput, cancel: &AtomicBool, hooks: Hooks<'_>) -> Option<JobResult> {
    let r = ready(run_job_with(job, Some(cancel), hooks, &OneJob));
    (r.status != Status::Interrupted).then_some(r)
}

/// [`run_job`] with its steps taken by `engine` and an optional cancel flag (an
/// interrupted job comes back with status `interrupted`). On [`OneJob`] the future never
/// waits; on a lane engine it waits at every step for its batch (`sweep::lanes`).
pub async fn run_job_with<E: StepEngine<GearSystem> + ?Sized>(
    job: &JobInput,
    cancel: Option<&AtomicBool>,
    hooks: Hooks<'_>,
    engine: &E,
) -> JobResult {
    let started = Instant::now();
    let model = Model::new(&job.params);
    let sys = GearSystem::new(&model, &job.run).expect("run settings are validated before a job is built");
    let start = job.initial.unwrap_or_else(|| model.initial_state());
    // A seeded System I job continues its predecessor in System I; a seeded System II or
    // III job runs its System I from its own start (for its tables) and continues its
    // predecessor in System II or III.
    let (s, n0) = match (job.system, job.seed) {
        (System::I, Some(seed)) => (seed.state, seed.period),
        _ => (start, 0),
    };
    let mut run = Run { rk: Rk4::new(sys), s, n: n0, completed: 0, ecc: MaxEccentricity::new(&model), cancel, engine };
    let mut res = JobResult::empty(job.job_id, job.system, job.seed.map_or(start, |seed| seed.state));
    res.initial_period = job.seed.map_or(0, |seed| seed.period);
    res.direction = job.direction;
    res.level = job.level;
    let sys1 = match &job.system_i_at {
        None => system_i(job, &mut run, &mut res).await,
        Some(at) => reference_system_i(job, at, &mut run, &mut res).await,
    };
    let outcome = match sys1 {
        Ok(sys1) => {
            if let (System::II | System::III, Some(seed)) = (job.system, job.seed) {
                run.s = seed.state;
                run.n = seed.period;
            }
            match job.system {
                System::I => Ok(()),
                System::II => system_ii(job, &mut run, &sys1, &mut res).await,
                System::III => system_iii(job, &mut run, &sys1, &mut res).await,
            }
        }
        Err(e) => Err(e),
    };
    let outcome = match outcome {
        Ok(()) if job.system == System::II && job.run.settle_extend > 0 => extend_until_settled(job, &mut run, &mut res).await,
        other => other,
    };
    if let Err(stop) = outcome {
        res.status = stop.reason.into();
        res.stop_tau = Some(stop.tau);
    }
    res.final_state = run.s;
    res.periods_done = run.done();
    res.final_period = run.n;
    res.max_eccentricity = run.ecc.max();
    if res.status == Status::Ok {
        if let Some(what) = first_non_finite(&res) {
            res.status = Status::NonFinite;
            res.message = Some(format!("{what} is not finite"));
        }
    }
    motion(job, &mut res);
    let forcing = ForcingPeriod::of(&job.params);
    res.forcing_period = forcing.full;
    if job.outputs.floquet && res.status == Status::Ok && res.motion.motion == Motion::Periodic {
        floquet(&mut run, job, forcing, &mut res).await;
    }
    if let Some(c) = job.continuation.as_ref().filter(|_| job.system == System::II) {
        // the branches start from the orbit the run ended on; a cancel before they are
        // whole makes the job interrupted (it runs again on resume)
        match branch::continue_job(job, &res, c, cancel, hooks) {
            Some(b) => res.branches = b,
            None => res.status = Status::Interrupted,
        }
        if let Some(t) = c.curve.as_ref().filter(|_| res.status != Status::Interrupted) {
            match curve::curves_of(job, c, t, &res.branches, cancel, hooks) {
                Some(cv) => res.curves = cv,
                None => res.status = Status::Interrupted,
            }
        }
    }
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
    while run.done() < sp && outcome.is_ok() {
        let n = run.done();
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

/// `[system_i]`: System I at the reference point `at` (the job's parameters with the
/// reference values), from section 6's initial state there, for its tables. The
/// continued stage then starts where the reference System I ended (at the reference
/// point itself, exactly today's job), or from the job's `x0_*` start; its period count
/// goes on from System I's. The reference trajectory's eccentricity is not the job's.
async fn reference_system_i<E: StepEngine<GearSystem> + ?Sized>(
    job: &JobInput,
    at: &ReferencePoint,
    run: &mut Run<'_, E>,
    res: &mut JobResult,
) -> Result<SystemI, Stop> {
    let model = Model::new(&at.params);
    let sys = GearSystem::new(&model, &job.run).expect("run settings are validated before a job is built");
    let mut first = Run {
        rk: Rk4::new(sys),
        s: model.initial_state(),
        n: 0,
        completed: 0,
        ecc: MaxEccentricity::new(&model),
        cancel: run.cancel,
        engine: run.engine,
    };
    res.system_i_at = Some(at.label.clone());
    let reference =
        JobInput { params: at.params.clone(), initial: None, seed: None, system_i_at: None, continuation: None, ..job.clone() };
    let out = system_i(&reference, &mut first, res).await;
    run.completed += first.completed;
    run.n = first.n;
    run.s = job.initial.unwrap_or(first.s);
    out
}

/// The system a System II job integrates after its System I (section 10): the job's
/// System I from its start at period 0 (the tables are not kept), and the gear system with
/// System I's initial wear table set; with System I's largest initial wear (µm), its
/// outcome. What `continue` shoots orbits of (`orbit::GearFamily`); `[system_i]` is not
/// supported here (its reference point would have to follow the parameter or not).
pub fn system_ii_system(job: &JobInput) -> Result<(GearSystem, f64), Stop> {
    let job = JobInput {
        system: System::II,
        outputs: Outputs { tables: false, ..job.outputs },
        system_i_at: None,
        continuation: None,
        ..job.clone()
    };
    let model = Model::new(&job.params);
    let sys = GearSystem::new(&model, &job.run).expect("run settings are validated before a job is built");
    let start = job.initial.unwrap_or_else(|| model.initial_state());
    let mut run =
        Run { rk: Rk4::new(sys), s: start, n: 0, completed: 0, ecc: MaxEccentricity::new(&model), cancel: None, engine: &OneJob };
    let mut res = JobResult::empty(job.job_id, job.system, start);
    let sys1 = ready(system_i(&job, &mut run, &mut res))?;
    let mut sys = run.rk.system().clone();
    sys.set_tables(&sys1.wear_initial, &PhaseTable::default());
    Ok((sys, res.wear_initial_max_um.unwrap_or(0.0)))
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
/// the 0-1 test on Xh) and the top exponent, if computed, with the spreads it rests on;
/// an `ok` row that stays unresolved says why in its message.
fn motion(job: &JobInput, res: &mut JobResult) {
    let r = &job.run;
    let s = RegimeSettings { max_period: r.max_period as usize, motion_tol: r.motion_tol, lyapunov_tol: r.lyapunov_tol };
    let points: Vec<&[f64]> = res.poincare.iter().map(|p| &p.state[..]).collect();
    let phi: Vec<f64> = res.poincare.iter().map(|p| p.state[XH]).collect();
    let lambda = res.top_lyapunov.or_else(|| res.lyapunov_spectrum.as_ref().and_then(|v| v.first().copied()));
    let spreads = spreads(&points, s.max_period);
    let g = classify_with(&spreads, &points, &phi, lambda, res.stop_tau.is_some(), &s);
    if g.motion == Motion::Unresolved && res.status == Status::Ok && res.message.is_none() {
        res.message = Some(unresolved_reason(&g, &spreads, points.len(), lambda, &s));
    }
    res.motion = g;
    res.spreads = spreads;
    if res.status == Status::Ok {
        settle(res, &s);
    }
}

/// Judges an `ok` row's verdict on the two halves of its record: settled when both
/// halves have the whole record's motion (and period), and their λ1 differ by at most
/// [`SETTLE_SIGMAS`] standard errors of the difference; a half too short for the
/// classifier's tests (the 0-1 test needs [`MIN_POINTS_TEST01`] points) is not judged.
fn settle(res: &mut JobResult, s: &RegimeSettings) {
    let all: Vec<&[f64]> = res.poincare.iter().map(|p| &p.state[..]).collect();
    let h = all.len() / 2;
    if h < MIN_POINTS_TEST01 {
        res.settle_note = Some(format!(
            "not judged: each half of the record has {h} Poincaré points, the classifier needs {MIN_POINTS_TEST01}; record at least {} periods",
            2 * MIN_POINTS_TEST01
        ));
        return;
    }
    let lam = res.lyapunov_halves;
    let verdict = |pts: &[&[f64]], l: Option<f64>| {
        let phi: Vec<f64> = pts.iter().map(|p| p[XH]).collect();
        classify_with(&spreads(pts, s.max_period), pts, &phi, l, false, s)
    };
    let (a, b) = (verdict(&all[..h], lam.map(|l| l[0].0)), verdict(&all[all.len() - h..], lam.map(|l| l[1].0)));
    let say = |g: &crate::observe::regime::Regime| match g.motion {
        Motion::Periodic => format!("periodic {}T", g.n),
        m => m.as_str().to_string(),
    };
    let key = |g: &crate::observe::regime::Regime| (g.motion, if g.motion == Motion::Periodic { g.n } else { 0 });
    if key(&a) != key(&b) {
        res.settled = Some(false);
        res.settle_note = Some(format!("the record's halves differ: {} then {}", say(&a), say(&b)));
        return;
    }
    if let Some([(la, ea), (lb, eb)]) = lam {
        let sigma = ea.hypot(eb);
        if (la - lb).abs() > SETTLE_SIGMAS * sigma {
            res.settled = Some(false);
            res.settle_note = Some(format!(
                "λ1 of the record's halves differ: {la:.4} then {lb:.4} 1/τ (more than {SETTLE_SIGMAS} standard errors, {sigma:.1e})"
            ));
            return;
        }
    }
    res.settled = Some(true);
}

/// `[run] settle_extend`: while the record's halves disagree, records `record` further
/// periods after it (the record before becomes transient), at most `settle_extend`
/// times; `runs.extra_records` counts them. A pure function of the trajectory: the
/// rows stay bit-identical across threads, lanes and shards. The verdict is then judged
/// again, from scratch, on the last record.
async fn extend_until_settled<E: StepEngine<GearSystem> + ?Sized>(
    job: &JobInput,
    run: &mut Run<'_, E>,
    res: &mut JobResult,
) -> Result<(), Stop> {
    let mut extra = 0;
    let outcome = loop {
        motion(job, res);
        let again = res.settled == Some(false) && extra < job.run.settle_extend;
        // motion() is run again on the record that stays
        res.message = None;
        res.settled = None;
        res.settle_note = None;
        if !again {
            break Ok(());
        }
        extra += 1;
        let rec = Recorder::new(job, run.rk.system(), job.run.record as usize);
        if let Err(stop) = run.recorded(job.run.record as u64, rec, job, res).await {
            break Err(stop);
        }
    };
    res.extra_records = Some(extra);
    outcome
}

/// The multipliers of a periodic row's orbit (MODEL.md section 6): the map over the
/// orbit's period lcm(n, T̄_F) from the end of the record, when that is at most
/// `floquet_periods`; else over the backlash's exact part lcm(n, q^N_f), twice in a row,
/// the distance of the two windows' leading multipliers its error (the unbalances'
/// slow terms are what differs); else none, and the message says why. Reported per
/// n periods (see [`orbit_multipliers`]). The run continues on a copy: its final state,
/// period and reductions stay the record's.
async fn floquet<E: StepEngine<GearSystem> + ?Sized>(
    run: &mut Run<'_, E>,
    job: &JobInput,
    forcing: ForcingPeriod,
    res: &mut JobResult,
) {
    let n = res.motion.n.max(1) as u64;
    let cap = job.run.floquet_periods as u64;
    let whole = forcing.full.and_then(|f| orbit_period(n, f)).filter(|&w| w <= cap);
    let part = forcing.backlash.and_then(|b| orbit_period(n, b)).filter(|&w| w <= cap);
    let mut cols = vec![[0.0; N_STATE]; N_STATE];
    let n0 = run.n;
    match (whole, part) {
        (Some(w), _) => {
            res.floquet = orbit_window(run, n0, &run.s.clone(), w, n, &mut cols).await;
            res.floquet_window = res.floquet.is_some().then_some(w);
        }
        (None, Some(w)) => {
            let first = orbit_window(run, n0, &run.s.clone(), w, n, &mut cols).await;
            // the second window starts where the first ended: the orbit's own next lap
            let mut x = run.s;
            let mut ok = true;
            for k in n0..n0 + w {
                if run.rk.period_with(k, &mut x, &mut [], &mut (), run.engine).await.is_err() {
                    ok = false;
                    break;
                }
            }
            let second = if ok { orbit_window(run, n0 + w, &x, w, n, &mut cols).await } else { None };
            if let (Some(f), Some(g)) = (&first, &second) {
                let (a, b) = (f[0], g[0]);
                res.floquet_err = Some(modulus((a.0 - b.0, a.1 - b.1)));
            }
            res.floquet_window = first.is_some().then_some(w);
            res.floquet = first;
        }
        (None, None) => {
            let why = match (forcing.full, forcing.backlash) {
                (_, None) => "the forcing is quasi-periodic (γ is not a fraction p/q with q^N_f a usable period)".to_string(),
                (full, Some(b)) => format!(
                    "the orbit's period lcm({n}, {}) and the backlash's lcm({n}, {b}) mesh periods exceed floquet_periods = {cap}",
                    full.map_or("T̄_F".to_string(), |f| f.to_string())
                ),
            };
            if res.message.is_none() {
                res.message = Some(format!("no multipliers: {why}"));
            }
        }
    }
}

/// The multipliers of the `w`-period map from `s` at period `n0`, per `n` periods.
async fn orbit_window<E: StepEngine<GearSystem> + ?Sized>(
    run: &mut Run<'_, E>,
    n0: u64,
    s: &crate::model::State,
    w: u64,
    n: u64,
    cols: &mut [crate::model::State],
) -> Option<Vec<Multiplier>> {
    let e = scaled_monodromy_with(&mut run.rk, n0, s, w, cols, run.engine).await.ok()?;
    orbit_multipliers(cols, e, w, n)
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

/// Runs independent `jobs` on this thread in lanes of `kernel` (no batching for `None`),
/// each with its own start state; results in the order of `jobs`. A job that panics
/// is reported as `Err` with its message. For `single --lanes`, the tests and the benches.
/// (Here, not in `integrate::lanes`, which runs steps and knows nothing of jobs.)
pub fn run_jobs(jobs: &[JobInput], kernel: Option<Kernel>) -> Vec<Result<JobResult, String>> {
    let msg = |e: Box<dyn std::any::Any + Send>| panic_message(&*e);
    match kernel {
        None => jobs.iter().map(|j| std::panic::catch_unwind(|| run_job(j)).map_err(msg)).collect(),
        Some(k) if k.width() == 2 => run_lanes::<2>(jobs, k),
        Some(k) if k.width() == 4 => run_lanes::<4>(jobs, k),
        Some(k) => run_lanes::<8>(jobs, k),
    }
}

/// [`run_jobs`] in one batch of `L` lanes.
fn run_lanes<const L: usize>(jobs: &[JobInput], kernel: Kernel) -> Vec<Result<JobResult, String>> {
    let msg = |e: Box<dyn std::any::Any + Send>| panic_message(&*e);
    let out: RefCell<Vec<Option<Result<JobResult, String>>>> = RefCell::new(vec![None; jobs.len()]);
    let batch = Batch::<GearSystem, L>::default();
    let current = RefCell::new(vec![0usize; L]);
    let mut next = 0;
    let (out_ref, batch_ref, current_ref) = (&out, &batch, &current);
    drive(
        kernel,
        &batch,
        |l| {
            (next < jobs.len()).then(|| {
                let i = next;
                next += 1;
                current_ref.borrow_mut()[l] = i;
                Box::pin(async move {
                    let r = run_job_with(&jobs[i], None, Hooks::default(), &LaneEngine::new(batch_ref, l)).await;
                    out_ref.borrow_mut()[i] = Some(Ok(r));
                }) as LaneTask<'_>
            })
        },
        |l, e| {
            out.borrow_mut()[current.borrow()[l]] = Some(Err(msg(e)));
            ControlFlow::Continue(None)
        },
    );
    out.into_inner().into_iter().map(|r| r.expect("every job ran")).collect()
}
