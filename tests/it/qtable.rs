//! The tabular Q-learner end to end: eq. 13 through the agent API, convergence on a toy task with a
//! known answer, policy files, checkpoints, and learning on the real game.

use evasion::agents::baseline;
use evasion::agents::episode::play_episode;
use evasion::agents::policy::{PolicyFile, Provenance, ScenarioFacts};
use evasion::agents::{ActMode, Agent, Learner, Percept, Transition};
use evasion::learn::qtable::kmeans::{KMeansCodebook, KMeansConfig};
use evasion::learn::qtable::{
    build, DiscretizerConfig, FittedDiscretizer, QTable, QTableConfig, QTableError,
};
use evasion::learn::train::Trainer;
use evasion::scenario::Scenario;
use evasion::sim::seeds::eval_episode_seed;
use evasion::sim::{Action, AgentState, Env, World};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::support::held_play;

/// A placeholder world for percepts of toy tasks: the learner reads only the observation.
fn dummy_world() -> World {
    World::new(AgentState::default(), &[AgentState::default()])
}

/// A learner whose states are the points of `centroids` (dimension `dim`): a codebook used as an
/// exact state mapping, so the tabular core runs on toy tasks through the real agent API.
fn toy_learner(config: QTableConfig, dim: usize, centroids: Vec<f32>) -> QTable {
    let book = KMeansCodebook::from_centroids(dim, centroids).unwrap();
    QTable::new(config.check().unwrap(), FittedDiscretizer::KMeans(book))
}

fn learn(
    q: &mut QTable,
    obs: &[f32],
    action: Action,
    reward: f64,
    next: &[f32],
    end: (bool, bool),
) {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    q.learn(
        &Transition {
            observation: obs,
            action,
            reward,
            next_observation: next,
            terminated: end.0,
            truncated: end.1,
        },
        &mut rng,
    );
}

#[test]
fn eq13_by_hand_through_the_agent_terminated_stops_bootstrapping_truncated_does_not() {
    // Two states on a line: obs 0.0 is state 0, obs 1.0 is state 1. lr = 0.1, omega = 0.9.
    let fresh = || toy_learner(QTableConfig::default(), 1, vec![0.0, 1.0]);
    let mut q = fresh();
    // Give state 1 a best value of 2: Q(1, E4) += 0.1 * (20 - 0) from a terminal reward of 20.
    learn(&mut q, &[1.0], Action::Right, 20.0, &[0.0], (true, false));
    assert!((q.table().get(1, 4) - 2.0).abs() < 1e-6);

    let (mut ended, mut cut, mut going) = (q.clone(), q.clone(), q.clone());
    learn(
        &mut ended,
        &[0.0],
        Action::Forward,
        1.0,
        &[1.0],
        (true, false),
    );
    learn(
        &mut cut,
        &[0.0],
        Action::Forward,
        1.0,
        &[1.0],
        (false, true),
    );
    learn(
        &mut going,
        &[0.0],
        Action::Forward,
        1.0,
        &[1.0],
        (false, false),
    );
    // Terminated: target r = 1, Q = 0.1 * 1 = 0.1.
    assert!((ended.table().get(0, 1) - 0.1).abs() < 1e-6);
    // Truncated and ongoing: target 1 + 0.9 * 2 = 2.8, Q = 0.28.
    assert!((cut.table().get(0, 1) - 0.28).abs() < 1e-6);
    assert_eq!(
        cut.table().get(0, 1).to_bits(),
        going.table().get(0, 1).to_bits()
    );
    // A second update from there: Q = 0.28 + 0.1 * (2.8 - 0.28) = 0.532.
    learn(
        &mut going,
        &[0.0],
        Action::Forward,
        1.0,
        &[1.0],
        (false, false),
    );
    assert!((going.table().get(0, 1) - 0.532).abs() < 1e-6);
    assert_eq!(going.stats().updates, 3);
    assert_eq!(going.stats().coverage, Some(1.0));
    assert_eq!(fresh().stats().coverage, Some(0.0));
}

/// A 5x5 gridworld with the evader's five actions: E0 stay, E1 +y, E2 -y, E3 -x, E4 +x; bumping a
/// wall stays put. Reaching the goal (4, 4) pays +1, the traps (2, 2) and (3, 3) cost -1, both end
/// the episode; other steps pay 0.
mod gridworld {
    pub const SIZE: i32 = 5;
    pub const GOAL: (i32, i32) = (4, 4);
    pub const TRAPS: [(i32, i32); 2] = [(2, 2), (3, 3)];

    pub fn terminal(c: (i32, i32)) -> bool {
        c == GOAL || TRAPS.contains(&c)
    }

    pub fn step(c: (i32, i32), action: usize) -> ((i32, i32), f64, bool) {
        let (dx, dy) = [(0, 0), (0, 1), (0, -1), (-1, 0), (1, 0)][action];
        let next = ((c.0 + dx).clamp(0, SIZE - 1), (c.1 + dy).clamp(0, SIZE - 1));
        let reward = if next == GOAL {
            1.0
        } else if TRAPS.contains(&next) {
            -1.0
        } else {
            0.0
        };
        (next, reward, terminal(next))
    }

    pub fn index(c: (i32, i32)) -> usize {
        (c.1 * SIZE + c.0) as usize
    }

    pub fn obs(c: (i32, i32)) -> [f32; 2] {
        [c.0 as f32, c.1 as f32]
    }

    /// Q* by value iteration (the known answer).
    pub fn optimal_q(discount: f64) -> Vec<[f64; 5]> {
        let n = (SIZE * SIZE) as usize;
        let mut q = vec![[0.0; 5]; n];
        for _ in 0..500 {
            let v: Vec<f64> = q
                .iter()
                .map(|row| row.iter().copied().fold(f64::MIN, f64::max))
                .collect();
            for y in 0..SIZE {
                for x in 0..SIZE {
                    if terminal((x, y)) {
                        continue;
                    }
                    for (a, value) in q[index((x, y))].iter_mut().enumerate() {
                        let (next, r, done) = step((x, y), a);
                        let bootstrap = if done { 0.0 } else { v[index(next)] };
                        *value = r + discount * bootstrap;
                    }
                }
            }
        }
        q
    }
}

#[test]
fn reaches_the_optimal_greedy_policy_on_a_gridworld_with_traps() {
    use gridworld::*;
    let config = QTableConfig {
        epsilon_decay: 1.0, // the paper's fixed exploration factor 0.5
        ..QTableConfig::default()
    };
    let cells: Vec<(i32, i32)> = (0..SIZE * SIZE).map(|i| (i % SIZE, i / SIZE)).collect();
    let centroids = cells.iter().flat_map(|&c| obs(c)).collect();
    let mut q = toy_learner(config, 2, centroids);
    let world = dummy_world();
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let start_cells: Vec<(i32, i32)> = cells.iter().copied().filter(|&c| !terminal(c)).collect();
    for _ in 0..4_000 {
        let mut c = start_cells[rng.random_range(0..start_cells.len())];
        for t in 0..40 {
            let o = obs(c);
            let a = q.act(
                &Percept {
                    observation: &o,
                    world: &world,
                },
                ActMode::Explore,
                &mut rng,
            );
            let (next, reward, done) = step(c, a.index());
            let cut = !done && t == 39;
            learn(&mut q, &o, a, reward, &obs(next), (done, cut));
            c = next;
            if done {
                break;
            }
        }
        q.end_episode();
    }
    let optimal = optimal_q(0.9);
    for &c in &start_cells {
        let row = &optimal[index(c)];
        let best = row.iter().copied().fold(f64::MIN, f64::max);
        let greedy = q
            .act(
                &Percept {
                    observation: &obs(c),
                    world: &world,
                },
                ActMode::Greedy,
                &mut rng,
            )
            .index();
        assert!(
            row[greedy] > best - 1e-9,
            "cell {c:?}: greedy {greedy} has Q* {} but the best is {best} ({row:?})",
            row[greedy]
        );
        let learned = f64::from(q.table().get(index(c), greedy));
        assert!(
            (learned - best).abs() < 0.02,
            "cell {c:?}: Q {learned} vs Q* {best}"
        );
    }
    // The trap really matters: from (2, 1) going up (into the trap) is worse than the best move.
    let below_trap = optimal[index((2, 1))];
    assert!(below_trap[1] < -0.9 && below_trap[4] > 0.5);
}

/// Mean survival (s) and success rate of `agent` playing greedily on held-out episodes.
fn evaluate(s: &Scenario, agent: &mut dyn Agent, episodes: u64) -> (f64, f64) {
    let mut env = Env::new(s);
    let (mut survival, mut escaped) = (0.0, 0u64);
    for i in 0..episodes {
        let seed = eval_episode_seed(0x00E7_A100, i);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xE7A0_E7A0);
        let r = play_episode(&mut env, agent, seed, ActMode::Greedy, &mut rng, |_, _| {});
        survival += r.survival_s;
        escaped += u64::from(r.outcome.is_success());
    }
    (survival / episodes as f64, escaped as f64 / episodes as f64)
}

fn train(s: &Scenario, config: &QTableConfig, seed: u64, steps: u64) -> Trainer {
    let learner = build(config, s, seed).unwrap();
    let mut t = Trainer::new(s, Box::new(learner), seed);
    for _ in 0..steps {
        t.step();
    }
    t
}

fn policy_of(t: &Trainer, s: &Scenario) -> PolicyFile {
    t.learner
        .policy(ScenarioFacts::of(s), Provenance::default())
}

#[test]
fn greedy_grid_learner_outlives_random_on_slow_3() {
    let s = Scenario::load("slow-3").unwrap();
    let t = train(&s, &QTableConfig::default(), 1, 1_500_000);
    let stats = t.learner.stats();
    let mut learned = QTable::from_policy(&policy_of(&t, &s), &s, "trained").unwrap();
    let mut random = baseline("random", &s).unwrap();
    let (q_survival, q_success) = evaluate(&s, &mut learned, 200);
    let (r_survival, _) = evaluate(&s, random.as_mut(), 200);
    eprintln!(
        "qtable {q_survival:.1} s ({q_success:.3} escaped), random {r_survival:.1} s, epsilon {:.3}, coverage {:?}, episodes {}",
        stats.epsilon, stats.coverage, t.state.episodes
    );
    assert!(
        q_survival > 1.2 * r_survival,
        "qtable survives {q_survival:.1} s on average, random {r_survival:.1} s"
    );
    assert!(
        (stats.epsilon - 0.02).abs() < 1e-12,
        "epsilon reached its floor"
    );
}

/// Observations to compare policies on: uniform noise in [-1, 1] and states met in real episodes.
fn probe_observations(s: &Scenario) -> Vec<Vec<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let size = s.observation_size();
    let mut out: Vec<Vec<f32>> = (0..2_000)
        .map(|_| (0..size).map(|_| rng.random_range(-1.0f32..=1.0)).collect())
        .collect();
    let mut env = Env::new(s);
    let mut flee = baseline("flee", s).unwrap();
    let spec = *env.observation_spec();
    for i in 0..5 {
        play_episode(
            &mut env,
            flee.as_mut(),
            eval_episode_seed(5, i),
            ActMode::Greedy,
            &mut rng,
            |w, _| {
                let mut o = vec![0.0; size];
                spec.encode(w, &mut o);
                out.push(o);
            },
        );
    }
    out
}

fn greedy_actions(agent: &mut dyn Agent, observations: &[Vec<f32>]) -> Vec<Action> {
    let world = dummy_world();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    observations
        .iter()
        .map(|o| {
            agent.act(
                &Percept {
                    observation: o,
                    world: &world,
                },
                ActMode::Greedy,
                &mut rng,
            )
        })
        .collect()
}

fn small_kmeans() -> QTableConfig {
    QTableConfig {
        discretizer: DiscretizerConfig::KMeans(KMeansConfig {
            k: 32,
            samples: 2_000,
            ..KMeansConfig::default()
        }),
        ..QTableConfig::default()
    }
}

#[test]
fn policy_round_trip_keeps_every_greedy_action() {
    let s = Scenario::load("slow-3").unwrap();
    for config in [QTableConfig::default(), small_kmeans()] {
        let mut t = train(&s, &config, 3, 100_000);
        let bytes = policy_of(&t, &s).to_bytes();
        let file = PolicyFile::from_bytes(&bytes, "p.bin").unwrap();
        assert_eq!(file.learner.as_str(), "qtable");
        let mut loaded = QTable::from_policy(&file, &s, "p.bin").unwrap();
        assert_eq!(loaded.config(), &config);
        let probes = probe_observations(&s);
        let before = greedy_actions(t.learner.as_mut(), &probes);
        let after = greedy_actions(&mut loaded, &probes);
        assert_eq!(before, after);
        // Not a trivial table: the greedy policy uses several actions.
        let distinct = Action::ALL.iter().filter(|a| after.contains(a)).count();
        assert!(distinct >= 3, "{distinct} distinct greedy actions");
        assert_eq!(
            loaded.table().coverage(),
            t.learner.stats().coverage.unwrap()
        );
    }
}

#[test]
fn loading_on_a_scenario_with_another_pursuer_count_fails_naming_it() {
    let s = Scenario::load("slow-3").unwrap();
    let t = train(&s, &QTableConfig::default(), 3, 1_000);
    let policy = policy_of(&t, &s);
    let four = Scenario::load("slow-4").unwrap();
    let err = QTable::from_policy(&policy, &four, "p.bin")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("pursuer count is 3 in the policy but 4 here"),
        "{err}"
    );
    let mut foreign = policy.clone();
    foreign.learner = evasion::agents::policy::LearnerKind::Dqn;
    let err = QTable::from_policy(&foreign, &s, "p.bin")
        .unwrap_err()
        .to_string();
    assert!(err.contains("learner `dqn`, expected `qtable`"), "{err}");
}

#[test]
fn a_payload_whose_table_does_not_fit_its_discretizer_is_refused() {
    let s = Scenario::load("slow-3").unwrap();
    let learner = build(&QTableConfig::default(), &s, 0).unwrap();
    let mut policy = learner.policy(ScenarioFacts::of(&s), Provenance::default());
    let states = 20_736;
    let short: (FittedDiscretizer, Vec<f32>, Vec<u32>) = (
        learner.discretizer().clone(),
        vec![0.0; (states - 1) * 5],
        vec![0; (states - 1) * 5],
    );
    policy.payload = bincode::serialize(&short).unwrap();
    let err = QTable::from_policy(&policy, &s, "p.bin").unwrap_err();
    assert!(matches!(err, QTableError::BadPayload { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains("103675 values") && msg.contains("20736 states x 5 actions = 103680"),
        "{msg}"
    );
    policy.payload = vec![1, 2, 3];
    let msg = QTable::from_policy(&policy, &s, "p.bin")
        .unwrap_err()
        .to_string();
    assert!(msg.contains("payload does not decode"), "{msg}");
    policy.payload = learner
        .policy(ScenarioFacts::of(&s), Provenance::default())
        .payload;
    policy.settings = "learning_rate = 7.0\n".into();
    let msg = QTable::from_policy(&policy, &s, "p.bin")
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("qtable.learning_rate must be in (0, 1], got 7"),
        "{msg}"
    );
}

#[test]
fn training_resumed_from_a_checkpoint_is_bit_identical() {
    let s = Scenario::load("slow-3").unwrap();
    let held = QTableConfig {
        decision_interval: 4,
        ..QTableConfig::default()
    };
    let batched = |decision_interval| QTableConfig {
        envs: 16,
        decision_interval,
        ..QTableConfig::default()
    };
    for (config, split) in [
        (QTableConfig::default(), 30_000),
        (small_kmeans(), 30_000),
        // Cut inside a held decision, at several points of it.
        (held.clone(), 30_001),
        (held, 30_002),
        // The batched table, cut mid-round (30 005 = 1875 rounds of 16 and 5 steps), with and
        // without held decisions.
        (batched(1), 30_005),
        (batched(4), 30_005),
    ] {
        let uninterrupted = train(&s, &config, 9, 60_000);

        let half = train(&s, &config, 9, split);
        let bytes = half.learner.checkpoint();
        let state = half.state.clone();
        let round = half.round_ahead();
        drop(half);
        let mut learner = build(&config, &s, 9).unwrap();
        learner.restore(&bytes).unwrap();
        let mut resumed = Trainer::resume(&s, Box::new(learner), state, round);
        for _ in split..60_000 {
            resumed.step();
        }
        assert_eq!(resumed.state.episodes, uninterrupted.state.episodes);
        assert_eq!(
            resumed.learner.checkpoint(),
            uninterrupted.learner.checkpoint(),
            "values, visits, epsilon and counters all match"
        );
        assert_eq!(resumed.learner.stats(), uninterrupted.learner.stats());
    }
}

#[test]
fn restore_refuses_other_settings_and_garbage() {
    let s = Scenario::load("slow-3").unwrap();
    let t = train(&s, &QTableConfig::default(), 9, 1_000);
    let bytes = t.learner.checkpoint();
    let other = QTableConfig {
        learning_rate: 0.2,
        ..QTableConfig::default()
    };
    let mut learner = build(&other, &s, 9).unwrap();
    let err = learner.restore(&bytes).unwrap_err().to_string();
    assert!(err.contains("different settings"), "{err}");
    let err = learner.restore(&[0, 1, 2]).unwrap_err().to_string();
    assert!(err.contains("does not decode"), "{err}");
}

#[test]
fn epsilon_decays_per_training_episode_only() {
    let s = Scenario::load("slow-3").unwrap();
    let mut t = train(&s, &QTableConfig::default(), 4, 0);
    while t.step().episode_end.is_none() {}
    assert!((t.learner.epsilon() - 0.5 * 0.999).abs() < 1e-12);
    // A greedy evaluation episode (no learning) leaves the schedule alone.
    let policy = policy_of(&t, &s);
    let mut learner = QTable::from_policy(&policy, &s, "p").unwrap();
    assert_eq!(learner.epsilon(), 0.02);
    let mut fresh = build(&QTableConfig::default(), &s, 4).unwrap();
    evaluate(&s, &mut fresh, 3);
    assert_eq!(fresh.epsilon(), 0.5);
    assert_eq!(fresh.episodes(), 0);
    evaluate(&s, &mut learner, 1);
    assert_eq!(learner.epsilon(), 0.02);
}

#[test]
fn config_reads_from_toml_with_tagged_discretizer_and_names_bad_keys() {
    let text = r#"
        learning_rate = 0.2
        epsilon_decay = 0.99
        discretizer = { kind = "kmeans", k = 64, samples = 5000 }
    "#;
    let c = QTableConfig::from_toml(text).unwrap();
    assert_eq!(c.learning_rate, 0.2);
    assert_eq!(c.discount, 0.9);
    match &c.discretizer {
        DiscretizerConfig::KMeans(k) => {
            assert_eq!((k.k, k.samples, k.max_iterations), (64, 5000, 50));
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(QTableConfig::from_toml(&c.to_toml()).unwrap(), c);
    let d = QTableConfig::default();
    assert_eq!(QTableConfig::from_toml(&d.to_toml()).unwrap(), d);
    assert_eq!(QTableConfig::from_toml("").unwrap(), d);

    let err = QTableConfig::from_toml("learning_rate = 1.5")
        .unwrap_err()
        .to_string();
    assert_eq!(err, "qtable.learning_rate must be in (0, 1], got 1.5");
    let err = QTableConfig::from_toml("discretizer = { kind = \"grid\", wall_margin_m = -1.0 }")
        .unwrap_err()
        .to_string();
    assert_eq!(err, "qtable.discretizer.wall_margin_m must be >= 0, got -1");
    let err = QTableConfig::from_toml("epsilon_start = 0.1\nepsilon_end = 0.2")
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with("qtable.epsilon_end must not exceed"),
        "{err}"
    );
    for bad in [
        "learnin_rate = 0.1",
        "discretizer = { kind = \"grid\", k = 4 }",
        "discretizer = { kind = \"hash\" }",
    ] {
        let err = QTableConfig::from_toml(bad).unwrap_err().to_string();
        assert!(err.contains("do not parse"), "{bad}: {err}");
    }
}

#[test]
fn kmeans_build_is_deterministic_and_learns() {
    let s = Scenario::load("slow-3").unwrap();
    let config = small_kmeans();
    let a = build(&config, &s, 21).unwrap();
    let b = build(&config, &s, 21).unwrap();
    assert_eq!(a.discretizer(), b.discretizer());
    let t = train(&s, &config, 21, 20_000);
    let stats = t.learner.stats();
    assert!(stats.updates == 20_000 && stats.coverage.unwrap() > 0.5);
}

#[test]
fn greedy_actions_match_the_table_along_trajectories() {
    // The one-slot state cache must never hand out a stale state: every action the learner takes
    // is the table's greedy action for the state a fresh lookup gives.
    let s = Scenario::load("slow-3").unwrap();
    let mut t = train(&s, &QTableConfig::default(), 5, 50_000);
    let reference = QTable::from_policy(&policy_of(&t, &s), &s, "p").unwrap();
    let mut env = Env::new(&s);
    let spec = *env.observation_spec();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut obs = vec![0.0; s.observation_size()];
    let mut checked = 0;
    for i in 0..3 {
        let mut expected = Action::Idle;
        play_episode(
            &mut env,
            t.learner.as_mut(),
            eval_episode_seed(9, i),
            ActMode::Greedy,
            &mut rng,
            |w, step| {
                if let Some((action, _)) = step {
                    assert_eq!(action, expected, "step {}", w.step);
                    checked += 1;
                }
                spec.encode(w, &mut obs);
                expected = Action::from_index(reference.table().greedy(reference.state_of(&obs)));
            },
        );
    }
    assert!(checked > 100, "{checked}");
}

/// Held decisions by hand: k = 3, lr = 0.1, omega = 0.5. Three steps in state 0 with rewards 1, 2,
/// 4 under one decision update Q(0, a) once, towards 1 + 0.5*2 + 0.25*4 = 3 plus 0.125 max Q(s'),
/// with s' = state 1 holding a best value of 2: Q(0, a) = 0.1 * (3 + 0.25) = 0.325. The action is
/// the decision's, and no update happens before its last step. A capture inside the next decision
/// updates at once, without bootstrap (see the last case).
#[test]
fn held_decisions_update_once_per_decision_by_hand() {
    let config = QTableConfig {
        discount: 0.5,
        decision_interval: 3,
        ..QTableConfig::default()
    };
    let mut q = toy_learner(config.clone(), 1, vec![0.0, 1.0]);
    // Give state 1 a best value of 2 (a one-step decision ended by a terminal reward of 20).
    learn(&mut q, &[1.0], Action::Right, 20.0, &[0.0], (true, false));
    assert!((q.table().get(1, 4) - 2.0).abs() < 1e-6);
    let a = Action::Forward;
    learn(&mut q, &[0.0], a, 1.0, &[0.0], (false, false));
    learn(
        &mut q,
        &[0.0],
        Action::Backward,
        2.0,
        &[0.0],
        (false, false),
    );
    assert_eq!(
        q.table().get(0, a.index()),
        0.0,
        "no update inside a decision"
    );
    learn(
        &mut q,
        &[0.0],
        Action::Backward,
        4.0,
        &[1.0],
        (false, false),
    );
    assert!((q.table().get(0, a.index()) - 0.325).abs() < 1e-6);
    assert_eq!(q.table().get(0, Action::Backward.index()), 0.0);
    // A decision from state 1 captured on its second step: target 10 + 0.5 * (-4) = 8, no
    // bootstrap, so Q(1, Right) = 2 + 0.1 * (8 - 2) = 2.6.
    learn(&mut q, &[1.0], Action::Right, 10.0, &[1.0], (false, false));
    learn(&mut q, &[1.0], Action::Left, -4.0, &[0.0], (true, false));
    assert!((q.table().get(1, 4) - 2.6).abs() < 1e-6);

    // Greedily, decisions come at steps 0, 3, 6, .. and are held in between.
    let s = Scenario::load("slow-3").unwrap();
    let config = QTableConfig {
        decision_interval: 3,
        epsilon_start: 1.0,
        epsilon_end: 1.0,
        ..QTableConfig::default()
    };
    let mut t = Trainer::new(&s, Box::new(build(&config, &s, 1).unwrap()), 1);
    for _ in 0..2000 {
        t.step();
    }
    let file = t
        .learner
        .policy(ScenarioFacts::of(&s), Provenance::default());
    let mut greedy = QTable::from_policy(&file, &s, "test").unwrap();
    held_play::assert_greedy_holds(&mut greedy, &s, eval_episode_seed(2, 0), 3, 150);
}

/// The batched table (`envs = 4` on one batched simulator) learns exactly what the same table
/// learns from four lone `Env`s stepped in turn: the same actions from the same draws, every
/// game's steps in order, episodes reseeded as they end, the reward schedule moved per episode
/// and applied from the next round.
#[test]
fn the_batched_table_is_four_lone_games_stepped_in_turn() {
    use evasion::learn::train::schedule::RewardSchedule;
    use evasion::sim::seeds::{agent_seed, train_episode_seed};
    let s = Scenario::load("fast-3").unwrap();
    let config = QTableConfig {
        envs: 4,
        decision_interval: 3,
        ..QTableConfig::default()
    };
    let (run_seed, rounds) = (5, 3000usize);
    let batched = train(&s, &config, run_seed, (rounds * 4) as u64);

    let mut learner = build(&config, &s, run_seed).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(agent_seed(run_seed));
    let mut schedule = RewardSchedule::new(&s.reward.schedule);
    let n = s.observation_size();
    let mut envs: Vec<Env> = (0..4)
        .map(|i| {
            let mut env = Env::new(&s);
            env.set_weights(schedule.weights());
            env.reset(train_episode_seed(run_seed, i));
            env
        })
        .collect();
    let mut started = 4;
    let mut obs = vec![0.0f32; 4 * n];
    for (env, row) in envs.iter().zip(obs.chunks_exact_mut(n)) {
        env.observe(row);
    }
    let mut next = vec![0.0f32; n];
    let mut actions = [Action::Idle; 4];
    let mut episodes = 0;
    for _ in 0..rounds {
        learner.act_envs(&obs, &mut actions, &mut rng);
        let weights = schedule.weights();
        for (i, env) in envs.iter_mut().enumerate() {
            env.set_weights(weights);
            let r = env.step(actions[i]);
            env.observe(&mut next);
            let row = &mut obs[i * n..(i + 1) * n];
            learner.learn_env(
                i,
                &Transition {
                    observation: row,
                    action: actions[i],
                    reward: r.reward.total,
                    next_observation: &next,
                    terminated: r.terminated,
                    truncated: false,
                },
                &mut rng,
            );
            row.copy_from_slice(&next);
            if let Some(outcome) = r.outcome {
                learner.end_episode();
                episodes += 1;
                schedule.on_episode_end(outcome != evasion::sim::Outcome::Captured);
                env.reset(train_episode_seed(run_seed, started));
                started += 1;
                env.observe(row);
            }
        }
    }
    assert!(episodes > 20, "episodes ended: {episodes}");
    assert_eq!(batched.state.episodes, episodes);
    assert_eq!(batched.learner.checkpoint(), learner.checkpoint());
}
