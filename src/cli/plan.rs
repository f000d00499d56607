//! `gearsweep plan`: a spec's job count, axes and an estimated run time from a short calibration.

use super::*;
use gearsweep::integrate::lanes::describe;
use gearsweep::job::{run_jobs, System};

#[derive(clap::Args)]
pub struct Args {
    pub spec: PathBuf,
    #[arg(long)]
    pub threads: Option<usize>,
    /// Jobs advanced together per thread, one per SIMD lane: auto (the widest this CPU
    /// runs: 8 with AVX-512F or AVX2, else 2), 1 (scalar), 2, 4 or 8. Results do not
    /// depend on it.
    #[arg(long, default_value = "auto", value_parser = Lanes::parse)]
    pub lanes: Lanes,
    #[arg(long)]
    pub force: bool,
    /// Run under the parameter profile NAME (profiles/NAME.toml, found from the spec's
    /// directory upward; e.g. --profile paper for sweeps/profiles/paper.toml).
    #[arg(long, value_name = "NAME")]
    pub profile: Option<String>,
    /// A `[refine]` spec's levels so far (a whole run, or the merge of a level's shards as
    /// `gearsweep slurm` writes between levels): the expected cost of the levels left,
    /// from the jobs its rows plan for the next level.
    #[arg(long, value_name = "DIR")]
    pub base: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<ExitCode, UsageError> {
    let Args { spec, threads: t, lanes, force, profile, base } = args;
    let threads = threads(t)?;
    let plan = load_plan(&spec, force, profile.as_deref())?;
    let base = match base {
        None => None,
        Some(b) => match based(&plan, &b)? {
            Ok(found) => Some(found),
            Err(code) => return Ok(code),
        },
    };
    print_plan(&plan, threads, lanes, base);
    Ok(ExitCode::SUCCESS)
}

/// What `--base DIR` holds of a `[refine]` run: the jobs of its levels so far, and the
/// next level and its jobs as the stored rows plan them (`None`: every level is there).
struct Based {
    dir: PathBuf,
    counts: Vec<u64>,
    pending: Option<(u32, u64)>,
    /// the growth `Lattice::growth` reads off the next level's points
    growth: Option<f64>,
}

/// `--base DIR` checked as every reader of a results directory checks it, of this spec,
/// a whole run or a merge: `Err(code)` after the refusal is printed (a damaged base).
fn based(plan: &Plan, dir: &Path) -> Result<Result<Based, ExitCode>, UsageError> {
    if plan.spec.refine.is_none() {
        return Err(UsageError("--base: the spec has no [refine] table; --base estimates the refinement levels left".into()));
    }
    // checked once, as every reader checks a results directory (a manifest required)
    let c = match trusted_check(dir)? {
        Err(code) => return Ok(Err(code)),
        Ok(Some(c)) => c,
        Ok(None) => {
            gearsweep::sweep::check::completed_manifest(dir).map_err(UsageError)?;
            return Err(UsageError(format!("--base {}: its manifest.json appeared while it was read", dir.display())));
        }
    };
    let m = &c.manifest;
    if m.spec_hash != plan.spec.hash {
        return Err(UsageError(format!(
            "--base {}: results of another spec (hash {}…), not of {} ({})",
            dir.display(),
            &m.spec_hash[..12.min(m.spec_hash.len())],
            plan.spec.name,
            gearsweep::store::manifest::short(&plan.spec.hash)
        )));
    }
    if m.shard.is_some() {
        return Err(UsageError(format!(
            "--base {}: holds one shard; --base needs a whole run or the merge of a level's shards (gearsweep merge)",
            dir.display()
        )));
    }
    let growth = match c.pending {
        None => None,
        Some((k, _)) => {
            let r = plan.spec.refine.as_ref().expect("checked above");
            let runs = gearsweep::store::dir::ResultsDir::new(dir).runs();
            let rows = gearsweep::sweep::refine::read_table(&runs, &r.on)
                .map_err(|e| UsageError(format!("--base {}: {e}", dir.display())))?;
            let plan0 = plan.with_levels(Vec::new());
            let d = gearsweep::sweep::refine::derive(&plan0, &rows, k).map_err(UsageError)?;
            d.levels.get(k as usize - 1).and_then(|l| plan.lattice().growth(k, &l.points))
        }
    };
    Ok(Ok(Based { dir: dir.to_path_buf(), counts: m.levels.clone().unwrap_or_default(), pending: c.pending, growth }))
}

/// The expected cost of the levels a base leaves, at `per_job` s a job on `threads`
/// threads. The next level's jobs are exact (the rows plan them); each level after it
/// grows by the larger of two models, never by more than a level can add: bands of
/// changes (`Lattice::growth` of the flagged intervals or cells that planned the next
/// level) and changes first seen at a finer spacing (each flagged unit's other halves
/// flagged at the base's rate f, level 1's jobs over the most it could add).
fn print_expected(plan: &Plan, b: &Based, per_job: f64, threads: usize) {
    let r = plan.spec.refine.as_ref().expect("--base is refused without [refine]");
    let done: u64 = b.counts.iter().sum();
    let h = gearsweep::sweep::human_duration;
    let Some((k, n)) = b.pending else {
        println!("expected  nothing left: {} holds every level, {:?} jobs ({done} in all)", b.dir.display(), b.counts);
        return;
    };
    let lat = plan.lattice();
    let floor = if r.dims == 1 { 1.0 } else { 2.0 };
    // the base rate: level 1's jobs over the most it could add
    let n1 = if k == 1 { n } else { b.counts[1] };
    let f = n1 as f64 / lat.level_worst(1).max(1) as f64;
    let bands = b.growth.unwrap_or(floor);
    let growth = bands.max(floor * (1.0 + f));
    let levels = lat.expected_levels(k, n, r.levels, growth);
    let left: f64 = levels.iter().sum();
    // a level's jobs run side by side, on at most as many threads as it has jobs
    let seconds: f64 = levels.iter().map(|&m| per_job * m / (threads as f64).min(m.ceil().max(1.0))).sum();
    let after = if k < r.levels {
        let later: Vec<String> = levels[1..].iter().map(|m| format!("{m:.0}")).collect();
        let unit = if r.dims == 1 { "interval" } else { "cell" };
        format!(
            "; levels {} … {} about {} (each the one before times {growth:.3}, the larger of {bands:.3}, the mean over level {k}'s flagged {unit}s of max({floor}, its flagged neighbours), and {floor} × (1 + f), f = {f:.3} = {n1} of the {} level 1 could add)",
            k + 1,
            r.levels,
            later.join(", "),
            lat.level_worst(1)
        )
    } else {
        String::new()
    };
    println!(
        "expected  {left:.0} jobs more, {} on {threads} thread{} ({} holds levels 0 … {}, {done} jobs; level {k}: {n} jobs, planned from its rows{after})",
        h(seconds),
        if threads == 1 { "" } else { "s" },
        b.dir.display(),
        k - 1
    );
}

fn print_plan(plan: &Plan, threads: usize, lanes: Lanes, base: Option<Based>) {
    let s = &plan.spec;
    println!("spec      {} (system {}, hash {})", s.name, s.system.as_str(), gearsweep::store::manifest::short(&s.hash));
    if let Some(p) = &s.profile {
        println!("profile   {} ({}; [params] and [grid] override it)", p.name, p.summary());
    }
    println!("jobs      {}{}", plan.count, if s.refine.is_some() { " at level 0 (the grid)" } else { "" });
    if let Some(r) = &s.refine {
        let lat = plan.lattice();
        let on: Vec<String> =
            r.on.iter()
                .map(|o| match o {
                    gearsweep::spec::OnRule::Column(c) => c.clone(),
                    gearsweep::spec::OnRule::Above { column, above } => format!("{column} > {above}"),
                })
                .collect();
        let finest: Vec<String> = (0..r.dims)
            .map(|a| {
                let v = &s.axes[a].columns[0].1;
                format!("{} {}", s.axes[a].label, gearsweep::spec::tidy((v[1] - v[0]).abs() / lat.scale as f64))
            })
            .collect();
        println!(
            "refine    {} levels on {}: at most {} jobs (every {} halved {} times, to {})",
            r.levels,
            on.join(", "),
            lat.worst_case(),
            if r.dims == 1 { "interval" } else { "cell" },
            r.levels,
            finest.join(" × ")
        );
    }
    if s.seed_from_previous {
        let both = if s.both_directions { ", each way (direction = \"both\")" } else { "" };
        println!("chains    {} along the first axis{both}", plan.chain_count());
    }
    for a in &s.axes {
        let v = &a.columns[0].1;
        let h = gearsweep::sweep::human_number;
        println!("axis      {:<12} {} values, {} … {}", a.label, v.len(), h(v[0]), h(v[v.len() - 1]));
    }
    let units = plan.chain_count();
    let kernel = lanes.kernel_for(units, threads);
    let narrowed = if kernel != lanes.kernel() {
        format!(
            "; this run {}, for {units} {} on {threads} thread{}",
            describe(kernel),
            if s.seed_from_previous { "chains" } else { "jobs" },
            if threads == 1 { "" } else { "s" }
        )
    } else {
        String::new()
    };
    println!("lanes     {} jobs at once per thread{narrowed}", lanes.describe());
    let Calibration { cal, plain_s, recorded_s } = calibrate(plan, kernel);
    let (plain, recorded) = job_periods(plan);
    let per_job = plain_s * plain as f64 + recorded_s * recorded as f64;
    let busy = threads_used(plan, threads) as f64;
    let total = per_job * plan.count as f64 / busy;
    let worst = s.refine.as_ref().map_or(String::new(), |_| {
        let w = per_job * plan.lattice().worst_case() as f64 / threads as f64;
        format!(" for level 0, at most {} for every level", gearsweep::sweep::human_duration(w))
    });
    let used = if (busy as usize) < threads { format!(" ({} used: one per chain)", busy as usize) } else { String::new() };
    println!(
        "estimate  {:.2} s per job, {}{worst} on {threads} thread{}{used} (from the best of {PROBES} calibrations of {cal} periods on {}: {:.1} µs a period, {:.1} recorded)",
        per_job,
        gearsweep::sweep::human_duration(total),
        if threads == 1 { "" } else { "s" },
        describe(kernel),
        plain_s * 1e6,
        recorded_s * 1e6
    );
    if let Some(b) = &base {
        print_expected(plan, b, per_job, threads);
    }
    if let Some(c) = &s.continuation {
        print_continuation(plan, c, threads);
    }
}

/// A job's plain and recorded periods (System III: rounds), as the calibration prices them.
fn job_periods(plan: &Plan) -> (u32, u32) {
    let r = &plan.spec.run;
    match plan.spec.system {
        System::I => {
            let rec = r.record.min(r.sample_period);
            (r.sample_period - rec, rec)
        }
        System::II => (r.sample_period + r.transient, r.record),
        System::III => (r.sample_period + r.discard_rounds, r.rounds - r.discard_rounds),
    }
}

/// The threads a run of `plan` can keep busy: one per chain (a chain's jobs run in order).
fn threads_used(plan: &Plan, threads: usize) -> usize {
    threads.min(plan.chain_count().max(1) as usize)
}

/// `plan`'s calibration for `run` to store beside its wall time (issue 40), when it is
/// worth it: not for a `[continue]` spec (its branches are not priced by periods), and
/// only where the probe's job-periods are at most 1 % of level 0's (a small test run
/// would otherwise spend more on the probe than on its jobs).
pub fn calibrated(plan: &Plan, lanes: Lanes, threads: usize) -> Option<gearsweep::sweep::execute::Calibrated> {
    if plan.spec.continuation.is_some() {
        return None;
    }
    let kernel = lanes.kernel_for(plan.chain_count(), threads);
    let (plain, recorded) = job_periods(plan);
    let cal = plan.spec.run.sample_period.min(80) as u64;
    let probe = 2 * PROBES as u64 * cal * kernel.map_or(1, |k| k.width()) as u64;
    if (plain as u64 + recorded as u64).saturating_mul(plan.count) < 100 * probe {
        return None;
    }
    let c = calibrate(plan, kernel);
    Some(gearsweep::sweep::execute::Calibrated {
        per_job_s: c.plain_s * plain as f64 + c.recorded_s * recorded as f64,
        threads_used: threads_used(plan, threads),
        how: format!(
            "the best of {PROBES} probes of {} plain and {} recorded periods of job 0 on {}: {:.1} µs a period, {:.1} recorded",
            c.cal,
            c.cal,
            describe(kernel),
            c.plain_s * 1e6,
            c.recorded_s * 1e6
        ),
    })
}

/// What `plan`'s calibration measured: the probe's length (periods) and the cost of a
/// plain and of a recorded period (s, per job; a job's set-up is in them).
struct Calibration {
    cal: u32,
    plain_s: f64,
    recorded_s: f64,
}

/// How many times the calibration runs; the estimate takes the fastest.
const PROBES: usize = 3;

/// The calibration of `plan`'s estimate on `kernel` (the path the run takes).
fn calibrate(plan: &Plan, kernel: Option<gearsweep::integrate::lanes::Kernel>) -> Calibration {
    // Calibration (issue 40): time short System I runs of job 0 on the path the run takes
    // (a batch of that many copies in lanes, or one job scalar), each the best of PROBES
    // runs so the figure does not swing with what else the machine did during one (a
    // single run swung 1.1-5.4 s a job between calls): plain periods, and recorded periods
    // with the spec's own outputs (the Lyapunov tangents cost most). A job's set-up is
    // counted in its periods: the difference of a 40- and an 80-period probe put it at
    // 0-5 ms here, and under load that difference was noise (0 µs a period).
    // Before issue 40 one 40-period probe that was all recorded (System I records its last
    // `record` periods) stood for every period: 3x the quickstart's run time.
    let mut job = plan.job(0);
    let cal = plan.spec.run.sample_period.min(80);
    job.run.sample_average = 1;
    job.system = gearsweep::job::System::I;
    job.continuation = None;
    let copies = kernel.map_or(1, |k| k.width());
    let probe = |periods: u32, recorded: bool| {
        let mut j = job.clone();
        j.run.sample_period = periods;
        if recorded {
            j.run.record = periods;
        } else {
            j.run.record = 1;
            j.outputs = gearsweep::job::Outputs { lyapunov: false, lyapunov_spectrum: 0, spectrum: false, ..j.outputs };
        }
        let jobs = vec![j; copies];
        (0..PROBES)
            .map(|_| {
                let t = std::time::Instant::now();
                let _ = run_jobs(&jobs, kernel);
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
            / copies as f64
    };
    let plain_s = probe(cal, false) / cal as f64;
    Calibration { cal, plain_s, recorded_s: (probe(cal, true) / cal as f64).max(plain_s) }
}

/// `plan`'s lines for a `[continue]` spec: its branches, one Newton iteration measured
/// here and the budget from it, and its curves.
fn print_continuation(plan: &Plan, c: &gearsweep::spec::ContinueSpec, threads: usize) {
    let branches = (0..plan.count).filter(|&id| plan.continuation(id).is_some()).count();
    let (m, max) = (c.job.segments, c.job.settings.max_points);
    println!(
        "continue  {branches} branches in {} over [{}, {}], up to {max} points each, segments = {m}",
        c.job.parameter, c.job.settings.p_min, c.job.settings.p_max
    );
    let first = (0..plan.count).find(|&id| plan.continuation(id).is_some());
    match first.map(|id| gearsweep::job::branch::iteration_cost(&plan.job(id), &c.job, 16)) {
        Some(Ok(cost)) => {
            let it = cost.iteration_s(m, threads);
            // a regular point took 3.5 corrector iterations on the gear's stable 2T
            // branch and 8-12 where it crawls; each located special point about 10 more
            let (lo, hi) = (3.5 * it, 10.0 * it);
            println!(
                "          a Newton iteration ≈ {it:.2} s here (System I {:.2} s at p and at p + δ, the {}-period map's tangents {:.2} s on {} thread{}), a point ≈ {lo:.0}–{hi:.0} s (3.5–10 iterations), so up to {}–{} per branch of {max} points and {} for all on {threads} thread{} (a branch may end sooner; each located special point costs about 10 iterations more)",
                cost.system_i_s,
                cost.periods,
                cost.periods as f64 * cost.tangent_period_s / m.min(threads as u64).max(1) as f64,
                m.min(threads as u64),
                if m.min(threads as u64) == 1 { "" } else { "s" },
                gearsweep::sweep::human_duration(lo * max as f64),
                gearsweep::sweep::human_duration(hi * max as f64),
                gearsweep::sweep::human_duration(hi * max as f64 * branches as f64),
                if threads == 1 { "" } else { "s" },
            );
        }
        Some(Err(e)) => println!("          no estimate of a Newton iteration: {e}"),
        None => {}
    }
    if let Some(t) = &c.job.curve {
        let kinds: Vec<&str> = t.kinds.iter().map(|k| k.as_str()).collect();
        println!(
            "curves    each located {} followed in {} towards {} and {} (steps {} … {}); not in the estimate: a curve point is one slice of its branch, {} before the point, with the point located again (on the gear 60 s to 18 min of the iterations above each, more where a slice misses and the step halves: docs/REPRODUCTION.md)",
            kinds.join(" and "),
            t.parameter,
            t.range.0,
            t.range.1,
            t.dp_min,
            t.dp,
            t.margin
        );
    }
}
