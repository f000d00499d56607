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

mod evidence;
mod kinds;
mod parting;
mod sample;
#[cfg(test)]
mod tests;

pub use evidence::{INSIDE, MODEL_CHANGE, RATE_WINDOW};
pub use parting::parting;
pub use sample::{Kind, Sample, Transition, Walk, CIRCLE, FLOQUET_TRUST, JUMP, SPLIT, WINDOW};

use crate::integrate::floquet::modulus;
use evidence::{jump, jump_of, local_rate, rates};
use kinds::{branch_end, classify_pair, fold_or_switch};

/// Whether a point's leading multiplier is outside the circle by more than its
/// uncertainty (`None` without trusted multipliers).
fn out_of(s: &Sample) -> Option<bool> {
    let m = s.multipliers().and_then(|f| f.first()).map(|&m| modulus(m))?;
    Some(m > 1.0 + CIRCLE.max(s.floquet_err.unwrap_or(0.0)))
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
        let crossing = matches!((out_of(a), out_of(b)), (Some(p), Some(q)) if p != q);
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
        let (mut kind, mut reason, mut multiplier) = classify_pair(line, i, j);
        if j.is_some() && kind == Kind::Fold && multiplier.is_none() {
            (kind, reason, multiplier) = fold_or_switch(line, i, reason);
        }
        if kind == Kind::Other {
            if let Some(end) = branch_end(a, b) {
                (kind, reason, multiplier) = end;
            }
        }
        out.push(Transition { a: i, b: i + 1, kind, reason, multiplier });
    }
    // the outer points of a would-be spike: no jump of the response between them
    let level = |a: usize, c: usize| jump(&line[a], &line[c], local_rate(line, &rates_r, a, step), step).is_none();
    merge_spikes(line, out, level)
}

/// A single point that differs from both neighbours, which agree with each other (in
/// verdict, in their multipliers' side of the circle, and with no jump of the response
/// between them), is one row, not two: the line does not resolve what it is (a window
/// narrower than the bracket, one point's record, one point's multiplier touching the
/// circle), so it is `other`, bracketed by the two neighbours. Model changes stay as
/// they are, and so does a point beside a jump (a fold's last point, its multiplier at
/// +1 before the line jumps).
fn merge_spikes(line: &[Sample], rows: Vec<Transition>, level: impl Fn(usize, usize) -> bool) -> Vec<Transition> {
    let mut out: Vec<Transition> = Vec::with_capacity(rows.len());
    let mut it = rows.into_iter().peekable();
    while let Some(t) = it.next() {
        let spike = it.peek().is_some_and(|u| {
            u.a == t.b
                && u.b == t.b + 1
                && t.b == t.a + 1
                && line[t.a].verdict() == line[u.b].verdict()
                && out_of(&line[t.a]) == out_of(&line[u.b])
                && (line[t.b].verdict() != line[t.a].verdict() || out_of(&line[t.b]) != out_of(&line[t.a]))
                && level(t.a, u.b)
                && t.kind != Kind::ModelChange
                && u.kind != Kind::ModelChange
        });
        if !spike {
            out.push(t);
            continue;
        }
        let u = it.next().expect("peeked");
        let (p, q) = (&line[t.a], &line[t.b]);
        let reason = format!(
            "{} → {} → {}: a single point at {} differs from both neighbours, which agree: a window narrower than the bracket or one point's record, not a transition of the line (its two sides: {}; {})",
            p.describe(),
            q.describe(),
            p.describe(),
            q.x,
            t.reason,
            u.reason
        );
        out.push(Transition { a: t.a, b: u.b, kind: Kind::Other, reason, multiplier: None });
    }
    out
}
