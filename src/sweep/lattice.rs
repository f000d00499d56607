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
    /// The chart and lattice position of level-0 job `id`.
    pub fn level0(&self, id: u64) -> (u64, [u64; 2]) {
        let grid = self.n[0] * self.n[1] * self.rest;
        let (half, local) = (id / grid, id % grid);
        let (cell, r) = (local / self.rest, local % self.rest);
        (half * self.rest + r, [cell / self.n[1] * self.scale, cell % self.n[1] * self.scale])
    }
    /// The lattice points of every chart with the grid halved `k` times (`k = 0`: the
    /// grid's own points), saturating.
    pub fn points_at(&self, k: u32) -> u128 {
        let per: u128 = (0..self.dims)
            .map(|a| ((self.n[a] - 1) as u128).saturating_mul(1u128 << k.min(100)).saturating_add(1))
            .fold(1u128, |p, e| p.saturating_mul(e));
        per.saturating_mul(self.charts as u128)
    }
    /// The most jobs level `k ≥ 1` could add: every point of the grid halved `k` times
    /// that the grid halved `k − 1` times does not hold.
    pub fn level_worst(&self, k: u32) -> u128 {
        self.points_at(k).saturating_sub(self.points_at(k.saturating_sub(1)))
    }
    /// The most jobs every level together could add to the grid's (every interval or cell
    /// halved `levels` times), saturating.
    pub fn worst_case(&self) -> u128 {
        self.points_at(self.scale.trailing_zeros())
    }
}

impl Lattice {
    /// How much a refinement level is expected to grow the one after it, from the flagged
    /// intervals (1-D) or cells (2-D) that planned level `k`'s `points` (a model, issue 40).
    /// An interval whose change is its own (neither neighbour flagged) is taken to hold it
    /// in one half next time (growth 1); one in a run of flagged intervals sits in a band of
    /// changes, whose halves both hold one (2). A flagged cell grows by at least 2 (a
    /// boundary crosses about two of its four quarters) and by its flagged 4-neighbours
    /// where it has more (4: a region where every quarter changes). The growth is the mean
    /// over the units: max(2^(d−1), flagged neighbours). `None`: no unit.
    pub fn growth(&self, k: u32, points: &[Point]) -> Option<f64> {
        let g = self.scale.checked_shr(k).filter(|&g| g > 0)?;
        let at: std::collections::HashSet<(u64, u64, u64)> = points.iter().map(|p| (p.chart, p.pos[0], p.pos[1])).collect();
        // a flagged cell's centre is the one new point with both coordinates odd multiples of g
        let units: Vec<&Point> =
            points.iter().filter(|p| self.dims == 1 || (p.pos[0] % (2 * g) == g && p.pos[1] % (2 * g) == g)).collect();
        if units.is_empty() {
            return None;
        }
        let floor = (1u64 << (self.dims - 1)) as f64;
        let sum: f64 = units
            .iter()
            .map(|p| {
                let [a, b] = p.pos;
                let mut near = vec![(a.wrapping_sub(2 * g), b), (a + 2 * g, b)];
                if self.dims == 2 {
                    near.extend([(a, b.wrapping_sub(2 * g)), (a, b + 2 * g)]);
                }
                let nb = near.iter().filter(|&&(x, y)| at.contains(&(p.chart, x, y))).count() as f64;
                nb.max(floor)
            })
            .sum();
        Some(sum / units.len() as f64)
    }

    /// The expected jobs of refinement levels `k …= levels`: level `k`'s exact count `n`
    /// (its rows plan it), then each level `growth` times the one before, capped at the
    /// most it could add (`level_worst`).
    pub fn expected_levels(&self, k: u32, n: u64, levels: u32, growth: f64) -> Vec<f64> {
        let mut m = n as f64;
        let mut out = vec![m];
        for j in k + 1..=levels {
            m = (m * growth).min(self.level_worst(j) as f64);
            out.push(m);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: u64, levels: u32) -> Lattice {
        Lattice { dims: 1, scale: 1 << levels, n: [n, 1], rest: 1, charts: 1 }
    }

    #[test]
    fn a_level_adds_at_most_the_midpoints_of_every_interval_or_cell_issue_40() {
        let l = line(36, 4);
        assert_eq!((l.points_at(0), l.level_worst(1), l.level_worst(2)), (36, 35, 70));
        assert_eq!(l.points_at(4), l.worst_case());
        let m = Lattice { dims: 2, scale: 2, n: [4, 3], rest: 1, charts: 2 };
        // 4 × 3 grid halved once: 7 × 5 = 35 points, 23 of them new, in each of 2 charts
        assert_eq!((m.points_at(1), m.level_worst(1)), (70, 46));
    }

    fn at(chart: u64, p: u64) -> Point {
        Point { chart, pos: [p, 0], seed: None }
    }

    #[test]
    fn a_change_of_its_own_grows_by_one_a_run_of_changes_by_two_issue_40() {
        // 36 points, 4 levels (scale 16): level 1's points are odd multiples of 8
        let l = line(36, 4);
        // an isolated change and a run of three (ends 1 neighbour, middle 2): (1 + 1 + 1 + 2) / 4
        let pts = [at(0, 8), at(0, 40), at(0, 56), at(0, 72)];
        assert_eq!(l.growth(1, &pts), Some(1.25));
        // the same positions in two charts do not neighbour each other
        assert_eq!(l.growth(1, &[at(0, 40), at(1, 56)]), Some(1.0));
        assert_eq!(l.growth(1, &[]), None);
        // each later level the one before times the growth, capped at what a level can add
        assert_eq!(l.expected_levels(1, 15, 4, 1.5), vec![15.0, 22.5, 33.75, 50.625]);
        assert_eq!(l.expected_levels(1, 35, 4, 2.0), vec![35.0, 70.0, 140.0, 280.0]);
        assert_eq!(l.expected_levels(1, 35, 4, 3.0), vec![35.0, 70.0, 140.0, 280.0]);
        // 2-D: a cell grows by 2 at least, by its flagged neighbours where more; level 1's
        // centres are at odd multiples of 2 (scale 4), edge midpoints are not units
        let m = Lattice { dims: 2, scale: 4, n: [5, 5], rest: 1, charts: 1 };
        let c = |x, y| Point { chart: 0, pos: [x, y], seed: None };
        let block: Vec<Point> = [(2, 2), (6, 2), (2, 6), (6, 6), (4, 2)].into_iter().map(|(x, y)| c(x, y)).collect();
        assert_eq!(m.growth(1, &block), Some(2.0));
        let mut full: Vec<Point> = Vec::new();
        for x in [2, 6, 10, 14] {
            for y in [2, 6, 10, 14] {
                full.push(c(x, y));
            }
        }
        // 4 corners of 2, 8 edges of 3, 4 inner of 4: (8 + 24 + 16) / 16
        assert_eq!(m.growth(1, &full), Some(3.0));
    }
}
