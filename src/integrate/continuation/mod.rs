//! One-parameter continuation of periodic orbits (Keller's pseudo-arclength, as in
//! AUTO-07p, MatCont and BifurcationKit): from a converged orbit, a step `ds` along the
//! branch's tangent in z = (x_0 … x_{m−1}, p), then Newton on the shooting equations
//! bordered by t·(z − z_pred) = 0, so the branch is followed through folds, and stable
//! and unstable orbits alike. The arclength counts the section's state x_0 and the
//! parameter only, so the steps do not depend on the number of segments.
//!
//! Each converged point's multipliers are the eigenvalues of its monodromy (the product
//! of the segments' M_i from the corrector's last linearisation). Three test functions
//! of them change sign where a bifurcation is crossed:
//! - fold (or branch point): ψ_+ = Re Π (μ_k − 1), a real μ through +1 (a fold when the
//!   parameter turns, dp/ds changing sign; else a branch point);
//! - period doubling: ψ_− = Re Π (μ_k + 1), a real μ through −1;
//! - Neimark–Sacker: ψ_ns = Re Π_{j<k} (μ_j·μ_k − 1), a pair with μ_j·μ_k = 1 (kept
//!   only when the pair on the circle is complex; a real pair μ, 1/μ is a neutral saddle,
//!   no bifurcation).
//!
//! A sign change between two points is located by the Illinois variant of regula falsi
//! in the arclength from the first of them, each trial point corrected on the hyperplane
//! of its arclength, until the parameter moves by at most `locate_tol`. At a period
//! doubling, [`switch_at_doubling`] starts the doubled orbit's branch (twice the period).

mod curve;
mod locate;
mod switch;

pub use curve::{curve, curve_on, curve_point_again, Curve, CurvePoint, CurveSettings, CurveStep};
use locate::{graze, locate};
pub use switch::{away, switch_at_doubling, switched_again};

use super::floquet::{modulus, Multiplier};
use super::shooting::{
    newton, pack, response, solve, spectral_radius, unpack, Converged, Failure, Family, Linearised, Newton, Orbit, Shooting,
    Switches,
};
use crate::model::State;

/// The settings of a continuation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// the parameter's range: the branch ends where it leaves it
    pub p_min: f64,
    /// see `p_min`
    pub p_max: f64,
    /// the first arclength step
    pub ds: f64,
    /// the smallest step: a corrector that fails at it ends the branch
    pub ds_min: f64,
    /// the largest step
    pub ds_max: f64,
    /// at most this many points
    pub max_points: usize,
    /// the corrector's Newton
    pub newton: Newton,
    /// a special point is located until the parameter moves by at most this
    pub locate_tol: f64,
    /// end the branch at the first special point of this kind, locating no other kind (a
    /// two-parameter curve's slices); `None`: follow it to its end, locating every kind
    pub stop_at: Option<Special>,
}

impl Settings {
    /// Whether test function `which` (0: ψ_+, 1: ψ_−, 2: ψ_ns) is located: every one, or
    /// with `stop_at` only the one of that kind (a slice of a curve passes the others).
    fn locates(&self, which: usize) -> bool {
        match self.stop_at {
            None => true,
            Some(Special::Fold | Special::BranchPoint) => which == 0,
            Some(Special::PeriodDoubling) => which == 1,
            Some(Special::NeimarkSacker) => which == 2,
            Some(_) => false,
        }
    }
}

/// What is special about a point of a branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Special {
    /// where the branch starts
    Start,
    /// a real multiplier through +1 where the parameter turns
    Fold,
    /// a real multiplier through +1 where the parameter does not turn
    BranchPoint,
    /// a real multiplier through −1
    PeriodDoubling,
    /// a complex pair through the unit circle
    NeimarkSacker,
    /// the map is not smooth here: the orbit's switches change (a contact state appears
    /// or goes), or a test function changes sign across a jump of the multipliers (no
    /// real multiplier near +1 or −1 at the located point)
    Grazing,
    /// where the branch ends (the reason is the branch's)
    End,
}

impl Special {
    /// The `special` column's value.
    pub fn as_str(self) -> &'static str {
        match self {
            Special::Start => "start",
            Special::Fold => "fold",
            Special::BranchPoint => "branch_point",
            Special::PeriodDoubling => "period_doubling",
            Special::NeimarkSacker => "neimark_sacker",
            Special::Grazing => "grazing",
            Special::End => "end",
        }
    }
}

/// One point of a branch.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// the parameter
    pub p: f64,
    /// the state at the section (the first segment's start)
    pub x: State,
    /// the starts of every segment
    pub xs: Vec<State>,
    /// every multiplier of the orbit's map, largest modulus first
    pub multipliers: Vec<Multiplier>,
    /// the RMS over the orbit of the family's response entry ([`Family::response_index`])
    pub response: f64,
    /// the orbit's switches, for a system that has them ([`Family::switches`])
    pub switches: Option<Switches>,
    /// the outcome the system is built from ([`Family::outcome`])
    pub outcome: Option<f64>,
    /// what is special here, if anything
    pub special: Option<Special>,
    /// a located point's last secant change in the parameter (its uncertainty)
    pub p_err: Option<f64>,
    /// the corrector's iterations
    pub iterations: u32,
    /// the residual at the point
    pub residual: f64,
    /// the arclength step that reached it
    pub ds: f64,
    /// the point (its index in the branch) whose state and tangent this one was corrected
    /// from: the last regular point before it; `None` for a branch's start
    pub base: Option<usize>,
    /// the predictor's arclength from `base` (the located points' is the locator's last)
    pub s: f64,
    /// the unit tangent here, over z = (x_0 … x_{m−1}, p), for the points later points
    /// are corrected from (the start and the regular points); `None` for located points
    pub tangent: Option<Vec<f64>>,
}

impl Point {
    /// Stable: every multiplier inside the unit circle.
    pub fn stable(&self) -> bool {
        self.multipliers.iter().all(|&m| modulus(m) < 1.0)
    }
    /// How many multipliers lie outside the unit circle.
    pub fn unstable(&self) -> usize {
        self.multipliers.iter().filter(|&&m| modulus(m) > 1.0).count()
    }
}

/// A followed branch: its orbit's period and segments, its points in order, and why it
/// ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Branch {
    /// how the orbits were shot
    pub shooting: Shooting,
    /// the points in arclength order
    pub points: Vec<Point>,
    /// why the branch ended
    pub end: String,
}

/// The three test functions of a point's multipliers: (ψ_+, ψ_−, ψ_ns).
pub fn tests(mu: &[Multiplier]) -> [f64; 3] {
    let prod = |f: &dyn Fn(Multiplier) -> Multiplier| {
        mu.iter().fold((1.0, 0.0), |(a, b), &m| {
            let (c, d) = f(m);
            (a * c - b * d, a * d + b * c)
        })
    };
    let plus = prod(&|(re, im)| (re - 1.0, im)).0;
    let minus = prod(&|(re, im)| (re + 1.0, im)).0;
    let mut ns = (1.0f64, 0.0f64);
    for j in 0..mu.len() {
        for k in j + 1..mu.len() {
            let (a, b) = mu[j];
            let (c, d) = mu[k];
            let (re, im) = (a * c - b * d - 1.0, a * d + b * c);
            ns = (ns.0 * re - ns.1 * im, ns.0 * im + ns.1 * re);
        }
    }
    [plus, minus, ns.0]
}

/// The unit tangent of the branch at a converged point: the null vector of the bordered
/// Jacobian [J_x J_p; t_prev], oriented along `t_prev`, normalised over (x_0, p).
fn tangent(lin: &Linearised, t_prev: &[f64]) -> Option<Vec<f64>> {
    let j = lin.jacobian(Some(t_prev));
    let n = t_prev.len();
    let mut rhs = vec![0.0; n];
    rhs[n - 1] = 1.0;
    let mut t = solve(&j, &rhs)?;
    let d = lin.dim;
    let norm = (t[..d].iter().map(|v| v * v).sum::<f64>() + t[n - 1] * t[n - 1]).sqrt();
    if !(norm.is_finite() && norm > 0.0) {
        return None;
    }
    let dot: f64 = t.iter().zip(t_prev).map(|(a, b)| a * b).sum();
    let s = if dot < 0.0 { -1.0 / norm } else { 1.0 / norm };
    t.iter_mut().for_each(|v| *v *= s);
    Some(t)
}

/// The arclength inner product: x_0's entries and p.
fn arc_dot(a: &[f64], b: &[f64], d: usize) -> f64 {
    let n = a.len();
    a[..d].iter().zip(&b[..d]).map(|(x, y)| x * y).sum::<f64>() + a[n - 1] * b[n - 1]
}

/// The arclength row for the corrector: t over (x_0, p), zero on the other segments.
fn arc_row(t: &[f64], d: usize) -> Vec<f64> {
    let n = t.len();
    let mut r = vec![0.0; n];
    r[..d].copy_from_slice(&t[..d]);
    r[n - 1] = t[n - 1];
    r
}

/// A converged orbit as a branch point.
fn point<F: Family>(fam: &F, sh: &Shooting, c: &Converged, ds: f64) -> Result<Point, Failure> {
    let multipliers = c.lin.multipliers().ok_or(Failure::Singular)?;
    let mut rk = fam.at(c.orbit.p).map_err(Failure::NoSystem)?;
    let response = response(&mut rk, sh.n0, &c.orbit.xs[0], sh.periods, fam.response_index()).map_err(Failure::Stopped)?;
    let switches = fam.switches(&mut rk, sh.n0, &c.orbit.xs[0], sh.periods).map_err(Failure::Stopped)?;
    Ok(Point {
        switches,
        outcome: fam.outcome(c.orbit.p),
        p: c.orbit.p,
        x: c.orbit.xs[0],
        xs: c.orbit.xs.clone(),
        multipliers,
        response,
        special: None,
        p_err: None,
        iterations: c.iterations,
        residual: c.residual,
        ds,
        base: None,
        s: 0.0,
        tangent: None,
    })
}

/// A branch's start at a converged orbit `start`: the point with its tangent (oriented
/// along the parameter's `sign`), and the linearisation with the parameter column.
fn start_point<F: Family>(fam: &F, sh: &Shooting, start: &Converged, sign: f64) -> Result<(Point, Linearised), String> {
    let mut first = point(fam, sh, start, 0.0).map_err(|e| format!("the start's multipliers: {e}"))?;
    first.special = Some(Special::Start);
    let n = start.orbit.xs.len() * start.lin.dim + 1;
    let mut e_p = vec![0.0; n];
    e_p[n - 1] = sign;
    let lin = match start.lin.dp {
        Some(_) => start.lin.clone(),
        None => super::shooting::linearise(fam, sh, &start.orbit, true).map_err(|e| format!("at the start: {e}"))?,
    };
    let t = tangent(&lin, &e_p).ok_or("the start's tangent cannot be had (a singular Jacobian)")?;
    first.tangent = Some(t);
    Ok((first, lin))
}

/// The start of a branch again from the guess it was converged from: Newton at fixed p
/// from the orbit through `x` at `p`, then the start's point and tangent, as [`from_guess`]
/// makes them (so a stored start can be re-derived bit for bit).
pub fn start_again<F: Family>(fam: &F, sh: &Shooting, p: f64, x: &State, sign: f64, set: &Newton) -> Result<Point, String> {
    let g = super::shooting::guess(fam, sh, p, x).map_err(|e| e.to_string())?;
    let c = newton(fam, sh, g, None, set).map_err(|e| e.to_string())?;
    start_point(fam, sh, &c, sign).map(|(p, _)| p)
}

/// A point again from its base: the predictor at arclength `s` from `base` along the
/// base's tangent, corrected on its hyperplane, with its multipliers, response, switches
/// and (when `with_tangent`) its tangent, as the branch made it. `base` must hold a
/// tangent. A stored point re-derived this way is the same bits.
pub fn point_again<F: Family>(
    fam: &F,
    sh: &Shooting,
    base: &Point,
    s: f64,
    ds: f64,
    with_tangent: bool,
    set: &Newton,
) -> Result<Point, String> {
    let t = base.tangent.as_ref().ok_or("the base point holds no tangent")?;
    let d = (t.len() - 1) / base.xs.len().max(1);
    let z = pack(&Orbit { p: base.p, xs: base.xs.clone() }, d);
    let c = corrected(fam, sh, &z, t, s, set, d).map_err(|e| e.to_string())?;
    let mut pt = point(fam, sh, &c, ds).map_err(|e| e.to_string())?;
    if with_tangent {
        pt.tangent = Some(tangent(&c.lin, t).ok_or("the tangent cannot be had (a singular Jacobian)")?);
    }
    pt.s = s;
    Ok(pt)
}

/// The point at arclength `s` from `z0` along `t` (a predictor there, corrected on the
/// hyperplane t·(z − z0 − s·t) = 0 of its arclength).
fn corrected<F: Family>(
    fam: &F,
    sh: &Shooting,
    z0: &[f64],
    t: &[f64],
    s: f64,
    set: &Newton,
    d: usize,
) -> Result<Converged, Failure> {
    let zp: Vec<f64> = z0.iter().zip(t).map(|(z, t)| z + s * t).collect();
    let row = arc_row(t, d);
    newton(fam, sh, unpack(&zp, d), Some((&row, &zp)), set)
}

/// Follows the branch through `start` (a converged orbit) in the direction of `sign`
/// (+1: the parameter first increases), with the special points located on the way.
pub fn follow<F: Family>(fam: &F, sh: &Shooting, start: Converged, sign: f64, set: &Settings) -> Branch {
    follow_with(fam, sh, start, sign, set, &mut |_| {})
}

/// Whether System I's outcome jumps from `a` to `b` over a step of `dp`, against the rate
/// `rate` (|Δ outcome|/|Δp|) of the step before: by more than [`MODEL_CHANGE`] of the
/// larger and more than ten times what that rate gives.
fn outcome_jumps(a: f64, b: f64, dp: f64, rate: Option<f64>) -> bool {
    let d = (b - a).abs();
    d > MODEL_CHANGE * a.abs().max(b.abs()) && rate.is_none_or(|r| d > 10.0 * r * dp.abs())
}

/// The relative jump of the outcome that may make two systems (as the transitions'
/// `model_change`).
pub const MODEL_CHANGE: f64 = 0.05;

/// How near a real multiplier must be to +1 (a fold, a branch point) or −1 (a period
/// doubling) at the located point for that kind to be claimed. Where none is, the test
/// function changed sign across a jump of the multipliers (on the gear's unstable 2T
/// branch: +1106 → −1115 within 2·10⁻¹⁰ in Ω), which is the map being nonsmooth there,
/// not a multiplier passing ±1: the point is `grazing`. The located smooth crossings seen
/// so far came within 10⁻² of ±1 (the gear's fold: 0.9967; the oracles': 10⁻⁶); a
/// steeper smooth one could land farther, so this is a measured margin, not a bound.
pub const AT_POINT: f64 = 0.1;

/// Whether a real multiplier of `mu` is within [`AT_POINT`] of `target`.
fn real_near(mu: &[Multiplier], target: f64) -> bool {
    mu.iter().any(|&(re, im)| im.abs() <= AT_POINT && (re - target).abs() <= AT_POINT)
}

/// The kind of a sign change of test function `which` (0: ψ_+, 1: ψ_−, 2: ψ_ns) whose
/// located point has multipliers `mu`, where the parameter `turned` between the
/// bracket's points. A ψ_± change with no real multiplier near ±1 at its located point
/// is a jump (`grazing`); one whose location failed (`fell_back`: `mu` are the far
/// point's) keeps the kind of its test function, to its bracket. `None`: a ψ_ns change
/// whose pair on the circle is real (a neutral saddle).
fn kind_of(which: usize, mu: &[Multiplier], turned: bool, fell_back: bool) -> Option<Special> {
    match which {
        0 | 1 if !fell_back && !real_near(mu, if which == 0 { 1.0 } else { -1.0 }) => Some(Special::Grazing),
        0 if turned => Some(Special::Fold),
        0 => Some(Special::BranchPoint),
        1 => Some(Special::PeriodDoubling),
        _ => on_circle_pair_is_complex(mu).then_some(Special::NeimarkSacker),
    }
}

/// A branch that takes this many points in a row at `ds_min`, each needing more than 6
/// corrector iterations, ends: Newton converges only linearly there (on the gear: where
/// the map is not smooth), and the branch would crawl to `max_points`.
pub const STALL: usize = 10;

/// [`follow`] that hands each point to `progress` as it is found, in the order of the
/// branch's points.
pub fn follow_with<F: Family>(
    fam: &F,
    sh: &Shooting,
    start: Converged,
    sign: f64,
    set: &Settings,
    progress: &mut dyn FnMut(&Point),
) -> Branch {
    let first = match start_point(fam, sh, &start, sign) {
        Ok((p, _)) => p,
        Err(end) => return Branch { shooting: *sh, points: Vec::new(), end },
    };
    progress(&first);
    follow_on(fam, sh, vec![first], set, progress)
}

/// The step after a regular point reached with step `ds` in `iterations` corrector
/// iterations: fast convergence lengthens it, slow shortens it.
fn next_step(ds: f64, iterations: u32, set: &Settings) -> f64 {
    match iterations {
        0..=3 => (ds * 1.5).min(set.ds_max),
        4..=6 => ds,
        _ => (ds * 0.7).max(set.ds_min),
    }
}

/// Whether a regular point counts towards [`STALL`]: reached at `ds_min` in more than 6
/// corrector iterations.
fn crawls(p: &Point, set: &Settings) -> bool {
    p.ds <= set.ds_min && p.iterations > 6
}

/// The branch `points` followed on from its last point, as [`follow_with`] would have
/// gone on: `points` is a branch's start and the points `follow_with` made after it, up
/// to a regular point (one that keeps a tangent). Everything the loop carries from one
/// point to the next (the base and its tangent, the next step, the outcome's rate, the
/// crawl count) is a function of those points, so a branch resumed from what an
/// interrupted run stored is the same bits as one that never stopped. One unit: the
/// predictor–corrector loop with its step control, the test functions' sign changes
/// located between two points, grazing and the model-change stop share its state.
pub fn follow_on<F: Family>(
    fam: &F,
    sh: &Shooting,
    mut points: Vec<Point>,
    set: &Settings,
    progress: &mut dyn FnMut(&Point),
) -> Branch {
    let Some(last) = points.last().filter(|p| p.tangent.is_some()) else {
        return Branch { shooting: *sh, points, end: "a branch goes on only from a point that keeps its tangent".into() };
    };
    let mut t = last.tangent.clone().expect("filtered on its tangent");
    let n = t.len();
    let d = (n - 1) / last.xs.len().max(1);
    // the point later points are corrected from
    let mut base = points.len() - 1;
    let mut z = pack(&Orbit { p: last.p, xs: last.xs.clone() }, d);
    let (mut ds, mut outcome_rate) = match last.base {
        // a start: the first step, no rate yet
        None => (set.ds, None),
        Some(b) => {
            let rate = match (points[b].outcome, last.outcome) {
                (Some(a), Some(o)) => Some((o - a).abs() / (last.p - points[b].p).abs().max(f64::MIN_POSITIVE)),
                _ => None,
            };
            (next_step(last.ds, last.iterations, set), rate)
        }
    };
    // points in a row at ds_min that needed more than 6 iterations (the regular points
    // after the start, from the end)
    let regular = points.iter().skip(1).filter(|p| p.tangent.is_some());
    let mut crawl = regular.rev().take_while(|p| crawls(p, set)).count();
    let end = loop {
        if points.len() >= set.max_points {
            break format!("max_points = {} reached", set.max_points);
        }
        let prev = points.last().expect("the start is there").clone();
        let step = corrected(fam, sh, &z, &t, ds, &set.newton, d).and_then(|c| {
            let t_new = tangent(&c.lin, &t).ok_or(Failure::Singular)?;
            Ok((c, t_new))
        });
        let (c, t_new) = match step {
            Ok((c, t_new)) if arc_dot(&t, &t_new, d) >= 0.9 => (c, t_new),
            Ok(_) | Err(_) if ds * 0.5 >= set.ds_min => {
                ds *= 0.5;
                continue;
            }
            Ok(_) => break format!("the tangent turns by more than 25° at the smallest step ds_min = {:.2e}", set.ds_min),
            Err(e) => break format!("{e} at the smallest step ds_min = {:.2e} (p = {:.9})", set.ds_min, prev.p),
        };
        let mut pt = match point(fam, sh, &c, ds) {
            Ok(p) => p,
            Err(e) => break format!("{e} (p = {:.9})", c.orbit.p),
        };
        pt.base = Some(base);
        pt.s = ds;
        pt.tangent = Some(t_new.clone());
        // special points between prev and pt
        let (ta, tb) = (tests(&prev.multipliers), tests(&pt.multipliers));
        let mut found = Vec::new();
        // a special point that could not be located: the new point itself carries it
        let mut mark: Option<(Special, f64)> = None;
        for which in 0..3 {
            if ta[which] == 0.0 || tb[which] == 0.0 || (ta[which] < 0.0) == (tb[which] < 0.0) || !set.locates(which) {
                continue;
            }
            // located, or (when a corrector of the location fails) the far point of the
            // bracket, its p_err the bracket: never dropped
            let located = locate(fam, sh, &z, &t, (ta[which], ds, tb[which]), which, set, d).and_then(|(lc, err, s)| {
                let mut sp = point(fam, sh, &lc, ds)?;
                sp.s = s;
                Ok((sp, err, arc_dot(&pack(&lc.orbit, d), &t, d)))
            });
            let fell_back = located.is_err();
            let (mut sp, err, at) = located.unwrap_or_else(|_| (pt.clone(), (pt.p - prev.p).abs(), ds));
            sp.base = Some(base);
            let turned = (t[n - 1] < 0.0) != (t_new[n - 1] < 0.0);
            let kind = kind_of(which, &sp.multipliers, turned, fell_back).filter(|&k| {
                // a jump seen by both test functions is one nonsmooth point
                k != Special::Grazing
                    || !found.iter().any(|(_, f): &(f64, Point)| {
                        f.special == Some(Special::Grazing) && (f.p - sp.p).abs() <= 10.0 * set.locate_tol
                    })
            });
            match kind {
                Some(kind) if fell_back => mark = Some((kind, err)),
                Some(kind) => {
                    sp.special = Some(kind);
                    sp.p_err = Some(err);
                    found.push((at, sp));
                }
                None => {}
            }
        }
        if let (Some(a), Some(b)) = (prev.outcome, pt.outcome) {
            if outcome_jumps(a, b, pt.p - prev.p, outcome_rate) {
                break format!(
                    "model_change: the system's outcome (System I's initial wear) jumps {a:.1} → {b:.1} between p = {:.9} and {:.9}: the two sides are different systems",
                    prev.p, pt.p
                );
            }
            outcome_rate = Some((b - a).abs() / (pt.p - prev.p).abs().max(f64::MIN_POSITIVE));
        }
        if let (Some(a), Some(b)) = (prev.switches, pt.switches) {
            // a change of the switches is located where it is felt: the leading
            // multiplier's modulus changes tenfold across it (the gear's orbits change
            // contact state ~950 times per 256 periods, and near-grazing extrema come and
            // go all along a branch; each row's `switches` says so)
            let felt =
                (spectral_radius(&pt.multipliers).ln() - spectral_radius(&prev.multipliers).ln()).abs() > std::f64::consts::LN_10;
            if a.count != b.count && felt && set.stop_at.is_none_or(|k| k == Special::Grazing) {
                match graze(fam, sh, &z, &t, ds, a.count, set, d) {
                    Some(mut g) => {
                        g.base = Some(base);
                        found.push((arc_dot(&pack(&Orbit { p: g.p, xs: g.xs.clone() }, d), &t, d), g))
                    }
                    // a corrector of the bisection failed: the far point, to the bracket
                    None => mark = mark.or(Some((Special::Grazing, (pt.p - prev.p).abs()))),
                }
            }
        }
        found.sort_by(|a, b| a.0.total_cmp(&b.0));
        let stop = set.stop_at.and_then(|k| found.iter().position(|f| f.1.special == Some(k)));
        if let Some(i) = stop {
            let kind = found[i].1.special.map_or("", |k| k.as_str());
            let at = found[i].1.p;
            for f in found.into_iter().take(i + 1) {
                progress(&f.1);
                points.push(f.1);
            }
            break format!("stopped at the {kind} at p = {at:.9}");
        }
        for f in found {
            progress(&f.1);
            points.push(f.1);
        }
        if let Some((kind, err)) = mark {
            pt.special = Some(kind);
            pt.p_err = Some(err);
            if set.stop_at == Some(kind) {
                progress(&pt);
                let at = pt.p;
                points.push(pt);
                break format!("stopped at the {} at p = {at:.9} (to its bracket, {err:.1e})", kind.as_str());
            }
        }
        let p = pt.p;
        let leaving = !(set.p_min..=set.p_max).contains(&p);
        if leaving && pt.special.is_none() {
            pt.special = Some(Special::End);
        }
        progress(&pt);
        points.push(pt);
        base = points.len() - 1;
        if leaving {
            break format!("left the range [{}, {}] at p = {p:.9}", set.p_min, set.p_max);
        }
        crawl = if crawls(&points[base], set) { crawl + 1 } else { 0 };
        if crawl >= STALL {
            break format!(
                "stalled: {STALL} points in a row at the smallest step ds_min = {:.2e}, each needing more than 6 corrector iterations (p = {p:.9}): Newton converges only linearly here, as where the map is not smooth",
                set.ds_min
            );
        }
        // step control: fast convergence lengthens the step, slow shortens it
        ds = next_step(ds, c.iterations, set);
        z = pack(&c.orbit, d);
        t = t_new;
    };
    if let Some(last) = points.last_mut() {
        if last.special.is_none() {
            last.special = Some(Special::End);
        }
    }
    Branch { shooting: *sh, points, end }
}

/// Whether the pair of multipliers nearest the unit circle (their product nearest 1) is
/// a complex-conjugate pair.
fn on_circle_pair_is_complex(mu: &[Multiplier]) -> bool {
    let near = mu.iter().min_by(|a, b| (modulus(**a) - 1.0).abs().total_cmp(&(modulus(**b) - 1.0).abs()));
    near.is_some_and(|m| m.1.abs() > 1e-9 * modulus(*m).max(1.0))
}

/// Continues a branch from a guess of an orbit at `p` through `x`: Newton at fixed p,
/// then [`follow`] in the direction `sign`.
pub fn from_guess<F: Family>(fam: &F, sh: &Shooting, p: f64, x: &State, sign: f64, set: &Settings) -> Result<Branch, Failure> {
    let g = super::shooting::guess(fam, sh, p, x)?;
    let c = newton(fam, sh, g, None, &set.newton)?;
    Ok(follow(fam, sh, c, sign, set))
}

#[cfg(test)]
mod tests {
    use super::{kind_of, Special};

    #[test]
    fn a_kind_is_claimed_only_with_its_multiplier_at_the_point_issue_39() {
        let tiny = (4e-6, 0.0);
        // the gear's fold (located, 0.9967) and an oracle's doubling (−1 + 1e-6)
        assert_eq!(kind_of(0, &[(0.9967, 0.0), tiny], true, false), Some(Special::Fold));
        assert_eq!(kind_of(0, &[(1.0 + 1e-6, 0.0), tiny], false, false), Some(Special::BranchPoint));
        assert_eq!(kind_of(1, &[(-1.0 + 1e-6, 0.0), tiny], false, false), Some(Special::PeriodDoubling));
        // the gear's unstable 2T branch: +1106 → −1115 (both tests change sign), and
        // −1.75 / 1.38 at the located points of a jump through 0
        assert_eq!(kind_of(0, &[(1106.41, 0.0), tiny], true, false), Some(Special::Grazing));
        assert_eq!(kind_of(1, &[(1106.41, 0.0), tiny], true, false), Some(Special::Grazing));
        assert_eq!(kind_of(1, &[(-1.7512, 0.0), tiny], false, false), Some(Special::Grazing));
        assert_eq!(kind_of(0, &[(1.3816, 0.0), tiny], true, false), Some(Special::Grazing));
        // a complex pair near +1 is not a real multiplier at +1
        assert_eq!(kind_of(0, &[(1.0, 0.5), (1.0, -0.5)], true, false), Some(Special::Grazing));
        // a location that failed keeps its test function's kind, to its bracket
        assert_eq!(kind_of(0, &[(1106.41, 0.0)], true, true), Some(Special::Fold));
        assert_eq!(kind_of(1, &[(1106.41, 0.0)], false, true), Some(Special::PeriodDoubling));
    }
}
