//! The transition finder: along one line of a parameter, every pair of
//! neighbouring points whose motion verdicts differ, whose response jumps, or between
//! which a Floquet multiplier crosses the unit circle is one transition, bracketed by
//! the pair and typed by the evidence the two points carry. It is a pure function of
//! the points, so the table it makes is a pure function of the stored runs rows.
//!
//! Kinds and the evidence each needs (a transition with a change of verdict and none of
//! this evidence is `other`, with the reason):
//!
//! - `period_doubling`: periodic n on one side, 2n on the other, and on the n side a
//!   real multiplier of the nT map within [`WINDOW`] of −1; without multipliers, the
//!   nT orbit split into two clearly separate branches: spread(n) on the 2n side at
//!   least [`SPLIT`] × motion_tol (a band that only crept over the tolerance is `other`).
//! - `fold`: a jump in the response (see [`JUMP`]) between neighbours, or a real
//!   multiplier within [`WINDOW`] of +1 on a side whose period does not change (or,
//!   with the period unchanged, the largest multiplier leaving the unit circle by more
//!   than [`CIRCLE`] through +1; through −1 that is a `period_doubling`, as a pair a
//!   `neimark_sacker`); and
//!   where an up and a down sweep part, the two ends of the hysteresis band
//!   ([`parting`]).
//! - `neimark_sacker`: periodic on one side, quasi-periodic on the other, with a complex
//!   pair within [`WINDOW`] of the unit circle on the periodic side.
//! - `chaos_onset` / `chaos_exit`: λ1 through lyapunov_tol into / out of chaos, in the
//!   direction of increasing parameter; both sides need λ1.
//! - `other`: anything else, with what changed and what evidence is missing; in
//!   particular a band crossing motion_tol ([`band_crossing`]): the label changes
//!   because one response's band width sits at the tolerance, not because it changed.

use crate::integrate::floquet::{modulus, Multiplier};
use crate::observe::regime::Motion;

/// How close (in the complex plane) a multiplier on the stable side of a bracket must be
/// to its crossing point (−1, +1 or the unit circle) to count as evidence: a multiplier
/// moves about linearly with the parameter, so within a bracket of the level-0 spacing
/// of a sweep fine enough to resolve the motion it is within a few tenths; every
/// refinement level halves the distance. The multiplier itself is in the table.
pub const WINDOW: f64 = 0.2;

/// spread(n) on the 2n side, in multiples of motion_tol, that shows the nT orbit split
/// in two without multipliers: twice the band the classifier accepts as one point.
pub const SPLIT: f64 = 2.0;

/// A change of the response between neighbours is a jump when it exceeds this many
/// times the line's median rate of change times its largest spacing (the level-0 step
/// of a refined line), and motion_tol: more than ten typical grid steps' worth of
/// change in one step. It does not shrink as a bracket does, so the square-root
/// approach of a response to its fold, steep over a fine bracket but small, is not
/// one, while the jump off the fold's end stays one at every refinement level.
pub const JUMP: f64 = 10.0;

/// How far beyond the unit circle the largest multiplier must be to have left it: a
/// neutral pair (an undamped oscillator) sits on the circle to round-off, 10⁻¹² or so,
/// on either side.
pub const CIRCLE: f64 = 1e-6;

/// One point of a line: what its runs row says.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// the value of the line's parameter
    pub x: f64,
    /// its job id
    pub job: u64,
    /// the refinement level that made it
    pub level: u32,
    /// its status (`ok` or why it stopped)
    pub status: String,
    /// its motion
    pub motion: Motion,
    /// the period of a periodic row
    pub period: Option<u32>,
    /// the groups of a quasi-periodic row
    pub groups: Option<u32>,
    /// the top Lyapunov exponent, if computed
    pub lambda: Option<f64>,
    /// spread(n), n = 1 …
    pub spreads: Vec<f64>,
    /// the multipliers of the period-map, largest modulus first
    pub floquet: Option<Vec<Multiplier>>,
    /// the response compared for jumps (the gear: rms_xh)
    pub response: Option<f64>,
    /// the run's motion_tol
    pub motion_tol: f64,
    /// the run's lyapunov_tol
    pub lyapunov_tol: f64,
    /// whether the record's two halves agree (`None`: not judged)
    pub settled: Option<bool>,
    /// System I's outcome the system under study rests on (the gear: its initial wear
    /// table's maximum, µm); `None` for a System I line
    pub system_i: Option<f64>,
    /// the forcing's period in mesh periods (`None`: quasi-periodic)
    pub forcing_period: Option<u32>,
    /// whether the point continues its neighbour's trajectory (an up or down sweep)
    pub seeded: bool,
}

impl Sample {
    /// The verdict neighbours are compared on.
    fn verdict(&self) -> (&str, Motion, Option<u32>, Option<u32>) {
        (&self.status, self.motion, self.period, self.groups)
    }
    /// "periodic 2T", "quasi_periodic (3 groups)", "chaotic", "bearing_contact".
    pub fn describe(&self) -> String {
        if self.status != "ok" {
            return self.status.clone();
        }
        match (self.motion, self.period, self.groups) {
            (Motion::Periodic, Some(n), _) => format!("periodic {n}T"),
            (Motion::QuasiPeriodic, _, Some(g)) => format!("quasi_periodic ({g} groups)"),
            (m, _, _) => m.as_str().to_string(),
        }
    }
    fn chaotic(&self) -> bool {
        self.status == "ok" && self.motion == Motion::Chaotic
    }
}

/// The kind of a transition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// n → 2n, a real multiplier through −1
    PeriodDoubling,
    /// a real multiplier through +1, a jump, or the ends of a hysteresis band
    Fold,
    /// a complex pair through the unit circle, periodic → quasi-periodic
    NeimarkSacker,
    /// λ1 through lyapunov_tol into chaos (increasing parameter)
    ChaosOnset,
    /// λ1 through lyapunov_tol out of chaos (increasing parameter)
    ChaosExit,
    /// a jump between two attractors where the orbit left is still stable (its
    /// multipliers not approaching the circle): a basin boundary crossed
    AttractorSwitch,
    /// System I's outcome (the system II or III is built from) differs across the
    /// bracket: the two sides are different systems
    ModelChange,
    /// a change none of these explains
    Other,
}

impl Kind {
    /// The value of the `kind` column.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::PeriodDoubling => "period_doubling",
            Kind::Fold => "fold",
            Kind::NeimarkSacker => "neimark_sacker",
            Kind::ChaosOnset => "chaos_onset",
            Kind::ChaosExit => "chaos_exit",
            Kind::AttractorSwitch => "attractor_switch",
            Kind::ModelChange => "model_change",
            Kind::Other => "other",
        }
    }
    /// Every kind, in the order tables and plots list them.
    pub const ALL: [Kind; 8] = [
        Kind::PeriodDoubling,
        Kind::Fold,
        Kind::NeimarkSacker,
        Kind::ChaosOnset,
        Kind::ChaosExit,
        Kind::AttractorSwitch,
        Kind::ModelChange,
        Kind::Other,
    ];
}

/// One transition between neighbours `a` < `b` (indices into the line).
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// the lower point's index
    pub a: usize,
    /// the upper point's index
    pub b: usize,
    /// its kind
    pub kind: Kind,
    /// the evidence, or why it is `other`
    pub reason: String,
    /// the multiplier the kind rests on, if one does
    pub multiplier: Option<Multiplier>,
}

fn is_real(m: Multiplier) -> bool {
    m.1.abs() <= 1e-12 * modulus(m).max(1.0)
}

/// The multiplier nearest `target` among those `pick` accepts, with its distance.
fn nearest(f: &[Multiplier], pick: impl Fn(Multiplier) -> bool, dist: impl Fn(Multiplier) -> f64) -> Option<(Multiplier, f64)> {
    f.iter().copied().filter(|&m| pick(m)).map(|m| (m, dist(m))).min_by(|a, b| a.1.total_cmp(&b.1))
}

fn near_minus_one(f: &[Multiplier]) -> Option<(Multiplier, f64)> {
    nearest(f, |m| is_real(m) && m.0 < 0.0, |m| (m.0 + 1.0).abs())
}
fn near_plus_one(f: &[Multiplier]) -> Option<(Multiplier, f64)> {
    nearest(f, |m| is_real(m) && m.0 > 0.0, |m| (m.0 - 1.0).abs())
}
fn near_circle_complex(f: &[Multiplier]) -> Option<(Multiplier, f64)> {
    nearest(f, |m| !is_real(m), |m| (modulus(m) - 1.0).abs())
}

fn fmt_mu(m: Multiplier) -> String {
    if is_real(m) {
        format!("μ = {:.4}", m.0)
    } else {
        format!("μ = {:.4} ± {:.4}i (|μ| = {:.4})", m.0, m.1.abs(), modulus(m))
    }
}

/// How many of the line's largest steps on either side of a pair the rate of change it
/// is compared with is taken over: the response varies smoothly and slowly where the
/// motion is regular and wildly inside chaotic bands, so a jump is measured against its
/// own neighbourhood, not the whole line.
pub const RATE_WINDOW: f64 = 5.0;

/// The rates of change |Δr|/Δx of the response between neighbours (`None` where a side
/// has no finite response).
fn rates(line: &[Sample], of: impl Fn(&Sample) -> Option<f64>) -> Vec<Option<f64>> {
    line.windows(2)
        .map(|w| match (of(&w[0]), of(&w[1])) {
            (Some(a), Some(b)) if a.is_finite() && b.is_finite() && w[1].x > w[0].x => Some((b - a).abs() / (w[1].x - w[0].x)),
            _ => None,
        })
        .collect()
}

/// The median rate of the pairs within [`RATE_WINDOW`] steps of pair `i`.
fn local_rate(line: &[Sample], rates: &[Option<f64>], i: usize, step: f64) -> Option<f64> {
    let (lo, hi) = (line[i].x - RATE_WINDOW * step, line[i + 1].x + RATE_WINDOW * step);
    let mut near: Vec<f64> =
        (0..rates.len()).filter(|&j| line[j].x >= lo && line[j + 1].x <= hi).filter_map(|j| rates[j]).collect();
    if near.is_empty() {
        return None;
    }
    near.sort_by(f64::total_cmp);
    Some(near[near.len() / 2])
}

/// Whether the change between `a` and `b` is a band crossing `motion_tol`: the other
/// side of a periodic side of period n also nearly repeats with period n (its spread(n)
/// under [`SPLIT`] × motion_tol), so the two are one response whose band width sits at
/// the tolerance. Returns the n and the other side's spread(n). (An other side whose
/// own period divides n repeats with period n anyway: that says nothing.)
fn band_crossing(a: &Sample, b: &Sample) -> Option<(u32, f64)> {
    let near = |p: &Sample, q: &Sample| {
        let n = p.period.filter(|_| p.motion == Motion::Periodic)?;
        if q.motion == Motion::Periodic && q.period.is_some_and(|m| m > 0 && n % m == 0) {
            return None;
        }
        let s = *q.spreads.get(n as usize - 1)?;
        (s < SPLIT * q.motion_tol).then_some((n, s))
    };
    near(a, b).or_else(|| near(b, a))
}

/// The jump of the response between `a` and `b`, if it is one (`rate`: the local median
/// rate, `step`: the line's largest spacing).
fn jump(a: &Sample, b: &Sample, rate: Option<f64>, step: f64) -> Option<f64> {
    let (ra, rb) = (a.response?, b.response?);
    jump_of(ra, rb, rate, step, a.motion_tol.max(b.motion_tol))
}

/// A change from `ra` to `rb` larger than [`JUMP`] × the local rate × the line's step
/// and than `floor`.
fn jump_of(ra: f64, rb: f64, rate: Option<f64>, step: f64, floor: f64) -> Option<f64> {
    let d = (rb - ra).abs();
    (d.is_finite() && d > JUMP * rate? * step && d > floor).then_some(rb - ra)
}

/// The smallest change of System I's outcome (relative) that can make a model change:
/// its wear table is a smooth function of the parameters while System I keeps one
/// attractor, so a jump over one bracket of more than this share is another attractor.
pub const MODEL_CHANGE: f64 = 0.05;

/// Whether the points before a jump on `side` (the last three, towards the bracket)
/// carry a real multiplier approaching +1: each nearer +1 than the one before, the last
/// within [`WINDOW`].
fn approaching_plus_one(side: &[&Sample]) -> Option<Multiplier> {
    let d: Vec<(Multiplier, f64)> = side.iter().filter_map(|s| s.floquet.as_deref().and_then(near_plus_one)).collect();
    if d.len() < 3 || side.len() != d.len() {
        return None;
    }
    let monotone = d.windows(2).all(|w| w[1].1 < w[0].1);
    let last = *d.last()?;
    (monotone && last.1 <= WINDOW).then_some(last.0)
}

/// How far inside the unit circle an orbit's largest multiplier must be at the last
/// point before a jump for the jump not to be its fold: a real multiplier tends to +1
/// like the square root of the distance to the fold, so within a refined bracket
/// (10⁻⁴ of the parameter or less) a fold's last point has it within a few 10⁻² of +1.
pub const INSIDE: f64 = 0.05;

/// Whether a periodic side's orbit is stable and not at the circle (see [`INSIDE`]);
/// `None` without multipliers.
fn well_inside(s: &Sample) -> Option<bool> {
    let f = s.floquet.as_deref()?;
    Some(f.first().is_some_and(|&m| modulus(m) < 1.0 - INSIDE))
}

/// Every transition of a line sorted by increasing x.
pub fn find(line: &[Sample]) -> Vec<Transition> {
    let step = line.windows(2).map(|w| w[1].x - w[0].x).fold(0.0, f64::max);
    let rates_r = rates(line, |s| s.response);
    let rates_m = rates(line, |s| s.system_i);
    let mut out = Vec::new();
    for i in 0..line.len().saturating_sub(1) {
        let (a, b) = (&line[i], &line[i + 1]);
        let differ = a.verdict() != b.verdict();
        let j = jump(a, b, local_rate(line, &rates_r, i, step), step);
        let fmax = |s: &Sample| s.floquet.as_ref().and_then(|f| f.first()).map(|&m| modulus(m));
        let crossing = matches!((fmax(a), fmax(b)), (Some(p), Some(q)) if (p > 1.0 + CIRCLE) != (q > 1.0 + CIRCLE));
        if !(differ || j.is_some() || crossing) {
            continue;
        }
        // System I's outcome: a jump of it across the bracket makes two systems
        if let (Some(ma), Some(mb)) = (a.system_i, b.system_i) {
            let floor = MODEL_CHANGE * ma.abs().max(mb.abs());
            if jump_of(ma, mb, local_rate(line, &rates_m, i, step), step, floor).is_some() {
                let reason = format!(
                    "{} → {}: System I's outcome differs, initial wear {ma:.1} → {mb:.1} µm: the two sides are different systems",
                    a.describe(),
                    b.describe()
                );
                out.push(Transition { a: i, b: i + 1, kind: Kind::ModelChange, reason, multiplier: None });
                continue;
            }
        }
        let (mut kind, mut reason, mut multiplier) = classify_pair(a, b, j);
        if j.is_some() && kind == Kind::Fold && multiplier.is_none() {
            (kind, reason, multiplier) = fold_or_switch(line, i, reason);
        }
        out.push(Transition { a: i, b: i + 1, kind, reason, multiplier });
    }
    out
}

/// A jump typed `fold` for want of a multiplier near +1 at the bracket, told apart
/// from an attractor switch: a seeded line's branch ends there (a fold, the slow
/// passage of its saddle-node past it); an unseeded line's points before the jump on
/// either side approaching +1 is a fold; both sides' orbits well inside the circle is
/// an attractor switch; without multipliers it cannot be told.
fn fold_or_switch(line: &[Sample], i: usize, reason: String) -> (Kind, String, Option<Multiplier>) {
    let (a, b) = (&line[i], &line[i + 1]);
    let before: Vec<&Sample> = line[i.saturating_sub(2)..=i].iter().collect();
    let after: Vec<&Sample> = line[i + 1..(i + 4).min(line.len())].iter().rev().collect();
    let before: Vec<&Sample> = if before.len() == 3 { before } else { Vec::new() };
    if let Some(m) = approaching_plus_one(&before).or_else(|| approaching_plus_one(&after)) {
        return (Kind::Fold, format!("{reason}; a real multiplier approaches +1, {}", fmt_mu(m)), Some(m));
    }
    if a.seeded || b.seeded {
        return (Kind::Fold, format!("{reason}; the seeded branch ends here"), None);
    }
    let periodic = |s: &Sample| s.motion == Motion::Periodic;
    match (well_inside(a).filter(|_| periodic(a)), well_inside(b).filter(|_| periodic(b))) {
        (Some(true), Some(true)) | (Some(true), None) | (None, Some(true)) => {
            let m = [a, b].iter().filter_map(|s| s.floquet.as_ref().and_then(|f| f.first().copied())).next();
            let shown = m.map(fmt_mu).unwrap_or_default();
            (Kind::AttractorSwitch, format!("{reason}; the orbits are stable ({shown}, more than {INSIDE} inside the circle) and no multiplier approaches +1: a basin boundary crossed"), m)
        }
        (None, None) => (
            Kind::Other,
            format!("{reason}; no multipliers to tell a fold from an attractor switch (set [outputs] floquet)"),
            None,
        ),
        _ => (Kind::Other, format!("{reason}; a side's orbit is near the circle, but no multiplier approaches +1"), None),
    }
}

/// The kind of one pair whose verdicts differ, whose response jumps or whose leading
/// multiplier crosses the circle. One unit: the kinds are tried in order and the first
/// that fits wins, so the order is the rule; split up, it would be spread over functions.
fn classify_pair(a: &Sample, b: &Sample, jump: Option<f64>) -> (Kind, String, Option<Multiplier>) {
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
                if let Some(f) = &lo.floquet {
                    if let Some((m, d)) = near_minus_one(f).filter(|&(_, d)| d <= WINDOW) {
                        let _ = d;
                        return (Kind::PeriodDoubling, format!("{change}: the {p}T orbit has {} near −1", fmt_mu(m)), Some(m));
                    }
                    let near = near_minus_one(f).map(|(m, _)| fmt_mu(m)).unwrap_or_else(|| "no real negative multiplier".into());
                    if let Some(r) = band(&format!("no multiplier of the {p}T orbit near −1 (nearest: {near}), and ")) {
                        return (Kind::Other, r, None);
                    }
                    if let Some(r) = jumped(&format!("{change}: no multiplier of the {p}T orbit near −1 (nearest: {near}); ")) {
                        return (Kind::Fold, r, None);
                    }
                    return (Kind::Other, format!("{change}: no multiplier of the {p}T orbit near −1 (nearest: {near})"), None);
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
                let plus = [a, b].iter().filter_map(|s| s.floquet.as_deref().and_then(near_plus_one)).find(|&(_, d)| d <= WINDOW);
                return match plus {
                    Some((m, _)) => (Kind::Fold, format!("{r}; {} near +1", fmt_mu(m)), Some(m)),
                    None => (Kind::Fold, r, None),
                };
            }
            if na == nb {
                // a multiplier crossed the unit circle with the period unchanged
                let side = [a, b].into_iter().find(|s| s.floquet.as_ref().is_some_and(|f| modulus(f[0]) > 1.0 + CIRCLE));
                if let Some(f) = side.and_then(|s| s.floquet.as_ref()) {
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
            match per.floquet.as_deref() {
                Some(f) => match near_circle_complex(f) {
                    Some((m, d)) if d <= WINDOW => {
                        (Kind::NeimarkSacker, format!("{change}: a complex pair near the unit circle, {}", fmt_mu(m)), Some(m))
                    }
                    near => {
                        let near = near.map(|(m, _)| fmt_mu(m)).unwrap_or_else(|| "no complex pair".into());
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
                    (None, None) => (Kind::Other, format!("{change}: no multipliers to type it; set [outputs] floquet"), None),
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

/// Where an up and a down sweep of one line part: the points are compared at the values
/// both have; where both are regular and their responses differ by more than
/// motion_tol, two attractors coexist. Each pair of neighbouring common values with
/// two attractors on one side and not on the other is an end of a hysteresis band, a
/// `fold`. Returns (index in `up` of the lower, of the upper value, reason).
pub fn parting(up: &[Sample], down: &[Sample]) -> Vec<(usize, usize, String)> {
    // (index in up, index in down) of the common values, in increasing x
    let mut common = Vec::new();
    let (mut i, mut j) = (0, 0);
    while i < up.len() && j < down.len() {
        match up[i].x.total_cmp(&down[j].x) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                common.push((i, j));
                i += 1;
                j += 1;
            }
        }
    }
    // two regular attractors at one parameter: both sweeps periodic or quasi-periodic
    // and their responses apart by more than motion_tol. A change of label alone (a band
    // at the tolerance, chaotic against unresolved) is not a second attractor, and the
    // RMS of a chaotic window scatters by more than the tolerance, so chaotic sides are
    // left out.
    let regular = |s: &Sample| s.status == "ok" && matches!(s.motion, Motion::Periodic | Motion::QuasiPeriodic);
    let differ = |&(i, j): &(usize, usize)| {
        let (u, d) = (&up[i], &down[j]);
        match (u.response, d.response) {
            (Some(a), Some(b)) if regular(u) && regular(d) => (a - b).abs() > u.motion_tol.max(d.motion_tol),
            _ => false,
        }
    };
    let mut out = Vec::new();
    for w in common.windows(2) {
        let (p, q) = (differ(&w[0]), differ(&w[1]));
        if p != q {
            let inside = if q { w[1] } else { w[0] };
            let (u, d) = (&up[inside.0], &down[inside.1]);
            let resp = match (u.response, d.response) {
                (Some(a), Some(b)) => format!(", response {a:.4} (up) vs {b:.4} (down)"),
                _ => String::new(),
            };
            let end = if q { "enters" } else { "leaves" };
            out.push((
                w[0].0,
                w[1].0,
                format!("the up and down sweeps part: the band {end} here (up {}, down {}{resp})", u.describe(), d.describe()),
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::regime::{classify_with, spreads, RegimeSettings};

    /// The logistic map's line at r: the production classifier on its orbit after a long
    /// transient, and the multiplier of its n-cycle, Π r(1 − 2x_j) over the cycle.
    fn logistic(r: f64, job: u64) -> Sample {
        let s = RegimeSettings { max_period: 32, motion_tol: 1e-7, lyapunov_tol: 0.0 };
        let mut x = 0.3;
        for _ in 0..2_000_000 {
            x = r * x * (1.0 - x);
        }
        let v: Vec<f64> = (0..200)
            .map(|_| {
                x = r * x * (1.0 - x);
                x
            })
            .collect();
        let pts: Vec<[f64; 1]> = v.iter().map(|&x| [x]).collect();
        let refs: Vec<&[f64]> = pts.iter().map(|p| &p[..]).collect();
        let sp = spreads(&refs, s.max_period);
        let lambda = v.iter().map(|x| (r * (1.0 - 2.0 * x)).abs().ln()).sum::<f64>() / v.len() as f64;
        let g = classify_with(&sp, &refs, &v, Some(lambda), false, &s);
        let period = (g.motion == Motion::Periodic).then_some(g.n);
        let floquet = period.map(|n| vec![(v[..n as usize].iter().map(|x| r * (1.0 - 2.0 * x)).product::<f64>(), 0.0)]);
        Sample {
            x: r,
            job,
            level: 0,
            status: "ok".into(),
            motion: g.motion,
            period,
            groups: None,
            lambda: Some(lambda),
            spreads: sp,
            floquet,
            response: None,
            motion_tol: s.motion_tol,
            lyapunov_tol: s.lyapunov_tol,
            settled: Some(true),
            system_i: None,
            forcing_period: Some(1),
            seeded: false,
        }
    }

    /// The period doublings of the logistic map, located by refining the
    /// brackets the finder reports (the 1-D rule of `[refine]`: the midpoint of every
    /// pair that differs, level after level) and typed by their multiplier through −1:
    /// r₁ = 3, r₂ = 1 + √6, r₃ = 3.544090, r₄ = 3.564407, r₅ = 3.568759, and the ratio of
    /// successive intervals approaching Feigenbaum's δ = 4.6692.
    #[test]
    fn the_logistic_maps_doublings_are_located_and_typed() {
        let mut line: Vec<Sample> = (0..=180).map(|i| logistic(2.9 + (3.5692 - 2.9) * i as f64 / 180.0, i)).collect();
        for level in 1..=16 {
            let brackets: Vec<(f64, f64)> = find(&line).iter().map(|t| (line[t.a].x, line[t.b].x)).collect();
            for (a, b) in brackets {
                line.push(logistic(0.5 * (a + b), 1000 * level + line.len() as u64));
            }
            line.sort_by(|p, q| p.x.total_cmp(&q.x));
        }
        let found = find(&line);
        let pd: Vec<&Transition> = found.iter().filter(|t| t.kind == Kind::PeriodDoubling).collect();
        let at: Vec<f64> = pd.iter().map(|t| 0.5 * (line[t.a].x + line[t.b].x)).collect();
        assert_eq!(pd.len(), 5, "{found:#?}");
        assert!(found.iter().all(|t| t.kind == Kind::PeriodDoubling), "{found:#?}");
        let want = [3.0, 1.0 + 6f64.sqrt(), 3.544090, 3.564407, 3.568759];
        for (i, (&got, &w)) in at.iter().zip(&want).enumerate() {
            let width = line[pd[i].b].x - line[pd[i].a].x;
            assert!(width < 1e-6, "r{}: bracket {width}", i + 1);
            assert!((got - w).abs() < 1e-5, "r{} = {got}, want {w}", i + 1);
            let m = pd[i].multiplier.unwrap();
            assert!((m.0 + 1.0).abs() < 1e-2, "r{}: {m:?}", i + 1);
        }
        let ratios: Vec<f64> = (0..3).map(|i| (at[i + 1] - at[i]) / (at[i + 2] - at[i + 1])).collect();
        // 4.7515, 4.6562, 4.6684: the intervals' ratio approaches δ = 4.6692
        for (r, w) in ratios.iter().zip([4.7515, 4.6562, 4.6684]) {
            assert!((r - w).abs() < 5e-3, "{ratios:?}");
        }
        assert!((ratios[2] - 4.6692).abs() < (ratios[0] - 4.6692).abs(), "{ratios:?}");
    }

    fn periodic(x: f64, n: u32, r: f64) -> Sample {
        Sample {
            x,
            job: 0,
            level: 0,
            status: "ok".into(),
            motion: Motion::Periodic,
            period: Some(n),
            groups: None,
            lambda: Some(-0.1),
            spreads: vec![0.3; 8],
            floquet: None,
            response: Some(r),
            motion_tol: 0.01,
            lyapunov_tol: 0.0,
            settled: Some(true),
            system_i: None,
            forcing_period: Some(1),
            seeded: false,
        }
    }

    #[test]
    fn jumps_are_folds_or_attractor_switches_and_a_band_over_the_tolerance_is_other() {
        // a smooth response with one jump of 1 between x = 0.5 and 0.6
        let mut line: Vec<Sample> =
            (0..10).map(|i| periodic(i as f64 * 0.1, 1, 0.01 * i as f64 + if i >= 6 { 1.0 } else { 0.0 })).collect();
        // unseeded and without multipliers: a fold and an attractor switch look alike
        let t = find(&line);
        assert_eq!(t.len(), 1, "{t:#?}");
        assert_eq!((t[0].kind, t[0].a), (Kind::Other, 5), "{t:#?}");
        assert!(t[0].reason.contains("no multipliers to tell"), "{}", t[0].reason);
        // both orbits stable, well inside the circle: the line crossed a basin boundary
        for p in &mut line {
            p.floquet = Some(vec![(0.5, 0.3), (0.5, -0.3)]);
        }
        assert_eq!(find(&line)[0].kind, Kind::AttractorSwitch);
        // a real multiplier approaching +1 over the points before: a fold
        for (i, p) in line.iter_mut().enumerate().take(6) {
            p.floquet = Some(vec![(0.6 + 0.06 * i as f64, 0.0)]);
        }
        let t = find(&line);
        assert_eq!(t[0].kind, Kind::Fold, "{t:#?}");
        assert_eq!(t[0].multiplier, Some((0.6 + 0.06 * 5.0, 0.0)));
        // a seeded branch that ends: a fold, multipliers or not
        for p in &mut line {
            p.floquet = None;
            p.seeded = true;
        }
        let t = find(&line);
        assert_eq!(t[0].kind, Kind::Fold, "{t:#?}");
        assert!(t[0].reason.contains("seeded branch ends"), "{}", t[0].reason);
        // a jump of System I's outcome: two systems, not a bifurcation
        for (i, p) in line.iter_mut().enumerate() {
            p.system_i = Some(if i >= 6 { 112.9 } else { 43.6 + 0.01 * i as f64 });
        }
        let t = find(&line);
        assert_eq!(t[0].kind, Kind::ModelChange, "{t:#?}");
        assert!(t[0].reason.contains("43.6 → 112.9 µm"), "{}", t[0].reason);
        // 1T → 2T whose spread(1) only crept over the tolerance: other
        let mut a = periodic(0.0, 1, 0.0);
        let mut b = periodic(0.1, 2, 0.0);
        b.spreads = vec![0.012, 0.001];
        a.spreads = vec![0.009];
        let t = find(&[a.clone(), b.clone()]);
        assert_eq!(t[0].kind, Kind::Other, "{t:#?}");
        assert!(t[0].reason.contains("crossed motion_tol"), "{}", t[0].reason);
        // ... and with a multiplier near −1 on the 1T side, a period doubling
        a.floquet = Some(vec![(-0.93, 0.0), (0.2, 0.1), (0.2, -0.1)]);
        let t = find(&[a, b]);
        assert_eq!(t[0].kind, Kind::PeriodDoubling, "{t:#?}");
        assert_eq!(t[0].multiplier, Some((-0.93, 0.0)));
    }

    #[test]
    fn up_and_down_sweeps_part_at_the_bands_ends() {
        let up: Vec<Sample> = (0..10).map(|i| periodic(i as f64, 1, if (3..7).contains(&i) { 2.0 } else { 0.0 })).collect();
        let down: Vec<Sample> = (0..10).map(|i| periodic(i as f64, 1, 0.0)).collect();
        let p = parting(&up, &down);
        assert_eq!(p.iter().map(|&(a, b, _)| (a, b)).collect::<Vec<_>>(), vec![(2, 3), (6, 7)], "{p:#?}");
    }
}
