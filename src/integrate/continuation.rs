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

use super::floquet::{modulus, Multiplier};
use super::shooting::{
    max_abs, newton, pack, response, solve, spectral_radius, unpack, Converged, Failure, Family, Linearised, Newton, Orbit,
    Shooting, Switches,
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
    /// end the branch at the first special point of this kind (a two-parameter curve's
    /// slices); `None`: follow it to its end
    pub stop_at: Option<Special>,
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
    /// the orbit's switches change (a contact state appears or goes): the map is not
    /// smooth here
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
    })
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

/// Locates the zero of test function `which` between `a` (arclength 0 from `za`, tangent
/// `ta`) and the point at arclength `sb` whose test value is `fb`: Illinois regula falsi
/// until the parameter moves by at most `tol` (at most 40 trials).
#[allow(clippy::too_many_arguments)]
fn locate<F: Family>(
    fam: &F,
    sh: &Shooting,
    za: &[f64],
    ta: &[f64],
    (fa, sb, fb): (f64, f64, f64),
    which: usize,
    set: &Settings,
    d: usize,
) -> Result<(Converged, f64), Failure> {
    let (mut lo, mut flo, mut hi, mut fhi) = (0.0, fa, sb, fb);
    let mut side = 0i8;
    let mut last_p = f64::NAN;
    let mut best: Option<(Converged, f64)> = None;
    for _ in 0..40 {
        let s = if flo == fhi { 0.5 * (lo + hi) } else { (lo * fhi - hi * flo) / (fhi - flo) };
        let s = if s <= lo.min(hi) || s >= lo.max(hi) { 0.5 * (lo + hi) } else { s };
        let c = corrected(fam, sh, za, ta, s, &set.newton, d)?;
        let mu = c.lin.multipliers().ok_or(Failure::Singular)?;
        let f = tests(&mu)[which];
        let moved = (c.orbit.p - last_p).abs();
        last_p = c.orbit.p;
        let done = moved <= set.locate_tol || f == 0.0;
        best = Some((c, moved));
        if done {
            break;
        }
        if (f < 0.0) == (flo < 0.0) {
            lo = s;
            flo = f;
            if side == -1 {
                fhi *= 0.5;
            }
            side = -1;
        } else {
            hi = s;
            fhi = f;
            if side == 1 {
                flo *= 0.5;
            }
            side = 1;
        }
    }
    best.ok_or(Failure::Singular)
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

/// [`follow`] that hands each point to `progress` as it is found. One unit: the
/// predictor–corrector loop with its step control, the test functions' sign changes
/// located between two points, grazing and the model-change stop share its state.
pub fn follow_with<F: Family>(
    fam: &F,
    sh: &Shooting,
    start: Converged,
    sign: f64,
    set: &Settings,
    progress: &mut dyn FnMut(&Point),
) -> Branch {
    let d = start.lin.dim;
    let n = start.orbit.xs.len() * d + 1;
    let mut points = Vec::new();
    let mut first = match point(fam, sh, &start, 0.0) {
        Ok(p) => p,
        Err(e) => return Branch { shooting: *sh, points, end: format!("the start's multipliers: {e}") },
    };
    first.special = Some(Special::Start);
    progress(&first);
    points.push(first);
    let mut outcome_rate: Option<f64> = None;
    // the start's tangent: oriented along the parameter
    let mut e_p = vec![0.0; n];
    e_p[n - 1] = sign;
    let mut lin = start.lin.clone();
    if lin.dp.is_none() {
        match super::shooting::linearise(fam, sh, &start.orbit, true) {
            Ok(l) => lin = l,
            Err(e) => return Branch { shooting: *sh, points, end: format!("at the start: {e}") },
        }
    }
    let Some(mut t) = tangent(&lin, &e_p) else {
        return Branch { shooting: *sh, points, end: "the start's tangent cannot be had (a singular Jacobian)".into() };
    };
    let mut z = pack(&start.orbit, d);
    let mut ds = set.ds;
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
        // special points between prev and pt
        let (ta, tb) = (tests(&prev.multipliers), tests(&pt.multipliers));
        let mut found = Vec::new();
        // a special point that could not be located: the new point itself carries it
        let mut mark: Option<(Special, f64)> = None;
        for which in 0..3 {
            if ta[which] == 0.0 || tb[which] == 0.0 || (ta[which] < 0.0) == (tb[which] < 0.0) {
                continue;
            }
            // located, or (when a corrector of the location fails) the far point of the
            // bracket, its p_err the bracket: never dropped
            let located = locate(fam, sh, &z, &t, (ta[which], ds, tb[which]), which, set, d)
                .and_then(|(lc, err)| Ok((point(fam, sh, &lc, ds)?, err, arc_dot(&pack(&lc.orbit, d), &t, d))));
            let fell_back = located.is_err();
            let (mut sp, err, at) = located.unwrap_or_else(|_| (pt.clone(), (pt.p - prev.p).abs(), ds));
            let kind = match which {
                0 if (t[n - 1] < 0.0) != (t_new[n - 1] < 0.0) => Some(Special::Fold),
                0 => Some(Special::BranchPoint),
                1 => Some(Special::PeriodDoubling),
                _ => on_circle_pair_is_complex(&sp.multipliers).then_some(Special::NeimarkSacker),
            };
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
            if a.count != b.count && felt {
                match graze(fam, sh, &z, &t, ds, a.count, set, d) {
                    Some(g) => found.push((arc_dot(&pack(&Orbit { p: g.p, xs: g.xs.clone() }, d), &t, d), g)),
                    // a corrector of the bisection failed: the far point, to the bracket
                    None => mark = mark.or(Some((Special::Grazing, (pt.p - prev.p).abs()))),
                }
            }
        }
        found.sort_by(|a, b| a.0.total_cmp(&b.0));
        for f in &found {
            progress(&f.1);
        }
        let stop = set.stop_at.and_then(|k| found.iter().position(|f| f.1.special == Some(k)));
        if let Some(i) = stop {
            let kind = found[i].1.special.map_or("", |k| k.as_str());
            let at = found[i].1.p;
            points.extend(found.into_iter().take(i + 1).map(|f| f.1));
            break format!("stopped at the {kind} at p = {at:.9}");
        }
        points.extend(found.into_iter().map(|f| f.1));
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
        if leaving {
            break format!("left the range [{}, {}] at p = {p:.9}", set.p_min, set.p_max);
        }
        // step control: fast convergence lengthens the step, slow shortens it
        ds = match c.iterations {
            0..=3 => (ds * 1.5).min(set.ds_max),
            4..=6 => ds,
            _ => (ds * 0.7).max(set.ds_min),
        };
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

/// One point of a two-parameter curve: the second parameter and the special point
/// located in the first there.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePoint {
    /// the second parameter
    pub p2: f64,
    /// the located point (its `p` is the first parameter)
    pub point: Point,
    /// the regular point of its slice's branch before it (where the next slice starts)
    pub before: Point,
}

/// A curve of fold or period-doubling points in two parameters, and why it ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// fold or period doubling
    pub kind: Special,
    /// the curve's points in the order of the second parameter
    pub points: Vec<CurvePoint>,
    /// why it ended
    pub end: String,
}

/// The settings of a two-parameter curve: the second parameter's range and step (halved
/// on a failure down to `dp2_min`), and the slices' continuation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveSettings {
    /// the far end of the second parameter (the curve runs from the start towards it)
    pub p2_end: f64,
    /// the first step of the second parameter
    pub dp2: f64,
    /// the smallest step: where no point is found at it, the curve ends
    pub dp2_min: f64,
    /// the slices' continuation settings (`p_min`, `p_max`, `ds`, `ds_max`, `stop_at`
    /// are set per slice)
    pub slice: Settings,
}

/// The curve of a located fold or period doubling `start` (found at second parameter
/// `p2_0` on a branch whose regular point before it is `before`) as the second parameter
/// moves to `set.p2_end`. At each step the branch is taken up again `slice.ds` before
/// where the curve's slope puts the special point, from the state of the last slice's
/// regular point about as far from it (Newton where the orbit is regular, not at the
/// special point, where M − I is singular; `before` should be about as far), followed
/// towards the special point and the
/// point of the same kind located again. Where none is found even at the smallest step,
/// the curve ends: the bifurcation is gone there (a cusp where two folds meet, the tip
/// of a doubling tongue), or the curve turns back in the second parameter. `make(p2)` is
/// the one-parameter family at a value of the second.
pub fn curve<F: Family, M: Fn(f64) -> Result<F, String>>(
    make: M,
    sh: &Shooting,
    before: &Point,
    start: &Point,
    p2_0: f64,
    set: &CurveSettings,
    progress: &mut dyn FnMut(&CurvePoint),
) -> Curve {
    let kind = start.special.unwrap_or(Special::Fold);
    let first = CurvePoint { p2: p2_0, point: start.clone(), before: before.clone() };
    progress(&first);
    let mut points = vec![first];
    let dir = (set.p2_end - p2_0).signum();
    let mut dp2 = set.dp2.abs();
    let end = loop {
        let last = points.last().expect("the start is there").clone();
        if (set.p2_end - last.p2) * dir <= 0.0 {
            break format!("reached the end of the range at p2 = {:.9}", last.p2);
        }
        let p2 = if (set.p2_end - last.p2).abs() < dp2 { set.p2_end } else { last.p2 + dir * dp2 };
        let gap = last.point.p - last.before.p;
        let approach = if gap < 0.0 { -1.0 } else { 1.0 };
        let margin = set.slice.ds;
        // the slope of the curve so far: the slice starts where the last one did,
        // moved by the shift of the special point it predicts (a fold that moves towards
        // the start would otherwise pass it)
        let slope = match points.len() {
            0 | 1 => 0.0,
            n => (points[n - 1].point.p - points[n - 2].point.p) / (points[n - 1].p2 - points[n - 2].p2),
        };
        let p1 = last.point.p + slope * (p2 - last.p2) - approach * margin;
        let found = make(p2).map_err(Failure::NoSystem).and_then(|fam| {
            let slice = Settings {
                p_min: p1 - 40.0 * margin,
                p_max: p1 + 40.0 * margin,
                ds: 0.5 * margin,
                ds_max: 2.0 * margin,
                max_points: 80,
                stop_at: Some(kind),
                ..set.slice
            };
            let b = from_guess(&fam, sh, p1, &last.before.x, approach, &slice)?;
            let Some(i) = b.points.iter().position(|p| p.special == Some(kind)) else { return Ok(None) };
            // the next slice starts from the regular point whose distance to it is nearest
            // `slice.ds` (the state there stands for the state at that distance)
            let off = |p: &Point| ((p.p - b.points[i].p).abs() - margin).abs();
            let regular = b.points[..i].iter().filter(|p| matches!(p.special, None | Some(Special::Start)));
            let before = regular.min_by(|p, q| off(p).total_cmp(&off(q))).unwrap_or(&b.points[0]).clone();
            Ok(Some((b.points[i].clone(), before)))
        });
        match found {
            Ok(Some((point, before))) => {
                let cp = CurvePoint { p2, point, before };
                progress(&cp);
                points.push(cp);
                dp2 = (dp2 * 1.5).min(set.dp2.abs());
            }
            Ok(None) | Err(_) if dp2 * 0.5 >= set.dp2_min => {
                dp2 *= 0.5
            }
            Ok(None) => {
                break format!(
                    "no {} near p = {:.9} at p2 = {p2:.9} (step {dp2:.1e}): the curve ends between p2 = {:.9} and {p2:.9} (a cusp, a tongue's tip, or it turns back)",
                    kind.as_str(),
                    last.point.p,
                    last.p2
                )
            }
            Err(e) => break format!("at p2 = {p2:.9}: {e} (step {dp2:.1e})"),
        }
    };
    Curve { kind, points, end }
}

/// Locates where the orbit's switch count leaves `from` between arclength 0 and `ds`
/// from `z` along `t`: bisection until the parameter bracket is at most `locate_tol`
/// (at most 40 halvings); the point is the first on the far side, its `p_err` the
/// bracket. `None` when a corrector fails before a bracket is had.
#[allow(clippy::too_many_arguments)]
fn graze<F: Family>(fam: &F, sh: &Shooting, z: &[f64], t: &[f64], ds: f64, from: u64, set: &Settings, d: usize) -> Option<Point> {
    let (mut lo, mut hi) = (0.0, ds);
    let mut p_lo = z[z.len() - 1];
    let mut far: Option<(Converged, f64)> = None;
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        let c = corrected(fam, sh, z, t, mid, &set.newton, d).ok()?;
        let mut rk = fam.at(c.orbit.p).ok()?;
        let sw = fam.switches(&mut rk, sh.n0, &c.orbit.xs[0], sh.periods).ok()??;
        if sw.count == from {
            lo = mid;
            p_lo = c.orbit.p;
        } else {
            hi = mid;
            far = Some((c, 0.0));
        }
        let p_hi = far.as_ref().map_or(f64::NAN, |f| f.0.orbit.p);
        if (p_hi - p_lo).abs() <= set.locate_tol {
            break;
        }
    }
    let (c, _) = match far {
        Some(f) => f,
        None => (corrected(fam, sh, z, t, hi, &set.newton, d).ok()?, 0.0),
    };
    let mut g = point(fam, sh, &c, ds).ok()?;
    g.special = Some(Special::Grazing);
    g.p_err = Some((g.p - p_lo).abs());
    Some(g)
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

/// Branch switching at a located period doubling `pd` (a point of a branch shot by
/// `sh`): the doubled orbit near x* ± ε·v (v the eigenvector of μ = −1 carried round the
/// first lap, its sign flipped on the second), converged with the parameter at
/// p* + σ·δ for σ = ±1 and ε from 0.3 down to 10⁻⁴ of the state's scale, the first
/// that is a genuine 2T orbit (its two laps apart by far more than the tolerance).
/// Returns the doubled shooting and the converged orbit, or why none was found.
pub fn switch_at_doubling<F: Family>(
    fam: &F,
    sh: &Shooting,
    pd: &Point,
    delta: f64,
    set: &Newton,
) -> Result<(Shooting, Converged), String> {
    let orbit = Orbit { p: pd.p, xs: pd.xs.clone() };
    let lin = super::shooting::linearise(fam, sh, &orbit, false).map_err(|e| format!("at the doubling: {e}"))?;
    let d = lin.dim;
    let m = pd.xs.len();
    // v: inverse iteration on M + I (nearly singular there)
    let (cols, e) = lin.monodromy();
    let f = 2f64.powi(e.clamp(-1000, 1000) as i32);
    let mpi = faer::Mat::<f64>::from_fn(d, d, |r, c| cols[c][r] * f + if r == c { 1.0 } else { 0.0 });
    let mut v: Vec<f64> = (0..d).map(|k| 1.0 + 0.1 * k as f64).collect();
    for _ in 0..3 {
        v = solve(&mpi, &v).ok_or("M + I is singular to round-off: no eigenvector to switch along")?;
        let nv = max_abs(&v);
        v.iter_mut().for_each(|x| *x /= nv);
    }
    // v carried round the first lap: v_{i+1} = M_i·v_i
    let mut vs = vec![v.clone()];
    for i in 0..m - 1 {
        let mi = &lin.monos[i];
        let w: Vec<f64> = (0..d).map(|r| (0..d).map(|c| mi[c][r] * vs[i][c]).sum()).collect();
        vs.push(w);
    }
    let scale = pd.x[..d].iter().fold(0.0f64, |a, x| a.max(x.abs())).max(1.0);
    let doubled = sh.doubled();
    let mut tried = Vec::new();
    for sigma in [1.0, -1.0] {
        for k in 0..8 {
            let eps = 0.3 * scale * 10f64.powf(-0.5 * k as f64);
            let mut xs = Vec::with_capacity(2 * m);
            for lap in [1.0, -1.0] {
                for (x, v) in pd.xs.iter().zip(&vs) {
                    let mut s = *x;
                    (0..d).for_each(|j| s[j] += lap * eps * v[j]);
                    xs.push(s);
                }
            }
            let g = Orbit { p: pd.p + sigma * delta, xs };
            match newton(fam, &doubled, g, None, set) {
                Ok(c) => {
                    let apart = (0..d).fold(0.0f64, |a, j| a.max((c.orbit.xs[0][j] - c.orbit.xs[m][j]).abs()));
                    if apart > 1e4 * set.tol.max(1e-12) {
                        return Ok((doubled, c));
                    }
                    tried.push(format!("σ = {sigma:+}, ε = {eps:.1e}: the period-T orbit again"));
                }
                Err(e) => tried.push(format!("σ = {sigma:+}, ε = {eps:.1e}: {e}")),
            }
        }
    }
    Err(format!("no doubled orbit near the period doubling at p = {:.9} ({})", pd.p, tried.join("; ")))
}
