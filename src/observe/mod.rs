//! Observers: reductions fed by the stepper at every step (MODEL.md sections 9 and 11).
//! The stepper stores nothing; whatever is kept is kept by an observer.

use crate::model::State;

/// The start of a completed step: index in its period, start τ, start state and the
/// mesh and contact forces of RK4's first stage (section 9's binning point).
#[derive(Debug, Clone, Copy)]
pub struct StepStart<'a> {
    pub k: usize,
    pub tau: f64,
    /// τ of the step's end (= the next step's start, computed the same way)
    pub tau_end: f64,
    pub state: &'a State,
    pub mesh_force: f64,
    pub contact_force: f64,
}

/// Something fed after every completed step with its start and its end state.
pub trait StepObserver {
    fn step(&mut self, start: &StepStart, end: &State);
}

impl StepObserver for () {
    #[inline(always)]
    fn step(&mut self, _: &StepStart, _: &State) {}
}

impl<A: StepObserver + ?Sized> StepObserver for &mut A {
    #[inline(always)]
    fn step(&mut self, start: &StepStart, end: &State) {
        (**self).step(start, end);
    }
}

impl<A: StepObserver, B: StepObserver> StepObserver for (A, B) {
    #[inline(always)]
    fn step(&mut self, start: &StepStart, end: &State) {
        self.0.step(start, end);
        self.1.step(start, end);
    }
}

impl<A: StepObserver> StepObserver for Option<A> {
    #[inline(always)]
    fn step(&mut self, start: &StepStart, end: &State) {
        if let Some(a) = self {
            a.step(start, end);
        }
    }
}

pub mod bins;
pub mod lyapunov;
pub mod spectrum;
pub mod stats;
pub mod trajectory;
