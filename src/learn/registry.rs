//! The registry: which player a name or a policy file stands for, and a fresh learner of a kind.
//! The one place the CLI, the experiment engine, the dashboard and the Python package get a
//! learner, a baseline or a trained policy from.

use crate::agents::planner::ActionSet;
use crate::agents::policy::{LearnerKind, PolicyError, PolicyFile};
use crate::agents::{Agent, BaselineKind, Learner};
use crate::learn::distill::{recorded_action_set, TrackedStudent};
use crate::learn::dqn::agent::{Dqn, GreedyDqn};
use crate::learn::pqn::{GreedyPqn, Pqn};
use crate::learn::presets::{LearnerConfig, LearnerError};
use crate::learn::qtable::{self, QTable};
use crate::scenario::Scenario;
use std::path::PathBuf;

/// A fresh learner of `kind` for `scenario`, its initial randomness drawn from `seed`.
pub fn build_learner(
    kind: LearnerKind,
    config: &LearnerConfig,
    scenario: &Scenario,
    seed: u64,
) -> Result<Box<dyn Learner>, LearnerError> {
    Ok(match kind {
        LearnerKind::Qtable => Box::new(qtable::build(&config.qtable, scenario, seed)?),
        LearnerKind::Dqn => Box::new(Dqn::new(
            config.dqn.clone(),
            scenario.observation_size(),
            seed,
        )?),
        LearnerKind::Pqn => Box::new(Pqn::new(&config.pqn, scenario.observation_size(), seed)?),
    })
}

/// A greedy player of a policy file, checked against `scenario`.
pub fn agent_from_policy(
    file: &PolicyFile,
    scenario: &Scenario,
    origin: &str,
) -> Result<Box<dyn Agent>, LearnerError> {
    Ok(match file.learner {
        LearnerKind::Dqn if recorded_action_set(file, origin)? != ActionSet::Drives => {
            Box::new(TrackedStudent::from_policy(file, scenario, origin)?)
        }
        LearnerKind::Dqn => Box::new(GreedyDqn::from_policy(file, scenario, origin)?),
        LearnerKind::Pqn => Box::new(GreedyPqn::from_policy(file, scenario, origin)?),
        // The table itself is what a greedy player needs; there is nothing lighter to load.
        LearnerKind::Qtable => Box::new(QTable::from_policy(file, scenario, origin)?),
    })
}

/// A baseline by name (`random`, `straight`, `flee`) or a policy file by path.
pub fn agent_by_name_or_path(
    name: &str,
    scenario: &Scenario,
) -> Result<Box<dyn Agent>, LearnerError> {
    PlayerName::parse(name).load(scenario)
}

/// What a player argument (`--policy`, `--evader`, a compare entry) names: a baseline by its
/// name, anything else a policy file by its path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PlayerName {
    Policy(PathBuf),
    Baseline(BaselineKind),
}

impl PlayerName {
    pub fn parse(arg: &str) -> PlayerName {
        match BaselineKind::from_name(arg) {
            Some(kind) => PlayerName::Baseline(kind),
            None => PlayerName::Policy(PathBuf::from(arg)),
        }
    }

    /// The greedy player it names, checked against `scenario`.
    pub fn load(&self, scenario: &Scenario) -> Result<Box<dyn Agent>, LearnerError> {
        match self {
            PlayerName::Baseline(kind) => Ok(kind.build(scenario)),
            PlayerName::Policy(path) => {
                let file = PolicyFile::load(path)?;
                agent_from_policy(&file, scenario, &path.display().to_string())
            }
        }
    }
}

/// A saved policy played from observations alone (both learners' greedy choice depends on the
/// observation only), as the Python package's `Policy.act` uses it. Every call is a decision: a
/// policy whose decisions hold for k steps ([`ObservationPolicy::decision_interval`]) is asked at
/// steps 0, k, 2k, .. of an episode, and its answer played until the next.
pub struct ObservationPolicy {
    agent: Box<dyn Agent>,
    observation_size: usize,
    decision_interval: usize,
    /// Stands in for the percept's world, which neither learner reads.
    world: crate::sim::World,
    /// Greedy play draws nothing from it; the trait asks for one.
    rng: rand_chacha::ChaCha8Rng,
}

impl ObservationPolicy {
    /// The policy in `file`, checked against `scenario`; `origin` names it in errors.
    pub fn new(
        file: &PolicyFile,
        scenario: &Scenario,
        origin: &str,
    ) -> Result<ObservationPolicy, LearnerError> {
        let set = recorded_action_set(file, origin)?;
        if set != ActionSet::Drives {
            return Err(PolicyError::Decode {
                path: origin.to_string(),
                message: format!(
                    "a student of {set} steers from the evader's state, which an observation \
                     alone does not give; play it with `evasion eval` or `evasion watch`"
                ),
            }
            .into());
        }
        let agent = agent_from_policy(file, scenario, origin)?;
        // At step 0 a held decision is always taken afresh.
        let world = crate::sim::Env::new(scenario).world().to_owned();
        let decision_interval = agent.decision_interval();
        Ok(ObservationPolicy {
            decision_interval,
            agent,
            observation_size: scenario.observation_size(),
            world,
            rng: rand::SeedableRng::seed_from_u64(0),
        })
    }

    pub fn observation_size(&self) -> usize {
        self.observation_size
    }

    /// Env steps each decision holds its action for (the learner's `decision_interval`).
    pub fn decision_interval(&self) -> usize {
        self.decision_interval
    }

    /// The greedy action for one observation.
    pub fn act(&mut self, observation: &[f32]) -> crate::sim::Action {
        assert_eq!(observation.len(), self.observation_size, "observation size");
        let percept = crate::agents::Percept {
            observation,
            world: &self.world,
        };
        self.agent
            .act(&percept, crate::agents::ActMode::Greedy, &mut self.rng)
    }
}
