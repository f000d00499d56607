//! Steppers and the tangent: the fixed-step RK4 of MODEL.md section 10 and the exact
//! Jacobian–vector product of section 11.

pub mod generic;
pub mod rk4;
pub mod tangent;

pub use rk4::{Status, Stepper, Stop};
