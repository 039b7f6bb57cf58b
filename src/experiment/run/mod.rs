//! One training run: one learner, one scenario, one seed, a budget in env steps, in its own folder.
//!
//! A run folder holds
//! - `config.toml`: the resolved scenario, learner settings and run settings ([`RunConfig`]),
//!   everything `--resume` needs;
//! - `metrics.csv`: one row per finished episode ([`EpisodeRecord`]);
//! - `checkpoint.bin`: the trainer's counters and RNG plus the learner's own checkpoint, written
//!   every `checkpoint_every` env steps with [`write_atomic`], so a kill at any moment leaves the
//!   previous checkpoint whole;
//! - `policy.bin`: the final greedy policy, written last (its presence marks a finished run);
//! - `log.txt`: start, resume, interrupt and finish lines, and the reward-schedule switch.
//!
//! Rows and log lines are appended as they happen and flushed to disk before each checkpoint; the
//! checkpoint records how many of each it vouches for, and a resume cuts both files back to those
//! counts. So a resumed run ends with the same files, wall-time column aside, as an uninterrupted
//! one: checkpoints fall on fixed env steps and never touch an RNG.
//! A run's budget can be raised afterwards, finished or not ([`extend`]).

mod checkpoint;
mod config;
mod extend;
mod folder;
#[cfg(feature = "plots")]
pub mod plot;

use checkpoint::write_checkpoint;
pub use checkpoint::Checkpoint;
use config::read_policy_file;
pub use config::{init_digest, RunConfig, RunRequest, RunSettings};
pub use extend::{extend, Extension};
pub use folder::*;

use super::lock::RunLock;
use super::progress::{Progress, RunObserver};
use super::selection::Selection;
use super::ExperimentError;
use crate::agents::policy::{PolicyFile, Provenance, ScenarioFacts};
use crate::analysis::stats::RollingRate;
use crate::learn::demonstrations::Demonstrator;
use crate::learn::dqn::agent::decode_guide;
pub use crate::learn::presets::{agent_label, DiscretizerKind};
use crate::learn::presets::{LearnerConfig, LearnerError};
use crate::learn::registry::build_learner;
use crate::learn::train::{EpisodeRecord, Trainer, TrainerState};
use crate::learn::warm_start::{build_guided_dqn, build_warm_learner};
use crate::persist::atomic::write_atomic;
use serde::{Deserialize, Serialize};
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// The resolved settings of a run ([`RunConfig`]).
pub const CONFIG_FILE: &str = "config.toml";
/// One row per finished episode ([`EpisodeRecord`]).
pub const METRICS_FILE: &str = "metrics.csv";
/// The latest checkpoint.
pub const CHECKPOINT_FILE: &str = "checkpoint.bin";
/// The final policy ([`PolicyFile`]).
pub const POLICY_FILE: &str = "policy.bin";
/// Start, resume, interrupt, finish and the reward-schedule switch.
pub const LOG_FILE: &str = "log.txt";
/// Held (advisory lock) by the process training the run ([`RunLock`]).
pub use super::lock::LOCK_FILE;

/// Env steps between checkpoints unless `--checkpoint-every` says otherwise.
pub const DEFAULT_CHECKPOINT_EVERY: u64 = 20_000;

/// Episodes in the rolling training success rate shown while training and used for the
/// time-to-threshold measure of `compare`. Short, because small budgets have few episodes.
pub const ROLLING_WINDOW: usize = 20;

/// Env steps between two progress reports.
const PROGRESS_EVERY: u64 = 256;

/// How a call to [`train`] ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RunOutcome {
    /// The budget was reached and `policy.bin` written.
    Finished(RunSummary),
    /// Stopped on request; a checkpoint at `env_steps` was written.
    Interrupted { env_steps: u64 },
}

/// A finished run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    pub dir: PathBuf,
    pub env_steps: u64,
    pub episodes: u64,
    /// Training wall time over all sessions.
    pub wall_s: f64,
    /// The run was already finished before this call.
    pub already_finished: bool,
}

/// A run stopped inside its demonstrations (`[demonstrations]`) cannot go on: the teacher's
/// decision in progress and its episode's start are not checkpointed. Checked before any of the
/// run's files is touched.
fn refuse_inside_demonstrations(
    dir: &Path,
    learner: &LearnerConfig,
    checkpoint: &Checkpoint,
) -> Result<(), ExperimentError> {
    let demonstrated = learner.demonstrations.episodes;
    if checkpoint.trainer.episodes >= demonstrated {
        return Ok(());
    }
    Err(ExperimentError::BadRunFile {
        path: dir.join(CHECKPOINT_FILE).display().to_string(),
        message: format!(
            "stopped at episode {} of the {demonstrated} the teacher demonstrates, which do not resume; train the run afresh",
            checkpoint.trainer.episodes
        ),
    })
}

/// Trains the run in folder `dir` to its budget: from its last checkpoint if it has one, else from
/// the start. Stops early, writing a checkpoint, once `stop` is set.
pub fn train(
    dir: &Path,
    observer: &mut dyn RunObserver,
    stop: &AtomicBool,
) -> Result<RunOutcome, ExperimentError> {
    let config = RunConfig::load(dir)?;
    // Two processes appending to one run would interleave rows (see `lock.rs` for what the lock
    // relies on).
    let (_lock, stale_lock) = RunLock::acquire(dir)?;
    let checkpoint = Checkpoint::load(dir)?;
    if let Some(ck) = checkpoint.as_ref().filter(|c| c.complete) {
        if dir.join(POLICY_FILE).is_file() {
            return Ok(RunOutcome::Finished(RunSummary {
                dir: dir.to_path_buf(),
                env_steps: ck.trainer.env_steps,
                episodes: ck.trainer.episodes,
                wall_s: ck.wall_s,
                already_finished: true,
            }));
        }
    }
    let scenario = &config.scenario;
    // Building counts as training time: fitting a k-means codebook is part of that learner's cost.
    let session = Instant::now();
    // A warm start matters only to a run that starts now: a checkpoint holds the network.
    let warm = match (&config.run.init, &checkpoint) {
        (Some(init), None) => Some((
            read_policy_file("warm start", init, config.run.init_digest.as_deref())?,
            init.as_str(),
        )),
        _ => None,
    };
    // The guide is needed for the whole run, so it is read on every start and resume.
    let guide = match &config.run.guide {
        Some(path) => {
            let file = read_policy_file("guide", path, config.run.guide_digest.as_deref())?;
            Some((
                decode_guide(&file, scenario, path).map_err(LearnerError::from)?,
                path,
            ))
        }
        None => None,
    };
    let mut learner = match (guide, &warm) {
        (Some((guide, origin)), warm) => {
            let start = warm.as_ref().map(|(file, from)| (file, *from));
            build_guided_dqn(
                &config.learner,
                scenario,
                config.run.seed,
                start,
                guide,
                origin,
            )?
        }
        (None, Some((file, init))) => {
            build_warm_learner(config.run.agent, &config.learner, scenario, file, init)?
        }
        (None, None) => {
            build_learner(config.run.agent, &config.learner, scenario, config.run.seed)?
        }
    };
    let demonstrator = Demonstrator::new(
        scenario,
        &config.learner.demonstrations,
        learner.decision_interval(),
    );
    if demonstrator.is_some() {
        if learner.envs() > 1 {
            return Err(ExperimentError::Invalid {
                key: "demonstrations.episodes",
                message: format!(
                    "needs a learner of one environment, these settings collect from {}",
                    learner.envs()
                ),
            });
        }
        if let Some(ck) = &checkpoint {
            refuse_inside_demonstrations(dir, &config.learner, ck)?;
        }
    }
    let checkpoint_every = config
        .run
        .checkpoint_every
        .saturating_mul(learner.envs() as u64);
    let mut recent = RollingRate::new(ROLLING_WINDOW);
    let (mut trainer, mut files, wall_offset, complete) = match checkpoint {
        Some(ck) => {
            Trainer::check_state(scenario, &ck.trainer, learner.envs())
                .and_then(|()| match &ck.round {
                    Some(round) => Trainer::check_round(scenario, &ck.trainer, round),
                    None => Ok(()),
                })
                .map_err(|message| ExperimentError::BadRunFile {
                    path: dir.join(CHECKPOINT_FILE).display().to_string(),
                    message,
                })?;
            learner
                .restore(&ck.learner)
                .map_err(|e| ExperimentError::BadRunFile {
                    path: dir.join(CHECKPOINT_FILE).display().to_string(),
                    message: format!("learner checkpoint: {e}"),
                })?;
            // Both files are checked before either is cut back to what the checkpoint vouches
            // for, so a damaged one is refused with nothing changed.
            let metrics_path = dir.join(METRICS_FILE);
            let (rows, metrics_len) = read_vouched_metrics(
                &metrics_path,
                ck.metrics_rows,
                ck.trainer.env_steps,
                ck.trainer.envs(),
            )?;
            let log_path = dir.join(LOG_FILE);
            let log = fs::read(&log_path).map_err(|e| ExperimentError::io(&log_path, e))?;
            let log_len = vouched_len(&log, ck.log_lines, false, &log_path)?;
            let metrics =
                fs::read(&metrics_path).map_err(|e| ExperimentError::io(&metrics_path, e))?;
            cut_to(&metrics_path, &metrics, metrics_len)?;
            cut_to(&log_path, &log, log_len)?;
            for row in rows.iter().filter(|r| r.is_complete()) {
                recent.push(row.is_success());
            }
            let mut files = RunFiles::open(dir, ck.metrics_rows, ck.log_lines)?;
            files.log(&format!(
                "resumed at env step {} (episode {})",
                ck.trainer.env_steps, ck.trainer.episodes
            ))?;
            let trainer = Trainer::resume(scenario, learner, ck.trainer, ck.round);
            (trainer, files, ck.wall_s, ck.complete)
        }
        None => {
            let metrics_path = dir.join(METRICS_FILE);
            write_atomic(&metrics_path, format!("{METRICS_HEADER}\n").as_bytes())
                .map_err(|e| ExperimentError::io(&metrics_path, e))?;
            let log_path = dir.join(LOG_FILE);
            write_atomic(&log_path, b"").map_err(|e| ExperimentError::io(&log_path, e))?;
            let mut files = RunFiles::open(dir, 0, 0)?;
            files.log(&format!(
                "started: {} (evasion {}), checkpoint every {} env steps",
                config.run.command,
                env!("CARGO_PKG_VERSION"),
                checkpoint_every
            ))?;
            let trainer = Trainer::new(scenario, learner, config.run.seed);
            (trainer, files, 0.0, false)
        }
    };
    if let Some(d) = demonstrator {
        let line = format!(
            "the first {} episodes are played by the planner's teacher ({} simulated steps per drive and decision)",
            d.episodes(),
            config.learner.demonstrations.budget
        );
        trainer
            .demonstrated_by(d)
            .expect("one environment, checked above");
        if trainer.state.env_steps == 0 {
            files.log(&line)?;
        }
    }
    if let Some(holder) = stale_lock {
        files.log(&format!(
            "took over the lock of {holder}, which was stopped without releasing it"
        ))?;
    }
    let wall = |session: &Instant| wall_offset + session.elapsed().as_secs_f64();
    let start_steps = trainer.state.env_steps;
    let mut selection = Selection::open(
        dir,
        config.learner.selection,
        scenario,
        config.run.seed,
        start_steps,
    )?;
    let provenance = |steps: u64| Provenance::new(&config.run.command, config.run.seed, steps);
    let budget = config.run.steps;
    let snapshot = |t: &Trainer, recent: &RollingRate| Progress {
        env_steps: t.state.env_steps,
        total_steps: budget,
        episodes: t.state.episodes,
        rolling_success: recent.rate(),
        session_steps: t.state.env_steps - start_steps,
        session_s: session.elapsed().as_secs_f64(),
    };
    observer.started(&snapshot(&trainer, &recent));

    if !complete {
        while trainer.state.env_steps < budget {
            if stop.load(Ordering::Relaxed) {
                let at = trainer.state.env_steps;
                files.log(&format!("interrupted at env step {at}; checkpoint written"))?;
                write_checkpoint(dir, &trainer, &mut files, wall(&session), false)?;
                observer.finished(&snapshot(&trainer, &recent));
                return Ok(RunOutcome::Interrupted { env_steps: at });
            }
            let event = trainer.step();
            if let Some(record) = event.episode_end {
                let row = stamped(record, wall(&session));
                recent.push(row.is_success());
                files.row(&row)?;
            }
            if let Some(switch) = event.phase_switch {
                let line = format!(
                    "reward schedule switched dense -> sparse after episode {} (env step {}): {}; completion rate {:.3}",
                    switch.episode, trainer.state.env_steps, switch.reason, switch.completion_rate
                );
                files.log(&line)?;
                observer.message(&line);
            }
            let steps = trainer.state.env_steps;
            if selection.due(steps) {
                validate(
                    dir,
                    &mut selection,
                    &mut trainer,
                    &mut files,
                    provenance(steps),
                )?;
            }
            if steps % checkpoint_every == 0 && steps < budget {
                write_checkpoint(dir, &trainer, &mut files, wall(&session), false)?;
            }
            if steps % PROGRESS_EVERY == 0 {
                observer.progress(&snapshot(&trainer, &recent));
            }
        }
        for record in trainer.truncate() {
            files.row(&stamped(record, wall(&session)))?;
        }
        if config.learner.selection.is_on() && !selection.checked_at(budget) {
            // The last snapshot is a candidate too.
            validate(
                dir,
                &mut selection,
                &mut trainer,
                &mut files,
                provenance(budget),
            )?;
        }
        write_checkpoint(dir, &trainer, &mut files, wall(&session), true)?;
    }

    let last = trainer
        .learner
        .policy(ScenarioFacts::of(scenario), provenance(budget));
    let policy = selection.choose(dir, last)?;
    if let Some(row) = selection.selected() {
        files.log(&format!(
            "selected the snapshot of env step {} (validation success {:.3}) as {POLICY_FILE}",
            row.env_steps, row.success_rate
        ))?;
    }
    let policy_path = dir.join(POLICY_FILE);
    policy.save(&policy_path)?;
    let wall_s = wall(&session);
    files.log(&format!(
        "finished: {} env steps, {} episodes, {wall_s:.1} s of training; wrote {POLICY_FILE}",
        trainer.state.env_steps, trainer.state.episodes
    ))?;
    files.sync()?;
    observer.finished(&snapshot(&trainer, &recent));
    Ok(RunOutcome::Finished(RunSummary {
        dir: dir.to_path_buf(),
        env_steps: trainer.state.env_steps,
        episodes: trainer.state.episodes,
        wall_s,
        already_finished: false,
    }))
}

/// One validation check of the learner as it is now, logged.
fn validate(
    dir: &Path,
    selection: &mut Selection,
    trainer: &mut Trainer,
    files: &mut RunFiles,
    provenance: Provenance,
) -> Result<(), ExperimentError> {
    let steps = trainer.state.env_steps;
    let facts = ScenarioFacts::of(trainer.scenario());
    let row = selection.check(dir, trainer.learner.as_mut(), steps, facts, provenance)?;
    files.log(&format!(
        "validation at env step {steps}: success {:.3}, mean survival {:.1} s{}",
        row.success_rate,
        row.mean_survival_s,
        if row.best { " (best so far)" } else { "" }
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::presets::{LearnerKind, Preset};

    fn request() -> RunRequest {
        RunRequest {
            scenario: "slow-3".into(),
            pursuers: None,
            agent: LearnerKind::Qtable,
            discretizer: None,
            preset: Preset::Tuned,
            config: None,
            seed: 3,
            steps: 1500,
            init: None,
            guide: None,
            checkpoint_every: 500,
        }
    }

    #[test]
    fn config_round_trips_through_toml() {
        let c = request().resolve().unwrap();
        assert_eq!(
            RunConfig::from_toml(&c.to_toml(), "config.toml").unwrap(),
            c
        );
    }

    #[test]
    fn metrics_header_matches_the_row_type() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(METRICS_FILE);
        let row = EpisodeRecord {
            episode: 0,
            env_steps: 10,
            episode_return: -1.5,
            length: 10,
            outcome: crate::learn::train::EpisodeEnd::Captured,
            epsilon: 0.5,
            td_loss: None,
            q_mean: Some(0.25),
            phase: crate::scenario::Phase::Dense,
            wall_s: 0.001,
        };
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(Vec::new());
        w.serialize(&row).unwrap();
        let body = String::from_utf8(w.into_inner().unwrap()).unwrap();
        fs::write(&p, format!("{METRICS_HEADER}\n{body}")).unwrap();
        assert_eq!(read_metrics(&p).unwrap(), vec![row]);
    }

    /// A metrics row no episode can have is refused naming the row, the column and the value.
    #[test]
    fn metrics_rows_with_impossible_values_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(METRICS_FILE);
        let row = |epsilon: f64, wall_s: f64| EpisodeRecord {
            episode: 0,
            env_steps: 10,
            episode_return: -1.5,
            length: 10,
            outcome: crate::learn::train::EpisodeEnd::Captured,
            epsilon,
            td_loss: None,
            q_mean: None,
            phase: crate::scenario::Phase::Dense,
            wall_s,
        };
        for (bad, expected) in [
            (row(1.5, 0.0), "row 1: epsilon must be in [0, 1], got 1.5"),
            (
                row(0.5, -1.0),
                "row 1: wall_s must be finite and >= 0, got -1",
            ),
        ] {
            let mut w = csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(Vec::new());
            w.serialize(&bad).unwrap();
            let body = String::from_utf8(w.into_inner().unwrap()).unwrap();
            fs::write(&p, format!("{METRICS_HEADER}\n{body}")).unwrap();
            let err = read_metrics(&p).unwrap_err().to_string();
            assert!(err.ends_with(expected), "{err}");
            let err = read_vouched_metrics(&p, 1, 10, 1).unwrap_err().to_string();
            assert!(err.ends_with(expected), "{err}");
        }
    }

    #[test]
    fn vouched_len_keeps_whole_lines_and_refuses_too_few() {
        let p = Path::new("m.csv");
        let text = b"h\na\nb\nc,par";
        assert_eq!(vouched_len(text, 2, true, p).unwrap(), 6);
        assert_eq!(vouched_len(text, 2, false, p).unwrap(), 4);
        assert!(vouched_len(text, 3, true, p).is_err());
    }

    #[test]
    fn checkpoint_refuses_corruption() {
        let dir = tempfile::tempdir().unwrap();
        let c = request().resolve().unwrap();
        write_config(dir.path(), &c).unwrap();
        train(
            dir.path(),
            &mut super::super::progress::Silent,
            &AtomicBool::new(false),
        )
        .unwrap();
        let path = dir.path().join(CHECKPOINT_FILE);
        let mut bytes = fs::read(&path).unwrap();
        assert!(Checkpoint::from_bytes(&bytes, &path).unwrap().complete);
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        assert!(Checkpoint::from_bytes(&bytes, &path)
            .unwrap_err()
            .to_string()
            .contains("checksum"));
        assert!(Checkpoint::from_bytes(&bytes[..40], &path)
            .unwrap_err()
            .to_string()
            .contains("truncated"));
    }
}
