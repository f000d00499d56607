//! Tables in run order: compaction of a run's parts into one file per table, and the
//! k-way merge of shards that `merge` runs, both holding one batch per input; and the
//! status counts of a finished runs table.

use super::RunError;
use crate::store::dir::ResultsDir;
use crate::store::rows::TABLES;
use crate::store::view::View;
use crate::store::{job_ids, read_batches, read_parquet, StoreError, TableWriter};
use arrow_array::RecordBatch;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Writes the committed parts of every table under `parts` into one file per table in
/// `out`, in run order: group by group (see [`compaction_groups`]), one batch per part
/// in memory at a time.
pub(super) fn compact_dir(
    dir: &ResultsDir,
    meta: &[(String, String)],
    groups: &[Vec<u64>],
    key: &dyn Fn(u64) -> (u64, u64),
) -> Result<(), RunError> {
    for t in TABLES {
        let mut m = meta.to_vec();
        m.push(("table".into(), t.into()));
        let mut w = TableWriter::new(&dir.table(t), &m);
        for g in groups {
            let files: Vec<PathBuf> = g.iter().map(|&seq| dir.part(seq, t)).filter(|p| p.exists()).collect();
            if files.len() == 1 {
                for b in read_batches(&files[0], 8192)? {
                    w.append(&b?)?;
                }
            } else if !files.is_empty() {
                merge_sources(&mut w, &files, dir.path(), key, None, &|| None)?;
            }
        }
        w.finish()?;
    }
    Ok(())
}

/// One input of a merge: a table read batch by batch with a row cursor.
struct MergeSource<I> {
    batches: I,
    batch: Option<RecordBatch>,
    row: usize,
}

impl<I: Iterator<Item = Result<RecordBatch, StoreError>>> MergeSource<I> {
    fn advance(&mut self) -> Result<(), StoreError> {
        while self.batch.as_ref().is_none_or(|b| self.row >= b.num_rows()) {
            match self.batches.next() {
                Some(b) => {
                    self.batch = Some(b?);
                    self.row = 0;
                }
                None => {
                    self.batch = None;
                    return Ok(());
                }
            }
        }
        Ok(())
    }
}

/// Checks the runs rows of a merge as they stream by: input `i` may hold only the jobs
/// of its own shard, and no job may appear twice.
pub(super) type Verify<'a> = &'a dyn Fn(usize, u64) -> Result<(), RunError>;

/// Merges tables that are each in run order into one in run order: a k-way merge that
/// holds one batch per input. With `verify` (the runs table) keys must increase
/// strictly. Stops with `Interrupted` once `stop` reports a signal.
pub(super) fn merge_table(
    inputs: &[PathBuf],
    out: &Path,
    meta: &[(String, String)],
    key: &dyn Fn(u64) -> (u64, u64),
    verify: Option<Verify>,
    stop: &dyn Fn() -> Option<i32>,
) -> Result<(), RunError> {
    let mut w = TableWriter::new(out, meta);
    merge_sources(&mut w, inputs, out, key, verify, stop)?;
    w.finish()?;
    Ok(())
}

/// The k-way merge of [`merge_table`] into an open writer.
fn merge_sources(
    w: &mut TableWriter,
    inputs: &[PathBuf],
    out: &Path,
    key: &dyn Fn(u64) -> (u64, u64),
    verify: Option<Verify>,
    stop: &dyn Fn() -> Option<i32>,
) -> Result<(), RunError> {
    let mut sources = Vec::new();
    for p in inputs {
        let mut s = MergeSource { batches: read_batches(p, 8192)?, batch: None, row: 0 };
        s.advance()?;
        sources.push(s);
    }
    let mut pending: Vec<RecordBatch> = Vec::new();
    let mut pending_rows = 0;
    let mut last: Option<(u64, u64)> = None;
    let flush = |w: &mut TableWriter, pending: &mut Vec<RecordBatch>| -> Result<(), StoreError> {
        if let Some(first) = pending.first() {
            let all =
                arrow_select::concat::concat_batches(&first.schema(), pending.iter()).map_err(|e| StoreError::at(out, e))?;
            w.append(&all)?;
        }
        pending.clear();
        Ok(())
    };
    loop {
        if let Some(signal) = stop() {
            return Err(RunError::Interrupted { signal, done: 0, total: 0 });
        }
        let mut live: Vec<(usize, (u64, u64))> = Vec::new();
        for (i, s) in sources.iter().enumerate() {
            if let Some(b) = &s.batch {
                live.push((i, key(job_ids(b).map_err(|m| StoreError::at(out, m))?.value(s.row))));
            }
        }
        let Some(&(best, _)) = live.iter().min_by_key(|(_, k)| *k) else { break };
        let bound = live.iter().filter(|(i, _)| *i != best).map(|(_, k)| *k).min();
        let s = &mut sources[best];
        let b = s.batch.clone().expect("live source");
        let ids = job_ids(&b).map_err(|m| StoreError::at(out, m))?;
        let mut end = s.row;
        while end < b.num_rows() && bound.is_none_or(|bd| key(ids.value(end)) < bd) {
            if let Some(v) = verify {
                let k = key(ids.value(end));
                if last.is_some_and(|l| k <= l) {
                    return Err(RunError::Usage(format!(
                        "{}: job {} appears twice among the merged directories",
                        inputs[best].display(),
                        ids.value(end)
                    )));
                }
                last = Some(k);
                v(best, ids.value(end))?;
            }
            end += 1;
        }
        if end == s.row {
            // equal keys in two inputs: a job twice (only the runs table is verified)
            end += 1;
            if verify.is_some() {
                return Err(RunError::Usage(format!(
                    "{}: job {} appears twice among the merged directories",
                    inputs[best].display(),
                    ids.value(s.row)
                )));
            }
        }
        pending.push(b.slice(s.row, end - s.row));
        pending_rows += end - s.row;
        s.row = end;
        s.advance()?;
        if pending_rows >= 8192 {
            flush(w, &mut pending)?;
            pending_rows = 0;
        }
    }
    flush(w, &mut pending)?;
    Ok(())
}

/// Adds the status counts of a runs table.
pub fn status_counts(runs: &Path, counts: &mut BTreeMap<String, u64>) -> Result<(), StoreError> {
    let (b, _) = read_parquet(runs)?;
    let col = View::runs(&b).str("status").map_err(|m| StoreError::at(runs, m))?;
    for s in col.iter().flatten() {
        *counts.entry(s.to_string()).or_default() += 1;
    }
    Ok(())
}
