//! `gearsweep merge`: merge the completed shards of one spec into one results directory.

use super::*;
use gearsweep::sweep::merge::merge;

#[derive(clap::Args)]
pub struct Args {
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    #[arg(long)]
    pub out: PathBuf,
    /// Replace what --out holds (another spec's results, an unfinished run).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> Result<ExitCode, UsageError> {
    let Args { dirs, out, force } = args;
    match merge(&dirs, &out, force) {
        Ok(c) => {
            println!("{}: merged {} directories; {:?}", out.display(), dirs.len(), c);
            Ok(ExitCode::SUCCESS)
        }
        Err(RunError::Interrupted { signal, .. }) => {
            eprintln!("merge interrupted by signal {signal}; {} is unchanged; run the same merge again", out.display());
            Ok(ExitCode::from(128 + signal as u8))
        }
        Err(e) => run_error(e),
    }
}
