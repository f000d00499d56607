//! The exact Jacobian–vector product J(s)·v of a [`System`] (MODEL.md section 11): one
//! forward-mode dual evaluation of the same generic code the trajectory uses, so the
//! tangent can never disagree with the model. For the gear, f_b's slope is 1 or 0 and the
//! sign and table switches are locally constant.

use super::System;
use crate::model::scalar::{Dual, Real};
use crate::model::{State, N_STATE};

/// J·v at half-step i of the prepared period, for step k.
#[inline]
pub fn jvp<S: System>(sys: &S, k: usize, i: usize, s: &State, v: &State) -> State {
    jvp_at(sys, sys.stage(k, i), s, v)
}

/// J·v with the terms of one stage.
#[inline]
pub fn jvp_at<S: System>(sys: &S, stage: S::Stage<'_>, s: &State, v: &State) -> State {
    let mut sd = [Dual::default(); N_STATE];
    for j in 0..N_STATE {
        sd[j] = Dual::new(s[j], v[j]);
    }
    let mut out = [Dual::default(); N_STATE];
    sys.eval_at(stage, &sd, &mut out);
    let mut r = [0.0; N_STATE];
    for j in 0..N_STATE {
        r[j] = out[j].du;
    }
    r
}

/// The full Jacobian at half-step i for step k, column j = J·e_j (`N_STATE` products).
pub fn jacobian<S: System>(sys: &S, k: usize, i: usize, s: &State) -> [[f64; N_STATE]; N_STATE] {
    let mut cols = [[0.0; N_STATE]; N_STATE];
    for (j, col) in cols.iter_mut().enumerate() {
        let mut e = [0.0; N_STATE];
        e[j] = 1.0;
        *col = jvp(sys, k, i, s, &e);
    }
    cols
}

/// One RK4 step of the variational equation v' = J(s(τ))·v with the stages of the
/// trajectory's own step: `jv(c, w)` is J at stage c ∈ {0, 1, 2, 3} times w. Generic in
/// the real type, so lanes of jobs run the same formula (see [`super::rk4::rk4_step`]).
#[inline(always)]
pub fn rk4_tangent<R: Real>(v: &mut [R; N_STATE], h: R, mut jv: impl FnMut(usize, &[R; N_STATE]) -> [R; N_STATE]) {
    let hh = h * 0.5;
    let h6 = h / 6.0;
    let v1 = jv(0, v);
    let mut w = *v;
    crate::each_state!(j => {
        w[j] = v[j] + v1[j] * hh;
    });
    let v2 = jv(1, &w);
    crate::each_state!(j => {
        w[j] = v[j] + v2[j] * hh;
    });
    let v3 = jv(2, &w);
    crate::each_state!(j => {
        w[j] = v[j] + v3[j] * h;
    });
    let v4 = jv(3, &w);
    crate::each_state!(j => {
        v[j] = v[j] + (v1[j] + v2[j] * 2.0 + v3[j] * 2.0 + v4[j]) * h6;
    });
}
