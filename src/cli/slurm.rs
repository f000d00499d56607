//! `gearsweep slurm`: a Slurm job array of shards and the merge job that depends on it.

use super::*;

#[derive(clap::Args)]
pub struct Args {
    pub spec: PathBuf,
    /// Number of array tasks (shards).
    #[arg(long)]
    pub shards: u64,
    #[arg(long)]
    pub partition: Option<String>,
    /// Time limit per task, [D-]HH:MM:SS.
    #[arg(long)]
    pub time: Option<String>,
    #[arg(long, default_value_t = 1)]
    pub cpus_per_task: u32,
    /// Memory per task, e.g. 2G.
    #[arg(long)]
    pub mem: Option<String>,
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Submit with sbatch (the array, then the merge with afterok).
    #[arg(long)]
    pub submit: bool,
    /// Allow more than 10^7 jobs (passed on to each task's run).
    #[arg(long)]
    pub force: bool,
    /// Run under the parameter profile NAME (profiles/NAME.toml, found from the spec's
    /// directory upward; e.g. --profile paper for sweeps/profiles/paper.toml).
    #[arg(long, value_name = "NAME")]
    pub profile: Option<String>,
}

pub fn run(args: Args) -> Result<ExitCode, UsageError> {
    let Args { spec, shards, partition, time, cpus_per_task, mem, out, submit, force, profile } = args;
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
    for l in &s.levels {
        println!("level {} array {}", l.level, l.array_script.display());
        println!("level {} merge {}", l.level, l.merge_script.display());
        if let (Some(a), Some(m)) = (&l.array_job, &l.merge_job) {
            println!("submitted level {} array job {a}", l.level);
            println!("submitted level {} merge job {m}", l.level);
        }
    }
    if !submit {
        let mut c = format!(
            "a=$(sbatch --parsable {}) && m=$(sbatch --parsable --dependency=afterok:$a {})",
            s.array_script.display(),
            s.merge_script.display()
        );
        for l in &s.levels {
            c += &format!(
                " && a=$(sbatch --parsable --dependency=afterok:$m {}) && m=$(sbatch --parsable --dependency=afterok:$a {})",
                l.array_script.display(),
                l.merge_script.display()
            );
        }
        println!("submit with: {c}");
    }
    Ok(ExitCode::SUCCESS)
}
