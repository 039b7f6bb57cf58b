//! PQN's traps, on one game stepped by hand.

use super::*;

const OBS_DIM: usize = 3;

/// One game, decisions held k = 2 steps, greedy from the start.
fn one_game() -> Pqn {
    let config = PqnConfig {
        envs: 1,
        rollout_steps: 8,
        minibatches: 1,
        hidden: vec![8, 8],
        epsilon_start: 0.0,
        epsilon_end: 0.0,
        decision_interval: 2,
        ..PqnConfig::default()
    };
    Pqn::new(&config, OBS_DIM, 11).unwrap()
}

/// max_a Q of `observation` by a pass of its own.
fn value(net: &NormMlp, observation: &[f32]) -> f32 {
    let mut input = crate::learn::nn::mlp::padded_zeros(OBS_DIM, 1);
    input.col_as_slice_mut(0).copy_from_slice(observation);
    let mut ws = NormWorkspace::new(net, 1);
    net.forward(input.as_ref(), &mut ws);
    let q = ws.output();
    max(q.col(0).try_as_col_major().unwrap().as_slice())
}

/// A decision truncated at its k-th step is whole: it bootstraps from that step's own next
/// observation, not from the next episode's first state, which the game decides on next after
/// the auto-reset.
#[test]
fn a_decision_truncated_at_its_kth_step_bootstraps_from_its_own_next_state() {
    let mut pqn = one_game();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (first, middle, last) = ([0.1, 0.2, 0.3], [0.4, -0.2, 0.1], [0.5, -0.4, 0.9]);
    let next_episode = [-1.0, 2.0, 0.0];
    let mut action = [Action::Idle];
    for (observation, next, truncated) in [(first, middle, false), (middle, last, true)] {
        pqn.act_envs(&observation, &mut action, &mut rng);
        let t = Transition {
            observation: &observation,
            action: action[0],
            reward: 1.0,
            next_observation: &next,
            terminated: false,
            truncated,
        };
        pqn.learn_env(0, &t, &mut rng);
    }
    pqn.act_envs(&next_episode, &mut action, &mut rng);
    let slot = pqn.rollout.slots().next().expect("the decision finished");
    let decision = pqn.rollout.decision(slot);
    assert_eq!(
        (decision.terminal, decision.discount),
        (false, f64::from(0.9f32).powi(2) as f32)
    );
    assert_eq!(decision.next_value, value(&pqn.net, &last));
    assert_ne!(decision.next_value, value(&pqn.net, &next_episode));
    assert!(!pqn.rollout.is_awaiting(0));
}
