//! `gearsweep run`: run or resume a sweep spec, with progress on stderr and the command that draws its main figure.

use super::*;
use gearsweep::job::System;
use gearsweep::sweep::execute::{run_sweep, LevelRun, RunOptions};
use gearsweep::sweep::test_hooks;

#[derive(clap::Args)]
pub struct Args {
    pub spec: PathBuf,
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Continue an interrupted run of the same spec, skipping finished jobs.
    #[arg(long)]
    pub resume: bool,
    /// Run only jobs with job_id % N == K.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// With --shard and --base: run refinement level K's share ([refine] specs).
    #[arg(long, value_name = "K", requires = "base", requires = "shard")]
    pub level: Option<u32>,
    /// The merge of levels 0 … K−1 that --level K is planned from.
    #[arg(long, value_name = "DIR", requires = "level")]
    pub base: Option<PathBuf>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
    /// Jobs advanced together per thread, one per SIMD lane: auto (the widest this CPU
    /// runs: 8 with AVX-512F or AVX2, else 2), 1 (scalar), 2, 4 or 8. Results do not
    /// depend on it.
    #[arg(long, default_value = "auto", value_parser = Lanes::parse)]
    pub lanes: Lanes,
    /// Allow more than 10^7 jobs; replace another run in --out.
    #[arg(long)]
    pub force: bool,
    /// Run under the parameter profile NAME (profiles/NAME.toml, found from the spec's
    /// directory upward; e.g. --profile paper for sweeps/profiles/paper.toml).
    #[arg(long, value_name = "NAME")]
    pub profile: Option<String>,
}

pub fn run(args: Args) -> Result<ExitCode, UsageError> {
    let Args { spec, out, threads: t, resume, shard, level, base, quiet, lanes, force, profile } = args;
    let shard_pair = shard.as_deref().map(parse_shard).transpose()?;
    let shard_text = shard_pair.map(|(k, n)| format!("{k}/{n}"));
    if let Some((k, _)) = shard_pair.filter(|&(k, _)| test_hooks::fails_shard(k)) {
        eprintln!("error: shard {k} fails on purpose ({}={k})", test_hooks::FAIL_SHARD_ENV);
        return Ok(ExitCode::from(1));
    }
    let threads = threads(t)?;
    let mut plan = load_plan(&spec, force, profile.as_deref())?;
    let mut level_run = None;
    if let (Some(k), Some(base)) = (level, &base) {
        let signals = gearsweep::signals::Signals::register();
        match gearsweep::sweep::base::plan_level(&plan, base, k, false, &|| signals.raised()) {
            Ok((p, sha)) => {
                plan = p;
                level_run = Some(LevelRun { level: k, base: sha });
            }
            Err(e) => return run_error(e),
        }
    }
    let out = out.unwrap_or_else(|| PathBuf::from("results").join(&plan.spec.name));
    // plan's calibration, stored beside the wall time (not for a run found complete)
    let complete = !force && gearsweep::store::dir::ResultsDir::new(&out).manifest().exists();
    let calibrated = if complete { None } else { super::plan::calibrated(&plan, lanes, threads) };
    let opts = RunOptions { out: out.clone(), threads, resume, force, shard: shard_pair, lanes, level: level_run, calibrated };
    let mut hint = resume_command(&spec, &out, shard_text.as_deref(), t.map(|_| threads), profile.as_deref(), lanes);
    if let (Some(k), Some(b)) = (level, &base) {
        hint = hint.replace(" --resume", &format!(" --level {k} --base {} --resume", sh(&b.display().to_string())));
    }
    match run_sweep(&plan, &opts, &CliReport::new(quiet)) {
        Ok(s) => {
            let counts: Vec<String> = s.counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
            let what = if s.ran == 0 && s.skipped == s.total && s.total > 0 {
                " (already complete: nothing to run; --force starts over)".to_string()
            } else {
                String::new()
            };
            println!(
                "{}: {} jobs ({} run, {} resumed) in {:.1} s on {threads} thread{}; {}{what}",
                out.display(),
                s.total,
                s.ran,
                s.skipped,
                s.wall_s,
                if threads == 1 { "" } else { "s" },
                counts.join(", ")
            );
            if let Some(e) = s.estimate_s {
                println!(
                    "estimate  {} for these {} jobs (gearsweep plan's calibration at the start); took {:.2}× that",
                    gearsweep::sweep::human_duration(e),
                    s.ran,
                    s.wall_s / e
                );
            }
            if s.step_warnings > 0 {
                println!("warning: {} jobs have max h·rho(J) > 2.5; raise steps_per_period", s.step_warnings);
            }
            if shard_pair.is_none() && s.total > 0 {
                println!("draw it: {}", main_figure(&plan, &out));
            }
            Ok(ExitCode::SUCCESS)
        }
        Err(e @ RunError::Interrupted { .. }) => {
            let r = run_error(e);
            eprintln!("resume with: {hint}");
            r
        }
        Err(e @ RunError::Store(_)) => {
            let r = run_error(e);
            eprintln!(
                "finished parts are kept in {}; once the cause is fixed (e.g. free disk space), resume with: {hint}",
                gearsweep::store::dir::ResultsDir::new(&out).parts().display()
            );
            r
        }
        Err(e) => run_error(e),
    }
}

fn parse_shard(s: &str) -> Result<(u64, u64), UsageError> {
    let bad = || UsageError(format!("--shard {s:?}: expected K/N with 0 <= K < N, e.g. --shard 0/4"));
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n): (u64, u64) = (k.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if n == 0 || k >= n {
        return Err(bad());
    }
    Ok((k, n))
}

/// The command that continues this run: the same spec, --out, --shard, --threads and --lanes.
fn resume_command(
    spec: &Path,
    out: &Path,
    shard: Option<&str>,
    threads: Option<usize>,
    profile: Option<&str>,
    lanes: Lanes,
) -> String {
    let mut c = format!("gearsweep run {} --out {}", sh(&spec.display().to_string()), sh(&out.display().to_string()));
    if let Some(p) = profile {
        c += &format!(" --profile {}", sh(p));
    }
    if let Some(s) = shard {
        c += &format!(" --shard {s}");
    }
    if let Some(t) = threads {
        c += &format!(" --threads {t}");
    }
    if let Lanes::Fixed(w) = lanes {
        c += &format!(" --lanes {w}");
    }
    c + " --resume"
}

/// The `gearsweep plot` command that draws the main figure of a spec's results: the
/// bifurcation diagram over the first axis when Poincaré points are kept, the section
/// itself for a single point; without them the state map over the first two axes that
/// vary, else the RMS of Xh (System I: the mean force) over the axis.
fn main_figure(plan: &Plan, out: &Path) -> String {
    let s = &plan.spec;
    let dir = sh(&out.display().to_string());
    let varying: Vec<&str> = s.axes.iter().filter(|a| a.len() > 1).map(|a| a.label.as_str()).collect();
    let y = if s.system == System::I { "mean_force_N" } else { "rms_xh" };
    let initial: Vec<&str> = s
        .axes
        .iter()
        .filter(|a| a.len() > 1 && a.columns.iter().any(|(n, _)| gearsweep::spec::initial_index(n).is_some()))
        .map(|a| a.label.as_str())
        .collect();
    if initial.len() >= 2 {
        let others: Vec<String> = varying
            .iter()
            .filter(|v| !initial.contains(v))
            .map(|v| {
                let a = s.axes.iter().find(|a| a.label == **v).expect("a varying axis");
                format!(" --select {v}={}", a.columns[0].1[0])
            })
            .collect();
        return format!(
            "gearsweep plot {dir} --kind map --x {} --y {} --color attractor{}",
            initial[0],
            initial[1],
            others.concat()
        );
    }
    if varying.len() >= 2 && !s.outputs.poincare {
        return format!("gearsweep plot {dir} --kind map --x {} --y {}", varying[0], varying[1]);
    }
    match (s.outputs.poincare, varying.is_empty()) {
        (true, false) => format!("gearsweep plot {dir} --kind bifurcation"),
        (true, true) => format!("gearsweep plot {dir} --kind poincare"),
        (false, false) => format!("gearsweep plot {dir} --kind lines --y {y}"),
        (false, true) => format!("gearsweep plot {dir} --kind table --y {y}"),
    }
}

/// Progress on stderr: a bar on a terminal, a line every 5 s otherwise, nothing with
/// `--quiet`; notes always.
struct CliReport {
    quiet: bool,
    bar: std::cell::RefCell<Option<indicatif::ProgressBar>>,
    total: std::cell::Cell<u64>,
    last: std::cell::Cell<std::time::Instant>,
}

impl CliReport {
    fn new(quiet: bool) -> Self {
        CliReport {
            quiet,
            bar: std::cell::RefCell::new(None),
            total: std::cell::Cell::new(0),
            last: std::cell::Cell::new(std::time::Instant::now()),
        }
    }
}

impl gearsweep::sweep::Report for CliReport {
    fn start(&self, total: u64) {
        use std::io::IsTerminal;
        self.total.set(total);
        if !self.quiet && std::io::stderr().is_terminal() {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} jobs {per_sec} {prefix}{msg}")
                    .expect("valid template")
                    .progress_chars("=> "),
            );
            *self.bar.borrow_mut() = Some(b);
        }
    }
    fn job_done(&self, ran: u64, non_ok: u64, started: std::time::Instant) {
        if let Some(b) = self.bar.borrow().as_ref() {
            b.set_position(ran);
            // no estimate before a job has finished (indicatif would say "ETA 0s")
            if ran > 0 {
                let rate = ran as f64 / started.elapsed().as_secs_f64().max(1e-9);
                let left = self.total.get().saturating_sub(ran) as f64 / rate;
                b.set_prefix(format!("ETA {} ", gearsweep::sweep::human_duration(left)));
            }
            b.set_message(format!("non-ok {non_ok}"));
            return;
        }
        if !self.quiet && ran > 0 && self.last.get().elapsed() >= std::time::Duration::from_secs(5) {
            let rate = ran as f64 / started.elapsed().as_secs_f64();
            let total = self.total.get();
            let eta = if rate > 0.0 { total.saturating_sub(ran) as f64 / rate } else { f64::NAN };
            eprintln!("progress: {ran}/{total} jobs, {rate:.2} jobs/s, ETA {eta:.0} s, non-ok {non_ok}");
            self.last.set(std::time::Instant::now());
        }
    }
    fn level(&self, level: u32, levels: u32, jobs: u64) {
        if !self.quiet {
            eprintln!("level {level} of {levels}: {jobs} jobs{}", if level == 0 { " (the grid)" } else { "" });
        }
    }
    fn finish(&self) {
        if let Some(b) = self.bar.borrow_mut().take() {
            b.finish_and_clear();
        }
    }
    fn note(&self, message: &str) {
        eprintln!("note: {message}");
    }
    fn progress(&self, line: &str) {
        match self.bar.borrow().as_ref() {
            Some(b) => b.println(line),
            None if !self.quiet => eprintln!("{line}"),
            None => {}
        }
    }
}
