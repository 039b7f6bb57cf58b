//! The DQN with Munchausen targets (`dqn.munchausen`): one update is the soft, bonus-carrying
//! target computed by hand; checkpoints continue bit for bit; settings are checked where they
//! are read.

use evasion::agents::{Agent, Transition};
use evasion::learn::dqn::agent::{Dqn, DqnConfig};
use evasion::learn::dqn::munchausen::MunchausenConfig;
use evasion::learn::nn::mlp::Mlp;
use evasion::learn::presets::LearnerConfig;
use evasion::sim::Action;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::dqn::{continues_bit_identically_from, one_sample_updates};

/// A one-layer net (Q = W s, 2 inputs, 5 actions) with row a of W = (a, -a) / 10.
fn graded_net() -> Mlp {
    let mut net = Mlp::zeros(&[2, 5]).unwrap();
    for a in 0..5 {
        net.weight_mut(0)[(a, 0)] = a as f32 / 10.0;
        net.weight_mut(0)[(a, 1)] = -(a as f32) / 10.0;
    }
    net
}

fn munchausen(temperature: f32) -> DqnConfig {
    DqnConfig {
        munchausen: Some(MunchausenConfig {
            scale: 0.9,
            temperature,
            log_policy_floor: -1.0,
        }),
        ..one_sample_updates(vec![])
    }
}

/// `tau ln sum_a exp(q_a / tau)`: the soft value `sum_a pi_a (q_a - tau ln pi_a)` of a Boltzmann
/// policy, in its closed form (not the form the learner computes).
fn soft_max(q: &[f64], tau: f64) -> f64 {
    tau * q.iter().map(|v| (v / tau).exp()).sum::<f64>().ln()
}

/// One update on a batch of one, MSE loss: the loss is `(Q(s, a) - y)^2` with the Munchausen
/// target of the (initial) target network. At s = (1, 2) the values are -0.1 a; at s' = (3, 1)
/// they are 0.2 a. Taking action 2 at s, whose scaled log-policy is below tau l0, gets the
/// clipped bonus; taking action 0 (the preferred one) gets its own log-policy.
#[test]
fn one_update_is_the_munchausen_target_by_hand() {
    let tau = 0.1f64;
    let (s, s2) = ([1.0f32, 2.0], [3.0f32, 1.0]);
    let q_now: Vec<f64> = (0..5).map(|a| -0.1 * a as f64).collect();
    let q_next: Vec<f64> = (0..5).map(|a| 0.2 * a as f64).collect();
    let log_pi = |a: usize| q_now[a] - soft_max(&q_now, tau);
    let floor = -1.0;
    for (action, bonus) in [
        (Action::from_index(2), 0.9 * tau * floor),
        (Action::from_index(0), 0.9 * log_pi(0)),
    ] {
        assert!(log_pi(2) < -tau && log_pi(0) > -tau, "the two cases differ");
        let mut dqn = Dqn::with_network(munchausen(tau as f32), graded_net()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let report = dqn.learn(
            &Transition {
                observation: &s,
                action,
                reward: 1.0,
                next_observation: &s2,
                terminated: false,
                truncated: false,
            },
            &mut rng,
        );
        let y = 1.0 + bonus + 0.9 * soft_max(&q_next, tau);
        let delta = q_now[action.index()] - y;
        let loss = report.td_loss.expect("an update ran");
        assert!(
            (loss - delta * delta).abs() < 1e-5,
            "{action:?}: loss {loss}, by hand {}",
            delta * delta
        );
        // Not eq. 14's target: r + omega max_a' Q(s', a') = 1.72.
        let plain = q_now[action.index()] - 1.72;
        assert!((loss - plain * plain).abs() > 1e-2, "{loss}");
    }
}

/// A run stopped and resumed from its checkpoint continues bit for bit with Munchausen targets
/// (on the LayerNorm network and a dueling head, with n-step returns of held decisions).
#[test]
fn munchausen_checkpoint_restore_continues_bit_identically() {
    continues_bit_identically_from(
        DqnConfig {
            munchausen: Some(MunchausenConfig::default()),
            learning_starts: 200,
            ..DqnConfig::default()
        },
        1500,
    );
    continues_bit_identically_from(
        DqnConfig {
            munchausen: Some(MunchausenConfig {
                temperature: 1.0,
                ..MunchausenConfig::default()
            }),
            layer_norm: true,
            dueling: true,
            decision_interval: 2,
            n_step: 3,
            learning_starts: 200,
            ..DqnConfig::default()
        },
        1333,
    );
}

/// The default writes no `munchausen` key; a `[dqn.munchausen]` table sets its keys over the
/// defaults and round-trips; an unknown key, an impossible value and Double DQN beside it are
/// refused naming the key.
#[test]
fn munchausen_settings_are_checked() {
    assert!(!toml::to_string(&DqnConfig::default())
        .unwrap()
        .contains("munchausen"));
    let settings =
        LearnerConfig::from_toml("[dqn.munchausen]\ntemperature = 2.5\n", "c.toml").unwrap();
    let m = settings.dqn.munchausen.clone().expect("the table is read");
    assert_eq!(
        m,
        MunchausenConfig {
            temperature: 2.5,
            ..MunchausenConfig::default()
        }
    );
    let text = toml::to_string(&settings.dqn.clone()).unwrap();
    let back: DqnConfig = toml::from_str(&text).unwrap();
    assert_eq!(back.munchausen, Some(m));

    let err = |text: &str| {
        LearnerConfig::from_toml(text, "c.toml")
            .unwrap_err()
            .to_string()
    };
    let e = err("[dqn.munchausen]\nalpha = 0.9\n");
    assert!(e.contains("line 2") && e.contains("alpha"), "{e}");
    let e = err("[dqn.munchausen]\ntemperature = -1.0\n");
    assert!(
        e.contains("dqn.munchausen.temperature must be > 0, got -1"),
        "{e}"
    );
    let e = err("[dqn]\ndouble_dqn = true\n[dqn.munchausen]\n");
    assert!(
        e.contains("dqn.double_dqn cannot be combined with dqn.munchausen"),
        "{e}"
    );
}
