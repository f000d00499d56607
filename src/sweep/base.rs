//! `--level K --base DIR`: one refinement level planned from a base directory, a whole
//! run or merge of the same spec holding the levels before it, checked first.

use super::check::{check_dir, hash_file, CheckError};
use super::plan::Plan;
use super::refine::{derive, read_table, Level};
use super::RunError;
use crate::store::dir::ResultsDir;
use std::path::Path;

/// `--level k --base DIR`: the plan of level `level` (≥ 1), planned from `base`, a
/// whole run or merge of the same spec holding levels 0 … k−1 (what the previous level's
/// merge writes), checked against its manifest first. Returns the plan, holding levels
/// 1 … k (level k empty when the refinement ended before it), and the SHA-256 of the
/// base's manifest.json. `by_merge`: for `merge`, whose messages name the base and the
/// level, not the flags of `run` it does not have.
pub fn plan_level(
    plan: &Plan,
    base: &Path,
    level: u32,
    by_merge: bool,
    stop: &dyn Fn() -> Option<i32>,
) -> Result<(Plan, String), RunError> {
    let (base_is, level_is) = if by_merge { ("the base", "level") } else { ("--base", "--level") };
    let Some(r) = plan.spec.refine.as_ref() else {
        return Err(RunError::Usage("--level: the spec has no [refine] table; --level runs one refinement level".into()));
    };
    if level == 0 || level > r.levels {
        return Err(RunError::Usage(format!(
            "{level_is} {level}: the spec's [refine] levels = {}: allowed 1 … {}",
            r.levels, r.levels
        )));
    }
    let checked = match check_dir(base, stop) {
        Ok(c) => c,
        Err(CheckError::Usage(m)) => return Err(RunError::Usage(format!("{base_is}: {m}"))),
        Err(CheckError::Interrupted(signal)) => return Err(RunError::Interrupted { signal, done: 0, total: 0 }),
    };
    if !checked.problems.is_empty() {
        return Err(RunError::Damaged(checked.refusal(base, "no level was planned from it")));
    }
    let m = &checked.manifest;
    if m.spec_hash != plan.spec.hash {
        return Err(RunError::Usage(format!(
            "{base_is} {}: results of another spec (hash {}…)",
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
            "{base_is} {}: holds {} (levels 0 … {}); {level_is} {level} needs the merge of levels 0 … {} (gearsweep merge of the base and the level-{} shards)",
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
