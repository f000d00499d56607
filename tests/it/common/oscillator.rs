//! The forced oscillators of the oracle tests live in the library
//! (`gearsweep::integrate::oracles`), beside the other oracle systems the benchmarks
//! share.

pub use gearsweep::integrate::oracles::{Oscillator, HARDENING};
