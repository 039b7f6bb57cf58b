//! A run's settings: [`RunSettings`] (the learner kind, seed, budget, the policy files it reads),
//! the resolved [`RunConfig`] its folder's `config.toml` holds, and the [`RunRequest`] of
//! `evasion train` that resolves into one, every value checked once.

use super::super::ExperimentError;
use super::CONFIG_FILE;
use crate::agents::policy::{PolicyError, PolicyFile};
use crate::learn::dqn::agent::decode_guide;
use crate::learn::dqn::guide::GuideConfig;
use crate::learn::presets::{
    agent_label, DiscretizerKind, LearnerConfig, LearnerError, LearnerKind, LearnerSettings, Preset,
};
use crate::learn::warm_start::warm_network;
use crate::persist::shell::shell_word;
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::fs;
use std::path::{Path, PathBuf};

/// The settings of a run besides its scenario and learner settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSettings {
    /// The learner trained.
    pub agent: LearnerKind,
    /// The run seed; every random draw of the run derives from it ([`crate::sim::seeds`]).
    pub seed: u64,
    /// Budget in env steps.
    pub steps: u64,
    /// The policy file whose network the learner starts from (`learn::warm_start`), read when
    /// the run starts; without it, from the seed's random weights.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init: Option<String>,
    /// The digest of the `init` file's bytes when the run was created ([`init_digest`]): the
    /// run starts only from those bytes. Absent without `init`, and in the folders of builds
    /// that did not record it, whose start is then taken as it is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_digest: Option<String>,
    /// The DQN policy file whose choices the margin loss holds the learner towards
    /// (`dqn.guide`, `learn::dqn::guide`), read whenever the run starts or resumes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guide: Option<String>,
    /// The digest of the `guide` file's bytes when the run was created, as `init_digest`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guide_digest: Option<String>,
    /// Env steps of each environment between checkpoints (does not change the results): a
    /// learner of K environments checkpoints every `K * checkpoint_every` env steps in all, so a
    /// batched learner does not spend its time writing checkpoints.
    pub checkpoint_every: u64,
    /// The `evasion train` command that regenerates this run; it is the provenance of `policy.bin`,
    /// so output and display flags are left out and the same run gives the same policy bytes
    /// wherever it is written.
    pub command: String,
    /// `CARGO_PKG_VERSION` of the build that created the run.
    pub code_version: String,
}

/// A run folder's `config.toml`: everything the run's numbers depend on, resolved. It exists
/// only checked: made by [`RunRequest::resolve`] or read by [`RunConfig::from_toml`], and read
/// through its accessors.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunConfig {
    pub(super) run: RunSettings,
    pub(super) scenario: Scenario,
    pub(super) learner: LearnerSettings,
}

/// `config.toml` as it reads, before its run settings are checked ([`RunConfig::check`]).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RunConfigFile {
    run: RunSettings,
    scenario: Scenario,
    learner: LearnerSettings,
}

impl RunConfig {
    /// The run's own settings: learner kind, seed, budget, warm start, checkpoints, provenance.
    pub fn run(&self) -> &RunSettings {
        &self.run
    }

    /// The resolved scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The resolved learner settings.
    pub fn learner(&self) -> &LearnerSettings {
        &self.learner
    }

    /// The agent's name in folder names and reports: `dqn`, or `qtable-<discretizer>`.
    pub fn label(&self) -> String {
        agent_label(self.run.agent, &self.learner)
    }

    /// The TOML text of `config.toml`.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string_pretty(self).expect("a run config always serializes");
        format!("# evasion run: resolved scenario, learner and run settings (read by `evasion train --resume`)\n{body}")
    }

    /// Parses and validates `config.toml` text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<RunConfig, ExperimentError> {
        // Deserializing the scenario and the learner settings checks them ([`Scenario`] and
        // [`LearnerSettings`] only exist checked).
        let bad = |message: String| ExperimentError::BadRunFile {
            path: origin.to_string(),
            message,
        };
        let file: RunConfigFile = toml::from_str(text)
            .map_err(|e| bad(crate::persist::toml_error::one_line(text, &e)))?;
        RunConfig {
            run: file.run,
            scenario: file.scenario,
            learner: file.learner,
        }
        .check()
        .map_err(|e| bad(e.to_string()))
    }

    /// Reads the `config.toml` of run folder `dir`.
    pub fn load(dir: &Path) -> Result<RunConfig, ExperimentError> {
        let path = dir.join(CONFIG_FILE);
        if !dir.exists() {
            return Err(ExperimentError::NoSuchRun(dir.display().to_string()));
        }
        if !path.is_file() {
            return Err(ExperimentError::NotARun(dir.display().to_string()));
        }
        let text = fs::read_to_string(&path).map_err(|e| ExperimentError::io(&path, e))?;
        RunConfig::from_toml(&text, &path.display().to_string())
    }

    /// The config if its run settings are in range (its scenario and learner settings exist
    /// only checked), as reading and resolving yield it.
    fn check(self) -> Result<RunConfig, ExperimentError> {
        if self.run.steps == 0 {
            return Err(ExperimentError::Invalid {
                key: "steps",
                message: "must be >= 1, got 0".into(),
            });
        }
        if self.run.checkpoint_every == 0 {
            return Err(ExperimentError::Invalid {
                key: "checkpoint_every",
                message: "must be >= 1, got 0".into(),
            });
        }
        let guided = self.run.agent == LearnerKind::Dqn && self.learner.dqn.guide.is_some();
        if guided != self.run.guide.is_some() {
            return Err(ExperimentError::Invalid {
                key: if guided { "dqn.guide" } else { "guide" },
                message: if guided {
                    "needs the guide's policy file (evasion train --guide FILE)".into()
                } else {
                    "needs the dqn agent and its [dqn.guide] settings".into()
                },
            });
        }
        Ok(self)
    }

    /// The first setting that makes `other` a different run from this one (the command line and
    /// checkpoint interval do not change the results and are not compared).
    pub fn difference(&self, other: &RunConfig) -> Option<String> {
        let (a, b) = (&self.run, &other.run);
        if a.agent != b.agent {
            Some(format!(
                "agent {} vs {}",
                a.agent.as_str(),
                b.agent.as_str()
            ))
        } else if a.seed != b.seed {
            Some(format!("seed {} vs {}", a.seed, b.seed))
        } else if a.steps != b.steps {
            Some(format!("steps {} vs {}", a.steps, b.steps))
        } else if a.init != b.init {
            Some(format!(
                "warm start {} vs {}",
                a.init.as_deref().unwrap_or("none"),
                b.init.as_deref().unwrap_or("none")
            ))
        } else if let Some((x, y)) = a
            .init_digest
            .as_ref()
            .zip(b.init_digest.as_ref())
            .filter(|(x, y)| x != y)
        {
            // A folder of a build that recorded no digest is compared without it.
            Some(format!("warm start file digest {x} vs {y}"))
        } else if a.guide != b.guide || a.guide_digest != b.guide_digest {
            Some(format!(
                "guide {} vs {}",
                a.guide.as_deref().unwrap_or("none"),
                b.guide.as_deref().unwrap_or("none")
            ))
        } else if self.scenario != other.scenario {
            Some(format!(
                "scenario `{}` vs `{}` (or its settings)",
                self.scenario.name, other.scenario.name
            ))
        } else if self.learner != other.learner {
            Some("learner settings differ".into())
        } else {
            None
        }
    }
}

/// What the user asked `evasion train` (or one cell of `compare`) to run, before resolving.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRequest {
    /// Built-in scenario name or path to a TOML file, as given.
    pub scenario: String,
    /// Pursuer-count override.
    pub pursuers: Option<usize>,
    pub agent: LearnerKind,
    /// Overrides the Q-table discretizer kind of the learner config.
    pub discretizer: Option<DiscretizerKind>,
    /// The learner settings the config file's keys override.
    pub preset: Preset,
    /// A TOML file with `[qtable]` / `[dqn]` / `[selection]` tables.
    pub config: Option<PathBuf>,
    pub seed: u64,
    pub steps: u64,
    /// A policy file to start the learner's network from (a warm start).
    pub init: Option<PathBuf>,
    /// A DQN policy file whose choices the learner is held towards (`dqn.guide`).
    pub guide: Option<PathBuf>,
    pub checkpoint_every: u64,
}

impl RunRequest {
    /// Loads the scenario and learner settings and checks every value.
    pub fn resolve(&self) -> Result<RunConfig, ExperimentError> {
        let scenario = Scenario::load_with_pursuers(&self.scenario, self.pursuers)?;
        let base = LearnerConfig::preset(self.preset, scenario.regime);
        let mut learner = match &self.config {
            Some(path) => {
                let text = fs::read_to_string(path).map_err(|e| ExperimentError::io(path, e))?;
                LearnerConfig::from_toml_over(&base, &text, &path.display().to_string())?
            }
            None => base.check()?,
        };
        if let Some(kind) = self.discretizer {
            if self.agent != LearnerKind::Qtable {
                return Err(ExperimentError::Invalid {
                    key: "discretizer",
                    message: "applies to the qtable agent only".into(),
                });
            }
            learner = LearnerConfig::from(learner)
                .with_discretizer(kind)
                .check()?;
        }
        let mut init_digest = None;
        if let Some(path) = &self.init {
            // Refused now, before a run folder exists, rather than when the run starts.
            let origin = path.display().to_string();
            let (file, digest) = policy_and_digest(path)?;
            warm_network(self.agent, &learner, &scenario, &file, &origin)?;
            init_digest = Some(digest);
        }
        let mut guide_digest = None;
        match (&self.guide, self.agent) {
            (Some(path), LearnerKind::Dqn) => {
                let (file, digest) = policy_and_digest(path)?;
                let origin = path.display().to_string();
                decode_guide(&file, &scenario, &origin).map_err(LearnerError::from)?;
                guide_digest = Some(digest);
                if learner.dqn.guide.is_none() {
                    // The guide's settings are the defaults unless the config names them; the
                    // run's config.toml records them either way.
                    let mut config = LearnerConfig::from(learner);
                    config.dqn.guide = Some(GuideConfig::default());
                    learner = config.check()?;
                }
            }
            (Some(_), agent) => {
                return Err(ExperimentError::Invalid {
                    key: "guide",
                    message: format!("applies to the dqn agent, not {}", agent.as_str()),
                })
            }
            (None, _) => {}
        }
        let config = RunConfig {
            run: RunSettings {
                agent: self.agent,
                seed: self.seed,
                steps: self.steps,
                init: self.init.as_ref().map(|p| p.display().to_string()),
                init_digest,
                guide: self.guide.as_ref().map(|p| p.display().to_string()),
                guide_digest,
                checkpoint_every: self.checkpoint_every,
                command: self.command(),
                code_version: env!("CARGO_PKG_VERSION").to_string(),
            },
            scenario,
            learner,
        };
        config.check()
    }

    /// The canonical `evasion train` command of this request (see [`RunSettings::command`]).
    pub fn command(&self) -> String {
        let mut c = format!("evasion train --scenario {}", shell_word(&self.scenario));
        if let Some(n) = self.pursuers {
            c.push_str(&format!(" --pursuers {n}"));
        }
        c.push_str(&format!(" --agent {}", self.agent.as_str()));
        if let Some(d) = self.discretizer {
            c.push_str(&format!(" --discretizer {}", d.as_str()));
        }
        c.push_str(&format!(" --seed {} --steps {}", self.seed, self.steps));
        c.push_str(&format!(" --preset {}", self.preset.as_str()));
        for (flag, path) in [
            ("config", &self.config),
            ("init", &self.init),
            ("guide", &self.guide),
        ] {
            if let Some(p) = path {
                c.push_str(&format!(
                    " --{flag} {}",
                    shell_word(&p.display().to_string())
                ));
            }
        }
        c
    }
}

/// The digest [`RunSettings::init_digest`] records: FNV-1a 64 of the file's bytes, the checksum
/// the framed files carry (`persist::codec`), enough to tell a replaced or edited file.
pub fn init_digest(bytes: &[u8]) -> String {
    format!("fnv1a64:{:016x}", crate::persist::codec::fnv1a64(bytes))
}

/// A policy file a run is being created with (`--init`, `--guide`) and the digest of its bytes
/// the run records ([`init_digest`]).
fn policy_and_digest(path: &Path) -> Result<(PolicyFile, String), ExperimentError> {
    let origin = path.display().to_string();
    let bytes = fs::read(path).map_err(|source| {
        LearnerError::from(PolicyError::Read {
            path: origin.clone(),
            source,
        })
    })?;
    let file = PolicyFile::from_bytes(&bytes, &origin).map_err(LearnerError::from)?;
    Ok((file, init_digest(&bytes)))
}

/// The policy file `path` a run reads as its `role` (warm start, guide), refused if it is gone
/// or its bytes are not the ones `recorded` when the run was created.
pub(super) fn read_policy_file(
    role: &'static str,
    path: &str,
    recorded: Option<&str>,
) -> Result<PolicyFile, ExperimentError> {
    let bytes = match fs::read(path) {
        Ok(bytes) => bytes,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound && recorded.is_some() => {
            return Err(ExperimentError::InitMissing {
                role,
                path: path.to_string(),
            })
        }
        Err(source) => {
            return Err(LearnerError::from(PolicyError::Read {
                path: path.to_string(),
                source,
            })
            .into())
        }
    };
    if let Some(recorded) = recorded {
        let found = init_digest(&bytes);
        if found != recorded {
            return Err(ExperimentError::InitChanged {
                role,
                path: path.to_string(),
                recorded: recorded.to_string(),
                found,
            });
        }
    }
    Ok(PolicyFile::from_bytes(&bytes, path).map_err(LearnerError::from)?)
}
