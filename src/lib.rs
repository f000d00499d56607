//! gearsweep: parameter sweeps and bifurcation studies of a nonlinear gear-bearing
//! system (spur pair on journal bearings with time-varying mesh stiffness, fractal
//! backlash, tooth friction, flash temperature and wear). `../shared/MODEL.md` is the
//! specification; every function names the section it implements.

pub mod integrate;
pub mod job;
pub mod model;
pub mod observe;
pub mod plot;
pub mod signals;
pub mod store;
pub mod sweep;
