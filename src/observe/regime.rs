//! Motion-state classification of a recorded Poincaré sequence: which motion
//! a job settled on — nT-periodic (and which n), quasi-periodic (quasi-n-periodic),
//! chaotic — from three indicators that do not need each other:
//!
//! - **periodicity**: the largest distance between Poincaré points n periods apart,
//!   `spread(n) = max_j |x_{j+n} − x_j|`, in all coordinates of the dimensionless state
//!   (Euclidean; never normalised by the record's own size, which would magnify the
//!   thin band of a locked response into a cloud). The response is nT-periodic at the
//!   smallest n ≤ `max_period` with `spread(n) ≤ motion_tol`. The fractal backlash makes
//!   the gear forcing almost periodic, so a periodic response is a thin band of n
//!   groups, not n exact dots: `motion_tol` is the band width allowed, in state units
//!   (b_c for Xh, c_b for the journals, per unit τ for velocities).
//! - **the 0-1 test for chaos** (Gottwald & Melbourne 2004, Proc. R. Soc. A 460:603;
//!   correlation method and the oscillation-corrected mean-square displacement of their
//!   2009 paper, SIAM J. Appl. Dyn. Syst. 8:129) on one observable of the section, K the
//!   median over [`TEST01_C`] values of c in (π/5, 4π/5): K ≈ 0 regular, ≈ 1 chaotic.
//!   It needs no Jacobian, so jobs without `lyapunov = true` still get a verdict.
//! - **the top Lyapunov exponent λ1**, when the job computed it: chaos needs λ1 >
//!   `lyapunov_tol`.
//!
//! Not periodic, K > 0.5 and λ1 > `lyapunov_tol` (or not computed): chaotic. Not
//! periodic, K ≤ 0.5 and λ1 ≤ `lyapunov_tol` (or not computed): quasi-periodic, with n
//! the number of separate groups of points visited in turn. Otherwise (the indicators
//! disagree) or with too few points: unresolved.

/// The number of values of c the 0-1 test takes the median over.
pub const TEST01_C: usize = 100;
/// Fewest Poincaré points for the 0-1 test (it correlates the mean-square displacement
/// over lags 1 … N/10 with the lag, and needs at least 5 lags).
pub const MIN_POINTS_TEST01: usize = 50;
/// Fewest repeats of a period before it counts: period n needs 3n points.
pub const REPEATS: usize = 3;
/// K above this is chaos (Gottwald & Melbourne's midpoint between 0 and 1).
pub const K_CHAOS: f64 = 0.5;

/// What the classifier needs to know (run settings; defaults in `RunSettings`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegimeSettings {
    /// the largest period n looked for
    pub max_period: usize,
    /// the largest spread of an nT-periodic response (state units)
    pub motion_tol: f64,
    /// λ1 above this is chaos (1/τ)
    pub lyapunov_tol: f64,
}

/// The motion of one job.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// nT-periodic
    Periodic,
    /// quasi-n-periodic
    QuasiPeriodic,
    /// chaotic
    Chaotic,
    /// the job stopped before its record was complete
    Stopped,
    /// the indicators disagree, or too few points to decide
    Unresolved,
}

impl Motion {
    /// The value of the `motion` column.
    pub fn as_str(self) -> &'static str {
        match self {
            Motion::Periodic => "periodic",
            Motion::QuasiPeriodic => "quasi_periodic",
            Motion::Chaotic => "chaotic",
            Motion::Stopped => "stopped",
            Motion::Unresolved => "unresolved",
        }
    }
}

/// The verdict and its evidence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Regime {
    /// which motion
    pub motion: Motion,
    /// the period n (periodic), the number of groups (quasi-periodic), else 0
    pub n: u32,
    /// `spread(n)` at the period found, else the smallest `spread(n)` over n ≤
    /// max_period (how close the sequence comes to any period); `None` with under 2 points
    pub spread: Option<f64>,
    /// the 0-1 test's K; `None` with fewer than [`MIN_POINTS_TEST01`] points
    pub k: Option<f64>,
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
}

/// `max_j |x_{j+n} − x_j|` over the sequence (`None` if it has no pair n apart).
pub fn spread(points: &[&[f64]], n: usize) -> Option<f64> {
    (n >= 1 && points.len() > n).then(|| (0..points.len() - n).map(|j| dist(points[j + n], points[j])).fold(0.0, f64::max))
}

/// The 0-1 test for chaos on the sequence `phi`: K in about [−1, 1] (≈ 0 regular, ≈ 1
/// chaotic), the median over [`TEST01_C`] values of c spread evenly over (π/5, 4π/5)
/// (evenly, not at random, so the value is reproducible; the median discards the few
/// c resonant with a period). `None` with fewer than [`MIN_POINTS_TEST01`] values.
pub fn test01(phi: &[f64]) -> Option<f64> {
    let n = phi.len();
    if n < MIN_POINTS_TEST01 {
        return None;
    }
    let mean = phi.iter().sum::<f64>() / n as f64;
    // A sequence constant to round-off (a fixed point of the map) is regular.
    let scale = phi.iter().map(|x| (x - mean).abs()).fold(0.0, f64::max);
    if scale <= 1e-12 * (1.0 + mean.abs()) {
        return Some(0.0);
    }
    let ncut = n / 10;
    let lags: Vec<f64> = (1..=ncut).map(|l| l as f64).collect();
    let mut p = vec![0.0; n];
    let mut q = vec![0.0; n];
    let mut ks = Vec::with_capacity(TEST01_C);
    for i in 0..TEST01_C {
        let c = std::f64::consts::PI * (0.2 + 0.6 * (i as f64 + 0.5) / TEST01_C as f64);
        let (mut sp, mut sq) = (0.0, 0.0);
        for (j, &x) in phi.iter().enumerate() {
            let a = (j + 1) as f64 * c;
            sp += x * a.cos();
            sq += x * a.sin();
            p[j] = sp;
            q[j] = sq;
        }
        let d: Vec<f64> = (1..=ncut)
            .map(|l| {
                let m = (0..n - l).map(|j| (p[j + l] - p[j]).powi(2) + (q[j + l] - q[j]).powi(2)).sum::<f64>() / (n - l) as f64;
                m - mean * mean * (1.0 - (l as f64 * c).cos()) / (1.0 - c.cos())
            })
            .collect();
        ks.push(correlation(&lags, &d));
    }
    ks.sort_by(f64::total_cmp);
    Some(if ks.len() % 2 == 1 { ks[ks.len() / 2] } else { 0.5 * (ks[ks.len() / 2 - 1] + ks[ks.len() / 2]) })
}

/// The correlation coefficient; 0 when either sequence is constant.
fn correlation(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    if sxx == 0.0 || syy <= 1e-300 {
        0.0
    } else {
        sxy / (sxx * syy).sqrt()
    }
}

/// The number of separate groups of points, visited in turn: the connected components
/// of the points linked when closer than 3 × the median nearest-neighbour distance
/// (a scale of the point density, not of the record's size), if point j + G is in the
/// group of point j for every j; 1 (one cloud or curve) otherwise.
pub fn groups(points: &[&[f64]]) -> u32 {
    let n = points.len();
    if n < 2 {
        return n as u32;
    }
    let mut nearest: Vec<f64> =
        (0..n).map(|i| (0..n).filter(|&j| j != i).map(|j| dist(points[i], points[j])).fold(f64::INFINITY, f64::min)).collect();
    nearest.sort_by(f64::total_cmp);
    let link = 3.0 * nearest[n / 2];
    // union-find over the link graph
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    for i in 0..n {
        for j in i + 1..n {
            if dist(points[i], points[j]) <= link {
                let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                if a != b {
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
    }
    let label: Vec<usize> = (0..n).map(|i| root(&mut parent, i)).collect();
    let mut roots = label.clone();
    roots.sort_unstable();
    roots.dedup();
    let g = roots.len();
    let cyclic = g > 1 && g <= n / 2 && (0..n - g).all(|j| label[j + g] == label[j]);
    if cyclic {
        g as u32
    } else {
        1
    }
}

/// The nearest-rank index of the quantile `q` (0 … 1) in `n` sorted values.
fn rank(n: usize, q: f64) -> usize {
    ((n - 1) as f64 * q).round() as usize
}

/// The share of points a set comparison may leave unmatched (transient stragglers, the
/// sparse tail of a chaotic sample): the comparisons read the 90th percentile.
pub const SET_QUANTILE: f64 = 0.9;

/// How many times its own [`resolution`] a point may lie from a recorded set and still
/// be on its attractor (the quantile of a finite sample is itself noisy).
pub const SET_SLACK: f64 = 1.5;

/// How finely a recorded set samples its attractor: the [`SET_QUANTILE`] of the
/// distance from each point to its nearest other point (0 for a periodic orbit, whose
/// points repeat; about the spacing along a torus's closed curve or a chaotic cloud).
pub fn resolution(points: &[&[f64]]) -> f64 {
    if points.len() < 2 {
        return 0.0;
    }
    let mut nearest: Vec<f64> = (0..points.len())
        .map(|i| (0..points.len()).filter(|&j| j != i).map(|j| dist(points[i], points[j])).fold(f64::INFINITY, f64::min))
        .collect();
    nearest.sort_by(f64::total_cmp);
    nearest[rank(nearest.len(), SET_QUANTILE)]
}

/// Whether the [`SET_QUANTILE`] of the distances from the points of `from` to their
/// nearest point of `to` is within `allowed`: at most the points above that rank may
/// have no point of `to` within `allowed` (counted with an early exit both ways).
fn covered(from: &[&[f64]], to: &[&[f64]], allowed: f64) -> bool {
    let may_miss = from.len() - 1 - rank(from.len(), SET_QUANTILE);
    let mut missed = 0;
    for p in from {
        if !to.iter().any(|q| dist(p, q) <= allowed) {
            missed += 1;
            if missed > may_miss {
                return false;
            }
        }
    }
    true
}

/// Whether two recorded Poincaré sets lie on one attractor (basin maps): each way, the
/// [`SET_QUANTILE`] of the distances from the points of one set to the nearest point of
/// the other is within `tol` + [`SET_SLACK`] × the other's [`resolution`] (a point of
/// the attractor a sample covers lies about one sample spacing from it). Sets, not
/// sequences: two runs on one n-cycle that entered it at different points of the cycle
/// coincide. Empty sets coincide with nothing.
pub fn same_attractor(a: &[&[f64]], b: &[&[f64]], tol: f64) -> bool {
    same_attractor_at(a, resolution(a), b, resolution(b), tol)
}

/// [`same_attractor`] with the two sets' [`resolution`]s computed beforehand (a basin
/// map compares each set with several).
pub fn same_attractor_at(a: &[&[f64]], res_a: f64, b: &[&[f64]], res_b: f64, tol: f64) -> bool {
    if a.is_empty() || b.is_empty() {
        return false;
    }
    covered(a, b, tol + SET_SLACK * res_b) && covered(b, a, tol + SET_SLACK * res_a)
}

/// The verdict on a recorded Poincaré sequence `points` (state vectors), with `phi` the
/// observable of the 0-1 test (one coordinate of the same points), `lambda` the top
/// Lyapunov exponent if computed, and `stopped` when the job ended early.
pub fn classify(points: &[&[f64]], phi: &[f64], lambda: Option<f64>, stopped: bool, s: &RegimeSettings) -> Regime {
    classify_with(&spreads(points, s.max_period), points, phi, lambda, stopped, s)
}

/// `spread(n)` for n = 1 … `max_period`, as far as the record has pairs n apart (so
/// shorter than `max_period` when it has max_period or fewer points): the `poincare_spreads`
/// column, from which a user can re-threshold `motion_tol` without re-running. Empty
/// when a point is not finite.
pub fn spreads(points: &[&[f64]], max_period: usize) -> Vec<f64> {
    if points.iter().any(|p| p.iter().any(|x| !x.is_finite())) {
        return Vec::new();
    }
    (1..=max_period).map_while(|n| spread(points, n)).collect()
}

/// [`classify`] with the sequence's [`spreads`] computed beforehand.
pub fn classify_with(
    spreads: &[f64],
    points: &[&[f64]],
    phi: &[f64],
    lambda: Option<f64>,
    stopped: bool,
    s: &RegimeSettings,
) -> Regime {
    let k = test01(phi);
    let spreads: Vec<Option<f64>> = (0..s.max_period).map(|i| spreads.get(i).copied()).collect();
    let spread_min = spreads.iter().flatten().copied().min_by(f64::total_cmp);
    if stopped {
        return Regime { motion: Motion::Stopped, n: 0, spread: spread_min, k };
    }
    if points.iter().any(|p| p.iter().any(|x| !x.is_finite())) {
        return Regime { motion: Motion::Unresolved, n: 0, spread: None, k: None };
    }
    // the smallest n with enough repeats whose spread is within the tolerance
    let periodic = (1..=s.max_period.min(points.len() / REPEATS))
        .find_map(|n| spreads[n - 1].filter(|&d| d <= s.motion_tol).map(|d| (n, d)));
    if let Some((n, d)) = periodic {
        return Regime { motion: Motion::Periodic, n: n as u32, spread: Some(d), k };
    }
    let Some(kv) = k else {
        return Regime { motion: Motion::Unresolved, n: 0, spread: spread_min, k };
    };
    let chaos_k = kv > K_CHAOS;
    let chaos_l = lambda.map(|l| l > s.lyapunov_tol);
    let motion = match (chaos_k, chaos_l) {
        (true, Some(true) | None) => Motion::Chaotic,
        (false, Some(false) | None) => Motion::QuasiPeriodic,
        _ => Motion::Unresolved,
    };
    let n = if motion == Motion::QuasiPeriodic { groups(points) } else { 0 };
    Regime { motion, n, spread: spread_min, k }
}

/// Why a row is `unresolved`, and what would resolve it: the `message` of such a row.
/// `points` is the number of recorded Poincaré points (one per recorded period),
/// `lambda` the top exponent if computed.
pub fn unresolved_reason(g: &Regime, spreads: &[f64], points: usize, lambda: Option<f64>, s: &RegimeSettings) -> String {
    let closest = spreads
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, d)| format!("the closest is spread({}) = {d:.3e}", i + 1))
        .unwrap_or_else(|| "no two points are a period apart".into());
    let no_period = format!("no period n ≤ {} repeats within motion_tol = {} ({closest})", s.max_period, s.motion_tol);
    let Some(k) = g.k else {
        if spreads.is_empty() && points > 0 {
            return "a recorded Poincaré point is not finite".into();
        }
        return format!(
            "{no_period}, and {points} Poincaré points are too few for the 0-1 test (it needs {MIN_POINTS_TEST01}): record at least {MIN_POINTS_TEST01} periods"
        );
    };
    let k_says = if k > K_CHAOS { "chaos" } else { "regular motion" };
    let (l_says, l) = match lambda {
        Some(l) if l > s.lyapunov_tol => ("chaos", l),
        Some(l) => ("regular motion", l),
        None => ("nothing", f64::NAN),
    };
    format!(
        "the indicators disagree: the 0-1 test says {k_says} (K = {k:.3}; chaos above {K_CHAOS}) and the top Lyapunov exponent \
         says {l_says} (λ1 = {l:.3e} 1/τ; chaos above lyapunov_tol = {}); {no_period}. A longer record (now {points} periods: \
         with 200 points the 0-1 test often misses chaos that 1000 points show) may resolve it; a larger max_period or \
         motion_tol, if the band is a period",
        s.lyapunov_tol
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn logistic(r: f64, n: usize) -> Vec<f64> {
        let mut x = 0.3;
        for _ in 0..1000 {
            x = r * x * (1.0 - x);
        }
        (0..n)
            .map(|_| {
                x = r * x * (1.0 - x);
                x
            })
            .collect()
    }

    fn as_points(v: &[f64]) -> Vec<[f64; 1]> {
        v.iter().map(|&x| [x]).collect()
    }

    #[test]
    fn the_logistic_map_periodic_windows_and_chaos() {
        let s = RegimeSettings { max_period: 32, motion_tol: 1e-6, lyapunov_tol: 0.0 };
        // r = 3.2: period 2; r = 3.5: period 4; r = 3.83: the period-3 window (May 1976,
        // Nature 261:459); r = 4: chaos (λ = ln 2 per iterate)
        for (r, want) in [(3.2, 2), (3.5, 4), (3.83, 3)] {
            let v = logistic(r, 400);
            let pts = as_points(&v);
            let refs: Vec<&[f64]> = pts.iter().map(|p| &p[..]).collect();
            let g = classify(&refs, &v, None, false, &s);
            assert_eq!((g.motion, g.n), (Motion::Periodic, want), "r = {r}: {g:?}");
            assert!(g.k.unwrap() < 0.2, "r = {r}: {g:?}");
        }
        let v = logistic(4.0, 2000);
        let pts = as_points(&v);
        let refs: Vec<&[f64]> = pts.iter().map(|p| &p[..]).collect();
        let g = classify(&refs, &v, Some(std::f64::consts::LN_2), false, &s);
        assert_eq!(g.motion, Motion::Chaotic, "{g:?}");
        assert!(g.k.unwrap() > 0.9, "{g:?}");
        // the indicators disagree: unresolved
        assert_eq!(classify(&refs, &v, Some(-0.1), false, &s).motion, Motion::Unresolved);
        // too few points for the 0-1 test and no period: unresolved; a stopped job: stopped
        assert_eq!(classify(&refs[..20], &v[..20], None, false, &s).motion, Motion::Unresolved);
        assert_eq!(classify(&refs, &v, None, true, &s).motion, Motion::Stopped);
    }

    #[test]
    fn a_circle_rotation_is_quasi_periodic_in_its_groups() {
        // rotation by the golden angle on one circle, and on 3 circles visited in turn
        let s = RegimeSettings { max_period: 32, motion_tol: 1e-6, lyapunov_tol: 0.0 };
        let w = 2.0 * std::f64::consts::PI * (5f64.sqrt() - 1.0) / 2.0;
        for loops in [1u32, 3] {
            let pts: Vec<[f64; 2]> = (0..600)
                .map(|j| {
                    let c = (j as u32 % loops) as f64 * 10.0;
                    let a = (j / loops as usize) as f64 * w;
                    [c + a.cos(), a.sin()]
                })
                .collect();
            let refs: Vec<&[f64]> = pts.iter().map(|p| &p[..]).collect();
            let phi: Vec<f64> = pts.iter().map(|p| p[0]).collect();
            let g = classify(&refs, &phi, Some(0.0), false, &s);
            assert_eq!((g.motion, g.n), (Motion::QuasiPeriodic, loops), "{g:?}");
            assert!(g.k.unwrap().abs() < 0.2, "{g:?}");
        }
    }

    #[test]
    fn attractor_sets_coincide_as_sets_within_their_sampling() {
        let refs = |v: &[[f64; 2]]| -> Vec<Vec<f64>> { v.iter().map(|p| p.to_vec()).collect() };
        let view = |v: &[Vec<f64>]| -> Vec<Vec<f64>> { v.to_vec() };
        let cmp = |a: &[Vec<f64>], b: &[Vec<f64>], tol: f64| {
            let (a, b): (Vec<&[f64]>, Vec<&[f64]>) =
                (a.iter().map(|p| p.as_slice()).collect(), b.iter().map(|p| p.as_slice()).collect());
            same_attractor(&a, &b, tol)
        };
        // one 2-cycle entered at either point; another 2-cycle
        let c1 = refs(&[[0.0, 1.0], [1.0, 0.0]].repeat(10));
        let c1_shifted = refs(&[[1.0, 0.0], [0.0, 1.0]].repeat(10));
        let c2 = refs(&[[0.0, 1.0], [2.0, 0.0]].repeat(10));
        assert!(cmp(&c1, &c1_shifted, 1e-6));
        assert!(!cmp(&c1, &c2, 1e-6));
        // a circle sampled at other angles coincides; a circle of another radius does not
        let circle = |r: f64, phase: f64| -> Vec<Vec<f64>> {
            (0..200)
                .map(|i| {
                    let t = (i as f64 * 0.7548776662 + phase).fract() * std::f64::consts::TAU;
                    vec![r * t.cos(), r * t.sin()]
                })
                .collect()
        };
        assert!(cmp(&circle(1.0, 0.0), &circle(1.0, 0.31), 1e-3));
        assert!(!cmp(&circle(1.0, 0.0), &circle(1.3, 0.31), 1e-3));
        // a point set inside another's cloud but not covering it does not coincide
        let half: Vec<Vec<f64>> = view(&circle(1.0, 0.0)).into_iter().filter(|p| p[0] > 0.0).collect();
        assert!(!cmp(&circle(1.0, 0.0), &half, 1e-3));
        assert!(!cmp(&c1, &[], 1.0));
    }
}
