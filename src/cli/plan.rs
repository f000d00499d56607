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
    // Calibration: time a short System I of job 0 on the path the run takes (a batch of
    // that many copies in lanes, or one job scalar) and scale by the periods of one job.
    let mut job = plan.job(0);
    let r = &s.run;
    let cal = r.sample_period.min(40);
    job.run.sample_period = cal;
    job.run.sample_average = 1;
    job.system = gearsweep::job::System::I;
    job.continuation = None;
    let copies = kernel.map_or(1, |k| k.width());
    let jobs = vec![job; copies];
    let t = std::time::Instant::now();
    let _ = run_jobs(&jobs, kernel);
    let per_period = t.elapsed().as_secs_f64() / (cal as f64 * copies as f64);
    let lyap = if s.outputs.lyapunov_spectrum > 0 {
        2.5 * s.outputs.lyapunov_spectrum as f64
    } else if s.outputs.lyapunov {
        2.5
    } else {
        1.0
    };
    let periods = r.sample_period as f64
        + match s.system {
            System::I => (lyap - 1.0) * r.record.min(r.sample_period) as f64,
            System::II => r.transient as f64 + lyap * r.record as f64,
            System::III => r.discard_rounds as f64 + lyap * (r.rounds - r.discard_rounds) as f64,
        };
    let total = per_period * periods * plan.count as f64 / threads as f64;
    let worst = s.refine.as_ref().map_or(String::new(), |_| {
        let w = per_period * periods * plan.lattice().worst_case() as f64 / threads as f64;
        format!(" for level 0, at most {} for every level", gearsweep::sweep::human_duration(w))
    });
    println!(
        "estimate  {:.1} s per job, {}{worst} on {threads} thread{} (from a {cal}-period calibration on {})",
        per_period * periods,
        gearsweep::sweep::human_duration(total),
        if threads == 1 { "" } else { "s" },
        describe(kernel)
    );
    if let Some(c) = &s.continuation {
        print_continuation(plan, c, threads);
    }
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
