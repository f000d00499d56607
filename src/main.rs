//! The `gearsweep` command line: clap parsing and dispatch only. Each subcommand is a
//! module of `cli/` with its arguments (`Args`) and its `run`; the work is in the library.

mod cli;

use clap::{Parser, Subcommand};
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
    Single(cli::single::Args),
    /// Run (or resume) a sweep spec into results/<name>/ or --out.
    Run(cli::run::Args),
    /// Show a spec's job count, axes and an estimated run time.
    Plan(cli::plan::Args),
    /// Write (and with --submit, submit) a Slurm job array of N shards plus a merge job.
    Slurm(cli::slurm::Args),
    /// Status counts, motion counts, transitions and ranges of the main columns of a results directory.
    Inspect(cli::inspect::Args),
    /// The located and typed transitions of a results directory (bifurcations.parquet),
    /// line by line: period doublings, folds, Neimark–Sacker, chaos onset and exit.
    Bifurcations(cli::bifurcations::Args),
    /// List the columns of every table the engine writes (name, type, unit, meaning), as Markdown.
    Columns,
    /// Draw a figure (PNG or SVG) or a Markdown table from a results directory.
    Plot(gearsweep::plot::PlotArgs),
    /// Write one self-contained, interactive HTML page of a results directory (or an
    /// archive of one): the study, its main figure (bifurcation diagram with λ1, state or
    /// basin map, hysteresis, lines), hover for a job's values, click for its Poincaré
    /// section, spectrum and the command that re-runs it. No network needed to view it.
    Report(gearsweep::report::ReportArgs),
    /// Check a results directory (or an archive of one): every table file against the
    /// manifest's SHA-256, then a sample of jobs re-run from the spec stored in it and
    /// every column compared with the stored rows bit for bit (all but elapsed_s).
    /// Exit 0 when all match, 1 with the first differences.
    ///
    /// The sample is reproducible from --seed: the first and the last job, every job
    /// whose status is not ok, and jobs drawn at random up to --jobs (default: 3 per
    /// minute of the recorded wall time, at least 8). With seed_from_previous, every
    /// link of every chain is checked from the stored rows (a job starts where the job
    /// before it ended: state and period), and a sampled job is re-run alone from the
    /// start its row records.
    Verify(cli::verify::Args),
    /// Write one .tar.zst file of a completed results directory: the manifest, every
    /// table, spec.toml, the figures under plots/, report.html and a generated PROVENANCE.md.
    Archive(cli::archive::Args),
    /// Merge completed results directories (shards) of one spec.
    Merge(cli::merge::Args),
}

fn main() -> ExitCode {
    let outcome = match Cli::parse().command {
        Command::Single(a) => cli::single::run(a),
        Command::Run(a) => cli::run::run(a),
        Command::Plan(a) => cli::plan::run(a),
        Command::Slurm(a) => cli::slurm::run(a),
        Command::Inspect(a) => cli::inspect::run(a),
        Command::Bifurcations(a) => cli::bifurcations::run(a),
        Command::Columns => cli::columns::run(),
        Command::Plot(a) => cli::plot::run(a),
        Command::Report(a) => cli::report::run(a),
        Command::Verify(a) => cli::verify::run(a),
        Command::Archive(a) => cli::archive::run(a),
        Command::Merge(a) => cli::merge::run(a),
    };
    cli::exit(outcome)
}
