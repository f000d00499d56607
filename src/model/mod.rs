//! The gear-bearing model of MODEL.md sections 1–9: parameters, derived scales and one
//! module per physical sub-model. [`rhs`] only composes them.

pub mod backlash;
pub mod bearing;
pub mod derived;
pub mod geometry;
pub mod mesh;
pub mod params;
pub mod period;
pub mod rhs;
pub mod scalar;
pub mod tables;
pub mod thermal;
pub mod wear;

pub use derived::Derived;
pub use params::{Params, RunSettings};
pub use rhs::{MeshEval, PhaseTerms, TimeTerms};

use backlash::Fractal;

/// Number of state entries: 9 positions then 9 velocities (section 1).
pub const N_STATE: usize = 18;
/// A state vector s = (q, q') (section 1).
pub type State = [f64; N_STATE];
/// Names of the 9 coordinates in state order (section 1).
pub const COORDS: [&str; 9] = ["x1", "y1", "xp", "yp", "x2", "y2", "xg", "yg", "xh"];
/// Names of the 18 state entries in state order: the coordinates, then their velocities
/// `d<coordinate>` (the state columns of the poincare and trajectory tables).
pub const STATE_NAMES: [&str; N_STATE] =
    ["x1", "y1", "xp", "yp", "x2", "y2", "xg", "yg", "xh", "dx1", "dy1", "dxp", "dyp", "dx2", "dy2", "dxg", "dyg", "dxh"];
/// `each_state!(j => { … })`: the block once for each state entry j = 0 … 17, written
/// out, for the generic code that lanes run too. A loop over an array of lane vectors is
/// otherwise vectorised across the state entries (strided gathers and scatters, one per
/// lane) instead of across the lanes; written out, each entry's lane loop is one vector
/// operation (measured: 352 gathers and 128 scatters fewer in the AVX-512 kernel).
#[macro_export]
macro_rules! each_state {
    ($j:ident => $body:block) => {{
        $crate::each_state!(@ $j $body; 0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17)
    }};
    (@ $j:ident $body:block; $($n:literal)*) => {{
        $({
            let $j: usize = $n;
            $body
        })*
    }};
}

/// Number of coordinates (positions); velocity of coordinate i is state entry `N_COORDS + i`.
pub const N_COORDS: usize = 9;
/// State index of the pinion journal's x (section 1).
pub const X1: usize = 0;
/// State index of the pinion journal's y.
pub const Y1: usize = 1;
/// State index of the gear journal's x.
pub const X2: usize = 4;
/// State index of the gear journal's y.
pub const Y2: usize = 5;
/// State index of the dynamic transmission error Xh (section 1).
pub const XH: usize = 8;

/// Initial state of section 6 [choice] for parameters `p`: Xh = b̄0 + F_m, everything
/// else 0.
pub fn initial_state(p: &Params) -> State {
    let mut s = [0.0; N_STATE];
    s[XH] = p.b0 + p.F_m;
    s
}

/// Everything the right-hand side needs for one parameter set: the parameters, their
/// derived scales and the per-job constants, so that no call recomputes them.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    pub p: Params,
    pub d: Derived,
    pub fractal: Fractal,
    pub(crate) c: Consts,
    /// what the right-hand side reads
    pub rc: rhs::RhsCoeffs,
}

/// Products of parameters used on every right-hand-side call.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Consts {
    pub inv_m1: f64,
    pub inv_mp: f64,
    pub inv_m2: f64,
    pub inv_mg: f64,
    pub two_z1: f64,
    pub two_z2: f64,
    pub two_zp: f64,
    pub two_zg: f64,
    /// r/Ω1 and r/Ω2: journal velocity per unit journal angle, in clearance units
    pub vel1: f64,
    pub vel2: f64,
    /// σ̄_b·Ω1, σ̄_b·Ω2
    pub film1: f64,
    pub film2: f64,
    /// gravity forces m̄·ḡ
    pub w1: f64,
    pub wp: f64,
    pub w2: f64,
    pub wg: f64,
    /// unbalance amplitudes m̄p·e_p·Ω1², m̄g·e_g·Ω2²
    pub unb_p: f64,
    pub unb_g: f64,
    /// e·Ω² (transmission-error excitation)
    pub te: f64,
}

impl Model {
    /// Derives everything from the parameters. Does not validate them: call
    /// [`Params::validate`] first where the values come from a user.
    pub fn new(p: &Params) -> Self {
        let d = Derived::new(p);
        let fractal = Fractal::new(&backlash::FractalInputs::of(p));
        let c = Consts {
            inv_m1: 1.0 / d.m1_bar,
            inv_mp: 1.0 / d.mp_bar,
            inv_m2: 1.0 / d.m2_bar,
            inv_mg: 1.0 / d.mg_bar,
            two_z1: 2.0 * p.zeta_1,
            two_z2: 2.0 * p.zeta_2,
            two_zp: 2.0 * p.zeta_p,
            two_zg: 2.0 * p.zeta_g,
            vel1: d.clearance_ratio / d.omega1,
            vel2: d.clearance_ratio / d.omega2,
            film1: d.sigma_b_bar * d.omega1,
            film2: d.sigma_b_bar * d.omega2,
            w1: d.m1_bar * p.g_bar,
            wp: d.mp_bar * p.g_bar,
            w2: d.m2_bar * p.g_bar,
            wg: d.mg_bar * p.g_bar,
            unb_p: d.mp_bar * p.e_p * d.omega1 * d.omega1,
            unb_g: d.mg_bar * p.e_g * d.omega2 * d.omega2,
            te: p.e * p.Omega * p.Omega,
        };
        let rc = rhs::RhsCoeffs::of(p, &d, &c);
        Model { p: p.clone(), d, fractal, c, rc }
    }

    /// Initial state of section 6 [choice]: Xh = b̄0 + F_m, everything else 0.
    pub fn initial_state(&self) -> State {
        initial_state(&self.p)
    }

    /// Largest journal eccentricity² (clearance units) of a state (section 10).
    #[inline(always)]
    pub fn ecc2(&self, s: &State) -> f64 {
        bearing::eccentricity2(self.d.clearance_ratio, s)
    }
}
