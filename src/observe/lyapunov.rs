//! Lyapunov exponents from tangent vectors (MODEL.md section 11). The run owns the
//! vectors and the RK4 driver carries them through the exact Jacobian–vector product;
//! this observer seeds them, re-orthonormalises them every `every` steps (QR with faer;
//! a single vector is just renormalised) and accumulates the logarithms of the
//! stretching factors. It is the one renormalisation loop of the code base: the jobs,
//! the gear tests and the Lorenz and damped-oscillator oracles all use it.

use super::{Observer, StepStart};
use crate::integrate::System;
use crate::model::{State, N_STATE};
use faer::Mat;
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The generator of section 11, seeded from the Lyapunov seed and the job id.
pub fn seeded_rng(seed: u64, job_id: u64) -> ChaCha8Rng {
    // Mix the two so neighbouring seeds and ids give unrelated streams.
    let mix = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ job_id.rotate_left(32) ^ 0xD1B5_4A32_D192_ED03;
    ChaCha8Rng::seed_from_u64(mix)
}

/// A uniform draw in [−1, 1).
fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0
}

/// `k` random orthonormal vectors of dimension `dim` (≤ 18; the rest zero) from `rng`.
pub fn random_orthonormal(k: usize, dim: usize, rng: &mut ChaCha8Rng) -> Vec<State> {
    assert!(k >= 1 && k <= dim && dim <= N_STATE);
    let mut vectors = vec![[0.0; N_STATE]; k];
    for v in vectors.iter_mut() {
        for x in v.iter_mut().take(dim) {
            *x = uniform(rng);
        }
    }
    orthonormalise(&mut vectors, dim, None);
    vectors
}

/// Orthonormalises `vectors` in place (Gram–Schmidt order, by QR; one vector is divided
/// by its norm) and adds ln|R_jj| to `log_sum[j]` when given; returns ln|R_00|, the
/// first vector's stretch.
pub fn orthonormalise(vectors: &mut [State], dim: usize, log_sum: Option<&mut [f64]>) -> f64 {
    let k = vectors.len();
    if k == 1 {
        let v = &mut vectors[0];
        let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        v.iter_mut().for_each(|x| *x /= n);
        if let Some(l) = log_sum {
            l[0] += n.ln();
        }
        return n.ln();
    }
    let a = Mat::<f64>::from_fn(dim, k, |i, j| vectors[j][i]);
    let qr = a.as_ref().qr();
    let r = qr.thin_R();
    let q = qr.compute_thin_Q();
    let mut log_sum = log_sum;
    let first = r[(0, 0)].abs().ln();
    for (j, v) in vectors.iter_mut().enumerate() {
        let d = r[(j, j)];
        let sign = if d < 0.0 { -1.0 } else { 1.0 };
        if let Some(l) = log_sum.as_deref_mut() {
            l[j] += d.abs().ln();
        }
        for (i, x) in v.iter_mut().enumerate().take(dim) {
            *x = sign * q[(i, j)];
        }
    }
    first
}

/// The renormalisation schedule and the running sums of ln|R_jj|: after every step k with
/// (k + 1) a multiple of `every`, the tangent vectors are orthonormalised and `dt` is
/// added to the elapsed time.
#[derive(Debug, Clone)]
pub struct Lyapunov {
    every: usize,
    /// steps since the last renormalisation in this period (a counter, so no step divides)
    count: usize,
    dt: f64,
    dim: usize,
    log_sum: Vec<f64>,
    time: f64,
    /// ln|R_00| of every renormalisation, for the error estimate (capacity reserved up
    /// front: the step allocates nothing)
    top: Vec<f64>,
}

/// The number of consecutive batches [`Lyapunov::top_error`] splits the window into.
pub const ERROR_BATCHES: usize = 10;

impl Lyapunov {
    /// The schedule for `k` vectors of dimension `dim`, renormalised every `every` steps
    /// (a divisor of the steps per period) that span `dt` of time.
    pub fn new(k: usize, dim: usize, every: usize, dt: f64) -> Self {
        assert!(every >= 1 && k >= 1 && dim <= N_STATE);
        Lyapunov { every, count: 0, dt, dim, log_sum: vec![0.0; k], time: 0.0, top: Vec::new() }
    }

    /// [`Lyapunov::new`] that keeps the stretch of each of up to `renormalisations`
    /// renormalisations for [`Lyapunov::top_error`].
    pub fn with_error(k: usize, dim: usize, every: usize, dt: f64, renormalisations: usize) -> Self {
        Lyapunov { top: Vec::with_capacity(renormalisations), ..Lyapunov::new(k, dim, every, dt) }
    }

    /// The standard error of the top exponent by batch means (`top_lyapunov_err`): the
    /// renormalisations kept are cut into [`ERROR_BATCHES`] consecutive batches of
    /// (nearly) equal length, λ_b is each batch's own estimate, and the error is their
    /// standard deviation over √B, s_b/√B. λ1 is the time average of the stretching rate,
    /// a correlated stationary series; once a batch is longer than the correlation time
    /// of that series (a few periods for a chaotic response, so batches of 10 or more
    /// periods with the default record) the batch estimates are nearly independent and
    /// this is the standard error of their mean (Flyvbjerg & Petersen 1989, J. Chem. Phys.
    /// 91:461). It measures the statistical scatter of the finite window, not the bias
    /// of a transient not yet settled. `None` with fewer than 2 renormalisations kept.
    pub fn top_error(&self) -> Option<f64> {
        let n = self.top.len();
        let b = ERROR_BATCHES.min(n);
        if b < 2 {
            return None;
        }
        let est: Vec<f64> = (0..b)
            .map(|i| {
                let (lo, hi) = (i * n / b, (i + 1) * n / b);
                self.top[lo..hi].iter().sum::<f64>() / ((hi - lo) as f64 * self.dt)
            })
            .collect();
        let mean = est.iter().sum::<f64>() / b as f64;
        let var = est.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (b - 1) as f64;
        Some((var / b as f64).sqrt())
    }

    /// The top exponent over the first and the second half of the renormalisations
    /// (1/τ), each with its batch-means standard error (over half the batches): the two
    /// windows a settled verdict compares. `None` without an error record or with
    /// fewer than 2·[`ERROR_BATCHES`] renormalisations.
    pub fn top_halves(&self) -> Option<[(f64, f64); 2]> {
        let n = self.top.len();
        if n < 2 * ERROR_BATCHES {
            return None;
        }
        let half = |v: &[f64]| {
            let b = ERROR_BATCHES / 2;
            let m = v.len();
            let est: Vec<f64> = (0..b)
                .map(|i| v[i * m / b..(i + 1) * m / b].iter().sum::<f64>() / (((i + 1) * m / b - i * m / b) as f64 * self.dt))
                .collect();
            let mean = v.iter().sum::<f64>() / (m as f64 * self.dt);
            let em = est.iter().sum::<f64>() / b as f64;
            let var = est.iter().map(|x| (x - em) * (x - em)).sum::<f64>() / (b - 1) as f64;
            (mean, (var / b as f64).sqrt())
        };
        Some([half(&self.top[..n / 2]), half(&self.top[n - n / 2..])])
    }

    /// The exponents so far (per unit time), `None` before the first renormalisation.
    pub fn exponents(&self) -> Option<Vec<f64>> {
        (self.time > 0.0).then(|| self.log_sum.iter().map(|s| s / self.time).collect())
    }
}

impl<S: System> Observer<S> for Lyapunov {
    /// At the steps that renormalise: the same count as [`Observer::step`]'s.
    #[inline(always)]
    fn wants_tangents(&self, k: usize) -> bool {
        (if k == 0 { 0 } else { self.count }) + 1 == self.every
    }
    #[inline]
    fn step(&mut self, st: &StepStart<S::Eval>, _: &State, tangents: &mut [State]) {
        // (k + 1) a multiple of `every`, counted: `every` divides the steps per period
        if st.k == 0 {
            self.count = 0;
        }
        self.count += 1;
        if self.count == self.every {
            self.count = 0;
            let first = orthonormalise(tangents, self.dim, Some(&mut self.log_sum));
            if self.top.len() < self.top.capacity() {
                self.top.push(first);
            }
            self.time += self.dt;
        }
    }
}
