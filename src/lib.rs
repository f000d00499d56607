//! gearsweep: parameter sweeps and bifurcation studies of a nonlinear gear-bearing
//! system (spur pair on journal bearings with time-varying mesh stiffness, fractal
//! backlash, tooth friction, flash temperature and wear). `../shared/MODEL.md` is the
//! specification; every function names the section it implements.

// Every public item of these rooms has a doc comment; `model`, `plot` and `report` are
// not documented item by item yet.
#[warn(missing_docs)]
pub mod integrate;
#[warn(missing_docs)]
pub mod job;
pub mod model;
#[warn(missing_docs)]
pub mod observe;
pub mod plot;
pub mod report;
#[warn(missing_docs)]
pub mod signals;
#[warn(missing_docs)]
pub mod spec;
#[warn(missing_docs)]
pub mod store;
#[warn(missing_docs)]
pub mod sweep;
#[warn(missing_docs)]
pub mod verify;
