//! `gearsweep inspect`: status counts and the ranges of the main columns of a results directory, or the state of a sharded run.

use super::*;
use gearsweep::store::view::View;

#[derive(clap::Args)]
pub struct Args {
    pub dir: PathBuf,
}

pub fn run(args: Args) -> Result<ExitCode, UsageError> {
    let Args { dir } = args;
    let (_unpacked, dir) = match open_target(&dir)? {
        Ok(t) => t,
        Err(code) => return Ok(code),
    };
    inspect(&dir)
}

fn inspect(dir: &std::path::Path) -> Result<ExitCode, UsageError> {
    use gearsweep::sweep::slurm::{shard_count, shard_state, ShardState};
    let rd = gearsweep::store::dir::ResultsDir::new(dir);
    let runs = rd.runs();
    if let Some(n) = shard_count(dir) {
        let states: Vec<ShardState> = (0..n).map(|k| shard_state(dir, k)).collect();
        println!("{}: sharded run of {n} shards", dir.display());
        for (k, st) in states.iter().enumerate() {
            let log = rd.shard_log(k as u64);
            let last = std::fs::read_to_string(&log).ok().and_then(|t| t.lines().last().map(str::to_string)).unwrap_or_default();
            println!("shard {k:<4} {:<9} {}", st.as_str(), if *st == ShardState::Complete { String::new() } else { last });
        }
        let bad: Vec<String> = states
            .iter()
            .enumerate()
            .filter(|(_, s)| **s != ShardState::Complete)
            .map(|(k, s)| format!("{k} ({})", s.as_str()))
            .collect();
        if bad.is_empty() {
            println!("all shards complete{}", if runs.exists() { "; merged" } else { "; not merged yet" });
        } else {
            println!(
                "unfinished shards: {}; resubmit with gearsweep slurm SPEC --shards {n} --out {} --submit",
                bad.join(", "),
                dir.display()
            );
        }
        if !runs.exists() {
            return Ok(ExitCode::SUCCESS);
        }
    }
    if let Some(code) = trusted(dir)? {
        return Ok(code);
    }
    if !runs.exists() {
        let parts = rd.parts();
        if !parts.exists() {
            if let Ok(Some(m)) = gearsweep::store::manifest::Manifest::read(dir) {
                // a completed shard with no jobs (more shards than jobs)
                println!(
                    "{}: spec {} (hash {}), 0 jobs{}",
                    dir.display(),
                    m.spec_name,
                    gearsweep::store::manifest::short(&m.spec_hash),
                    m.shard.map(|s| format!(" (shard {s}, which holds no job)")).unwrap_or_default()
                );
                return Ok(ExitCode::SUCCESS);
            }
        }
        return Err(UsageError(if parts.exists() {
            format!(
                "{}: a run in progress or interrupted (parts in .parts/); finish it with gearsweep run SPEC --resume",
                dir.display()
            )
        } else {
            format!("{}: no runs.parquet; not a results directory", dir.display())
        }));
    }
    let (b, meta) = gearsweep::store::read_parquet(&runs).map_err(|e| UsageError(e.to_string()))?;
    let get = |k: &str| meta.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str()).unwrap_or("?");
    println!(
        "{}: spec {} (hash {}), {} jobs",
        dir.display(),
        get("spec_name"),
        gearsweep::store::manifest::short(get("spec_hash")),
        b.num_rows()
    );
    let stored = Spec::parse(Path::new("runs.parquet spec_toml"), get("spec_toml")).ok();
    if let Some(p) = stored.as_ref().and_then(|s| s.profile.as_ref()) {
        println!("profile   {} ({})", p.name, p.summary());
    }
    let view = View::runs(&b);
    if let Some(st) = view.str_opt("status") {
        let mut counts = std::collections::BTreeMap::<&str, u64>::new();
        for s in st.iter().flatten() {
            *counts.entry(s).or_default() += 1;
        }
        println!("status    {counts:?}");
    }
    motion_counts(&b);
    transition_counts(&rd);
    branch_summary(&rd);
    curve_summary(&rd);
    let runs_schema = gearsweep::store::schema::table("runs").expect("runs is declared");
    for col in [
        "top_lyapunov",
        "rms_xh",
        "mean_force_N",
        "flash_max_K",
        "wear_initial_max_um",
        "wear_dynamic_max_um",
        "wear_dynamic_mean_um",
        "max_eccentricity",
        "max_h_rho",
        "elapsed_s",
    ] {
        let unit = runs_schema.column(col).map(|c| c.unit).unwrap_or("");
        if let Some(a) = view.f64_opt(col) {
            let v: Vec<f64> = a.iter().flatten().filter(|x| x.is_finite()).collect();
            if v.is_empty() {
                println!("{col:<22} (none)");
            } else {
                let (lo, hi) = v.iter().fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
                println!("{col:<22} {lo:.6} … {hi:.6} {unit:<3} ({} values)", v.len());
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The rows per motion (and period): "periodic 1T 40, periodic 2T 12, chaotic 3, …".
fn motion_counts(b: &arrow_array::RecordBatch) {
    use arrow_array::Array;
    let view = View::runs(b);
    let (Some(m), Some(n)) = (view.str_opt("motion"), view.u32_opt("motion_n")) else {
        return;
    };
    let mut counts = std::collections::BTreeMap::<(String, u32), u64>::new();
    for i in 0..b.num_rows() {
        let what = if m.is_valid(i) { m.value(i).to_string() } else { "null".into() };
        *counts.entry((what, if n.is_valid(i) { n.value(i) } else { 0 })).or_default() += 1;
    }
    let list: Vec<String> =
        counts.iter().map(|((m, n), c)| if *n > 0 { format!("{m} {n}T {c}") } else { format!("{m} {c}") }).collect();
    println!("motion    {}", list.join(", "));
}

/// The transitions per kind, from bifurcations.parquet.
fn transition_counts(rd: &gearsweep::store::dir::ResultsDir) {
    let path = rd.table(gearsweep::store::rows::DERIVED);
    let Ok((b, _)) = gearsweep::store::read_parquet(&path) else { return };
    let Some(k) = View::new(gearsweep::store::rows::DERIVED, &b).str_opt("kind") else { return };
    let mut counts = std::collections::BTreeMap::<&str, u64>::new();
    for s in k.iter().flatten() {
        *counts.entry(s).or_default() += 1;
    }
    let list: Vec<String> = counts.iter().map(|(k, c)| format!("{k} {c}")).collect();
    println!(
        "transitions {} ({}); gearsweep bifurcations {} lists them",
        b.num_rows(),
        if list.is_empty() { "none".to_string() } else { list.join(", ") },
        sh(&rd.path().display().to_string())
    );
}

/// Branches listed at most.
const BRANCHES_SHOWN: usize = 20;

/// `[continue]`: each branch's range, stable and unstable points, located special points
/// and why it ended, from branches.parquet.
fn branch_summary(rd: &gearsweep::store::dir::ResultsDir) {
    use gearsweep::integrate::continuation::Special;
    let Ok((b, _)) = gearsweep::store::read_parquet(&rd.table("branches")) else { return };
    let Ok(rows) = gearsweep::store::branches::read(&b) else { return };
    let mut by = std::collections::BTreeMap::<(u64, u32), Vec<&gearsweep::store::branches::BranchRow>>::new();
    for r in &rows {
        by.entry((r.job_id, r.branch)).or_default().push(r);
    }
    println!(
        "branches  {} branches, {} points; gearsweep plot {} --kind branches draws them",
        by.len(),
        rows.len(),
        sh(&rd.path().display().to_string())
    );
    for ((job, br), rs) in by.iter().take(BRANCHES_SHOWN) {
        let pts: Vec<_> = rs.iter().filter_map(|r| r.point.as_ref()).collect();
        let name = &rs[0].parameter;
        let period = rs[0].shooting.map_or(String::new(), |s| format!(", {} T̄", s.periods));
        let from = rs[0].parent.map_or(String::new(), |(b, p)| format!(", switched at branch {b} point {p}"));
        let end = rs.last().and_then(|r| r.end.clone()).unwrap_or_default();
        if pts.is_empty() {
            println!("  job {job} branch {br}{period}: no point ({end})");
            continue;
        }
        let (lo, hi) = pts.iter().fold((f64::MAX, f64::MIN), |(l, h), p| (l.min(p.p), h.max(p.p)));
        let unstable = pts.iter().filter(|p| p.unstable() > 0).count();
        let special: Vec<String> = pts
            .iter()
            .filter(|p| !matches!(p.special, None | Some(Special::Start) | Some(Special::End)))
            .map(|p| format!("{} at {:.9} ± {:.0e}", p.special.map_or("", |k| k.as_str()), p.p, p.p_err.unwrap_or(f64::NAN)))
            .collect();
        println!(
            "  job {job} branch {br}{period}{from}: {name} {lo:.6} … {hi:.6}, {} points ({unstable} unstable){}; ended: {end}",
            pts.len(),
            if special.is_empty() { String::new() } else { format!("; {}", special.join(", ")) }
        );
    }
    if by.len() > BRANCHES_SHOWN {
        println!("  … and {} more branches", by.len() - BRANCHES_SHOWN);
    }
}

/// `[continue.curve]`: each curve's kind, its span in both parameters and why it ended,
/// from curves.parquet.
fn curve_summary(rd: &gearsweep::store::dir::ResultsDir) {
    let Ok((b, _)) = gearsweep::store::read_parquet(&rd.table("curves")) else { return };
    let Ok(rows) = gearsweep::store::curves::read(&b) else { return };
    let mut by = std::collections::BTreeMap::<(u64, u32), Vec<&gearsweep::store::curves::CurveRow>>::new();
    for r in &rows {
        by.entry((r.job_id, r.curve)).or_default().push(r);
    }
    println!(
        "curves    {} curves, {} points; gearsweep plot {} --kind curves draws them",
        by.len(),
        rows.iter().filter(|r| r.at.is_some()).count(),
        sh(&rd.path().display().to_string())
    );
    for ((job, cv), rs) in by.iter().take(BRANCHES_SHOWN) {
        let r0 = rs[0];
        let end = rs.last().and_then(|r| r.end.clone()).unwrap_or_default();
        let pts: Vec<_> = rs.iter().filter_map(|r| r.at.as_ref()).collect();
        let (Some(a), Some(z)) = (pts.first(), pts.last()) else {
            println!(
                "  job {job} curve {cv} ({} of branch {} point {}): no point ({end})",
                r0.kind.as_str(),
                r0.branch,
                r0.point
            );
            continue;
        };
        println!(
            "  job {job} curve {cv}: the {} of branch {} point {} towards {} = {}: {} points, ({:.9}, {}) … ({:.9}, {}); ended: {end}",
            r0.kind.as_str(),
            r0.branch,
            r0.point,
            r0.parameter,
            r0.towards,
            pts.len(),
            a.point.p,
            a.p2,
            z.point.p,
            z.p2
        );
    }
    if by.len() > BRANCHES_SHOWN {
        println!("  … and {} more curves", by.len() - BRANCHES_SHOWN);
    }
}
