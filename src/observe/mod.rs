//! Observers: the reductions and analyses fed by the RK4 driver (MODEL.md sections 9 and
//! 11). The driver stores nothing; whatever is kept is kept by an observer. An observer
//! sees the start and end of every completed step and the end of every period, with
//! borrowed access to the tangent vectors, and may ask the run to stop at a period end.
//! The trait itself is the driver's (`integrate::observer`), re-exported here.

pub use crate::integrate::observer::{Observer, PeriodEnd, StepStart};

pub mod bins;
pub mod eccentricity;
pub mod lyapunov;
pub mod poincare;
pub mod regime;
pub mod spectrum;
pub mod stats;
pub mod step_guard;
pub mod trajectory;
pub mod transitions;
