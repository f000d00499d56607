//! `gearsweep archive`: one .tar.zst file of a completed results directory, or of a
//! study (several directories and the files a user names).

use super::*;

#[derive(clap::Args)]
pub struct Args {
    /// the results directories (one: a single archive; several: a study)
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// the archive to write, e.g. study.tar.zst
    #[arg(long)]
    pub out: PathBuf,
    /// files or directories to pack beside the results (scripts, notes, figures), under
    /// files/; makes the archive a study
    #[arg(long, value_name = "PATH")]
    pub include: Vec<PathBuf>,
    /// replace --out if it exists
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> Result<ExitCode, UsageError> {
    let Args { dirs, out, include, force } = args;
    use gearsweep::verify::archive::{write_archive, ArchiveError};
    let signals = gearsweep::signals::Signals::register();
    let t = std::time::Instant::now();
    match write_archive(&dirs, &include, &out, force, &|| signals.raised()) {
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
