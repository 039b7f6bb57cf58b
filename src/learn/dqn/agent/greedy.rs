//! The greedy player of a saved DQN policy: the online network alone, its decisions held for
//! `decision_interval` steps as in training.

use super::*;
use crate::learn::dqn::net::QNetParams;

/// The settings and network of a DQN policy file, checked against `scenario`.
pub(crate) fn decode_policy(
    file: &PolicyFile,
    scenario: &Scenario,
    origin: &str,
) -> Result<(DqnSettings, QNet), PolicyError> {
    file.expect_learner(LearnerKind::Dqn, origin)?;
    file.facts.check(scenario, origin)?;
    let decode = |message: String| PolicyError::Decode {
        path: origin.to_string(),
        message,
    };
    // A well-formed file can still hold an impossible setting (a decision held 0 steps):
    // checked as a config file's are.
    let config = DqnSettings::from_toml(&file.settings).map_err(decode)?;
    // The payload is the network the settings name: the plain MLP's parameters, or with
    // `layer_norm` the LayerNorm network's (a PQN policy's payload layout).
    let params = QNetParams::decode(&file.payload, config.layer_norm).map_err(decode)?;
    let online = QNet::from_params(&params).map_err(decode)?;
    let outputs = config.head().outputs(Action::COUNT);
    if online.n_inputs() != scenario.observation_size() || online.n_outputs() != outputs {
        return Err(decode(format!(
            "network is {:?}, the scenario and head need {} inputs and {} outputs",
            online.sizes(),
            scenario.observation_size(),
            outputs
        )));
    }
    Ok((config, online))
}

/// The network of a DQN policy file and the head its outputs are read through, checked against
/// `scenario`: a guide's (`super::super::guide`).
pub(crate) fn decode_guide(
    file: &PolicyFile,
    scenario: &Scenario,
    origin: &str,
) -> Result<(QNet, QHead), PolicyError> {
    let (config, net) = decode_policy(file, scenario, origin)?;
    Ok((net, config.head()))
}

/// A saved DQN policy that only plays: the network and one observation's workspace, without the
/// target network, optimiser state or replay buffer a learner carries. It acts greedily in every
/// mode (a saved policy does not explore).
pub struct GreedyDqn {
    head: QHead,
    /// Env steps each decision holds (the settings' `decision_interval`).
    decision_interval: usize,
    held: GreedyHold,
    online: QNet,
    single_ws: QSingle,
    output_single: Vec<f32>,
}

impl GreedyDqn {
    /// The policy in `file`, checked against `scenario`; `origin` names it in errors.
    pub fn from_policy(
        file: &PolicyFile,
        scenario: &Scenario,
        origin: &str,
    ) -> Result<GreedyDqn, PolicyError> {
        let (config, online) = decode_policy(file, scenario, origin)?;
        Ok(GreedyDqn {
            head: config.head(),
            decision_interval: config.decision_interval,
            held: GreedyHold::new(config.decision_interval),
            single_ws: QSingle::new(&online),
            output_single: vec![0.0; online.n_outputs()],
            online,
        })
    }

    /// Q-values of one observation, into `out` (length 5).
    pub fn q_values(&mut self, observation: &[f32], out: &mut [f32]) {
        self.online
            .q_values(observation, &mut self.single_ws, &mut self.output_single);
        self.head.q_single(&self.output_single, out);
    }
}

/// The greedy action's index: the plain head's argmax over the output, the dueling head's over
/// the advantages.
pub(super) fn greedy_action(
    head: QHead,
    online: &QNet,
    observation: &[f32],
    single_ws: &mut QSingle,
    output: &mut [f32],
) -> usize {
    match head {
        QHead::Plain => online.argmax(observation, single_ws),
        QHead::Dueling | QHead::Quantile(_) => {
            online.q_values(observation, single_ws, output);
            head.greedy(output)
        }
    }
}

impl Agent for GreedyDqn {
    fn name(&self) -> &str {
        "dqn"
    }

    fn decision_interval(&self) -> usize {
        self.decision_interval
    }

    fn act(&mut self, percept: &Percept<'_>, _mode: ActMode, _rng: &mut dyn RngCore) -> Action {
        // Decisions at steps 0, k, 2k, ..; the action is held in between.
        if let Some(a) = self.held.at(percept.world.step) {
            return a;
        }
        let a = Action::from_index(greedy_action(
            self.head,
            &self.online,
            percept.observation,
            &mut self.single_ws,
            &mut self.output_single,
        ));
        self.held.hold(a)
    }
}
