//! The DQN on the LayerNorm network (`dqn.layer_norm`): one update is eq. 14 stepped through
//! the network PQN trains with PQN's pair of optimisers; checkpoints continue bit for bit; a
//! policy plays the same from every loader; impossible settings and mismatched files are refused.

use evasion::agents::policy::{LearnerKind, PolicyFile, Provenance, ScenarioFacts};
use evasion::agents::{ActMode, Agent, Learner, Transition};
use evasion::learn::dqn::agent::{Dqn, DqnConfig, GreedyDqn};
use evasion::learn::dqn::net::{QNet, QNetParams};
use evasion::learn::nn::adam::{Adam, AdamConfig};
use evasion::learn::nn::norm_mlp::{NormGradients, NormMlp, NormMlpParams, NormWorkspace};
use evasion::learn::presets::{LearnerConfig, Preset};
use evasion::scenario::Scenario;
use evasion::sim::Action;
use faer::Mat;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::dqn::{continues_bit_identically_from, one_sample_updates};
use crate::support::greedy_alike::greedy_player_and_learner_agree;

/// A 2-3-5 LayerNorm network with gains and shifts away from their start (1 and 0).
fn small_norm_net() -> NormMlp {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let net = NormMlp::new(&[2, 3, 5], &mut rng).unwrap();
    let mut p = net.to_params();
    p.norm = vec![vec![1.2, 0.7, -0.4], vec![0.1, -0.3, 0.25]];
    NormMlp::from_params(&p).unwrap()
}

/// One update on a batch of one equals eq. 14 computed by hand on the same network: the target
/// `r + omega max_a' Q(s', a')` from the (initial) target network, the MSE gradient `2 delta` on
/// the taken action, the network's backward pass, and one step of Adam over the linear layers
/// and one over the gains and shifts, as PQN steps them. Every parameter is compared bit for
/// bit, and the gains and shifts must have moved.
#[test]
fn one_update_is_eq_14_on_the_layer_norm_network() {
    let start = small_norm_net();
    let config = DqnConfig {
        layer_norm: true,
        ..one_sample_updates(vec![3])
    };
    let mut dqn = Dqn::with_q_network(config, QNet::Norm(start.clone())).unwrap();
    let (s, s2) = ([0.5f32, -1.5], [2.0f32, 0.25]);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let report = dqn.learn(
        &Transition {
            observation: &s,
            action: Action::from_index(3),
            reward: 1.0,
            next_observation: &s2,
            terminated: false,
            truncated: false,
        },
        &mut rng,
    );

    // By hand, with the network's own passes.
    let mut ws = NormWorkspace::new(&start, 1);
    let column = |x: &[f32]| Mat::from_fn(2, 1, |i, _| x[i]);
    start.forward(column(&s2).as_ref(), &mut ws);
    let max_next = (0..5)
        .map(|a| ws.output()[(a, 0)])
        .fold(f32::NEG_INFINITY, f32::max);
    let y = 1.0 + 0.9 * max_next;
    start.forward(column(&s).as_ref(), &mut ws);
    let delta = ws.output()[(3, 0)] - y;
    let mut d_q = Mat::<f32>::zeros(5, 1);
    d_q[(3, 0)] = 2.0 * delta;
    let mut grads = NormGradients::new(&start);
    start.backward(&mut ws, d_q.as_ref(), &mut grads);
    let adam_config = AdamConfig {
        learning_rate: 0.01,
        ..AdamConfig::default()
    };
    let mut adam = Adam::new(start.linear(), adam_config);
    let mut adam_norm = Adam::for_tensors(&start.norm_lengths(), adam_config);
    let mut by_hand = start.clone();
    by_hand.step(&mut adam, &mut adam_norm, &grads);

    let loss = report.td_loss.expect("an update ran");
    assert!(
        (loss - f64::from(delta * delta)).abs() < 1e-6,
        "{loss} vs {}",
        delta * delta
    );
    let QNet::Norm(learned) = dqn.network() else {
        panic!("a LayerNorm learner holds a LayerNorm network")
    };
    assert_eq!(learned.to_params(), by_hand.to_params());
    // Adam's first step moves every parameter with a gradient by about lr; the normalisation's
    // too (its gradients are not all zero).
    let (before, after) = (start.to_params().norm, learned.to_params().norm);
    let moved = before
        .iter()
        .flatten()
        .zip(after.iter().flatten())
        .filter(|(a, b)| (*a - *b).abs() > 1e-3)
        .count();
    assert!(moved >= 3, "{before:?} -> {after:?}");
}

fn layer_norm(config: DqnConfig) -> DqnConfig {
    DqnConfig {
        layer_norm: true,
        learning_starts: 200,
        ..config
    }
}

/// A run stopped and resumed from its checkpoint continues bit for bit: online, target and
/// averaged networks' gains and shifts, and their optimiser, are in the checkpoint.
#[test]
fn layer_norm_checkpoint_restore_continues_bit_identically() {
    continues_bit_identically_from(layer_norm(DqnConfig::default()), 1500);
    continues_bit_identically_from(
        layer_norm(DqnConfig {
            dueling: true,
            policy_average: Some(0.01),
            polyak_tau: Some(0.05),
            decision_interval: 2,
            n_step: 3,
            ..DqnConfig::default()
        }),
        1333,
    );
}

fn trained(config: DqnConfig, steps: usize) -> (Scenario, Box<dyn Learner>) {
    let s = Scenario::load("slow-3").unwrap();
    let mut trainer = evasion::learn::train::Trainer::new(
        &s,
        Box::new(Dqn::new(config, s.observation_size(), 4).unwrap()),
        4,
    );
    for _ in 0..steps {
        trainer.step();
    }
    (s, trainer.learner)
}

/// A LayerNorm policy file names the setting, holds a LayerNorm network's payload (the averaged
/// one, trained: its gains have moved), and plays the same actions from the learner, from
/// `GreedyDqn` and from the loader `eval`, `watch` and Python use; read with the setting
/// flipped, it is refused.
#[test]
fn a_layer_norm_policy_plays_the_same_from_every_loader() {
    let config = layer_norm(DqnConfig {
        dueling: true,
        policy_average: Some(0.01),
        ..DqnConfig::default()
    });
    let (s, learner) = trained(config, 3000);
    let file = learner.policy(ScenarioFacts::of(&s), Provenance::default());
    let file = PolicyFile::from_bytes(&file.to_bytes(), "mem").unwrap();
    assert!(
        file.settings.contains("layer_norm = true"),
        "{}",
        file.settings
    );
    let params: NormMlpParams = bincode::deserialize(&file.payload).unwrap();
    assert!(params.norm[0].iter().any(|&g| g != 1.0), "gains untrained");

    let mut agent = evasion::learn::registry::agent_from_policy(&file, &s, "p.bin").unwrap();
    let distinct = greedy_player_and_learner_agree(&file, &s, 4, 150, |percept, a, _, rng| {
        assert_eq!(a, agent.act(percept, ActMode::Greedy, rng));
    });
    assert!(distinct.len() >= 2, "one action only: {distinct:?}");

    let mut flipped = file.clone();
    flipped.settings = flipped.settings.replace("layer_norm = true\n", "");
    let err = GreedyDqn::from_policy(&flipped, &s, "p.bin")
        .err()
        .expect("a LayerNorm payload read as a plain network")
        .to_string();
    assert!(err.contains("dqn.layer_norm"), "{err}");
}

/// The default writes no `layer_norm` key (policy settings read and write as before); a
/// LayerNorm with nothing or one unit to normalise is refused naming the key; a checkpoint of
/// one kind of network is refused by settings of the other, both ways.
#[test]
fn layer_norm_settings_and_checkpoints_are_checked() {
    assert!(!toml::to_string(&DqnConfig::default())
        .unwrap()
        .contains("layer_norm"));
    for hidden in [vec![], vec![64, 1]] {
        let err = layer_norm(DqnConfig {
            hidden: hidden.clone(),
            ..DqnConfig::default()
        })
        .check()
        .unwrap_err()
        .to_string();
        assert_eq!(
            err,
            format!("dqn.hidden with layer_norm = true must have at least one layer, each of >= 2 units, got {hidden:?}")
        );
    }
    let err = LearnerConfig::from_toml("[dqn]\nlayer_norm = 1\n", "c.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("line 2") && err.contains("expected a boolean"),
        "{err}"
    );

    let small = |layer_norm| DqnConfig {
        hidden: vec![8],
        layer_norm,
        learning_starts: 50,
        ..DqnConfig::default()
    };
    let (s, norm) = trained(small(true), 300);
    let (_, plain) = trained(small(false), 300);
    let mut fresh_plain = Dqn::new(small(false), s.observation_size(), 1).unwrap();
    let err = fresh_plain.restore(&norm.checkpoint()).unwrap_err().0;
    assert!(err.contains("dqn.layer_norm"), "{err}");
    let mut fresh_norm = Dqn::new(small(true), s.observation_size(), 1).unwrap();
    let err = fresh_norm.restore(&plain.checkpoint()).unwrap_err().0;
    assert!(err.contains("LayerNorm parameters"), "{err}");
    // A network of the other kind is refused where a learner is built around one.
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let sizes = small(true).sizes(s.observation_size());
    let plain_net = QNet::new(&sizes, false, &mut rng).unwrap();
    let err = Dqn::with_q_network(small(true), plain_net)
        .err()
        .unwrap()
        .to_string();
    assert!(err.starts_with("dqn.layer_norm is true"), "{err}");
}

/// A LayerNorm DQN's slow-3 policy warm-starts a LayerNorm DQN on slow-4 (the curriculum,
/// `--init`): the first layer grows to slow-4's observation and the gains and shifts come over
/// as they were; settings without the LayerNorm refuse it.
#[test]
fn a_layer_norm_policy_warm_starts_the_next_curriculum_step() {
    let config = layer_norm(DqnConfig {
        hidden: vec![16, 16],
        ..DqnConfig::default()
    });
    let (three, learner) = trained(config.clone(), 600);
    let file = learner.policy(ScenarioFacts::of(&three), Provenance::default());
    let four = Scenario::load("slow-4").unwrap();
    let mut settings = LearnerConfig::preset(Preset::Paper, four.regime);
    settings.dqn = config;
    let warm = evasion::learn::warm_start::build_warm_learner(
        LearnerKind::Dqn,
        &settings,
        &four,
        &file,
        "p.bin",
    )
    .unwrap();
    let grown = warm.policy(ScenarioFacts::of(&four), Provenance::default());
    let grown: NormMlpParams = bincode::deserialize(&grown.payload).unwrap();
    let QNetParams::Norm(source) = QNetParams::decode(&file.payload, true).unwrap() else {
        unreachable!()
    };
    assert_eq!(grown.norm, source.norm);
    assert_eq!(grown.mlp.sizes[0], four.observation_size());

    settings.dqn.layer_norm = false;
    let err = evasion::learn::warm_start::build_warm_learner(
        LearnerKind::Dqn,
        &settings,
        &four,
        &file,
        "p.bin",
    )
    .err()
    .unwrap()
    .to_string();
    assert!(err.contains("dqn.layer_norm = false"), "{err}");
}
