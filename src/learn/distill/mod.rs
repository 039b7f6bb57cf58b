//! Distilling the planner into the DQN's network (DAgger, Ross, Gordon and Bagnell 2011): can the
//! same MLP represent a near-perfect evader? A separate agent, so the pure-RL result stays clean.
//!
//! Iteration 0 plays the planner itself and records (observation, planner action) at every state.
//! Each later iteration i plays the current network, mixed with the expert as Ross et al. do
//! (the expert's action with probability beta_i = `beta_decay`^i, the network's greedy one
//! otherwise), still asking the planner what it would do in every state visited, and adds those
//! labels: the data follows the states the learner reaches, not only the expert's. After every
//! iteration the network is trained on all the data so far, with Adam: by softmax cross-entropy
//! on its five outputs (read as action logits), or, with the teacher, by regressing them on the
//! teacher's five values ([`Loss`]). Episodes come from the training half of the seed space; the
//! result is an ordinary DQN policy file (`evasion eval --policy`, `watch --policy`) whose
//! settings record the distillation's. With a labels file ([`store`]) the labels outlive the run:
//! a stopped run continues, and a network of another width or loss starts from the same
//! iteration 0 and labels its own rounds. Test episodes measure how well the network agrees with
//! the expert on the expert's states in episodes it was not trained on. With the teacher's `hold`
//! k > 1 the student's decisions hold k steps, as a learner's `decision_interval` does: only the
//! decision steps are labelled, each drive valued held for k steps, and the policy file plays so.

mod fit;
mod label;
mod store;
mod student;

use crate::agents::planner::{ActionSet, PlannerConfig, TeacherConfig};
use crate::agents::policy::{PolicyFile, Provenance, ScenarioFacts};
use crate::agents::Learner;
use crate::learn::dqn::agent::{Dqn, DqnConfig};
use crate::learn::held::MAX_DECISION_INTERVAL;
use crate::learn::linear::LinearSchedule;
use crate::learn::nn::adam::{Adam, AdamConfig};
use crate::learn::nn::mlp::Mlp;
use crate::scenario::Scenario;
use crate::sim::seeds;
pub use fit::Agreement;
use fit::{agreement, train, Dataset};
use label::{label_episodes, play_greedy, Player};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use store::{IterationRecord, LabelSource, LabellingStudent, LabelsFile, StudentRun};
pub use student::{recorded_action_set, TrackedStudent};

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

/// What the network's outputs are trained towards.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Loss {
    /// Softmax cross-entropy towards the expert's action, or its soft target.
    #[default]
    CrossEntropy,
    /// Squared error towards the teacher's five values (`Planner::action_values`): the outputs
    /// become the values, their argmax the action (Rusu et al. 2016's regression of Q-values).
    ValueRegression,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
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
    /// Passes over all the data after the last iteration, the step size falling linearly from
    /// `learning_rate` towards 0 over them (the last at `learning_rate / final_epochs`): DAgger
    /// trains at a fixed step size between rounds, and this measures how much closer a falling
    /// one fits the aggregate (docs/study.md, "Distilling the planner": little).
    /// No labelled state depends on it, so a labels file's run serves every value. Written only
    /// when set, so a distilled policy without it reads as it always did.
    #[serde(skip_serializing_if = "is_zero")]
    pub final_epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f32,
    /// Who labels the states.
    pub expert: Expert,
    /// What the network's outputs choose among: eq. 20's five drives, or `flee` and headings
    /// held by the planner's tracker (the teacher only). Written only when not the drives, so a
    /// distilled policy of the drives reads as it always did.
    #[serde(skip_serializing_if = "ActionSet::is_drives")]
    pub actions: ActionSet,
    /// Soft targets (stateless expert and teacher): each state's target is
    /// softmax(score / temperature) over the best score of a plan starting with each action. For
    /// the stateless planner the scores are in metres within a tier, tiers 1e9 apart, so a failing
    /// action gets no weight beside a surviving one; for the teacher they are its values, on a
    /// scale from 0 (a capture now) to 2. 0 trains on the chosen action alone.
    pub soft_temperature: f64,
    /// What the outputs are trained towards.
    pub loss: Loss,
    /// DAgger's mixing schedule (Ross, Gordon and Bagnell 2011): iteration i plays the expert's
    /// action with probability beta_i = `beta_decay`^i in each state and the network's
    /// otherwise; iteration 0 is the expert's own episodes, and 0 makes every later round the
    /// network's own play.
    pub beta_decay: f64,
    /// Agreement within epsilon: the network's action counts as the teacher's where its value is
    /// at most this far below the best one (the teacher's scale, 0 to 2; 0.05 is 7.5 m of a slow
    /// margin capped at 150 m).
    pub agreement_epsilon: f64,
    /// The expert: the planner's settings (the default planner unless set).
    pub planner: PlannerConfig,
    /// Threads that play and label an iteration's episodes (the planner's labels are the
    /// expensive part); the data, and so the result, do not depend on it.
    pub threads: usize,
    /// Episodes the expert plays after training, each of its states labelled, to measure the
    /// network's agreement with it off the training data (0: none).
    pub test_episodes: u64,
    /// Seed base of the test episodes in the held-out stream `evasion eval --seed-base` plays;
    /// none: the validation stream of the training half, after the validation episodes, where
    /// settings may be chosen.
    pub test_seed_base: Option<u64>,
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
            final_epochs: 0,
            batch_size: 256,
            learning_rate: 1e-3,
            expert: Expert::Stateful,
            actions: ActionSet::Drives,
            soft_temperature: 0.0,
            loss: Loss::CrossEntropy,
            beta_decay: 0.0,
            agreement_epsilon: 0.05,
            planner: PlannerConfig::default(),
            threads: 1,
            test_episodes: 0,
            test_seed_base: None,
            validation_episodes: 0,
        }
    }
}

impl DistillConfig {
    /// Env steps each of the student's decisions holds: the teacher's `hold`, for which it
    /// values each drive, so that a label is the value of the decision the student takes
    /// (`learn::held`); 1 for the planner's own decisions.
    pub fn decision_interval(&self) -> u32 {
        match self.expert {
            Expert::Teacher(t) => t.hold,
            _ => 1,
        }
    }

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
        if self.loss == Loss::ValueRegression && !matches!(self.expert, Expert::Teacher(_)) {
            return bad(
                "loss",
                "value-regression needs the teacher's values (expert = teacher)".into(),
            );
        }
        if self.loss == Loss::ValueRegression && self.soft_temperature > 0.0 {
            return bad(
                "soft_temperature",
                format!(
                    "is for the cross-entropy; value-regression trains on the values, got {}",
                    self.soft_temperature
                ),
            );
        }
        if !(0.0..1.0).contains(&self.beta_decay) {
            return bad(
                "beta_decay",
                format!("must be in [0, 1), got {}", self.beta_decay),
            );
        }
        if !(self.agreement_epsilon.is_finite() && self.agreement_epsilon >= 0.0) {
            return bad(
                "agreement_epsilon",
                format!("must be finite and >= 0, got {}", self.agreement_epsilon),
            );
        }
        if let Expert::Teacher(teacher) = &self.expert {
            if let Err(e) = teacher.check() {
                // The teacher's own key, under where it lives in the distillation's settings.
                let key = match e.key {
                    "budget" => "expert.teacher.budget",
                    "hold" => "expert.teacher.hold",
                    "heavy_budget" => "expert.teacher.heavy_budget",
                    "heavy_until" => "expert.teacher.heavy_until",
                    _ => "expert.teacher",
                };
                return bad(key, e.message);
            }
            // The student's policy holds its decisions as the DQN's does, within its bound.
            if teacher.hold as usize > MAX_DECISION_INTERVAL {
                return bad(
                    "expert.teacher.hold",
                    format!("must be <= {MAX_DECISION_INTERVAL}, got {}", teacher.hold),
                );
            }
            if teacher.hold > 1 && self.actions != ActionSet::Drives {
                return bad(
                    "expert.teacher.hold",
                    format!(
                        "held decisions are for a student of the drives, got {} with {}",
                        teacher.hold, self.actions
                    ),
                );
            }
        }
        if self.actions != ActionSet::Drives && !matches!(self.expert, Expert::Teacher(_)) {
            return bad(
                "actions",
                format!(
                    "{} need the teacher's values of each choice (expert = teacher)",
                    self.actions
                ),
            );
        }
        if let Err(e) = self.actions.check(&self.planner) {
            return bad("actions", format!("{}: {e}", self.actions));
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
    /// The network's agreement with the expert on all the data so far, after training.
    pub agreement: Agreement,
    /// Mean loss of the last epoch.
    pub loss: f64,
    /// The least that loss can be on the data so far (`Dataset::target_entropy`), or none.
    pub target_entropy: Option<f64>,
}

/// The network's agreement with the expert on the expert's own states in episodes it did not
/// learn from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TestReport {
    pub episodes: u64,
    /// The held-out stream's seed base, or none: the validation stream.
    pub seed_base: Option<u64>,
    pub states: usize,
    /// The expert's success on these episodes.
    pub expert_success: f64,
    pub agreement: Agreement,
    /// The epsilon of `agreement.within_epsilon`.
    pub epsilon: f64,
}

/// What labelling cost in this run (the iterations labelled now, not those read).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LabellingCost {
    /// States labelled.
    pub labels: u64,
    /// Wall seconds of playing and labelling them.
    pub seconds: f64,
    /// Threads that labelled them.
    pub threads: usize,
    /// Simulated steps the teacher's searches spent (0 for the planner's own decisions).
    pub sim_steps: u64,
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
    /// Labelling in this run (the test episodes' included).
    pub labelling: LabellingCost,
    /// With `final_epochs > 0`.
    pub final_fit: Option<FinalFit>,
}

/// The fit of all the data after the last iteration (`DistillConfig::final_epochs`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FinalFit {
    pub epochs: usize,
    /// The network's agreement with the labels of all the data, after it.
    pub agreement: Agreement,
    /// Mean loss of its last epoch.
    pub loss: f64,
    /// The least that loss can be (`Dataset::target_entropy`), or none.
    pub target_entropy: Option<f64>,
}

/// What a distilled policy file's settings hold: the network, as the DQN reads it (its other
/// settings at their defaults, none of them used in training), and under `[distill]` the
/// distillation's settings but its thread count, which the network does not depend on.
fn settings_text(config: &DistillConfig) -> Result<String, String> {
    let fail = |e: toml::ser::Error| format!("distill: settings do not serialize: {e}");
    let mut distill = toml::Table::try_from(config).map_err(fail)?;
    distill.remove("threads");
    let mut table = toml::Table::new();
    table.insert(
        "hidden".into(),
        toml::Value::try_from(&config.hidden).map_err(fail)?,
    );
    // The player (`GreedyDqn`) holds each decision as the student learned to.
    let interval = config.decision_interval();
    if interval > 1 {
        table.insert("decision_interval".into(), i64::from(interval).into());
    }
    table.insert("distill".into(), toml::Value::Table(distill));
    toml::to_string(&table).map_err(fail)
}

/// The episode seeds of one iteration of `episodes` episodes.
fn iteration_seeds(seed: u64, iteration: usize, episodes: u64) -> Vec<u64> {
    let first = iteration as u64 * episodes;
    (first..first + episodes)
        .map(|e| seeds::train_episode_seed(seed, e))
        .collect()
}

/// Distills the planner on `scenario`; `on_iteration` sees each iteration's report. With
/// `labels`, the student's iterations the file holds (and another student's iteration 0) are read
/// instead of labelled, and each newly labelled iteration is written to it before the network
/// trains on it.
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
        Some(path) => LabelsFile::open(path, &source, dim)?,
        None => None,
    };
    let mut file = opened.unwrap_or(LabelsFile {
        source,
        runs: Vec::new(),
    });
    let mut run: StudentRun = file.run_for(&student, dim, config.actions.len());
    let mut sizes = vec![dim];
    sizes.extend(&config.hidden);
    sizes.push(config.actions.len());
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
    let mut cost = LabellingCost {
        threads: config.threads,
        ..LabellingCost::default()
    };
    let mut label = |seeds: &[u64], player: Player<'_>| {
        let t = std::time::Instant::now();
        let episodes = label_episodes(&pool, scenario, config, &expert, seeds, player);
        cost.seconds += t.elapsed().as_secs_f64();
        cost.labels += episodes.iter().map(|e| e.labels.len() as u64).sum::<u64>();
        cost.sim_steps += episodes.iter().map(|e| e.sim_steps).sum::<u64>();
        episodes
    };
    for iteration in 0..config.iterations {
        let recorded = run.iterations.get(iteration).copied();
        let record = match recorded {
            Some(r) => r,
            None => {
                // Iteration 0 plays the planner; later ones the mixture with the network as
                // it is now.
                let player = match iteration {
                    0 => Player::Expert,
                    i => Player::Mixture {
                        student: &net,
                        beta: config.beta_decay.powi(i as i32),
                    },
                };
                let episodes = label(&iteration_seeds(seed, iteration, config.episodes), player);
                for e in &episodes {
                    run.data.push(e);
                }
                let record = IterationRecord {
                    states: run.data.len() as u64,
                    escaped: episodes.iter().filter(|e| e.escaped).count() as u64,
                };
                run.iterations.push(record);
                if let Some(path) = labels {
                    file.put(&run);
                    file.save(path)?;
                }
                record
            }
        };
        let n = record.states as usize;
        let loss = train(
            &mut net,
            &mut adam,
            &run.data,
            config.loss,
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
            agreement: agreement(&net, &run.data, n, config.agreement_epsilon),
            loss,
            target_entropy: run.data.target_entropy(config.loss, n),
        });
    }
    let samples = run.iterations[config.iterations - 1].states as usize;
    let final_fit = (config.final_epochs > 0).then(|| {
        let step_size = LinearSchedule::new(config.learning_rate, 0.0, config.final_epochs as u64);
        let mut loss = 0.0;
        for epoch in 0..config.final_epochs {
            adam.config.learning_rate = step_size.at(epoch as u64);
            loss = train(
                &mut net,
                &mut adam,
                &run.data,
                config.loss,
                samples,
                1,
                config.batch_size,
                &mut rng,
            );
        }
        FinalFit {
            epochs: config.final_epochs,
            agreement: agreement(&net, &run.data, samples, config.agreement_epsilon),
            loss,
            target_entropy: run.data.target_entropy(config.loss, samples),
        }
    });
    let test = (config.test_episodes > 0).then(|| {
        let seeds: Vec<u64> = (0..config.test_episodes)
            .map(|i| match config.test_seed_base {
                Some(base) => seeds::eval_episode_seed(base, i),
                None => seeds::validation_episode_seed(seed, config.validation_episodes + i),
            })
            .collect();
        let episodes = label(&seeds, Player::Expert);
        let mut states = Dataset::new(dim, config.actions.len());
        for e in &episodes {
            states.push(e);
        }
        TestReport {
            episodes: config.test_episodes,
            seed_base: config.test_seed_base,
            states: states.len(),
            expert_success: episodes.iter().filter(|e| e.escaped).count() as f64
                / config.test_episodes as f64,
            agreement: agreement(&net, &states, states.len(), config.agreement_epsilon),
            epsilon: config.agreement_epsilon,
        }
    });
    let validation_success = (config.validation_episodes > 0).then(|| {
        let seeds: Vec<u64> = (0..config.validation_episodes)
            .map(|i| seeds::validation_episode_seed(seed, i))
            .collect();
        let escaped = play_greedy(
            &pool,
            scenario,
            &net,
            config.actions,
            config.decision_interval(),
            &seeds,
        );
        escaped.iter().filter(|&&e| e).count() as f64 / config.validation_episodes as f64
    });
    let dqn_config = DqnConfig {
        hidden: config.hidden.clone(),
        ..DqnConfig::default()
    };
    let learner = Dqn::with_network(dqn_config, net).map_err(|e| e.to_string())?;
    let mut policy = learner.policy(
        ScenarioFacts::of(scenario),
        Provenance::new(command, seed, samples as u64),
    );
    policy.settings = settings_text(config)?;
    Ok(Distilled {
        policy,
        samples,
        test,
        validation_success,
        labelling: cost,
        final_fit,
    })
}

#[cfg(test)]
mod tests;
