//! The kind of one pair of neighbours, from the evidence its two points carry.

use super::evidence::*;
use super::sample::{Kind, Sample, Walk, CIRCLE, FLOQUET_TRUST, SPLIT, WINDOW};
use crate::integrate::floquet::{modulus, Multiplier};
use crate::observe::regime::Motion;

/// A jump typed `fold` for want of a multiplier near +1 at the bracket, told apart
/// from an attractor switch: a seeded line's branch ends there (a fold, the slow
/// passage of its saddle-node past it); an unseeded line's points before the jump on
/// either side approaching +1 is a fold; both sides' orbits well inside the circle is
/// an attractor switch; without multipliers it cannot be told.
pub(super) fn fold_or_switch(line: &[Sample], i: usize, reason: String) -> (Kind, String, Option<Multiplier>) {
    let (a, b) = (&line[i], &line[i + 1]);
    let before: Vec<&Sample> = line[i.saturating_sub(2)..=i].iter().collect();
    let after: Vec<&Sample> = line[i + 1..(i + 4).min(line.len())].iter().rev().collect();
    let before: Vec<&Sample> = if before.len() == 3 { before } else { Vec::new() };
    if let Some(m) = approaching_plus_one(&before).or_else(|| approaching_plus_one(&after)) {
        return (Kind::Fold, format!("{reason}; a real multiplier approaches +1, {}", fmt_mu(m)), Some(m));
    }
    if a.seeded.is_some() || b.seeded.is_some() {
        return (Kind::Fold, format!("{reason}; the seeded branch ends here"), None);
    }
    let periodic = |s: &Sample| s.motion == Motion::Periodic;
    match (well_inside(a).filter(|_| periodic(a)), well_inside(b).filter(|_| periodic(b))) {
        (Some(true), Some(true)) | (Some(true), None) | (None, Some(true)) => {
            let m = [a, b].iter().filter_map(|s| s.multipliers().and_then(|f| f.first().copied())).next();
            let shown = m.map(fmt_mu).unwrap_or_default();
            (Kind::AttractorSwitch, format!("{reason}; the orbits are stable ({shown}, more than {INSIDE} inside the circle) and no multiplier approaches +1: a basin boundary crossed"), m)
        }
        (None, None) => (
            Kind::Other,
            format!("{reason}; no multipliers to tell a fold from an attractor switch (set [outputs] floquet; a floquet_err over {FLOQUET_TRUST} makes them no evidence)"),
            None,
        ),
        _ => (Kind::Other, format!("{reason}; a side's orbit is near the circle, but no multiplier approaches +1"), None),
    }
}

/// The kind of one pair whose verdicts differ, whose response jumps or whose leading
/// multiplier crosses the circle. One unit: the kinds are tried in order and the first
/// that fits wins, so the order is the rule; split up, it would be spread over functions.
pub(super) fn classify_pair(line: &[Sample], i: usize, jump: Option<f64>) -> (Kind, String, Option<Multiplier>) {
    let (a, b) = (&line[i], &line[i + 1]);
    let change = format!("{} → {}", a.describe(), b.describe());
    let jumped = |what: &str| jump.map(|d| format!("{what}the response jumps by {d:+.4}"));
    let band = |what: &str| {
        band_crossing(a, b).map(|(n, s)| {
            format!(
                "{change}: {what}the band crossed motion_tol = {}: the other side repeats with period {n} too, to spread({n}) = {s:.4} (one response, its band at the tolerance)",
                a.motion_tol
            )
        })
    };
    if a.status != "ok" || b.status != "ok" {
        return (Kind::Other, format!("{change}: a point did not run to its end"), None);
    }
    let undecided = |s: &Sample| matches!(s.motion, Motion::Unresolved | Motion::Stopped);
    if undecided(a) || undecided(b) {
        return (Kind::Other, format!("{change}: a side's motion is unresolved (its runs row's message says why)"), None);
    }
    // the chaos kinds: λ1 on both sides
    if a.chaotic() != b.chaotic() {
        let kind = if b.chaotic() { Kind::ChaosOnset } else { Kind::ChaosExit };
        if let Some(side) = [a, b].into_iter().find(|s| s.settled == Some(false)) {
            return (
                Kind::Other,
                format!("{change}: the record at {} has not settled (its halves differ; settle_note says how): a transient, not an onset", side.x),
                None,
            );
        }
        return match (a.lambda, b.lambda) {
            (Some(la), Some(lb)) => {
                (kind, format!("{change}: λ1 = {la:.4} → {lb:.4} 1/τ through lyapunov_tol = {}", a.lyapunov_tol), None)
            }
            _ => (
                Kind::Other,
                format!("{change}: no λ1 on both sides (chaos by the 0-1 test alone); set [outputs] lyapunov"),
                None,
            ),
        };
    }
    match (a.motion, b.motion) {
        (Motion::Periodic, Motion::Periodic) => {
            let (na, nb) = (a.period.unwrap_or(0), b.period.unwrap_or(0));
            if na > 0 && nb > 0 && (nb == 2 * na || na == 2 * nb) {
                let (lo, hi, p) = if nb == 2 * na { (a, b, na) } else { (b, a, nb) };
                // the nT side's neighbour away from the bracket, for the multiplier's trend
                let beyond = if nb == 2 * na { i.checked_sub(1).map(|k| &line[k]) } else { line.get(i + 2) };
                if let Some(f) = lo.multipliers() {
                    if let Some(m) = through_minus_one(lo, beyond, hi.x, f) {
                        return (
                            Kind::PeriodDoubling,
                            format!("{change}: the {p}T orbit's {m} through −1"),
                            near_minus_one(f).map(|x| x.0),
                        );
                    }
                    let near = fmt_nearest(near_minus_one(f), "no real negative multiplier");
                    if let Some(r) = band(&format!("no multiplier of the {p}T orbit through −1 (nearest: {near}), and ")) {
                        return (Kind::Other, r, None);
                    }
                    if let Some(r) = jumped(&format!("{change}: no multiplier of the {p}T orbit through −1 (nearest: {near}); "))
                    {
                        return (Kind::Fold, r, None);
                    }
                    return (
                        Kind::Other,
                        format!("{change}: no multiplier of the {p}T orbit through −1 (nearest: {near})"),
                        None,
                    );
                }
                let s = hi.spreads.get(p as usize - 1).copied();
                // the forcing holds a 2nT term when its period is a multiple of 2n: the split
                // may be that subharmonic growing, which only a multiplier can tell
                let forced = lo.forcing_period.is_none_or(|f| f % (2 * p) == 0);
                return match s {
                    Some(s) if s >= SPLIT * hi.motion_tol && forced => (
                        Kind::Other,
                        format!("{change}: the {p}T orbit split in two (spread({p}) = {s:.4}), but the forcing holds {}T terms: a doubling or a forced subharmonic growing; set [outputs] floquet to tell", 2 * p),
                        None,
                    ),
                    Some(s) if s >= SPLIT * hi.motion_tol => (
                        Kind::PeriodDoubling,
                        format!("{change}: no multipliers; the {p}T orbit split in two (spread({p}) = {s:.4} ≥ {SPLIT}·motion_tol)"),
                        None,
                    ),
                    Some(s) => (
                        Kind::Other,
                        format!(
                            "{change}: the band crossed motion_tol = {} (spread({p}) = {s:.4} on the {}T side); set [outputs] floquet to test it",
                            hi.motion_tol,
                            2 * p
                        ),
                        None,
                    ),
                    None => (Kind::Other, format!("{change}: no spread({p}) on the {}T side", 2 * p), None),
                };
            }
            if let Some(r) = band("") {
                return (Kind::Other, r, None);
            }
            if let Some(r) = jumped(&format!("{change}: ")) {
                let plus = [a, b].iter().filter_map(|s| s.multipliers().and_then(near_plus_one)).find(|&(_, d)| d <= WINDOW);
                return match plus {
                    Some((m, _)) => (Kind::Fold, format!("{r}; {} near +1", fmt_mu(m)), Some(m)),
                    None => (Kind::Fold, r, None),
                };
            }
            if na == nb {
                // a multiplier crossed the unit circle with the period unchanged
                let side = [a, b].into_iter().find(|s| s.multipliers().is_some_and(|f| modulus(f[0]) > 1.0 + CIRCLE));
                if let Some(f) = side.and_then(|s| s.multipliers()) {
                    let m = f[0];
                    let kind = if !is_real(m) {
                        Kind::NeimarkSacker
                    } else if m.0 < 0.0 {
                        Kind::PeriodDoubling
                    } else {
                        Kind::Fold
                    };
                    return (kind, format!("{change}: {} crossed the unit circle", fmt_mu(m)), Some(m));
                }
            }
            (Kind::Other, format!("{change}: not a doubling, no jump in the response"), None)
        }
        (Motion::Periodic, Motion::QuasiPeriodic) | (Motion::QuasiPeriodic, Motion::Periodic) => {
            let per = if a.motion == Motion::Periodic { a } else { b };
            match per.multipliers() {
                // a complex pair moves about linearly with the parameter, so at the last
                // point before a Neimark–Sacker bifurcation located to a refined bracket
                // it is at the circle: within INSIDE, not merely within WINDOW
                Some(f) => match near_circle_complex(f) {
                    Some((m, d)) if d <= INSIDE => {
                        (Kind::NeimarkSacker, format!("{change}: a complex pair at the unit circle, {}", fmt_mu(m)), Some(m))
                    }
                    near => {
                        let near = fmt_nearest(near, "no complex pair");
                        let near = format!("{near}, more than {INSIDE} from it");
                        if let Some(r) = band(&format!("no complex pair near the unit circle (nearest: {near}), and ")) {
                            return (Kind::Other, r, None);
                        }
                        match jumped(&format!("{change}: no complex pair near the unit circle (nearest: {near}); ")) {
                            Some(r) => (Kind::Fold, r, None),
                            None => {
                                (Kind::Other, format!("{change}: no complex pair near the unit circle (nearest: {near})"), None)
                            }
                        }
                    }
                },
                None => match (band(""), jumped(&format!("{change}: "))) {
                    (Some(r), _) => (Kind::Other, r, None),
                    (None, Some(r)) => (Kind::Fold, r, None),
                    (None, None) => (Kind::Other, format!("{change}: no multipliers to type it (set [outputs] floquet; a floquet_err over {FLOQUET_TRUST} makes them no evidence)"), None),
                },
            }
        }
        _ => match (band(""), jumped(&format!("{change}: "))) {
            (Some(r), _) => (Kind::Other, r, None),
            (None, Some(r)) => (Kind::Fold, r, None),
            (None, None) => (Kind::Other, format!("{change}: none of the kinds' evidence"), None),
        },
    }
}

/// A seeded line's branch that ends without a crossing to explain it: the point the
/// sweep leaves is periodic (and not unsettled), the next is not periodic (unresolved,
/// quasi-periodic or chaotic but not a settled onset, which `classify_pair` types) and
/// not the same response's band at the tolerance, and the orbit's multipliers, where
/// trusted, are not outside the circle. The sweep continued from the orbit and lost it:
/// the slow passage of a saddle-node past its fold (within a bracket of 10⁻⁴ a real
/// multiplier can go from 0.9 to +1, see [`INSIDE`]). `None` when that is not so.
pub(super) fn branch_end(a: &Sample, b: &Sample) -> Option<(Kind, String, Option<Multiplier>)> {
    let (left, next) = match a.seeded.or(b.seeded)? {
        Walk::Up => (a, b),
        Walk::Down => (b, a),
    };
    let ends = left.status == "ok"
        && left.motion == Motion::Periodic
        && left.settled != Some(false)
        && next.status == "ok"
        && next.motion != Motion::Periodic
        && band_crossing(a, b).is_none();
    let lead = left.multipliers().and_then(|f| f.first().copied());
    if !ends || lead.is_some_and(|m| modulus(m) > 1.0 + CIRCLE) {
        return None;
    }
    let shown = lead.map(|m| format!("; its leading multiplier at the last point is {}", fmt_mu(m))).unwrap_or_default();
    Some((
        Kind::Fold,
        format!(
            "{} → {}: the seeded branch of {} ends here: the sweep continued from its orbit and left it for {}{shown}",
            a.describe(),
            b.describe(),
            left.describe(),
            next.describe()
        ),
        None,
    ))
}

/// Whether the nT orbit at `side` has a real multiplier going through −1 within the
/// bracket to `other_x`: within [`INSIDE`] of −1 at the last point, or, within
/// [`WINDOW`], heading for it: nearer −1 than at the same orbit's point `beyond` and,
/// carried on linearly, within [`INSIDE`] of it at `other_x`. A real multiplier moves
/// about linearly with the parameter through a doubling, so one that stays at −0.85 over
/// a refined bracket is not doubling there. Returns how the reason quotes it.
pub(super) fn through_minus_one(side: &Sample, beyond: Option<&Sample>, other_x: f64, f: &[Multiplier]) -> Option<String> {
    let (m, d) = near_minus_one(f)?;
    if d <= INSIDE {
        return Some(format!("{} (at −1)", fmt_mu(m)));
    }
    if d > WINDOW {
        return None;
    }
    let q = beyond.filter(|q| q.motion == Motion::Periodic && q.period == side.period)?;
    let (m1, d1) = near_minus_one(q.multipliers()?)?;
    if d1 <= d || q.x == side.x {
        return None;
    }
    let at_other = m.0 + (m.0 - m1.0) / (side.x - q.x) * (other_x - side.x);
    (at_other <= -1.0 + INSIDE).then(|| {
        format!(
            "{} at the last point, {:.4} the point before: heading for −1 at the bracket's other end ({at_other:.4})",
            fmt_mu(m),
            m1.0
        )
    })
}
