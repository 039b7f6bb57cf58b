//! The reward breakdown of eqs. 21-31 against its terms written from the equations, and the
//! episode ends and one Euler step against values computed by hand.

use evasion::scenario::{PhaseWeights, Scenario, Shaping};
use evasion::sim::dynamics::{Dynamics, PointMass};
use evasion::sim::{Action, AgentState, Env, Outcome, Vec2, World};

// The terms for one pursuer, written from the equations, to check the game's breakdown against
// (the game's own forms are checked against values computed by hand in `sim::reward`).

/// U_g (eq. 22): delta (1/rho - 1/rho_0) inside rho_0, else 0, rho clamped at the capture radius.
fn position_potential(rho: f64, influence_radius: f64, gain: f64, capture_radius: f64) -> f64 {
    if rho > influence_radius {
        return 0.0;
    }
    gain * (1.0 / rho.max(capture_radius) - 1.0 / influence_radius)
}

/// U_v (eqs. 24-25): beta |v_re| cos(theta_re) inside rho_0, 0 where either length is 0.
fn velocity_potential(
    evader: &AgentState,
    pursuer: &AgentState,
    influence_radius: f64,
    gain: f64,
) -> f64 {
    let offset = evader.pos - pursuer.pos;
    let v_re = pursuer.vel - evader.vel;
    let (rho, speed) = (offset.norm(), v_re.norm());
    if rho > influence_radius || rho == 0.0 || speed == 0.0 {
        return 0.0;
    }
    gain * speed * offset.dot(v_re) / (rho * speed)
}

/// g_ce (eq. 27).
fn pursuit_centre(pursuers: &[AgentState]) -> Vec2 {
    let n = pursuers.len() as f64;
    let sum = |f: fn(&AgentState) -> f64| pursuers.iter().map(f).sum::<f64>();
    Vec2::new(sum(|p| p.pos.x) / n, sum(|p| p.pos.y) / n)
}

/// Eq. 29: the evader inside the axis-aligned box of the pursuers.
fn is_surrounded(evader: Vec2, pursuers: &[AgentState]) -> bool {
    let (mut lo, mut hi) = (Vec2::new(f64::MAX, f64::MAX), Vec2::new(f64::MIN, f64::MIN));
    for p in pursuers {
        lo = Vec2::new(lo.x.min(p.pos.x), lo.y.min(p.pos.y));
        hi = Vec2::new(hi.x.max(p.pos.x), hi.y.max(p.pos.y));
    }
    lo.x <= evader.x && evader.x <= hi.x && lo.y <= evader.y && evader.y <= hi.y
}

fn agent(x: f64, y: f64, vx: f64, vy: f64) -> AgentState {
    AgentState::new(Vec2::new(x, y), Vec2::new(vx, vy))
}

fn close(a: f64, b: f64) {
    assert!((a - b).abs() < 1e-9, "{a} != {b}");
}

#[test]
fn euler_step_with_drag_clamp_and_wall() {
    // a_drive = 2, k_d/m = 0.1, v_max = 10, dt = 1.
    let body = PointMass {
        drive_accel: 2.0,
        drag_per_mass: 0.1,
        max_speed: 10.0,
    };
    // eq. 15: v' = v + (u a - k v) dt = (4, 0) + ((0, 2) - (0.4, 0)) = (3.6, 2).
    // eq. 16: g' = g + v_old dt = (1, 1) + (4, 0) = (5, 1).
    let mut a = agent(1.0, 1.0, 4.0, 0.0);
    body.advance(&mut a, Vec2::new(0.0, 1.0), 1.0, 100.0);
    close(a.pos.x, 5.0);
    close(a.pos.y, 1.0);
    close(a.vel.x, 3.6);
    close(a.vel.y, 2.0);
    // Clamp (eq. 2): v = (10, 0) + ((2, 0) - (1, 0)) = (11, 0) -> (10, 0).
    let mut b = agent(0.0, 0.0, 10.0, 0.0);
    body.advance(&mut b, Vec2::new(1.0, 0.0), 1.0, 100.0);
    close(b.vel.x, 10.0);
    close(b.pos.x, 10.0);
    // Wall: from x = 95 with vx = 10 the agent would reach 105; it stops on the wall at 100 and
    // loses the velocity into it, keeping the tangential part: v = (9, 2.7) (|v| < 10, no clamp),
    // then vx = 0.
    let mut c = agent(95.0, 0.0, 10.0, 3.0);
    body.advance(&mut c, Vec2::ZERO, 1.0, 100.0);
    close(c.pos.x, 100.0);
    close(c.pos.y, 3.0);
    close(c.vel.x, 0.0);
    close(c.vel.y, 2.7);
    // The clamp applies before the wall: v = (9, 4.5) has |v| > 10, so it is scaled to length 10
    // first and then loses its x part: vy = 4.5 * 10 / |(9, 4.5)|.
    let mut d = agent(95.0, 0.0, 10.0, 5.0);
    body.advance(&mut d, Vec2::ZERO, 1.0, 100.0);
    close(d.vel.x, 0.0);
    close(d.vel.y, 4.5 * 10.0 / (81.0f64 + 20.25).sqrt());
}

/// The step's breakdown, each term recomputed by hand from the states before and after the step.
#[test]
fn step_breakdown_matches_terms_recomputed_from_the_two_states() {
    for shaping in [Shaping::Difference, Shaping::PotentialBased] {
        let mut s = Scenario::load("slow-3").unwrap().to_spec();
        s.reward.shaping = shaping;
        let s = s.check("test").unwrap();
        let r = s.reward.clone();
        let mut env = Env::new(&s);
        let before = World::new(
            agent(0.0, 0.0, 5.0, 0.0),
            &[
                agent(-150.0, 0.0, 10.0, 0.0),
                agent(100.0, 120.0, 0.0, -8.0),
                agent(60.0, -90.0, -3.0, 6.0),
            ],
        );
        env.set_world(before);
        let weights = PhaseWeights {
            theta: [1.0, 2.0, 3.0, 4.0, 5.0],
            mobility: 0.0,
        };
        env.set_weights(weights);
        let step = env.step(Action::Right);
        let after = *env.world();
        let c = s.capture.radius;
        let sum = |w: &World, f: &dyn Fn(&AgentState, &AgentState) -> f64| -> f64 {
            w.pursuers().iter().map(|p| f(&w.evader, p)).sum()
        };
        let ug = |e: &AgentState, p: &AgentState| {
            position_potential(
                e.pos.distance(p.pos),
                r.influence_radius,
                r.position_gain,
                c,
            )
        };
        let uv = |e: &AgentState, p: &AgentState| {
            velocity_potential(e, p, r.influence_radius, r.velocity_gain)
        };
        let gamma = if shaping == Shaping::PotentialBased {
            r.shaping_discount
        } else {
            1.0
        };
        let b = step.reward;
        close(b.r_g, -(gamma * sum(&after, &ug) - sum(&before, &ug)));
        close(b.r_v, -(gamma * sum(&after, &uv) - sum(&before, &uv)));
        let centre = |w: &World| w.evader.pos.distance(pursuit_centre(w.pursuers()));
        close(b.r_ce, centre(&after) - centre(&before));
        // eq. 30: -w when surrounded, +w otherwise.
        let w = r.surround_weight;
        let surrounded = is_surrounded(after.evader.pos, after.pursuers());
        close(b.r_su, if surrounded { -w } else { w });
        close(b.r_c, 0.0);
        close(b.bias, 1.5 / 3.0);
        let expected = b.r_g + 2.0 * b.r_v + 3.0 * b.r_c + 4.0 * b.r_ce + 5.0 * b.r_su + 0.5;
        close(b.total, expected);
        assert!(
            b.r_g != 0.0 && b.r_v != 0.0,
            "the constructed state lies inside rho_0"
        );
    }
}

#[test]
fn capture_ends_the_episode_with_the_failure_penalty() {
    let s = Scenario::load("slow-3").unwrap();
    let mut env = Env::new(&s);
    // A pursuer 30 m away flying at the evader at full speed: captured within the step.
    env.set_world(World::new(
        agent(0.0, 0.0, 0.0, 0.0),
        &[
            agent(-30.0, 0.0, 16.0, 0.0),
            agent(900.0, 900.0, 0.0, 0.0),
            agent(-900.0, 900.0, 0.0, 0.0),
        ],
    ));
    env.set_weights(PhaseWeights {
        theta: [0.0, 0.0, 1.0, 0.0, 0.0],
        mobility: 0.0,
    });
    let step = env.step(Action::Idle);
    assert_eq!(step.outcome, Some(Outcome::Captured));
    assert!(step.terminated);
    close(step.reward.r_c, -s.reward.fail_penalty);
    close(step.reward.total, -s.reward.fail_penalty + 0.5);
}

#[test]
fn slow_regime_escapes_at_the_horizon_and_fast_regime_times_out() {
    let mut slow = Scenario::load("slow-3").unwrap().to_spec();
    slow.time.horizon = 3.0;
    let slow = slow.check("test").unwrap();
    let mut env = Env::new(&slow);
    env.set_world(World::new(
        agent(0.0, 0.0, 0.0, 0.0),
        &[
            agent(-1400.0, 1400.0, 0.0, 0.0),
            agent(1400.0, 1400.0, 0.0, 0.0),
            agent(0.0, -1400.0, 0.0, 0.0),
        ],
    ));
    let outcomes: Vec<_> = (0..3).map(|_| env.step(Action::Idle).outcome).collect();
    assert_eq!(outcomes, vec![None, None, Some(Outcome::Escaped)]);

    let mut fast = Scenario::load("fast-3").unwrap().to_spec();
    fast.time.horizon = 3.0;
    fast.time.min_play = 1.0;
    let fast = fast.check("test").unwrap();
    let mut env = Env::new(&fast);
    // Pursuers converge, so no pursuer ends farther than it started: a timeout, not an escape.
    env.set_world(World::new(
        agent(0.0, 0.0, 0.0, 0.0),
        &[
            agent(-1000.0, 0.0, 16.0, 0.0),
            agent(1000.0, 0.0, -16.0, 0.0),
            agent(0.0, -1000.0, 0.0, 16.0),
        ],
    ));
    let outcomes: Vec<_> = (0..3).map(|_| env.step(Action::Idle).outcome).collect();
    assert_eq!(outcomes, vec![None, None, Some(Outcome::Timeout)]);
    let mut env = Env::new(&fast);
    // Pursuers flying away: eq. 16 moves them with their old velocity, so after one step every one
    // is farther than at the start, and t = t_min = 1 s: escaped.
    env.set_world(World::new(
        agent(0.0, 0.0, 0.0, 0.0),
        &[
            agent(-1000.0, 0.0, -16.0, 0.0),
            agent(1000.0, 0.0, 16.0, 0.0),
            agent(0.0, -1000.0, 0.0, -16.0),
        ],
    ));
    let first = env.step(Action::Idle);
    assert_eq!(first.outcome, Some(Outcome::Escaped));
    assert_eq!(first.reward.r_c, fast.reward.success_bonus);
}

/// With `reward.escape_keeps_bias` the step that escapes pays d for itself and for each of the
/// T/dt - t steps it leaves before the horizon (fast-3: T/dt = 400, d = 1.5/3 = 0.5); every other
/// step pays d, and without the option the escaping step pays d too. The same games otherwise.
#[test]
fn an_escape_keeps_the_bias_of_the_steps_it_leaves() {
    let off = Scenario::load("fast-3").unwrap();
    let text = off.to_toml().replace(
        "shaping = \"difference\"",
        "shaping = \"difference\"\nescape_keeps_bias = true",
    );
    let on = Scenario::from_toml(&text, "fast-3").unwrap();
    assert!(on.reward.escape_keeps_bias && !off.reward.escape_keeps_bias);
    let d = 0.5;
    close(off.bias(), d);
    let mut escapes = 0;
    for seed in 0..40 {
        let (mut a, mut b) = (Env::new(&on), Env::new(&off));
        a.reset(seed);
        b.reset(seed);
        // Always the same heading: from some starts that is an escape.
        for t in 1..=400u32 {
            let (ra, rb) = (a.step(Action::from_index(1)), b.step(Action::from_index(1)));
            assert_eq!(ra.outcome, rb.outcome);
            close(rb.reward.bias, d);
            if ra.outcome == Some(Outcome::Escaped) {
                close(ra.reward.bias, d * f64::from(1 + 400 - t));
                close(ra.reward.total - rb.reward.total, d * f64::from(400 - t));
                escapes += 1;
            } else {
                close(ra.reward.bias, d);
                close(ra.reward.total, rb.reward.total);
            }
            close(ra.reward.total, ra.reward.weighted_total());
            if ra.terminated {
                break;
            }
        }
    }
    assert!(escapes >= 1, "no start of 40 escaped on a fixed heading");
}
