//! `evasion info`: what a policy file, a checkpoint or a run folder holds, as text a person
//! reads: the learner, the scenario it learned, its network, its settings, where it came from,
//! and the evaluations recorded beside it (a shipped policy's `.json` sidecar, a run's
//! `eval.json`). Python's `Policy.__repr__` is the same text.

use super::eval::EvalSummary;
use super::player::{PlayError, PlayerSource};
use super::run::{Checkpoint, RunConfig, CHECKPOINT_FILE, CONFIG_FILE, POLICY_FILE};
use super::selection::VALIDATION_FILE;
use super::ExperimentError;
use crate::agents::policy::{LearnerKind, PolicyFile};
use crate::persist::formats::{CHECKPOINT_V1, POLICY_V1};
use crate::scenario::Scenario;
use std::fmt::Write;
use std::path::Path;

/// Why a file cannot be described.
#[derive(Debug, thiserror::Error)]
pub enum InfoError {
    #[error("{0} is neither a policy file, a checkpoint nor a run folder")]
    Unknown(String),
    #[error(transparent)]
    Play(#[from] PlayError),
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
}

/// What `arg` holds: a policy file or a shipped policy's name, a checkpoint, or a run folder.
pub fn describe(arg: &str) -> Result<String, InfoError> {
    let path = Path::new(arg);
    if path.is_dir() {
        if !path.join(CONFIG_FILE).is_file() {
            return Err(InfoError::Unknown(arg.to_string()));
        }
        return Ok(describe_run(path)?);
    }
    if path.is_file() && starts_with(path, CHECKPOINT_V1.magic) {
        return Ok(describe_checkpoint(path)?);
    }
    if path.is_file() && !starts_with(path, POLICY_V1.magic) {
        return Err(InfoError::Unknown(arg.to_string()));
    }
    let path = match PlayerSource::resolve(arg)? {
        PlayerSource::Policy(p) => p,
        PlayerSource::Baseline(_) => return Err(InfoError::Unknown(arg.to_string())),
    };
    let file = PolicyFile::load(&path).map_err(ExperimentError::from)?;
    Ok(describe_policy(&file, &path))
}

fn starts_with(path: &Path, magic: &[u8; 8]) -> bool {
    use std::io::Read;
    let mut head = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok_and(|()| &head == magic)
}

/// A policy file read from `path`, and the evaluations recorded beside it.
pub fn describe_policy(file: &PolicyFile, path: &Path) -> String {
    let f = &file.facts;
    let mut t = format!(
        "{}: a {} policy (policy format {})\n",
        path.display(),
        file.learner.as_str(),
        POLICY_V1.version
    );
    let game = Scenario::load_named(&f.scenario)
        .map(|s| {
            format!(
                " ({} regime, {} {} pursuers, {})",
                s.regime.as_str(),
                s.pursuers,
                s.strategy.as_str(),
                s.physics.dynamics.as_str()
            )
        })
        .unwrap_or_default();
    let _ = writeln!(t, "  scenario     {}{game}", f.scenario);
    let _ = writeln!(
        t,
        "  observation  {} layout, {} values{}{}; {} actions in the {} frame",
        f.observation_layout.as_str(),
        f.observation_size,
        if f.time_aware { ", time-aware" } else { "" },
        if f.start_margin() {
            ", start margins"
        } else {
            ""
        },
        f.action_count,
        format!("{:?}", f.action_frame).to_lowercase()
    );
    // The settings as a table, read once (a policy file's settings were checked when it loaded).
    let settings: Option<toml::Table> = toml::from_str(&file.settings).ok();
    if let Some(network) = settings.as_ref().and_then(|t| network(t, file.learner)) {
        let _ = writeln!(t, "  network      {network}");
    }
    let p = &file.provenance;
    // A distilled network's count is of the states it learned from (`learn::distill`), which it
    // labelled rather than stepped through.
    let distilled = settings.as_ref().is_some_and(|t| t.contains_key("distill"));
    let count = if distilled {
        "labelled states"
    } else {
        "env steps"
    };
    let _ = writeln!(
        t,
        "  trained      {} {count} from seed {} (evasion {})",
        p.env_steps, p.seed, p.code_version
    );
    if !p.command.is_empty() {
        let _ = writeln!(t, "  command      {}", p.command);
    }
    t += "  settings\n";
    for line in file.settings.lines().filter(|l| !l.trim().is_empty()) {
        let _ = writeln!(t, "    {}", single_precision(line));
    }
    for (source, summary) in recorded_evaluations(path) {
        let _ = writeln!(t, "  evaluation   {} ({source})", eval_line(&summary));
    }
    t
}

/// A settings line `key = value` whose value is a single-precision setting widened to a double
/// (`discount = 0.9900000095367432`, as TOML writes an f32) with the value as it was set
/// (`discount = 0.99`); every other line as it is.
fn single_precision(line: &str) -> String {
    let Some((key, value)) = line.split_once(" = ") else {
        return line.to_string();
    };
    match value.parse::<f64>() {
        Ok(v) if value.contains('.') && v.is_finite() && f64::from(v as f32) == v => {
            format!("{key} = {:?}", v as f32)
        }
        _ => line.to_string(),
    }
}

/// The hidden layers of a network learner's settings, with its LayerNorm and quantile head if it
/// has them; `None` for the Q-table.
fn network(settings: &toml::Table, learner: LearnerKind) -> Option<String> {
    let hidden = settings.get("hidden")?.as_array()?;
    let widths: Vec<String> = hidden.iter().map(|w| w.to_string()).collect();
    // PQN's network always normalises its layers; the DQN's with `layer_norm` (docs/learners.md).
    let layer_norm = learner == LearnerKind::Pqn
        || settings.get("layer_norm").and_then(|v| v.as_bool()) == Some(true);
    let quantiles = settings
        .get("quantile")
        .and_then(|q| q.get("count"))
        .and_then(|n| n.as_integer());
    Some(format!(
        "MLP, hidden layers {}{}{}",
        widths.join("-"),
        if layer_norm { ", LayerNorm" } else { "" },
        quantiles.map_or(String::new(), |n| format!(", {n} quantiles an action"))
    ))
}

fn eval_line(s: &EvalSummary) -> String {
    format!(
        "success {:.3} [{:.3}, {:.3}] on {} held-out episodes of {} (seed base {})",
        s.success_rate, s.wilson_low, s.wilson_high, s.episodes, s.scenario, s.seed_base
    )
}

/// Evaluations recorded beside a policy: its `.json` sidecar's `evaluation` (shipped policies),
/// and its run folder's `eval.json` (a run's `policy.bin`).
fn recorded_evaluations(path: &Path) -> Vec<(String, EvalSummary)> {
    let mut found = Vec::new();
    let sidecar = path.with_extension("json");
    if let Some(summary) = read_json(&sidecar).and_then(|v| summary_in(&v, "evaluation")) {
        found.push((sidecar.display().to_string(), summary));
    }
    if path.file_name().is_some_and(|n| n == POLICY_FILE) {
        let eval = path.with_file_name("eval.json");
        if let Some(summary) = read_json(&eval).and_then(|v| summary_in(&v, "summary")) {
            found.push((eval.display().to_string(), summary));
        }
    }
    found
}

fn read_json(path: &Path) -> Option<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

fn summary_in(v: &serde_json::Value, key: &str) -> Option<EvalSummary> {
    let summary: EvalSummary = serde_json::from_value(v.get(key)?.clone()).ok()?;
    summary.check().ok().map(|()| summary)
}

/// A run folder: its settings, how far it got, and what it left.
fn describe_run(dir: &Path) -> Result<String, ExperimentError> {
    let config = RunConfig::load(dir)?;
    let r = config.run();
    let s = config.scenario();
    let mut t = format!(
        "{}: a run folder of {} on {} from seed {} for {} env steps\n",
        dir.display(),
        config.label(),
        s.name,
        r.seed,
        r.steps
    );
    let _ = writeln!(t, "  command      {}", r.command);
    let state = if dir.join(POLICY_FILE).is_file() {
        format!(
            "finished; its policy is {}",
            dir.join(POLICY_FILE).display()
        )
    } else {
        match Checkpoint::load(dir)? {
            Some(c) => format!(
                "stopped at env step {} (checkpoint); `evasion train --resume {}` continues it",
                c.env_steps(),
                dir.display()
            ),
            None => format!(
                "not started; `evasion train --resume {}` starts it",
                dir.display()
            ),
        }
    };
    let _ = writeln!(t, "  state        {state}");
    let validations = std::fs::read_to_string(dir.join(VALIDATION_FILE))
        .map(|text| text.lines().count().saturating_sub(1))
        .unwrap_or(0);
    if validations > 0 {
        let _ = writeln!(
            t,
            "  validation   {validations} snapshot(s) validated ({VALIDATION_FILE})"
        );
    }
    if dir.join(POLICY_FILE).is_file() {
        let file = PolicyFile::load(&dir.join(POLICY_FILE))?;
        for line in describe_policy(&file, &dir.join(POLICY_FILE)).lines() {
            let _ = writeln!(t, "  {line}");
        }
    }
    Ok(t)
}

/// A checkpoint: how far its run got, and which command reads it.
fn describe_checkpoint(path: &Path) -> Result<String, ExperimentError> {
    let bytes = std::fs::read(path).map_err(|e| ExperimentError::io(path, e))?;
    let c = Checkpoint::from_bytes(&bytes, path)?;
    let dir = match path.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(d) => d.to_path_buf(),
        None => Path::new(".").to_path_buf(),
    };
    let mut t = format!(
        "{}: a training checkpoint at env step {} ({} environment(s), {} metrics rows)\n",
        path.display(),
        c.env_steps(),
        c.envs(),
        c.metrics_rows()
    );
    if path.file_name().is_some_and(|n| n == CHECKPOINT_FILE) && dir.join(CONFIG_FILE).is_file() {
        let _ = writeln!(
            t,
            "  read by      `evasion train --resume {}`",
            dir.display()
        );
        for line in describe_run(&dir)?.lines().skip(1) {
            t += line;
            t += "\n";
        }
    }
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::single_precision;

    #[test]
    fn single_precision_settings_read_as_they_were_set() {
        let widened = format!("discount = {}", f64::from(0.99f32));
        assert_eq!(widened, "discount = 0.9900000095367432");
        assert_eq!(single_precision(&widened), "discount = 0.99");
        let step = format!("learning_rate = {}", f64::from(0.0005f32));
        assert_eq!(single_precision(&step), "learning_rate = 0.0005");
        // A double that no f32 widens to, an integer, a list and a string stay as written.
        for line in [
            "alpha = 0.1",
            "envs = 128",
            "hidden = [256, 256]",
            "loss = \"huber\"",
            "grad_clip_norm = 10.0",
        ] {
            assert_eq!(single_precision(line), line);
        }
    }
}
