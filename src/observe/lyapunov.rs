//! Lyapunov exponents from tangent vectors (MODEL.md section 11): the vectors are
//! carried by the stepper through the exact Jacobian–vector product; this module seeds
//! them, re-orthonormalises them at the end of every period (QR with faer) and
//! accumulates the logarithms of the stretching factors.

use crate::model::{State, N_STATE};
use faer::Mat;
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// k tangent vectors and the running sums of ln|R_ii|.
#[derive(Debug, Clone)]
pub struct TangentSet {
    pub vectors: Vec<State>,
    log_sum: Vec<f64>,
    time: f64,
}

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

impl TangentSet {
    /// `k` random orthonormal vectors of dimension `dim` (≤ 18; the rest zero) from the
    /// seeded generator.
    pub fn new(k: usize, dim: usize, rng: &mut ChaCha8Rng) -> Self {
        assert!(k >= 1 && k <= dim && dim <= N_STATE);
        let mut vectors = vec![[0.0; N_STATE]; k];
        for v in vectors.iter_mut() {
            for x in v.iter_mut().take(dim) {
                *x = uniform(rng);
            }
        }
        let mut t = TangentSet { vectors, log_sum: vec![0.0; k], time: 0.0 };
        t.orthonormalise(dim, false);
        t
    }

    /// Number of vectors.
    pub fn len(&self) -> usize {
        self.vectors.len()
    }
    pub fn is_empty(&self) -> bool {
        self.vectors.is_empty()
    }

    /// End of a period of length `dt`: QR-orthonormalise and add ln|R_ii| (a single
    /// vector is just renormalised).
    pub fn renormalise(&mut self, dt: f64, dim: usize) {
        self.orthonormalise(dim, true);
        self.time += dt;
    }

    fn orthonormalise(&mut self, dim: usize, accumulate: bool) {
        let k = self.vectors.len();
        if k == 1 {
            let v = &mut self.vectors[0];
            let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            v.iter_mut().for_each(|x| *x /= n);
            if accumulate {
                self.log_sum[0] += n.ln();
            }
            return;
        }
        let a = Mat::<f64>::from_fn(dim, k, |i, j| self.vectors[j][i]);
        let qr = a.as_ref().qr();
        let r = qr.thin_R();
        let q = qr.compute_thin_Q();
        for j in 0..k {
            let d = r[(j, j)];
            let sign = if d < 0.0 { -1.0 } else { 1.0 };
            if accumulate {
                self.log_sum[j] += d.abs().ln();
            }
            for i in 0..dim {
                self.vectors[j][i] = sign * q[(i, j)];
            }
        }
    }

    /// The exponents so far (per unit time), `None` before the first period.
    pub fn exponents(&self) -> Option<Vec<f64>> {
        (self.time > 0.0).then(|| self.log_sum.iter().map(|s| s / self.time).collect())
    }
}
