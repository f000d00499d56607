//! Grid → jobs: the Cartesian product of the axes, first axis slowest, job ids 0 … N−1
//! in that order. Jobs are generated on demand from their id, so a plan of any size
//! costs nothing to hold.

use super::lattice::{Lattice, Level, Point};
use crate::job::{Direction, JobInput, ReferencePoint};
use crate::model::{initial_state, Params, RunSettings, State};
use crate::spec::{initial_index, is_run_axis, Spec, SpecError};
use std::sync::Arc;

/// Plans above this many jobs need `--force`.
pub const MAX_JOBS_WITHOUT_FORCE: u64 = 10_000_000;
/// No plan may exceed this many jobs, even with `--force` (an overnight sweep is
/// 10⁴–10⁵; 10⁹ default jobs are about eight core-years).
pub const MAX_JOBS: u64 = 1_000_000_000;

/// A validated plan of jobs for one spec.
#[derive(Debug, Clone)]
pub struct Plan {
    /// the spec the plan expands
    pub spec: Spec,
    lens: Vec<u64>,
    /// jobs of one direction: the product of the axis lengths
    grid: u64,
    /// number of jobs of the grid (twice `grid` with `direction = "both"`: the reversed
    /// chains' jobs are `grid` … `2·grid − 1`); with `[refine]`, of level 0
    pub count: u64,
    /// `[refine]`: the levels 1, 2, … planned so far from stored rows
    levels: Arc<Vec<Level>>,
}

impl Plan {
    /// Expands and validates every job of the spec (all values and their combinations).
    pub fn new(spec: Spec, force: bool) -> Result<Plan, SpecError> {
        let lens: Vec<u64> = spec.axes.iter().map(|a| a.len() as u64).collect();
        let sweeps: u64 = if spec.both_directions { 2 } else { 1 };
        let count = lens.iter().try_fold(sweeps, |acc, &l| acc.checked_mul(l));
        let file = spec.path.display().to_string();
        let err = |message: String| SpecError { file: file.clone(), message };
        let count = match count {
            Some(c) if c <= MAX_JOBS => c,
            _ => {
                let shown = count.map(|c| c.to_string()).unwrap_or_else(|| "more than 2^64".into());
                return Err(err(format!(
                    "the grid has {shown} jobs; at most 10^9 in one spec, even with --force: split the grid into several specs"
                )));
            }
        };
        if count > MAX_JOBS_WITHOUT_FORCE && !force {
            return Err(err(format!("the grid has {count} jobs, more than 10^7; pass --force to run it anyway")));
        }
        if let Some(r) = spec.refine.as_ref() {
            // the levels are planned from the rows as they come, so the bound is the worst
            // case up front: every interval (or cell) split at every level
            let worst = Lattice::new(&lens, spec.both_directions, r).worst_case();
            if worst > MAX_JOBS_WITHOUT_FORCE as u128 && !force {
                return Err(err(format!(
                    "[refine] levels = {}: if every interval splits at every level the run reaches {worst} jobs ({} of them on the grid), more than 10^7; lower levels, or pass --force to run it on the chance that fewer split{}",
                    r.levels,
                    count,
                    if worst > MAX_JOBS as u128 { " (a level that would bring the run past 10^9 jobs is refused when it is planned)" } else { "" }
                )));
            }
        }
        let plan = Plan { spec, lens, grid: count / sweeps, count, levels: Arc::new(Vec::new()) };
        let is_cross = |a: &crate::spec::Axis| a.columns.iter().any(|(n, _)| Params::CROSS_FIELDS.contains(&n.as_str()));
        // Every combination of the axes that set fields checked together (geometry, N_f
        // against γ): the same validation as [params] on each.
        let cross: Vec<usize> = (0..plan.spec.axes.len()).filter(|&a| is_cross(&plan.spec.axes[a])).collect();
        let cross_lens: Vec<u64> = cross.iter().map(|&a| plan.lens[a]).collect();
        let mut idx = vec![0usize; cross.len()];
        for combo in 0..if cross.is_empty() { 0 } else { cross_lens.iter().product::<u64>() } {
            // combo in the mixed radix of the cross axes, the last fastest
            let mut rem = combo;
            for c in (0..cross.len()).rev() {
                idx[c] = (rem % cross_lens[c]) as usize;
                rem /= cross_lens[c];
            }
            let mut p = plan.spec.params.clone();
            for (c, &a) in cross.iter().enumerate() {
                plan.apply_axis(&mut p, a, idx[c]);
            }
            if let Err(e) = plan.spec.run.validate(&p) {
                // a run setting wrong whatever the axes say is the setting's fault
                if plan.spec.run.validate(&plan.spec.params).err().as_ref() == Some(&e) {
                    return Err(err(format!("[run] {e}{}", plan.set_by_profile(&e))));
                }
            }
            if let Err(e) = p.validate().and_then(|()| plan.spec.run.validate(&p)) {
                let at: Vec<String> = cross
                    .iter()
                    .enumerate()
                    .map(|(c, &a)| {
                        let ax = &plan.spec.axes[a];
                        format!("{} = {}", ax.label, ax.columns[0].1[idx[c]])
                    })
                    .collect();
                return Err(err(format!("[grid] at {}: {e}", at.join(", "))));
            }
        }
        // Every value of every other axis on its own (their checks read one field), with
        // the run settings against each job's parameters. The cross fields take their
        // first combination, which passed above: [params] alone may hold a geometry that
        // no job runs (a module that only fits the r_0 values of the grid).
        let mut base = plan.spec.params.clone();
        for &a in &cross {
            plan.apply_axis(&mut base, a, 0);
        }
        if cross.is_empty() {
            base.validate_geometry().map_err(|e| err(format!("[params] {e}")))?;
        }
        for (ai, axis) in plan.spec.axes.iter().enumerate() {
            if is_cross(axis) {
                continue;
            }
            for i in 0..axis.len() {
                let mut p = base.clone();
                let mut r = plan.spec.run.clone();
                plan.apply_axis(&mut p, ai, i);
                plan.apply_run_axis(&mut r, ai, i);
                p.validate().map_err(|e| err(format!("[grid] {}: {e}", axis.label)))?;
                if let Err(e) = r.validate(&p) {
                    // a run setting wrong whatever the axis says is the setting's fault
                    if plan.spec.run.validate(&base).err().as_ref() == Some(&e) {
                        return Err(err(format!("[run] {e}{}", plan.set_by_profile(&e))));
                    }
                    return Err(err(format!("[grid] {} = {}: {e}", axis.label, axis.columns[0].1[i])));
                }
                // what one job holds in memory, with this axis's value
                plan.spec
                    .outputs
                    .check_size(plan.spec.system, &r)
                    .map_err(|m| err(format!("[grid] {} = {}: {m}", axis.label, axis.columns[0].1[i])))?;
            }
        }
        if plan.spec.axes.is_empty() {
            plan.spec.params.validate().map_err(|e| err(format!("[params] {e}")))?;
            plan.spec.run.validate(&plan.spec.params).map_err(|e| err(format!("[run] {e}{}", plan.set_by_profile(&e))))?;
        }
        // What one job holds in memory, before any is built (the run settings are valid).
        plan.spec.outputs.check_size(plan.spec.system, &plan.spec.run).map_err(|m| err(format!("[run] {m}")))?;
        Ok(plan)
    }

    /// Where a refused value came from, when the spec's profile set it (and nothing
    /// overrode it): `" (N_f = 14 is set by profile \"x\", profiles/x.toml)"`.
    fn set_by_profile(&self, e: &crate::model::params::InvalidValue) -> String {
        let Some(p) = &self.spec.profile else { return String::new() };
        match p.values.iter().find(|(k, _)| *k == e.name) {
            Some((k, v)) if self.spec.params.get(k).is_some_and(|x| x.to_bits() == v.to_bits()) => {
                format!(
                    " ({k} = {v} is set by profile {:?}, profiles/{}.toml; change it there or override it in [params])",
                    p.name, p.name
                )
            }
            _ => String::new(),
        }
    }

    fn apply_axis(&self, p: &mut Params, axis: usize, i: usize) {
        for (name, vals) in &self.spec.axes[axis].columns {
            if initial_index(name).is_none() && !is_run_axis(name) {
                p.set(name, vals[i]).expect("axis values were validated");
            }
        }
    }

    /// The run settings an axis sets (`transient`, `record`, … see [`RUN_AXES`]).
    fn apply_run_axis(&self, r: &mut RunSettings, axis: usize, i: usize) {
        for (name, vals) in &self.spec.axes[axis].columns {
            if is_run_axis(name) {
                r.set(name, vals[i]).expect("axis values were validated");
            }
        }
    }

    /// The run settings of job `id`: the spec's, with its run-setting axes' values.
    /// (Run-setting axes are never refined, so a refined point takes its chart's.)
    pub fn run_settings(&self, id: u64) -> RunSettings {
        let mut r = self.spec.run.clone();
        let idx = match self.point(id) {
            Some(pt) => {
                let lat = self.lattice();
                let mut rem = pt.chart % lat.rest;
                let mut idx = vec![0; self.lens.len()];
                for a in (lat.dims..self.lens.len()).rev() {
                    idx[a] = (rem % self.lens[a]) as usize;
                    rem /= self.lens[a];
                }
                idx
            }
            None => self.indices(id),
        };
        for (a, i) in idx.into_iter().enumerate() {
            self.apply_run_axis(&mut r, a, i);
        }
        r
    }

    /// The axis indices of job `id` (first axis slowest; the reversed chains of
    /// `direction = "both"` have the indices of job `id − grid`).
    pub fn indices(&self, id: u64) -> Vec<usize> {
        let mut rem = id % self.grid;
        let mut idx = vec![0; self.lens.len()];
        for a in (0..self.lens.len()).rev() {
            idx[a] = (rem % self.lens[a]) as usize;
            rem /= self.lens[a];
        }
        idx
    }

    /// The parameters of job `id`.
    pub fn params(&self, id: u64) -> Params {
        if let Some(pt) = self.point(id) {
            return self.point_params(pt);
        }
        let mut p = self.spec.params.clone();
        for (a, i) in self.indices(id).into_iter().enumerate() {
            self.apply_axis(&mut p, a, i);
        }
        p
    }

    /// The start state the initial-condition axes (`x0_*`) give job `id`: section 6's
    /// initial state with the swept entries replaced; `None` without such axes.
    pub fn initial(&self, id: u64, params: &Params) -> Option<State> {
        if id >= self.count {
            return None; // [refine] refuses x0_* axes
        }
        let mut s: Option<State> = None;
        for (a, i) in self.indices(id).into_iter().enumerate() {
            for (name, vals) in &self.spec.axes[a].columns {
                if let Some(k) = initial_index(name) {
                    s.get_or_insert_with(|| initial_state(params))[k] = vals[i];
                }
            }
        }
        s
    }

    /// Whether the grid sweeps an initial condition (a basin map).
    pub fn has_initial_axes(&self) -> bool {
        self.spec.axes.iter().any(|a| a.columns.iter().any(|(n, _)| initial_index(n).is_some()))
    }

    /// The way job `id`'s chain walks the first axis (`None` without
    /// `seed_from_previous`): up when its values grow along the chain.
    pub fn direction(&self, id: u64) -> Option<Direction> {
        let first = self.spec.axes.first().filter(|_| self.spec.seed_from_previous)?;
        let v = &first.columns[0].1;
        let listed_up = v[v.len() - 1] >= v[0];
        let reversed = match self.point(id) {
            Some(pt) => pt.chart >= self.lattice().rest,
            None => id >= self.grid,
        };
        Some(if listed_up != reversed { Direction::Up } else { Direction::Down })
    }

    /// Job `id` as a pipeline input.
    pub fn job(&self, id: u64) -> JobInput {
        let params = self.params(id);
        JobInput {
            job_id: id,
            system: self.spec.system,
            initial: self.initial(id, &params),
            seed: self.point(id).and_then(|pt| pt.seed.map(|(_, s)| s)),
            level: self.level(id),
            run: self.run_settings(id),
            outputs: self.spec.outputs.clone(),
            direction: self.direction(id),
            system_i_at: self.system_i_at(&params),
            continuation: self.continuation(id),
            params,
        }
    }

    /// `[continue]`: the continuation job `id` runs after its sweep run: every job's,
    /// or with `from = "chain_end"` the last job of each chain's.
    pub fn continuation(&self, id: u64) -> Option<crate::job::branch::Continuation> {
        let c = self.spec.continuation.as_ref()?;
        let starts = match c.from {
            crate::spec::ContinueFrom::EveryJob => true,
            crate::spec::ContinueFrom::ChainEnd => !self.chained() || self.run_key(id).1 + 1 == self.lens[0],
        };
        starts.then(|| c.job.clone())
    }

    /// `[system_i]`: `params` with the reference point's values, or `None` without it.
    pub fn system_i_at(&self, params: &Params) -> Option<ReferencePoint> {
        if self.spec.system_i_at.is_empty() {
            return None;
        }
        let mut p = params.clone();
        for (k, x) in &self.spec.system_i_at {
            p.set(k, *x).expect("[system_i] values are checked when the spec is read");
        }
        let label = self.spec.system_i_at.iter().map(|(k, x)| format!("{k} = {x}")).collect::<Vec<_>>().join(", ");
        Some(ReferencePoint { params: p, label })
    }

    /// Chains of job ids that must run in order: with `seed_from_previous` each point of
    /// the first axis starts from the previous point's final state, so a chain is one
    /// combination of the other axes walking the first; otherwise every job is its own
    /// chain. Chains are numbered by their first job's position.
    /// With `direction = "both"` the chains `C … 2C − 1` walk the first axis reversed,
    /// each from the initial state (not from the end of the up-sweep), so the two
    /// directions run in parallel.
    pub fn chain_count(&self) -> u64 {
        if self.chained() {
            self.count / self.lens[0]
        } else {
            self.count
        }
    }

    fn chained(&self) -> bool {
        self.spec.seed_from_previous && !self.lens.is_empty()
    }

    /// The job ids of chain `c`, in run order.
    pub fn chain(&self, c: u64) -> Vec<u64> {
        if c >= self.chain_count() {
            // a refinement job (see run_key)
            return vec![self.count + (c - self.chain_count())];
        }
        if self.chained() {
            let stride = self.grid / self.lens[0];
            let (base, c) = (c / stride * self.grid, c % stride);
            let ids = (0..self.lens[0]).map(move |i| base + i * stride + c);
            if base > 0 {
                ids.rev().collect()
            } else {
                ids.collect()
            }
        } else {
            vec![c]
        }
    }

    /// The position of job `id` in run order: (chain, index in the chain). Tables are
    /// written in this order (job-id order without `seed_from_previous`), so they do not
    /// depend on threads, shards or interruption.
    pub fn run_key(&self, id: u64) -> (u64, u64) {
        if id >= self.count {
            // refinement jobs: each its own chain, after every chain of the grid
            return (self.chain_count() + (id - self.count), 0);
        }
        if !self.chained() {
            return (id, 0);
        }
        let stride = self.grid / self.lens[0];
        let (half, local) = (id / self.grid, id % self.grid);
        let (chain, i) = (half * stride + local % stride, local / stride);
        (chain, if half > 0 { self.lens[0] - 1 - i } else { i })
    }
}

/// `[refine]`: the levels after the grid.
impl Plan {
    /// The level-0 axis lengths, first slowest.
    pub fn lens(&self) -> &[u64] {
        &self.lens
    }

    /// Jobs of every level planned so far (the grid's alone without `[refine]`).
    pub fn total(&self) -> u64 {
        self.count + self.levels.iter().map(|l| l.points.len() as u64).sum::<u64>()
    }

    /// The refinement levels planned so far (level 1 first).
    pub fn levels(&self) -> &[Level] {
        &self.levels
    }

    /// Job counts per level, level 0 first.
    pub fn level_counts(&self) -> Vec<u64> {
        std::iter::once(self.count).chain(self.levels.iter().map(|l| l.points.len() as u64)).collect()
    }

    /// [`Plan::level_counts`] without the empty levels at the end: what a whole run or
    /// merge records (a level that adds nothing ends the refinement).
    pub fn levels_done(&self) -> Vec<u64> {
        let mut c = self.level_counts();
        while c.len() > 1 && c[c.len() - 1] == 0 {
            c.pop();
        }
        c
    }

    /// This plan with `levels` as its refinement levels.
    pub fn with_levels(&self, levels: Vec<Level>) -> Plan {
        Plan { levels: Arc::new(levels), ..self.clone() }
    }

    /// The level that made job `id` (0: the grid).
    pub fn level(&self, id: u64) -> u32 {
        if id < self.count {
            return 0;
        }
        self.levels.iter().position(|l| id < l.start + l.points.len() as u64).map_or(self.levels.len() as u32, |k| k as u32 + 1)
    }

    /// The refinement point of job `id` (`None` for the grid's jobs).
    pub fn point(&self, id: u64) -> Option<&Point> {
        if id < self.count {
            return None;
        }
        let k = self.levels.partition_point(|l| l.start + l.points.len() as u64 <= id);
        let l = self.levels.get(k)?;
        l.points.get((id - l.start) as usize)
    }

    /// The lattice of the refined axes (only with `[refine]`).
    pub fn lattice(&self) -> Lattice {
        Lattice::new(self.lens(), self.spec.both_directions, self.spec.refine.as_ref().expect("a [refine] spec"))
    }

    /// The chart and lattice position of any job of a `[refine]` plan.
    pub fn position(&self, id: u64) -> (u64, [u64; 2]) {
        match self.point(id) {
            Some(pt) => (pt.chart, pt.pos),
            None => self.lattice().level0(id),
        }
    }

    /// The value of refined axis `a` at lattice position `pos` (each of its columns
    /// takes it): the grid's own value on the grid, else the two grid values around it
    /// interpolated linearly, to 12 significant digits.
    pub fn lattice_value(&self, a: usize, pos: u64) -> f64 {
        let scale = self.lattice().scale;
        let v = &self.spec.axes[a].columns[0].1;
        let (i, rem) = ((pos / scale) as usize, pos % scale);
        if rem == 0 {
            return v[i];
        }
        crate::spec::tidy(v[i] + (v[i + 1] - v[i]) * (rem as f64 / scale as f64))
    }

    fn point_params(&self, pt: &Point) -> Params {
        let lat = self.lattice();
        let mut p = self.spec.params.clone();
        let mut r = pt.chart % lat.rest;
        for a in (lat.dims..self.lens.len()).rev() {
            self.apply_axis(&mut p, a, (r % self.lens[a]) as usize);
            r /= self.lens[a];
        }
        for a in 0..lat.dims {
            let x = self.lattice_value(a, pt.pos[a]);
            for (name, _) in &self.spec.axes[a].columns {
                p.set(name, x).expect("refined axes were checked settable between their values");
            }
        }
        p
    }
}
