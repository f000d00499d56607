//! `gearsweep single`: one job on the built-in defaults (or a profile, or --set values) and its summary.

use super::*;
use gearsweep::job::{run_jobs, JobInput, Outputs, System};
use gearsweep::model::params::apply_override;
use gearsweep::model::{Params, RunSettings, XH};

#[derive(clap::Args)]
pub struct Args {
    /// Pipeline: I (System I only), II or III (System I, then II or III).
    #[arg(long, default_value = "I", value_parser = ["I", "II", "III"])]
    pub system: String,
    /// Override a parameter or run setting, e.g. --set Omega=2.5 (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Skip the top Lyapunov exponent.
    #[arg(long)]
    pub no_lyapunov: bool,
    /// Also compute the first K Lyapunov exponents (K ≤ 18).
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub lyapunov_spectrum: u32,
    /// List every name --set accepts, with its default, and exit.
    #[arg(long)]
    pub list: bool,
    /// Accepted as `run` takes it (auto, 1, 2, 4 or 8); one job has one lane to fill, so
    /// every width runs the scalar path (a batch would compute for nothing in the others).
    #[arg(long, default_value = "auto", value_parser = Lanes::parse)]
    pub lanes: Lanes,
    /// Start from the parameter profile NAME (profiles/NAME.toml or
    /// sweeps/profiles/NAME.toml, found from the current directory upward); --set overrides it.
    #[arg(long, value_name = "NAME")]
    pub profile: Option<String>,
    /// Run as job N of a sweep (default 0): the job id seeds the Lyapunov tangent
    /// vectors (with `lyapunov_seed`), so job N of a sweep re-runs alone with the same
    /// exponent given its parameters and --job-id N (`gearsweep report` shows that
    /// command for every job).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub job_id: u64,
    /// Also compute a periodic response's Floquet multipliers: the orbit's own, over its
    /// period lcm(n, T̄_F) (or the backlash's exact part, see `floquet_periods`).
    #[arg(long)]
    pub floquet: bool,
}

pub fn run(args: Args) -> Result<ExitCode, UsageError> {
    let Args { system, set, no_lyapunov, lyapunov_spectrum, list, lanes, profile, job_id, floquet } = args;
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
    let outputs = Outputs { lyapunov: !no_lyapunov, lyapunov_spectrum, floquet, ..Outputs::default() };
    outputs.check_size(system, &run).map_err(UsageError)?;
    let job = JobInput::new(job_id, system, params, run, outputs);
    // One job fills one lane: it runs scalar at every width (in an 8-lane
    // AVX-512 batch it took 2.8× longer, the other lanes computing for nothing).
    let kernel = lanes.kernel_for(1, 1);
    let r = match run_jobs(std::slice::from_ref(&job), kernel).pop().expect("one job") {
        Ok(r) => r,
        Err(msg) => {
            eprintln!("error: the job panicked: {msg}");
            return Ok(ExitCode::from(1));
        }
    };
    print_summary(&job, &r);
    Ok(ExitCode::SUCCESS)
}

/// A TOML basic string holding `s`.
fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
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

/// The verdict and what it rests on; with --floquet the orbit's multipliers.
fn print_motion(r: &gearsweep::job::JobResult) {
    use gearsweep::observe::regime::Motion;
    let m = &r.motion;
    let what = match m.motion {
        Motion::Periodic => format!("periodic {}T", m.n),
        Motion::QuasiPeriodic => format!("quasi_periodic ({} groups)", m.n),
        other => other.as_str().to_string(),
    };
    let spread = m.spread.map_or("-".into(), |s| format!("{s:.3e}"));
    let k = m.k.map_or("-".into(), |k| format!("{k:.3}"));
    println!("motion            {what} (spread {spread}, 0-1 test K {k})");
    match (r.settled, &r.settle_note) {
        (Some(true), _) => println!("settled           yes (the record's two halves agree)"),
        (Some(false), Some(n)) => println!("settled           no: {n}"),
        (_, Some(n)) => println!("settled           {n}"),
        _ => {}
    }
    if let Some(e) = r.extra_records {
        println!("further records   {e} (settle_extend: each a record of `record` periods after the one before)");
    }
    match r.forcing_period {
        Some(f) => println!("forcing period    {f} mesh periods (MODEL.md section 6)"),
        None => println!("forcing period    none: quasi-periodic"),
    }
    if let Some(mu) = &r.floquet {
        let w = r.floquet_window.map_or("-".into(), |w| w.to_string());
        let err = r.floquet_err.map_or(" (the orbit's whole period)".into(), |e| format!(", error {e:.1e} from the next window"));
        println!("multipliers       of the {w}-period map, per {}T{err}:", m.n);
        for x in mu {
            let modulus = x.0.hypot(x.1);
            if x.1 == 0.0 {
                println!("                  {:+.6}  (|μ| {modulus:.6})", x.0);
            } else {
                println!("                  {:+.6} {:+.6}i  (|μ| {modulus:.6})", x.0, x.1);
            }
        }
    }
    if let Some(msg) = &r.message {
        println!("message           {msg}");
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
        .map(|s| gearsweep::integrate::System::period_start(&s, r.final_period))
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
    if let Some(e) = r.top_lyapunov_err {
        println!("top Lyapunov err  {e:.6} per unit tau (standard error, batch means)");
    }
    print_motion(r);
    if let Some(s) = &r.lyapunov_spectrum {
        let v: Vec<String> = s.iter().map(|x| format!("{x:.5}")).collect();
        println!("Lyapunov spectrum [{}] (sum {:.6})", v.join(", "), s.iter().sum::<f64>());
    }
    if let Some(h) = r.max_h_rho {
        println!("max h*rho(J)      {h:.3}{}", if r.step_warning { "  WARNING: above 2.5, raise steps_per_period" } else { "" });
    }
    println!("wall time         {:.3} s", r.elapsed_s);
}
