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
        (decision.end, decision.discount),
        (End::Truncated, f64::from(0.9f32).powi(2) as f32)
    );
    assert_eq!(decision.next_value, value(&pqn.net, &last));
    assert_ne!(decision.next_value, value(&pqn.net, &next_episode));
    assert!(!pqn.rollout.is_awaiting(0));
}

/// An episode cut short inside a decision drops that decision (`learn::held`), and the decision
/// before it, whole and bootstrapped from the state the dropped one was taken on, becomes the
/// episode's last: it lends no lambda of the next episode's return (`returns`).
#[test]
fn a_truncation_that_drops_a_decision_ends_the_episode_at_the_one_before() {
    let mut pqn = one_game();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let obs = [
        [0.1, 0.2, 0.3],
        [0.4, -0.2, 0.1],
        [0.5, -0.4, 0.9],
        [0.2, 0.0, -0.3],
    ];
    let mut action = [Action::Idle];
    // Two steps make the first decision whole; the third, truncated, is the second decision's
    // first and drops it.
    for (step, truncated) in [(0, false), (1, false), (2, true)] {
        pqn.act_envs(&obs[step], &mut action, &mut rng);
        let t = Transition {
            observation: &obs[step],
            action: action[0],
            reward: 1.0,
            next_observation: &obs[step + 1],
            terminated: false,
            truncated,
        };
        pqn.learn_env(0, &t, &mut rng);
    }
    let slots: Vec<usize> = pqn.rollout.slots().collect();
    assert_eq!(slots.len(), 1, "the cut-short decision is dropped");
    let decision = pqn.rollout.decision(slots[0]);
    assert_eq!(decision.end, End::Truncated);
    assert_eq!(decision.next_value, value(&pqn.net, &obs[2]));
    assert!(!pqn.rollout.is_awaiting(0));
}
