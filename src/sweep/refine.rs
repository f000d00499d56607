//! Refinement: the jobs of levels 1 … K of a `[refine]` spec, planned from the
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

pub use super::lattice::{Lattice, Level, Point};
use super::plan::Plan;
use crate::job::Seed;
use crate::model::N_STATE;
use crate::spec::OnRule;
use crate::store::view::View;
use crate::store::{read_batches, StoreError};
use arrow_array::{Array, BooleanArray, Float64Array, RecordBatch, StringArray, UInt32Array, UInt64Array};
use std::collections::{BTreeSet, HashMap};
use std::path::Path;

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
        let v = View::runs(&b);
        let ids = v.u64("job_id")?;
        let cols: Vec<_> = on
            .iter()
            .map(|r| {
                b.column_by_name(r.column()).ok_or_else(|| format!("runs table: no column {} (named by [refine] on)", r.column()))
            })
            .collect::<Result<_, _>>()?;
        let fin = v.list_opt("final_state");
        let fin_p = v.u64_opt("final_period");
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
    let lat = plan.lattice();
    // computed points: (chart, p0, p1) → job id
    let mut at: HashMap<(u64, u64, u64), u64> = HashMap::with_capacity(plan.count as usize * 2);
    for id in 0..plan.count {
        let (c, p) = lat.level0(id);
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
