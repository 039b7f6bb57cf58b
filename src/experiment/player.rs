//! What `evasion eval`, `evasion watch` and Python's `Policy.load` are asked to play, resolved
//! once: a baseline by name, a policy file by path, a run folder (its `policy.bin`), or a shipped
//! policy by name from any directory ([`crate::agents::shipped`]); and the scenario to play it
//! on, the policy's own unless another is named. A policy is refused on a scenario other than
//! the one it learned unless the caller asks for any scenario (docs/experiments.md).

use super::run::{CONFIG_FILE, POLICY_FILE};
use crate::agents::policy::{PolicyError, PolicyFile};
use crate::agents::{shipped, Agent, BaselineKind};
use crate::learn::presets::LearnerError;
use crate::learn::registry::agent_from_policy;
use crate::persist::formats::CHECKPOINT_V1;
use crate::scenario::{Scenario, ScenarioError, DEFAULT_SCENARIO};
use std::io::Read;
use std::path::{Path, PathBuf};

/// Why a player argument or its scenario cannot be played. One line each.
#[derive(Debug, thiserror::Error)]
pub enum PlayError {
    #[error("`{arg}` is neither a policy file, a run folder, a baseline ({baselines}) nor a shipped policy ({shipped})")]
    Unknown {
        arg: String,
        baselines: String,
        shipped: String,
    },
    #[error(
        "policy file {0} does not exist (a shipped policy goes by its name alone, as slow-3-dqn)"
    )]
    NoSuchFile(String),
    #[error(
        "{0} is a run folder without a policy.bin yet; `evasion train --resume {0}` finishes it"
    )]
    UnfinishedRun(String),
    #[error("{0} is a folder, not a policy file or a run folder")]
    Folder(String),
    #[error("{path} is a training checkpoint, not a policy: `evasion train --resume {dir}` reads it, and writes the run's policy as {policy}")]
    Checkpoint {
        path: String,
        dir: String,
        policy: String,
    },
    #[error("policy {path} learned scenario `{trained}`, which is not built in; name its file with --scenario")]
    TrainedOnUnknown { path: String, trained: String },
    /// [`PolicyError::OtherScenario`], with what plays it anyway.
    #[error("{0}; --any-scenario plays it there anyway")]
    OtherScenario(PolicyError),
    #[error(transparent)]
    Policy(#[from] PolicyError),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Learner(#[from] LearnerError),
}

/// Where a player argument points, before any policy file is read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PlayerSource {
    Baseline(BaselineKind),
    /// A policy file: the path given, a run folder's `policy.bin`, or a shipped policy's path.
    Policy(PathBuf),
}

impl PlayerSource {
    /// Resolves `arg`: a baseline name first, then a path that exists (a run folder stands for
    /// its `policy.bin`; a checkpoint is refused naming the command that reads it), then a
    /// shipped policy's name. Anything else is refused listing what it could have been.
    pub fn resolve(arg: &str) -> Result<PlayerSource, PlayError> {
        if let Some(kind) = BaselineKind::from_name(arg) {
            return Ok(PlayerSource::Baseline(kind));
        }
        let path = Path::new(arg);
        if path.is_dir() {
            let policy = path.join(POLICY_FILE);
            if policy.is_file() {
                return Ok(PlayerSource::Policy(policy));
            }
            return Err(if path.join(CONFIG_FILE).is_file() {
                PlayError::UnfinishedRun(arg.to_string())
            } else {
                PlayError::Folder(arg.to_string())
            });
        }
        if path.is_file() {
            if is_checkpoint(path) {
                let dir = match path.parent().filter(|d| !d.as_os_str().is_empty()) {
                    Some(d) => d.to_path_buf(),
                    None => PathBuf::from("."),
                };
                return Err(PlayError::Checkpoint {
                    path: arg.to_string(),
                    policy: dir.join(POLICY_FILE).display().to_string(),
                    dir: dir.display().to_string(),
                });
            }
            return Ok(PlayerSource::Policy(path.to_path_buf()));
        }
        if let Some(shipped) = shipped::shipped_path(arg) {
            return Ok(PlayerSource::Policy(shipped));
        }
        if arg.contains(['/', '\\']) || arg.ends_with(".bin") {
            return Err(PlayError::NoSuchFile(arg.to_string()));
        }
        Err(PlayError::Unknown {
            arg: arg.to_string(),
            baselines: BaselineKind::names(),
            shipped: shipped::shipped_names().join(", "),
        })
    }
}

/// Whether the file at `path` starts with a checkpoint's magic (every checkpoint version shares it).
fn is_checkpoint(path: &Path) -> bool {
    let mut magic = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut magic))
        .is_ok_and(|()| &magic == CHECKPOINT_V1.magic)
}

/// What to play and on which scenario, as the command line names them.
#[derive(Debug, Clone, Default)]
pub struct PlayRequest {
    /// A baseline name, a policy file or run folder, or a shipped policy's name.
    pub player: String,
    /// A built-in scenario or a TOML path; `None` plays a policy on the scenario it learned (a
    /// baseline on the default one).
    pub scenario: Option<String>,
    /// Overrides the scenario's pursuer count.
    pub pursuers: Option<usize>,
    /// Plays a policy on a scenario other than the one it learned.
    pub any_scenario: bool,
}

/// A resolved player: a baseline, or a policy file read once and checked against the scenario.
pub enum Player {
    Baseline(BaselineKind),
    Policy {
        file: Box<PolicyFile>,
        /// Where it was read from.
        path: PathBuf,
    },
}

impl Player {
    /// A fresh greedy agent of this player for `scenario` (checked when resolved).
    pub fn agent(&self, scenario: &Scenario) -> Result<Box<dyn Agent>, LearnerError> {
        match self {
            Player::Baseline(kind) => Ok(kind.build(scenario)),
            Player::Policy { file, path } => {
                agent_from_policy(file, scenario, &path.display().to_string())
            }
        }
    }

    /// How the player is named in reports: the baseline, or the policy file's name.
    pub fn label(&self) -> String {
        match self {
            Player::Baseline(kind) => kind.as_str().to_string(),
            Player::Policy { path, .. } => path.file_name().map_or_else(
                || path.display().to_string(),
                |f| f.to_string_lossy().into(),
            ),
        }
    }
}

/// Resolves `request` into a player and its scenario: the policy fits the scenario (or the play
/// is refused with one line), and is on the scenario it learned unless `any_scenario`.
pub fn resolve(request: &PlayRequest) -> Result<(Player, Scenario), PlayError> {
    let load = |name: &str| Scenario::load_with_pursuers(name, request.pursuers);
    let path = match PlayerSource::resolve(&request.player)? {
        PlayerSource::Baseline(kind) => {
            let scenario = load(request.scenario.as_deref().unwrap_or(DEFAULT_SCENARIO))?;
            return Ok((Player::Baseline(kind), scenario));
        }
        PlayerSource::Policy(path) => path,
    };
    let file = PolicyFile::load(&path)?;
    let origin = path.display().to_string();
    let scenario = match &request.scenario {
        Some(name) => load(name)?,
        None => {
            let trained = Scenario::load_named(&file.facts.scenario).map_err(|e| match e {
                ScenarioError::Unknown(_) => PlayError::TrainedOnUnknown {
                    path: origin.clone(),
                    trained: file.facts.scenario.clone(),
                },
                other => other.into(),
            })?;
            match request.pursuers {
                Some(n) => trained.with_pursuers(n)?,
                None => trained,
            }
        }
    };
    // The game observed as the policy learned it (the time and start margins are sensors).
    let scenario = file.facts.observing(&scenario)?;
    // What the policy cannot act without first: no flag gets past that.
    agent_from_policy(&file, &scenario, &origin)?;
    if !request.any_scenario {
        file.check_trained_on(&scenario, &origin)
            .map_err(PlayError::OtherScenario)?;
    }
    Ok((
        Player::Policy {
            file: Box::new(file),
            path,
        },
        scenario,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(player: &str, scenario: Option<&str>) -> PlayRequest {
        PlayRequest {
            player: player.to_string(),
            scenario: scenario.map(str::to_string),
            ..PlayRequest::default()
        }
    }

    #[test]
    fn a_policy_plays_the_scenario_it_learned_and_refuses_another_unless_asked() {
        let (player, scenario) = resolve(&request("fast-3-dqn", None)).unwrap();
        assert_eq!(scenario.name, "fast-3");
        assert_eq!(player.label(), "fast-3-dqn.bin");
        let err = resolve(&request("fast-3-dqn", Some("slow-3")))
            .err()
            .unwrap()
            .to_string();
        assert!(
            err.ends_with("learned scenario `fast-3`, not `slow-3` (regime fast vs slow); --any-scenario plays it there anyway"),
            "{err}"
        );
        let anyway = PlayRequest {
            any_scenario: true,
            ..request("fast-3-dqn", Some("slow-3"))
        };
        assert_eq!(resolve(&anyway).unwrap().1.name, "slow-3");
        // A pursuer count the network cannot read stays refused, flag or not.
        let four = PlayRequest {
            any_scenario: true,
            ..request("fast-3-dqn", Some("fast-4"))
        };
        assert!(resolve(&four).is_err());
    }

    #[test]
    fn a_misspelt_baseline_lists_the_baselines_and_the_shipped_policies() {
        let err = PlayerSource::resolve("flees").unwrap_err().to_string();
        assert!(err.starts_with("`flees` is neither a policy file"), "{err}");
        assert!(err.contains("random, straight, flee, planner"), "{err}");
        assert!(err.contains("slow-3-dqn"), "{err}");
        let err = PlayerSource::resolve("runs/x/policy.bin")
            .unwrap_err()
            .to_string();
        assert_eq!(
            err,
            "policy file runs/x/policy.bin does not exist (a shipped policy goes by its name alone, as slow-3-dqn)"
        );
    }
}
