//! A plain RK4 for any small system written over [`Scalar`], with tangent vectors carried
//! by the same dual-number Jacobian–vector product and the same [`rk4_tangent`] as the
//! gear stepper. It exists so the Lyapunov machinery can be pinned to systems whose
//! exponents are known (Lorenz, the damped oscillator) in tests.

use crate::integrate::tangent::rk4_tangent;
use crate::model::scalar::{Dual, Scalar};
use crate::model::{State, N_STATE};

/// An autonomous or forced ODE of dimension ≤ 18 (unused entries stay zero).
pub trait OdeSystem {
    fn dim(&self) -> usize;
    fn eval<T: Scalar>(&self, t: f64, s: &[T; N_STATE], ds: &mut [T; N_STATE]);
}

/// J(t, s)·v by one dual evaluation.
pub fn jvp<S: OdeSystem>(sys: &S, t: f64, s: &State, v: &State) -> State {
    let mut sd = [Dual::default(); N_STATE];
    for i in 0..N_STATE {
        sd[i] = Dual::new(s[i], v[i]);
    }
    let mut out = [Dual::default(); N_STATE];
    sys.eval(t, &sd, &mut out);
    out.map(|d| d.du)
}

/// One RK4 step of size h from (t, s), carrying `tangents`.
pub fn rk4_step<S: OdeSystem>(sys: &S, t: f64, h: f64, s: &mut State, tangents: &mut [State]) {
    let mut k1 = [0.0; N_STATE];
    let mut k2 = [0.0; N_STATE];
    let mut k3 = [0.0; N_STATE];
    let mut k4 = [0.0; N_STATE];
    let mut s2 = [0.0; N_STATE];
    let mut s3 = [0.0; N_STATE];
    let mut s4 = [0.0; N_STATE];
    sys.eval(t, s, &mut k1);
    for j in 0..N_STATE {
        s2[j] = s[j] + 0.5 * h * k1[j];
    }
    sys.eval(t + 0.5 * h, &s2, &mut k2);
    for j in 0..N_STATE {
        s3[j] = s[j] + 0.5 * h * k2[j];
    }
    sys.eval(t + 0.5 * h, &s3, &mut k3);
    for j in 0..N_STATE {
        s4[j] = s[j] + h * k3[j];
    }
    sys.eval(t + h, &s4, &mut k4);
    let stages = [(t, &*s), (t + 0.5 * h, &s2), (t + 0.5 * h, &s3), (t + h, &s4)];
    for v in tangents.iter_mut() {
        rk4_tangent(v, h, |c, w| jvp(sys, stages[c].0, stages[c].1, w));
    }
    for j in 0..N_STATE {
        s[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    }
}
