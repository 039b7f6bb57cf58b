//! A learner that starts from a trained policy's network instead of random weights: the same
//! game, or a game with more pursuers (a curriculum, `docs/learners.md`).
//!
//! The observation grows with the pursuers (6 + 4N entries in the relative layout), so a network
//! of the smaller game gets input columns for the added pursuers' entries, their weights zero
//! ([`crate::scenario::observation_columns`]). Every hidden unit then computes what it computed
//! before on the entries it knew, so the warm-started learner first plays in the larger game as
//! the smaller game's policy plays against its nearest pursuers, and learns the rest from there.
//! The optimiser's state, the exploration schedule and (for the DQN) the replay buffer start
//! fresh, as in any run.

use crate::agents::policy::{LearnerKind, PolicyError, PolicyFile};
use crate::agents::Learner;
use crate::learn::dqn::agent::{decode_policy as decode_dqn, Dqn};
use crate::learn::dqn::head::QHead;
use crate::learn::dqn::net::{QNet, QNetParams};
use crate::learn::nn::mlp::MlpParams;
use crate::learn::nn::norm_mlp::NormMlp;
use crate::learn::pqn::{decode_policy as decode_pqn, Pqn};
use crate::learn::presets::{LearnerConfig, LearnerError};
use crate::scenario::{observation_columns, Scenario};

/// The network a warm start begins from, grown to its scenario's observation.
pub enum WarmNetwork {
    Dqn(QNet),
    Pqn(NormMlp),
}

/// The network of `init` (a policy of `kind` trained on the same game with at most as many
/// pursuers) grown to `scenario`'s observation, checked against the learner `config` builds;
/// `origin` names the file in errors.
pub fn warm_network(
    kind: LearnerKind,
    config: &LearnerConfig,
    scenario: &Scenario,
    init: &PolicyFile,
    origin: &str,
) -> Result<WarmNetwork, LearnerError> {
    init.expect_learner(kind, origin)?;
    let refuse = |message: String| LearnerError::WarmStart {
        path: origin.to_string(),
        message,
    };
    let from = init.facts.pursuers;
    if from > scenario.pursuers {
        return Err(refuse(format!(
            "the policy plays against {from} pursuers; a warm start goes to as many or more, and `{}` has {}",
            scenario.name, scenario.pursuers
        )));
    }
    // The policy is checked against the game it was trained on: this scenario with its
    // pursuer count, so every other fact (layout, time, actions) must match as any load's does.
    let source = scenario
        .with_pursuers(from)
        .map_err(|e| refuse(e.to_string()))?;
    let o = &scenario.observation;
    let columns = observation_columns(
        o.layout,
        o.time_aware,
        o.start_margin,
        from,
        scenario.pursuers,
    );
    let inputs = scenario.observation_size();
    let fits = |got: &[usize], need: Vec<usize>| {
        if got == need.as_slice() {
            Ok(())
        } else {
            Err(refuse(format!(
                "network is {got:?}, the settings and scenario need {need:?}"
            )))
        }
    };
    match kind {
        LearnerKind::Pqn => {
            let (_, net) = decode_pqn(init, &source, origin)?;
            let mut params = net.to_params();
            params.mlp = grow_inputs(&params.mlp, &columns);
            let net = NormMlp::from_params(&params).map_err(refuse)?;
            fits(net.sizes(), config.pqn.check()?.sizes(inputs))?;
            Ok(WarmNetwork::Pqn(net))
        }
        LearnerKind::Dqn => {
            let (_, online) = decode_dqn(init, &source, origin)?;
            let dqn = config.dqn.check()?;
            if online.is_layer_norm() != dqn.layer_norm {
                return Err(refuse(format!(
                    "the policy's network {} a LayerNorm and these settings have dqn.layer_norm = {}",
                    if online.is_layer_norm() { "has" } else { "has no" },
                    dqn.layer_norm
                )));
            }
            // The normalisation acts on hidden units, which a grown input leaves as they were.
            let grown = match online.to_params() {
                QNetParams::Plain(p) => QNetParams::Plain(grow_inputs(&p, &columns)),
                QNetParams::Norm(mut p) => {
                    p.mlp = grow_inputs(&p.mlp, &columns);
                    QNetParams::Norm(p)
                }
            };
            let online = QNet::from_params(&grown).map_err(refuse)?;
            fits(online.sizes(), dqn.sizes(inputs))?;
            Ok(WarmNetwork::Dqn(online))
        }
        LearnerKind::Qtable => Err(refuse(
            "a warm start applies to the dqn and pqn learners, whose networks it copies".into(),
        )),
    }
}

/// A learner of `kind` for `scenario` whose network starts as [`warm_network`]'s. A learner
/// draws only its first weights at construction (exploration and replay draw from the run's
/// seeded streams, `sim::seeds`), so no seed is needed here.
pub fn build_warm_learner(
    kind: LearnerKind,
    config: &LearnerConfig,
    scenario: &Scenario,
    init: &PolicyFile,
    origin: &str,
) -> Result<Box<dyn Learner>, LearnerError> {
    Ok(match warm_network(kind, config, scenario, init, origin)? {
        WarmNetwork::Pqn(net) => {
            // The weights drawn from seed 0 are replaced at once.
            let mut learner = Pqn::new(&config.pqn, scenario.observation_size(), 0)?;
            learner
                .start_from(net)
                .map_err(|message| LearnerError::WarmStart {
                    path: origin.to_string(),
                    message,
                })?;
            Box::new(learner)
        }
        WarmNetwork::Dqn(online) => Box::new(Dqn::with_q_network(config.dqn.clone(), online)?),
    })
}

/// A DQN for `scenario` held towards the guide `guide` (`learn::dqn::guide`, named `origin` in
/// errors), its network [`warm_network`]'s of `start` when there is one, else drawn from `seed`.
pub fn build_guided_dqn(
    config: &LearnerConfig,
    scenario: &Scenario,
    seed: u64,
    start: Option<(&PolicyFile, &str)>,
    guide: (QNet, QHead),
    origin: &str,
) -> Result<Box<dyn Learner>, LearnerError> {
    let mut dqn = match start {
        Some((file, from)) => match warm_network(LearnerKind::Dqn, config, scenario, file, from)? {
            WarmNetwork::Dqn(online) => Dqn::with_q_network(config.dqn.clone(), online)?,
            WarmNetwork::Pqn(_) => unreachable!("a dqn warm start is a dqn network"),
        },
        None => Dqn::new(config.dqn.clone(), scenario.observation_size(), seed)?,
    };
    let (net, head) = guide;
    dqn.set_guide(net, head).map_err(|message| {
        LearnerError::Policy(PolicyError::Decode {
            path: origin.to_string(),
            message,
        })
    })?;
    Ok(Box::new(dqn))
}

/// `params` with its first layer reading input `j` through the old input `columns[j]`'s
/// weights, or zero weights where `columns[j]` is `None` (weights are column-major, one column
/// of `sizes[1]` entries per input).
fn grow_inputs(params: &MlpParams, columns: &[Option<usize>]) -> MlpParams {
    let rows = params.sizes[1];
    let old = &params.weights[0];
    let mut first = Vec::with_capacity(rows * columns.len());
    for column in columns {
        match column {
            Some(c) => first.extend_from_slice(&old[c * rows..(c + 1) * rows]),
            None => first.extend(std::iter::repeat_n(0.0, rows)),
        }
    }
    let mut grown = params.clone();
    grown.sizes[0] = columns.len();
    grown.weights[0] = first;
    grown
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::policy::{Provenance, ScenarioFacts};
    use crate::learn::nn::mlp::padded_zeros;
    use crate::learn::nn::norm_mlp::NormWorkspace;
    use crate::learn::presets::Preset;
    use crate::scenario::ObservationLayout;
    use crate::sim::{Env, World};

    use crate::scenario::with_observation as scenario;

    fn small_pqn() -> LearnerConfig {
        let mut c = LearnerConfig::preset(Preset::Tuned, Scenario::load("slow-3").unwrap().regime);
        c.pqn.hidden = vec![16, 16];
        c.pqn.envs = 4;
        c
    }

    fn q_values(net: &NormMlp, observation: &[f32]) -> Vec<f32> {
        let mut input = padded_zeros(net.n_inputs(), 1);
        input.col_as_slice_mut(0).copy_from_slice(observation);
        let mut ws = NormWorkspace::new(net, 1);
        net.forward(input.as_ref(), &mut ws);
        (0..net.n_outputs()).map(|a| ws.output()[(a, 0)]).collect()
    }

    fn encode(s: &Scenario, world: &World) -> Vec<f32> {
        let mut out = vec![0.0; s.observation_size()];
        Env::new(s).observation_spec().encode(world, &mut out);
        out
    }

    #[test]
    fn the_columns_of_a_grown_observation_are_the_encoders_sections() {
        // Relative layout, 3 -> 4 pursuers, margins and time: the evader's 6 entries, 3 x 4
        // pursuer entries (6..18), 4 new, 3 margins (18..21), 1 new, the time (21).
        let c = observation_columns(ObservationLayout::Relative, true, true, 3, 4);
        let mut want: Vec<Option<usize>> = (0..18).map(Some).collect();
        want.extend([None; 4]);
        want.extend([Some(18), Some(19), Some(20), None, Some(21)]);
        assert_eq!(c, want);
        // Eq. 19's layout without options: 4 evader entries, then the pursuers by index.
        let c = observation_columns(ObservationLayout::Paper, false, false, 2, 3);
        assert_eq!(
            c,
            [(0..12).map(Some).collect::<Vec<_>>(), vec![None; 4]].concat()
        );
        // The same count keeps every column.
        let c = observation_columns(ObservationLayout::Relative, true, false, 4, 4);
        assert_eq!(c, (0..23).map(Some).collect::<Vec<_>>());
    }

    /// The grown network on a 4-pursuer world gives the Q-values the 3-pursuer network gives
    /// on the same world without its farthest pursuer (relative layout: nearest first) or its
    /// last one (eq. 19's layout: by index), with every observation option.
    #[test]
    fn a_grown_pqn_plays_as_the_smaller_game_against_the_nearest_pursuers() {
        let config = small_pqn();
        for layout in [ObservationLayout::Relative, ObservationLayout::Paper] {
            for (time_aware, start_margin) in [(false, false), (true, false), (true, true)] {
                let small = scenario(layout, time_aware, start_margin, 3);
                let large = scenario(layout, time_aware, start_margin, 4);
                let learner = Pqn::new(&config.pqn, small.observation_size(), 7).unwrap();
                let file = learner.policy(ScenarioFacts::of(&small), Provenance::default());
                let WarmNetwork::Pqn(grown) =
                    warm_network(LearnerKind::Pqn, &config, &large, &file, "small.bin").unwrap()
                else {
                    panic!("a PQN policy grows into a PQN network");
                };
                assert_eq!(grown.n_inputs(), large.observation_size());
                let mut env = Env::new(&large);
                for seed in 0..20 {
                    env.reset(seed);
                    // Some steps in, so the velocities and the time are not the start's.
                    for k in 0..(seed * 7) % 60 {
                        if env.is_done() {
                            break;
                        }
                        env.step(crate::sim::Action::from_index(k as usize % 5));
                    }
                    let world = *env.world();
                    let mut distances = [0.0; crate::scenario::MAX_PURSUERS];
                    world.distances(&mut distances);
                    let dropped = match layout {
                        ObservationLayout::Relative => (0..4)
                            .max_by(|&a, &b| distances[a].total_cmp(&distances[b]))
                            .unwrap(),
                        ObservationLayout::Paper => 3,
                    };
                    let kept: Vec<_> = (0..4)
                        .filter(|&i| i != dropped)
                        .map(|i| world.pursuers()[i])
                        .collect();
                    let mut fewer = World::new(world.evader, &kept);
                    fewer.time = world.time;
                    let q_large = q_values(&grown, &encode(&large, &world));
                    let q_small = q_values(learner.network(), &encode(&small, &fewer));
                    for (a, b) in q_large.iter().zip(&q_small) {
                        assert!((a - b).abs() <= 1e-5 * (1.0 + b.abs()), "{layout:?} {time_aware} {start_margin} seed {seed}: {q_large:?} vs {q_small:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn a_warm_start_refuses_fewer_pursuers_another_learner_and_another_width() {
        let config = small_pqn();
        let small = scenario(ObservationLayout::Relative, false, false, 3);
        let large = scenario(ObservationLayout::Relative, false, false, 4);
        let learner = Pqn::new(&config.pqn, large.observation_size(), 7).unwrap();
        let file = learner.policy(ScenarioFacts::of(&large), Provenance::default());
        let refusal = |kind, config: &LearnerConfig, s: &Scenario| {
            warm_network(kind, config, s, &file, "p.bin")
                .err()
                .expect("refused")
                .to_string()
        };
        let fewer = refusal(LearnerKind::Pqn, &config, &small);
        assert!(
            fewer.contains("p.bin") && fewer.contains("plays against 4 pursuers"),
            "{fewer}"
        );
        let other = refusal(LearnerKind::Dqn, &config, &large);
        assert!(
            other.contains("`pqn`") && other.contains("`dqn`"),
            "{other}"
        );
        let mut wider = config.clone();
        wider.pqn.hidden = vec![32, 32];
        let width = refusal(LearnerKind::Pqn, &wider, &large);
        assert!(
            width.contains("[22, 16, 16, 5]") && width.contains("[22, 32, 32, 5]"),
            "{width}"
        );
        let time = scenario(ObservationLayout::Relative, true, false, 4);
        let facts = refusal(LearnerKind::Pqn, &config, &time);
        assert!(facts.contains("time-aware"), "{facts}");
    }
}
