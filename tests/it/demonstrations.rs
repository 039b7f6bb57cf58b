//! Demonstrations (`[demonstrations]`): the planner's teacher plays a run's first episodes in the
//! learner's place, holding its drives as the learner holds its decisions; the learner learns
//! from them; runs are deterministic; what cannot work is refused in one line.

use crate::support::cli::{evasion_in, ok};
use evasion::agents::{Learner, Percept};
use evasion::learn::demonstrations::{DemonstrationConfig, Demonstrator};
use evasion::learn::dqn::agent::{Dqn, DqnConfig};
use evasion::learn::presets::LearnerConfig;
use evasion::learn::train::{EpisodeRecord, Trainer};
use evasion::scenario::{Phase, Scenario, SwitchRule};
use evasion::sim::seeds::train_episode_seed;
use evasion::sim::{Action, Env};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::fs;

const CHEAP: DemonstrationConfig = DemonstrationConfig {
    episodes: 2,
    budget: 40,
};

fn learner(s: &Scenario) -> Box<dyn Learner> {
    let config = DqnConfig {
        hidden: vec![8],
        decision_interval: 4,
        learning_starts: 200,
        ..DqnConfig::default()
    };
    Box::new(Dqn::new(config, s.observation_size(), 3).unwrap())
}

/// Trains until `episodes` episodes ended; their rows and the learner's checkpoint.
fn train(
    s: &Scenario,
    demonstrations: Option<DemonstrationConfig>,
    episodes: usize,
) -> (Vec<EpisodeRecord>, Vec<u8>) {
    let mut trainer = Trainer::new(s, learner(s), 7);
    if let Some(d) = demonstrations.and_then(|c| Demonstrator::new(s, &c, 4)) {
        trainer.demonstrated_by(d).unwrap();
    }
    let mut rows = Vec::new();
    while rows.len() < episodes {
        rows.extend(trainer.step().episode_end);
    }
    (rows, trainer.learner.checkpoint())
}

/// The demonstrator alone on the episode of `seed`: its actions, one per env step.
fn demonstrated(s: &Scenario, seed: u64) -> Vec<Action> {
    let mut d = Demonstrator::new(s, &CHEAP, 4).unwrap();
    let mut env = Env::new(s);
    env.reset(seed);
    let mut obs = vec![0.0f32; env.observation_size()];
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut actions = Vec::new();
    while !env.is_done() {
        env.observe(&mut obs);
        let a = d.act(
            &Percept {
                observation: &obs,
                world: env.world(),
            },
            &mut rng,
        );
        actions.push(a);
        env.step(a);
    }
    actions
}

/// The first two episodes are the teacher's: each as long, and ending as, the teacher's own play
/// of that episode's seed, whose drives change only on decision steps (0, 4, 8, ..); the third
/// is the learner's. The learner learned from them (its state differs from a run without), and
/// a rerun is the same, row for row and byte for byte.
#[test]
fn the_teacher_plays_the_first_episodes_holding_its_drives() {
    let s = Scenario::load("slow-3").unwrap();
    let (rows, learned) = train(&s, Some(CHEAP), 3);
    for (i, row) in rows.iter().take(2).enumerate() {
        let actions = demonstrated(&s, train_episode_seed(7, i as u64));
        assert_eq!(row.length as usize, actions.len(), "episode {i}");
        for (t, pair) in actions.windows(2).enumerate() {
            if (t + 1) % 4 != 0 {
                assert_eq!(
                    pair[0],
                    pair[1],
                    "episode {i}: a drive changed inside a decision at step {}",
                    t + 1
                );
            }
        }
        let changes = actions.windows(2).filter(|p| p[0] != p[1]).count();
        assert!(changes >= 2, "episode {i}: the teacher never turned");
    }
    let (plain, plain_learned) = train(&s, None, 3);
    assert_ne!(
        rows[..2],
        plain[..2],
        "the same episodes without the teacher"
    );
    assert_ne!(learned, plain_learned);
    let (again, again_learned) = train(&s, Some(CHEAP), 3);
    assert_eq!(rows, again);
    assert_eq!(learned, again_learned);
}

/// The reward schedule judges the learner's own play: with its dense phase one episode long, the
/// two demonstrated episodes and the learner's first are dense and the fourth sparse; without
/// the teacher the second is already sparse.
#[test]
fn demonstrated_episodes_do_not_move_the_reward_schedule() {
    let mut spec = Scenario::load("slow-3").unwrap().to_spec();
    spec.reward.schedule.rule = SwitchRule::AfterEpisodes { episodes: 1 };
    let s = spec.check("test").unwrap();
    let phases = |demonstrations| {
        let (rows, _) = train(&s, demonstrations, 4);
        rows.iter().map(|r| r.phase).collect::<Vec<_>>()
    };
    use Phase::{Dense, Sparse};
    assert_eq!(phases(Some(CHEAP)), [Dense, Dense, Dense, Sparse]);
    assert_eq!(phases(None), [Dense, Sparse, Sparse, Sparse]);
}

/// Settings that cannot work are named: a zero budget, an unknown key; a learner of several
/// environments refuses the teacher.
#[test]
fn demonstration_settings_are_checked() {
    let err = |text: &str| {
        LearnerConfig::from_toml(text, "c.toml")
            .unwrap_err()
            .to_string()
    };
    assert_eq!(
        err("[demonstrations]\nepisodes = 5\nbudget = 0\n"),
        "config c.toml: demonstrations.budget must be >= 1, got 0"
    );
    let e = err("[demonstrations]\nepisode = 5\n");
    assert!(e.contains("line 2") && e.contains("episode"), "{e}");
    assert!(!LearnerConfig::default()
        .to_toml()
        .contains("demonstrations"));
    let s = Scenario::load("slow-3").unwrap();
    let many = DqnConfig {
        envs: 2,
        ..DqnConfig::default()
    };
    let mut trainer = Trainer::new(
        &s,
        Box::new(Dqn::new(many, s.observation_size(), 1).unwrap()),
        1,
    );
    let e = trainer
        .demonstrated_by(Demonstrator::new(&s, &CHEAP, 1).unwrap())
        .unwrap_err();
    assert!(e.contains("one environment"), "{e}");
    assert!(Demonstrator::new(&s, &DemonstrationConfig::default(), 1).is_none());
}

/// Through the binary: the log says who plays the first episodes; a run stopped inside them
/// refuses to be extended, in one line, changing nothing; PQN's many environments are refused.
#[test]
fn a_run_with_demonstrations_logs_them_and_refuses_to_resume_inside_them() {
    let tmp = tempfile::tempdir().unwrap();
    let cwd = tmp.path();
    fs::write(
        cwd.join("demo.toml"),
        "[demonstrations]\nepisodes = 1\nbudget = 20\n",
    )
    .unwrap();
    let run = |agent: &str, steps: &str, out: &str| {
        evasion_in(
            cwd,
            &[
                "train",
                "--scenario",
                "slow-3",
                "--agent",
                agent,
                "--seed",
                "1",
                "--steps",
                steps,
                "--config",
                "demo.toml",
                "--out",
                out,
                "--quiet",
            ],
        )
    };
    ok(&run("dqn", "120", "d"));
    let log = fs::read_to_string(cwd.join("d/log.txt")).unwrap();
    assert!(
        log.contains("the first 1 episodes are played by the planner's teacher (20 simulated steps per drive and decision)"),
        "{log}"
    );
    let before = fs::read(cwd.join("d/checkpoint.bin")).unwrap();
    let out = evasion_in(
        cwd,
        &["train", "--resume", "d", "--steps", "240", "--quiet"],
    );
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(errors.len(), 1, "{stderr}");
    assert!(
        errors[0].contains(
            "stopped at episode 0 of the 1 the teacher demonstrates, which do not resume"
        ),
        "{stderr}"
    );
    assert_eq!(fs::read(cwd.join("d/checkpoint.bin")).unwrap(), before);

    let out = run("pqn", "1000", "p");
    let err = String::from_utf8_lossy(&out.stderr).trim().to_string();
    assert!(!out.status.success());
    assert!(
        err.contains("demonstrations.episodes needs a learner of one environment"),
        "{err}"
    );
}
