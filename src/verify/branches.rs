//! `verify` of a `[continue]` run's branches: each re-run job's branch starts (the re-run
//! goes as far as the start), then sampled later points re-derived from what their rows
//! keep (their base's state and tangent, their arclength), bit for bit. A switched
//! branch's start is re-derived by switching at its parent's stored doubling again.

use super::{Outcome, MAX_SHOWN};
use crate::integrate::continuation::Special;
use crate::job::branch::{point_of, Lineage};
use crate::job::JobResult;
use crate::store::branches::{read, same_bits, BranchRow};
use crate::sweep::plan::Plan;
use arrow_array::RecordBatch;
use rand_chacha::rand_core::{Rng, SeedableRng};
use std::collections::BTreeMap;

/// The plan `verify` re-runs a `[continue]` run's jobs from: each branch as far as its
/// start (the later points are re-derived one by one from their bases instead).
pub(super) fn starts_only(plan: &Plan) -> Plan {
    let mut p = plan.clone();
    if let Some(c) = &mut p.spec.continuation {
        c.job.settings.max_points = 1;
        c.job.switch = 0;
        c.job.curve = None;
    }
    p
}

/// How many regular points of a branch are re-derived besides its special points and its
/// last (all of them with `--sample all`).
pub const DRAWN_PER_BRANCH: usize = 3;

/// The stored rows of one job's branches by branch, in point order.
fn by_branch(rows: Vec<BranchRow>) -> Branches {
    let mut m: BTreeMap<(u64, u32), Vec<BranchRow>> = BTreeMap::new();
    for r in rows {
        m.entry((r.job_id, r.branch)).or_default().push(r);
    }
    m
}

pub(super) type Branches = BTreeMap<(u64, u32), Vec<BranchRow>>;

/// Counts a difference and keeps its message while fewer than [`MAX_SHOWN`] are kept.
pub(super) fn problem(out: &mut Outcome, p: String) {
    out.differences += 1;
    if out.differences <= MAX_SHOWN as u64 {
        out.problems.push(p);
    }
}

/// Branch 0 of job `r` as its re-run made it (its start, or why it has none) against the
/// stored rows `rows`.
fn compare_start(r: &JobResult, rows: &[BranchRow], out: &mut Outcome) {
    let Some(again) = r.branches.first() else { return };
    match (again.points.first(), rows.first().and_then(|r| r.point.as_ref())) {
        (None, None) => {
            if rows[0].end.as_deref() != Some(again.end.as_str()) {
                problem(
                    out,
                    format!(
                        "branches.parquet: job {} branch 0 has no point: stored {:?}, re-run {:?}",
                        r.job_id, rows[0].end, again.end
                    ),
                );
            }
        }
        (Some(a), Some(s)) => {
            if let Err(e) = same_bits(s, a) {
                problem(out, format!("branches.parquet: job {} branch 0 start: {e} from the re-run's", r.job_id));
            }
            if rows[0].shooting != again.shooting {
                problem(out, format!("branches.parquet: job {} branch 0: the shooting differs from the re-run's", r.job_id));
            }
        }
        (a, _) => problem(
            out,
            format!(
                "branches.parquet: job {} branch 0: {} stored, the re-run {}",
                r.job_id,
                if a.is_some() { "no start" } else { "a start" },
                if a.is_some() { "converges".to_string() } else { format!("does not ({})", again.end) }
            ),
        ),
    }
}

/// The points of one branch `b` to re-derive: all but branch 0's start with `all`, else
/// its special points, its last, a switched branch's start and [`DRAWN_PER_BRANCH`]
/// drawn regular ones.
fn pick(rows: &[BranchRow], b: u32, all: bool, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<usize> {
    let n = rows.len();
    let mut pick: Vec<usize> = (0..n)
        .filter(|&i| {
            let p = rows[i].point.as_ref();
            all || i + 1 == n || p.is_some_and(|p| p.special.is_some()) || (b > 0 && i == 0)
        })
        .filter(|&i| !(b == 0 && i == 0) && rows[i].point.is_some())
        .collect();
    if !all {
        let mut regular: Vec<usize> = (1..n).filter(|i| !pick.contains(i) && rows[*i].point.is_some()).collect();
        for _ in 0..DRAWN_PER_BRANCH.min(regular.len()) {
            let k = (rng.next_u64() % regular.len() as u64) as usize;
            pick.push(regular.swap_remove(k));
        }
        pick.sort_unstable();
    }
    pick
}

/// Re-derives point `i` of job `r`'s branch `b` from what the stored rows keep; whether
/// it is a located point.
fn derive(plan: &Plan, branches: &Branches, (r, b, i): (&JobResult, u32, usize)) -> Result<bool, String> {
    let job = plan.job(r.job_id);
    let cont = job.continuation.as_ref().ok_or("the plan continues no branch from this job")?;
    let rows = &branches[&(r.job_id, b)];
    let row = &rows[i];
    let stored = row.point.as_ref().expect("picked rows hold points");
    let sh = row.shooting.ok_or("a point without its shooting")?;
    let lineage = match (stored.base, row.parent) {
        (Some(base), _) => {
            let bp = rows.get(base).and_then(|r| r.point.as_ref()).ok_or(format!("its base {base} is not a stored point"))?;
            Lineage::From(bp)
        }
        (None, Some((pb, pp))) => {
            let parent = branches.get(&(r.job_id, pb)).ok_or(format!("its parent branch {pb} is not stored"))?;
            let prow = parent.get(pp as usize).ok_or(format!("its parent point {pp} is not stored"))?;
            let doubling = prow.point.as_ref().ok_or("its parent point holds no orbit")?;
            Lineage::Switched { doubling, parent: prow.shooting.ok_or("its parent holds no shooting")? }
        }
        (None, None) => return Err("a point after the start with no base".into()),
    };
    let again = point_of(&job, r, cont, &sh, lineage, stored)?;
    same_bits(stored, &again)?;
    Ok(!matches!(stored.special, None | Some(Special::Start) | Some(Special::End)))
}

/// Checks the branches of the re-run jobs `results` against `stored` (the stored rows of
/// those jobs): every start against the re-run's, then the sampled points re-derived
/// (on `threads` threads). Returns the summary line and the stored branches.
pub(super) fn check(
    plan: &Plan,
    results: &[JobResult],
    stored: Option<&RecordBatch>,
    all: bool,
    seed: u64,
    threads: usize,
    out: &mut Outcome,
) -> (String, Branches) {
    if plan.spec.continuation.is_none() {
        return (String::new(), Branches::new());
    }
    let rows = match stored.map(read).transpose() {
        Ok(r) => r.unwrap_or_default(),
        Err(e) => {
            out.problems.push(format!("branches.parquet: {e}"));
            return (String::new(), Branches::new());
        }
    };
    let branches = by_branch(rows);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut work: Vec<(&JobResult, u32, usize)> = Vec::new();
    let mut starts = 0;
    for r in results {
        if plan.job(r.job_id).continuation.is_none() {
            if branches.keys().any(|k| k.0 == r.job_id) {
                problem(
                    out,
                    format!("branches.parquet: job {} holds branch rows, but the plan continues no branch from it", r.job_id),
                );
            }
            continue;
        }
        let Some(rows) = branches.get(&(r.job_id, 0)) else {
            problem(out, format!("branches.parquet: job {} has no branch rows; its re-run has a branch", r.job_id));
            continue;
        };
        starts += 1;
        compare_start(r, rows, out);
        for ((_, b), rows) in branches.range((r.job_id, 0)..=(r.job_id, u32::MAX)) {
            work.extend(pick(rows, *b, all, &mut rng).into_iter().map(|i| (r, *b, i)));
        }
    }
    let one = |&(r, b, i): &(&JobResult, u32, usize)| derive(plan, &branches, (r, b, i));
    let results: Vec<Result<bool, String>> = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        Ok(pool) => {
            use rayon::prelude::*;
            pool.install(|| work.par_iter().map(one).collect())
        }
        Err(_) => work.iter().map(one).collect(),
    };
    let mut located = 0;
    for ((r, b, i), res) in work.iter().zip(&results) {
        match res {
            Ok(s) => located += usize::from(*s),
            Err(e) => problem(
                out,
                format!("branches.parquet: job {} branch {b} point {i}: {e} when re-derived from what its row keeps", r.job_id),
            ),
        }
    }
    let total: usize = branches.values().map(Vec::len).sum();
    out.values += work.len() as u64;
    let line = format!(
        "branches  {starts} starts re-run; {} of {total} points re-derived from their bases ({located} located){}",
        work.len(),
        if results.iter().all(Result::is_ok) { " bit for bit" } else { "; NOT ALL the same" }
    );
    (line, branches)
}
