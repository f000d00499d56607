//! Step 3 of `verify`, the rows: a reproducible sample of the stored jobs, re-run from
//! the spec stored in the manifest, and every column of every table compared with the
//! stored rows bit for bit (all but `elapsed_s`) or within a relative tolerance.

use crate::job::{JobResult, Seed, Status};
use crate::signals::Signals;
use crate::store::compare::Cell;
use crate::store::dir::ResultsDir;
use crate::store::manifest::{short, Manifest};
use crate::store::rows::TableRows;
use crate::store::view::View;
use crate::store::{job_ids, read_batches};
use crate::sweep::execute::run_one;
use crate::sweep::plan::Plan;
use arrow_array::{Array, BooleanArray, Float64Array, ListArray, RecordBatch, UInt64Array};
use rand_chacha::rand_core::{Rng, SeedableRng};
use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use super::{Outcome, Sample, VerifyError, VerifyOptions, MAX_SHOWN};

/// The jobs of the stored runs table: id, status and elapsed time, in run order, and
/// what the check of the seed_from_previous links found.
pub(super) struct StoredRuns {
    pub(super) ids: Vec<u64>,
    pub(super) not_ok: Vec<u64>,
    pub(super) elapsed: HashMap<u64, f64>,
    /// links of consecutive chain jobs checked
    pub(super) links: u64,
    /// links whose seed is not the predecessor's end
    pub(super) link_problems: Vec<String>,
}

/// The seed columns of a runs batch: `initial_state`, `initial_period`, `final_state`,
/// `final_period` (each `None` when the table lacks it).
struct SeedColumns<'a> {
    initial: Option<&'a ListArray>,
    period: Option<&'a UInt64Array>,
    last: Option<&'a ListArray>,
    last_period: Option<&'a UInt64Array>,
}

impl<'a> SeedColumns<'a> {
    fn of(b: &'a RecordBatch) -> Self {
        let v = View::runs(b);
        SeedColumns {
            initial: v.list_opt("initial_state"),
            period: v.u64_opt("initial_period"),
            last: v.list_opt("final_state"),
            last_period: v.u64_opt("final_period"),
        }
    }
    /// The 18 entries of a state list at row `i`.
    fn state(list: Option<&ListArray>, i: usize) -> Option<crate::model::State> {
        let l = list?;
        if l.is_null(i) {
            return None;
        }
        let v = l.value(i);
        let v = v.as_any().downcast_ref::<Float64Array>()?;
        (v.len() == crate::model::N_STATE).then(|| std::array::from_fn(|k| v.value(k)))
    }
    /// Where the job of row `i` started.
    fn start(&self, i: usize) -> Option<Seed> {
        Some(Seed { state: Self::state(self.initial, i)?, period: self.period?.value(i) })
    }
    /// The seed the job of row `i` handed on.
    fn end(&self, i: usize) -> Option<Seed> {
        Some(Seed { state: Self::state(self.last, i)?, period: self.last_period?.value(i) })
    }
}

/// Whether two seeds are the same bit for bit.
fn same_seed(a: &Seed, b: &Seed) -> bool {
    a.period == b.period && a.state.iter().zip(&b.state).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// Reads the runs table: ids, statuses and times, and with `seed_from_previous` checks
/// every link of a chain from the stored rows alone: a job's `initial_state` and
/// `initial_period` must be its predecessor's `final_state` and `final_period`, and a
/// chain's first job starts at period 0.
pub(super) fn read_runs(path: &Path, plan: &Plan) -> Result<StoredRuns, String> {
    let mut r = StoredRuns { ids: Vec::new(), not_ok: Vec::new(), elapsed: HashMap::new(), links: 0, link_problems: Vec::new() };
    let chained = plan.spec.seed_from_previous;
    // the previous row's run key and the seed it handed on
    let mut prev: Option<((u64, u64), Option<Seed>)> = None;
    for b in read_batches(path, 65_536).map_err(|e| e.message)? {
        let b = b.map_err(|e| e.message)?;
        let v = View::runs(&b);
        let ids = v.u64("job_id")?;
        let status = v.str("status")?;
        let el = v.f64_opt("elapsed_s");
        let seeds = SeedColumns::of(&b);
        for i in 0..b.num_rows() {
            let id = ids.value(i);
            if id >= plan.total() {
                return Err(format!("job {id} is not a job of the spec ({} jobs)", plan.total()));
            }
            r.ids.push(id);
            if status.is_null(i) || status.value(i) != Status::Ok.as_str() {
                r.not_ok.push(id);
            }
            r.elapsed.insert(id, el.map(|a| a.value(i)).filter(|x| x.is_finite()).unwrap_or(0.0));
            if !chained {
                continue;
            }
            if seeds.period.is_none() || seeds.last_period.is_none() {
                if r.link_problems.is_empty() {
                    r.link_problems.push(
                        "runs.parquet: no initial_period or final_period column (a table of an older gearsweep): the chains' links cannot be checked".into(),
                    );
                }
                continue;
            }
            let key = plan.run_key(id);
            let start = seeds.start(i);
            if let Some(seed) = plan.point(id).and_then(|p| p.seed) {
                // a refinement job starts from the end of the point its plan names
                r.links += 1;
                let ok = matches!(&start, Some(s) if same_seed(s, &seed.1));
                if !ok && r.link_problems.len() < MAX_SHOWN {
                    r.link_problems.push(format!(
                        "runs.parquet: refinement job {id}'s initial_state and initial_period are not the final_state and final_period of job {}, its seed",
                        seed.0
                    ));
                }
            } else if key.1 == 0 {
                if start.is_some_and(|s| s.period != 0) {
                    r.link_problems.push(format!("runs.parquet: job {id} starts a chain but its initial_period is not 0"));
                }
            } else if let Some((_, pend)) = prev.filter(|(pk, _)| *pk == (key.0, key.1 - 1)) {
                r.links += 1;
                let ok = matches!((&start, &pend), (Some(s), Some(e)) if same_seed(s, e));
                if !ok && r.link_problems.len() < MAX_SHOWN {
                    r.link_problems.push(format!(
                        "runs.parquet: job {id}'s initial_state and initial_period are not the final_state and final_period of the job before it in its chain"
                    ));
                }
            }
            prev = Some((key, seeds.end(i)));
        }
    }
    Ok(r)
}

/// The stored start of every picked job that is not the first of its chain: what its
/// re-run starts from (its row's `initial_state` and `initial_period`).
fn stored_seeds(path: &Path, plan: &Plan, picked: &BTreeSet<u64>) -> Result<HashMap<u64, Seed>, String> {
    let mut out = HashMap::new();
    if !plan.spec.seed_from_previous {
        return Ok(out);
    }
    for b in read_batches(path, 65_536).map_err(|e| e.message)? {
        let b = b.map_err(|e| e.message)?;
        let ids = job_ids(&b)?;
        let seeds = SeedColumns::of(&b);
        for i in 0..b.num_rows() {
            let id = ids.value(i);
            if picked.contains(&id) && plan.run_key(id).1 > 0 {
                let s = seeds.start(i).ok_or_else(|| {
                    format!("job {id} is in a seed_from_previous chain but its row has no initial_state or initial_period")
                })?;
                out.insert(id, s);
            }
        }
    }
    Ok(out)
}

/// The sample: the first and the last job, every job not `ok`, then jobs drawn
/// uniformly without replacement (Floyd's algorithm, ChaCha8 from `seed`) until `want`.
pub(super) fn sample(runs: &StoredRuns, want: Option<u64>, seed: u64) -> BTreeSet<u64> {
    let n = runs.ids.len() as u64;
    let Some(want) = want else { return runs.ids.iter().copied().collect() };
    let mut set: BTreeSet<u64> = BTreeSet::new();
    if let (Some(&a), Some(&b)) = (runs.ids.first(), runs.ids.last()) {
        set.insert(a);
        set.insert(b);
    }
    set.extend(runs.not_ok.iter().copied());
    let draw = want.saturating_sub(set.len() as u64).min(n - set.len() as u64);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut below = |k: u64| {
        let zone = u64::MAX - u64::MAX % k;
        loop {
            let x = rng.next_u64();
            if x < zone {
                return x % k;
            }
        }
    };
    // Floyd's draws row indices; rows already taken are skipped (redrawn) so exactly
    // `draw` new jobs join.
    let mut drawn: HashSet<u64> = HashSet::new();
    let mut added = 0;
    let mut j = n - draw;
    while added < draw && j < n {
        let t = below(j + 1);
        let pick = if drawn.contains(&t) { j } else { t };
        drawn.insert(pick);
        j += 1;
        if set.insert(runs.ids[pick as usize]) {
            added += 1;
        }
    }
    // top up (only when drawn rows hit jobs taken already) in row order from a random start
    let mut i = below(n.max(1));
    while added < draw {
        if set.insert(runs.ids[i as usize]) {
            added += 1;
        }
        i = (i + 1) % n;
    }
    set
}

#[allow(clippy::too_many_arguments)]
pub(super) fn rerun_and_compare(
    dir: &Path,
    plan: &Plan,
    runs: &StoredRuns,
    m: &Manifest,
    opts: &VerifyOptions,
    signals: &Signals,
    out: &mut Outcome,
    say: &mut dyn FnMut(&str),
) -> Result<(), VerifyError> {
    let want = match opts.sample {
        Sample::All => None,
        Sample::Jobs(n) => Some(n),
        Sample::Default => Some(((3.0 * m.wall_time_s / 60.0).ceil() as u64).max(8)),
    };
    let picked = sample(runs, want, opts.seed);
    if plan.spec.seed_from_previous {
        say(&format!(
            "chains    {} links checked: each job starts where the job before it in its chain ended (state and period){}",
            runs.links,
            if runs.link_problems.is_empty() { "" } else { "; NOT ALL" }
        ));
        out.problems.extend(runs.link_problems.iter().cloned());
    }
    // A job of a seed_from_previous chain is re-run alone from the start its row records
    // (its seed was checked against its predecessor's row above).
    let seeds = stored_seeds(&ResultsDir::new(dir).runs(), plan, &picked)
        .map_err(|e| VerifyError::Usage(format!("runs.parquet: {e}")))?;
    let runs_needed = picked.len() as u64;
    let cost: f64 = picked.iter().map(|id| runs.elapsed.get(id).copied().unwrap_or(0.0)).sum();
    let est = cost / opts.threads as f64;
    let not_ok = runs.not_ok.len();
    say(&format!(
        "sample    {} of {} jobs ({}; seed {}){}: about {} on {} threads (from the stored elapsed_s)",
        picked.len(),
        runs.ids.len(),
        match want {
            None => "all".to_string(),
            Some(_) => format!("the first, the last, {not_ok} not ok, the rest drawn"),
        },
        opts.seed,
        if seeds.is_empty() { String::new() } else { format!(", {} of them from their stored chain seed", seeds.len()) },
        if est < 1.0 { "1 s".to_string() } else { crate::sweep::human_duration(est) },
        opts.threads
    ));
    let t = Instant::now();
    // a [continue] job is re-run as far as its branches' starts; their later points are
    // re-derived one by one from their bases (super::branches)
    let rerun_plan = super::branches::starts_only(plan);
    let results = rerun(&rerun_plan, &seeds, &picked, opts.threads, signals)?;
    out.jobs = (picked.len() as u64, runs_needed);
    say(&format!("rerun     {runs_needed} jobs in {:.1} s", t.elapsed().as_secs_f64()));
    let mut rows = TableRows::new();
    for r in &results {
        let job = plan.job(r.job_id);
        if let Err(e) = rows.push(r, &job.params, &job.run) {
            out.problems.push(format!("job {}: its rows do not fit this engine's schema: {e}", r.job_id));
            return Ok(());
        }
    }
    let rd = ResultsDir::new(dir);
    let mut summary = Vec::new();
    for (schema, cols) in rows.iter() {
        let t = schema.name;
        if t == "branches" {
            compare_branches(&rd, plan, &results, &picked, (m, opts, want.is_none()), out, say);
            continue;
        }
        if t == "curves" {
            // re-derived with the branches (compare_branches)
            continue;
        }
        let want = cols.batch().map_err(|e| VerifyError::Usage(format!("{t}: {e}")))?;
        let path = rd.table(t);
        let file = format!("{t}.parquet");
        let stored = if path.exists() {
            match stored_rows(&path, &picked, &m.spec_hash) {
                Ok(b) => Some(b),
                Err(e) => {
                    out.problems.push(format!("{file}: {e}"));
                    continue;
                }
            }
        } else {
            None
        };
        match stored {
            None if want.num_rows() == 0 => continue,
            None => {
                out.problems.push(format!("{file}: missing, but the re-run jobs write {} rows to it", want.num_rows()));
                continue;
            }
            Some(mut s) => {
                // a basin map's attractor numbers compare every job of a group: they
                // are checked on their own, against the stored Poincaré sets
                let mut want = want;
                if t == "runs" && plan.has_initial_axes() {
                    for b in [&mut s, &mut want] {
                        if let Ok(i) = b.schema().index_of("attractor") {
                            b.remove_column(i);
                        }
                    }
                }
                let (c, v) = compare_table(&file, &s, &want, opts.tolerance, out);
                out.columns += c;
                out.values += v;
                summary.push(format!("{t} {} rows × {c}", want.num_rows()));
            }
        }
    }
    say(&format!("compare   {}", summary.join("; ")));
    Ok(())
}

/// The branches of the re-run jobs against the stored ones ([`super::branches::check`]).
fn compare_branches(
    rd: &ResultsDir,
    plan: &Plan,
    results: &[JobResult],
    picked: &BTreeSet<u64>,
    (m, opts, all): (&Manifest, &VerifyOptions, bool),
    out: &mut Outcome,
    say: &mut dyn FnMut(&str),
) {
    let path = rd.table("branches");
    let stored = match path.exists() {
        false => None,
        true => match stored_rows(&path, picked, &m.spec_hash) {
            Ok(b) => Some(b),
            Err(e) => {
                out.problems.push(format!("branches.parquet: {e}"));
                return;
            }
        },
    };
    let (line, branches) = super::branches::check(plan, results, stored.as_ref(), all, opts.seed, opts.threads, out);
    if !line.is_empty() {
        say(&line);
    }
    let path = rd.table("curves");
    let stored = match path.exists() {
        false => None,
        true => match stored_rows(&path, picked, &m.spec_hash) {
            Ok(b) => Some(b),
            Err(e) => {
                out.problems.push(format!("curves.parquet: {e}"));
                return;
            }
        },
    };
    let line = super::curves::check(plan, picked, &branches, stored.as_ref(), all, opts.seed, opts.threads, out);
    if !line.is_empty() {
        say(&line);
    }
}

fn rerun(
    plan: &Plan,
    seeds: &HashMap<u64, Seed>,
    picked: &BTreeSet<u64>,
    threads: usize,
    signals: &Signals,
) -> Result<Vec<JobResult>, VerifyError> {
    use rayon::prelude::*;
    let stop = Arc::new(AtomicBool::new(false));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| VerifyError::Usage(format!("--threads {threads}: {e}")))?;
    let work: Vec<u64> = picked.iter().copied().collect();
    let watcher = {
        let stop = Arc::clone(&stop);
        let signals = signals.clone();
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                if signals.raised().is_some() {
                    stop.store(true, Ordering::Relaxed);
                    return;
                }
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
        })
    };
    let done: Vec<Option<JobResult>> = pool.install(|| {
        work.par_iter().map(|&id| run_one(plan, id, seeds.get(&id).copied(), None, &stop, crate::job::Hooks::default())).collect()
    });
    let interrupted = stop.swap(true, Ordering::Relaxed);
    let _ = watcher.join();
    if interrupted || done.iter().any(Option::is_none) {
        return Err(VerifyError::Interrupted(signals.raised().unwrap_or(2)));
    }
    let mut all: Vec<JobResult> = done.into_iter().flatten().collect();
    all.sort_by_key(|r| plan.run_key(r.job_id));
    Ok(all)
}

/// The stored rows of the picked jobs, in file order, streamed; the file must belong to
/// the spec of the manifest.
fn stored_rows(path: &Path, picked: &BTreeSet<u64>, spec_hash: &str) -> Result<RecordBatch, String> {
    let f = std::fs::File::open(path).map_err(|e| format!("cannot read: {e}"))?;
    let b = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(f)
        .map_err(|e| format!("not a readable Parquet file: {e}"))?;
    let kv = b.metadata().file_metadata().key_value_metadata().cloned().unwrap_or_default();
    let hash = kv.iter().find(|k| k.key == "spec_hash").and_then(|k| k.value.clone()).unwrap_or_default();
    if hash != spec_hash {
        return Err(format!("its metadata names spec hash {:?}, the manifest {}", short(&hash), short(spec_hash)));
    }
    let schema = b.schema().clone();
    let reader = b.with_batch_size(65_536).build().map_err(|e| format!("not a readable Parquet file: {e}"))?;
    let mut kept = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|e| format!("not a readable Parquet file: {e}"))?;
        let ids = job_ids(&batch)?;
        let mask: BooleanArray = ids.iter().map(|id| Some(id.is_some_and(|id| picked.contains(&id)))).collect();
        let f = arrow_select::filter::filter_record_batch(&batch, &mask).map_err(|e| e.to_string())?;
        if f.num_rows() > 0 {
            kept.push(f);
        }
    }
    arrow_select::concat::concat_batches(&schema, &kept).map_err(|e| e.to_string())
}

/// Compares the stored rows `s` of the re-run jobs with the recomputed `r`: returns the
/// columns and values compared; differences go to `out`.
fn compare_table(file: &str, s: &RecordBatch, r: &RecordBatch, tol: Option<f64>, out: &mut Outcome) -> (usize, u64) {
    let problem = |out: &mut Outcome, p: String| {
        out.differences += 1;
        if out.differences <= MAX_SHOWN as u64 {
            out.problems.push(p);
        }
    };
    let (sid, rid) = match (job_ids(s), job_ids(r)) {
        (Ok(a), Ok(b)) => (a.clone(), b.clone()),
        (Err(e), _) | (_, Err(e)) => {
            problem(out, format!("{file}: {e}"));
            return (0, 0);
        }
    };
    // Rows per job first: a job with another row count is named, and its cells are not compared.
    let count = |a: &arrow_array::UInt64Array| {
        let mut m: BTreeMap<u64, usize> = BTreeMap::new();
        for id in a.values() {
            *m.entry(*id).or_default() += 1;
        }
        m
    };
    let (cs, cr) = (count(&sid), count(&rid));
    if cs != cr || sid.values() != rid.values() {
        let jobs: BTreeSet<u64> = cs.keys().chain(cr.keys()).copied().collect();
        let mut any = false;
        for j in jobs {
            let (a, b) = (cs.get(&j).copied().unwrap_or(0), cr.get(&j).copied().unwrap_or(0));
            if a != b {
                any = true;
                problem(out, format!("job {j}, {file}: {a} rows stored, {b} recomputed"));
            }
        }
        if !any {
            problem(out, format!("{file}: the rows of the re-run jobs are stored in another order than the run order"));
        }
        return (0, 0);
    }
    // The index of each row within its job (a job's rows are contiguous in run order).
    let mut within = Vec::with_capacity(sid.len());
    for i in 0..sid.len() {
        within.push(if i > 0 && sid.value(i) == sid.value(i - 1) { within[i - 1] + 1 } else { 0 });
    }
    let multi = cr.values().any(|&n| n > 1);
    let mut columns = 0;
    let mut values = 0u64;
    for f in r.schema().fields() {
        let name = f.name();
        if name == "elapsed_s" {
            continue;
        }
        let Some(sc) = s.column_by_name(name) else {
            problem(out, format!("{file}: column {name} is missing from the stored table"));
            continue;
        };
        let rc = r.column_by_name(name).expect("a column of its own schema");
        if sc.data_type() != rc.data_type() {
            problem(out, format!("{file}: column {name} is stored as {}, this engine writes {}", sc.data_type(), rc.data_type()));
            continue;
        }
        columns += 1;
        values += r.num_rows() as u64;
        let mut worst = 0.0f64;
        let mut worst_at = None;
        for (i, &w) in within.iter().enumerate() {
            let (a, b) = (Cell::at(sc.as_ref(), i), Cell::at(rc.as_ref(), i));
            let rel = tol.and_then(|_| a.rel_diff(&b));
            let differs = match rel {
                Some(d) => {
                    if d > worst {
                        worst = d;
                        worst_at = Some((i, a.clone(), b.clone()));
                    }
                    false
                }
                None => !a.same_bits(&b),
            };
            if differs {
                let row = if multi { format!(" (row {w} of the job)") } else { String::new() };
                problem(out, format!("job {}, {file}, column {name}{row}: stored {a}, recomputed {b}", sid.value(i)));
            }
        }
        if let (Some(t), Some((i, a, b))) = (tol, worst_at) {
            if worst > t {
                problem(
                    out,
                    format!(
                        "{file}, column {name}: largest relative difference {worst:.3e} > --tolerance {t:e} (job {}: stored {a}, recomputed {b})",
                        sid.value(i)
                    ),
                );
            }
        }
    }
    for f in s.schema().fields() {
        if r.column_by_name(f.name()).is_none() {
            problem(out, format!("{file}: stored column {} is not one this engine writes", f.name()));
        }
    }
    (columns, values)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runs(n: u64, not_ok: &[u64]) -> StoredRuns {
        StoredRuns {
            ids: (0..n).collect(),
            not_ok: not_ok.to_vec(),
            elapsed: HashMap::new(),
            links: 0,
            link_problems: Vec::new(),
        }
    }

    fn batch(ids: &[u64], xs: &[f64], extra: bool) -> RecordBatch {
        use arrow_array::UInt64Array;
        let mut cols: Vec<(&str, arrow_array::ArrayRef)> =
            vec![("job_id", Arc::new(UInt64Array::from(ids.to_vec()))), ("x", Arc::new(Float64Array::from(xs.to_vec())))];
        if extra {
            cols.push(("old", Arc::new(Float64Array::from(xs.to_vec()))));
        }
        RecordBatch::try_from_iter(cols).unwrap()
    }

    #[test]
    fn row_counts_order_types_and_columns_are_compared_before_cells() {
        let mut out = Outcome::default();
        let (c, v) = compare_table(
            "t.parquet",
            &batch(&[1, 1, 2], &[0.0, 1.0, 2.0], false),
            &batch(&[1, 2], &[0.0, 2.0], false),
            None,
            &mut out,
        );
        assert_eq!((c, v), (0, 0));
        assert_eq!(out.problems, ["job 1, t.parquet: 2 rows stored, 1 recomputed"]);
        let mut out = Outcome::default();
        compare_table("t.parquet", &batch(&[2, 1], &[0.0, 1.0], false), &batch(&[1, 2], &[1.0, 0.0], false), None, &mut out);
        assert_eq!(out.problems, ["t.parquet: the rows of the re-run jobs are stored in another order than the run order"]);
        let mut out = Outcome::default();
        let (c, v) =
            compare_table("t.parquet", &batch(&[1, 1], &[0.0, 1.0], true), &batch(&[1, 1], &[0.0, -1.0], false), None, &mut out);
        assert_eq!((c, v), (2, 4));
        assert_eq!(
            out.problems,
            [
                "job 1, t.parquet, column x (row 1 of the job): stored 1.0, recomputed -1.0",
                "t.parquet: stored column old is not one this engine writes"
            ]
        );
    }

    #[test]
    fn the_sample_is_reproducible_and_always_has_first_last_and_not_ok() {
        let r = runs(1000, &[17, 500]);
        let a = sample(&r, Some(10), 7);
        assert_eq!(a, sample(&r, Some(10), 7));
        assert_ne!(a, sample(&r, Some(10), 8));
        assert_eq!(a.len(), 10);
        for must in [0, 999, 17, 500] {
            assert!(a.contains(&must));
        }
        assert_eq!(sample(&r, Some(2000), 1).len(), 1000);
        assert_eq!(sample(&r, None, 1).len(), 1000);
        assert_eq!(sample(&runs(1, &[]), Some(8), 1).len(), 1);
        // more jobs not ok than asked for: all of them still
        let bad: Vec<u64> = (100..150).collect();
        assert_eq!(sample(&runs(1000, &bad), Some(8), 1).len(), 52);
    }
}
