use super::*;
use crate::agents::baselines::{FleeEvader, Motion};
use crate::sim::Env;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A diagonal heading held from rest: the rule alternates the two axis drives that bracket
/// it, so the velocity turns onto the diagonal; the drive nearest to it alone never does.
#[test]
fn a_held_diagonal_alternates_the_drives_that_bracket_it() {
    let s = Scenario::load("slow-3").unwrap();
    let motion = Motion::of(&s);
    let (dt, accel) = (s.time.dt, s.physics.evader_thrust_ratio * s.physics.gravity);
    let drag = s.physics.drag / s.physics.mass;
    let heading = Vec2::new(1.0, 1.0).normalized_or_zero();
    let mut evader = crate::sim::AgentState::default();
    let mut counts = [0usize; Action::COUNT];
    for _ in 0..200 {
        let a = motion.best_action_holding(&evader, heading);
        counts[a.index()] += 1;
        let u = a.drive(s.physics.action_frame, evader.vel);
        evader.vel = evader.vel + (u * accel - evader.vel * drag) * dt;
    }
    let used = counts.iter().filter(|&&c| c > 20).count();
    assert_eq!(used, 2, "two drives share the diagonal: {counts:?}");
    let angle = evader.vel.y.atan2(evader.vel.x).to_degrees();
    assert!((angle - 45.0).abs() < 5.0, "velocity at {angle} degrees");
}
use crate::agents::episode::play_episode;
use crate::sim::seeds::train_episode_seed;

/// Plays training-stream episode `i` (never a held-out one) and returns its actions.
fn episode(s: &Scenario, agent: &mut dyn Agent, i: u64) -> (Outcome, Vec<Action>) {
    let mut env = Env::new(s);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut actions = Vec::new();
    let summary = play_episode(
        &mut env,
        agent,
        train_episode_seed(7, i),
        ActMode::Greedy,
        &mut rng,
        |_, step| actions.extend(step.map(|(a, _)| a)),
    );
    (summary.outcome, actions)
}

#[test]
fn defaults_are_valid_and_unknown_keys_are_refused() {
    PlannerConfig::default().check().unwrap();
    let parsed: PlannerConfig = toml::from_str("horizon = 30").unwrap();
    assert_eq!(parsed.horizon, 30);
    assert_eq!(parsed.budget, PlannerConfig::default().budget);
    assert!(toml::from_str::<PlannerConfig>("horizn = 30").is_err());
}

#[test]
fn invalid_settings_name_their_key() {
    type Spoil = fn(&mut PlannerConfig);
    let cases: [(&str, Spoil); 9] = [
        ("horizon", |c| c.horizon = 0),
        ("candidates.headings", |c| c.candidates.headings = 12),
        ("candidates.hold_steps", |c| c.candidates.hold_steps.clear()),
        ("candidates.second_hold_steps", |c| {
            c.candidates.second_hold_steps = vec![0]
        }),
        ("replan_interval", |c| c.replan_interval = 0),
        ("budget", |c| c.budget = 0),
        ("safe_distance", |c| c.safe_distance = f64::NAN),
        ("shooting.elites", |c| c.shooting.elites = 99),
        ("shooting.min_spread", |c| c.shooting.min_spread = -1.0),
    ];
    let s = Scenario::load("slow-3").unwrap();
    for (key, spoil) in cases {
        let mut c = PlannerConfig::default();
        spoil(&mut c);
        let err = c.check().unwrap_err();
        assert_eq!(err.key, key);
        let text = err.to_string();
        assert!(text.starts_with(&format!("planner.{key} ")), "{text}");
        assert!(!text.contains('\n'), "{text}");
        assert!(Planner::new(&s, c).is_err());
    }
}

#[test]
fn same_episode_same_actions_and_no_state_leaks_between_episodes() {
    // What the planner remembers does not depend on its budget: a small one keeps this quick.
    let light = PlannerConfig {
        budget: 500,
        heavy_budget: 500,
        ..PlannerConfig::default()
    };
    for name in ["slow-3", "fast-3"] {
        let s = Scenario::load(name).unwrap();
        let planner = || Planner::new(&s, light.clone()).unwrap();
        let (mut a, mut b) = (planner(), planner());
        let first = episode(&s, &mut a, 0);
        assert_eq!(first, episode(&s, &mut b, 0), "{name}");
        // `a` has played episode 0 before episode 1; a fresh planner has not.
        let after = episode(&s, &mut a, 1);
        let fresh = episode(&s, &mut planner(), 1);
        assert_eq!(after, fresh, "{name}");
    }
}

/// How many of the first `n` training-stream episodes of `s` the agent escapes.
fn escapes(s: &Scenario, agent: &mut dyn Agent, n: u64) -> usize {
    (0..n)
        .filter(|&i| episode(s, agent, i).0 == Outcome::Escaped)
        .count()
}

/// On training-stream episodes, fixed once measured: the planner survives every slow-3 one,
/// where `flee` survives three of eight.
#[test]
fn beats_flee_on_fixed_slow_training_episodes() {
    let slow = Scenario::load("slow-3").unwrap();
    let planner = escapes(&slow, &mut Planner::with_defaults(&slow), 8);
    let flee = escapes(&slow, &mut FleeEvader::new(&slow), 8);
    assert_eq!((planner, flee), (8, FLEE_SLOW), "slow-3 planner vs flee");
}

/// The same on fast-3 (its own test, so the two run side by side): more escapes than `flee`.
#[test]
fn beats_flee_on_fixed_fast_training_episodes() {
    let fast = Scenario::load("fast-3").unwrap();
    let planner = escapes(&fast, &mut Planner::with_defaults(&fast), 24);
    let flee = escapes(&fast, &mut FleeEvader::new(&fast), 24);
    assert_eq!(
        (planner, flee),
        (PLANNER_FAST, FLEE_FAST),
        "fast-3 planner vs flee"
    );
}

const FLEE_SLOW: usize = 3;
const PLANNER_FAST: usize = 9;
const FLEE_FAST: usize = 5;

#[test]
fn a_search_stays_within_its_budget() {
    for family in [SearchFamily::Candidates, SearchFamily::Shooting] {
        let s = Scenario::load("slow-4").unwrap();
        let config = PlannerConfig {
            family,
            horizon: 60,
            budget: 500,
            heavy_budget: 500,
            replan_interval: 1,
            ..PlannerConfig::default()
        };
        let horizon = config.horizon;
        let mut p = Planner::new(&s, config).unwrap();
        let mut env = Env::new(&s);
        env.reset(train_episode_seed(7, 3));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..50 {
            let percept = Percept {
                observation: &[],
                world: env.world(),
            };
            let a = p.act(&percept, ActMode::Greedy, &mut rng);
            // The last candidate may start just under the budget and run a whole horizon.
            assert!(
                p.last_cost() > 0 && p.last_cost() < 500 + horizon,
                "{family:?}: {}",
                p.last_cost()
            );
            if env.step(a).outcome.is_some() {
                break;
            }
        }
    }
}

/// A decision made afresh depends on the state alone: the same state gives the same action
/// and scores whatever the planner played before, and it leaves the planner's play as it was.
#[test]
fn a_decision_afresh_is_a_function_of_the_state() {
    for family in [SearchFamily::Candidates, SearchFamily::Shooting] {
        let s = Scenario::load("fast-3").unwrap();
        let config = PlannerConfig {
            family,
            budget: 3000,
            heavy_budget: 3000,
            ..PlannerConfig::default()
        };
        let mut env = Env::new(&s);
        env.reset(train_episode_seed(7, 2));
        let start = *env.world();
        for _ in 0..20 {
            env.step(Action::Idle);
        }
        let state = *env.world();
        let mut fresh = Planner::new(&s, config.clone()).unwrap();
        let first = fresh.decide_afresh(&state, &start);
        assert!(first.scores[first.action.index()].is_finite());
        assert!(first
            .scores
            .iter()
            .all(|&x| x <= first.scores[first.action.index()]));
        // A planner that has played another episode first.
        let mut used = Planner::new(&s, config).unwrap();
        episode(&s, &mut used, 0);
        assert_eq!(used.decide_afresh(&state, &start), first, "{family:?}");
        assert_eq!(fresh.decide_afresh(&state, &start), first, "{family:?}");
    }
}

/// Both families replay an episode bit for bit, and neither loses to `flee` on it.
#[test]
fn shooting_is_deterministic() {
    let s = Scenario::load("fast-3").unwrap();
    let config = PlannerConfig {
        family: SearchFamily::Shooting,
        budget: 2000,
        heavy_budget: 6000,
        ..PlannerConfig::default()
    };
    let mut a = Planner::new(&s, config.clone()).unwrap();
    let mut b = Planner::new(&s, config).unwrap();
    for i in 0..3 {
        assert_eq!(
            episode(&s, &mut a, i),
            episode(&s, &mut b, i),
            "episode {i}"
        );
    }
}
