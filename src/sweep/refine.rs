//! Refinement (issue 24): the jobs of levels 1 … K of a `[refine]` spec, planned from the
//! stored rows of the levels before them.
//!
//! The refined axes (the first one or two, ranges) live on a lattice `scale = 2^K` times
//! finer than the grid: level-0 value `i` sits at lattice position `i·scale`. A chart is
//! one combination of the other axes and one sweep direction; each is refined on its own.
//! Level k+1 adds, in every chart,
//! - 1-D: the midpoint of every pair of neighbouring computed points whose rows differ
//!   on `on` (by induction such a pair is an interval of level k);
//! - 2-D: for every cell made at level k (level 0: the grid's cells) whose four corners
//!   do not all agree, its centre and edge midpoints, those not yet computed; the cell's
//!   four quarters are level k+1's cells.
//!
//! New points are numbered after every earlier job, ordered by (chart, axis-0 position,
//! axis-1 position). With `seed_from_previous` a new point starts from the final state
//! and period of the computed point on the side its chain comes from: along axis 0 the
//! end of its interval (or cell) the chain reaches first, along axis 1 the lower end.
//! Everything here is a pure function of the spec and the rows, so it does not depend on
//! threads, lanes, shards or interruption, and `verify` re-derives it.

use super::check::Checked;
use super::plan::Plan;
use super::shard::Units;
use super::spec::{OnRule, Refine};
use crate::job::Seed;
use crate::model::N_STATE;
use crate::store::dir::ResultsDir;
use crate::store::{job_ids, read_batches, StoreError};
use arrow_array::{Array, BooleanArray, Float64Array, ListArray, RecordBatch, StringArray, UInt32Array, UInt64Array};
use std::collections::{BTreeSet, HashMap};
use std::path::Path;

/// One job of a refinement level.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// the chart: `half · rest + r`, `r` the index of the other axes' combination
    pub chart: u64,
    /// lattice position on the refined axes (the second 0 in 1-D)
    pub pos: [u64; 2],
    /// the job whose end it starts from (`seed_from_previous`), and that end
    pub seed: Option<(u64, Seed)>,
}

/// The jobs one level added, numbered from `start`.
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// the first job id of the level
    pub start: u64,
    /// its points in job-id order
    pub points: Vec<Point>,
}

/// The lattice of a refined plan: sizes only (a pure function of the spec).
#[derive(Debug, Clone, Copy)]
pub struct Lattice {
    /// 1 or 2 refined axes
    pub dims: usize,
    /// 2^levels lattice steps per grid step
    pub scale: u64,
    /// level-0 lengths of the refined axes (1 for an absent second)
    pub n: [u64; 2],
    /// combinations of the other axes
    pub rest: u64,
    /// charts: `rest` per sweep direction
    pub charts: u64,
}

impl Lattice {
    /// The lattice of `plan`'s `[refine]`.
    pub fn of(plan: &Plan, r: &Refine) -> Lattice {
        let lens = plan.lens();
        let n = [lens[0], if r.dims == 2 { lens[1] } else { 1 }];
        let rest: u64 = lens[r.dims..].iter().product();
        let halves = if plan.spec.both_directions { 2 } else { 1 };
        Lattice { dims: r.dims, scale: 1 << r.levels, n, rest, charts: rest * halves }
    }
    /// Lattice positions along refined axis `a`.
    pub fn extent(&self, a: usize) -> u64 {
        (self.n[a] - 1) * self.scale + 1
    }
    /// The chart and lattice position of level-0 job `id`.
    pub fn level0(&self, plan: &Plan, id: u64) -> (u64, [u64; 2]) {
        let grid = self.n[0] * self.n[1] * self.rest;
        let (half, local) = (id / grid, id % grid);
        let (cell, r) = (local / self.rest, local % self.rest);
        let _ = plan;
        (half * self.rest + r, [cell / self.n[1] * self.scale, cell % self.n[1] * self.scale])
    }
    /// The level-0 job at a chart and a position that is a multiple of `scale`.
    fn level0_id(&self, chart: u64, pos: [u64; 2]) -> u64 {
        let grid = self.n[0] * self.n[1] * self.rest;
        let (half, r) = (chart / self.rest, chart % self.rest);
        half * grid + ((pos[0] / self.scale) * self.n[1] + pos[1] / self.scale) * self.rest + r
    }
    /// The most jobs every level together could add to the grid's (every interval or cell
    /// halved `levels` times), saturating.
    pub fn worst_case(&self) -> u128 {
        let per: u128 = (0..self.dims).map(|a| self.extent(a) as u128).product();
        per.saturating_mul(self.charts as u128)
    }
}

/// A runs column's value as a boundary test sees it.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    /// null (or NaN against a threshold)
    Null,
    /// a string
    Str(String),
    /// an integer
    Int(u64),
    /// a boolean, or a side of a threshold
    Bool(bool),
}

/// What refinement reads from one stored row: its verdict on `on` and its end.
#[derive(Debug, Clone)]
pub struct Verdict {
    /// one cell per rule of `on`
    pub key: Vec<Cell>,
    /// the final state and period (the seed it hands on)
    pub end: Option<Seed>,
}

/// The verdicts of the stored rows, by job id.
pub type Verdicts = HashMap<u64, Verdict>;

/// Reads the verdicts of runs batches (parts or a compacted table).
pub fn read_verdicts(
    batches: impl Iterator<Item = Result<RecordBatch, StoreError>>,
    on: &[OnRule],
    out: &mut Verdicts,
) -> Result<(), String> {
    for b in batches {
        let b = b.map_err(|e| e.message)?;
        let ids = job_ids(&b)?;
        let cols: Vec<_> = on
            .iter()
            .map(|r| {
                b.column_by_name(r.column()).ok_or_else(|| format!("runs table: no column {} (named by [refine] on)", r.column()))
            })
            .collect::<Result<_, _>>()?;
        let fin = b.column_by_name("final_state").and_then(|c| c.as_any().downcast_ref::<ListArray>());
        let fin_p = b.column_by_name("final_period").and_then(|c| c.as_any().downcast_ref::<UInt64Array>());
        for i in 0..b.num_rows() {
            let key = on.iter().zip(&cols).map(|(r, c)| cell(r, c.as_ref(), i)).collect();
            let end = match (fin, fin_p) {
                (Some(f), Some(p)) if f.is_valid(i) => {
                    let v = f.value(i);
                    v.as_any()
                        .downcast_ref::<Float64Array>()
                        .filter(|v| v.len() == N_STATE)
                        .map(|v| Seed { state: std::array::from_fn(|k| v.value(k)), period: p.value(i) })
                }
                _ => None,
            };
            out.insert(ids.value(i), Verdict { key, end });
        }
    }
    Ok(())
}

/// Reads the verdicts of a compacted runs table.
pub fn read_table(path: &Path, on: &[OnRule]) -> Result<Verdicts, String> {
    let mut v = Verdicts::new();
    read_verdicts(read_batches(path, 65_536).map_err(|e| e.message)?, on, &mut v)?;
    Ok(v)
}

fn cell(rule: &OnRule, c: &dyn Array, i: usize) -> Cell {
    if c.is_null(i) {
        return Cell::Null;
    }
    let a = c.as_any();
    match rule {
        OnRule::Above { above, .. } => match a.downcast_ref::<Float64Array>().map(|x| x.value(i)) {
            Some(x) if !x.is_nan() => Cell::Bool(x > *above),
            _ => Cell::Null,
        },
        OnRule::Column(_) => {
            if let Some(s) = a.downcast_ref::<StringArray>() {
                Cell::Str(s.value(i).to_string())
            } else if let Some(x) = a.downcast_ref::<UInt32Array>() {
                Cell::Int(x.value(i) as u64)
            } else if let Some(x) = a.downcast_ref::<UInt64Array>() {
                Cell::Int(x.value(i))
            } else if let Some(x) = a.downcast_ref::<BooleanArray>() {
                Cell::Bool(x.value(i))
            } else {
                Cell::Null
            }
        }
    }
}

/// The refinement levels the rows determine.
#[derive(Debug, Clone)]
pub struct Derived {
    /// levels 1, 2, … whose jobs the rows of the levels before them determine
    pub levels: Vec<Level>,
    /// the first level with a job the rows do not hold (0: the grid itself), or `None`
    /// when every planned job is there and no further level adds one
    pub incomplete: Option<u32>,
}

/// Plans levels 1 … `upto` (at most `[refine] levels`) from `rows`, as far as the rows
/// allow: a level is planned once every job of the levels before it has a row. `plan`
/// is the level-0 plan. A level that adds nothing ends the refinement.
pub fn derive(plan: &Plan, rows: &Verdicts, upto: u32) -> Result<Derived, String> {
    let r = plan.spec.refine.as_ref().expect("derive is called for [refine] specs");
    let lat = Lattice::of(plan, r);
    // computed points: (chart, p0, p1) → job id
    let mut at: HashMap<(u64, u64, u64), u64> = HashMap::with_capacity(plan.count as usize * 2);
    for id in 0..plan.count {
        let (c, p) = lat.level0(plan, id);
        at.insert((c, p[0], p[1]), id);
    }
    let missing = |ids: std::ops::Range<u64>| ids.clone().any(|id| !rows.contains_key(&id));
    if missing(0..plan.count) {
        return Ok(Derived { levels: Vec::new(), incomplete: Some(0) });
    }
    let key = |id: u64| &rows[&id].key;
    // 2-D: the cells made by the last level, as (chart, corner p0, corner p1)
    let mut cells: Vec<(u64, u64, u64)> = Vec::new();
    if lat.dims == 2 {
        for c in 0..lat.charts {
            for i in 0..lat.n[0] - 1 {
                for j in 0..lat.n[1] - 1 {
                    cells.push((c, i * lat.scale, j * lat.scale));
                }
            }
        }
    }
    let mut levels: Vec<Level> = Vec::new();
    let mut next_id = plan.count;
    let mut h = lat.scale;
    for level in 1..=upto.min(r.levels) {
        let g = h / 2;
        let mut new: BTreeSet<(u64, u64, u64)> = BTreeSet::new();
        if lat.dims == 1 {
            let mut by_chart: Vec<Vec<(u64, u64)>> = vec![Vec::new(); lat.charts as usize];
            for (&(c, p0, _), &id) in &at {
                by_chart[c as usize].push((p0, id));
            }
            for (c, pts) in by_chart.iter_mut().enumerate() {
                pts.sort_unstable();
                for w in pts.windows(2) {
                    let ((a, ia), (b, ib)) = (w[0], w[1]);
                    if b - a >= 2 && key(ia) != key(ib) {
                        new.insert((c as u64, (a + b) / 2, 0));
                    }
                }
            }
        } else {
            let mut next_cells = Vec::new();
            for &(c, x, y) in &cells {
                let corners = [(x, y), (x + h, y), (x, y + h), (x + h, y + h)].map(|(a, b)| at[&(c, a, b)]);
                if corners.iter().all(|&id| key(id) == key(corners[0])) {
                    continue;
                }
                for (a, b) in [(x + g, y), (x, y + g), (x + g, y + g), (x + h, y + g), (x + g, y + h)] {
                    if !at.contains_key(&(c, a, b)) {
                        new.insert((c, a, b));
                    }
                }
                next_cells.extend([(c, x, y), (c, x + g, y), (c, x, y + g), (c, x + g, y + g)]);
            }
            cells = next_cells;
        }
        if new.is_empty() {
            return Ok(Derived { levels, incomplete: None });
        }
        let reversed = |c: u64| plan.spec.both_directions && c >= lat.rest;
        let mut points = Vec::with_capacity(new.len());
        for (i, &(c, p0, p1)) in new.iter().enumerate() {
            let seed = plan.spec.seed_from_previous.then(|| {
                // the side the chain comes from along axis 0, the lower side along axis 1
                let s0 = if p0 % h == 0 {
                    p0
                } else if reversed(c) {
                    p0 + g
                } else {
                    p0 - g
                };
                let s1 = if p1 % h == 0 { p1 } else { p1 - g };
                at[&(c, s0, s1)]
            });
            let seed = match seed {
                None => None,
                Some(from) => rows[&from].end.map(|e| (from, e)),
            };
            points.push(Point { chart: c, pos: [p0, p1], seed });
            at.insert((c, p0, p1), next_id + i as u64);
        }
        let start = next_id;
        next_id += points.len() as u64;
        if next_id > super::plan::MAX_JOBS {
            return Err(format!("level {level} would bring the run to {next_id} jobs, more than 10^9; lower [refine] levels"));
        }
        levels.push(Level { start, points });
        if missing(start..next_id) {
            return Ok(Derived { levels, incomplete: Some(level) });
        }
        h = g;
    }
    Ok(Derived { levels, incomplete: None })
}

/// The level-0 id of a lattice position that is on the grid (tests and plots).
pub fn grid_id(plan: &Plan, chart: u64, pos: [u64; 2]) -> Option<u64> {
    let r = plan.spec.refine.as_ref()?;
    let lat = Lattice::of(plan, r);
    (pos[0] % lat.scale == 0 && pos[1] % lat.scale == 0).then(|| lat.level0_id(chart, pos))
}

/// `--level k --base DIR`: the plan of level `level` (≥ 1), planned from `base`, a
/// whole run or merge of the same spec holding levels 0 … k−1 (what the previous level's
/// merge writes), checked against its manifest first. Returns the plan, holding levels
/// 1 … k (level k empty when the refinement ended before it), and the SHA-256 of the
/// base's manifest.json.
pub fn plan_level(
    plan: &Plan,
    base: &Path,
    level: u32,
    stop: &dyn Fn() -> Option<i32>,
) -> Result<(Plan, String), super::RunError> {
    use super::check::{check_dir, hash_file, CheckError};
    use super::RunError;
    let Some(r) = plan.spec.refine.as_ref() else {
        return Err(RunError::Usage("--level: the spec has no [refine] table; --level runs one refinement level".into()));
    };
    if level == 0 || level > r.levels {
        return Err(RunError::Usage(format!(
            "--level {level}: the spec's [refine] levels = {}: allowed 1 … {}",
            r.levels, r.levels
        )));
    }
    let checked = match check_dir(base, stop) {
        Ok(c) => c,
        Err(CheckError::Usage(m)) => return Err(RunError::Usage(format!("--base: {m}"))),
        Err(CheckError::Interrupted(signal)) => return Err(RunError::Interrupted { signal, done: 0, total: 0 }),
    };
    if !checked.problems.is_empty() {
        return Err(RunError::Damaged(checked.refusal(base, "no level was planned from it")));
    }
    let m = &checked.manifest;
    if m.spec_hash != plan.spec.hash {
        return Err(RunError::Usage(format!(
            "--base {}: results of another spec (hash {}…)",
            base.display(),
            &m.spec_hash[..12.min(m.spec_hash.len())]
        )));
    }
    let have = m.levels.as_ref().map_or(0, |l| l.len() as u32);
    // levels 0 … k−1, or fewer when the refinement ended before (no level pending): then
    // level k adds nothing
    let ended = have > 0 && have < level && checked.pending.is_none();
    if m.shard.is_some() || !(have == level || ended) {
        return Err(RunError::Usage(format!(
            "--base {}: holds {} (levels 0 … {}); --level {level} needs the merge of levels 0 … {} (gearsweep merge of the base and the level-{} shards)",
            base.display(),
            if m.shard.is_some() { "one shard" } else { "a whole run" },
            have.saturating_sub(1),
            level - 1,
            level - 1
        )));
    }
    let rows =
        read_table(&ResultsDir::new(base).runs(), &r.on).map_err(|e| RunError::Usage(format!("{}: {e}", base.display())))?;
    let plan0 = plan.with_levels(Vec::new());
    let mut levels = derive(&plan0, &rows, level).map_err(RunError::Usage)?.levels;
    let start = plan0.with_levels(levels.clone()).total();
    while levels.len() < level as usize {
        levels.push(Level { start, points: Vec::new() });
    }
    let sha = match hash_file(&base.join(crate::store::manifest::Manifest::FILE), stop) {
        Ok(Ok((_, h))) => h,
        Ok(Err(e)) => return Err(RunError::Usage(format!("{}: {e}", base.display()))),
        Err(CheckError::Interrupted(signal)) => return Err(RunError::Interrupted { signal, done: 0, total: 0 }),
        Err(CheckError::Usage(m)) => return Err(RunError::Usage(m)),
    };
    Ok((plan0.with_levels(levels), sha))
}

/// With `[refine]`: the plan of every level the stored rows plan, checked against the
/// manifest's `levels` (issue 24), and the jobs the directory must hold. A whole run
/// re-derives every level from its rows; a shard of level 0 holds the grid's share; a
/// shard of level k ≥ 1 holds that level's share of the counts it records (its points
/// are re-derived when it is merged with its base). Without `[refine]`: the plan as is.
pub(super) fn checked_levels(dir: &Path, plan: Plan, shard: Option<(u64, u64)>, c: &mut Checked) -> Option<(Plan, Units)> {
    let m = &c.manifest;
    let Some(r) = plan.spec.refine.clone() else {
        if m.levels.is_some() || m.level.is_some() {
            c.problems.push("manifest.json: records refinement levels, but its spec has no [refine]".into());
            return None;
        }
        let units = Units::new(&plan, 0, shard);
        return Some((plan, units));
    };
    let Some(counts) = m.levels.clone().filter(|v| !v.is_empty() && v[0] == plan.count) else {
        c.problems.push(format!(
            "manifest.json: levels = {:?}, but a [refine] run records its jobs per level, level 0 = the grid's {}",
            m.levels, plan.count
        ));
        return None;
    };
    if counts.iter().sum::<u64>() != m.jobs || counts.len() > r.levels as usize + 1 {
        c.problems.push(format!(
            "manifest.json: levels = {counts:?} (at most {} levels after the grid), but jobs = {}",
            r.levels, m.jobs
        ));
        return None;
    }
    let last = counts.len() as u32 - 1;
    match (shard, m.level) {
        (Some(_), Some(k)) if k == last => {
            c.lines.push(format!("refine    a shard of level {k} of {}: levels 0 … {k} hold {counts:?} jobs", r.levels));
            let units = Units::from_counts(&plan, &counts, k, shard);
            return Some((plan, units));
        }
        (None, None) => {}
        _ => {
            c.problems.push(format!(
                "manifest.json: shard {:?} and level {:?} do not fit levels = {counts:?} (a shard runs the last level it records; a whole run has no level)",
                m.shard, m.level
            ));
            return None;
        }
    }
    let rd = ResultsDir::new(dir);
    let rows = if rd.runs().exists() {
        match read_table(&rd.runs(), &r.on) {
            Ok(v) => v,
            Err(e) => {
                c.problems.push(format!("runs.parquet: {e}"));
                return None;
            }
        }
    } else {
        Default::default()
    };
    let derived = match derive(&plan, &rows, r.levels) {
        Ok(d) => d,
        Err(e) => {
            c.problems.push(e);
            return None;
        }
    };
    let mut levels = derived.levels;
    let planned: Vec<u64> = std::iter::once(plan.count).chain(levels.iter().map(|l| l.points.len() as u64)).collect();
    let upto = (counts.len() - 1).min(levels.len());
    if planned[..=upto] != counts[..=upto] || counts.len() > planned.len() {
        c.problems.push(format!(
            "manifest.json: levels = {counts:?}, but the stored rows plan {planned:?} (refinement re-derived from runs.parquet)"
        ));
    }
    c.pending = (planned.len() > counts.len()).then(|| (counts.len() as u32, planned[counts.len()]));
    match c.pending {
        Some((k, n)) => c.lines.push(format!(
            "refine    levels 0 … {} re-derived from the rows: {:?} jobs; level {k} would add {n} more (a merge of the levels so far)",
            counts.len() - 1,
            &planned[..counts.len()]
        )),
        None => c.lines.push(format!(
            "refine    every level re-derived from the rows: {planned:?} jobs over levels 0 … {} of at most {}{}",
            planned.len() - 1,
            r.levels,
            if (planned.len() as u32) <= r.levels && derived.incomplete.is_none() { " (the last level added no point)" } else { "" }
        )),
    }
    levels.truncate(counts.len() - 1);
    let plan = plan.with_levels(levels);
    let units = Units::new(&plan, 0, None);
    Some((plan, units))
}
