//! Trained policies on disk: one self-checking file per policy.
//!
//! Layout: the magic `EVASIONP`, the format version (u32 LE), the body length (u64 LE), an FNV-1a
//! 64-bit checksum of the body (u64 LE), then the body: the bincode encoding of [`PolicyFile`]. The
//! header says which learner wrote it, its settings, and the scenario facts it depends on; the
//! payload is the learner's own parameters (Q-table or network weights), bincode-encoded by it.
//! Loading checks, in order: magic, version (a newer one is refused), length (truncation), checksum
//! (corruption), decoding, and then [`ScenarioFacts`] against the scenario it is used on.

use crate::persist::atomic::write_atomic;
use crate::persist::codec::{self, FrameError};
use crate::scenario::{
    observation_length, ActionFrame, ObservationLayout, Scenario, ScenarioError,
};
use crate::sim::Action;
use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::persist::formats::POLICY_V1;

const MAGIC: &[u8; 8] = POLICY_V1.magic;
/// The format this build writes and the newest it reads.
pub const FORMAT_VERSION: u32 = POLICY_V1.version;

/// Why a policy could not be used. One line each, naming the problem.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error("cannot read policy {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot write policy {path}: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
    #[error("{0} is not an evasion policy file (bad magic bytes)")]
    NotAPolicy(String),
    #[error("{path} has policy format version {found}, newer than this build's {FORMAT_VERSION}; upgrade evasion")]
    NewerVersion { path: String, found: u32 },
    #[error("{path} is truncated: header promises {expected} body bytes, file holds {found}")]
    Truncated {
        path: String,
        expected: u64,
        found: u64,
    },
    #[error("{0} is corrupt (checksum mismatch)")]
    Corrupt(String),
    #[error("{path} could not be decoded: {message}")]
    Decode { path: String, message: String },
    #[error("policy {path} does not fit scenario `{scenario}`: {field} is {policy} in the policy but {expected} here")]
    Mismatch {
        path: String,
        scenario: String,
        field: &'static str,
        policy: String,
        expected: String,
    },
    #[error("policy {path} learned scenario `{trained}`, not `{here}`{differences}")]
    OtherScenario {
        path: String,
        trained: String,
        here: String,
        /// What differs between the two games, as ` (regime fast vs slow, ..)`, or empty.
        differences: String,
    },
    #[error("policy {path} was written by learner `{found}`, expected `{expected}`")]
    WrongLearner {
        path: String,
        found: String,
        expected: String,
    },
}

/// The two learners the project compares, as a policy file names its writer.
///
/// On disk (policy files, `config.toml`, `compare.json`) it is its name, `qtable` or `dqn`, as a
/// string (policy format v1, `docs/formats.md`), and an unknown name is refused instead of
/// guessed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum LearnerKind {
    /// Tabular Q-learning on a discretized state (eq. 13).
    Qtable,
    /// Deep Q-network with a target network (eq. 14).
    Dqn,
    /// PQN: Q(lambda) on many games at once, a LayerNorm network, no target network or replay.
    Pqn,
}

impl crate::persist::names::Named for LearnerKind {
    const ALL: &'static [Self] = &[LearnerKind::Qtable, LearnerKind::Dqn, LearnerKind::Pqn];
    fn as_str(self) -> &'static str {
        LearnerKind::as_str(self)
    }
}

impl LearnerKind {
    pub fn as_str(self) -> &'static str {
        match self {
            LearnerKind::Qtable => "qtable",
            LearnerKind::Dqn => "dqn",
            LearnerKind::Pqn => "pqn",
        }
    }
}

impl From<LearnerKind> for String {
    fn from(k: LearnerKind) -> String {
        k.as_str().to_string()
    }
}

impl TryFrom<String> for LearnerKind {
    type Error = String;
    fn try_from(name: String) -> Result<Self, String> {
        match name.as_str() {
            "qtable" => Ok(LearnerKind::Qtable),
            "dqn" => Ok(LearnerKind::Dqn),
            "pqn" => Ok(LearnerKind::Pqn),
            other => Err(format!(
                "unknown learner `{other}` (expected qtable, dqn or pqn)"
            )),
        }
    }
}

/// The facts about a scenario that a trained policy depends on.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ScenarioFacts {
    /// The name of the scenario it was trained on (`NAME@nN` with a pursuer count other than the
    /// scenario's own): [`PolicyFile::check_trained_on`] refuses another one unless asked.
    pub scenario: String,
    pub observation_layout: ObservationLayout,
    pub time_aware: bool,
    pub observation_size: usize,
    pub pursuers: usize,
    pub action_count: usize,
    pub action_frame: ActionFrame,
}

impl ScenarioFacts {
    pub fn of(s: &Scenario) -> Self {
        ScenarioFacts {
            scenario: s.name.clone(),
            observation_layout: s.observation.layout,
            time_aware: s.observation.time_aware,
            observation_size: s.observation_size(),
            pursuers: s.pursuers,
            action_count: Action::COUNT,
            action_frame: s.physics.action_frame,
        }
    }

    /// Whether the observation holds each pursuer's start margin (`observation.start_margin`),
    /// which the facts record as the entries it adds.
    pub fn start_margin(&self) -> bool {
        let with = observation_length(
            self.observation_layout,
            self.time_aware,
            true,
            self.pursuers,
        );
        self.observation_size == with
    }

    /// `s` observed as this policy observed its game: the elapsed time and the start margins are
    /// the evader's sensors, not the game's rules (`Scenario::observed_with`), so a policy that
    /// learned with them plays the built-in scenario of its game, on the same episodes. Anything
    /// else the network cannot read stays for [`ScenarioFacts::check`] to refuse.
    pub fn observing(&self, s: &Scenario) -> Result<Scenario, ScenarioError> {
        let (time, margin) = (self.time_aware, self.start_margin());
        if (time, margin) == (s.observation.time_aware, s.observation.start_margin) {
            return Ok(s.clone());
        }
        s.observed_with(time, margin)
    }

    /// Whether a policy with these facts can act in `s`; the error names the first difference.
    pub fn check(&self, s: &Scenario, path: &str) -> Result<(), PolicyError> {
        let here = ScenarioFacts::of(s);
        let mismatch = |field, policy: String, expected: String| PolicyError::Mismatch {
            path: path.to_string(),
            scenario: s.name.clone(),
            field,
            policy,
            expected,
        };
        if self.pursuers != here.pursuers {
            return Err(mismatch(
                "pursuer count",
                self.pursuers.to_string(),
                here.pursuers.to_string(),
            ));
        }
        if self.observation_layout != here.observation_layout {
            return Err(mismatch(
                "observation layout",
                self.observation_layout.as_str().into(),
                here.observation_layout.as_str().into(),
            ));
        }
        if self.time_aware != here.time_aware {
            return Err(mismatch(
                "time-aware observation",
                self.time_aware.to_string(),
                here.time_aware.to_string(),
            ));
        }
        if self.observation_size != here.observation_size {
            return Err(mismatch(
                "observation size",
                self.observation_size.to_string(),
                here.observation_size.to_string(),
            ));
        }
        if self.action_count != here.action_count {
            return Err(mismatch(
                "action count",
                self.action_count.to_string(),
                here.action_count.to_string(),
            ));
        }
        if self.action_frame != here.action_frame {
            return Err(mismatch(
                "action frame",
                format!("{:?}", self.action_frame),
                format!("{:?}", here.action_frame),
            ));
        }
        Ok(())
    }
}

/// Where a policy came from, so a shipped one can be regenerated.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Provenance {
    /// The command line that trained it.
    pub command: String,
    pub seed: u64,
    /// Env steps of training.
    pub env_steps: u64,
    /// `CARGO_PKG_VERSION` of the build that wrote it.
    pub code_version: String,
}

impl Provenance {
    /// The provenance of a policy trained by `command` from `seed` for `env_steps`, by this build.
    pub fn new(command: &str, seed: u64, env_steps: u64) -> Self {
        Provenance {
            command: command.to_string(),
            seed,
            env_steps,
            code_version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }
}

/// A trained policy: who wrote it, for what, and its parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyFile {
    /// Which learner wrote it.
    pub learner: LearnerKind,
    /// The learner's settings, as TOML text (readable in any editor after decoding).
    pub settings: String,
    pub facts: ScenarioFacts,
    pub provenance: Provenance,
    /// The learner's parameters, encoded by the learner (bincode).
    pub payload: Vec<u8>,
}

impl PolicyFile {
    /// The file's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let body = bincode::serialize(self).expect("a policy always encodes");
        codec::encode(MAGIC, FORMAT_VERSION, &body)
    }

    /// Parses and checks bytes; `origin` names the source in errors.
    pub fn from_bytes(bytes: &[u8], origin: &str) -> Result<PolicyFile, PolicyError> {
        let path = origin.to_string();
        let (_, body) = codec::decode(bytes, MAGIC, 0..=FORMAT_VERSION).map_err(|e| match e {
            FrameError::BadMagic => PolicyError::NotAPolicy(path.clone()),
            FrameError::ShortHeader { found } => PolicyError::Truncated {
                path: path.clone(),
                expected: codec::PREAMBLE as u64,
                found,
            },
            FrameError::Version { found } => PolicyError::NewerVersion {
                path: path.clone(),
                found,
            },
            FrameError::Truncated { expected, found } => PolicyError::Truncated {
                path: path.clone(),
                expected,
                found,
            },
            FrameError::Checksum => PolicyError::Corrupt(path.clone()),
        })?;
        bincode::deserialize(body).map_err(|e| PolicyError::Decode {
            path,
            message: e.to_string(),
        })
    }

    /// Writes the file atomically (an existing file is replaced only once the new one is complete).
    pub fn save(&self, path: &Path) -> Result<(), PolicyError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| PolicyError::Write {
                path: path.display().to_string(),
                source,
            })?;
        }
        write_atomic(path, &self.to_bytes()).map_err(|source| PolicyError::Write {
            path: path.display().to_string(),
            source,
        })
    }

    pub fn load(path: &Path) -> Result<PolicyFile, PolicyError> {
        let bytes = std::fs::read(path).map_err(|source| PolicyError::Read {
            path: path.display().to_string(),
            source,
        })?;
        PolicyFile::from_bytes(&bytes, &path.display().to_string())
    }

    /// Fails unless `s` is the scenario this policy learned (the same name), so that a policy for
    /// another regime, pursuer law or world is not played silently; the error names both and what
    /// differs between them. The facts a policy cannot act without are checked apart, always
    /// ([`ScenarioFacts::check`]).
    pub fn check_trained_on(&self, s: &Scenario, origin: &str) -> Result<(), PolicyError> {
        if self.facts.scenario == s.name {
            return Ok(());
        }
        Err(PolicyError::OtherScenario {
            path: origin.to_string(),
            trained: self.facts.scenario.clone(),
            here: s.name.clone(),
            differences: Scenario::load_named(&self.facts.scenario)
                .map(|trained| game_differences(&trained, s))
                .unwrap_or_default(),
        })
    }

    /// Fails unless this file was written by `learner`.
    pub fn expect_learner(&self, learner: LearnerKind, origin: &str) -> Result<(), PolicyError> {
        if self.learner == learner {
            Ok(())
        } else {
            Err(PolicyError::WrongLearner {
                path: origin.to_string(),
                found: self.learner.as_str().to_string(),
                expected: learner.as_str().to_string(),
            })
        }
    }
}

/// What sets two games apart, as ` (regime fast vs slow, pursuer law ..)`, or empty.
fn game_differences(trained: &Scenario, here: &Scenario) -> String {
    let fields = [
        (
            "regime",
            trained.regime.as_str().to_string(),
            here.regime.as_str().to_string(),
        ),
        (
            "pursuer law",
            trained.strategy.as_str().to_string(),
            here.strategy.as_str().to_string(),
        ),
        (
            "pursuers",
            trained.pursuers.to_string(),
            here.pursuers.to_string(),
        ),
        (
            "dynamics",
            trained.physics.dynamics.as_str().to_string(),
            here.physics.dynamics.as_str().to_string(),
        ),
        (
            "time step",
            format!("{} s", trained.time.dt),
            format!("{} s", here.time.dt),
        ),
    ];
    let differing: Vec<String> = fields
        .iter()
        .filter(|(_, a, b)| a != b)
        .map(|(field, a, b)| format!("{field} {a} vs {b}"))
        .collect();
    if differing.is_empty() {
        String::new()
    } else {
        format!(" ({})", differing.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> PolicyFile {
        let s = Scenario::load("slow-3").unwrap();
        PolicyFile {
            learner: LearnerKind::Qtable,
            settings: "learning_rate = 0.1\n".into(),
            facts: ScenarioFacts::of(&s),
            provenance: Provenance::default(),
            payload: vec![1, 2, 3, 4, 5],
        }
    }

    #[test]
    fn round_trips() {
        let p = sample();
        assert_eq!(PolicyFile::from_bytes(&p.to_bytes(), "x").unwrap(), p);
    }

    #[test]
    fn truncated_corrupt_newer_and_foreign_files_are_refused() {
        let bytes = sample().to_bytes();
        let cut = &bytes[..bytes.len() - 2];
        assert!(matches!(
            PolicyFile::from_bytes(cut, "x"),
            Err(PolicyError::Truncated { .. })
        ));
        let mut flipped = bytes.clone();
        *flipped.last_mut().unwrap() ^= 0x40;
        assert!(matches!(
            PolicyFile::from_bytes(&flipped, "x"),
            Err(PolicyError::Corrupt(_))
        ));
        let mut newer = bytes.clone();
        newer[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
        assert!(
            matches!(PolicyFile::from_bytes(&newer, "x"), Err(PolicyError::NewerVersion { found, .. }) if found == FORMAT_VERSION + 1)
        );
        assert!(matches!(
            PolicyFile::from_bytes(b"name,value\n", "x"),
            Err(PolicyError::NotAPolicy(_))
        ));
    }

    #[test]
    fn another_scenario_is_refused_naming_both_and_what_differs() {
        let p = sample();
        let fast = Scenario::load("fast-3").unwrap();
        let err = p.check_trained_on(&fast, "p.bin").unwrap_err().to_string();
        assert_eq!(
            err,
            "policy p.bin learned scenario `slow-3`, not `fast-3` (regime slow vs fast)"
        );
        let robot = Scenario::load("robot-slow-3").unwrap();
        let err = p.check_trained_on(&robot, "p.bin").unwrap_err().to_string();
        assert!(err.contains("dynamics point-mass vs "), "{err}");
        assert!(p
            .check_trained_on(&Scenario::load("slow-3").unwrap(), "p.bin")
            .is_ok());
    }

    #[test]
    fn a_policy_observes_its_game_as_it_learned_it() {
        let own = Scenario::load("slow-4").unwrap();
        let timed = own.observed_with(true, true).unwrap();
        assert_eq!(timed.name, "slow-4");
        assert_eq!(timed.observation_size(), own.observation_size() + 4 + 1);
        let facts = ScenarioFacts::of(&timed);
        assert!(facts.time_aware && facts.start_margin());
        assert!(facts.check(&own, "p.bin").is_err());
        let seen = facts.observing(&own).unwrap();
        assert!(seen.observation.time_aware && seen.observation.start_margin);
        assert!(facts.check(&seen, "p.bin").is_ok());
        // Time alone: one entry more, no margins.
        let time_only = ScenarioFacts::of(&own.observed_with(true, false).unwrap());
        assert!(time_only.time_aware && !time_only.start_margin());
        let seen = time_only.observing(&timed).unwrap();
        assert!(seen.observation.time_aware && !seen.observation.start_margin);
        // The scenario's own observation: nothing to adopt.
        let plain = ScenarioFacts::of(&own);
        assert!(!plain.start_margin());
        assert_eq!(plain.observing(&own).unwrap().to_toml(), own.to_toml());
        assert_eq!(
            plain.observing(&timed).unwrap().observation_size(),
            own.observation_size()
        );
    }

    #[test]
    fn facts_mismatch_names_the_field() {
        let p = sample();
        let four = Scenario::load("slow-4").unwrap();
        let err = p.facts.check(&four, "p.bin").unwrap_err().to_string();
        assert!(
            err.contains("pursuer count is 3 in the policy but 4 here"),
            "{err}"
        );
        let mut paper = Scenario::load("slow-3").unwrap().to_spec();
        paper.observation.layout = ObservationLayout::Paper;
        let paper = paper.check("paper").unwrap();
        let err = p.facts.check(&paper, "p.bin").unwrap_err().to_string();
        assert!(err.contains("observation layout"), "{err}");
        assert!(p
            .facts
            .check(&Scenario::load("slow-3").unwrap(), "p.bin")
            .is_ok());
    }
}
