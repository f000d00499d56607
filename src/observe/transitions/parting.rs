//! Where an up and a down sweep of one line part.

use super::sample::Sample;
use crate::observe::regime::Motion;

/// Where an up and a down sweep of one line part: the points are compared at the values
/// both have; where both are regular and their responses differ by more than
/// motion_tol, or one is periodic and the other chaotic and both settled, two
/// attractors coexist. Each pair of neighbouring common values with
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
    // Two attractors at one parameter: both sweeps periodic or quasi-periodic and their
    // responses apart by more than motion_tol; or one periodic and the other chaotic, both
    // settled (a trajectory settled on a stable periodic orbit is not on a chaotic set).
    // A change of label alone (a band at the tolerance, chaotic against unresolved, an
    // unsettled record) is not a second attractor; nor is a torus beside chaos (a torus
    // breaks into chaos with the same RMS, and λ1 near the tolerance can label one
    // attractor either way); and two chaotic sides cannot be told apart by their RMS,
    // which scatters by more than the tolerance.
    let regular = |s: &Sample| s.status == "ok" && matches!(s.motion, Motion::Periodic | Motion::QuasiPeriodic);
    let settled = |s: &Sample| s.settled == Some(true);
    let periodic = |s: &Sample| s.status == "ok" && s.motion == Motion::Periodic;
    let differ = |&(i, j): &(usize, usize)| {
        let (u, d) = (&up[i], &down[j]);
        match (u.response, d.response) {
            (Some(a), Some(b)) if regular(u) && regular(d) => (a - b).abs() > u.motion_tol.max(d.motion_tol),
            _ => (periodic(u) && d.chaotic() || u.chaotic() && periodic(d)) && settled(u) && settled(d),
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
