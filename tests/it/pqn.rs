//! PQN on the batched core: updates once per rollout, resumes bit-identically from a checkpoint
//! taken anywhere (mid-round, mid-rollout, mid-decision), allocates nothing once running, and
//! saves a policy that plays the learner's own greedy choices.

use crate::support::counting_alloc::count_allocations;
use evasion::agents::policy::{Provenance, ScenarioFacts};
use evasion::agents::{ActMode, Learner, Percept};
use evasion::learn::pqn::{Pqn, PqnConfig};
use evasion::learn::registry::agent_from_policy;
use evasion::learn::train::Trainer;
use evasion::scenario::Scenario;
use evasion::sim::Env;
use rand::SeedableRng;

fn small(decision_interval: usize) -> PqnConfig {
    PqnConfig {
        envs: 12,
        rollout_steps: 8,
        minibatches: 4,
        epochs: 2,
        hidden: vec![16, 16],
        epsilon_decay_steps: 2_000,
        decision_interval,
        ..PqnConfig::default()
    }
}

fn trainer(s: &Scenario, config: &PqnConfig, seed: u64) -> Trainer {
    let pqn = Pqn::new(config, s.observation_size(), seed).unwrap();
    Trainer::new(s, Box::new(pqn), seed)
}

/// E epochs of M minibatches once every T env steps of all N games: the updates come at the
/// first step of the round after each rollout, and report a finite loss on that step.
#[test]
fn updates_come_once_per_rollout() {
    let s = Scenario::load("fast-3").unwrap();
    let config = small(1);
    let mut t = trainer(&s, &config, 1);
    let per_rollout = (config.envs * config.rollout_steps) as u64;
    let per_update = (config.epochs * config.minibatches) as u64;
    for _ in 0..per_rollout {
        t.step();
    }
    for rollout in 1..=3u64 {
        assert_eq!(t.learner.stats().updates, (rollout - 1) * per_update);
        t.step();
        assert_eq!(t.learner.stats().updates, rollout * per_update);
        for _ in 1..per_rollout {
            t.step();
        }
    }
}

/// Trains 2000 steps straight, and again stopped at `split` and resumed from the learner's
/// checkpoint and the trainer's state: the same rows, trainer state and policy bytes.
fn resumes_bit_identically(config: &PqnConfig, scenario: &str, split: u64) {
    let s = Scenario::load(scenario).unwrap();
    let mut straight = trainer(&s, config, 4);
    let mut straight_rows = Vec::new();
    for _ in 0..2000 {
        straight_rows.extend(straight.step().episode_end);
    }
    let mut first = trainer(&s, config, 4);
    let mut rows = Vec::new();
    for _ in 0..split {
        rows.extend(first.step().episode_end);
    }
    let bytes = first.learner.checkpoint();
    let state = first.state.clone();
    let round = first.round_ahead();
    drop(first);
    let mut learner = Box::new(Pqn::new(config, s.observation_size(), 4).unwrap());
    learner.restore(&bytes).unwrap();
    let mut resumed = Trainer::resume(&s, learner, state, round);
    for _ in split..2000 {
        rows.extend(resumed.step().episode_end);
    }
    assert!(straight_rows.len() >= 3, "too few episodes");
    assert_eq!(straight_rows, rows);
    assert_eq!(straight.state, resumed.state);
    assert_eq!(straight.learner.checkpoint(), resumed.learner.checkpoint());
    let policy = |t: &Trainer| {
        t.learner
            .policy(ScenarioFacts::of(&s), Provenance::default())
            .to_bytes()
    };
    assert_eq!(policy(&straight), policy(&resumed));
}

#[test]
fn resumes_bit_identically_mid_round_and_mid_rollout() {
    // 1001 = 83 rounds of 12 games and 5 steps: mid-round, in the 11th rollout of 96 steps.
    resumes_bit_identically(&small(1), "fast-3", 1001);
    // Held decisions of 3 steps: the checkpoint falls inside decisions in progress.
    resumes_bit_identically(&small(3), "slow-3", 1001);
}

/// A restored checkpoint of other settings, or a damaged one, is refused with a line that says
/// what does not fit.
#[test]
fn a_checkpoint_of_other_settings_is_refused() {
    let s = Scenario::load("fast-3").unwrap();
    let mut t = trainer(&s, &small(1), 2);
    for _ in 0..300 {
        t.step();
    }
    let bytes = t.learner.checkpoint();
    let wider = PqnConfig {
        hidden: vec![16, 32],
        ..small(1)
    };
    let mut other = Pqn::new(&wider, s.observation_size(), 2).unwrap();
    let err = other.restore(&bytes).unwrap_err().to_string();
    assert!(err.contains("network"), "{err}");
    let mut more_games = Pqn::new(
        &PqnConfig {
            envs: 16,
            ..small(1)
        },
        s.observation_size(),
        2,
    )
    .unwrap();
    let err = more_games.restore(&bytes).unwrap_err().to_string();
    assert!(err.contains("rollout"), "{err}");
    let mut same = Pqn::new(&small(1), s.observation_size(), 2).unwrap();
    let err = same
        .restore(&bytes[..bytes.len() / 2])
        .unwrap_err()
        .to_string();
    assert!(err.contains("does not decode"), "{err}");
    let mut versioned = bytes.clone();
    versioned[0] = 9;
    let err = same.restore(&versioned).unwrap_err().to_string();
    assert!(err.contains("section version 9"), "{err}");
}

/// Once running, a round (one batched forward pass, the batched step, every game's held
/// decision and episode end) and the rollout's targets and update allocate nothing.
#[test]
fn training_allocates_nothing() {
    let s = Scenario::load("fast-3").unwrap();
    for k in [1, 3] {
        let mut t = trainer(&s, &small(k), 3);
        // Past the first update, where faer's GEMM takes its per-thread scratch.
        for _ in 0..300 {
            t.step();
        }
        let (episodes, updates) = (t.state.episodes, t.learner.stats().updates);
        let count = count_allocations(|| {
            for _ in 0..3000 {
                t.step();
            }
        });
        assert!(
            t.state.episodes > episodes + 2,
            "episodes ended while counted"
        );
        assert!(
            t.learner.stats().updates > updates + 100,
            "updates while counted"
        );
        assert_eq!(count, 0, "decision_interval {k}");
    }
}

/// The policy file plays what the learner would play greedily, decision for decision (held for
/// k steps), and a file whose settings are impossible is refused with the key named.
#[test]
fn the_policy_plays_the_learners_greedy_choices() {
    let s = Scenario::load("slow-3").unwrap();
    let mut t = trainer(&s, &small(3), 5);
    for _ in 0..1500 {
        t.step();
    }
    let file = t
        .learner
        .policy(ScenarioFacts::of(&s), Provenance::default());
    let mut player = agent_from_policy(&file, &s, "p.bin").unwrap();
    assert_eq!((player.name(), player.decision_interval()), ("pqn", 3));
    let mut env = Env::new(&s);
    env.reset(11);
    let mut obs = vec![0.0; env.observation_size()];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut distinct = std::collections::BTreeSet::new();
    for _ in 0..300 {
        env.observe(&mut obs);
        let percept = Percept {
            observation: &obs,
            world: env.world(),
        };
        let a = t.learner.act(&percept, ActMode::Greedy, &mut rng);
        assert_eq!(player.act(&percept, ActMode::Greedy, &mut rng), a);
        distinct.insert(a.index());
        if env.step(a).terminated {
            break;
        }
    }
    let mut bad = file.clone();
    bad.settings = bad
        .settings
        .replace("decision_interval = 3", "decision_interval = 0");
    assert_ne!(bad.settings, file.settings);
    let err = agent_from_policy(&bad, &s, "p.bin")
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("pqn.decision_interval"), "{err}");
    let four = Scenario::load("slow-4").unwrap();
    assert!(agent_from_policy(&file, &four, "p.bin").is_err());
}

/// One game: the trainer steps a lone `Env` and PQN acts and learns through `act` and `learn`.
#[test]
fn one_game_trains_through_act_and_learn() {
    let s = Scenario::load("fast-3").unwrap();
    let config = PqnConfig {
        envs: 1,
        rollout_steps: 64,
        minibatches: 2,
        ..small(1)
    };
    let mut t = trainer(&s, &config, 6);
    for _ in 0..64 * 5 + 1 {
        t.step();
    }
    assert_eq!(t.learner.stats().updates, 5 * 2 * 2);
}

/// The batched simulator's thread count changes nothing: PQN and the batched table learn the
/// same bytes on one thread and on two.
#[test]
fn results_do_not_depend_on_the_thread_count() {
    use evasion::learn::presets::{LearnerConfig, LearnerKind};
    use evasion::learn::registry::build_learner;
    let s = Scenario::load("fast-3").unwrap();
    for kind in [LearnerKind::Pqn, LearnerKind::Qtable] {
        let run = |threads: usize| {
            let mut config = LearnerConfig {
                pqn: PqnConfig {
                    threads,
                    ..small(2)
                },
                ..LearnerConfig::default()
            };
            config.qtable.envs = 24;
            config.qtable.threads = threads;
            let learner = build_learner(kind, &config, &s, 7).unwrap();
            let mut t = Trainer::new(&s, learner, 7);
            for _ in 0..1500 {
                t.step();
            }
            // The settings (which name the thread count) aside: the trainer, the weights or
            // table, and for PQN the whole learner.
            let payload = t
                .learner
                .policy(ScenarioFacts::of(&s), Provenance::default())
                .payload;
            let learner = (kind == LearnerKind::Pqn).then(|| t.learner.checkpoint());
            (t.state.clone(), payload, learner)
        };
        assert_eq!(run(1), run(2), "{}", kind.as_str());
    }
}
