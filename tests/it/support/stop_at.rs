//! A run observer that stops a run part way, as Ctrl-C would.

use evasion::experiment::progress::{Progress, RunObserver};
use evasion::experiment::run::{self, RunConfig, RunOutcome};
use std::path::Path;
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

/// Creates the run `config` in `dir` and trains it until it is stopped past `at` env steps,
/// leaving the folder as an interrupted run.
pub fn interrupted_at(dir: &Path, config: &RunConfig, at: u64) {
    run::create_run(dir, config).unwrap();
    let flag = AtomicBool::new(false);
    let outcome = run::train(dir, &mut StopAt { flag: &flag, at }, &flag).unwrap();
    assert!(matches!(outcome, RunOutcome::Interrupted { .. }));
}
