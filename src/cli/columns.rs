//! `gearsweep columns`: every column of every table the engine writes (name, type, unit,
//! meaning) as Markdown, made from the one declared schema (`store::schema`); docs/OUTPUTS.md
//! holds its output and a test keeps the two equal.

use super::*;

pub fn run() -> Result<ExitCode, UsageError> {
    print!("{}", gearsweep::store::schema::markdown());
    Ok(ExitCode::SUCCESS)
}
