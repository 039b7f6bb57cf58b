//! The labels file (`evasion distill --labels FILE`, `docs/formats.md`): every labelled state of a
//! distillation so far, iteration by iteration, with everything the labels depend on.
//!
//! Labelling is the expensive part, so the file is written again (atomically) after each
//! iteration's labels: a run stopped at any point loses at most the iteration in progress, and
//! the same command continues it. A file's iterations are replayed rather than labelled again;
//! the network trains on them in the same order as it did, so a continued run ends in the same
//! bytes as an unbroken one, and a network of another width can be trained on exactly the data
//! another student's DAgger rounds gathered.

use super::fit::Dataset;
use super::{DistillConfig, Expert};
use crate::agents::planner::PlannerConfig;
use crate::persist::atomic::write_atomic;
use crate::persist::codec::{self, FrameError};
use crate::persist::formats::LABELS_V1;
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
}

/// One finished iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub(super) struct IterationRecord {
    /// Labelled states at its end (all iterations so far).
    pub states: u64,
    /// Episodes of it that escaped.
    pub escaped: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct LabelsFile {
    pub source: LabelSource,
    pub student: LabellingStudent,
    pub iterations: Vec<IterationRecord>,
    pub data: Dataset,
}

impl LabelSource {
    pub fn of(scenario: &Scenario, config: &DistillConfig, seed: u64) -> LabelSource {
        LabelSource {
            scenario: scenario.to_toml(),
            seed,
            expert: config.expert,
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
        }
    }
}

impl LabelsFile {
    pub fn to_bytes(&self) -> Vec<u8> {
        let body = bincode::serialize(self).expect("a labels file always serializes");
        codec::encode(LABELS_V1.magic, LABELS_V1.version, &body)
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<LabelsFile, String> {
        let (_, body) = codec::decode(
            bytes,
            LABELS_V1.magic,
            LABELS_V1.version..=LABELS_V1.version,
        )
        .map_err(|e| match e {
            FrameError::BadMagic => "not an evasion labels file".to_string(),
            FrameError::ShortHeader { found } => {
                format!("truncated header ({found} bytes)")
            }
            FrameError::Version { found } => format!(
                "labels format version {found}; this build reads version {}",
                LABELS_V1.version
            ),
            FrameError::Truncated { expected, found } => {
                format!("truncated: {found} of {expected} body bytes")
            }
            FrameError::Checksum => "corrupted (checksum mismatch)".to_string(),
        })?;
        let file: LabelsFile =
            bincode::deserialize(body).map_err(|e| format!("unreadable body: {e}"))?;
        file.data.check().map_err(|e| e.to_string())?;
        let mut last = 0;
        for it in &file.iterations {
            if it.states < last || it.states > file.data.len() as u64 {
                return Err(format!(
                    "iteration ends at state {} outside {last}..={}",
                    it.states,
                    file.data.len()
                ));
            }
            last = it.states;
        }
        if last != file.data.len() as u64 {
            return Err(format!(
                "{} states recorded, the iterations end at {last}",
                file.data.len()
            ));
        }
        Ok(file)
    }

    /// Reads `path`, if it exists, for a distillation asking `source` and `student` for
    /// `iterations` iterations; the error names the file and what does not match.
    pub fn open(
        path: &Path,
        source: &LabelSource,
        student: &LabellingStudent,
        iterations: usize,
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
        if file.data.dim != dim {
            return Err(format!(
                "labels {}: observations of {} values, the scenario's have {dim}",
                path.display(),
                file.data.dim
            ));
        }
        // More iterations than recorded means playing the recorded student's next rounds.
        if iterations > file.iterations.len() && file.student != *student {
            return Err(format!(
                "labels {}: its {} iterations followed a student {:?} (epochs {}, batch {}, step size {}); \
                 to label more iterations ask for that student, or ask for at most {} iterations",
                path.display(),
                file.iterations.len(),
                file.student.hidden,
                file.student.epochs,
                file.student.batch_size,
                file.student.learning_rate,
                file.iterations.len()
            ));
        }
        Ok(Some(file))
    }

    /// Writes the file atomically: a stop mid-write leaves the previous one.
    pub fn save(&self, path: &Path) -> Result<(), String> {
        write_atomic(path, &self.to_bytes()).map_err(|e| format!("labels {}: {e}", path.display()))
    }
}
