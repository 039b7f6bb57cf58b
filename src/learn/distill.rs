//! Distilling the planner into the DQN's network (DAgger, Ross, Gordon and Bagnell 2011): can the
//! same MLP represent a near-perfect evader? A separate agent, so the pure-RL result stays clean.
//!
//! Iteration 0 plays the planner itself and records (observation, planner action) at every state.
//! Each later iteration plays the current network greedily, still asking the planner what it would
//! do in every state the network visits, and adds those labels: the data follows the states the
//! learner reaches, not only the expert's. After every iteration the network is trained on all the
//! data so far by softmax cross-entropy on its five outputs (read as action logits), with Adam.
//! Episodes come from the training half of the seed space; the result is an ordinary DQN policy
//! file (`evasion eval --policy`, `watch --policy`).

use crate::agents::planner::{Planner, PlannerConfig, PlannerSettings};
use crate::agents::policy::{PolicyFile, Provenance, ScenarioFacts};
use crate::agents::{ActMode, Agent, Learner, Percept};
use crate::learn::dqn::adam::{Adam, AdamConfig};
use crate::learn::dqn::agent::{Dqn, DqnConfig};
use crate::learn::dqn::mlp::{Gradients, Mlp, SingleWorkspace, Workspace};
use crate::scenario::Scenario;
use crate::sim::seeds;
use crate::sim::{Action, Env};
use faer::Mat;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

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
    /// Success of the episodes played in this iteration (the planner's in iteration 0).
    pub play_success: f64,
    /// Share of the data where the network now picks the planner's action.
    pub agreement: f64,
    /// Mean cross-entropy of the last epoch.
    pub loss: f64,
}

/// The labelled data: observations one after another, the planner's action for each, and with
/// soft targets the distribution each is trained towards.
struct Dataset {
    dim: usize,
    obs: Vec<f32>,
    labels: Vec<u8>,
    targets: Vec<[f32; Action::COUNT]>,
}

/// softmax(score / temperature) over the actions; an action no plan started with (`-inf`) gets 0.
fn soft_target(scores: &[f64; Action::COUNT], temperature: f64) -> [f32; Action::COUNT] {
    let best = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut out = [0.0f32; Action::COUNT];
    let weights = scores.map(|x| ((x - best) / temperature).exp());
    let sum: f64 = weights.iter().sum();
    for (o, w) in out.iter_mut().zip(weights) {
        *o = (w / sum) as f32;
    }
    out
}

/// Distills the planner on `scenario`; `on_iteration` sees each iteration's report. Returns the
/// policy file of the distilled network.
pub fn distill(
    scenario: &Scenario,
    config: &DistillConfig,
    seed: u64,
    command: &str,
    mut on_iteration: impl FnMut(&IterationReport),
) -> Result<PolicyFile, String> {
    config.validate()?;
    let expert = config.planner.check().map_err(|e| e.to_string())?;
    let dim = scenario.observation_size();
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
    let mut data = Dataset {
        dim,
        obs: Vec::new(),
        labels: Vec::new(),
        targets: Vec::new(),
    };
    let mut single = SingleWorkspace::new(&net);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(config.threads)
        .build()
        .map_err(|e| format!("distill: no thread pool of {}: {e}", config.threads))?;
    let mut episode = 0u64;
    for iteration in 0..config.iterations {
        // Iteration 0 plays the planner; later ones the network as it is now.
        let student = (iteration > 0).then_some(&net);
        let episodes: Vec<EpisodeLabels> = pool.install(|| {
            (episode..episode + config.episodes)
                .into_par_iter()
                .map(|e| {
                    let episode_seed = seeds::train_episode_seed(seed, e);
                    play_and_label(scenario, config, &expert, episode_seed, student)
                })
                .collect()
        });
        episode += config.episodes;
        let mut escaped = 0u64;
        for labelled in episodes {
            escaped += u64::from(labelled.escaped);
            data.obs.extend_from_slice(&labelled.obs);
            data.labels.extend_from_slice(&labelled.labels);
            data.targets.extend_from_slice(&labelled.targets);
        }
        let loss = train(&mut net, &mut adam, &data, config, &mut rng);
        on_iteration(&IterationReport {
            iteration,
            samples: data.labels.len(),
            play_success: escaped as f64 / config.episodes as f64,
            agreement: agreement(&net, &data, &mut single),
            loss,
        });
    }
    let dqn_config = DqnConfig {
        hidden: config.hidden.clone(),
        ..DqnConfig::default()
    };
    let learner = Dqn::with_network(dqn_config, net).map_err(|e| e.to_string())?;
    Ok(learner.policy(
        ScenarioFacts::of(scenario),
        Provenance::new(command, seed, episode),
    ))
}

/// One episode's labelled states, in the order they were visited.
struct EpisodeLabels {
    obs: Vec<f32>,
    labels: Vec<u8>,
    targets: Vec<[f32; Action::COUNT]>,
    escaped: bool,
}

/// Plays the episode of `episode_seed` (the planner itself, or `student` greedily) and asks a
/// planner of its own for its choice in every state. A fresh planner per episode, so an episode's
/// labels do not depend on which episodes the same thread labelled before.
fn play_and_label(
    scenario: &Scenario,
    config: &DistillConfig,
    expert: &PlannerSettings,
    episode_seed: u64,
    student: Option<&Mlp>,
) -> EpisodeLabels {
    let mut env = Env::new(scenario);
    let mut planner = Planner::with_settings(scenario, expert.clone());
    let mut single = student.map(SingleWorkspace::new);
    // The planner draws nothing; `act` asks for a generator all the same.
    let mut unused = ChaCha8Rng::seed_from_u64(0);
    let mut obs = vec![0.0f32; scenario.observation_size()];
    let mut out = EpisodeLabels {
        obs: Vec::new(),
        labels: Vec::new(),
        targets: Vec::new(),
        escaped: false,
    };
    env.reset(episode_seed);
    let start = *env.world();
    loop {
        env.observe(&mut obs);
        let percept = Percept {
            observation: &obs,
            world: env.world(),
        };
        // The planner is asked in every state (it keeps its own start state and re-plans when
        // the world is not the one it predicted).
        let expert = match config.expert {
            Expert::Stateful => planner.act(&percept, ActMode::Greedy, &mut unused),
            Expert::Stateless => {
                let decision = planner.decide_afresh(env.world(), &start);
                if config.soft_temperature > 0.0 {
                    out.targets
                        .push(soft_target(&decision.scores, config.soft_temperature));
                }
                decision.action
            }
        };
        out.obs.extend_from_slice(&obs);
        out.labels.push(expert.index() as u8);
        let action = match (student, single.as_mut()) {
            (Some(net), Some(ws)) => Action::from_index(net.argmax(&obs, ws)),
            _ => expert,
        };
        if let Some(outcome) = env.step(action).outcome {
            out.escaped = outcome.is_success();
            return out;
        }
    }
}

/// `config.epochs` passes of minibatch cross-entropy over the data; returns the last epoch's mean.
fn train(
    net: &mut Mlp,
    adam: &mut Adam,
    data: &Dataset,
    config: &DistillConfig,
    rng: &mut ChaCha8Rng,
) -> f64 {
    let b = config.batch_size;
    let mut ws = Workspace::new(net, b);
    let mut grads = Gradients::new(net);
    let mut input = Mat::<f32>::zeros(data.dim, b);
    let mut d_logits = Mat::<f32>::zeros(Action::COUNT, b);
    let mut order: Vec<usize> = (0..data.labels.len()).collect();
    let mut last = 0.0;
    for _ in 0..config.epochs {
        order.shuffle(rng);
        let (mut total, mut count) = (0.0f64, 0usize);
        for chunk in order.chunks(b) {
            let n = chunk.len();
            for (j, &i) in chunk.iter().enumerate() {
                for (r, v) in data.obs[i * data.dim..(i + 1) * data.dim]
                    .iter()
                    .enumerate()
                {
                    input[(r, j)] = *v;
                }
            }
            net.forward(input.as_ref().subcols(0, n), &mut ws);
            let logits = ws.output();
            // Softmax cross-entropy: dL/dz = (softmax(z) - onehot(y)) / n.
            for (j, &i) in chunk.iter().enumerate() {
                let max = (0..Action::COUNT)
                    .map(|a| logits[(a, j)])
                    .fold(f32::NEG_INFINITY, f32::max);
                let mut sum = 0.0f32;
                for a in 0..Action::COUNT {
                    let e = (logits[(a, j)] - max).exp();
                    d_logits[(a, j)] = e;
                    sum += e;
                }
                // The target: the soft distribution if there is one, else the chosen action.
                let y = data.labels[i] as usize;
                let mut target = [0.0f32; Action::COUNT];
                match data.targets.get(i) {
                    Some(t) => target = *t,
                    None => target[y] = 1.0,
                }
                for a in 0..Action::COUNT {
                    let log_p = logits[(a, j)] - max - sum.ln();
                    total -= f64::from(target[a] * log_p);
                    let p = d_logits[(a, j)] / sum;
                    d_logits[(a, j)] = (p - target[a]) / n as f32;
                }
            }
            count += n;
            net.backward(&mut ws, d_logits.as_ref().subcols(0, n), &mut grads);
            grads.clip_global_norm(10.0);
            adam.step(net, &grads);
        }
        last = total / count.max(1) as f64;
    }
    last
}

/// Share of the data where the network's greedy action is the planner's.
fn agreement(net: &Mlp, data: &Dataset, ws: &mut SingleWorkspace) -> f64 {
    let hits = data
        .labels
        .iter()
        .enumerate()
        .filter(|(i, &y)| net.argmax(&data.obs[i * data.dim..(i + 1) * data.dim], ws) == y as usize)
        .count();
    hits as f64 / data.labels.len().max(1) as f64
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

    #[test]
    fn a_short_distillation_learns_to_agree_with_the_planner_whatever_the_thread_count() {
        let s = Scenario::load("slow-3").unwrap();
        let config = DistillConfig {
            iterations: 2,
            episodes: 2,
            epochs: 4,
            planner: light_expert(),
            ..DistillConfig::default()
        };
        let mut reports = Vec::new();
        let a = distill(&s, &config, 3, "test", |r| reports.push(*r)).unwrap();
        assert_eq!(reports.len(), 2);
        assert!(reports[1].samples > reports[0].samples);
        // Five actions: chance agreement is about 0.2.
        assert!(reports[1].agreement > 0.4, "{reports:?}");
        // Replayed on two threads: the same labels in the same order, so the same bytes.
        let two = DistillConfig {
            threads: 2,
            ..config.clone()
        };
        let b = distill(&s, &two, 3, "test", |_| {}).unwrap();
        assert_eq!(a.to_bytes(), b.to_bytes());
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

    /// Worked by hand: scores 0, -10 and -inf m at temperature 10 give weights 1, e^-1 and 0.
    #[test]
    fn soft_targets_weigh_actions_by_their_scores() {
        let ninf = f64::NEG_INFINITY;
        let t = soft_target(&[0.0, -10.0, ninf, ninf, -1e9], 10.0);
        let e = (-1.0f64).exp();
        assert!((f64::from(t[0]) - 1.0 / (1.0 + e)).abs() < 1e-6, "{t:?}");
        assert!((f64::from(t[1]) - e / (1.0 + e)).abs() < 1e-6, "{t:?}");
        assert_eq!(&t[2..], &[0.0, 0.0, 0.0]);
    }

    /// The stateless expert with soft targets: a short run agrees with its labels better than
    /// chance, replays bit for bit, and soft targets without it are refused.
    #[test]
    fn a_stateless_soft_distillation_learns_and_is_deterministic() {
        let s = Scenario::load("slow-3").unwrap();
        let config = DistillConfig {
            iterations: 2,
            episodes: 1,
            epochs: 4,
            expert: Expert::Stateless,
            soft_temperature: 20.0,
            planner: light_expert(),
            ..DistillConfig::default()
        };
        let mut reports = Vec::new();
        let a = distill(&s, &config, 3, "test", |r| reports.push(*r)).unwrap();
        assert!(reports[1].samples > reports[0].samples);
        assert!(reports[1].agreement > 0.3, "{reports:?}");
        let b = distill(&s, &config, 3, "test", |_| {}).unwrap();
        assert_eq!(a.to_bytes(), b.to_bytes());
        let err = DistillConfig {
            soft_temperature: 5.0,
            ..DistillConfig::default()
        }
        .validate()
        .unwrap_err();
        assert!(err.contains("distill.soft_temperature"), "{err}");
    }
}
