//! The planner's decisions allocate nothing once it is built: whole episodes (new-episode
//! detection, searches with one- and two-segment candidates or cross-entropy rounds, committed-plan
//! play, decisions made afresh) run under a counting global allocator, in both regimes, with both
//! search families and every pursuit strategy.

use crate::support::counting_alloc;

use counting_alloc::count_allocations;
use evasion::agents::planner::{CandidateConfig, Planner, PlannerConfig, SearchFamily};
use evasion::agents::{ActMode, Agent, Percept};
use evasion::scenario::{Scenario, StrategyKind};
use evasion::sim::seeds::train_episode_seed;
use evasion::sim::Env;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn decisions_allocate_nothing() {
    for (name, strategy, family) in [
        ("slow-3", StrategyKind::Voronoi, SearchFamily::Candidates),
        ("fast-4", StrategyKind::Voronoi, SearchFamily::Shooting),
        ("slow-4", StrategyKind::Encircle, SearchFamily::Shooting),
        ("fast-3", StrategyKind::Intercept, SearchFamily::Candidates),
        ("fast-3", StrategyKind::Pure, SearchFamily::Shooting),
    ] {
        let mut s = Scenario::load(name).unwrap().to_spec();
        s.strategy = strategy;
        let s = s.check("test").unwrap();
        let config = PlannerConfig {
            family,
            horizon: 40,
            budget: 1500,
            heavy_budget: 4000,
            candidates: CandidateConfig {
                idle: true,
                ..CandidateConfig::default()
            },
            ..PlannerConfig::default()
        };
        let mut planner = Planner::new(&s, config).unwrap();
        let mut env = Env::new(&s);
        let mut obs = vec![0.0f32; env.observation_size()];
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut decisions = 0;
        let count = count_allocations(|| {
            for episode in 0..2 {
                env.reset(train_episode_seed(11, episode));
                for _ in 0..120 {
                    env.observe(&mut obs);
                    let percept = Percept {
                        observation: &obs,
                        world: env.world(),
                    };
                    let action = planner.act(&percept, ActMode::Greedy, &mut rng);
                    decisions += 1;
                    if decisions % 17 == 0 {
                        let start = *env.world();
                        planner.decide_afresh(env.world(), &start);
                    }
                    if env.step(action).outcome.is_some() {
                        break;
                    }
                }
            }
        });
        assert!(decisions > 100, "{name}: {decisions} decisions");
        assert_eq!(
            count, 0,
            "{name} {strategy:?} {family:?}: {count} allocations"
        );
    }
}

/// `evasion distill --teacher BUDGET` labels with the teacher and writes a policy the evaluator
/// plays; a budget of 0 is refused in one line naming the key, and nothing is written; with
/// `--decision-interval K` the policy file records the interval, and a K without the teacher or
/// past the player's bound is refused.
#[test]
fn distill_takes_the_teacher_as_its_expert() {
    use crate::support::cli::{evasion, ok, refused};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("student.bin");
    let out_s = out.to_str().unwrap();
    let common = [
        "distill",
        "--scenario",
        "fast-3",
        "--iterations",
        "1",
        "--episodes",
        "1",
        "--epochs",
        "1",
        "--soft-temperature",
        "0.05",
        "--out",
        out_s,
    ];
    // The distillation above with `extra` arguments after its own.
    let distill = |extra: &[&str]| evasion(&[&common[..], extra].concat());
    let err = refused(&distill(&["--teacher", "0"]));
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("distill.expert.teacher.budget must be >= 1, got 0"),
        "{err}"
    );
    assert!(!out.exists());
    ok(&distill(&["--teacher", "200"]));
    let played = ok(&evasion(&[
        "eval",
        "--policy",
        out_s,
        "--scenario",
        "fast-3",
        "--episodes",
        "2",
    ]));
    assert!(played.contains("success"), "{played}");

    // Held decisions need the teacher's values of held drives, and a hold the player can keep.
    let err = refused(&distill(&["--decision-interval", "4"]));
    assert!(err.contains("--teacher"), "{err}");
    let err = refused(&distill(&[
        "--teacher",
        "200",
        "--decision-interval",
        "1001",
    ]));
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("distill.expert.teacher.hold must be <= 1000, got 1001"),
        "{err}"
    );
    ok(&distill(&["--teacher", "200", "--decision-interval", "8"]));
    let info = ok(&evasion(&["info", out_s]));
    assert!(info.contains("decision_interval = 8"), "{info}");
    assert!(info.contains(" labelled states from seed 0"), "{info}");

    // An opening budget needs the teacher, its length needs the budget, and a budget of 0 with a
    // length is refused by key.
    let err = refused(&distill(&["--teacher-heavy-budget", "400"]));
    assert!(err.contains("--teacher"), "{err}");
    let err = refused(&distill(&[
        "--teacher",
        "200",
        "--teacher-heavy-until",
        "40",
    ]));
    assert!(err.contains("--teacher-heavy-budget"), "{err}");
    let err = refused(&distill(&[
        "--teacher",
        "200",
        "--teacher-heavy-budget",
        "0",
    ]));
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("distill.expert.teacher.heavy_budget must be >= 1 when heavy_until is set"),
        "{err}"
    );
    ok(&distill(&[
        "--teacher",
        "200",
        "--teacher-heavy-budget",
        "400",
    ]));
    let info = ok(&evasion(&["info", out_s]));
    assert!(info.contains("heavy_budget = 400"), "{info}");
    assert!(info.contains("heavy_until = 40"), "{info}");
}
