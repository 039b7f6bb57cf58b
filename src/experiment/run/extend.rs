//! `evasion train --resume DIR --steps N`: a run's budget raised to N, so that the resume goes
//! on to N.
//!
//! A run not finished only needs its budget rewritten: the budget is read by nothing but the
//! loop's end. A finished run's checkpoint is the state at its budget after the episodes in
//! progress were closed as `truncated` (the learner never sees that cut: it changes the episode
//! count and adds one row per environment). Extending it takes those rows back (the checkpoint
//! then vouches for the rows before them, and the resume cuts them off) and undoes the
//! validation check made at the budget when no check was due there and it set no new best or
//! was the run's only check (its `best.bin` goes with it). The
//! state is then the one a run asked for N from the start has at that env step, and the resume
//! continues it to the same bytes. One thing cannot be undone: a check at the budget that beat
//! an earlier one replaced that one's `best.bin`; it stays, and [`Extension::note`] says so.

use super::*;
use crate::learn::train::EpisodeEnd;

/// What [`extend`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct Extension {
    /// The budget before.
    pub from: u64,
    /// The budget now.
    pub to: u64,
    /// The run was finished at `from` and is continued from its finished checkpoint.
    pub was_finished: bool,
    /// How the extended run differs from a run asked for `to` steps from the start, if it does.
    pub note: Option<String>,
}

/// Raises the budget of the run in `dir` to `steps` env steps (its `config.toml`, the recorded
/// command and, for a finished run, its checkpoint); [`train`] then continues it. Refuses a
/// budget below the run's.
pub fn extend(dir: &Path, steps: u64) -> Result<Extension, ExperimentError> {
    let config = RunConfig::load(dir)?;
    let from = config.run.steps;
    if steps < from {
        return Err(ExperimentError::Shorter {
            dir: dir.display().to_string(),
            asked: steps,
            budget: from,
        });
    }
    let mut extension = Extension {
        from,
        to: steps,
        was_finished: false,
        note: None,
    };
    if steps == from {
        return Ok(extension);
    }
    let (_lock, _stale) = RunLock::acquire(dir)?;
    let command =
        extended_command(&config.run, steps).ok_or_else(|| ExperimentError::BadRunFile {
            path: dir.join(CONFIG_FILE).display().to_string(),
            message: format!(
                "its recorded command does not hold `--steps {from}` once: {}",
                config.run.command
            ),
        })?;
    if let Some(mut ck) = Checkpoint::load(dir)? {
        // The checkpoint is rewritten before the config: stopped in between, the run resumes
        // to its old budget (and finishes it again, with the same rows).
        let was_finished = ck.complete;
        if was_finished {
            untruncate(dir, &mut ck)?;
        }
        refuse_inside_demonstrations(dir, &config.learner, &ck)?;
        if was_finished {
            extension.was_finished = true;
            if config.learner.selection.is_on()
                && !from.is_multiple_of(config.learner.selection.every)
                && Selection::drop_last_check_at(dir, from)?
            {
                extension.note = Some(format!(
                    "the validation check at env step {from} (made because the run ended there) set a new best and stays a candidate, which a run asked for {steps} steps from the start does not have; its {POLICY_FILE} may differ"
                ));
            }
        }
        let mut line = format!("extended from {from} to {steps} env steps");
        if let Some(note) = &extension.note {
            line.push_str(&format!("; {note}"));
        }
        ck.log_lines = log_vouched(dir, ck.log_lines, ck.metrics_rows, &line)?;
        let path = dir.join(CHECKPOINT_FILE);
        write_atomic(&path, &ck.to_bytes()).map_err(|e| ExperimentError::io(&path, e))?;
    }
    let extended = RunConfig {
        run: RunSettings {
            steps,
            command,
            ..config.run.clone()
        },
        ..config
    };
    write_config(dir, &extended)?;
    Ok(extension)
}

/// The run's recorded command with `--steps` set to `steps`, if it holds its budget once.
fn extended_command(run: &RunSettings, steps: u64) -> Option<String> {
    let old = format!(" --seed {} --steps {}", run.seed, run.steps);
    (run.command.matches(&old).count() == 1).then(|| {
        run.command
            .replacen(&old, &format!(" --seed {} --steps {steps}", run.seed), 1)
    })
}

/// Takes back the `truncated` rows a finished checkpoint `ck` closed at the budget: one per
/// environment with an episode in progress, the last rows it vouches for. The episodes stay in
/// progress in the state, as they were before the cut.
fn untruncate(dir: &Path, ck: &mut Checkpoint) -> Result<(), ExperimentError> {
    let path = dir.join(METRICS_FILE);
    let cut = ck
        .trainer
        .in_progress
        .iter()
        .filter(|e| e.episode_steps > 0)
        .count() as u64;
    let (rows, _) = read_vouched_metrics(
        &path,
        ck.metrics_rows,
        ck.trainer.env_steps,
        ck.trainer.envs(),
    )?;
    let tail = rows.len().saturating_sub(cut as usize);
    let truncated = rows.len() as u64 >= cut
        && ck.trainer.episodes >= cut
        && rows[tail..]
            .iter()
            .all(|r| r.outcome == EpisodeEnd::Truncated);
    if !truncated {
        return Err(ExperimentError::BadRunFile {
            path: path.display().to_string(),
            message: format!(
                "its last {cut} rows are not the `truncated` episodes of the finished checkpoint"
            ),
        });
    }
    ck.metrics_rows -= cut;
    ck.trainer.episodes -= cut;
    ck.complete = false;
    Ok(())
}

/// Cuts `log.txt` to the `lines` a checkpoint vouches for and appends `line`; returns the lines
/// it has now.
fn log_vouched(dir: &Path, lines: u64, rows: u64, line: &str) -> Result<u64, ExperimentError> {
    let path = dir.join(LOG_FILE);
    let log = fs::read(&path).map_err(|e| ExperimentError::io(&path, e))?;
    let len = vouched_len(&log, lines, false, &path)?;
    cut_to(&path, &log, len)?;
    let mut files = RunFiles::open(dir, rows, lines)?;
    files.log(line)?;
    files.sync()?;
    Ok(files.log_lines)
}
