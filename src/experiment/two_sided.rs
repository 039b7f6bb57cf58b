//! The game with either side controlled from outside: the pursuers as agents too (the PettingZoo
//! env of the Python package), or the evader only, with the other side scripted.
//!
//! A controlled pursuer picks one of the evader's five drives (eq. 20) each step, in the
//! scenario's action frame; scripted pursuers follow the scenario's strategy. A scripted evader is
//! any baseline or saved policy (`learn::registry::agent_by_name_or_path`), acting greedily with
//! the RNG `seeds::agent_seed(episode seed)`, as `evasion rollout` seeds it. Rewards: the evader's
//! is the game's (eqs. 21-31); the pursuers share its negative, a zero-sum team reward.

use crate::agents::{ActMode, Agent, Percept};
use crate::learn::presets::LearnerError;
use crate::learn::registry::agent_by_name_or_path;
use crate::scenario::Scenario;
use crate::sim::seeds::agent_seed;
use crate::sim::{Action, Env, StepResult};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The evader's side.
pub enum EvaderSide {
    /// Its action comes with each step.
    Controlled,
    /// Played by this agent.
    Scripted(Box<dyn Agent>),
}

/// A game of one scenario with a choice of who is controlled from outside.
pub struct TwoSidedGame {
    env: Env,
    evader: EvaderSide,
    pursuers_controlled: bool,
    rng: ChaCha8Rng,
    observation: Vec<f32>,
}

impl TwoSidedGame {
    /// `evader`: `None` to control it, else a baseline name or policy path that plays it.
    /// At least one side must be controlled.
    pub fn new(
        scenario: &Scenario,
        evader: Option<&str>,
        pursuers_controlled: bool,
    ) -> Result<TwoSidedGame, LearnerError> {
        let evader = match evader {
            None => EvaderSide::Controlled,
            Some(name) => EvaderSide::Scripted(agent_by_name_or_path(name, scenario)?),
        };
        let env = Env::new(scenario);
        let observation = vec![0.0; env.observation_size()];
        Ok(TwoSidedGame {
            env,
            evader,
            pursuers_controlled,
            rng: ChaCha8Rng::seed_from_u64(agent_seed(0)),
            observation,
        })
    }

    pub fn env(&self) -> &Env {
        &self.env
    }

    pub fn evader_controlled(&self) -> bool {
        matches!(self.evader, EvaderSide::Controlled)
    }

    pub fn pursuers_controlled(&self) -> bool {
        self.pursuers_controlled
    }

    /// Starts the episode of `seed` (and the scripted evader's RNG of that seed).
    pub fn reset(&mut self, seed: u64) {
        self.env.reset(seed);
        self.rng = ChaCha8Rng::seed_from_u64(agent_seed(seed));
    }

    /// One step. `evader` is used when the evader is controlled (else ignored), `pursuers` (one
    /// per pursuer) when the pursuers are. Panics if the episode has ended.
    pub fn step(&mut self, evader: Action, pursuers: &[Action]) -> StepResult {
        let action = match &mut self.evader {
            EvaderSide::Controlled => evader,
            EvaderSide::Scripted(agent) => {
                self.env.observe(&mut self.observation);
                let percept = Percept {
                    observation: &self.observation,
                    world: self.env.world(),
                };
                agent.act(&percept, ActMode::Greedy, &mut self.rng)
            }
        };
        if self.pursuers_controlled {
            self.env.step_with_pursuers(action, pursuers)
        } else {
            self.env.step(action)
        }
    }

    /// The pursuers' shared reward for a step: the negative of the evader's.
    pub fn pursuer_reward(result: &StepResult) -> f64 {
        -result.reward.total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::rollout::record_episode;
    use crate::sim::Vec2;

    #[test]
    fn scripted_pursuers_and_evader_replay_the_rollout() {
        // With the evader scripted as `flee` and the pursuers scripted, the game is the rollout.
        let s = Scenario::load("slow-3").unwrap();
        let mut game = TwoSidedGame::new(&s, Some("flee"), false).unwrap();
        game.reset(11);
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("r.csv");
        let mut env = Env::new(&s);
        let mut flee = crate::agents::baseline("flee", &s).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(agent_seed(11));
        let summary =
            record_episode(&mut env, flee.as_mut(), 11, ActMode::Greedy, &mut rng, &csv).unwrap();
        let mut steps = 0;
        let outcome = loop {
            let r = game.step(Action::Idle, &[]);
            steps += 1;
            if let Some(o) = r.outcome {
                break o;
            }
        };
        assert_eq!(Some(outcome), env.outcome());
        assert_eq!(game.env().world(), env.world());
        assert_eq!(steps, summary.steps);
    }

    #[test]
    fn controlled_pursuers_drive_with_the_five_actions() {
        let s = Scenario::load("slow-3").unwrap();
        let mut game = TwoSidedGame::new(&s, None, true).unwrap();
        game.reset(5);
        let before = *game.env().world();
        game.step(
            Action::Idle,
            &[Action::Right, Action::Forward, Action::Idle],
        );
        let after = game.env().world();
        let thrust = s.physics.pursuer_thrust_ratio * s.physics.gravity;
        let dt = s.time.dt;
        // From rest: v = u a_drive dt (eq. 15, drag is zero at rest).
        let expect = [
            Vec2::new(thrust * dt, 0.0),
            Vec2::new(0.0, thrust * dt),
            Vec2::ZERO,
        ];
        for (i, v) in expect.iter().enumerate() {
            assert!((after.pursuers()[i].vel - *v).norm() < 1e-9, "pursuer {i}");
            assert_eq!(
                after.pursuers()[i].pos,
                before.pursuers()[i].pos,
                "g uses v_old (eq. 16)"
            );
        }
        assert_eq!(after.evader.vel, Vec2::ZERO);
    }

    #[test]
    fn a_pursuer_sees_the_evader_and_the_others_nearest_first() {
        let s = Scenario::load("slow-3").unwrap();
        let mut env = Env::new(&s);
        use crate::sim::{AgentState, World};
        let at = |x, y| AgentState::new(Vec2::new(x, y), Vec2::ZERO);
        env.set_world(World::new(
            at(0.0, 0.0),
            &[at(300.0, 0.0), at(900.0, 0.0), at(450.0, 0.0)],
        ));
        let mut o = vec![0.0f32; env.pursuer_observation_size()];
        assert_eq!(o.len(), 6 + 4 * 3);
        env.observe_pursuer(0, &mut o);
        let w = 2.0 * s.arena.half_width;
        let l = s.arena.half_width;
        let expect_walls = [(l - 300.0) / w, (300.0 + l) / w, l / w, l / w];
        for (k, v) in expect_walls.iter().enumerate() {
            assert!((o[2 + k] as f64 - v).abs() < 1e-6);
        }
        assert!(
            (o[6] as f64 - (-300.0 / w)).abs() < 1e-6,
            "evader to the left"
        );
        // Nearest other pursuer is the one at 450 (150 m away), then 900 (600 m).
        assert!((o[10] as f64 - 150.0 / w).abs() < 1e-6);
        assert!((o[14] as f64 - 600.0 / w).abs() < 1e-6);
        assert!(o.iter().all(|v| (-1.0..=1.0).contains(v)));
    }
}
