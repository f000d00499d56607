//! The `gearsweep` command line: parsing only; the work is in the library.

use clap::{Parser, Subcommand};
use gearsweep::integrate::lanes::{run_jobs, Lanes};
use gearsweep::job::{run_job, JobInput, Outputs, System};
use gearsweep::model::params::apply_override;
use gearsweep::model::{Params, RunSettings, XH};
use gearsweep::sweep::execute::{run_sweep, RunError, RunOptions};
use gearsweep::sweep::merge::merge;
use gearsweep::sweep::plan::Plan;
use gearsweep::sweep::spec::Spec;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

// Output never panics: a closed pipe (`gearsweep inspect DIR | head`) or a closed
// terminal ends the printing, not the process with a panic. These shadow std's macros
// in this file.
macro_rules! println {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}
macro_rules! print {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($t)*);
    }};
}
macro_rules! eprintln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}

#[derive(Parser)]
#[command(name = "gearsweep", version, about = "Parameter sweeps and bifurcation studies of a nonlinear gear-bearing system")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one job on the built-in defaults (MODEL.md section 12) and print a summary.
    Single {
        /// Pipeline: I (System I only), II or III (System I, then II or III).
        #[arg(long, default_value = "I", value_parser = ["I", "II", "III"])]
        system: String,
        /// Override a parameter or run setting, e.g. --set Omega=2.5 (repeatable).
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Skip the top Lyapunov exponent.
        #[arg(long)]
        no_lyapunov: bool,
        /// Also compute the first K Lyapunov exponents (K ≤ 18).
        #[arg(long, value_name = "K", default_value_t = 0)]
        lyapunov_spectrum: u32,
        /// List every name --set accepts, with its default, and exit.
        #[arg(long)]
        list: bool,
        /// Jobs advanced together per thread, one per SIMD lane: auto (the widest this CPU
        /// runs: 8 with AVX-512F, 4 with AVX2, else 2), 1 (scalar), 2, 4 or 8. Results do not
        /// depend on it.
        #[arg(long, default_value = "auto", value_parser = Lanes::parse)]
        lanes: Lanes,
        /// Start from the parameter profile NAME (profiles/NAME.toml or
        /// sweeps/profiles/NAME.toml, found from the current directory upward); --set overrides it.
        #[arg(long, value_name = "NAME")]
        profile: Option<String>,
    },
    /// Run (or resume) a sweep spec into results/<name>/ or --out.
    Run {
        spec: PathBuf,
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Continue an interrupted run of the same spec, skipping finished jobs.
        #[arg(long)]
        resume: bool,
        /// Run only jobs with job_id % N == K.
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
        /// Jobs advanced together per thread, one per SIMD lane: auto (the widest this CPU
        /// runs: 8 with AVX-512F, 4 with AVX2, else 2), 1 (scalar), 2, 4 or 8. Results do not
        /// depend on it.
        #[arg(long, default_value = "auto", value_parser = Lanes::parse)]
        lanes: Lanes,
        /// Allow more than 10^7 jobs; replace another run in --out.
        #[arg(long)]
        force: bool,
        /// Run under the parameter profile NAME (profiles/NAME.toml, found from the spec's
        /// directory upward; e.g. --profile paper for sweeps/profiles/paper.toml).
        #[arg(long, value_name = "NAME")]
        profile: Option<String>,
    },
    /// Show a spec's job count, axes and an estimated run time.
    Plan {
        spec: PathBuf,
        #[arg(long)]
        threads: Option<usize>,
        /// Jobs advanced together per thread, one per SIMD lane: auto (the widest this CPU
        /// runs: 8 with AVX-512F, 4 with AVX2, else 2), 1 (scalar), 2, 4 or 8. Results do not
        /// depend on it.
        #[arg(long, default_value = "auto", value_parser = Lanes::parse)]
        lanes: Lanes,
        #[arg(long)]
        force: bool,
        /// Run under the parameter profile NAME (profiles/NAME.toml, found from the spec's
        /// directory upward; e.g. --profile paper for sweeps/profiles/paper.toml).
        #[arg(long, value_name = "NAME")]
        profile: Option<String>,
    },
    /// Write (and with --submit, submit) a Slurm job array of N shards plus a merge job.
    Slurm {
        spec: PathBuf,
        /// Number of array tasks (shards).
        #[arg(long)]
        shards: u64,
        #[arg(long)]
        partition: Option<String>,
        /// Time limit per task, [D-]HH:MM:SS.
        #[arg(long)]
        time: Option<String>,
        #[arg(long, default_value_t = 1)]
        cpus_per_task: u32,
        /// Memory per task, e.g. 2G.
        #[arg(long)]
        mem: Option<String>,
        #[arg(long)]
        out: Option<PathBuf>,
        /// Submit with sbatch (the array, then the merge with afterok).
        #[arg(long)]
        submit: bool,
        /// Allow more than 10^7 jobs (passed on to each task's run).
        #[arg(long)]
        force: bool,
        /// Run under the parameter profile NAME (profiles/NAME.toml, found from the spec's
        /// directory upward; e.g. --profile paper for sweeps/profiles/paper.toml).
        #[arg(long, value_name = "NAME")]
        profile: Option<String>,
    },
    /// Status counts and ranges of the main columns of a results directory.
    Inspect { dir: PathBuf },
    /// List the columns of every table the engine writes (name, type, unit, meaning), as Markdown.
    Columns,
    /// Draw a figure (PNG or SVG) or a Markdown table from a results directory.
    Plot(gearsweep::plot::PlotArgs),
    /// Check a results directory (or an archive of one): every table file against the
    /// manifest's SHA-256, then a sample of jobs re-run from the spec stored in it and
    /// every column compared with the stored rows bit for bit (all but elapsed_s).
    /// Exit 0 when all match, 1 with the first differences.
    ///
    /// The sample is reproducible from --seed: the first and the last job, every job
    /// whose status is not ok, and jobs drawn at random up to --jobs (default: 3 per
    /// minute of the recorded wall time, at least 8). With seed_from_previous, a sampled
    /// job is re-run from the start of its chain, so a job deep in a chain costs its
    /// chain prefix; the estimate printed before the re-run counts it.
    Verify {
        /// a results directory, or a .tar.zst archive made by `gearsweep archive`
        target: PathBuf,
        /// re-run about N jobs (the first, the last and the jobs not ok always)
        #[arg(long, value_name = "N", conflicts_with = "all")]
        jobs: Option<u64>,
        /// re-run every job
        #[arg(long)]
        all: bool,
        /// seed of the sample
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// worker threads (default: all cores)
        #[arg(long)]
        threads: Option<usize>,
        /// compare floats within this relative difference, reporting the largest per
        /// column, instead of bit for bit (for tables of another engine version)
        #[arg(long, value_name = "REL")]
        tolerance: Option<f64>,
    },
    /// Write one .tar.zst file of a completed results directory: the manifest, every
    /// table, spec.toml, the figures under plots/ and a generated PROVENANCE.md.
    Archive {
        dir: PathBuf,
        /// the archive to write, e.g. study.tar.zst
        #[arg(long)]
        out: PathBuf,
        /// replace --out if it exists
        #[arg(long)]
        force: bool,
    },
    /// Merge completed results directories (shards) of one spec.
    Merge {
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
        /// Replace what --out holds (another spec's results, an unfinished run).
        #[arg(long)]
        force: bool,
    },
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

/// The worker count: all cores by default; more than the cores are capped with a
/// warning (extra threads only share the cores, and spawning 10^5 of them takes minutes).
fn threads(t: Option<usize>) -> Result<usize, UsageError> {
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    match t {
        Some(0) => Err(UsageError("--threads 0: need at least 1 thread".into())),
        Some(n) if n > cores => {
            eprintln!("warning: --threads {n}: this machine gives this process {cores} cores; using {cores} threads");
            Ok(cores)
        }
        Some(n) => Ok(n),
        None => Ok(cores),
    }
}

/// A TOML basic string holding `s`.
fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// A path or argument quoted for a POSIX shell when it needs it.
fn sh(s: &str) -> String {
    gearsweep::store::manifest::shell_quote(s)
}

/// The command that continues this run: the same spec, --out, --shard and --threads.
fn resume_command(spec: &Path, out: &Path, shard: Option<&str>, threads: Option<usize>, profile: Option<&str>) -> String {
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
        .filter(|a| a.len() > 1 && a.columns.iter().any(|(n, _)| gearsweep::sweep::spec::initial_index(n).is_some()))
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

fn load_plan(spec: &std::path::Path, force: bool, profile: Option<&str>) -> Result<Plan, UsageError> {
    let spec = Spec::load_with_profile(spec, profile).map_err(|e| UsageError(e.to_string()))?;
    Plan::new(spec, force).map_err(|e| UsageError(e.to_string()))
}

/// A failure the user caused: message and exit code 2.
struct UsageError(String);

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(UsageError(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
    }
}

fn run_error(e: RunError) -> Result<ExitCode, UsageError> {
    match e {
        RunError::Usage(m) => Err(UsageError(m)),
        RunError::Store(e) => {
            eprintln!("error: {e}");
            Ok(ExitCode::from(1))
        }
        RunError::Interrupted { signal, .. } => {
            eprintln!("{e}");
            Ok(ExitCode::from(128 + signal as u8))
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode, UsageError> {
    match cli.command {
        Command::Single { system, set, no_lyapunov, lyapunov_spectrum, list, lanes, profile } => {
            if list {
                print_names();
                return Ok(ExitCode::SUCCESS);
            }
            let mut params = Params::default();
            let mut run = RunSettings::default();
            if let Some(name) = &profile {
                // the profile's values, through the spec loader's own reading of them
                let text = format!("name = \"single\"\nsystem = \"I\"\nprofile = {}\n", toml_string(name));
                let spec = Spec::parse(Path::new("--profile"), &text).map_err(|e| UsageError(e.to_string()))?;
                params = spec.params;
            }
            for s in &set {
                apply_override(&mut params, &mut run, s).map_err(|e| UsageError(e.to_string()))?;
            }
            params.validate().map_err(|e| UsageError(e.to_string()))?;
            run.validate(&params).map_err(|e| UsageError(e.to_string()))?;
            if lyapunov_spectrum > 18 {
                return Err(UsageError(format!(
                    "--lyapunov-spectrum {lyapunov_spectrum}: at most 18 exponents (the state has 18 entries)"
                )));
            }
            let system = System::parse(&system).expect("clap checked the value");
            let outputs = Outputs { lyapunov: !no_lyapunov, lyapunov_spectrum, ..Outputs::default() };
            outputs.check_size(system, &run).map_err(UsageError)?;
            let job = JobInput { job_id: 0, system, params, run, outputs, initial: None, direction: None };
            let r = match run_jobs(std::slice::from_ref(&job), lanes.kernel()).pop().expect("one job") {
                Ok(r) => r,
                Err(msg) => {
                    eprintln!("error: the job panicked: {msg}");
                    return Ok(ExitCode::from(1));
                }
            };
            print_summary(&job, &r);
            Ok(ExitCode::SUCCESS)
        }
        Command::Run { spec, out, threads: t, resume, shard, quiet, lanes, force, profile } => {
            let shard_pair = shard.as_deref().map(parse_shard).transpose()?;
            let shard_text = shard_pair.map(|(k, n)| format!("{k}/{n}"));
            // Test hook for the Slurm failure path: this shard fails at once.
            if let (Some((k, _)), Ok(v)) = (shard_pair, std::env::var("GEARSWEEP_TEST_FAIL_SHARD")) {
                if v.trim() == k.to_string() {
                    eprintln!("error: shard {k} fails on purpose (GEARSWEEP_TEST_FAIL_SHARD={v})");
                    return Ok(ExitCode::from(1));
                }
            }
            let threads = threads(t)?;
            let plan = load_plan(&spec, force, profile.as_deref())?;
            let out = out.unwrap_or_else(|| PathBuf::from("results").join(&plan.spec.name));
            let opts = RunOptions { out: out.clone(), threads, resume, force, shard: shard_pair, lanes };
            let hint = resume_command(&spec, &out, shard_text.as_deref(), t.map(|_| threads), profile.as_deref());
            match run_sweep(&plan, &opts, &CliReport::new(quiet)) {
                Ok(s) => {
                    let counts: Vec<String> = s.counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
                    let what = if s.ran == 0 && s.skipped == s.total && s.total > 0 {
                        " (already complete: nothing to run; --force starts over)".to_string()
                    } else {
                        String::new()
                    };
                    println!(
                        "{}: {} jobs ({} run, {} resumed) in {:.1} s on {threads} threads; {}{what}",
                        out.display(),
                        s.total,
                        s.ran,
                        s.skipped,
                        s.wall_s,
                        counts.join(", ")
                    );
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
        Command::Plan { spec, threads: t, lanes, force, profile } => {
            let threads = threads(t)?;
            let plan = load_plan(&spec, force, profile.as_deref())?;
            print_plan(&plan, threads, lanes);
            Ok(ExitCode::SUCCESS)
        }
        Command::Slurm { spec, shards, partition, time, cpus_per_task, mem, out, submit, force, profile } => {
            let plan = load_plan(&spec, force, profile.as_deref())?;
            let out = out.unwrap_or_else(|| PathBuf::from("results").join(&plan.spec.name));
            let opts = gearsweep::sweep::slurm::SlurmOptions { shards, partition, time, cpus_per_task, mem, out, submit, force };
            let s = gearsweep::sweep::slurm::setup(&plan, &opts).map_err(UsageError)?;
            println!("array script  {}", s.array_script.display());
            println!("merge script  {}", s.merge_script.display());
            println!("shards to run {:?} of {shards}", s.pending_shards);
            if let Some(id) = &s.array_job {
                println!("submitted array job {id}");
            }
            if let Some(id) = &s.merge_job {
                println!("submitted merge job {id}");
            }
            if !submit {
                println!(
                    "submit with: a=$(sbatch --parsable {}) && sbatch --dependency=afterok:$a {}",
                    s.array_script.display(),
                    s.merge_script.display()
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Inspect { dir } => {
            let (_unpacked, dir) = open_target(&dir)?;
            inspect(&dir)
        }
        Command::Verify { target, jobs, all, seed, threads: t, tolerance } => {
            let sample = match (jobs, all) {
                (_, true) => gearsweep::verify::Sample::All,
                (Some(0), _) => return Err(UsageError("--jobs 0: re-run at least 1 job (or --all)".into())),
                (Some(n), _) => gearsweep::verify::Sample::Jobs(n),
                (None, false) => gearsweep::verify::Sample::Default,
            };
            if let Some(r) = tolerance {
                if !(r.is_finite() && r >= 0.0) {
                    return Err(UsageError(format!("--tolerance {r}: must be a relative difference ≥ 0, e.g. 1e-12")));
                }
            }
            let opts = gearsweep::verify::VerifyOptions { sample, seed, threads: threads(t)?, tolerance };
            match gearsweep::verify::verify(&target, &opts, &mut |line| println!("{line}")) {
                Ok(o) => Ok(if o.verified { ExitCode::SUCCESS } else { ExitCode::from(1) }),
                Err(gearsweep::verify::VerifyError::Usage(m)) => Err(UsageError(m)),
                Err(gearsweep::verify::VerifyError::Interrupted(s)) => {
                    eprintln!("verify interrupted by signal {s}; nothing was written");
                    Ok(ExitCode::from(128 + s as u8))
                }
            }
        }
        Command::Archive { dir, out, force } => {
            use gearsweep::verify::archive::{write_archive, ArchiveError};
            let signals = gearsweep::signals::Signals::register();
            let t = std::time::Instant::now();
            match write_archive(&dir, &out, force, &|| signals.raised()) {
                Ok(a) => {
                    println!(
                        "{}: {} files, {:.1} MB ({:.1} MB compressed) in {:.1} s; check it with: gearsweep verify {}",
                        out.display(),
                        a.files,
                        a.bytes as f64 / 1e6,
                        a.archive_bytes as f64 / 1e6,
                        t.elapsed().as_secs_f64(),
                        sh(&out.display().to_string())
                    );
                    Ok(ExitCode::SUCCESS)
                }
                Err(ArchiveError::Usage(m)) => Err(UsageError(m)),
                Err(ArchiveError::Failed(m)) => {
                    eprintln!("error: {m}");
                    Ok(ExitCode::from(1))
                }
                Err(ArchiveError::Interrupted(s)) => {
                    eprintln!("archive interrupted by signal {s}; {} was not written", out.display());
                    Ok(ExitCode::from(128 + s as u8))
                }
            }
        }
        Command::Columns => {
            print!("{}", gearsweep::store::schema::markdown());
            Ok(ExitCode::SUCCESS)
        }
        Command::Plot(mut args) => {
            let t = std::time::Instant::now();
            let (_unpacked, dir) = open_target(&args.dir)?;
            if _unpacked.is_some() && args.out.is_none() && args.kind != gearsweep::plot::Kind::Table {
                return Err(UsageError(format!(
                    "{}: an archive; plot from it with --out FILE.png (the default DIR/plots/ would be inside the archive)",
                    args.dir.display()
                )));
            }
            args.dir = dir;
            let out = gearsweep::plot::plot(&args).map_err(|e| UsageError(e.to_string()))?;
            match (&out.path, &out.markdown) {
                (Some(p), Some(_)) => eprintln!("{}: table written", p.display()),
                (Some(p), None) => eprintln!("{}: {} points in {:.2} s", p.display(), out.points, t.elapsed().as_secs_f64()),
                (None, Some(md)) => print!("{md}"),
                (None, None) => {}
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Merge { dirs, out, force } => match merge(&dirs, &out, force) {
            Ok(c) => {
                println!("{}: merged {} directories; {:?}", out.display(), dirs.len(), c);
                Ok(ExitCode::SUCCESS)
            }
            Err(RunError::Interrupted { signal, .. }) => {
                eprintln!("merge interrupted by signal {signal}; {} is unchanged; run the same merge again", out.display());
                Ok(ExitCode::from(128 + signal as u8))
            }
            Err(e) => run_error(e),
        },
    }
}

/// A results directory, or an archive of one unpacked into a temporary directory
/// (removed when the guard is dropped).
fn open_target(path: &Path) -> Result<(Option<gearsweep::verify::archive::Unpacked>, PathBuf), UsageError> {
    if !path.is_file() {
        return Ok((None, path.to_path_buf()));
    }
    use gearsweep::verify::archive::{unpack, UnpackError};
    match unpack(path, &|| None) {
        Ok(u) => {
            let root = u.root().to_path_buf();
            Ok((Some(u), root))
        }
        Err(UnpackError::Usage(m)) => Err(UsageError(m)),
        Err(UnpackError::Interrupted(s)) => Err(UsageError(format!("{}: unpacking stopped by signal {s}", path.display()))),
    }
}

fn print_plan(plan: &Plan, threads: usize, lanes: Lanes) {
    let s = &plan.spec;
    println!("spec      {} (system {}, hash {})", s.name, s.system.as_str(), gearsweep::store::manifest::short(&s.hash));
    if let Some(p) = &s.profile {
        println!("profile   {} ({}; [params] and [grid] override it)", p.name, p.summary());
    }
    println!("jobs      {}", plan.count);
    if s.seed_from_previous {
        let both = if s.both_directions { ", each way (direction = \"both\")" } else { "" };
        println!("chains    {} along the first axis{both}", plan.chain_count());
    }
    for a in &s.axes {
        let v = &a.columns[0].1;
        println!("axis      {:<12} {} values, {} … {}", a.label, v.len(), v[0], v[v.len() - 1]);
    }
    println!("lanes     {} jobs at once per thread", lanes.describe());
    // Calibration: time a short System I of job 0 and scale by the periods of one job.
    let mut job = plan.job(0);
    let r = &s.run;
    let cal = r.sample_period.min(40);
    job.run.sample_period = cal;
    job.run.sample_average = 1;
    job.system = gearsweep::job::System::I;
    let t = std::time::Instant::now();
    let _ = run_job(&job);
    let per_period = t.elapsed().as_secs_f64() / cal as f64;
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
    println!(
        "estimate  {:.1} s per job, {} on {threads} threads (from a {cal}-period calibration)",
        per_period * periods,
        gearsweep::sweep::human_duration(total)
    );
}

fn inspect(dir: &std::path::Path) -> Result<ExitCode, UsageError> {
    use arrow_array::{Array, Float64Array, StringArray};
    use gearsweep::sweep::slurm::{shard_count, shard_state, ShardState};
    let rd = gearsweep::store::dir::ResultsDir::new(dir);
    let runs = rd.runs();
    if let Some(n) = shard_count(dir) {
        let states: Vec<ShardState> = (0..n).map(|k| shard_state(dir, k)).collect();
        println!("{}: sharded run of {n} shards", dir.display());
        for (k, st) in states.iter().enumerate() {
            let log = rd.shard_log(k as u64);
            let last = std::fs::read_to_string(&log).ok().and_then(|t| t.lines().last().map(str::to_string)).unwrap_or_default();
            println!("shard {k:<4} {:<9} {}", st.as_str(), if *st == ShardState::Complete { String::new() } else { last });
        }
        let bad: Vec<String> = states
            .iter()
            .enumerate()
            .filter(|(_, s)| **s != ShardState::Complete)
            .map(|(k, s)| format!("{k} ({})", s.as_str()))
            .collect();
        if bad.is_empty() {
            println!("all shards complete{}", if runs.exists() { "; merged" } else { "; not merged yet" });
        } else {
            println!(
                "unfinished shards: {}; resubmit with gearsweep slurm SPEC --shards {n} --out {} --submit",
                bad.join(", "),
                dir.display()
            );
        }
        if !runs.exists() {
            return Ok(ExitCode::SUCCESS);
        }
    }
    if !runs.exists() {
        let parts = rd.parts();
        if !parts.exists() {
            if let Ok(Some(m)) = gearsweep::store::manifest::Manifest::read(dir) {
                // a completed shard with no jobs (more shards than jobs)
                println!(
                    "{}: spec {} (hash {}), 0 jobs{}",
                    dir.display(),
                    m.spec_name,
                    gearsweep::store::manifest::short(&m.spec_hash),
                    m.shard.map(|s| format!(" (shard {s}, which holds no job)")).unwrap_or_default()
                );
                return Ok(ExitCode::SUCCESS);
            }
        }
        return Err(UsageError(if parts.exists() {
            format!(
                "{}: a run in progress or interrupted (parts in .parts/); finish it with gearsweep run SPEC --resume",
                dir.display()
            )
        } else {
            format!("{}: no runs.parquet; not a results directory", dir.display())
        }));
    }
    let (b, meta) = gearsweep::store::read_parquet(&runs).map_err(|e| UsageError(e.to_string()))?;
    let get = |k: &str| meta.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str()).unwrap_or("?");
    println!(
        "{}: spec {} (hash {}), {} jobs",
        dir.display(),
        get("spec_name"),
        gearsweep::store::manifest::short(get("spec_hash")),
        b.num_rows()
    );
    let stored = Spec::parse(Path::new("runs.parquet spec_toml"), get("spec_toml")).ok();
    if let Some(p) = stored.as_ref().and_then(|s| s.profile.as_ref()) {
        println!("profile   {} ({})", p.name, p.summary());
    }
    if let Some(st) = b.column_by_name("status").and_then(|c| c.as_any().downcast_ref::<StringArray>()) {
        let mut counts = std::collections::BTreeMap::<&str, u64>::new();
        for s in st.iter().flatten() {
            *counts.entry(s).or_default() += 1;
        }
        println!("status    {counts:?}");
    }
    let runs_schema = gearsweep::store::schema::table("runs").expect("runs is declared");
    for col in [
        "top_lyapunov",
        "rms_xh",
        "mean_force_N",
        "flash_max_K",
        "wear_initial_max_um",
        "wear_dynamic_max_um",
        "wear_dynamic_mean_um",
        "max_eccentricity",
        "max_h_rho",
        "elapsed_s",
    ] {
        let unit = runs_schema.column(col).map(|c| c.unit).unwrap_or("");
        if let Some(a) = b.column_by_name(col).and_then(|c| c.as_any().downcast_ref::<Float64Array>()) {
            let v: Vec<f64> = a.iter().flatten().filter(|x| x.is_finite()).collect();
            if v.is_empty() {
                println!("{col:<22} (none)");
            } else {
                let (lo, hi) = v.iter().fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
                println!("{col:<22} {lo:.6} … {hi:.6} {unit:<3} ({} values)", v.len());
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn print_names() {
    let d = Params::default();
    println!("parameters (MODEL.md section 12):");
    for (n, doc) in Params::NAMES.iter().zip(Params::DOCS) {
        println!("  {n:<12} = {:<10} {}", d.get(n).unwrap(), doc.trim());
    }
    let r = RunSettings::default();
    println!("run settings:");
    for (n, doc) in RunSettings::NAMES.iter().zip(RunSettings::DOCS) {
        println!("  {n:<16} = {:<8} {}", r.get(n).unwrap(), doc.trim());
    }
}

fn opt(v: Option<f64>, unit: &str) -> String {
    match v {
        Some(x) => format!("{x:.6} {unit}").trim_end().to_string(),
        None => "-".into(),
    }
}

fn print_summary(job: &JobInput, r: &gearsweep::job::JobResult) {
    let tau = gearsweep::integrate::GearSystem::new(&gearsweep::model::Model::new(&job.params), &job.run)
        .map(|s| gearsweep::integrate::System::period_start(&s, r.periods_done))
        .unwrap_or(f64::NAN);
    println!("system            {}", r.system.as_str());
    println!("status            {}", r.status.as_str());
    if let Some(t) = r.stop_tau {
        println!("stop tau          {t:.6}");
    }
    println!("final tau         {:.6} ({} periods completed)", r.stop_tau.unwrap_or(tau), r.periods_done);
    println!("mesh force mean   {}", opt(r.mean_force_n, "N"));
    println!("mesh force max    {}", opt(r.max_force_n, "N"));
    println!("mesh force min    {}", opt(r.min_force_n, "N"));
    println!("max eccentricity  {:.6} (clearance units)", r.max_eccentricity);
    println!("flash max / mean  {} / {}", opt(r.flash_max_k, "K"), opt(r.flash_mean_k, "K"));
    println!("flash at mean P   {}", opt(r.flash_at_mean_force_k, "K"));
    println!("wear initial max  {}", opt(r.wear_initial_max_um, "um"));
    if r.system == System::III {
        println!("wear dynamic max  {}", opt(r.wear_dynamic_max_um, "um"));
    }
    if let Some(m) = r.moments {
        println!("rms / std / mean Xh  {:.6} / {:.6} / {:.6}", m[XH].rms, m[XH].std, m[XH].mean);
    }
    println!("top Lyapunov      {}", opt(r.top_lyapunov, "per unit tau"));
    if let Some(s) = &r.lyapunov_spectrum {
        let v: Vec<String> = s.iter().map(|x| format!("{x:.5}")).collect();
        println!("Lyapunov spectrum [{}] (sum {:.6})", v.join(", "), s.iter().sum::<f64>());
    }
    if let Some(h) = r.max_h_rho {
        println!("max h*rho(J)      {h:.3}{}", if r.step_warning { "  WARNING: above 2.5, raise steps_per_period" } else { "" });
    }
    println!("wall time         {:.3} s", r.elapsed_s);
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
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:30}] {pos}/{len} jobs {per_sec} ETA {eta} {msg}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            *self.bar.borrow_mut() = Some(b);
        }
    }
    fn job_done(&self, ran: u64, non_ok: u64, started: std::time::Instant) {
        if let Some(b) = self.bar.borrow().as_ref() {
            b.set_position(ran);
            b.set_message(format!("non-ok {non_ok}"));
            return;
        }
        if !self.quiet && self.last.get().elapsed() >= std::time::Duration::from_secs(5) {
            let rate = ran as f64 / started.elapsed().as_secs_f64();
            let total = self.total.get();
            let eta = if rate > 0.0 { total.saturating_sub(ran) as f64 / rate } else { f64::NAN };
            eprintln!("progress: {ran}/{total} jobs, {rate:.2} jobs/s, ETA {eta:.0} s, non-ok {non_ok}");
            self.last.set(std::time::Instant::now());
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
}
