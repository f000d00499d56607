//! Two-parameter continuation: the curve of a located fold or period doubling as a
//! second parameter moves, one slice of the one-parameter branch at each step.

use super::{from_guess, Point, Settings, Special};
use crate::integrate::shooting::{
    dp_step, flow, linearise, max_abs, solve, spectral_radius, Failure, Family, Linearised, Orbit, Shooting,
};
use crate::model::State;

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

/// What a curve hands its progress as it goes: a found point, or a slice that found
/// none (at second parameter `p2` with step `step`: why, from the slice's branch).
#[derive(Debug, Clone, Copy)]
pub enum CurveStep<'a> {
    /// a point of the curve
    Found(&'a CurvePoint),
    /// a slice that missed: the curve halves its step, or ends at the smallest
    Missed {
        /// the second parameter of the slice
        p2: f64,
        /// the step in it from the curve's last point
        step: f64,
        /// what the slice's branch did instead (its points, special points and end)
        why: &'a str,
    },
}

/// How far past its predicted place (in margins) a slice looks for the point.
const AHEAD: f64 = 4.0;
/// How far back from its start (in margins) a slice may go (a branch that sets off away
/// from the point).
const BEHIND: f64 = 2.0;
/// At most this many points per slice (the arclength counts the state too, so near a
/// fold, where the state moves fast, a margin in the parameter takes many steps).
const SLICE_POINTS: usize = 80;

/// The slope dp/dp2 of the curve at its last point: from the last two, or with only its
/// start, a fold's from its solvability condition ([`fold_slope`]; 0 where that cannot be
/// had, and for the other kinds).
fn slope<F: Family, M: Fn(f64) -> Result<F, String>>(make: &M, sh: &Shooting, kind: Special, points: &[CurvePoint]) -> f64 {
    match points {
        [.., a, b] => (b.point.p - a.point.p) / (b.p2 - a.p2),
        [start] if kind == Special::Fold => fold_slope(make, sh, &start.point, start.p2).unwrap_or(0.0),
        _ => 0.0,
    }
}

/// The shooting map's linearisation at `at` (second parameter `p2`), with the parameter
/// column, and the residual's derivative in the second parameter there (a forward
/// difference, every segment at p2 + δ from the same starts).
fn with_p2<F: Family, M: Fn(f64) -> Result<F, String>>(
    make: &M,
    sh: &Shooting,
    at: &Point,
    p2: f64,
) -> Option<(Linearised, Vec<f64>)> {
    let orbit = Orbit { p: at.p, xs: at.xs.clone() };
    let lin = linearise(&make(p2).ok()?, sh, &orbit, true).ok()?;
    let h = dp_step(p2);
    let mut rk = make(p2 + h).ok()?.at(at.p).ok()?;
    let mut g2 = Vec::with_capacity(orbit.xs.len() * lin.dim);
    for (i, x) in orbit.xs.iter().enumerate() {
        let e = flow(&mut rk, sh.segment_start(i), x, sh.segment_periods()).ok()?;
        g2.extend((0..lin.dim).map(|k| (e[k] - lin.ends[i][k]) / h));
    }
    Some((lin, g2))
}

/// The slope dp/dp2 of a fold curve at its located point `at` (second parameter `p2`):
/// along the curve the residual stays 0 and the fold's null direction keeps it singular,
/// so ψ·(G_p dp + G_p2 dp2) = 0, ψ the left null vector of the Jacobian in the states
/// (two steps of inverse iteration) and G_p, G_p2 the residual's derivatives in the two
/// parameters. The curve's first step then needs no misses to learn the slope (on the
/// gear's fold it is 1.7 in Ω per unit D: a first step of 0.01 in D moves the fold 17
/// slice margins). `None` when any of it cannot be had.
fn fold_slope<F: Family, M: Fn(f64) -> Result<F, String>>(make: &M, sh: &Shooting, at: &Point, p2: f64) -> Option<f64> {
    let (lin, g2) = with_p2(make, sh, at, p2)?;
    let d = lin.dim;
    let gp: Vec<f64> = lin.dp.as_ref()?.iter().flat_map(|c| c[..d].to_vec()).collect();
    let jt = lin.jacobian(None).transpose().to_owned();
    let mut psi = vec![1.0; g2.len()];
    for _ in 0..2 {
        psi = solve(&jt, &psi)?;
        let n = max_abs(&psi);
        if !(n.is_finite() && n > 0.0) {
            return None;
        }
        psi.iter_mut().for_each(|v| *v /= n);
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let s = -dot(&psi, &g2) / dot(&psi, &gp);
    s.is_finite().then_some(s)
}

/// The state at the section a slice's Newton starts from at (`p1`, `p2`): the last
/// slice's regular point `before` (at `p2_0`) moved to first order, x − J_x⁻¹(G_p·Δp +
/// G_p2·Δp2). Along the curve the move has no part along the fold's near-null direction,
/// so J_x⁻¹ does not blow it up. `None` when it cannot be had.
fn predicted<F: Family, M: Fn(f64) -> Result<F, String>>(
    make: &M,
    sh: &Shooting,
    before: &Point,
    p2_0: f64,
    p1: f64,
    p2: f64,
) -> Option<State> {
    let (lin, g2) = with_p2(make, sh, before, p2_0)?;
    let d = lin.dim;
    let gp = lin.dp.as_ref()?;
    let rhs: Vec<f64> = (0..g2.len()).map(|i| -(gp[i / d][i % d] * (p1 - before.p) + g2[i] * (p2 - p2_0))).collect();
    let dx = solve(&lin.jacobian(None), &rhs)?;
    let mut x = before.x;
    (0..d).for_each(|k| x[k] += dx[k]);
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// One slice of a curve: at second parameter `p2`, the branch taken up again
/// `slice.ds` before where the curve's slope (`slope`, from the points before) puts the
/// special point, from the state of `last`'s regular point, followed towards it, and the
/// point of `kind` located again with the regular point before it (about `slice.ds`
/// from it) where the next slice starts. `Ok(Err(miss))`: the slice has no point of
/// `kind`, and `miss` says what its branch did instead.
/// A pure function of its arguments, so [`curve_point_again`] gives a stored point the
/// same bits.
fn slice<F: Family, M: Fn(f64) -> Result<F, String>>(
    make: &M,
    sh: &Shooting,
    kind: Special,
    last: &CurvePoint,
    slope: f64,
    p2: f64,
    set: &Settings,
) -> Result<Result<CurvePoint, Miss>, Failure> {
    let fam = make(p2).map_err(Failure::NoSystem)?;
    let gap = last.point.p - last.before.p;
    let approach = if gap < 0.0 { -1.0 } else { 1.0 };
    let margin = set.ds;
    // the slice starts where the last one did, moved by the shift of the special point
    // the slope predicts (a fold that moves towards the start would otherwise pass it)
    let p1 = last.point.p + slope * (p2 - last.p2) - approach * margin;
    // the slice looks for the point up to AHEAD margins past where it is predicted and
    // BEHIND margins back from its start: a slice that has no point there is a miss, and
    // the curve halves its step (the prediction improves as the square of the step)
    let (ahead, behind) = (p1 + approach * (1.0 + AHEAD) * margin, p1 - approach * BEHIND * margin);
    let slice = Settings {
        p_min: ahead.min(behind),
        p_max: ahead.max(behind),
        ds: 0.5 * margin,
        ds_max: 2.0 * margin,
        max_points: SLICE_POINTS,
        stop_at: Some(kind),
        ..*set
    };
    // Newton from the state the curve's tangent predicts there, or (where that cannot be
    // had, or Newton fails from it) from the last slice's regular point as it is
    let plain = last.before.x;
    let guess = predicted(make, sh, &last.before, last.p2, p1, p2).unwrap_or(plain);
    let b = match from_guess(&fam, sh, p1, &guess, approach, &slice) {
        Ok(b) => b,
        Err(_) if guess != plain => from_guess(&fam, sh, p1, &plain, approach, &slice)?,
        Err(e) => return Err(e),
    };
    let Some(i) = b.points.iter().position(|p| p.special == Some(kind)) else {
        return Ok(Err(Miss { why: missed(&b, &slice), grazed: grazed_end(&b, &slice) }));
    };
    // the next slice starts from the regular point whose distance to it is nearest
    // `margin` (the state there stands for the state at that distance)
    let off = |p: &Point| ((p.p - b.points[i].p).abs() - margin).abs();
    let regular = b.points[..i].iter().filter(|p| matches!(p.special, None | Some(Special::Start)));
    let before = regular.min_by(|p, q| off(p).total_cmp(&off(q))).unwrap_or(&b.points[0]).clone();
    Ok(Ok(CurvePoint { p2, point: b.points[i].clone(), before }))
}

/// A slice that found no point of its kind: what its branch did instead, and, when that
/// branch ended inside its window after a grazing (a nonsmooth end: Newton fails or the
/// branch stalls past a point where the map is not smooth), the parameter of its last
/// grazing and its last point.
#[derive(Debug, Clone)]
struct Miss {
    why: String,
    grazed: Option<(f64, f64)>,
}

/// Where a slice's branch `b` ended inside its window after a grazing, without
/// leaving the window or running out of points: (where the last grazing is, the
/// branch's last point's parameter). A slice locates no grazing (it looks for its kind
/// only), so a grazing here is a located one or, as the branch's own test sees it before
/// locating, two neighbouring points whose switches differ and whose leading
/// multipliers' moduli differ tenfold (the later point's parameter).
fn grazed_end(b: &super::Branch, set: &Settings) -> Option<(f64, f64)> {
    let last = b.points.last()?;
    let inside = (set.p_min..=set.p_max).contains(&last.p) && b.points.len() < set.max_points;
    let felt = |a: &Point, c: &Point| {
        let sw = matches!((a.switches, c.switches), (Some(x), Some(y)) if x.count != y.count);
        sw && (spectral_radius(&c.multipliers).ln() - spectral_radius(&a.multipliers).ln()).abs() > std::f64::consts::LN_10
    };
    let graze = b
        .points
        .windows(2)
        .rev()
        .find_map(|w| (w[1].special == Some(Special::Grazing) || felt(&w[0], &w[1])).then_some(w[1].p))?;
    inside.then_some((graze, last.p))
}

/// What a slice's branch `b` that has no point of its kind did: how many points over
/// which stretch of the parameter within the window `set`, the special points it met
/// (with the largest real multiplier at each, and whether the parameter turned there),
/// and why it ended.
fn missed(b: &super::Branch, set: &Settings) -> String {
    let (lo, hi) = b.points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| (l.min(p.p), h.max(p.p)));
    let met: Vec<String> = b
        .points
        .iter()
        .filter_map(|p| {
            let k = p.special.filter(|k| !matches!(k, Special::Start | Special::End))?;
            let lead = p.multipliers.first().map_or(f64::NAN, |m| m.0);
            Some(format!("{} at {:.9} (leading multiplier {lead:.4})", k.as_str(), p.p))
        })
        .collect();
    let turns = b
        .points
        .windows(2)
        .filter(
            |w| matches!((&w[0].tangent, &w[1].tangent), (Some(a), Some(c)) if (a[a.len() - 1] < 0.0) != (c[c.len() - 1] < 0.0)),
        )
        .count();
    format!(
        "{} points over [{lo:.9}, {hi:.9}] in the window [{:.9}, {:.9}], {turns} turns, {}; {}",
        b.points.len(),
        set.p_min,
        set.p_max,
        if met.is_empty() { "no special point".to_string() } else { met.join(", ") },
        b.end
    )
}

/// A stored curve point again from the points before it (`prior`: at least the one
/// before, and the one before that when there is one) at its stored `p2`: the slice that
/// found it, as [`curve`] ran it. `verify`'s check of sampled curve points.
pub fn curve_point_again<F: Family, M: Fn(f64) -> Result<F, String>>(
    make: M,
    sh: &Shooting,
    kind: Special,
    prior: &[CurvePoint],
    p2: f64,
    set: &Settings,
) -> Result<CurvePoint, String> {
    let last = prior.last().ok_or("a curve point is re-derived from the one before it")?;
    match slice(&make, sh, kind, last, slope(&make, sh, kind, prior), p2, set) {
        Ok(Ok(c)) => Ok(c),
        Ok(Err(miss)) => Err(format!("no {} in the slice at p2 = {p2}: {}", kind.as_str(), miss.why)),
        Err(e) => Err(e.to_string()),
    }
}

/// The curve of a located fold or period doubling `start` (found at second parameter
/// `p2_0` on a branch whose regular point before it is `before`) as the second parameter
/// moves to `set.p2_end`. At each step a [`slice`] takes the branch up again `slice.ds`
/// before where the curve's slope puts the special point, from the state of the last
/// slice's regular point about as far from it (Newton where the orbit is regular, not at
/// the special point, where M − I is singular; `before` should be about as far), follows
/// it towards the special point and locates the point of the same kind again (a slice
/// locates only that kind). Where none is found even at the smallest step, the curve
/// ends: the bifurcation is gone there (a cusp where two folds meet, the tip of a
/// doubling tongue), or the curve turns back in the second parameter. `make(p2)` is the
/// one-parameter family at a value of the second.
pub fn curve<F: Family, M: Fn(f64) -> Result<F, String>>(
    make: M,
    sh: &Shooting,
    before: &Point,
    start: &Point,
    p2_0: f64,
    set: &CurveSettings,
    progress: &mut dyn FnMut(CurveStep<'_>),
) -> Curve {
    let kind = start.special.unwrap_or(Special::Fold);
    let first = CurvePoint { p2: p2_0, point: start.clone(), before: before.clone() };
    progress(CurveStep::Found(&first));
    curve_on(make, sh, kind, vec![first], set, progress)
}

/// The curve `points` (its start, then the points [`curve`] made after it) followed on
/// from its last point, as [`curve`] would have gone on: the step of the second
/// parameter after a found point is 1.5 times the step that found it (at most `set.dp2`),
/// and the slope and the next slice's start come from the points, so a curve resumed from
/// what an interrupted run stored is the same bits as one that never stopped.
pub fn curve_on<F: Family, M: Fn(f64) -> Result<F, String>>(
    make: M,
    sh: &Shooting,
    kind: Special,
    mut points: Vec<CurvePoint>,
    set: &CurveSettings,
    progress: &mut dyn FnMut(CurveStep<'_>),
) -> Curve {
    let Some(p2_0) = points.first().map(|c| c.p2) else {
        return Curve { kind, points, end: "a curve goes on only from its start".into() };
    };
    let dir = (set.p2_end - p2_0).signum();
    let grown = |pts: &[CurvePoint]| match pts {
        [.., a, b] => ((b.p2 - a.p2).abs() * 1.5).min(set.dp2.abs()),
        _ => set.dp2.abs(),
    };
    let mut dp2 = grown(&points);
    let mut first_slope: Option<f64> = None;
    let end = loop {
        let last = points.last().expect("the start is there").clone();
        if (set.p2_end - last.p2) * dir <= 0.0 {
            break format!("reached the end of the range at p2 = {:.9}", last.p2);
        }
        let p2 = if (set.p2_end - last.p2).abs() < dp2 { set.p2_end } else { last.p2 + dir * dp2 };
        // the slope from the curve's start only is computed once (misses retry with it)
        let k = match (points.len(), first_slope) {
            (1, Some(k)) => k,
            _ => slope(&make, sh, kind, &points),
        };
        if points.len() == 1 {
            first_slope = Some(k);
        }
        let found = slice(&make, sh, kind, &last, k, p2, &set.slice);
        let (why, grazed) = match &found {
            Ok(Ok(cp)) => {
                progress(CurveStep::Found(cp));
                points.push(cp.clone());
                dp2 = grown(&points);
                continue;
            }
            Ok(Err(miss)) => (miss.why.clone(), miss.grazed),
            Err(e) => (e.to_string(), None),
        };
        progress(CurveStep::Missed { p2, step: (p2 - last.p2).abs(), why: &why });
        match found {
            // a slice clamped to the range's end is retried nearer (the same slice again
            // would miss again)
            Ok(_) | Err(_) if dp2.min((set.p2_end - last.p2).abs()) * 0.5 >= set.dp2_min => {
                dp2 = dp2.min((set.p2_end - last.p2).abs()) * 0.5
            }
            Ok(_) => {
                let (k, p, a) = (kind.as_str(), last.point.p, last.p2);
                break match grazed {
                    Some((g, e)) => format!(
                        "the {k} meets a grazing between p2 = {a:.9} and {p2:.9}: at p2 = {p2:.9} the branch ends at p = {e:.9} after a grazing at {g:.9}, before any {k} (the last {k} at p = {p:.9}); the last slice: {why}"
                    ),
                    None => format!(
                        "no {k} near p = {p:.9} at p2 = {p2:.9} (step {dp2:.1e}): the curve ends between p2 = {a:.9} and {p2:.9} (a cusp, a tongue's tip, or it turns back); the last slice: {why}"
                    ),
                };
            }
            Err(e) => break format!("at p2 = {p2:.9}: {e} (step {dp2:.1e})"),
        }
    };
    Curve { kind, points, end }
}

#[cfg(test)]
mod tests {
    use super::{grazed_end, Point, Settings, Special};
    use crate::integrate::continuation::Branch;
    use crate::integrate::shooting::{Newton, Shooting, Switches};

    fn at(p: f64, mu: f64, count: u64) -> Point {
        Point {
            p,
            x: [0.0; crate::model::N_STATE],
            xs: vec![],
            multipliers: vec![(mu, 0.0)],
            response: 0.0,
            switches: Some(Switches { count, nearest: 1e-6 }),
            outcome: None,
            special: None,
            p_err: None,
            iterations: 3,
            residual: 0.0,
            ds: 1e-3,
            base: None,
            s: 0.0,
            tangent: None,
        }
    }

    fn branch(points: Vec<Point>, end: &str) -> Branch {
        Branch { shooting: Shooting { n0: 0, periods: 256, segments: 1 }, points, end: end.into() }
    }

    /// The gear's slice at D = 1.4905 (fc14905, this session): |μ|max 5·10⁻⁶ → 0.185 as
    /// the switches change 866 → 862 at Ω 1.87340, then Newton fails at 1.8734174 inside
    /// the window: a nonsmooth end. A branch that leaves its window, or whose jump keeps
    /// its switches, or that has no jump, did not end at a grazing.
    #[test]
    fn a_slice_ends_at_a_grazing_only_where_its_branch_ended_inside_after_a_felt_switch_issue_39() {
        let set = Settings {
            p_min: 1.86,
            p_max: 1.88,
            ds: 1e-3,
            ds_min: 1e-7,
            ds_max: 1e-2,
            max_points: 80,
            newton: Newton::default(),
            locate_tol: 1e-7,
            stop_at: Some(Special::Fold),
        };
        let pts = vec![at(1.8732, 5e-6, 866), at(1.87340, 0.185, 862), at(1.8734174, 0.15, 872)];
        let newton_failed = branch(pts.clone(), "Newton did not converge");
        assert_eq!(grazed_end(&newton_failed, &set), Some((1.87340, 1.8734174)));
        let mut left = pts.clone();
        left.push(at(1.8801, 0.15, 872));
        assert_eq!(grazed_end(&branch(left, "left the range"), &set), None);
        let mut kept = pts.clone();
        kept[1].switches = Some(Switches { count: 866, nearest: 1e-6 });
        kept[2].switches = Some(Switches { count: 866, nearest: 1e-6 });
        assert_eq!(grazed_end(&branch(kept, "Newton did not converge"), &set), None);
        let mut located = pts;
        located[1].multipliers = vec![(1e-5, 0.0)];
        located[2].multipliers = vec![(1e-5, 0.0)];
        assert_eq!(grazed_end(&branch(located.clone(), "Newton did not converge"), &set), None);
        located[1].special = Some(Special::Grazing);
        assert_eq!(grazed_end(&branch(located, "Newton did not converge"), &set), Some((1.87340, 1.8734174)));
        let full = Settings { max_points: 3, ..set };
        assert_eq!(grazed_end(&newton_failed, &full), None);
    }
}
