//! The labels file (`evasion distill --labels FILE`, `docs/formats.md`): every labelled state of
//! the distillations of one source so far, student by student and iteration by iteration, with
//! everything the labels depend on.
//!
//! Labelling is the expensive part, so the file is written again (atomically) after each
//! iteration's labels: a run stopped at any point loses at most the iteration in progress, and
//! the same command continues it. A student's recorded iterations are replayed rather than
//! labelled again; the network trains on them in the same order as it did, so a continued run
//! ends in the same bytes as an unbroken one. Each student's DAgger rounds are its own visits
//! (Ross, Gordon and Bagnell 2011): a network of another width or loss shares only iteration 0,
//! the teacher's own episodes, which no student plays, and labels its own rounds after it.

use super::fit::Dataset;
use super::{DistillConfig, Expert, Loss};
use crate::agents::planner::{ActionSet, PlannerConfig};
use crate::persist::atomic::write_atomic;
use crate::persist::codec::{self, FrameError};
use crate::persist::formats::LABELS_V4;
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What the labels are a function of: a file whose source differs cannot be reused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct LabelSource {
    /// The scenario, as its resolved TOML.
    pub scenario: String,
    pub seed: u64,
    pub expert: Expert,
    /// What the labels choose among.
    pub actions: ActionSet,
    pub soft_temperature: f64,
    pub planner: PlannerConfig,
    /// Episodes per iteration.
    pub episodes: u64,
}

/// The student whose greedy play the DAgger rounds followed, and how it was trained between
/// them: a later iteration's states depend on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct LabellingStudent {
    pub hidden: Vec<usize>,
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f32,
    pub loss: Loss,
    /// The mixing schedule's decay (`DistillConfig::beta_decay`).
    pub beta_decay: f64,
}

/// One finished iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub(super) struct IterationRecord {
    /// Labelled states at its end (all iterations so far).
    pub states: u64,
    /// Episodes of it that escaped.
    pub escaped: u64,
}

/// One student's iterations: iteration 0 the teacher's own episodes, then the rounds it played.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct StudentRun {
    pub student: LabellingStudent,
    pub iterations: Vec<IterationRecord>,
    pub data: Dataset,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct LabelsFile {
    pub source: LabelSource,
    pub runs: Vec<StudentRun>,
}

impl LabelSource {
    pub fn of(scenario: &Scenario, config: &DistillConfig, seed: u64) -> LabelSource {
        LabelSource {
            scenario: scenario.to_toml(),
            seed,
            expert: config.expert,
            actions: config.actions,
            soft_temperature: config.soft_temperature,
            planner: config.planner.clone(),
            episodes: config.episodes,
        }
    }

    /// The first setting in which `self` (a file's) differs from `asked`, named.
    fn difference(&self, asked: &LabelSource) -> Option<&'static str> {
        [
            ("scenario", self.scenario != asked.scenario),
            ("seed", self.seed != asked.seed),
            ("expert", self.expert != asked.expert),
            ("action set", self.actions != asked.actions),
            (
                "soft temperature",
                self.soft_temperature != asked.soft_temperature,
            ),
            ("planner setting", self.planner != asked.planner),
            (
                "episode count per iteration",
                self.episodes != asked.episodes,
            ),
        ]
        .into_iter()
        .find_map(|(name, differs)| differs.then_some(name))
    }
}

impl LabellingStudent {
    pub fn of(config: &DistillConfig) -> LabellingStudent {
        LabellingStudent {
            hidden: config.hidden.clone(),
            epochs: config.epochs,
            batch_size: config.batch_size,
            learning_rate: config.learning_rate,
            loss: config.loss,
            beta_decay: config.beta_decay,
        }
    }
}

impl StudentRun {
    /// A student's run with nothing recorded yet.
    pub fn empty(student: LabellingStudent, dim: usize, actions: usize) -> StudentRun {
        StudentRun {
            student,
            iterations: Vec::new(),
            data: Dataset::new(dim, actions),
        }
    }

    /// Whether the iterations' ends rise to the number of states.
    fn check(&self) -> Result<(), String> {
        self.data.check().map_err(|e| e.to_string())?;
        let mut last = 0;
        for it in &self.iterations {
            if it.states < last || it.states > self.data.len() as u64 {
                return Err(format!(
                    "iteration ends at state {} outside {last}..={}",
                    it.states,
                    self.data.len()
                ));
            }
            last = it.states;
        }
        if last != self.data.len() as u64 {
            return Err(format!(
                "{} states recorded, the iterations end at {last}",
                self.data.len()
            ));
        }
        Ok(())
    }
}

impl LabelsFile {
    pub fn to_bytes(&self) -> Vec<u8> {
        let body = bincode::serialize(self).expect("a labels file always serializes");
        codec::encode(LABELS_V4.magic, LABELS_V4.version, &body)
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<LabelsFile, String> {
        let (_, body) = codec::decode(
            bytes,
            LABELS_V4.magic,
            LABELS_V4.version..=LABELS_V4.version,
        )
        .map_err(|e| match e {
            FrameError::BadMagic => "not an evasion labels file".to_string(),
            FrameError::ShortHeader { found } => {
                format!("truncated header ({found} bytes)")
            }
            FrameError::Version { found } => format!(
                "labels format version {found}; this build reads version {}",
                LABELS_V4.version
            ),
            FrameError::Truncated { expected, found } => {
                format!("truncated: {found} of {expected} body bytes")
            }
            FrameError::Checksum => "corrupted (checksum mismatch)".to_string(),
        })?;
        let file: LabelsFile =
            bincode::deserialize(body).map_err(|e| format!("unreadable body: {e}"))?;
        for run in &file.runs {
            run.check()?;
        }
        Ok(file)
    }

    /// Reads `path`, if it exists, for a distillation asking `source` on observations of `dim`
    /// values; the error names the file and what does not match.
    pub fn open(
        path: &Path,
        source: &LabelSource,
        dim: usize,
    ) -> Result<Option<LabelsFile>, String> {
        let bytes = match std::fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(format!("labels {}: {e}", path.display())),
        };
        let file = LabelsFile::from_bytes(&bytes)
            .map_err(|e| format!("labels {}: {e}", path.display()))?;
        if let Some(name) = file.source.difference(source) {
            return Err(format!(
                "labels {}: recorded with another {name} than this run asks for; use another file",
                path.display()
            ));
        }
        if let Some(run) = file.runs.iter().find(|r| r.data.dim != dim) {
            return Err(format!(
                "labels {}: observations of {} values, the scenario's have {dim}",
                path.display(),
                run.data.dim
            ));
        }
        Ok(Some(file))
    }

    /// `student`'s run: the one recorded, or a new one that starts from iteration 0 of another
    /// (the teacher's own episodes, the same for every student), or an empty one.
    pub fn run_for(&self, student: &LabellingStudent, dim: usize, actions: usize) -> StudentRun {
        if let Some(own) = self.runs.iter().find(|r| r.student == *student) {
            return own.clone();
        }
        let mut run = StudentRun::empty(student.clone(), dim, actions);
        if let Some(other) = self.runs.iter().find(|r| !r.iterations.is_empty()) {
            let first = other.iterations[0];
            run.data = other.data.prefix(first.states as usize);
            run.iterations.push(first);
        }
        run
    }

    /// Records `run` in place of the same student's.
    pub fn put(&mut self, run: &StudentRun) {
        match self.runs.iter_mut().find(|r| r.student == run.student) {
            Some(own) => *own = run.clone(),
            None => self.runs.push(run.clone()),
        }
    }

    /// Writes the file atomically: a stop mid-write leaves the previous one.
    pub fn save(&self, path: &Path) -> Result<(), String> {
        write_atomic(path, &self.to_bytes()).map_err(|e| format!("labels {}: {e}", path.display()))
    }
}
