//! SIGINT and SIGTERM as flags: a run, a merge or a plot registers them, checks them at
//! safe points, cleans up, and exits 130 / 143. Registered once per use; the default
//! action (immediate termination) is replaced while registered.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The two flags, set by the signal handlers.
#[derive(Clone)]
pub struct Signals {
    int: Arc<AtomicBool>,
    term: Arc<AtomicBool>,
}

impl Signals {
    /// Registers both handlers.
    pub fn register() -> Self {
        let s = Signals { int: Arc::new(AtomicBool::new(false)), term: Arc::new(AtomicBool::new(false)) };
        let _ = signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&s.int));
        let _ = signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&s.term));
        s
    }

    /// The signal that arrived (2 or 15; SIGINT first), if any.
    pub fn raised(&self) -> Option<i32> {
        if self.int.load(Ordering::Relaxed) {
            Some(2)
        } else if self.term.load(Ordering::Relaxed) {
            Some(15)
        } else {
            None
        }
    }

    /// Acts as if SIGINT arrived (the test hook of the executor).
    pub fn raise_int(&self) {
        self.int.store(true, Ordering::Relaxed);
    }
}
