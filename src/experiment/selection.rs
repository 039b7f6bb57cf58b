//! Snapshot selection: greedy play on validation episodes at fixed env steps during training, and
//! the best snapshot kept as the run's policy.
//!
//! A DQN's greedy policy swings from one moment of training to the next, so the last snapshot is a
//! noisy draw. With selection on, every `every` env steps (and at the budget) the learner plays
//! `episodes` validation episodes greedily; `validation.csv` records each check, `best.bin` holds
//! the best snapshot so far (success rate, then mean survival; ties keep the earlier), and at the
//! end `policy.bin` is that snapshot and `final.bin` the last one. Validation episodes come from a
//! seed stream of their own in the training half of the seed space ([`seeds::validation_episode_seed`]),
//! so they are never held-out episodes. The checks fall on fixed env steps and draw from no
//! training RNG, so a resumed run selects what an uninterrupted one would.

use super::{ExperimentError, ImpossibleValue};
use crate::agents::episode::play_episode;
use crate::agents::policy::{PolicyFile, Provenance, ScenarioFacts};
use crate::agents::{ActMode, Agent, Learner};
use crate::persist::atomic::write_atomic;
use crate::scenario::Scenario;
use crate::sim::seeds;
use crate::sim::Env;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub use crate::learn::train::selection::SelectionConfig;

/// One row per validation check.
pub const VALIDATION_FILE: &str = "validation.csv";
/// The best snapshot so far.
pub const BEST_FILE: &str = "best.bin";
/// The last snapshot, when selection chose another as `policy.bin`.
pub const FINAL_FILE: &str = "final.bin";

/// The checks of run folder `dir`'s `validation.csv`, each checked; the error names the file
/// and the row.
pub fn read_validation(dir: &Path) -> Result<Vec<ValidationRow>, ExperimentError> {
    let path = dir.join(VALIDATION_FILE);
    let bad = |message: String| ExperimentError::BadRunFile {
        path: path.display().to_string(),
        message,
    };
    let mut reader = csv::Reader::from_path(&path).map_err(|e| bad(e.to_string()))?;
    let mut rows = Vec::new();
    for (i, row) in reader.deserialize::<ValidationRow>().enumerate() {
        let row: ValidationRow = row.map_err(|e| bad(e.to_string()))?;
        row.check()
            .map_err(|e| bad(format!("row {}: {e}", i + 1)))?;
        rows.push(row);
    }
    Ok(rows)
}

/// One validation check.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ValidationRow {
    pub env_steps: u64,
    pub success_rate: f64,
    pub mean_survival_s: f64,
    /// This check set a new best.
    pub best: bool,
}

impl ValidationRow {
    /// Whether a row read back holds what a check can give; the error names the column.
    fn check(&self) -> Result<(), ImpossibleValue> {
        let bad = |key, message| ImpossibleValue { key, message };
        if !(0.0..=1.0).contains(&self.success_rate) {
            return Err(bad(
                "success_rate",
                format!("must be in [0, 1], got {}", self.success_rate),
            ));
        }
        if !(self.mean_survival_s.is_finite() && self.mean_survival_s >= 0.0) {
            return Err(bad(
                "mean_survival_s",
                format!("must be finite and >= 0, got {}", self.mean_survival_s),
            ));
        }
        Ok(())
    }
}

/// The selection state of a run.
pub struct Selection {
    config: SelectionConfig,
    run_seed: u64,
    env: Env,
    rows: Vec<ValidationRow>,
}

impl Selection {
    /// Selection for a run starting at `env_steps` (0, or a checkpoint's): checks recorded after
    /// that step are dropped, as the run will make them again.
    pub fn open(
        dir: &Path,
        config: SelectionConfig,
        scenario: &Scenario,
        run_seed: u64,
        env_steps: u64,
    ) -> Result<Selection, ExperimentError> {
        let mut rows = Vec::new();
        if env_steps > 0 && dir.join(VALIDATION_FILE).is_file() {
            rows = read_validation(dir)?;
            rows.retain(|row| row.env_steps <= env_steps);
        }
        let selection = Selection {
            config,
            run_seed,
            env: Env::new(scenario),
            rows,
        };
        if config.is_on() {
            selection.write_rows(dir)?;
        }
        Ok(selection)
    }

    /// Whether a check falls on this env step.
    pub fn due(&self, env_steps: u64) -> bool {
        self.config.is_on() && env_steps.is_multiple_of(self.config.every)
    }

    /// Whether the last check was at this env step.
    pub fn checked_at(&self, env_steps: u64) -> bool {
        self.rows.last().is_some_and(|r| r.env_steps == env_steps)
    }

    fn best(&self) -> Option<&ValidationRow> {
        self.rows.iter().rev().find(|r| r.best)
    }

    /// Plays the validation episodes greedily with `learner` and records the check; a new best
    /// writes the learner's policy (`facts`, `provenance`) as `best.bin`. Returns the row.
    pub fn check(
        &mut self,
        dir: &Path,
        learner: &mut dyn Learner,
        env_steps: u64,
        facts: ScenarioFacts,
        provenance: Provenance,
    ) -> Result<ValidationRow, ExperimentError> {
        // Greedy play changes no learner state, so the snapshot taken after it is the one played.
        let agent: &mut dyn Agent = &mut *learner;
        let (mut escaped, mut survival) = (0u64, 0.0);
        for i in 0..self.config.episodes {
            let seed = seeds::validation_episode_seed(self.run_seed, i);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let summary = play_episode(
                &mut self.env,
                agent,
                seed,
                ActMode::Greedy,
                &mut rng,
                |_, _| {},
            );
            escaped += u64::from(summary.outcome.is_success());
            survival += summary.survival_s;
        }
        let n = self.config.episodes as f64;
        let (success_rate, mean_survival_s) = (escaped as f64 / n, survival / n);
        let best = self
            .best()
            .is_none_or(|b| (success_rate, mean_survival_s) > (b.success_rate, b.mean_survival_s));
        if best {
            learner
                .policy(facts, provenance)
                .save(&dir.join(BEST_FILE))?;
        }
        let row = ValidationRow {
            env_steps,
            success_rate,
            mean_survival_s,
            best,
        };
        self.rows.push(row);
        self.write_rows(dir)?;
        Ok(row)
    }

    /// The policy of the run: the best snapshot (the final one then kept as `final.bin`), or
    /// `last` when selection is off.
    pub fn choose(&self, dir: &Path, last: PolicyFile) -> Result<PolicyFile, ExperimentError> {
        if !self.config.is_on() || self.best().is_none() {
            return Ok(last);
        }
        last.save(&dir.join(FINAL_FILE))?;
        Ok(PolicyFile::load(&dir.join(BEST_FILE))?)
    }

    /// The selected check, for the log.
    pub fn selected(&self) -> Option<ValidationRow> {
        self.best().copied()
    }

    fn write_rows(&self, dir: &Path) -> Result<(), ExperimentError> {
        write_rows(dir, &self.rows)
    }

    /// Removes the check recorded at `env_steps` if it is the last one and set no new best
    /// (`best.bin` is then still the best before it), or is the only one (`best.bin`, its
    /// snapshot, goes with it): the check a finished run makes at its budget, undone when the
    /// run is extended past it. Returns whether the last check is at `env_steps` and stays,
    /// because it set a new best whose `best.bin` replaced an earlier best's.
    pub fn drop_last_check_at(dir: &Path, env_steps: u64) -> Result<bool, ExperimentError> {
        let path = dir.join(VALIDATION_FILE);
        if !path.is_file() {
            return Ok(false);
        }
        let bad = |message: String| ExperimentError::BadRunFile {
            path: path.display().to_string(),
            message,
        };
        let mut reader = csv::Reader::from_path(&path).map_err(|e| bad(e.to_string()))?;
        let mut rows = reader
            .deserialize::<ValidationRow>()
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| bad(e.to_string()))?;
        match rows.last() {
            Some(last) if last.env_steps == env_steps && rows.len() == 1 => {
                rows.pop();
                write_rows(dir, &rows)?;
                let best = dir.join(BEST_FILE);
                match std::fs::remove_file(&best) {
                    Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                        Err(ExperimentError::io(&best, e))
                    }
                    _ => Ok(false),
                }
            }
            Some(last) if last.env_steps == env_steps && last.best => Ok(true),
            Some(last) if last.env_steps == env_steps => {
                rows.pop();
                write_rows(dir, &rows)?;
                Ok(false)
            }
            _ => Ok(false),
        }
    }
}

/// Writes `validation.csv` (its header alone without rows), atomically.
fn write_rows(dir: &Path, rows: &[ValidationRow]) -> Result<(), ExperimentError> {
    let path = dir.join(VALIDATION_FILE);
    let mut w = csv::Writer::from_writer(Vec::new());
    if rows.is_empty() {
        w.write_record(["env_steps", "success_rate", "mean_survival_s", "best"])
            .map_err(|e| ExperimentError::io(&path, std::io::Error::other(e)))?;
    }
    for r in rows {
        w.serialize(r)
            .map_err(|e| ExperimentError::io(&path, std::io::Error::other(e)))?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| ExperimentError::io(&path, std::io::Error::other(e.to_string())))?;
    write_atomic(&path, &bytes).map_err(|e| ExperimentError::io(&path, e))
}
