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

use crate::agents::planner::{PlannerConfig, TeacherConfig};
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
    /// The planner as a teacher (`agents::planner::Teacher`): each drive's value from the state
    /// alone, every drive searched with the same budget and no early stop; the label is the best
    /// drive, a soft target softmax(value / temperature) over the five values.
    Teacher(TeacherConfig),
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
    /// Soft targets (stateless expert and teacher): each state's target is
    /// softmax(score / temperature) over the best score of a plan starting with each action. For
    /// the stateless planner the scores are in metres within a tier, tiers 1e9 apart, so a failing
    /// action gets no weight beside a surviving one; for the teacher they are its values, on a
    /// scale from 0 (a capture now) to 2. 0 trains on the chosen action alone.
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
    /// Whether these settings can distill; the error names the key and the value.
    pub fn check(&self) -> Result<(), DistillConfigError> {
        let bad = |key: &'static str, message: String| Err(DistillConfigError { key, message });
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
        if self.soft_temperature > 0.0 && self.expert == Expert::Stateful {
            return bad(
                "soft_temperature",
                format!(
                    "needs expert = \"stateless\" or the teacher (the scores of a decision made \
                     afresh), got {}",
                    self.soft_temperature
                ),
            );
        }
        if let Expert::Teacher(TeacherConfig { budget: 0, .. }) = self.expert {
            return bad("expert.teacher.budget", "must be >= 1, got 0".into());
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

/// A distillation setting that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("distill.{key} {message}")]
pub struct DistillConfigError {
    pub key: &'static str,
    pub message: String,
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
    config.check().map_err(|e| e.to_string())?;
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
mod tests;
