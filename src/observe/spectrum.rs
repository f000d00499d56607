//! Amplitude spectrum of Xh over the recorded window (MODEL.md section 11): Xh at the
//! end of every recorded step, mean removed, periodic Hann window, single-sided
//! amplitude 2|X_k|/Σw, frequency in multiples of the mesh frequency.

use super::{Observer, StepStart};
use crate::integrate::System;
use crate::model::{State, XH};
use rustfft::{num_complex::Complex, FftPlanner};

/// Collects Xh at every recorded step end (capacity reserved up front).
#[derive(Debug, Clone, Default)]
pub struct XhRecorder {
    /// Xh at every recorded step end
    pub samples: Vec<f64>,
}

impl XhRecorder {
    /// Room for `n` samples reserved.
    pub fn with_capacity(n: usize) -> Self {
        XhRecorder { samples: Vec::with_capacity(n) }
    }
}

impl<S: System> Observer<S> for XhRecorder {
    #[inline(always)]
    fn wants_tangents(&self, _k: usize) -> bool {
        false
    }
    #[inline]
    fn step(&mut self, _: &StepStart<S::Eval>, end: &State, _: &mut [State]) {
        self.samples.push(end[XH]);
    }
}

/// One line of the spectrum: frequency f/f_m and amplitude (units of the signal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectrumLine {
    /// frequency in multiples of the mesh frequency
    pub freq_ratio: f64,
    /// single-sided amplitude (units of the signal)
    pub amplitude: f64,
}

/// The spectrum of `x` sampled `steps_per_period` times per mesh period, up to
/// `max_ratio` times the mesh frequency.
pub fn amplitude_spectrum(x: &[f64], steps_per_period: usize, max_ratio: f64) -> Vec<SpectrumLine> {
    let n = x.len();
    if n < 2 {
        return Vec::new();
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let w = |i: usize| 0.5 * (1.0 - (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos());
    let mut buf: Vec<Complex<f64>> = (0..n).map(|i| Complex::new((x[i] - mean) * w(i), 0.0)).collect();
    let wsum: f64 = (0..n).map(w).sum();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    // Bin k is k/(N·h) per unit τ and the mesh frequency is 1/T̄ = 1/(N_s·h): ratio k·N_s/N.
    let per_bin = steps_per_period as f64 / n as f64;
    (0..=n / 2)
        .map(|k| SpectrumLine { freq_ratio: k as f64 * per_bin, amplitude: 2.0 * buf[k].norm() / wsum })
        .take_while(|l| l.freq_ratio <= max_ratio + 1e-12)
        .collect()
}
