//! `gearsweep verify`: checksums against the manifest, then a sample of jobs re-run and compared bit for bit.

use super::*;

#[derive(clap::Args)]
pub struct Args {
    /// a results directory, or a .tar.zst archive made by `gearsweep archive`
    pub target: PathBuf,
    /// re-run about N jobs (the first, the last and the jobs not ok always)
    #[arg(long, value_name = "N", conflicts_with = "all")]
    pub jobs: Option<u64>,
    /// re-run every job
    #[arg(long)]
    pub all: bool,
    /// seed of the sample
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// worker threads (default: all cores)
    #[arg(long)]
    pub threads: Option<usize>,
    /// compare floats within this relative difference, reporting the largest per
    /// column, instead of bit for bit (for tables of another engine version)
    #[arg(long, value_name = "REL")]
    pub tolerance: Option<f64>,
}

pub fn run(args: Args) -> Result<ExitCode, UsageError> {
    let Args { target, jobs, all, seed, threads: t, tolerance } = args;
    let sample = match (jobs, all) {
        (_, true) => gearsweep::verify::Sample::All,
        (Some(0), _) => return Err(UsageError("--jobs 0: re-run at least 1 job (or --all)".into())),
        (Some(n), _) => gearsweep::verify::Sample::Jobs(n),
        (None, false) => gearsweep::verify::Sample::Default,
    };
    if let Some(r) = tolerance {
        if !(r.is_finite() && r >= 0.0) {
            return Err(UsageError(format!("--tolerance {r}: must be a finite relative difference ≥ 0, e.g. 1e-12")));
        }
    }
    let opts = gearsweep::verify::VerifyOptions { sample, seed, threads: threads(t)?, tolerance };
    match gearsweep::verify::verify(&target, &opts, &mut |line| println!("{line}")) {
        Ok(o) => Ok(if o.verified { ExitCode::SUCCESS } else { ExitCode::from(1) }),
        Err(gearsweep::verify::VerifyError::Usage(m)) => Err(UsageError(m)),
        Err(gearsweep::verify::VerifyError::Storage(m)) => {
            eprintln!("error: {m}");
            Ok(ExitCode::from(1))
        }
        Err(gearsweep::verify::VerifyError::Interrupted(s)) => {
            eprintln!("verify interrupted by signal {s}; nothing was written");
            Ok(ExitCode::from(128 + s as u8))
        }
    }
}
