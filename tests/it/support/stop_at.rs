//! A run observer that stops a run part way, as Ctrl-C would.

use evasion::experiment::progress::{Progress, RunObserver};
use std::sync::atomic::{AtomicBool, Ordering};

/// Raises the stop flag once the run has passed `at` env steps, as Ctrl-C would.
pub struct StopAt<'a> {
    pub flag: &'a AtomicBool,
    pub at: u64,
}

impl RunObserver for StopAt<'_> {
    fn progress(&mut self, p: &Progress) {
        if p.env_steps >= self.at {
            self.flag.store(true, Ordering::Relaxed);
        }
    }
}
