//! Periodic orbits by (multiple) shooting: Newton on x = Φ_T(x; p), the map over the
//! orbit's period T (a whole number of the system's periods, for the gear a multiple of
//! T̄_F: MODEL.md section 6), with the Jacobian from the exact tangent of the production
//! [`Rk4`] (the variational step the multipliers and the Lyapunov exponents use), so the
//! Newton iteration and the multipliers are those of the discrete map the integrator
//! computes.
//!
//! The period is cut into m segments of T/m periods each, which start at x_0 … x_{m−1}:
//! the unknowns. Segment i maps x_i to Φ_i(x_i) and must end where segment i+1 starts
//! (the last where the first does): r_i = Φ_i(x_i) − x_{i+1 mod m} = 0. The Jacobian is
//! block-cyclic (M_i on the diagonal, −I beside it); it is solved densely by faer's LU
//! with partial pivoting, bordered by a parameter column and a row when the parameter is
//! an unknown too (pseudo-arclength, `integrate::continuation`). The segments are
//! independent integrations and run in parallel on the rayon pool; each is a pure
//! function of its start, so a result does not depend on the thread count. One segment
//! (m = 1) is single shooting: fine for stable orbits and mildly unstable ones; an orbit
//! whose perturbations grow by many orders over T needs more segments, so that no
//! segment's derivative is ill-conditioned.
//!
//! The parameter column ∂Φ_i/∂p is a forward difference over the family's systems (the
//! gear's System I runs again at p + δ: its outcome is part of the system), so a Newton
//! step with it is a very good chord step; the residual is exact, so a converged point is
//! an orbit of the map to the tolerance, whatever the column's error.

use super::floquet::{modulus, multipliers, scaled_flow_with, unscale, Multiplier};
use super::rk4::{ready, OneJob};
use super::{Rk4, Stop, StopReason, System};
use crate::model::{State, N_STATE};
use faer::linalg::solvers::Solve;
use faer::Mat;
use faer::Scale;
use rayon::prelude::*;

/// A one-parameter family of systems: the system at each value of the parameter, and
/// the one number that stands for an orbit in a branch diagram.
pub trait Family: Sync {
    /// The system.
    type Sys: System + Clone + Send + Sync;
    /// The system at parameter value `p`, or why there is none there (the gear: its
    /// System I stopped; an invalid value).
    fn at(&self, p: f64) -> Result<Rk4<Self::Sys>, String>;
    /// The entry of the state whose RMS over the orbit is its response (the gear: Xh).
    fn response_index(&self) -> usize {
        0
    }
    /// The nonsmooth structure of the orbit from `x` at period `n0` over `periods`
    /// periods, for a system with switches (the gear: its mesh's contact states); `None`
    /// for a smooth system. Where it changes along a branch the map is not smooth there
    /// (grazing).
    fn switches(&self, _rk: &mut Rk4<Self::Sys>, _n0: u64, _x: &State, _periods: u64) -> Result<Option<Switches>, Stop> {
        Ok(None)
    }
    /// The outcome of what the system at `p` is built from (the gear: System I's largest
    /// initial wear, µm), when it has one: where it jumps, the two sides are different
    /// systems.
    fn outcome(&self, _p: f64) -> Option<f64> {
        None
    }
}

/// An orbit's switches: how many times its state crosses a switching surface (sampled at
/// the step ends, the closing of the orbit included), and the nearest the samples come
/// to one (state units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Switches {
    /// crossings per orbit
    pub count: u64,
    /// the smallest distance of a sample to a switching surface
    pub nearest: f64,
}

/// Where and how an orbit is shot: the period index of the section (`n0`: the orbit's
/// map runs over periods n0 … n0 + periods − 1 of the system), the period in the
/// system's periods, and the number of segments (a divisor of `periods`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shooting {
    /// the period index of the section
    pub n0: u64,
    /// the orbit's period, in the system's periods
    pub periods: u64,
    /// segments (1: single shooting)
    pub segments: u64,
}

impl Shooting {
    /// `segments` segments of an orbit of `periods` periods from period `n0`; `Err` says
    /// what is allowed when `segments` is 0 or does not divide `periods`.
    pub fn new(n0: u64, periods: u64, segments: u64) -> Result<Shooting, String> {
        if periods == 0 {
            return Err("an orbit's period must be at least one period".into());
        }
        if segments == 0 || periods % segments != 0 {
            return Err(format!("segments = {segments} must divide the orbit's period, {periods} periods (e.g. 1, 2, 4, …)"));
        }
        Ok(Shooting { n0, periods, segments })
    }
    /// Periods per segment.
    pub fn segment_periods(&self) -> u64 {
        self.periods / self.segments
    }
    /// The first period of segment i.
    pub fn segment_start(&self, i: usize) -> u64 {
        self.n0 + i as u64 * self.segment_periods()
    }
    /// The same orbit's section, twice the period and twice the segments (the doubled
    /// orbit after a period doubling).
    pub fn doubled(&self) -> Shooting {
        Shooting { n0: self.n0, periods: 2 * self.periods, segments: 2 * self.segments }
    }
}

/// The Newton settings: stop when both the largest residual entry and the largest entry
/// of the last Newton step are at most `tol`; give up after `max_iter` iterations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Newton {
    /// tolerance on the residual and on the step (state units): converged when the last
    /// step and the residual are within it, or (an unstable orbit, whose residual has a
    /// round-off floor) when the last step and the step still asked for are, and the
    /// residual is within it times the segments' growth ([`Linearised::growth`])
    pub tol: f64,
    /// most Newton iterations per point
    pub max_iter: u32,
}

impl Default for Newton {
    fn default() -> Self {
        Newton { tol: 1e-10, max_iter: 12 }
    }
}

/// Why Newton did not give an orbit.
#[derive(Debug, Clone, PartialEq)]
pub enum Failure {
    /// the family has no system at this parameter value
    NoSystem(String),
    /// an integration stopped (a journal touched its bearing, the state diverged)
    Stopped(Stop),
    /// a segment's derivative overflowed: the segment is too long for the orbit
    Overflow {
        /// which segment (0-based)
        segment: usize,
    },
    /// the Newton matrix is singular (or its solution not finite)
    Singular,
    /// the iteration did not meet the tolerance within `max_iter`; the last residual
    NotConverged {
        /// iterations taken
        iterations: u32,
        /// the last residual's largest entry
        residual: f64,
    },
    /// the residual grew a hundredfold over its smallest value: the iteration diverges
    Diverging {
        /// iterations taken
        iterations: u32,
        /// the residual's largest entry when it was given up
        residual: f64,
    },
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::NoSystem(why) => write!(f, "no system at this parameter value: {why}"),
            Failure::Stopped(s) => {
                let why = match s.reason {
                    StopReason::BearingContact => "a journal touched its bearing",
                    StopReason::Diverged => "the state diverged",
                    StopReason::Interrupted => "interrupted",
                };
                write!(f, "the integration stopped: {why} at τ = {:.6}", s.tau)
            }
            Failure::Overflow { segment } => {
                write!(f, "the derivative of segment {segment} overflowed: the orbit needs more segments")
            }
            Failure::Singular => write!(f, "the Newton matrix is singular"),
            Failure::NotConverged { iterations, residual } => {
                write!(f, "Newton did not converge in {iterations} iterations (residual {residual:.2e})")
            }
            Failure::Diverging { iterations, residual } => {
                write!(f, "Newton diverged after {iterations} iterations (residual {residual:.2e})")
            }
        }
    }
}

/// An orbit on the section: the parameter and the segments' starts (`xs[0]` is the
/// state at the section).
#[derive(Debug, Clone, PartialEq)]
pub struct Orbit {
    /// the parameter value
    pub p: f64,
    /// the start of each segment
    pub xs: Vec<State>,
}

/// One evaluation of the shooting map at an orbit guess: each segment's end, its
/// derivative M_i (d columns) and, when asked, its parameter derivative.
#[derive(Debug, Clone)]
pub struct Linearised {
    /// Φ_i(x_i)
    pub ends: Vec<State>,
    /// the columns of M_i = ∂Φ_i/∂x_i
    pub monos: Vec<Vec<State>>,
    /// ∂Φ_i/∂p (forward difference), when asked
    pub dp: Option<Vec<State>>,
    /// the system's dimension d
    pub dim: usize,
}

impl Linearised {
    /// r_i = Φ_i(x_i) − x_{i+1 mod m}, the first d entries of each, one after another.
    pub fn residual(&self, xs: &[State]) -> Vec<f64> {
        let m = xs.len();
        let d = self.dim;
        let mut r = Vec::with_capacity(m * d);
        for i in 0..m {
            let next = &xs[(i + 1) % m];
            r.extend((0..d).map(|k| self.ends[i][k] - next[k]));
        }
        r
    }

    /// The segments' growth: the largest ∞-norm of their M_i (at least 1). Round-off in a
    /// segment's start reaches its end multiplied by up to this, so an unstable orbit's
    /// residual has a floor about this many times the stable one's.
    pub fn growth(&self) -> f64 {
        let d = self.dim;
        let norm = |m: &Vec<State>| (0..d).map(|r| m.iter().map(|c| c[r].abs()).sum::<f64>()).fold(0.0f64, f64::max);
        self.monos.iter().map(norm).fold(1.0f64, f64::max)
    }

    /// The Jacobian of the residual in the segments' starts (m·d square) with, when
    /// `border` is given, the parameter column and the row `border` appended (m·d + 1).
    pub fn jacobian(&self, border: Option<&[f64]>) -> Mat<f64> {
        let m = self.monos.len();
        let d = self.dim;
        let n = m * d + usize::from(border.is_some());
        let mut j = Mat::<f64>::zeros(n, n);
        for i in 0..m {
            for c in 0..d {
                for r in 0..d {
                    j[(i * d + r, i * d + c)] = self.monos[i][c][r];
                }
            }
            let nxt = (i + 1) % m;
            for k in 0..d {
                j[(i * d + k, nxt * d + k)] -= 1.0;
            }
        }
        if let Some(row) = border {
            if let Some(dp) = &self.dp {
                for i in 0..m {
                    for k in 0..d {
                        j[(i * d + k, m * d)] = dp[i][k];
                    }
                }
            }
            for (c, &v) in row.iter().enumerate() {
                j[(m * d, c)] = v;
            }
        }
        j
    }

    /// The monodromy of the whole orbit, M_{m−1}···M_0, as columns scaled by 2^−e, and e.
    pub fn monodromy(&self) -> (Vec<State>, i64) {
        let d = self.dim;
        let mat = |cols: &[State]| Mat::<f64>::from_fn(d, d, |r, c| cols[c][r]);
        let mut prod = mat(&self.monos[0]);
        let mut e: i64 = 0;
        for mono in &self.monos[1..] {
            prod = mat(mono) * &prod;
            let big = (0..d).flat_map(|c| (0..d).map(move |r| (r, c))).fold(0.0f64, |b, (r, c)| b.max(prod[(r, c)].abs()));
            if big.is_finite() && big > 0.0 {
                let k = big.log2().floor() as i32;
                if k.abs() > 64 {
                    prod *= Scale(2f64.powi(-k));
                    e += k as i64;
                }
            }
        }
        let cols = (0..d)
            .map(|c| {
                let mut s = [0.0; N_STATE];
                (0..d).for_each(|r| s[r] = prod[(r, c)]);
                s
            })
            .collect();
        (cols, e)
    }

    /// The orbit's multipliers (every eigenvalue of its monodromy, largest modulus first;
    /// `None` when they cannot be had).
    pub fn multipliers(&self) -> Option<Vec<Multiplier>> {
        let (cols, e) = self.monodromy();
        let f = 2f64.powi(e.clamp(-1000, 1000) as i32);
        Some(multipliers(&cols)?.into_iter().map(|(re, im)| (re * f, im * f)).collect())
    }
}

/// A segment's end and the columns of its derivative.
type Segment = (State, Vec<State>);

/// One segment: its end and the columns of its derivative, unscaled.
fn segment<S: System>(rk: &mut Rk4<S>, n0: u64, x: &State, periods: u64, d: usize, i: usize) -> Result<Segment, Failure> {
    let mut cols = vec![[0.0; N_STATE]; d];
    let (end, e) = ready(scaled_flow_with(rk, n0, x, periods, &mut cols, &OneJob)).map_err(Failure::Stopped)?;
    if e.abs() > 1000 {
        return Err(Failure::Overflow { segment: i });
    }
    unscale(&mut cols, e);
    if cols.iter().any(|c| c[..d].iter().any(|v| !v.is_finite())) {
        return Err(Failure::Overflow { segment: i });
    }
    Ok((end, cols))
}

/// The state after `periods` periods from `x` at period `n0` (no tangents).
pub fn flow<S: System>(rk: &mut Rk4<S>, n0: u64, x: &State, periods: u64) -> Result<State, Stop> {
    let mut s = *x;
    for n in n0..n0 + periods {
        rk.period(n, &mut s, &mut [], &mut ())?;
    }
    Ok(s)
}

/// The step of the forward difference in the parameter at `p`.
pub fn dp_step(p: f64) -> f64 {
    1e-7 * p.abs().max(1.0)
}

/// The shooting map and its derivatives at `orbit`: every segment in parallel, with the
/// parameter column when `with_dp`.
pub fn linearise<F: Family>(fam: &F, sh: &Shooting, orbit: &Orbit, with_dp: bool) -> Result<Linearised, Failure> {
    let rk = fam.at(orbit.p).map_err(Failure::NoSystem)?;
    let d = rk.system().dim();
    let len = sh.segment_periods();
    let h = dp_step(orbit.p);
    // the system at p + h is built while the segments run (the gear's System I is one
    // serial run: on its own it would leave the other cores idle)
    let (segs, rk2): (Vec<Result<Segment, Failure>>, _) = rayon::join(
        || orbit.xs.par_iter().enumerate().map(|(i, x)| segment(&mut rk.clone(), sh.segment_start(i), x, len, d, i)).collect(),
        || with_dp.then(|| fam.at(orbit.p + h)),
    );
    let mut ends = Vec::with_capacity(segs.len());
    let mut monos = Vec::with_capacity(segs.len());
    for s in segs {
        let (e, m) = s?;
        ends.push(e);
        monos.push(m);
    }
    let dp = if let Some(rk2) = rk2 {
        let rk2 = rk2.map_err(Failure::NoSystem)?;
        let moved: Vec<Result<State, Stop>> =
            orbit.xs.par_iter().enumerate().map(|(i, x)| flow(&mut rk2.clone(), sh.segment_start(i), x, len)).collect();
        let mut dp = Vec::with_capacity(moved.len());
        for (i, m) in moved.into_iter().enumerate() {
            let m = m.map_err(Failure::Stopped)?;
            let mut c = [0.0; N_STATE];
            (0..d).for_each(|k| c[k] = (m[k] - ends[i][k]) / h);
            dp.push(c);
        }
        Some(dp)
    } else {
        None
    };
    Ok(Linearised { ends, monos, dp, dim: d })
}

/// Solves `j·x = rhs`; `None` when the solution is not finite (a singular matrix).
pub fn solve(j: &Mat<f64>, rhs: &[f64]) -> Option<Vec<f64>> {
    let n = rhs.len();
    let b = Mat::<f64>::from_fn(n, 1, |r, _| rhs[r]);
    let x = j.partial_piv_lu().solve(&b);
    let v: Vec<f64> = (0..n).map(|r| x[(r, 0)]).collect();
    v.iter().all(|x| x.is_finite()).then_some(v)
}

/// The largest |entry|.
pub fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// A converged orbit: the orbit, its last linearisation (at the converged point), the
/// iterations and the final residual.
#[derive(Debug, Clone)]
pub struct Converged {
    /// the orbit
    pub orbit: Orbit,
    /// the map and its derivatives at `orbit`
    pub lin: Linearised,
    /// Newton iterations taken
    pub iterations: u32,
    /// the largest residual entry at `orbit`
    pub residual: f64,
}

/// Newton on the orbit, with the parameter fixed (`arclength` `None`) or an unknown
/// bound by the row `(t, z_pred)`: t·(z − z_pred) = 0 over the unknowns z = (x_0 … x_{m−1}, p).
pub fn newton<F: Family>(
    fam: &F,
    sh: &Shooting,
    guess: Orbit,
    arclength: Option<(&[f64], &[f64])>,
    set: &Newton,
) -> Result<Converged, Failure> {
    let mut orbit = guess;
    let mut best = f64::INFINITY;
    let mut last_step = f64::INFINITY;
    for it in 0..=set.max_iter {
        let lin = linearise(fam, sh, &orbit, arclength.is_some())?;
        let r = lin.residual(&orbit.xs);
        let res = max_abs(&r);
        if !res.is_finite() {
            return Err(Failure::Diverging { iterations: it, residual: res });
        }
        if res <= set.tol && last_step <= set.tol {
            return Ok(Converged { orbit, lin, iterations: it, residual: res });
        }
        if res > 100.0 * best && it > 1 {
            return Err(Failure::Diverging { iterations: it, residual: res });
        }
        best = best.min(res);
        let d = lin.dim;
        let m = orbit.xs.len();
        let mut rhs: Vec<f64> = r.iter().map(|v| -v).collect();
        let j = match arclength {
            None => lin.jacobian(None),
            Some((t, zp)) => {
                let z = pack(&orbit, d);
                rhs.push(-t.iter().zip(z.iter().zip(zp)).map(|(t, (z, zp))| t * (z - zp)).sum::<f64>());
                lin.jacobian(Some(t))
            }
        };
        let step = solve(&j, &rhs);
        // an unstable orbit: its residual has a floor `growth` times the stable one's
        // (round-off amplified along a segment), while the step it still asks for is
        // below the tolerance: the orbit is fixed to `tol`, as far as Newton can tell
        let fixed = step.as_ref().is_some_and(|dz| last_step <= set.tol && max_abs(dz) <= set.tol);
        if fixed && res <= set.tol * lin.growth() {
            return Ok(Converged { orbit, lin, iterations: it, residual: res });
        }
        if it == set.max_iter {
            return Err(Failure::NotConverged { iterations: it, residual: res });
        }
        let dz = step.ok_or(Failure::Singular)?;
        for i in 0..m {
            for k in 0..d {
                orbit.xs[i][k] += dz[i * d + k];
            }
        }
        if arclength.is_some() {
            orbit.p += dz[m * d];
        }
        last_step = max_abs(&dz);
    }
    unreachable!("the loop returns at max_iter")
}

/// z = (x_0 … x_{m−1}, p): the first d entries of each start, then the parameter.
pub fn pack(orbit: &Orbit, d: usize) -> Vec<f64> {
    let mut z: Vec<f64> = orbit.xs.iter().flat_map(|x| x[..d].iter().copied()).collect();
    z.push(orbit.p);
    z
}

/// The orbit of z (see [`pack`]).
pub fn unpack(z: &[f64], d: usize) -> Orbit {
    let m = (z.len() - 1) / d;
    let xs = (0..m)
        .map(|i| {
            let mut s = [0.0; N_STATE];
            s[..d].copy_from_slice(&z[i * d..(i + 1) * d]);
            s
        })
        .collect();
    Orbit { p: z[m * d], xs }
}

/// A first guess of the orbit through `x` at `p`: the segments' starts where the
/// trajectory from `x` reaches them.
pub fn guess<F: Family>(fam: &F, sh: &Shooting, p: f64, x: &State) -> Result<Orbit, Failure> {
    let mut rk = fam.at(p).map_err(Failure::NoSystem)?;
    let mut xs = vec![*x];
    for i in 1..sh.segments as usize {
        let prev = xs[i - 1];
        xs.push(flow(&mut rk, sh.segment_start(i - 1), &prev, sh.segment_periods()).map_err(Failure::Stopped)?);
    }
    Ok(Orbit { p, xs })
}

/// The largest multiplier's modulus (0 when there are none).
pub fn spectral_radius(mu: &[Multiplier]) -> f64 {
    mu.first().map_or(0.0, |&m| modulus(m))
}

/// Sums x_k² over the ends of the steps it sees.
struct SquareSum {
    k: usize,
    sum: f64,
    count: u64,
}

impl<S: System> super::observer::Observer<S> for SquareSum {
    #[inline(always)]
    fn step(&mut self, _: &super::observer::StepStart<S::Eval>, end: &State, _: &mut [State]) {
        self.sum += end[self.k] * end[self.k];
        self.count += 1;
    }
    #[inline(always)]
    fn wants_tangents(&self, _k: usize) -> bool {
        false
    }
}

/// The response of an orbit: the RMS of state entry `k` over the ends of every step of
/// its `periods` periods from `x` at period `n0` (for the gear, k = Xh: what `rms_xh`
/// is over a record).
pub fn response<S: System>(rk: &mut Rk4<S>, n0: u64, x: &State, periods: u64, k: usize) -> Result<f64, Stop> {
    let mut obs = SquareSum { k, sum: 0.0, count: 0 };
    let mut s = *x;
    for n in n0..n0 + periods {
        rk.period(n, &mut s, &mut [], &mut obs)?;
    }
    Ok((obs.sum / obs.count.max(1) as f64).sqrt())
}
