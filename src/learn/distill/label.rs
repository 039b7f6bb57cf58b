//! Playing episodes and asking the expert: the expensive part of a distillation.

use super::{DistillConfig, Expert};
use crate::agents::planner::{best_choice, ActionSet, Planner, PlannerSettings, Tracker};
use crate::agents::{ActMode, Agent, Percept};
use crate::learn::held::GreedyHold;
use crate::learn::nn::mlp::{Mlp, SingleWorkspace};
use crate::scenario::Scenario;
use crate::sim::Env;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// One episode's labelled states, in the order they were visited; targets and values hold one
/// number per choice of the student's action set per state.
pub(super) struct EpisodeLabels {
    pub obs: Vec<f32>,
    pub labels: Vec<u8>,
    pub targets: Vec<f32>,
    /// The teacher's value of each choice in each state (the teacher only).
    pub values: Vec<f32>,
    pub escaped: bool,
    /// Simulated steps the teacher's searches spent on this episode's labels (the teacher only).
    pub sim_steps: u64,
}

/// Who plays an episode while the expert labels it: the expert itself, or in a DAgger round the
/// mixture of Ross, Gordon and Bagnell (2011), the expert's action with probability `beta` and
/// the student's greedy one otherwise, drawn afresh in every state.
#[derive(Clone, Copy)]
pub(super) enum Player<'a> {
    Expert,
    Mixture { student: &'a Mlp, beta: f64 },
}

/// softmax(score / temperature) over the choices, appended to `out`; a choice no plan started
/// with (`-inf`) gets 0.
pub(super) fn soft_target(scores: &[f64], temperature: f64, out: &mut Vec<f32>) {
    let best = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let weight = |x: f64| ((x - best) / temperature).exp();
    let sum: f64 = scores.iter().map(|&x| weight(x)).sum();
    out.extend(scores.iter().map(|&x| (weight(x) / sum) as f32));
}

/// Plays the episodes of `seeds` on the threads of `pool`, each as [`play_and_label`] does; the
/// result is in the order of `seeds`, whatever the thread count (each episode's labels are a
/// function of its seed alone).
pub(super) fn label_episodes(
    pool: &rayon::ThreadPool,
    scenario: &Scenario,
    config: &DistillConfig,
    expert: &PlannerSettings,
    seeds: &[u64],
    player: Player<'_>,
) -> Vec<EpisodeLabels> {
    pool.install(|| {
        seeds
            .par_iter()
            .map(|&s| play_and_label(scenario, config, expert, s, player))
            .collect()
    })
}

/// Plays the episode of `episode_seed` (as `player` says) and asks a planner of its own for its
/// choice in every state where the student decides (every state, or with held decisions steps
/// 0, k, 2k, ..). A fresh planner, and a mixture's draws seeded from the episode, so an
/// episode's labels do not depend on which episodes the same thread labelled before.
fn play_and_label(
    scenario: &Scenario,
    config: &DistillConfig,
    expert: &PlannerSettings,
    episode_seed: u64,
    player: Player<'_>,
) -> EpisodeLabels {
    let mut env = Env::new(scenario);
    let mut planner = Planner::with_settings(scenario, expert.clone());
    let mut tracker = Tracker::new(scenario, config.actions);
    let mut values = vec![0.0f64; config.actions.len()];
    let mut single = match player {
        Player::Mixture { student, .. } => Some(SingleWorkspace::new(student)),
        Player::Expert => None,
    };
    // The planner draws nothing; `act` asks for a generator all the same.
    let mut unused = ChaCha8Rng::seed_from_u64(0);
    let mut mixing = ChaCha8Rng::seed_from_u64(crate::sim::seeds::mix64(episode_seed));
    let mut obs = vec![0.0f32; scenario.observation_size()];
    let mut out = EpisodeLabels {
        obs: Vec::new(),
        labels: Vec::new(),
        targets: Vec::new(),
        values: Vec::new(),
        escaped: false,
        sim_steps: 0,
    };
    env.reset(episode_seed);
    let start = *env.world();
    let mut held = GreedyHold::new(config.decision_interval() as usize);
    loop {
        // Decisions at steps 0, k, 2k, .. (`learn::held`): only they are labelled, and the
        // choice played is held in between, as the distilled policy plays.
        if let Some(played) = held.at(env.world().step) {
            let action = tracker.drive(played, env.world());
            if let Some(outcome) = env.step(action).outcome {
                out.escaped = outcome.is_success();
                return out;
            }
            continue;
        }
        env.observe(&mut obs);
        let percept = Percept {
            observation: &obs,
            world: env.world(),
        };
        // The planner is asked in every state (it keeps its own start state and re-plans when
        // the world is not the one it predicted). Only the teacher labels tracked headings
        // (`DistillConfig::check`); the others' choice is a drive.
        let choice = match config.expert {
            Expert::Stateful => planner.act(&percept, ActMode::Greedy, &mut unused).index(),
            Expert::Stateless => {
                let decision = planner.decide_afresh(env.world(), &start);
                if config.soft_temperature > 0.0 {
                    soft_target(&decision.scores, config.soft_temperature, &mut out.targets);
                }
                decision.action.index()
            }
            Expert::Teacher(teacher) => {
                let world = *env.world();
                let cost =
                    planner.choice_values(&world, &start, &teacher, config.actions, &mut values);
                if config.soft_temperature > 0.0 {
                    soft_target(&values, config.soft_temperature, &mut out.targets);
                }
                out.values.extend(values.iter().map(|&v| v as f32));
                out.sim_steps += u64::from(cost);
                best_choice(&values)
            }
        };
        out.obs.extend_from_slice(&obs);
        out.labels.push(choice as u8);
        let played = match (player, single.as_mut()) {
            // With beta 0 nothing is drawn: the student's own play.
            (Player::Mixture { student, beta }, Some(ws)) => {
                if beta > 0.0 && mixing.random::<f64>() < beta {
                    choice
                } else {
                    student.argmax(&obs, ws)
                }
            }
            _ => choice,
        };
        let action = tracker.drive(held.hold(played), env.world());
        if let Some(outcome) = env.step(action).outcome {
            out.escaped = outcome.is_success();
            return out;
        }
    }
}

/// Whether `net`, playing greedily among the choices of `actions` with each decision held for
/// `interval` steps, escapes in each episode of `seeds` (no expert asked), in the order of
/// `seeds`.
pub(super) fn play_greedy(
    pool: &rayon::ThreadPool,
    scenario: &Scenario,
    net: &Mlp,
    actions: ActionSet,
    interval: u32,
    seeds: &[u64],
) -> Vec<bool> {
    pool.install(|| {
        seeds
            .par_iter()
            .map(|&seed| {
                let mut env = Env::new(scenario);
                let mut tracker = Tracker::new(scenario, actions);
                let mut ws = SingleWorkspace::new(net);
                let mut obs = vec![0.0f32; scenario.observation_size()];
                env.reset(seed);
                let mut held = GreedyHold::new(interval as usize);
                loop {
                    let step = env.world().step;
                    let choice = held.at(step).unwrap_or_else(|| {
                        env.observe(&mut obs);
                        held.hold(net.argmax(&obs, &mut ws))
                    });
                    let action = tracker.drive(choice, env.world());
                    if let Some(outcome) = env.step(action).outcome {
                        return outcome.is_success();
                    }
                }
            })
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Worked by hand: scores 0, -10 and -inf m at temperature 10 give weights 1, e^-1 and 0.
    #[test]
    fn soft_targets_weigh_actions_by_their_scores() {
        let ninf = f64::NEG_INFINITY;
        let mut t = Vec::new();
        soft_target(&[0.0, -10.0, ninf, ninf, -1e9], 10.0, &mut t);
        let e = (-1.0f64).exp();
        assert!((f64::from(t[0]) - 1.0 / (1.0 + e)).abs() < 1e-6, "{t:?}");
        assert!((f64::from(t[1]) - e / (1.0 + e)).abs() < 1e-6, "{t:?}");
        assert_eq!(&t[2..], &[0.0, 0.0, 0.0]);
    }
}
