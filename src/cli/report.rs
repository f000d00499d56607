//! `gearsweep report`: one self-contained, interactive HTML page of a results directory
//! or an archive of one. The library (`gearsweep::report`) writes it; this module opens
//! the target and reports.

use super::*;

pub fn run(args: gearsweep::report::ReportArgs) -> Result<ExitCode, UsageError> {
    let t = std::time::Instant::now();
    let (unpacked, dir) = match open_target(&args.dir)? {
        Ok(t) => t,
        Err(code) => return Ok(code),
    };
    if let Some(code) = trusted_complete(&dir)? {
        return Ok(code);
    }
    let out = match (&args.out, &unpacked) {
        (Some(o), _) if o.exists() && !args.force => {
            return Err(UsageError(format!("--out {}: exists; choose another file or pass --force to replace it", o.display())))
        }
        (Some(o), _) => o.clone(),
        (None, Some(_)) => {
            return Err(UsageError(format!(
                "{}: an archive; write its report with --out FILE.html (the default DIR/{} would be inside the archive)",
                args.dir.display(),
                gearsweep::report::REPORT_FILE
            )))
        }
        (None, None) => dir.join(gearsweep::report::REPORT_FILE),
    };
    match gearsweep::report::report(&dir, &out) {
        Ok(r) => {
            eprintln!(
                "{}: {} view of {} jobs ({} {}), {:.1} MB, in {:.2} s; open it in a browser",
                r.path.display(),
                r.view,
                r.jobs,
                r.points,
                match r.view.as_str() {
                    "map" => "cells",
                    "branches" => "branch rows",
                    "bifurcation" | "poincare" => "Poincaré points",
                    _ => "rows",
                },
                r.bytes as f64 / 1e6,
                t.elapsed().as_secs_f64()
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(gearsweep::plot::PlotFailure::Usage(m)) => Err(UsageError(m)),
        Err(gearsweep::plot::PlotFailure::Storage(m)) => {
            eprintln!("error: {m}");
            Ok(ExitCode::from(1))
        }
    }
}
