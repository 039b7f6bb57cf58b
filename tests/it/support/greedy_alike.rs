//! A DQN policy file read two ways, played side by side: the greedy player `eval` uses and the
//! learner restored from the same file must choose the same actions from the same Q-values.

use evasion::agents::policy::PolicyFile;
use evasion::agents::{ActMode, Agent, Percept};
use evasion::learn::dqn::agent::{Dqn, GreedyDqn};
use evasion::scenario::Scenario;
use evasion::sim::seeds::eval_episode_seed;
use evasion::sim::{Action, Env};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeSet;

/// Plays `episodes` evaluation episodes (seed base 1000) of at most `steps` steps with
/// `GreedyDqn` and `Dqn` both loaded from `file`, asserting at every state the same greedy
/// action and the same five Q-values; `also` sees each state's percept, the action and the
/// Q-values for checks of its own. Returns the distinct actions played.
pub fn greedy_player_and_learner_agree(
    file: &PolicyFile,
    s: &Scenario,
    episodes: u64,
    steps: usize,
    mut also: impl FnMut(&Percept, Action, &[f32; 5], &mut dyn RngCore),
) -> BTreeSet<usize> {
    let mut player = GreedyDqn::from_policy(file, s, "p.bin").unwrap();
    let mut learner = Dqn::from_policy(file, s, "p.bin").unwrap();
    let mut env = Env::new(s);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut obs = vec![0.0f32; env.observation_size()];
    let (mut q_player, mut q_learner) = ([0.0f32; 5], [0.0f32; 5]);
    let mut distinct = BTreeSet::new();
    for episode in 0..episodes {
        env.reset(eval_episode_seed(1000, episode));
        for _ in 0..steps {
            env.observe(&mut obs);
            let percept = Percept {
                observation: &obs,
                world: env.world(),
            };
            let a = player.act(&percept, ActMode::Greedy, &mut rng);
            assert_eq!(a, learner.act(&percept, ActMode::Greedy, &mut rng));
            player.q_values(&obs, &mut q_player);
            learner.q_values(&obs, &mut q_learner);
            assert_eq!(q_player, q_learner);
            also(&percept, a, &q_player, &mut rng);
            distinct.insert(a.index());
            if env.step(a).terminated {
                break;
            }
        }
    }
    distinct
}
