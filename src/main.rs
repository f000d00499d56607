//! The `gearsweep` command line: parsing only; the work is in the library.

use clap::{Parser, Subcommand};
use gearsweep::job::{run_job, JobInput, Outputs, System};
use gearsweep::model::params::apply_override;
use gearsweep::model::{Params, RunSettings};
use std::process::ExitCode;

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
        /// Skip the top Lyapunov exponent (Systems II and III).
        #[arg(long)]
        no_lyapunov: bool,
        /// Also compute the first K Lyapunov exponents (K ≤ 18).
        #[arg(long, value_name = "K", default_value_t = 0)]
        lyapunov_spectrum: u32,
        /// List every name --set accepts, with its default, and exit.
        #[arg(long)]
        list: bool,
    },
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

fn run(cli: Cli) -> Result<ExitCode, UsageError> {
    match cli.command {
        Command::Single { system, set, no_lyapunov, lyapunov_spectrum, list } => {
            if list {
                print_names();
                return Ok(ExitCode::SUCCESS);
            }
            let mut params = Params::default();
            let mut run = RunSettings::default();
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
            let job = JobInput { job_id: 0, system, params, run, outputs, initial: None };
            let r = run_job(&job);
            print_summary(&job, &r);
            Ok(ExitCode::SUCCESS)
        }
    }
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
    let tau = gearsweep::integrate::Stepper::new(&gearsweep::model::Model::new(&job.params), &job.run)
        .map(|s| s.period_start(r.periods_done))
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
    if r.system != System::I {
        if let Some(m) = r.moments {
            println!("rms / std / mean Xh  {:.6} / {:.6} / {:.6}", m[8].rms, m[8].std, m[8].mean);
        }
        println!("top Lyapunov      {}", opt(r.top_lyapunov, "per unit tau"));
        if let Some(s) = &r.lyapunov_spectrum {
            let v: Vec<String> = s.iter().map(|x| format!("{x:.5}")).collect();
            println!("Lyapunov spectrum [{}] (sum {:.6})", v.join(", "), s.iter().sum::<f64>());
        }
        if let Some(h) = r.max_h_rho {
            println!("max h*rho(J)      {h:.3}{}", if r.step_warning { "  WARNING: above 2.5, raise steps_per_period" } else { "" });
        }
    }
    println!("wall time         {:.3} s", r.elapsed_s);
}
