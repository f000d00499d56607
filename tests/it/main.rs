//! The integration tests: one binary (STYLE.md point 15), a module per area, the
//! shared helpers once in `common`. Cargo compiles and links every `tests/*.rs` as a
//! binary of its own, which with the release profile's LTO was most of a test run's
//! time; here they are linked once. Run one area with a filter on its module:
//! `cargo test --release --test it -- verify::`.

mod common;

mod bad_input;
mod branches;
mod cli;
mod continuation;
mod convergence;
mod directions;
mod faults;
mod floquet;
mod front_door;
mod fuzz_spec;
mod golden;
mod hysteresis;
mod lanes;
mod lyapunov_gear;
mod oracles;
mod pipeline;
mod plot;
mod profiles;
mod refine;
mod regimes;
mod report;
mod schema;
mod shooting;
mod slurm;
mod sweep;
mod system_i;
mod tidy;
mod trust;
mod trust2;
mod verify;
