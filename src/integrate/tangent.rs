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
