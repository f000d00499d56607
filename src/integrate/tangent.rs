//! The exact Jacobian–vector product J(s)·v of the right-hand side (MODEL.md section 11):
//! one forward-mode dual evaluation of the same generic code the trajectory uses, so the
//! tangent can never disagree with the model. f_b's slope is 1 or 0; the sign and
//! table switches are locally constant.

use crate::model::rhs::{rhs_core, PhaseTerms, TimeTerms};
use crate::model::scalar::Dual;
use crate::model::{Model, State, N_STATE};

/// J(s)·v for the right-hand side with the given time and phase terms.
#[inline]
pub fn jvp(m: &Model, tt: &TimeTerms, pt: &PhaseTerms, lambda: f64, s: &State, v: &State) -> State {
    let mut sd = [Dual::default(); N_STATE];
    for i in 0..N_STATE {
        sd[i] = Dual::new(s[i], v[i]);
    }
    let mut out = [Dual::default(); N_STATE];
    rhs_core(m, tt, pt, lambda, &sd, &mut out);
    let mut r = [0.0; N_STATE];
    for i in 0..N_STATE {
        r[i] = out[i].du;
    }
    r
}

/// Euclidean norm.
#[inline]
pub fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// One RK4 step of the variational equation v' = J(s(τ))·v with the stages of the
/// trajectory's own step: `jv(c, w)` is J at stage c ∈ {0, 1, 2, 3} times w.
#[inline]
pub fn rk4_tangent(v: &mut State, h: f64, mut jv: impl FnMut(usize, &State) -> State) {
    let hh = 0.5 * h;
    let h6 = h / 6.0;
    let v1 = jv(0, v);
    let mut w = [0.0; N_STATE];
    for j in 0..N_STATE {
        w[j] = v[j] + hh * v1[j];
    }
    let v2 = jv(1, &w);
    for j in 0..N_STATE {
        w[j] = v[j] + hh * v2[j];
    }
    let v3 = jv(2, &w);
    for j in 0..N_STATE {
        w[j] = v[j] + h * v3[j];
    }
    let v4 = jv(3, &w);
    for j in 0..N_STATE {
        v[j] += h6 * (v1[j] + 2.0 * v2[j] + 2.0 * v3[j] + v4[j]);
    }
}
