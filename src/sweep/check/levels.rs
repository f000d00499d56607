//! `[refine]`: the levels a directory's rows plan, against its manifest.

use super::found::Checked;
use crate::store::dir::ResultsDir;
use crate::sweep::plan::Plan;
use crate::sweep::refine::{derive, read_table};
use crate::sweep::shard::Units;
use std::path::Path;

/// With `[refine]`: the plan of every level the stored rows plan, checked against the
/// manifest's `levels`, and the jobs the directory must hold. A whole run
/// re-derives every level from its rows; a shard of level 0 holds the grid's share; a
/// shard of level k ≥ 1 holds that level's share of the counts it records (its points
/// are re-derived when it is merged with its base). Without `[refine]`: the plan as is.
pub(crate) fn checked_levels(dir: &Path, plan: Plan, shard: Option<(u64, u64)>, c: &mut Checked) -> Option<(Plan, Units)> {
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
