//! `gearsweep bifurcations`: the located and typed transitions of a results directory
//! (or an archive of one), line by line: bifurcations.parquet, which the directory check
//! has derived again from the runs rows before it is read (`--derive` prints that table).

use super::*;
use arrow_array::{Array, RecordBatch};
use gearsweep::observe::transitions::Kind;
use gearsweep::store::dir::ResultsDir;

#[derive(clap::Args)]
pub struct Args {
    /// a results directory or an archive of one
    pub dir: PathBuf,
    /// only transitions of this kind (period_doubling, fold, neimark_sacker, chaos_onset, chaos_exit, attractor_switch, model_change, other)
    #[arg(long)]
    pub kind: Option<String>,
    /// print each transition's reason too
    #[arg(long)]
    pub reasons: bool,
    /// derive the table from the runs rows with this gearsweep instead of reading
    /// bifurcations.parquet (which the run's own gearsweep wrote); nothing is written
    #[arg(long)]
    pub derive: bool,
}

pub fn run(args: Args) -> Result<ExitCode, UsageError> {
    if let Some(k) = &args.kind {
        if !Kind::ALL.iter().any(|x| x.as_str() == k) {
            let all: Vec<&str> = Kind::ALL.iter().map(|k| k.as_str()).collect();
            return Err(UsageError(format!("--kind {k}: not a kind; allowed: {}", all.join(", "))));
        }
    }
    let (_unpacked, dir) = match open_target(&args.dir)? {
        Ok(t) => t,
        Err(code) => return Ok(code),
    };
    let rd = ResultsDir::new(&dir);
    if let Some(code) = trusted_complete(&dir)? {
        return Ok(code);
    }
    let m = gearsweep::sweep::check::completed_manifest(&dir).map_err(UsageError)?;
    if let Some(k) = &m.shard {
        return Err(UsageError(format!(
            "{}: shard {k} of a run, whose lines are not whole (neighbouring points lie in other shards, so a transition between two of its points may not be one); merge the shards with gearsweep merge and list the merged directory's",
            dir.display()
        )));
    }
    if !rd.runs().exists() {
        return Err(UsageError(format!("{}: no runs.parquet; a run of no job has no transitions", dir.display())));
    }
    let b = if args.derive {
        let spec = Spec::parse(Path::new("manifest.json spec_toml"), &m.spec_toml).map_err(|e| UsageError(e.to_string()))?;
        println!("(derived from the runs rows by this gearsweep; bifurcations.parquet not read)");
        let cols = gearsweep::sweep::bifurcations::derive(&spec, &rd.runs()).map_err(|e| UsageError(e.to_string()))?;
        cols.batch().map_err(|e| UsageError(e.to_string()))?
    } else {
        gearsweep::store::read_parquet(&rd.table(gearsweep::store::rows::DERIVED)).map_err(|e| UsageError(e.to_string()))?.0
    };
    print_table(&b, args.kind.as_deref(), args.reasons);
    Ok(ExitCode::SUCCESS)
}

fn print_table(b: &RecordBatch, kind: Option<&str>, reasons: bool) {
    let view = gearsweep::store::view::View::new("bifurcations", b);
    let s = |n: &str| view.str_opt(n).cloned();
    let f = |n: &str| view.f64_opt(n).cloned();
    let (Some(axis), Some(at), Some(dir), Some(kinds), Some(sa), Some(sb), Some(reason)) =
        (s("axis"), s("at"), s("direction"), s("kind"), s("side_a"), s("side_b"), s("reason"))
    else {
        println!("bifurcations.parquet has not the declared columns (gearsweep columns lists them)");
        return;
    };
    let (Some(a), Some(bb), Some(width), Some(located), Some(mre), Some(mim)) =
        (f("a"), f("b"), f("width"), f("located"), f("multiplier_re"), f("multiplier_im"))
    else {
        println!("bifurcations.parquet has not the declared columns (gearsweep columns lists them)");
        return;
    };
    let mut shown = 0;
    let mut line = String::new();
    for i in 0..b.num_rows() {
        if kind.is_some_and(|k| k != kinds.value(i)) {
            continue;
        }
        let d = if dir.is_valid(i) { format!(" ({})", dir.value(i)) } else { String::new() };
        let here = format!(
            "{}{}{d}",
            axis.value(i),
            if at.value(i).is_empty() { String::new() } else { format!(" at {}", at.value(i)) }
        );
        if here != line {
            println!("{here}");
            line = here;
        }
        let mu = if mre.is_valid(i) {
            if mim.value(i) == 0.0 {
                format!("  μ = {:.4}", mre.value(i))
            } else {
                format!("  μ = {:.4} ± {:.4}i", mre.value(i), mim.value(i).abs())
            }
        } else {
            String::new()
        };
        println!(
            "  {:<16} {:.6} in [{}, {}] (width {:.1e})  {} → {}{mu}",
            kinds.value(i),
            located.value(i),
            a.value(i),
            bb.value(i),
            width.value(i),
            sa.value(i),
            sb.value(i)
        );
        if reasons {
            println!("      {}", reason.value(i));
        }
        shown += 1;
    }
    let of = if kind.is_some() { format!(" of {}", b.num_rows()) } else { String::new() };
    println!("{shown}{of} transitions");
}
