//! Distilling the planner into the DQN's network (DAgger, Ross, Gordon and Bagnell 2011): can the
//! same MLP represent a near-perfect evader? A separate agent, so the pure-RL result stays clean.
//!
//! Iteration 0 plays the planner itself and records (observation, planner action) at every state.
//! Each later iteration plays the current network greedily, still asking the planner what it would
//! do in every state the network visits, and adds those labels: the data follows the states the
//! learner reaches, not only the expert's. After every iteration the network is trained on all the
//! data so far by softmax cross-entropy on its five outputs (read as action logits), with Adam.
//! Episodes come from the training half of the seed space; the result is an ordinary DQN policy
//! file (`evasion eval --policy`, `watch --policy`). With a labels file ([`store`]) the labels
//! outlive the run: a stopped run continues, and a network of another width learns from the
//! same states. Test episodes, from the held-out half, measure how well the network agrees with
//! the expert on states it was not trained on.

mod fit;
mod label;
mod store;

use crate::agents::planner::PlannerConfig;
use crate::agents::policy::{PolicyFile, Provenance, ScenarioFacts};
use crate::agents::Learner;
use crate::learn::dqn::agent::{Dqn, DqnConfig};
use crate::learn::nn::adam::{Adam, AdamConfig};
use crate::learn::nn::mlp::Mlp;
use crate::scenario::Scenario;
use crate::sim::seeds;
use crate::sim::Action;
use fit::{agreement, train, Dataset};
use label::{label_episodes, play_greedy};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use store::{IterationRecord, LabelSource, LabellingStudent, LabelsFile};

/// Where the labels come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Expert {
    /// The planner as it plays: it remembers its committed plan, so a label depends on the states
    /// before this one too.
    Stateful,
    /// A decision made afresh from each state alone (`Planner::decide_afresh`): the label is a
    /// function of the state, which is what a network of the observation can hold.
    Stateless,
}

/// Settings of a distillation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DistillConfig {
    /// Hidden widths of the network (the DQN's default, so the question is about that network).
    pub hidden: Vec<usize>,
    /// DAgger iterations (the first plays the planner).
    pub iterations: usize,
    /// Episodes played per iteration.
    pub episodes: u64,
    /// Passes over the data after each iteration.
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f32,
    /// Who labels the states.
    pub expert: Expert,
    /// Soft targets (stateless expert only): each state's target is softmax(score / temperature)
    /// over the planner's best score of a plan starting with each action (scores in metres within
    /// a tier, tiers 1e9 apart, so a failing action gets no weight beside a surviving one); 0
    /// trains on the chosen action alone.
    pub soft_temperature: f64,
    /// The expert: the planner's settings (the default planner unless set).
    pub planner: PlannerConfig,
    /// Threads that play and label an iteration's episodes (the planner's labels are the
    /// expensive part); the data, and so the result, do not depend on it.
    pub threads: usize,
    /// Held-out episodes the expert plays after training, each of its states labelled, to
    /// measure the network's agreement with it off the training data (0: none).
    pub test_episodes: u64,
    /// Seed base of the test episodes (the held-out stream `evasion eval --seed-base` plays).
    pub test_seed_base: u64,
    /// Validation episodes (the training half's validation stream of the seed) the network plays
    /// greedily after training: a success measured where settings may be chosen (0: none).
    pub validation_episodes: u64,
}

impl Default for DistillConfig {
    fn default() -> Self {
        DistillConfig {
            hidden: DqnConfig::default().hidden,
            iterations: 6,
            episodes: 40,
            epochs: 8,
            batch_size: 256,
            learning_rate: 1e-3,
            expert: Expert::Stateful,
            soft_temperature: 0.0,
            planner: PlannerConfig::default(),
            threads: 1,
            test_episodes: 0,
            test_seed_base: 0,
            validation_episodes: 0,
        }
    }
}

impl DistillConfig {
    pub fn validate(&self) -> Result<(), String> {
        let bad = |key: &str, v: String| Err(format!("distill.{key} {v}"));
        if self.iterations == 0 {
            return bad("iterations", "must be >= 1, got 0".into());
        }
        if self.episodes == 0 {
            return bad("episodes", "must be >= 1, got 0".into());
        }
        if self.batch_size == 0 {
            return bad("batch_size", "must be >= 1, got 0".into());
        }
        if self.threads == 0 {
            return bad("threads", "must be >= 1, got 0".into());
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad(
                "learning_rate",
                format!("must be > 0, got {}", self.learning_rate),
            );
        }
        if !(self.soft_temperature.is_finite() && self.soft_temperature >= 0.0) {
            return bad(
                "soft_temperature",
                format!("must be finite and >= 0, got {}", self.soft_temperature),
            );
        }
        if self.soft_temperature > 0.0 && self.expert != Expert::Stateless {
            return bad(
                "soft_temperature",
                format!(
                    "needs expert = \"stateless\" (the scores of a decision made afresh), got {}",
                    self.soft_temperature
                ),
            );
        }
        if self.hidden.contains(&0) {
            return bad(
                "hidden",
                format!("widths must be >= 1, got {:?}", self.hidden),
            );
        }
        Ok(())
    }
}

/// What one iteration did, for the progress lines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationReport {
    pub iteration: usize,
    /// Labelled states so far.
    pub samples: usize,
    /// Whether this iteration's states were labelled now (false: read from the labels file).
    pub labelled_now: bool,
    /// Success of the episodes played in this iteration (the planner's in iteration 0).
    pub play_success: f64,
    /// Share of the data where the network now picks the planner's action.
    pub agreement: f64,
    /// Mean cross-entropy of the last epoch.
    pub loss: f64,
}

/// The network's agreement with the expert on the expert's own states in held-out episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TestReport {
    pub episodes: u64,
    pub seed_base: u64,
    pub states: usize,
    /// The expert's success on these episodes.
    pub expert_success: f64,
    /// Share of the states where the network picks the expert's action.
    pub agreement: f64,
}

/// A distillation's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Distilled {
    pub policy: PolicyFile,
    /// Labelled states the network learned from.
    pub samples: usize,
    /// With `test_episodes > 0`.
    pub test: Option<TestReport>,
    /// The network's success on the validation episodes, with `validation_episodes > 0`.
    pub validation_success: Option<f64>,
}

/// Distills the planner on `scenario`; `on_iteration` sees each iteration's report. With
/// `labels`, the iterations the file holds are read instead of labelled, and each newly
/// labelled iteration is written to it before the network trains on it.
pub fn distill(
    scenario: &Scenario,
    config: &DistillConfig,
    seed: u64,
    command: &str,
    labels: Option<&Path>,
    mut on_iteration: impl FnMut(&IterationReport),
) -> Result<Distilled, String> {
    config.validate()?;
    let expert = config.planner.check().map_err(|e| e.to_string())?;
    let dim = scenario.observation_size();
    let source = LabelSource::of(scenario, config, seed);
    let student = LabellingStudent::of(config);
    let opened = match labels {
        Some(path) => LabelsFile::open(path, &source, &student, config.iterations, dim)?,
        None => None,
    };
    let mut file = opened.unwrap_or(LabelsFile {
        source,
        student,
        iterations: Vec::new(),
        data: Dataset::new(dim),
    });
    let mut sizes = vec![dim];
    sizes.extend(&config.hidden);
    sizes.push(Action::COUNT);
    let mut rng = ChaCha8Rng::seed_from_u64(seeds::agent_seed(seed));
    let mut net = Mlp::new(&sizes, &mut rng).map_err(|e| e.to_string())?;
    let mut adam = Adam::new(
        &net,
        AdamConfig {
            learning_rate: config.learning_rate,
            ..AdamConfig::default()
        },
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(config.threads)
        .build()
        .map_err(|e| format!("distill: no thread pool of {}: {e}", config.threads))?;
    for iteration in 0..config.iterations {
        let recorded = file.iterations.get(iteration).copied();
        let record = match recorded {
            Some(r) => r,
            None => {
                // Iteration 0 plays the planner; later ones the network as it is now.
                let student = (iteration > 0).then_some(&net);
                let first = iteration as u64 * config.episodes;
                let seeds: Vec<u64> = (first..first + config.episodes)
                    .map(|e| seeds::train_episode_seed(seed, e))
                    .collect();
                let episodes = label_episodes(&pool, scenario, config, &expert, &seeds, student);
                for e in &episodes {
                    file.data.push(e);
                }
                let record = IterationRecord {
                    states: file.data.len() as u64,
                    escaped: episodes.iter().filter(|e| e.escaped).count() as u64,
                };
                file.iterations.push(record);
                if let Some(path) = labels {
                    file.save(path)?;
                }
                record
            }
        };
        let n = record.states as usize;
        let loss = train(
            &mut net,
            &mut adam,
            &file.data,
            n,
            config.epochs,
            config.batch_size,
            &mut rng,
        );
        on_iteration(&IterationReport {
            iteration,
            samples: n,
            labelled_now: recorded.is_none(),
            play_success: record.escaped as f64 / config.episodes as f64,
            agreement: agreement(&net, &file.data, n),
            loss,
        });
    }
    let samples = file.iterations[config.iterations - 1].states as usize;
    let test = (config.test_episodes > 0).then(|| {
        let seeds: Vec<u64> = (0..config.test_episodes)
            .map(|i| seeds::eval_episode_seed(config.test_seed_base, i))
            .collect();
        let episodes = label_episodes(&pool, scenario, config, &expert, &seeds, None);
        let mut states = Dataset::new(dim);
        for e in &episodes {
            states.push(e);
        }
        TestReport {
            episodes: config.test_episodes,
            seed_base: config.test_seed_base,
            states: states.len(),
            expert_success: episodes.iter().filter(|e| e.escaped).count() as f64
                / config.test_episodes as f64,
            agreement: agreement(&net, &states, states.len()),
        }
    });
    let validation_success = (config.validation_episodes > 0).then(|| {
        let seeds: Vec<u64> = (0..config.validation_episodes)
            .map(|i| seeds::validation_episode_seed(seed, i))
            .collect();
        let escaped = play_greedy(&pool, scenario, &net, &seeds);
        escaped.iter().filter(|&&e| e).count() as f64 / config.validation_episodes as f64
    });
    let dqn_config = DqnConfig {
        hidden: config.hidden.clone(),
        ..DqnConfig::default()
    };
    let learner = Dqn::with_network(dqn_config, net).map_err(|e| e.to_string())?;
    Ok(Distilled {
        policy: learner.policy(
            ScenarioFacts::of(scenario),
            Provenance::new(command, seed, samples as u64),
        ),
        samples,
        test,
        validation_success,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An expert of a hundredth of the default budget: these tests check the distillation, not
    /// the planner, whose default search costs seconds per episode.
    fn light_expert() -> PlannerConfig {
        PlannerConfig {
            budget: 200,
            heavy_budget: 200,
            ..PlannerConfig::default()
        }
    }

    fn short(expert: Expert) -> DistillConfig {
        DistillConfig {
            iterations: 2,
            episodes: 2,
            epochs: 4,
            expert,
            planner: light_expert(),
            ..DistillConfig::default()
        }
    }

    #[test]
    fn a_short_distillation_learns_to_agree_with_the_planner_whatever_the_thread_count() {
        let s = Scenario::load("slow-3").unwrap();
        let config = short(Expert::Stateful);
        let mut reports = Vec::new();
        let a = distill(&s, &config, 3, "test", None, |r| reports.push(*r)).unwrap();
        assert_eq!(reports.len(), 2);
        assert!(reports[1].samples > reports[0].samples);
        assert_eq!(a.samples, reports[1].samples);
        assert!(reports.iter().all(|r| r.labelled_now));
        // Five actions: chance agreement is about 0.2.
        assert!(reports[1].agreement > 0.4, "{reports:?}");
        // Replayed on two threads: the same labels in the same order, so the same bytes.
        let two = DistillConfig {
            threads: 2,
            ..config.clone()
        };
        let b = distill(&s, &two, 3, "test", None, |_| {}).unwrap();
        assert_eq!(a.policy.to_bytes(), b.policy.to_bytes());
        assert!(DistillConfig {
            threads: 0,
            ..DistillConfig::default()
        }
        .validate()
        .unwrap_err()
        .contains("distill.threads"));
        assert!(DistillConfig {
            episodes: 0,
            ..DistillConfig::default()
        }
        .validate()
        .unwrap_err()
        .contains("distill.episodes"));
    }

    /// The stateless expert with soft targets: a short run agrees with its labels better than
    /// chance, replays bit for bit, and soft targets without it are refused.
    #[test]
    fn a_stateless_soft_distillation_learns_and_is_deterministic() {
        let s = Scenario::load("slow-3").unwrap();
        let config = DistillConfig {
            episodes: 1,
            soft_temperature: 20.0,
            ..short(Expert::Stateless)
        };
        let mut reports = Vec::new();
        let a = distill(&s, &config, 3, "test", None, |r| reports.push(*r)).unwrap();
        assert!(reports[1].samples > reports[0].samples);
        assert!(reports[1].agreement > 0.3, "{reports:?}");
        let b = distill(&s, &config, 3, "test", None, |_| {}).unwrap();
        assert_eq!(a.policy.to_bytes(), b.policy.to_bytes());
        let err = DistillConfig {
            soft_temperature: 5.0,
            ..DistillConfig::default()
        }
        .validate()
        .unwrap_err();
        assert!(err.contains("distill.soft_temperature"), "{err}");
    }

    /// A run stopped after its first iteration and started again with the same labels file ends
    /// in the bytes of an unbroken run, labelling only the second iteration; a wider network
    /// learns from the recorded iterations, but cannot extend them; a file labelled otherwise,
    /// or damaged, is refused by name.
    #[test]
    fn a_labels_file_continues_a_run_and_teaches_another_width() {
        let s = Scenario::load("fast-3").unwrap();
        let config = DistillConfig {
            episodes: 1,
            ..short(Expert::Stateless)
        };
        let unbroken = distill(&s, &config, 5, "test", None, |_| {}).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("labels.bin");
        let first = DistillConfig {
            iterations: 1,
            ..config.clone()
        };
        distill(&s, &first, 5, "test", Some(&path), |_| {}).unwrap();
        let one_iteration = std::fs::read(&path).unwrap();
        let mut reports = Vec::new();
        let continued = distill(&s, &config, 5, "test", Some(&path), |r| reports.push(*r)).unwrap();
        assert_eq!(
            reports.iter().map(|r| r.labelled_now).collect::<Vec<_>>(),
            [false, true]
        );
        assert_eq!(continued.policy.to_bytes(), unbroken.policy.to_bytes());
        assert!(std::fs::read(&path).unwrap().len() > one_iteration.len());

        // Another width: trained on both recorded iterations, labelling nothing.
        let wide = DistillConfig {
            hidden: vec![16, 16],
            ..config.clone()
        };
        let mut reports = Vec::new();
        let w = distill(&s, &wide, 5, "test", Some(&path), |r| reports.push(*r)).unwrap();
        assert!(reports.iter().all(|r| !r.labelled_now));
        assert_eq!(w.samples, continued.samples);
        let more = DistillConfig {
            iterations: 3,
            ..wide.clone()
        };
        let err = distill(&s, &more, 5, "test", Some(&path), |_| {}).unwrap_err();
        assert!(err.contains("followed a student [64, 64]"), "{err}");

        let err = distill(&s, &config, 6, "test", Some(&path), |_| {}).unwrap_err();
        assert!(err.contains("recorded with another seed"), "{err}");
        let slow = Scenario::load("slow-3").unwrap();
        let err = distill(&slow, &config, 5, "test", Some(&path), |_| {}).unwrap_err();
        assert!(err.contains("recorded with another scenario"), "{err}");

        let bytes = std::fs::read(&path).unwrap();
        let damaged = dir.path().join("damaged.bin");
        for (what, b, expected) in [
            ("cut", bytes[..bytes.len() - 7].to_vec(), "truncated"),
            (
                "flipped",
                {
                    let mut b = bytes.clone();
                    let last = b.len() - 1;
                    b[last] ^= 1;
                    b
                },
                "corrupted",
            ),
            (
                "policy",
                unbroken.policy.to_bytes(),
                "not an evasion labels file",
            ),
        ] {
            std::fs::write(&damaged, &b).unwrap();
            let err = distill(&s, &config, 5, "test", Some(&damaged), |_| {}).unwrap_err();
            assert!(
                err.contains(expected) && err.contains("damaged.bin"),
                "{what}: {err}"
            );
        }

        // Well-formed files (re-framed after the edit) holding a value no labelling writes.
        let recorded = LabelsFile::from_bytes(&bytes).unwrap();
        let n = recorded.data.len();
        let mut nan = recorded.clone();
        nan.data.obs[recorded.data.dim + 3] = f32::NAN;
        let mut soft = recorded.clone();
        soft.data.targets = vec![[0.2; Action::COUNT]; n];
        soft.data.targets[n - 1] = [0.5, 0.5, 0.5, 0.0, 0.0];
        for (file, expected) in [
            (
                nan,
                "record 1: observation value 3 is NaN, observations must be finite".to_string(),
            ),
            (
                soft,
                format!(
                    "record {}: soft targets sum to 1.5, a distribution sums to 1",
                    n - 1
                ),
            ),
        ] {
            std::fs::write(&damaged, file.to_bytes()).unwrap();
            let err = distill(&s, &config, 5, "test", Some(&damaged), |_| {}).unwrap_err();
            assert_eq!(err, format!("labels {}: {expected}", damaged.display()));
        }
    }

    /// The test episodes: the expert's own held-out states, each labelled, and the network's
    /// agreement on them.
    #[test]
    fn test_episodes_measure_agreement_off_the_training_data() {
        let s = Scenario::load("slow-3").unwrap();
        let config = DistillConfig {
            iterations: 1,
            episodes: 2,
            test_episodes: 2,
            test_seed_base: 2_000_000,
            validation_episodes: 4,
            ..short(Expert::Stateless)
        };
        let d = distill(&s, &config, 3, "test", None, |_| {}).unwrap();
        let t = d.test.expect("asked for test episodes");
        assert_eq!((t.episodes, t.seed_base), (2, 2_000_000));
        assert!(t.states > 2);
        assert!(
            (0.0..=1.0).contains(&t.agreement) && t.agreement > 0.2,
            "{t:?}"
        );
        assert!([0.0, 0.5, 1.0].contains(&t.expert_success), "{t:?}");
        let v = d.validation_success.expect("asked for validation episodes");
        assert!([0.0, 0.25, 0.5, 0.75, 1.0].contains(&v), "{v}");
        let none = distill(
            &s,
            &DistillConfig {
                test_episodes: 0,
                ..config
            },
            3,
            "test",
            None,
            |_| {},
        );
        assert_eq!(none.unwrap().test, None);
    }
}
