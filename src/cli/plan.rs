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
}

pub fn run(args: Args) -> Result<ExitCode, UsageError> {
    let Args { spec, threads: t, lanes, force, profile } = args;
    let threads = threads(t)?;
    let plan = load_plan(&spec, force, profile.as_deref())?;
    print_plan(&plan, threads, lanes);
    Ok(ExitCode::SUCCESS)
}

fn print_plan(plan: &Plan, threads: usize, lanes: Lanes) {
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
    let r = &s.run;
    let Calibration { cal, plain_s, recorded_s, fixed } = calibrate(plan, kernel);
    let (plain, recorded) = match s.system {
        System::I => {
            let rec = r.record.min(r.sample_period);
            (r.sample_period - rec, rec)
        }
        System::II => (r.sample_period + r.transient, r.record),
        System::III => (r.sample_period + r.discard_rounds, r.rounds - r.discard_rounds),
    };
    let per_job = fixed + plain_s * plain as f64 + recorded_s * recorded as f64;
    // the threads the run can use: one per chain (a chain's jobs run in order)
    let busy = threads.min(units.max(1) as usize) as f64;
    let total = per_job * plan.count as f64 / busy;
    let worst = s.refine.as_ref().map_or(String::new(), |_| {
        let w = per_job * plan.lattice().worst_case() as f64 / threads as f64;
        format!(" for level 0, at most {} for every level", gearsweep::sweep::human_duration(w))
    });
    let used = if (busy as usize) < threads { format!(" ({} used: one per chain)", busy as usize) } else { String::new() };
    println!(
        "estimate  {:.2} s per job, {}{worst} on {threads} thread{}{used} (from the best of {PROBES} calibrations of {cal} and {} periods on {}: {:.1} µs a period, {:.1} recorded, {:.0} ms a job besides)",
        per_job,
        gearsweep::sweep::human_duration(total),
        if threads == 1 { "" } else { "s" },
        2 * cal,
        describe(kernel),
        plain_s * 1e6,
        recorded_s * 1e6,
        fixed * 1e3
    );
    if let Some(c) = &s.continuation {
        print_continuation(plan, c, threads);
    }
}

/// What `plan`'s calibration measured: the probe's length (periods), the cost of a plain
/// and of a recorded period and a job's fixed cost (s, per job).
struct Calibration {
    cal: u32,
    plain_s: f64,
    recorded_s: f64,
    fixed: f64,
}

/// How many times the calibration runs; the estimate takes the fastest.
const PROBES: usize = 3;

/// The calibration of `plan`'s estimate on `kernel` (the path the run takes).
fn calibrate(plan: &Plan, kernel: Option<gearsweep::integrate::lanes::Kernel>) -> Calibration {
    // Calibration (issue 40): time short System I runs of job 0 on the path the run takes
    // (a batch of that many copies in lanes, or one job scalar), each the best of PROBES
    // runs so the figure does not swing with what else the machine did during one (a
    // single run swung 1.1-5.4 s a job between calls): plain periods at two lengths, whose
    // difference is a period's cost and the rest of the shorter the job's fixed cost, and
    // recorded periods with the spec's own outputs (the Lyapunov tangents cost most).
    // Before issue 40 one 40-period probe that was all recorded (System I records its last
    // `record` periods) stood for every period: 3x the quickstart's run time.
    let mut job = plan.job(0);
    let cal = plan.spec.run.sample_period.min(40);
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
    let (short, long, rec) = (probe(cal, false), probe(2 * cal, false), probe(2 * cal, true));
    let plain_s = ((long - short) / cal as f64).max(0.0);
    let fixed = (short - plain_s * cal as f64).max(0.0);
    Calibration { cal, plain_s, recorded_s: ((rec - fixed) / (2 * cal) as f64).max(plain_s), fixed }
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
