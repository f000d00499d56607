//! Branch switching at a period doubling: the doubled orbit (twice the period) started
//! along the eigenvector of μ = −1.

use super::Point;
use crate::integrate::shooting::Family;
use crate::integrate::shooting::{max_abs, newton, solve, Converged, Newton, Orbit, Shooting};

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
    let lin = crate::integrate::shooting::linearise(fam, sh, &orbit, false).map_err(|e| format!("at the doubling: {e}"))?;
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

/// The direction a switched branch is followed in: away from its doubling at
/// `p_doubling` (the side its Newton converged on, at `p`).
pub fn away(p: f64, p_doubling: f64) -> f64 {
    if p >= p_doubling {
        1.0
    } else {
        -1.0
    }
}

/// The doubled branch's start again from the period doubling it was switched at:
/// [`switch_at_doubling`], then the start's point and tangent (oriented [`away`] from the
/// doubling) as [`super::follow`] makes them, so a stored start of a switched branch is
/// re-derived bit for bit.
pub fn switched_again<F: Family>(
    fam: &F,
    sh: &Shooting,
    pd: &Point,
    delta: f64,
    set: &Newton,
) -> Result<(Shooting, Point), String> {
    let (doubled, c) = switch_at_doubling(fam, sh, pd, delta, set)?;
    let (p, _) = super::start_point(fam, &doubled, &c, away(c.orbit.p, pd.p))?;
    Ok((doubled, p))
}
