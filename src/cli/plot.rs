//! `gearsweep plot`: a figure (PNG or SVG), its data as CSV, or a Markdown table, from a
//! results directory or an archive of one. The arguments are the library's
//! (`gearsweep::plot::PlotArgs`), which draws; this module opens the target and reports.

use super::*;

pub fn run(mut args: gearsweep::plot::PlotArgs) -> Result<ExitCode, UsageError> {
    let t = std::time::Instant::now();
    let (_unpacked, dir) = match open_target(&args.dir)? {
        Ok(t) => t,
        Err(code) => return Ok(code),
    };
    if _unpacked.is_some() && args.out.is_none() && args.kind != gearsweep::plot::Kind::Table {
        return Err(UsageError(format!(
            "{}: an archive; plot from it with --out FILE.png (the default DIR/plots/ would be inside the archive)",
            args.dir.display()
        )));
    }
    if let Some(code) = trusted_complete(&dir)? {
        return Ok(code);
    }
    args.dir = dir;
    let out = match gearsweep::plot::plot(&args) {
        Ok(o) => o,
        Err(gearsweep::plot::PlotFailure::Usage(m)) => return Err(UsageError(m)),
        Err(gearsweep::plot::PlotFailure::Storage(m)) => {
            eprintln!("error: {m}");
            return Ok(ExitCode::from(1));
        }
    };
    match (&out.path, &out.markdown) {
        (Some(p), Some(_)) => eprintln!("{}: table written", p.display()),
        (Some(p), None) => eprintln!("{}: {} points in {:.2} s", p.display(), out.points, t.elapsed().as_secs_f64()),
        (None, Some(md)) => print!("{md}"),
        (None, None) => {}
    }
    Ok(ExitCode::SUCCESS)
}
