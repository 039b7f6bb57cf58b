//! The player of a distilled policy whose network chooses among tracked headings
//! (`evasion distill --headings`): each step, the choice of the network's largest output, turned
//! into a drive by the planner's tracker from the evader's state. A student of the five drives is
//! an ordinary DQN policy and plays as one (`GreedyDqn`).

use crate::agents::planner::{ActionSet, Tracker};
use crate::agents::policy::{LearnerKind, PolicyError, PolicyFile};
use crate::agents::{ActMode, Agent, Percept};
use crate::learn::dqn::net::{QNet, QNetParams, QSingle};
use crate::scenario::Scenario;
use crate::sim::Action;
use rand::RngCore;

/// A distilled student of tracked headings, greedy.
pub struct TrackedStudent {
    net: QNet,
    ws: QSingle,
    tracker: Tracker,
}

/// The action set a DQN policy file's settings record under `[distill]`: the drives for a file
/// the DQN trained or a student of the drives; `origin` names the file in errors.
pub fn recorded_action_set(file: &PolicyFile, origin: &str) -> Result<ActionSet, PolicyError> {
    let decode = |message: String| PolicyError::Decode {
        path: origin.to_string(),
        message,
    };
    let table: toml::Table =
        toml::from_str(&file.settings).map_err(|e| decode(e.message().replace('\n', " ")))?;
    // Only the one key: the rest of `[distill]` says how the network was trained, not how it
    // plays.
    let Some(actions) = table.get("distill").and_then(|d| d.get("actions")) else {
        return Ok(ActionSet::Drives);
    };
    actions
        .clone()
        .try_into()
        .map_err(|e: toml::de::Error| decode(format!("distill.actions: {}", e.message())))
}

impl TrackedStudent {
    /// The student in `file`, checked against `scenario`; `origin` names it in errors.
    pub fn from_policy(
        file: &PolicyFile,
        scenario: &Scenario,
        origin: &str,
    ) -> Result<TrackedStudent, PolicyError> {
        file.expect_learner(LearnerKind::Dqn, origin)?;
        file.facts.check(scenario, origin)?;
        let decode = |message: String| PolicyError::Decode {
            path: origin.to_string(),
            message,
        };
        let set = recorded_action_set(file, origin)?;
        let params = QNetParams::decode(&file.payload, false).map_err(decode)?;
        let net = QNet::from_params(&params).map_err(decode)?;
        if net.n_inputs() != scenario.observation_size() || net.n_outputs() != set.len() {
            return Err(decode(format!(
                "network is {:?}, the scenario and {set} need {} inputs and {} outputs",
                net.sizes(),
                scenario.observation_size(),
                set.len()
            )));
        }
        Ok(TrackedStudent {
            ws: QSingle::new(&net),
            net,
            tracker: Tracker::new(scenario, set),
        })
    }
}

impl Agent for TrackedStudent {
    fn name(&self) -> &str {
        "distilled"
    }

    fn act(&mut self, percept: &Percept<'_>, _mode: ActMode, _rng: &mut dyn RngCore) -> Action {
        let choice = self.net.argmax(percept.observation, &mut self.ws);
        self.tracker.drive(choice, percept.world)
    }
}
