//! The robot world (`physics.dynamics = "diff-drive"`): drive limits under random commands, no
//! passing through walls or robots, the steering controller's timing, determinism, capture and
//! both success rules, point-mass policies playing unchanged, and the scenario checks.

use evasion::agents::episode::play_episode;
use evasion::agents::policy::PolicyFile;
use evasion::agents::ActMode;
use evasion::agents::BaselineKind;
use evasion::learn::registry::agent_from_policy;
use evasion::scenario::{Scenario, StrategyKind};
use evasion::sim::robot::RobotWorld;
use evasion::sim::{Action, AgentState, Env, Outcome, Vec2, World};
use proptest::prelude::*;
use rand::SeedableRng;
use std::path::Path;

fn robot_scenario(name: &str, pursuers: usize) -> Scenario {
    Scenario::load(name)
        .unwrap()
        .with_pursuers(pursuers)
        .unwrap()
}

fn robot(x: f64, y: f64, heading: f64) -> AgentState {
    AgentState::robot(Vec2::new(x, y), Vec2::ZERO, heading, 0.0)
}

/// The sideways component of a robot's velocity.
fn slip(a: &AgentState) -> f64 {
    a.vel.dot(Vec2::from_angle(a.heading).perp()).abs()
}

fn command() -> impl Strategy<Value = (f64, f64)> {
    (0.0..30.0f64, -std::f64::consts::PI..std::f64::consts::PI)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// In open space (two robots 1000 m apart near the centre, 20 s of play: neither can reach a
    /// wall or the other) no robot exceeds its top speed or its turn-rate limit, and the
    /// sideways slip stays under lateral_grip x substep (the tyre model's bound, src/sim/robot.rs).
    #[test]
    fn random_commands_respect_the_drive_limits(
        commands in prop::collection::vec((command(), command()), 20),
        headings in (-3.0..3.0f64, -3.0..3.0f64),
    ) {
        let s = robot_scenario("robot-fast-3", 1);
        let substep = s.robot.as_ref().unwrap().substep;
        let mut robots = RobotWorld::new(&s);
        let mut world = World::new(robot(-500.0, 0.0, headings.0), &[robot(500.0, 0.0, headings.1)]);
        robots.load(&world);
        for ((ea, eb), (pa, pb)) in commands {
            let desired = [Vec2::from_angle(eb) * ea, Vec2::from_angle(pb) * pa];
            robots.step(&mut world, &desired);
            for (i, a) in std::iter::once(&world.evader).chain(world.pursuers()).enumerate() {
                let limits = robots.limits(i);
                let speed = a.vel.norm();
                prop_assert!(speed <= limits.max_wheel_speed + 1e-9, "robot {i} at {speed} m/s");
                prop_assert!(a.turn_rate.abs() <= limits.max_turn_rate + 1e-12);
                // At speed the grip, v omega <= lateral_grip, bounds the turn rate further.
                prop_assert!(a.turn_rate.abs() * speed <= limits.lateral_grip * (1.0 + 1e-9) + 1e-9);
                let tolerance = limits.lateral_grip * substep;
                prop_assert!(slip(a) <= tolerance + 1e-9, "robot {i} slips {} m/s", slip(a));
            }
        }
    }

    /// Robots driven into the walls and into each other never pass through: centres stay two
    /// radii apart and one radius inside the walls, up to rapier's allowed penetration.
    #[test]
    fn robots_never_pass_through_walls_or_each_other(
        commands in prop::collection::vec(prop::collection::vec(command(), 4), 30),
    ) {
        let s = robot_scenario("robot-fast-3", 3);
        let r = s.robot.as_ref().unwrap().body_radius;
        let l = s.arena.half_width;
        let mut robots = RobotWorld::new(&s);
        // A tight cluster in a corner: walls and neighbours within a few metres.
        let corner = l - 3.0 * r;
        let mut world = World::new(
            robot(corner, corner, 0.0),
            &[
                robot(corner - 2.5 * r, corner, 1.0),
                robot(corner, corner - 2.5 * r, 2.0),
                robot(corner - 2.5 * r, corner - 2.5 * r, -2.0),
            ],
        );
        robots.load(&world);
        // m: rapier lets contacts overlap while it resolves them; four robots jammed into a
        // corner at full drive have overlapped a wall by 52 mm (the case kept in
        // tests/proptest-regressions/robots.txt), a few per cent of a body radius.
        let tolerance = 0.1;
        for step in commands {
            let mut desired = [Vec2::ZERO; 4];
            for (d, (speed, angle)) in desired.iter_mut().zip(step) {
                // Half of the commands aim at the corner, so the cluster stays jammed.
                *d = if angle > 0.0 {
                    (Vec2::new(l, l) - Vec2::new(corner, corner)).normalized_or_zero() * speed
                } else {
                    Vec2::from_angle(angle) * speed
                };
            }
            robots.step(&mut world, &desired);
            let all: Vec<AgentState> =
                std::iter::once(world.evader).chain(world.pursuers().iter().copied()).collect();
            for (i, a) in all.iter().enumerate() {
                prop_assert!(a.pos.x.abs() <= l - r + tolerance && a.pos.y.abs() <= l - r + tolerance,
                    "robot {i} at {:?} is in the wall", a.pos);
                for b in &all[i + 1..] {
                    let d = a.pos.distance(b.pos);
                    prop_assert!(d >= 2.0 * r - tolerance, "centres {d} m apart");
                }
            }
        }
    }
}

/// Hand-checked: a pursuer robot at rest facing +x is told to go 10 m/s along +y. Its turn rate
/// is capped at 0.5 rad/s, so the quarter turn takes at least pi/2 / 0.5 = 3.14 s, and about 3.7 s
/// with the ramps at 2 a_w / b = 1.31 rad/s^2; its wheels gain at most a_w = 0.12 g = 1.176 m/s^2,
/// so 10 m/s takes at least 8.5 s after rest and at most that after the turn (13 s in all).
#[test]
fn the_controller_reaches_a_commanded_heading_and_speed_in_bounded_time() {
    let s = robot_scenario("robot-slow-3", 1);
    let mut robots = RobotWorld::new(&s);
    let mut world = World::new(robot(-1000.0, -1000.0, 0.0), &[robot(0.0, -500.0, 0.0)]);
    robots.load(&world);
    let goal = Vec2::new(0.0, 10.0);
    let (mut heading_at, mut speed_at) = (None, None);
    for t in 1..=20u32 {
        robots.step(&mut world, &[Vec2::ZERO, goal]);
        let p = world.pursuers()[0];
        let heading_ok = (p.heading - std::f64::consts::FRAC_PI_2).abs() < 0.01;
        let speed_ok = (p.vel.norm() - 10.0).abs() < 0.05;
        if heading_at.is_some() {
            assert!(
                heading_ok,
                "the heading drifted off at t = {t}: {}",
                p.heading
            );
        }
        if speed_at.is_some() {
            assert!(
                speed_ok,
                "the speed drifted off at t = {t}: {}",
                p.vel.norm()
            );
        }
        if heading_ok && heading_at.is_none() {
            heading_at = Some(t);
        }
        if speed_ok && speed_at.is_none() {
            speed_at = Some(t);
        }
    }
    let heading_at = heading_at.expect("the heading is reached");
    let speed_at = speed_at.expect("the speed is reached");
    assert!(
        (4..=6).contains(&heading_at),
        "heading reached at {heading_at} s"
    );
    assert!(
        (9..=13).contains(&speed_at),
        "speed reached at {speed_at} s"
    );
    // The evader, told nothing, has not moved.
    assert_eq!(world.evader.pos, Vec2::new(-1000.0, -1000.0));
}

/// Every state of one episode of seeded random actions, headings included.
fn episode(s: &Scenario, seed: u64) -> Vec<(World, [f64; 9])> {
    let mut env = Env::new(s);
    env.reset(seed);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    while !env.is_done() {
        let a = Action::from_index(rand::Rng::random_range(&mut rng, 0..Action::COUNT));
        env.step(a);
        let w = *env.world();
        let mut h = [0.0; 9];
        h[0] = w.evader.heading;
        for (x, p) in h[1..].iter_mut().zip(w.pursuers()) {
            *x = p.heading;
        }
        out.push((w, h));
    }
    out
}

/// Same seed, bit-identical episode (rapier's single-machine determinism, src/sim/robot.rs), even
/// after the env has played another episode; another seed, another episode.
#[test]
fn robot_episodes_rerun_bit_identically_and_seeds_differ() {
    let s = robot_scenario("robot-slow-3", 3);
    let a = episode(&s, 7);
    let b = episode(&s, 7);
    assert!(a.len() > 10);
    assert_eq!(a.len(), b.len());
    for ((wa, ha), (wb, hb)) in a.iter().zip(&b) {
        assert_eq!(wa, wb);
        assert_eq!(ha.map(f64::to_bits), hb.map(f64::to_bits));
    }
    let mut env = Env::new(&s);
    env.reset(3);
    for _ in 0..50 {
        if !env.is_done() {
            env.step(Action::Left);
        }
    }
    env.reset(7);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for (w, _) in &a {
        let act = Action::from_index(rand::Rng::random_range(&mut rng, 0..Action::COUNT));
        env.step(act);
        assert_eq!(env.world(), w, "a reused env replays the same episode");
    }
    let c = episode(&s, 8);
    assert_ne!(a[0].0, c[0].0);
    // The start: at rest, inside the walls, headings drawn, no overlap.
    let r = s.robot.as_ref().unwrap().body_radius;
    let mut env = Env::new(&s);
    for seed in 0..200 {
        env.reset(seed);
        let w = env.world();
        let all: Vec<AgentState> = std::iter::once(w.evader)
            .chain(w.pursuers().iter().copied())
            .collect();
        for (i, x) in all.iter().enumerate() {
            assert!(x.pos.x.abs() <= 1500.0 - r && x.pos.y.abs() <= 1500.0 - r);
            assert_eq!(x.vel, Vec2::ZERO);
            for y in &all[i + 1..] {
                assert!(x.pos.distance(y.pos) > 2.0 * r);
            }
        }
    }
}

/// A robot scenario starts where its point-mass counterpart does (same seed, same positions
/// unless a robot had to be moved off a wall or a neighbour), and plays differently.
#[test]
fn a_robot_scenario_starts_like_its_point_mass_counterpart() {
    let s = robot_scenario("robot-slow-3", 3);
    let mut robots = Env::new(&s);
    let mut points = Env::new(&s.point_mass());
    let mut same = 0;
    for seed in 0..50 {
        robots.reset(seed);
        points.reset(seed);
        if robots.world().evader.pos == points.world().evader.pos {
            same += 1;
        }
    }
    assert!(same >= 45, "only {same} of 50 starts match");
    robots.reset(0);
    points.reset(0);
    robots.step(Action::Forward);
    points.step(Action::Forward);
    assert_ne!(robots.world().evader.pos, points.world().evader.pos);
}

/// Pure pursuit against an evader robot that stays put: the pursuers must capture it, within the
/// capture radius, with the bodies never overlapping.
#[test]
fn a_scripted_chase_captures() {
    let mut spec = robot_scenario("robot-slow-3", 2).to_spec();
    spec.strategy = StrategyKind::Pure;
    let s = spec.check("chase").unwrap();
    let r = s.robot.as_ref().unwrap().body_radius;
    let mut env = Env::new(&s);
    env.set_world(World::new(
        robot(0.0, 0.0, 0.0),
        &[robot(-600.0, 0.0, 2.0), robot(0.0, 700.0, 0.0)],
    ));
    let mut last = None;
    while !env.is_done() {
        let res = env.step(Action::Idle);
        assert!(res.min_distance >= 2.0 * r - 0.05);
        last = Some(res);
    }
    let last = last.unwrap();
    assert_eq!(env.outcome(), Some(Outcome::Captured));
    assert!(last.min_distance <= s.capture.radius);
    // 600 m at up to 16 m/s, after turning around: well within the horizon, not before 37 s.
    let t = env.world().time;
    assert!((37.0..200.0).contains(&t), "captured at {t} s");
}

/// Fast regime: an evader robot at 20 m/s runs straight away from a 16 m/s pursuer behind it and
/// escapes when the escape rule first may fire (t_min = 30 s); the slow regime's horizon rule
/// needs the whole T, so a pursuer that cannot catch up leaves the evader escaped at T.
#[test]
fn a_scripted_run_escapes_in_both_regimes() {
    let s = robot_scenario("robot-fast-3", 1);
    let mut env = Env::new(&s);
    env.set_world(World::new(
        robot(-1000.0, 0.0, 0.0),
        &[robot(-1400.0, 0.0, 0.0)],
    ));
    while !env.is_done() {
        env.step(Action::Right);
    }
    assert_eq!(env.outcome(), Some(Outcome::Escaped));
    assert_eq!(env.world().step, 30);

    // Slow regime, the evader sitting in a corner behind a wall of robots would be too contrived:
    // a pursuer 2,900 m away chasing an idle evader needs 180 s, so with T = 100 s it escapes.
    let mut spec = robot_scenario("robot-slow-3", 1).to_spec();
    spec.time.horizon = 100.0;
    spec.strategy = StrategyKind::Pure;
    let s = spec.check("slow").unwrap();
    let mut env = Env::new(&s);
    env.set_world(World::new(
        robot(1400.0, 1400.0, 0.0),
        &[robot(-1400.0, -1400.0, 0.0)],
    ));
    while !env.is_done() {
        env.step(Action::Idle);
    }
    assert_eq!(env.outcome(), Some(Outcome::Escaped));
    assert_eq!(env.world().step, 100);
}

/// A shipped point-mass policy plays its robot counterpart unchanged (same observation layout);
/// on a robot scenario with another pursuer count it is a one-line error naming the field.
#[test]
fn a_point_mass_policy_plays_on_its_robot_scenario() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("policies/slow-3-dqn.bin");
    let file = PolicyFile::load(&path).unwrap();
    let s = Scenario::load("robot-slow-3").unwrap();
    let mut agent = agent_from_policy(&file, &s, "slow-3-dqn.bin").unwrap();
    let mut env = Env::new(&s);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let summary = play_episode(
        &mut env,
        agent.as_mut(),
        1_000_000,
        ActMode::Greedy,
        &mut rng,
        |_, _| {},
    );
    assert!(summary.steps > 0);
    let err = match agent_from_policy(
        &file,
        &Scenario::load("robot-slow-4").unwrap(),
        "slow-3-dqn.bin",
    ) {
        Ok(_) => panic!("a 3-pursuer policy must not play 4 pursuers"),
        Err(e) => e.to_string(),
    };
    assert!(
        err.contains("pursuer count is 3 in the policy but 4 here"),
        "{err}"
    );
    assert!(!err.contains('\n'));
}

/// Every baseline plays a robot episode (the planner plans on the point-mass counterpart).
#[test]
fn every_baseline_plays_a_robot_episode() {
    let s = Scenario::load("robot-fast-3").unwrap();
    let mut env = Env::new(&s);
    for kind in BaselineKind::ALL {
        let mut agent = kind.build(&s);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let summary = play_episode(
            &mut env,
            agent.as_mut(),
            5,
            ActMode::Greedy,
            &mut rng,
            |_, _| {},
        );
        assert!(summary.steps >= 1, "{kind:?}");
    }
}

fn error_of(text: &str) -> String {
    Scenario::from_toml(text, "test.toml")
        .unwrap_err()
        .to_string()
}

/// The `[robot]` table is checked once, with the key and value named on one line.
#[test]
fn robot_settings_are_checked() {
    let good = Scenario::load("robot-slow-3").unwrap().to_toml();
    let point = Scenario::load("slow-3").unwrap().to_toml();
    let cases = [
        (
            good.replace("dynamics = \"diff-drive\"\n", ""),
            "robot is only allowed with physics.dynamics = \"diff-drive\"",
        ),
        (
            point.replace(
                "action_frame = \"world\"",
                "action_frame = \"world\"\ndynamics = \"diff-drive\"",
            ),
            "robot table is required by physics.dynamics = \"diff-drive\"",
        ),
        (
            good.replace("substep = 0.02", "substep = 0.03"),
            "robot.substep must divide time.dt (1) into a whole number of substeps, got 0.03",
        ),
        (
            good.replace("body_radius = 2.0", "body_radius = 12.0"),
            "capture.radius must exceed two robot radii (24) since bodies never overlap, got 20",
        ),
        (
            good.replace("wheel_base = 1.8", "wheel_base = 5.0"),
            "robot.wheel_base must not exceed the body's diameter (4), got 5",
        ),
        (
            good.replace("max_turn_rate = 0.5", "max_turn_rate = -1.0"),
            "robot.max_turn_rate must be > 0, got -1",
        ),
        (
            good.replace("mass = 1500.0", "mass = 1500.0\nwheels = 4"),
            "unknown field `wheels`",
        ),
    ];
    for (text, expected) in cases {
        let err = error_of(&text);
        assert!(err.contains(expected), "{err}");
        assert!(!err.contains('\n'), "{err}");
    }
    // A point-mass scenario's file form is unchanged: no dynamics key, no robot table.
    assert!(!point.contains("dynamics") && !point.contains("[robot]"));
    let s = Scenario::load("robot-slow-3").unwrap();
    assert_eq!(s.substeps(), 50);
    let pm = s.point_mass();
    assert!(pm.robot.is_none() && pm.physics.dynamics.is_point_mass());
}
