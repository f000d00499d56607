//! `gearsweep archive`: one .tar.zst file of a completed results directory.

use super::*;

#[derive(clap::Args)]
pub struct Args {
    pub dir: PathBuf,
    /// the archive to write, e.g. study.tar.zst
    #[arg(long)]
    pub out: PathBuf,
    /// replace --out if it exists
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> Result<ExitCode, UsageError> {
    let Args { dir, out, force } = args;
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
