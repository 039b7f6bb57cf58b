//! The DQN with quantile targets (`dqn.quantile`, QR-DQN): one update is the quantile Huber loss
//! computed by hand; checkpoints continue bit for bit; a policy plays the same from every loader;
//! settings are checked where they are read.

use evasion::agents::policy::{PolicyFile, Provenance, ScenarioFacts};
use evasion::agents::{ActMode, Agent, Transition};
use evasion::learn::dqn::agent::{Dqn, DqnConfig, GreedyDqn};
use evasion::learn::dqn::quantile::QuantileConfig;
use evasion::learn::nn::mlp::Mlp;
use evasion::learn::presets::LearnerConfig;
use evasion::scenario::Scenario;
use evasion::sim::Action;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::dqn::{continues_bit_identically_from, one_sample_updates};
use crate::support::greedy_alike::greedy_player_and_learner_agree;

fn quantiles(count: usize) -> Option<QuantileConfig> {
    Some(QuantileConfig {
        count,
        ..QuantileConfig::default()
    })
}

/// One update on a one-layer net of 2 inputs and 5 actions of 2 quantiles (output `2a + i` is
/// quantile i of action a), batch 1, by hand. Row `2a + i` of W is `(a + i, -a) / 10`, so at
/// s = (1, 2) the quantiles are `(i - a) / 10` and at s' = (3, 1) they are `(2a + 3i) / 10`,
/// whose means are largest at a = 4: the targets are `1 + 0.9 (0.8, 1.1) = (1.72, 1.99)`.
#[test]
fn one_update_is_the_quantile_loss_by_hand() {
    let mut net = Mlp::zeros(&[2, 10]).unwrap();
    for a in 0..5 {
        for i in 0..2 {
            net.weight_mut(0)[(2 * a + i, 0)] = (a + i) as f32 / 10.0;
            net.weight_mut(0)[(2 * a + i, 1)] = -(a as f32) / 10.0;
        }
    }
    let config = DqnConfig {
        quantile: quantiles(2),
        ..one_sample_updates(vec![])
    };
    let mut dqn = Dqn::with_network(config, net).unwrap();
    let (s, s2) = ([1.0f32, 2.0], [3.0f32, 1.0]);
    let mut q = [0.0f32; 5];
    dqn.q_values(&s, &mut q);
    assert!(
        (q[2] + 0.15).abs() < 1e-6,
        "Q is the quantiles' mean: {q:?}"
    );
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let report = dqn.learn(
        &Transition {
            observation: &s,
            action: Action::from_index(2),
            reward: 1.0,
            next_observation: &s2,
            terminated: false,
            truncated: false,
        },
        &mut rng,
    );
    // Action 2's quantiles at s: theta = (-0.2, -0.1). Every u = T_k - theta_i is above kappa =
    // 1, so the Huber loss is u - 1/2 and each quantile's weight is its tau (1/4, 3/4):
    // theta_1: 1/4 (1.42 + 1.69) / 2; theta_2: 3/4 (1.32 + 1.59) / 2.
    let want = 0.25 * (1.42 + 1.69) / 2.0 + 0.75 * (1.32 + 1.59) / 2.0;
    let loss = report.td_loss.expect("an update ran");
    assert!((loss - want).abs() < 1e-5, "loss {loss} against {want}");
    assert!((report.q_mean.unwrap() + 0.15).abs() < 1e-6);
    // Both quantiles are below every target: their gradients are negative, so Adam's first step
    // moves rows 4 and 5 up by lr along sign(s) = (+, +), and no other row.
    let net = dqn.network().linear();
    for row in 0..10 {
        let (a, i) = (row / 2, row % 2);
        let start = [(a + i) as f32 / 10.0, -(a as f32) / 10.0];
        let moved = if a == 2 { 0.01 } else { 0.0 };
        for (col, &w) in start.iter().enumerate() {
            assert!(
                (net.weight(0)[(row, col)] - (w + moved)).abs() < 1e-6,
                "W[{row}, {col}]"
            );
        }
        assert!((net.bias(0)[row] - moved).abs() < 1e-6, "b[{row}]");
    }
}

/// A terminated transition's targets are its reward, for every quantile: from zero weights the
/// loss of reward 1 is `sum_i tau_i (1 - 1/2)` = 1/2 over two quantiles (each u = 1 sits at the
/// Huber threshold).
#[test]
fn a_terminated_transition_does_not_bootstrap() {
    let config = DqnConfig {
        quantile: quantiles(2),
        ..one_sample_updates(vec![])
    };
    let mut dqn = Dqn::with_network(config, Mlp::zeros(&[2, 10]).unwrap()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let report = dqn.learn(
        &Transition {
            observation: &[1.0, 2.0],
            action: Action::from_index(0),
            reward: 1.0,
            next_observation: &[3.0, 1.0],
            terminated: true,
            truncated: false,
        },
        &mut rng,
    );
    assert!((report.td_loss.unwrap() - 0.5).abs() < 1e-6);
}

/// A run stopped and resumed from its checkpoint continues bit for bit with quantile targets (and
/// on the LayerNorm network with Double DQN's choice, n-step returns of held decisions and an
/// averaged policy).
#[test]
fn quantile_checkpoint_restore_continues_bit_identically() {
    continues_bit_identically_from(
        DqnConfig {
            quantile: quantiles(8),
            learning_starts: 200,
            ..DqnConfig::default()
        },
        1500,
    );
    continues_bit_identically_from(
        DqnConfig {
            quantile: quantiles(5),
            layer_norm: true,
            double_dqn: true,
            decision_interval: 2,
            n_step: 3,
            policy_average: Some(0.01),
            learning_starts: 200,
            ..DqnConfig::default()
        },
        1333,
    );
}

/// A quantile policy file names the setting and plays the same actions (and Q-values, the
/// quantiles' means) from the learner, from `GreedyDqn` and from the loader `eval`, `watch` and
/// Python use; read without the setting, its payload is refused.
#[test]
fn a_quantile_policy_plays_the_same_from_every_loader() {
    let s = Scenario::load("slow-3").unwrap();
    let config = DqnConfig {
        quantile: quantiles(4),
        layer_norm: true,
        policy_average: Some(0.01),
        learning_starts: 500,
        ..DqnConfig::default()
    };
    let mut trainer = evasion::learn::train::Trainer::new(
        &s,
        Box::new(Dqn::new(config, s.observation_size(), 4).unwrap()),
        4,
    );
    for _ in 0..3000 {
        trainer.step();
    }
    let file = trainer
        .learner
        .policy(ScenarioFacts::of(&s), Provenance::default());
    let file = PolicyFile::from_bytes(&file.to_bytes(), "mem").unwrap();
    assert!(file.settings.contains("[quantile]"), "{}", file.settings);
    let mut agent = evasion::learn::registry::agent_from_policy(&file, &s, "p.bin").unwrap();
    let distinct = greedy_player_and_learner_agree(&file, &s, 4, 150, |percept, a, _, rng| {
        assert_eq!(a, agent.act(percept, ActMode::Greedy, rng));
    });
    assert!(distinct.len() >= 2, "one action only: {distinct:?}");

    let mut plain = file.clone();
    let at = plain.settings.find("[quantile]").unwrap();
    plain.settings.truncate(at);
    let err = GreedyDqn::from_policy(&plain, &s, "p.bin")
        .err()
        .expect("a quantile network read as a plain one")
        .to_string();
    assert!(err.contains("5 outputs"), "{err}");
}

/// The default writes no `quantile` key; a `[dqn.quantile]` table sets its keys over the
/// defaults and round-trips; an unknown key, an impossible value and the options it cannot be
/// combined with are refused naming the key.
#[test]
fn quantile_settings_are_checked() {
    assert!(!toml::to_string(&DqnConfig::default())
        .unwrap()
        .contains("quantile"));
    let settings = LearnerConfig::from_toml("[dqn.quantile]\ncount = 16\n", "c.toml").unwrap();
    let q = settings.dqn.quantile.clone().expect("the table is read");
    assert_eq!(
        q,
        QuantileConfig {
            count: 16,
            kappa: 1.0
        }
    );
    let text = toml::to_string(&settings.dqn.clone()).unwrap();
    let back: DqnConfig = toml::from_str(&text).unwrap();
    assert_eq!(back.quantile, Some(q));

    let err = |text: &str| {
        LearnerConfig::from_toml(text, "c.toml")
            .unwrap_err()
            .to_string()
    };
    let e = err("[dqn.quantile]\nquantiles = 8\n");
    assert!(e.contains("line 2") && e.contains("quantiles"), "{e}");
    let e = err("[dqn.quantile]\ncount = 1\n");
    assert!(
        e.contains("dqn.quantile.count must be in 2..=256, got 1"),
        "{e}"
    );
    let e = err("[dqn.quantile]\nkappa = 0.0\n");
    assert!(e.contains("dqn.quantile.kappa must be > 0, got 0"), "{e}");
    for (beside, key) in [
        ("dueling = true\n", "dueling"),
        ("[dqn.munchausen]\n", "munchausen"),
        ("[dqn.prioritized]\n", "prioritized"),
    ] {
        let text = if beside.starts_with('[') {
            format!("[dqn.quantile]\n{beside}")
        } else {
            format!("[dqn]\n{beside}[dqn.quantile]\n")
        };
        let e = err(&text);
        assert!(
            e.contains(&format!("dqn.{key} cannot be combined with dqn.quantile")),
            "{text}: {e}"
        );
    }
}

/// A learner whose settings ask for quantiles is built with `count` outputs an action, and is
/// refused a network of another width (as a warm start of a plain policy would give it).
#[test]
fn a_network_of_the_wrong_width_is_refused() {
    let config = DqnConfig {
        quantile: quantiles(4),
        ..DqnConfig::default()
    };
    let s = Scenario::load("slow-3").unwrap();
    let dqn = Dqn::new(config.clone(), s.observation_size(), 1).unwrap();
    assert_eq!(dqn.network().n_outputs(), 20);
    let err = Dqn::with_network(config, Mlp::zeros(&[2, 5]).unwrap())
        .err()
        .expect("5 outputs for 5 actions of 4 quantiles")
        .to_string();
    assert_eq!(
        err,
        "dqn.quantile needs a network of 20 outputs (5 actions of 4), got 5"
    );
}
