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
