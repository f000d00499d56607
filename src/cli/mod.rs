//! The subcommands of the `gearsweep` binary, one module each (STYLE.md point 13):
//! `main.rs` parses the command line and hands each subcommand's arguments to its
//! module's `run`. The work is in the library; a module here reads its arguments,
//! calls the library and prints. What the modules share is below: the output macros,
//! the usage error (exit 2), and the argument checks several commands make.

// Output never panics: a closed pipe (`gearsweep inspect DIR | head`) or a closed
// terminal ends the printing, not the process with a panic. These shadow std's macros
// in this module and every module below it.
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

pub mod archive;
pub mod bifurcations;
pub mod columns;
pub mod inspect;
pub mod merge;
pub mod plan;
pub mod plot;
pub mod report;
pub mod run;
pub mod single;
pub mod slurm;
pub mod verify;

pub(crate) use gearsweep::integrate::lanes::Lanes;
pub(crate) use gearsweep::spec::Spec;
pub(crate) use gearsweep::sweep::plan::Plan;
pub(crate) use gearsweep::sweep::RunError;
pub(crate) use std::path::{Path, PathBuf};
pub(crate) use std::process::ExitCode;

/// A failure the user caused: message and exit code 2.
pub struct UsageError(pub String);

/// The process's exit code for a subcommand's outcome: its own, or 2 with the message
/// of a failure the user caused.
pub fn exit(outcome: Result<ExitCode, UsageError>) -> ExitCode {
    match outcome {
        Ok(code) => code,
        Err(UsageError(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
    }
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

/// A path or argument quoted for a POSIX shell when it needs it.
fn sh(s: &str) -> String {
    gearsweep::store::manifest::shell_quote(s)
}

fn load_plan(spec: &std::path::Path, force: bool, profile: Option<&str>) -> Result<Plan, UsageError> {
    let spec = Spec::load_with_profile(spec, profile).map_err(|e| UsageError(e.to_string()))?;
    Plan::new(spec, force).map_err(|e| UsageError(e.to_string()))
}

fn run_error(e: RunError) -> Result<ExitCode, UsageError> {
    match e {
        RunError::Usage(m) => Err(UsageError(m)),
        RunError::Store(e) => {
            eprintln!("error: {e}");
            Ok(ExitCode::from(1))
        }
        RunError::Damaged(m) => {
            eprintln!("error: {m}");
            Ok(ExitCode::from(1))
        }
        RunError::Interrupted { signal, .. } => {
            eprintln!("{e}");
            Ok(ExitCode::from(128 + signal as u8))
        }
    }
}

/// A results directory, or an archive of one unpacked into a temporary directory
/// (removed when the guard is dropped). `Err(code)` inside: the unpack failed for a
/// reason not the user's (the disk: 1) or was interrupted (128 + signal), printed.
#[allow(clippy::type_complexity)]
fn open_target(path: &Path) -> Result<Result<(Option<gearsweep::verify::unpack::Unpacked>, PathBuf), ExitCode>, UsageError> {
    if !path.is_file() {
        return Ok(Ok((None, path.to_path_buf())));
    }
    use gearsweep::verify::unpack::{unpack, UnpackError};
    match unpack(path, &|| None) {
        Ok(u) => {
            if let Some(st) = u.study() {
                let names: Vec<&str> = st.directories.iter().map(|d| d.name.as_str()).collect();
                return Err(UsageError(format!(
                    "{}: a study archive of {} results directories ({}); unpack it with tar --zstd -xf {} and name one of them, e.g. {}/{}",
                    path.display(),
                    names.len(),
                    names.join(", "),
                    sh(&path.display().to_string()),
                    st.name,
                    names.first().copied().unwrap_or("DIR")
                )));
            }
            let root = u.root().to_path_buf();
            Ok(Ok((Some(u), root)))
        }
        Err(UnpackError::Usage(m)) => Err(UsageError(m)),
        Err(UnpackError::Storage(m)) => {
            eprintln!("error: {m}");
            Ok(Err(ExitCode::from(1)))
        }
        Err(UnpackError::Interrupted(s)) => {
            eprintln!("{}: unpacking stopped by signal {s}", path.display());
            Ok(Err(ExitCode::from(128 + s as u8)))
        }
    }
}

/// For a directory with a manifest: checks it against the manifest first (what is read
/// from it must be what the run wrote). `Some(code)` when it does not match (printed) or
/// the check was interrupted; `None` when it matches, or has no manifest and is a run in
/// progress (its parts) or no run at all. Tables without a manifest are refused: nothing
/// vouches for them (the manifest is written last, so a run that stopped before it left
/// its parts, which `--resume` finishes).
fn trusted(dir: &Path) -> Result<Option<ExitCode>, UsageError> {
    Ok(trusted_check(dir)?.err())
}

/// [`trusted`] with what the check found: `Ok(None)` where there is no manifest (and no
/// orphaned tables), `Err(code)` after a refusal is printed.
fn trusted_check(dir: &Path) -> Result<Result<Option<gearsweep::sweep::check::Checked>, ExitCode>, UsageError> {
    let rd = gearsweep::store::dir::ResultsDir::new(dir);
    if !rd.manifest().exists() {
        if rd.runs().exists() && !rd.parts().exists() {
            eprintln!(
                "error: {}: holds runs.parquet but no manifest.json, so nothing vouches for its tables (the manifest was removed, or they were not written by gearsweep run); run the spec again with gearsweep run SPEC --out {} --force",
                dir.display(),
                sh(&dir.display().to_string())
            );
            return Ok(Err(ExitCode::from(1)));
        }
        return Ok(Ok(None));
    }
    let signals = gearsweep::signals::Signals::register();
    match gearsweep::sweep::check::check_dir(dir, &|| signals.raised()) {
        Err(gearsweep::sweep::check::CheckError::Usage(m)) => Err(UsageError(m)),
        Err(gearsweep::sweep::check::CheckError::Interrupted(s)) => Ok(Err(ExitCode::from(128 + s as u8))),
        Ok(c) if !c.problems.is_empty() => {
            eprintln!("error: {}: does not match its manifest, so what it holds cannot be trusted:", dir.display());
            for p in &c.problems {
                eprintln!("  {p}");
            }
            eprintln!("run gearsweep verify {} for the whole comparison", sh(&dir.display().to_string()));
            Ok(Err(ExitCode::from(1)))
        }
        Ok(c) => Ok(Ok(Some(c))),
    }
}

/// For a command that reads a completed results directory (`report`, `plot`,
/// `bifurcations`): the same check as [`trusted`], and a manifest required.
fn trusted_complete(dir: &Path) -> Result<Option<ExitCode>, UsageError> {
    if let Some(code) = trusted(dir)? {
        return Ok(Some(code));
    }
    gearsweep::sweep::check::completed_manifest(dir).map_err(UsageError)?;
    Ok(None)
}
