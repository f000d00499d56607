//! The lattice of a refined plan: the grid's refined axes (the first one or two, ranges)
//! `scale = 2^levels` times finer, so level-0 value `i` sits at lattice position
//! `i·scale`, and the points a refinement level adds on it. Sizes and positions only: a
//! pure function of the spec (`refine` plans the levels from stored rows).

use crate::job::Seed;
use crate::spec::Refine;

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
    /// The lattice of a `[refine]` over a grid of axis lengths `lens`, swept in both
    /// directions or one.
    pub fn new(lens: &[u64], both_directions: bool, r: &Refine) -> Lattice {
        let n = [lens[0], if r.dims == 2 { lens[1] } else { 1 }];
        let rest: u64 = lens[r.dims..].iter().product();
        let halves = if both_directions { 2 } else { 1 };
        Lattice { dims: r.dims, scale: 1 << r.levels, n, rest, charts: rest * halves }
    }
    /// Lattice positions along refined axis `a`.
    pub fn extent(&self, a: usize) -> u64 {
        (self.n[a] - 1) * self.scale + 1
    }
    /// The chart and lattice position of level-0 job `id`.
    pub fn level0(&self, id: u64) -> (u64, [u64; 2]) {
        let grid = self.n[0] * self.n[1] * self.rest;
        let (half, local) = (id / grid, id % grid);
        let (cell, r) = (local / self.rest, local % self.rest);
        (half * self.rest + r, [cell / self.n[1] * self.scale, cell % self.n[1] * self.scale])
    }
    /// The most jobs every level together could add to the grid's (every interval or cell
    /// halved `levels` times), saturating.
    pub fn worst_case(&self) -> u128 {
        let per: u128 = (0..self.dims).map(|a| self.extent(a) as u128).product();
        per.saturating_mul(self.charts as u128)
    }
}
