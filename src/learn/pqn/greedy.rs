//! The greedy player of a saved PQN policy: the LayerNorm network alone, its decisions held for
//! `decision_interval` steps as in training.

use crate::agents::policy::{PolicyError, PolicyFile};
use crate::agents::{ActMode, Agent, Percept};
use crate::learn::held::GreedyHold;
use crate::learn::nn::norm_mlp::{NormMlp, NormWorkspace};
use crate::scenario::Scenario;
use crate::sim::Action;
use rand::RngCore;

/// A saved PQN policy that only plays; it acts greedily in every mode.
pub struct GreedyPqn {
    decision_interval: usize,
    held: GreedyHold,
    net: NormMlp,
    ws: NormWorkspace,
}

impl GreedyPqn {
    /// The policy in `file`, checked against `scenario`; `origin` names it in errors.
    pub fn from_policy(
        file: &PolicyFile,
        scenario: &Scenario,
        origin: &str,
    ) -> Result<GreedyPqn, PolicyError> {
        let (settings, net) = super::decode_policy(file, scenario, origin)?;
        Ok(GreedyPqn {
            decision_interval: settings.decision_interval,
            held: GreedyHold::new(settings.decision_interval),
            ws: NormWorkspace::new(&net, 1),
            net,
        })
    }

    pub fn network(&self) -> &NormMlp {
        &self.net
    }
}

impl Agent for GreedyPqn {
    fn name(&self) -> &str {
        super::LEARNER_NAME
    }

    fn decision_interval(&self) -> usize {
        self.decision_interval
    }

    fn act(&mut self, percept: &Percept<'_>, _mode: ActMode, _rng: &mut dyn RngCore) -> Action {
        // Decisions at steps 0, k, 2k, ..; the action is held in between.
        if let Some(a) = self.held.at(percept.world.step) {
            return a;
        }
        let a = self.net.greedy(percept.observation, &mut self.ws);
        self.held.hold(Action::from_index(a))
    }
}
