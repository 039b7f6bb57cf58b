//! The DQN learner: one update by hand, learning a task with a known answer, policies and
//! checkpoints round-tripping, and beating the random evader on slow-3 after a short budget.

use evasion::agents::baselines::RandomEvader;
use evasion::agents::episode::play_episode;
use evasion::agents::policy::{PolicyFile, Provenance, ScenarioFacts};
use evasion::agents::{ActMode, Agent, Learner, Percept, Transition};
use evasion::learn::dqn::agent::{Dqn, DqnConfig};
use evasion::learn::dqn::loss::TdLoss;
use evasion::learn::dqn::prioritized::PrioritizedConfig;
use evasion::learn::nn::mlp::Mlp;
use evasion::scenario::Scenario;
use evasion::sim::seeds::eval_episode_seed;
use evasion::sim::{Action, Env, World};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::support::greedy_alike::greedy_player_and_learner_agree;
use crate::support::held_play;

/// A world for percepts where the learner only reads the observation.
fn dummy_world() -> World {
    let s = Scenario::load("slow-3").unwrap();
    *Env::new(&s).world()
}

fn transition<'a>(
    obs: &'a [f32],
    action: Action,
    reward: f64,
    next: &'a [f32],
    terminated: bool,
) -> Transition<'a> {
    Transition {
        observation: obs,
        action,
        reward,
        next_observation: next,
        terminated,
        truncated: false,
    }
}

/// Settings under which each transition observed is one update by hand: a ring of one, a batch of
/// one, an update every step from the first, the target held still, MSE and no clipping in effect.
pub(crate) fn one_sample_updates(hidden: Vec<usize>) -> DqnConfig {
    DqnConfig {
        hidden,
        learning_rate: 0.01,
        discount: 0.9,
        batch_size: 1,
        buffer_capacity: 1,
        learning_starts: 1,
        train_every: 1,
        target_update_every: 1000,
        loss: TdLoss::Mse,
        grad_clip_norm: 1e6,
        ..DqnConfig::default()
    }
}

/// One update on a one-layer net (Q = W s + b, 2 inputs, 5 actions), MSE loss, batch 1, by hand.
/// Adam's first step moves every parameter with a non-zero gradient by lr * sign(g) (m_hat = g,
/// v_hat = g^2), and leaves the rest where they were.
#[test]
fn one_update_by_hand_on_a_one_layer_net() {
    let mut net = Mlp::zeros(&[2, 5]).unwrap();
    // W row a = (a, -a) / 10, b = 0.
    for a in 0..5 {
        net.weight_mut(0)[(a, 0)] = a as f32 / 10.0;
        net.weight_mut(0)[(a, 1)] = -(a as f32) / 10.0;
    }
    let config = one_sample_updates(vec![]);
    let mut dqn = Dqn::with_network(config, net).unwrap();
    let s = [1.0f32, 2.0];
    let s2 = [3.0f32, 1.0];
    // Q(s, E2) = 0.2 * 1 - 0.2 * 2 = -0.2. Target net = initial net: Q(s', a) = a (3 - 1) / 10 = 0.2 a,
    // max at a = 4: 0.8. y = r + 0.9 * 0.8 = 1 + 0.72 = 1.72. delta = -0.2 - 1.72 = -1.92 < 0.
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let report = dqn.learn(&transition(&s, Action::Backward, 1.0, &s2, false), &mut rng);
    let loss = report.td_loss.expect("an update ran");
    assert!((loss - 1.92f64 * 1.92).abs() < 1e-5, "MSE loss {loss}");
    assert!((report.q_mean.unwrap() + 0.2).abs() < 1e-6);
    // dL/dQ = 2 delta < 0, so W[2] moves up by lr along sign(s) = (+, +), b[2] up by lr.
    let w = dqn.network().linear().weight(0);
    assert!((w[(2, 0)] - (0.2 + 0.01)).abs() < 1e-6);
    assert!((w[(2, 1)] - (-0.2 + 0.01)).abs() < 1e-6);
    assert!((dqn.network().linear().bias(0)[2] - 0.01).abs() < 1e-6);
    // Rows of the actions not taken are untouched.
    for a in [0usize, 1, 3, 4] {
        assert_eq!(w[(a, 0)], a as f32 / 10.0);
        assert_eq!(dqn.network().linear().bias(0)[a], 0.0);
    }
    // A terminated transition does not bootstrap: y = r exactly.
    let mut dqn2 = Dqn::with_network(dqn.config().clone(), Mlp::zeros(&[2, 5]).unwrap()).unwrap();
    let report = dqn2.learn(&transition(&s, Action::Idle, 1.0, &s2, true), &mut rng);
    assert!(
        (report.td_loss.unwrap() - 1.0).abs() < 1e-6,
        "delta = 0 - 1"
    );
}

/// A corridor of 6 cells with a goal at the right end (+1, terminal) and a trap at the left end
/// (-1, terminal), -0.01 per step; E4 moves right, E3 left, the rest stay. From every inner cell
/// the optimal action is E4.
struct Corridor {
    cell: usize,
}

impl Corridor {
    const CELLS: usize = 6;
    fn obs(&self) -> [f32; 6] {
        let mut o = [0.0; 6];
        o[self.cell] = 1.0;
        o
    }
    fn step(&mut self, a: Action) -> (f64, bool) {
        match a {
            Action::Right => self.cell += 1,
            Action::Left => self.cell -= 1,
            _ => {}
        }
        if self.cell == Self::CELLS - 1 {
            (1.0, true)
        } else if self.cell == 0 {
            (-1.0, true)
        } else {
            (-0.01, false)
        }
    }
}

#[test]
fn learns_the_optimal_policy_of_a_corridor() {
    let config = DqnConfig {
        hidden: vec![32],
        learning_rate: 3e-3,
        discount: 0.9,
        batch_size: 32,
        buffer_capacity: 5000,
        learning_starts: 200,
        train_every: 1,
        target_update_every: 100,
        epsilon_start: 0.5,
        epsilon_end: 0.1,
        epsilon_decay_steps: 2000,
        ..DqnConfig::default()
    };
    let mut dqn = Dqn::new(config, 6, 3).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let world = dummy_world();
    let mut env = Corridor { cell: 2 };
    for step in 0..5000u64 {
        let obs = env.obs();
        let a = dqn.act(
            &Percept {
                observation: &obs,
                world: &world,
            },
            ActMode::Explore,
            &mut rng,
        );
        let (r, done) = env.step(a);
        // Cut long wanderings off (truncated: still bootstraps).
        let truncated = !done && step % 50 == 49;
        let next = env.obs();
        dqn.learn(
            &Transition {
                observation: &obs,
                action: a,
                reward: r,
                next_observation: &next,
                terminated: done,
                truncated,
            },
            &mut rng,
        );
        if done || truncated {
            env = Corridor {
                cell: 1 + (step as usize % 4),
            };
        }
    }
    for cell in 1..Corridor::CELLS - 1 {
        let obs = Corridor { cell }.obs();
        let a = dqn.act(
            &Percept {
                observation: &obs,
                world: &world,
            },
            ActMode::Greedy,
            &mut rng,
        );
        assert_eq!(a, Action::Right, "cell {cell}");
    }
}

fn trained_on_slow3(steps: u64) -> (Scenario, Dqn) {
    let s = Scenario::load("slow-3").unwrap();
    let config = DqnConfig {
        learning_starts: 500,
        epsilon_decay_steps: steps / 2,
        ..DqnConfig::default()
    };
    let dqn = Dqn::new(config, s.observation_size(), 5).unwrap();
    let mut trainer = evasion::learn::train::Trainer::new(&s, Box::new(dqn), 5);
    for _ in 0..steps {
        trainer.step();
    }
    let bytes = trainer.learner.checkpoint();
    let mut dqn = Dqn::new(
        DqnConfig {
            learning_starts: 500,
            epsilon_decay_steps: steps / 2,
            ..DqnConfig::default()
        },
        s.observation_size(),
        5,
    )
    .unwrap();
    dqn.restore(&bytes).unwrap();
    (s, dqn)
}

fn mean_survival(s: &Scenario, agent: &mut dyn Agent, episodes: u64) -> f64 {
    let mut env = Env::new(s);
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    (0..episodes)
        .map(|i| {
            play_episode(
                &mut env,
                agent,
                eval_episode_seed(1000, i),
                ActMode::Greedy,
                &mut rng,
                |_, _| {},
            )
            .survival_s
        })
        .sum::<f64>()
        / episodes as f64
}

#[test]
fn short_training_on_slow3_survives_longer_than_random() {
    let (s, mut dqn) = trained_on_slow3(30_000);
    let trained = mean_survival(&s, &mut dqn, 60);
    let random = mean_survival(&s, &mut RandomEvader, 60);
    assert!(
        trained > random,
        "dqn {trained:.1} s vs random {random:.1} s"
    );
}

#[test]
fn policy_round_trip_gives_identical_greedy_actions_and_checks_the_scenario() {
    let (s, mut dqn) = trained_on_slow3(2_000);
    let file = dqn.policy(ScenarioFacts::of(&s), Provenance::default());
    let bytes = file.to_bytes();
    let loaded_file = PolicyFile::from_bytes(&bytes, "mem").unwrap();
    let mut loaded = Dqn::from_policy(&loaded_file, &s, "mem").unwrap();
    let mut env = Env::new(&s);
    let mut obs = vec![0.0; env.observation_size()];
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    for seed in 0..20 {
        env.reset(seed);
        for _ in 0..20 {
            env.observe(&mut obs);
            let p = Percept {
                observation: &obs,
                world: env.world(),
            };
            let a = dqn.act(&p, ActMode::Greedy, &mut rng);
            assert_eq!(a, loaded.act(&p, ActMode::Greedy, &mut rng));
            if env.step(a).terminated {
                break;
            }
        }
    }
    let four = Scenario::load("slow-4").unwrap();
    let err = Dqn::from_policy(&loaded_file, &four, "p.bin")
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("pursuer count is 3 in the policy but 4 here"),
        "{err}"
    );
    let mut wrong = loaded_file.clone();
    wrong.learner = evasion::agents::policy::LearnerKind::Qtable;
    assert!(Dqn::from_policy(&wrong, &s, "p.bin").is_err());
}

/// Restoring a checkpoint and continuing gives bit-identical weights to never stopping.
#[test]
fn checkpoint_restore_continues_bit_identically() {
    continues_bit_identically(DqnConfig {
        learning_starts: 200,
        ..DqnConfig::default()
    });
}

/// The same with a dueling head and prioritized replay, whose priorities the checkpoint carries.
#[test]
fn dueling_prioritized_checkpoint_restore_continues_bit_identically() {
    continues_bit_identically(DqnConfig {
        learning_starts: 200,
        dueling: true,
        prioritized: Some(PrioritizedConfig::default()),
        ..DqnConfig::default()
    });
}

/// A prioritized run's checkpoint without its priorities, or restored into a uniform learner's
/// settings the other way round, is refused rather than silently replayed uniformly.
#[test]
fn a_checkpoint_must_match_the_replay_kind() {
    let s = Scenario::load("slow-3").unwrap();
    let uniform = DqnConfig {
        learning_starts: 50,
        ..DqnConfig::default()
    };
    let prioritized = DqnConfig {
        prioritized: Some(PrioritizedConfig::default()),
        ..uniform.clone()
    };
    let mut trainer = evasion::learn::train::Trainer::new(
        &s,
        Box::new(Dqn::new(uniform.clone(), s.observation_size(), 3).unwrap()),
        3,
    );
    for _ in 0..300 {
        trainer.step();
    }
    let bytes = trainer.learner.checkpoint();
    let mut per = Dqn::new(prioritized, s.observation_size(), 3).unwrap();
    let err = per.restore(&bytes).unwrap_err().to_string();
    assert!(err.contains("prioritized-replay state"), "{err}");
}

/// A dueling policy file plays the same greedy actions as the learner that wrote it, and the
/// settings of a plain, uniform learner are written as before (no new keys).
#[test]
fn a_dueling_policy_round_trips_and_old_settings_read_as_before() {
    let s = Scenario::load("slow-3").unwrap();
    let config = DqnConfig {
        learning_starts: 100,
        dueling: true,
        ..DqnConfig::default()
    };
    let mut trainer = evasion::learn::train::Trainer::new(
        &s,
        Box::new(Dqn::new(config, s.observation_size(), 4).unwrap()),
        4,
    );
    for _ in 0..2000 {
        trainer.step();
    }
    let file = trainer
        .learner
        .policy(ScenarioFacts::of(&s), Provenance::default());
    assert!(file.settings.contains("dueling = true"));
    let distinct = greedy_player_and_learner_agree(&file, &s, 3, 200, |_, a, q, _| {
        // The greedy action is the largest Q-value (V + A - mean A), not the largest output.
        assert_eq!(a.index(), evasion::learn::nn::mlp::argmax(q));
    });
    assert!(!distinct.is_empty());
    let plain = toml::to_string(&DqnConfig::default()).unwrap();
    assert!(
        !plain.contains("dueling") && !plain.contains("prioritized"),
        "{plain}"
    );
    // A plain policy file cannot be read as a dueling one: the output width names the mismatch.
    let mut wrong = file.clone();
    wrong.settings = wrong.settings.replace("dueling = true", "dueling = false");
    match evasion::learn::dqn::agent::GreedyDqn::from_policy(&wrong, &s, "p.bin") {
        Ok(_) => panic!("a dueling network loaded as a plain one"),
        Err(e) => assert!(e.to_string().contains("outputs"), "{e}"),
    }
}

fn continues_bit_identically(config: DqnConfig) {
    continues_bit_identically_from(config, 1500);
}

/// Trains 3000 steps straight, and again stopped after `split` steps and resumed from the
/// learner's checkpoint and the trainer's state: the same weights, learner checkpoint, trainer
/// state and episode rows.
pub(crate) fn continues_bit_identically_from(config: DqnConfig, split: u64) {
    let s = Scenario::load("fast-3").unwrap();
    let make = || Box::new(Dqn::new(config.clone(), s.observation_size(), 8).unwrap());
    let mut straight = evasion::learn::train::Trainer::new(&s, make(), 8);
    let mut straight_rows = Vec::new();
    for _ in 0..3000 {
        straight_rows.extend(straight.step().episode_end);
    }
    let mut rows = Vec::new();
    let mut first = evasion::learn::train::Trainer::new(&s, make(), 8);
    for _ in 0..split {
        rows.extend(first.step().episode_end);
    }
    let learner_bytes = first.learner.checkpoint();
    let state = first.state.clone();
    let round = first.round_ahead();
    drop(first);
    let mut learner = make();
    learner.restore(&learner_bytes).unwrap();
    let mut resumed = evasion::learn::train::Trainer::resume(&s, learner, state, round);
    for _ in split..3000 {
        rows.extend(resumed.step().episode_end);
    }
    assert!(straight_rows.len() >= 4, "too few episodes");
    assert_eq!(straight_rows, rows);
    assert_eq!(straight.state, resumed.state);
    let a = straight
        .learner
        .policy(ScenarioFacts::of(&s), Provenance::default())
        .to_bytes();
    let b = resumed
        .learner
        .policy(ScenarioFacts::of(&s), Provenance::default())
        .to_bytes();
    assert_eq!(a, b);
    assert_eq!(straight.learner.checkpoint(), resumed.learner.checkpoint());
}

/// The same on four environments stepped together, resumed at a round's start and in the middle
/// of one (with episodes and n-step windows in progress in every environment); and a rerun gives
/// the same bytes.
#[test]
fn four_envs_checkpoint_restore_continues_bit_identically() {
    let config = DqnConfig {
        learning_starts: 200,
        n_step: 3,
        envs: 4,
        ..DqnConfig::default()
    };
    for split in [1500, 1501, 1503] {
        continues_bit_identically_from(config.clone(), split);
    }
    let s = Scenario::load("fast-3").unwrap();
    let run = || {
        let dqn = Dqn::new(config.clone(), s.observation_size(), 2).unwrap();
        let mut trainer = evasion::learn::train::Trainer::new(&s, Box::new(dqn), 2);
        let rows: Vec<_> = (0..2000)
            .filter_map(|_| trainer.step().episode_end)
            .collect();
        (rows, trainer.learner.checkpoint(), trainer.state)
    };
    let (a, b) = (run(), run());
    assert!(a.0.len() >= 4);
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    assert_eq!(a.2, b.2);
}

/// With K environments: steps go round-robin, env steps count every environment's, episodes are
/// numbered as they end and their seeds as they start (each distinct), and the updates come at
/// the rate per env step that one environment has.
#[test]
fn several_envs_step_in_turn_with_seeds_of_their_own() {
    use evasion::sim::seeds::train_episode_seed;
    let s = Scenario::load("fast-3").unwrap();
    let config = |envs| DqnConfig {
        learning_starts: 300,
        envs,
        ..DqnConfig::default()
    };
    let mut updates = Vec::new();
    for envs in [1, 8] {
        let dqn = Dqn::new(config(envs), s.observation_size(), 4).unwrap();
        let mut trainer = evasion::learn::train::Trainer::new(&s, Box::new(dqn), 4);
        assert_eq!(trainer.env_count(), envs);
        let mut seeds: Vec<u64> = trainer
            .state
            .in_progress
            .iter()
            .map(|e| e.episode_seed)
            .collect();
        let first: Vec<u64> = (0..envs as u64).map(|i| train_episode_seed(4, i)).collect();
        assert_eq!(seeds, first);
        let mut finished_steps = 0u64;
        for step in 0..6000u64 {
            let event = trainer.step();
            assert_eq!(event.env, (step % envs as u64) as usize);
            assert_eq!(trainer.state.env_steps, step + 1);
            if let Some(row) = event.episode_end {
                assert_eq!(row.episode + 1, trainer.state.episodes);
                assert_eq!(row.env_steps, step + 1);
                finished_steps += u64::from(row.length);
                let started = trainer.state.episodes_started;
                let seed = trainer.state.in_progress[event.env].episode_seed;
                assert_eq!(seed, train_episode_seed(4, started - 1));
                seeds.push(seed);
            }
            let in_progress: u64 = trainer
                .state
                .in_progress
                .iter()
                .map(|e| u64::from(e.episode_steps))
                .sum();
            assert_eq!(finished_steps + in_progress, trainer.state.env_steps);
        }
        assert!(trainer.state.episodes >= 8, "{}", trainer.state.episodes);
        let mut distinct = seeds.clone();
        distinct.sort_unstable();
        distinct.dedup();
        assert_eq!(distinct.len(), seeds.len(), "an episode seed repeated");
        let open = trainer
            .state
            .in_progress
            .iter()
            .filter(|e| e.episode_steps > 0)
            .count();
        assert!(open + 1 >= envs);
        let cut = trainer.truncate();
        assert_eq!(cut.len(), open);
        assert!(cut.iter().all(|r| r.env_steps == 6000));
        let cut_steps: u64 = cut.iter().map(|r| u64::from(r.length)).sum();
        assert_eq!(finished_steps + cut_steps, 6000);
        updates.push(trainer.learner.stats().updates);
    }
    // One update every 4 env steps from step 300 on, whatever the number of environments.
    assert_eq!(updates[0], updates[1]);
    assert_eq!(
        updates[0],
        (300..=6000u64).filter(|t| t % 4 == 0).count() as u64
    );
}

/// A checkpoint of four environments restored into settings of one (or the other way round) is
/// refused with a line naming the mismatch, by the learner and by the trainer.
#[test]
fn a_checkpoint_must_match_the_number_of_envs() {
    let s = Scenario::load("slow-3").unwrap();
    let config = |envs| DqnConfig {
        learning_starts: 50,
        n_step: 3,
        envs,
        ..DqnConfig::default()
    };
    let trained = |envs| {
        let dqn = Dqn::new(config(envs), s.observation_size(), 3).unwrap();
        let mut trainer = evasion::learn::train::Trainer::new(&s, Box::new(dqn), 3);
        for _ in 0..301 {
            trainer.step();
        }
        (trainer.learner.checkpoint(), trainer.state)
    };
    let (four, four_state) = trained(4);
    let (one, one_state) = trained(1);
    let mut dqn = Dqn::new(config(1), s.observation_size(), 3).unwrap();
    let err = dqn.restore(&four).unwrap_err().to_string();
    assert!(err.contains("dqn.envs > 1"), "{err}");
    let mut dqn = Dqn::new(config(4), s.observation_size(), 3).unwrap();
    let err = dqn.restore(&one).unwrap_err().to_string();
    assert!(
        err.contains("n-step windows of other environments"),
        "{err}"
    );
    let mut dqn = Dqn::new(config(2), s.observation_size(), 3).unwrap();
    let err = dqn.restore(&four).unwrap_err().to_string();
    assert!(
        err.contains("4 environments, the settings collect from 2"),
        "{err}"
    );
    use evasion::learn::train::Trainer;
    let err = Trainer::check_state(&s, &four_state, 1).unwrap_err();
    assert!(
        err.contains("4 environments, the settings collect from 1"),
        "{err}"
    );
    assert!(Trainer::check_state(&s, &one_state, 4).is_err());
    assert!(Trainer::check_state(&s, &four_state, 4).is_ok());
    let mut restored = Dqn::new(config(4), s.observation_size(), 3).unwrap();
    restored.restore(&four).unwrap();
    assert_eq!(restored.checkpoint(), four);
}

/// `envs` is checked once, with a line naming the key and value, and at its default it is not
/// written, so the settings of one environment serialize as before.
#[test]
fn the_envs_setting_is_checked_and_left_out_at_one() {
    for bad in [0, 257] {
        let c = DqnConfig {
            envs: bad,
            ..DqnConfig::default()
        };
        assert_eq!(
            c.check().unwrap_err().to_string(),
            format!("dqn.envs must be in 1..=256, got {bad}")
        );
    }
    let err = evasion::learn::presets::LearnerConfig::from_toml("[dqn]\nenvs = 0\n", "c.toml")
        .unwrap_err()
        .to_string();
    assert_eq!(err, "config c.toml: dqn.envs must be in 1..=256, got 0");
    let eight: DqnConfig = toml::from_str("envs = 8").unwrap();
    assert_eq!(eight.envs, 8);
    assert!(toml::to_string(&eight).unwrap().contains("envs = 8"));
    assert!(!toml::to_string(&DqnConfig::default())
        .unwrap()
        .contains("envs"));
}

#[test]
fn bad_settings_name_the_key() {
    let c = DqnConfig {
        batch_size: 0,
        ..DqnConfig::default()
    };
    assert_eq!(
        c.check().unwrap_err().to_string(),
        "dqn.batch_size must be >= 1, got 0"
    );
    let c = DqnConfig {
        polyak_tau: Some(1.5),
        ..DqnConfig::default()
    };
    assert!(c
        .check()
        .unwrap_err()
        .to_string()
        .contains("dqn.polyak_tau must be in (0, 1], got 1.5"));
    let c = DqnConfig {
        decision_interval: 0,
        ..DqnConfig::default()
    };
    assert_eq!(
        c.check().unwrap_err().to_string(),
        "dqn.decision_interval must be in 1..=1000, got 0"
    );
    let c = DqnConfig {
        policy_average: Some(0.0),
        ..DqnConfig::default()
    };
    assert_eq!(
        c.check().unwrap_err().to_string(),
        "dqn.policy_average must be in (0, 1], got 0"
    );
    // Both are left out of a policy's settings at their defaults, so older files read the same.
    let text = toml::to_string(&DqnConfig::default()).unwrap();
    assert!(
        !text.contains("decision_interval") && !text.contains("policy_average"),
        "{text}"
    );
}

/// n-step returns by hand: n = 3, omega = 0.5, rewards 1, 2, 4, 8 with the fourth step terminal.
/// The first stored transition is (s0, R = 1 + 0.5*2 + 0.25*4 = 3, s3, bootstrapping); the
/// terminal step then flushes s1 (2 + 0.5*4 + 0.25*8 = 6), s2 (4 + 0.5*8 = 8) and s3 (8), all
/// terminal. Rewards are scaled by `reward_scale` first.
#[test]
fn n_step_returns_by_hand() {
    let config = DqnConfig {
        hidden: vec![4],
        discount: 0.5,
        batch_size: 1,
        buffer_capacity: 16,
        learning_starts: 1_000,
        n_step: 3,
        reward_scale: 2.0,
        ..DqnConfig::default()
    };
    let mut dqn = Dqn::new(config, 2, 0).unwrap();
    let obs: Vec<[f32; 2]> = (0..5).map(|i| [i as f32, -(i as f32)]).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    for (t, r) in [1.0, 2.0, 4.0, 8.0].iter().enumerate() {
        let action = Action::from_index(t % 5);
        dqn.learn(
            &transition(&obs[t], action, *r, &obs[t + 1], t == 3),
            &mut rng,
        );
        let stored = dqn.replay().len();
        assert_eq!(
            stored,
            if t < 2 {
                0
            } else if t == 2 {
                1
            } else {
                4
            }
        );
    }
    let expect = [
        (0, 3.0, 3, false),
        (1, 6.0, 4, true),
        (2, 8.0, 4, true),
        (3, 8.0, 4, true),
    ];
    for (slot, (s, ret, next, terminal)) in expect.into_iter().enumerate() {
        let (o, a, r, n, d) = dqn.replay().get(slot);
        assert_eq!(o, &obs[s][..]);
        assert_eq!(a as usize, s % 5);
        assert_eq!(r, 2.0 * ret, "slot {slot}");
        assert_eq!(n, &obs[next][..]);
        assert_eq!(d, terminal);
    }
}

/// Held decisions by hand: k = 2, n = 2, omega = 0.5, rewards 1, 2, 4, 8, 16 with the fifth step
/// terminal. Decisions are taken at steps 0, 2 and 4; decision d carries the return of its own
/// steps (1 + 0.5*2 = 2, 4 + 0.5*8 = 8, 16) and the window discounts per decision by 0.25. The
/// first decision is stored once the second is complete: (s0, 2 + 0.25*8 = 4, s4, bootstrapping);
/// the terminal step flushes (s2, 8 + 0.25*16 = 12, s5) and (s4, 16, s5), both terminal. The action
/// stored is the one the decision took, not the later steps' (which the trainer would have held).
#[test]
fn held_decisions_by_hand() {
    let config = DqnConfig {
        hidden: vec![4],
        discount: 0.5,
        batch_size: 1,
        buffer_capacity: 16,
        learning_starts: 1_000,
        n_step: 2,
        decision_interval: 2,
        ..DqnConfig::default()
    };
    let mut dqn = Dqn::new(config, 2, 0).unwrap();
    let obs: Vec<[f32; 2]> = (0..6).map(|i| [i as f32, -(i as f32)]).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let stored_after = [0, 0, 0, 1, 3];
    for (t, r) in [1.0, 2.0, 4.0, 8.0, 16.0].iter().enumerate() {
        dqn.learn(
            &transition(&obs[t], Action::from_index(t % 5), *r, &obs[t + 1], t == 4),
            &mut rng,
        );
        assert_eq!(dqn.replay().len(), stored_after[t], "after step {t}");
    }
    let expect = [(0, 4.0, 4, false), (2, 12.0, 5, true), (4, 16.0, 5, true)];
    for (slot, (s, ret, next, terminal)) in expect.into_iter().enumerate() {
        let (o, a, r, n, d) = dqn.replay().get(slot);
        assert_eq!(o, &obs[s][..], "slot {slot}");
        assert_eq!(a as usize, s % 5, "slot {slot}");
        assert_eq!(r, ret, "slot {slot}");
        assert_eq!(n, &obs[next][..], "slot {slot}");
        assert_eq!(d, terminal, "slot {slot}");
    }
}

/// The bootstrap of a stored transition lies n decisions of k env steps ahead, so it is
/// discounted by omega^(n k): 0.5^(2*2) for the held decisions above, 0.5^3 for three-step returns
/// of single steps, and 0.99^20 = 0.818 (not 0.99^5 = 0.951) in the tuned slow preset.
#[test]
fn the_bootstrap_is_discounted_over_every_step_of_the_window() {
    let dqn = |discount: f32, n_step: usize, decision_interval: usize| {
        let config = DqnConfig {
            hidden: vec![4],
            discount,
            n_step,
            decision_interval,
            ..DqnConfig::default()
        };
        Dqn::new(config, 2, 0).unwrap()
    };
    assert_eq!(dqn(0.5, 2, 2).bootstrap_discount(), 0.0625);
    assert_eq!(dqn(0.5, 3, 1).bootstrap_discount(), 0.125);
    assert_eq!(dqn(0.5, 1, 1).bootstrap_discount(), 0.5);
    let tuned = dqn(0.99, 5, 4).bootstrap_discount();
    assert!((tuned - 0.817_906).abs() < 1e-5, "{tuned}");
}

/// While training, the action chosen at a decision is played until the decision's k steps are
/// done; a greedy player (the learner in selection, a saved policy) decides at steps 0, k, 2k, ..
/// and holds in between, so a policy replays as it was validated.
#[test]
fn decisions_hold_their_action_in_training_and_in_play() {
    let s = Scenario::load("slow-3").unwrap();
    let config = DqnConfig {
        decision_interval: 3,
        epsilon_start: 1.0,
        epsilon_end: 1.0,
        ..DqnConfig::default()
    };
    let mut dqn = Dqn::new(config, s.observation_size(), 4).unwrap();
    // The trainer's loop, by hand: act exploring, step, learn. Exploration is fully random, so
    // held actions are the only reason consecutive steps agree.
    let mut env = Env::new(&s);
    env.reset(eval_episode_seed(3, 0));
    let mut obs = vec![0.0; s.observation_size()];
    let mut next = obs.clone();
    env.observe(&mut obs);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (mut changes_off_decision, mut changes_on_decision) = (0, 0);
    let mut last: Option<Action> = None;
    for episode in 1..4 {
        loop {
            let step = env.world().step;
            let a = dqn.act(
                &Percept {
                    observation: &obs,
                    world: env.world(),
                },
                ActMode::Explore,
                &mut rng,
            );
            if step > 0 && Some(a) != last {
                if step.is_multiple_of(3) {
                    changes_on_decision += 1;
                } else {
                    changes_off_decision += 1;
                }
            }
            last = Some(a);
            let result = env.step(a);
            env.observe(&mut next);
            dqn.learn(
                &transition(&obs, a, result.reward.total, &next, result.terminated),
                &mut rng,
            );
            obs.copy_from_slice(&next);
            if result.terminated {
                break;
            }
        }
        dqn.end_episode();
        env.reset(eval_episode_seed(3, episode));
        env.observe(&mut obs);
    }
    assert_eq!(changes_off_decision, 0);
    assert!(
        changes_on_decision > 40,
        "random decisions should change often, got {changes_on_decision}"
    );

    // Greedy play of the saved policy: a change of action only at a decision step.
    let file = dqn.policy(ScenarioFacts::of(&s), Provenance::default());
    let mut greedy = evasion::learn::registry::agent_from_policy(&file, &s, "test").unwrap();
    held_play::assert_greedy_holds(greedy.as_mut(), &s, eval_episode_seed(7, 0), 3, 200);
}

/// Kill-and-resume with decisions in progress (splits at 1500 and 1501 land inside a decision
/// of 4 steps at different points) continues bit-identically, n-step windows included.
#[test]
fn held_decisions_checkpoint_restore_continues_bit_identically() {
    for split in [1500, 1501, 1502] {
        continues_bit_identically_from(
            DqnConfig {
                learning_starts: 200,
                n_step: 3,
                decision_interval: 4,
                ..DqnConfig::default()
            },
            split,
        );
    }
}

/// `policy_average = tau`: after every update the played network moves `tau` of the way to the
/// online one, `avg <- tau online + (1 - tau) avg`, starting from the initial weights. Followed by
/// hand through 200 updates, it is what the policy file holds, bit for bit, while the online
/// network has moved elsewhere.
#[test]
fn the_averaged_policy_follows_the_online_network_by_hand() {
    let s = Scenario::load("slow-3").unwrap();
    let tau = 0.25f32;
    let config = DqnConfig {
        learning_starts: 100,
        train_every: 1,
        policy_average: Some(tau),
        ..DqnConfig::default()
    };
    let mut dqn = Dqn::new(config, s.observation_size(), 3).unwrap();
    let mut avg = dqn.network().linear().to_params();
    let mut env = Env::new(&s);
    env.reset(eval_episode_seed(5, 0));
    let mut obs = vec![0.0; s.observation_size()];
    let mut next = obs.clone();
    env.observe(&mut obs);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut updates = 0;
    for t in 0..300 {
        let a = Action::from_index(t % Action::COUNT);
        let result = env.step(a);
        env.observe(&mut next);
        let report = dqn.learn(
            &transition(&obs, a, result.reward.total, &next, result.terminated),
            &mut rng,
        );
        if report.td_loss.is_some() {
            updates += 1;
            let online = dqn.network().linear().to_params();
            let mix = |d: &mut Vec<f32>, o: &Vec<f32>| {
                for (d, &o) in d.iter_mut().zip(o) {
                    *d = tau * o + (1.0 - tau) * *d;
                }
            };
            avg.weights
                .iter_mut()
                .zip(&online.weights)
                .for_each(|(d, o)| mix(d, o));
            avg.biases
                .iter_mut()
                .zip(&online.biases)
                .for_each(|(d, o)| mix(d, o));
        }
        obs.copy_from_slice(&next);
        if result.terminated {
            env.reset(eval_episode_seed(5, t as u64));
            env.observe(&mut obs);
        }
    }
    assert!(updates >= 150, "updates {updates}");
    let file = dqn.policy(ScenarioFacts::of(&s), Provenance::default());
    let saved: evasion::learn::nn::mlp::MlpParams = bincode::deserialize(&file.payload).unwrap();
    assert_eq!(saved.weights, avg.weights);
    assert_eq!(saved.biases, avg.biases);
    assert_ne!(saved.weights, dqn.network().linear().to_params().weights);
}

/// Kill-and-resume with an averaged policy and held decisions continues bit-identically (the
/// average is checkpointed); a checkpoint without the average is refused by settings that ask
/// for it.
#[test]
fn averaged_policy_checkpoint_restore_continues_bit_identically() {
    let config = DqnConfig {
        learning_starts: 200,
        n_step: 3,
        decision_interval: 4,
        policy_average: Some(0.01),
        ..DqnConfig::default()
    };
    continues_bit_identically_from(config.clone(), 1501);
    let s = Scenario::load("fast-3").unwrap();
    let plain = Dqn::new(
        DqnConfig {
            policy_average: None,
            ..config.clone()
        },
        s.observation_size(),
        1,
    )
    .unwrap();
    let mut averaged = Dqn::new(config, s.observation_size(), 1).unwrap();
    let err = averaged.restore(&plain.checkpoint()).unwrap_err();
    assert!(err.0.contains("policy_average"), "{}", err.0);
}

/// A shipped DQN policy re-signed (a valid frame and checksum) with `decision_interval = 0` in
/// its settings is refused where it is read, naming the key, as a config file's would be; the
/// unedited file loads.
#[test]
fn a_policy_with_an_impossible_setting_is_refused_on_load() {
    use evasion::learn::registry::agent_from_policy;
    let s = Scenario::load("slow-3").unwrap();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("policies/slow-3-dqn.bin");
    let file = PolicyFile::load(&path).unwrap();
    assert!(agent_from_policy(&file, &s, "p.bin").is_ok());
    let mut edited = file.clone();
    edited.settings = edited
        .settings
        .replace("decision_interval = 4", "decision_interval = 0");
    assert_ne!(
        edited.settings, file.settings,
        "the shipped slow policy holds its decisions"
    );
    let resigned = PolicyFile::from_bytes(&edited.to_bytes(), "p.bin").unwrap();
    let err = agent_from_policy(&resigned, &s, "p.bin")
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("dqn.decision_interval must be in 1..=1000, got 0") && !err.contains('\n'),
        "{err}"
    );
}
