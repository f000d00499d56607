//! The tables a whole run derives from its own rows, derived again: `bifurcations.parquet`
//! from the runs rows, and a basin map's `attractor` column from the runs and poincare
//! rows. A checksum only says a file is the one the manifest records, and a manifest can
//! be re-stamped; these are pure functions of the rows, so every reader that checks a
//! directory derives them again and compares bit for bit.

use super::found::Checked;
use crate::store::dir::ResultsDir;
use crate::store::rows::DERIVED;
use crate::store::view::View;
use crate::store::{read_batches, read_parquet, StoreError};
use crate::sweep::plan::Plan;
use arrow_array::Array;

/// Both checks, for a whole run (a shard's lines are not whole, so it derives nothing).
pub(super) fn check_derived(rd: &ResultsDir, plan: &Plan, c: &mut Checked) {
    if c.manifest.shard.is_some() || !rd.runs().exists() {
        return;
    }
    check_bifurcations(rd, plan, c);
    if plan.has_initial_axes() {
        check_attractors(rd, plan, c);
    }
}

/// `bifurcations.parquet` against the table derived again from the stored runs rows: the
/// same rows, bit for bit. A whole run of this engine always writes it (empty when no
/// line has a transition), so its absence is damage.
fn check_bifurcations(rd: &ResultsDir, plan: &Plan, c: &mut Checked) {
    let path = rd.table(DERIVED);
    let file = format!("{DERIVED}.parquet");
    let recorded = c.manifest.files.iter().flatten().any(|f| f.path == file);
    if !path.exists() {
        if !recorded {
            c.problems.push(format!(
                "{file}: missing, and manifest.json does not record it; every whole run of gearsweep writes it (empty when no line has a transition), so the directory was changed (or written by a gearsweep from before 2026-12-17: run its spec again with this one)"
            ));
        }
        return; // a recorded file that is missing is named by the files step
    }
    let again =
        crate::sweep::bifurcations::derive(&plan.spec, &rd.runs()).and_then(|t| t.batch().map_err(|e| StoreError::at(&path, e)));
    match (read_parquet(&path), again) {
        (Ok((stored, _)), Ok(again)) => {
            if stored.columns() == again.columns() && stored.schema().fields() == again.schema().fields() {
                c.lines.push(format!("bifurcations the {} transitions follow from the stored runs rows", stored.num_rows()));
            } else {
                c.problems.push(format!(
                    "{file}: its {} rows differ from the {} transitions the stored runs rows give (gearsweep bifurcations DIR --derive lists those)",
                    stored.num_rows(),
                    again.num_rows()
                ));
            }
        }
        (Err(e), _) | (_, Err(e)) => c.problems.push(format!("{file}: cannot be derived again: {e}")),
    }
}

/// A basin map's `attractor` column against the numbers recomputed from the stored
/// runs and poincare tables.
fn check_attractors(rd: &ResultsDir, plan: &Plan, c: &mut Checked) {
    let stored = (|| -> Result<Vec<(u64, Option<u32>)>, StoreError> {
        let mut v = Vec::new();
        for b in read_batches(&rd.runs(), 8192)? {
            let b = b?;
            let view = View::runs(&b);
            let ids = view.u64("job_id").map_err(|m| StoreError::at(&rd.runs(), m))?;
            let a = view.u32("attractor").map_err(|m| StoreError::at(&rd.runs(), m))?;
            v.extend((0..b.num_rows()).map(|i| (ids.value(i), a.is_valid(i).then(|| a.value(i)))));
        }
        Ok(v)
    })();
    let again = crate::sweep::basin::attractors(plan, &rd.runs(), &rd.table("poincare"));
    match (stored, again) {
        (Ok(stored), Ok(again)) => {
            let wrong: Vec<u64> = stored.iter().filter(|(id, a)| again.get(id) != Some(a)).map(|(id, _)| *id).collect();
            if wrong.is_empty() {
                c.lines.push(format!(
                    "basins    the attractor numbers of all {} jobs follow from the stored Poincaré sets",
                    stored.len()
                ));
            } else {
                c.problems.push(format!(
                    "runs.parquet: the attractor numbers of {} jobs (first: job {}) differ from those the stored Poincaré sets give",
                    wrong.len(),
                    wrong[0]
                ));
            }
        }
        (Err(e), _) | (_, Err(e)) => c.problems.push(format!("the attractor column cannot be checked: {e}")),
    }
}
