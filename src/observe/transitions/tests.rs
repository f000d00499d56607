//! The finder on oracles with known answers and on hand-made lines.

use super::*;
use crate::observe::regime::{classify_with, spreads, Motion, RegimeSettings};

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
        job,
        motion: g.motion,
        period,
        lambda: Some(lambda),
        spreads: sp,
        floquet,
        response: None,
        motion_tol: s.motion_tol,
        lyapunov_tol: s.lyapunov_tol,
        ..periodic(r, 1, 0.0)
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
        seeded: None,
        floquet_err: None,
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
        p.seeded = Some(Walk::Up);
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
    // ... and with a multiplier at −1 on the 1T side, a period doubling
    a.floquet = Some(vec![(-0.97, 0.0), (0.2, 0.1), (0.2, -0.1)]);
    let t = find(&[a.clone(), b.clone()]);
    assert_eq!(t[0].kind, Kind::PeriodDoubling, "{t:#?}");
    assert_eq!(t[0].multiplier, Some((-0.97, 0.0)));
    // at −0.85 it is a doubling only if it heads for −1: from −0.70 at the point before
    // (carried on, −1.0 at the other end), yes; staying at −0.85, no
    a.floquet = Some(vec![(-0.85, 0.0)]);
    let mut before = a.clone();
    before.x = -0.1;
    before.floquet = Some(vec![(-0.70, 0.0)]);
    let t = find(&[before.clone(), a.clone(), b.clone()]);
    assert_eq!(t.last().map(|t| t.kind), Some(Kind::PeriodDoubling), "{t:#?}");
    before.floquet = Some(vec![(-0.85, 0.0)]);
    let t = find(&[before, a, b]);
    assert_eq!(t.last().map(|t| t.kind), Some(Kind::Other), "{t:#?}");
}

#[test]
fn up_and_down_sweeps_part_at_the_bands_ends() {
    let up: Vec<Sample> = (0..10).map(|i| periodic(i as f64, 1, if (3..7).contains(&i) { 2.0 } else { 0.0 })).collect();
    let down: Vec<Sample> = (0..10).map(|i| periodic(i as f64, 1, 0.0)).collect();
    let p = parting(&up, &down);
    assert_eq!(p.iter().map(|&(a, b, _)| (a, b)).collect::<Vec<_>>(), vec![(2, 3), (6, 7)], "{p:#?}");
}

fn unresolved(x: f64) -> Sample {
    Sample { motion: Motion::Unresolved, period: None, lambda: Some(0.001), spreads: vec![0.3; 8], ..periodic(x, 1, 0.0) }
}

#[test]
fn a_seeded_branch_that_ends_in_an_unresolved_point_is_a_fold_and_unseeded_it_is_other() {
    // 2T up to x = 0.5, then a point the classifier cannot type
    let mut line: Vec<Sample> =
        (0..10).map(|i| if i <= 5 { periodic(i as f64 * 0.1, 2, 0.0) } else { unresolved(i as f64 * 0.1) }).collect();
    for p in &mut line[..6] {
        p.floquet = Some(vec![(0.91, 0.0), (0.75, 0.5), (0.75, -0.5)]);
    }
    let t = find(&line);
    assert_eq!((t.len(), t[0].kind), (1, Kind::Other), "{t:#?}");
    for p in &mut line {
        p.seeded = Some(Walk::Up);
    }
    let t = find(&line);
    assert_eq!((t.len(), t[0].kind, t[0].a), (1, Kind::Fold, 5), "{t:#?}");
    assert!(t[0].reason.contains("seeded branch of periodic 2T ends here") && t[0].reason.contains("0.9100"), "{}", t[0].reason);
    // walked down, the branch the sweep leaves is the unresolved side: nothing ends
    for p in &mut line {
        p.seeded = Some(Walk::Down);
    }
    assert_eq!(find(&line)[0].kind, Kind::Other);
    // an orbit already outside the circle is not a fold's end
    for p in &mut line {
        p.seeded = Some(Walk::Up);
    }
    line[5].floquet = Some(vec![(-1.2, 0.0)]);
    let t = find(&line);
    assert_eq!(t.iter().find(|t| t.a == 5).map(|t| t.kind), Some(Kind::Other), "{t:#?}");
}

#[test]
fn a_single_point_spike_is_one_row() {
    let mut line: Vec<Sample> = (0..9).map(|i| periodic(i as f64 * 0.1, 2, 0.0)).collect();
    line[4] = periodic(0.4, 4, 0.0);
    let t = find(&line);
    assert_eq!(t.len(), 1, "{t:#?}");
    assert_eq!((t[0].kind, t[0].a, t[0].b), (Kind::Other, 3, 5), "{t:#?}");
    assert!(t[0].reason.contains("a single point at 0.4 differs from both neighbours"), "{}", t[0].reason);
    // two points differing are two transitions
    line[5] = periodic(0.5, 4, 0.0);
    assert_eq!(find(&line).len(), 2);
}

#[test]
fn uncertain_multipliers_are_no_evidence() {
    // 24T on both sides; one side's leading multiplier through −1, but its two windows
    // disagree by 2: no crossing, no period doubling
    let mut line: Vec<Sample> = (0..6).map(|i| periodic(i as f64 * 0.1, 24, 0.0)).collect();
    line[3].floquet = Some(vec![(-1.0643, 0.0), (0.6995, 0.0)]);
    line[3].floquet_err = Some(2.14);
    for (i, p) in line.iter_mut().enumerate().filter(|(i, _)| *i != 3) {
        p.floquet = Some(vec![(-0.9 + 0.001 * i as f64, 0.0)]);
        p.floquet_err = Some(1e-4);
    }
    assert!(find(&line).is_empty(), "{:#?}", find(&line));
    // trusted, on two points, the same multiplier is a crossing in and out
    line[3].floquet_err = Some(1e-3);
    line[4].floquet = line[3].floquet.clone();
    line[4].floquet_err = Some(1e-3);
    let t = find(&line);
    assert_eq!(
        t.iter().map(|t| (t.a, t.kind)).collect::<Vec<_>>(),
        [(2, Kind::PeriodDoubling), (4, Kind::PeriodDoubling)],
        "{t:#?}"
    );
}

#[test]
fn up_and_down_sweeps_part_where_one_is_chaotic_and_both_settled() {
    let chaos = |x: f64| Sample { motion: Motion::Chaotic, period: None, lambda: Some(0.02), ..periodic(x, 1, 3.0) };
    let up: Vec<Sample> = (0..10).map(|i| periodic(i as f64, 2, 3.0)).collect();
    let mut down: Vec<Sample> =
        (0..10).map(|i| if (3..7).contains(&i) { chaos(i as f64) } else { periodic(i as f64, 2, 3.0) }).collect();
    let p = parting(&up, &down);
    assert_eq!(p.iter().map(|t| (t.0, t.1)).collect::<Vec<_>>(), [(2, 3), (6, 7)], "{p:#?}");
    assert!(p[0].2.contains("down chaotic"), "{}", p[0].2);
    // an unsettled chaotic record is no second attractor
    for s in &mut down[3..7] {
        s.settled = Some(false);
    }
    assert!(parting(&up, &down).is_empty());
}

#[test]
fn one_points_multiplier_touching_the_circle_is_one_row_but_a_folds_last_point_is_not_a_spike() {
    let mut line: Vec<Sample> = (0..9).map(|i| periodic(i as f64 * 0.1, 1, 0.01 * i as f64)).collect();
    for p in &mut line {
        p.floquet = Some(vec![(0.9, 0.0)]);
    }
    line[4].floquet = Some(vec![(1.0023, 0.0)]);
    let t = find(&line);
    assert_eq!(t.iter().map(|t| (t.a, t.b, t.kind)).collect::<Vec<_>>(), [(3, 5, Kind::Other)], "{t:#?}");
    // the same point followed by a jump: its crossing and the jump stay two rows
    for p in &mut line[5..] {
        p.response = p.response.map(|r| r + 1.0);
    }
    let t = find(&line);
    assert_eq!(t.len(), 2, "{t:#?}");
}
