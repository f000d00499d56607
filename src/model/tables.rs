//! Tables over the mesh phase, MODEL.md section 9: N_w bins with centres
//! φ_j = (j + ½)/N_w, read by linear interpolation between centres and held
//! constant outside the first and last centres (the contact path does not wrap).

/// A table of N_w bin values over the mesh phase (section 9).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PhaseTable {
    pub values: Vec<f64>,
}

impl PhaseTable {
    pub fn new(values: Vec<f64>) -> Self {
        PhaseTable { values }
    }

    /// A table of `n` zeros.
    pub fn zeros(n: usize) -> Self {
        PhaseTable { values: vec![0.0; n] }
    }

    /// Bin centre φ_j = (j + ½)/N_w.
    pub fn centre(j: usize, n_w: usize) -> f64 {
        (j as f64 + 0.5) / n_w as f64
    }

    /// The bin of step k of a period: j = ⌊k·N_w/N_s⌋, integer arithmetic (section 9).
    #[inline(always)]
    pub fn bin_of_step(k: usize, n_w: usize, n_s: usize) -> usize {
        k * n_w / n_s
    }

    /// The table at phase φ by linear interpolation between bin centres (section 9).
    /// An empty table reads 0.
    pub fn at(&self, phi: f64) -> f64 {
        let v = &self.values;
        let n = v.len();
        if n == 0 {
            return 0.0;
        }
        let u = phi * n as f64 - 0.5;
        if u <= 0.0 {
            return v[0];
        }
        if u >= (n - 1) as f64 {
            return v[n - 1];
        }
        let j = u.floor() as usize;
        let f = u - j as f64;
        v[j] * (1.0 - f) + v[j + 1] * f
    }
}
