//! The chains of one shard of a run (`--shard K/N`, or the whole run): which chains it
//! runs, in which order, and how many. The executor and `merge` both count through it.

use super::plan::Plan;

/// The chains of one shard (or of the whole run), numbered by slot: slot `s` is chain
/// `k + s·n`. Computed, never listed, so a plan of any size costs nothing to hold.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ShardChains {
    k: u64,
    n: u64,
    chains: u64,
}

impl ShardChains {
    /// The chains of shard `shard` (`None`: the whole run) of `plan`.
    pub fn new(plan: &Plan, shard: Option<(u64, u64)>) -> Self {
        let (k, n) = shard.unwrap_or((0, 1));
        ShardChains { k, n, chains: plan.chain_count() }
    }
    /// How many chains the shard runs.
    pub fn slots(&self) -> u64 {
        if self.k >= self.chains {
            0
        } else {
            (self.chains - self.k).div_ceil(self.n)
        }
    }
    /// The chain of slot `slot`.
    pub fn chain(&self, slot: u64) -> u64 {
        self.k + slot * self.n
    }
    /// Whether chain `c` is one of the shard's.
    pub fn contains_chain(&self, c: u64) -> bool {
        c % self.n == self.k
    }
}

/// The work of one level of a run or shard: chains of job ids by slot. Level 0 is the
/// grid's chains ([`ShardChains`]); a `[refine]` level's jobs are each their own chain
/// (they start from stored rows of the levels before), and shard `K/N` of a level runs
/// the level's jobs whose index in it is `K` mod `N`.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Units {
    /// the grid's chains of the shard
    Grid(ShardChains),
    /// a level's jobs `start + k + slot·n`, of `len`
    Level {
        /// the first id of the level
        start: u64,
        /// jobs of the level
        len: u64,
        /// shard K of N
        k: u64,
        /// N
        n: u64,
    },
}

impl Units {
    /// Level `level` of `plan` (0: the grid; later levels must be planned), shard `shard`.
    pub fn new(plan: &Plan, level: u32, shard: Option<(u64, u64)>) -> Units {
        if level == 0 {
            return Units::Grid(ShardChains::new(plan, shard));
        }
        let (k, n) = shard.unwrap_or((0, 1));
        let l = &plan.levels()[level as usize - 1];
        Units::Level { start: l.start, len: l.points.len() as u64, k, n }
    }
    /// Level `level`'s share of shard `shard` from the counts alone: `counts[j]` jobs in
    /// level `j` (a shard's check, which cannot plan the level without its base).
    pub fn from_counts(plan: &Plan, counts: &[u64], level: u32, shard: Option<(u64, u64)>) -> Units {
        if level == 0 {
            return Units::Grid(ShardChains::new(plan, shard));
        }
        let (k, n) = shard.unwrap_or((0, 1));
        let start = counts[..level as usize].iter().sum();
        Units::Level { start, len: counts[level as usize], k, n }
    }
    /// Chains to run.
    pub fn slots(&self) -> u64 {
        match *self {
            Units::Grid(sc) => sc.slots(),
            Units::Level { len, k, n, .. } => {
                if k >= len {
                    0
                } else {
                    (len - k).div_ceil(n)
                }
            }
        }
    }
    /// The job ids of slot `slot`, in run order.
    pub fn ids(&self, plan: &Plan, slot: u64) -> Vec<u64> {
        match *self {
            Units::Grid(sc) => plan.chain(sc.chain(slot)),
            Units::Level { start, k, n, .. } => vec![start + k + slot * n],
        }
    }
    /// Jobs to run.
    pub fn jobs(&self, plan: &Plan) -> u64 {
        match self {
            Units::Grid(_) => self.slots() * plan.chain(0).len() as u64,
            Units::Level { .. } => self.slots(),
        }
    }
    /// Whether job `id` is one of them.
    pub fn contains(&self, plan: &Plan, id: u64) -> bool {
        match *self {
            Units::Grid(sc) => id < plan.count && sc.contains_chain(plan.run_key(id).0),
            Units::Level { start, len, k, n } => id >= start && id < start + len && (id - start) % n == k,
        }
    }
}
