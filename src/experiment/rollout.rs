//! Recording one episode as a trajectory CSV with a JSON sidecar of the resolved scenario values.

use crate::agents::episode::{play_episode, EpisodeSummary};
use crate::persist::atomic::write_atomic;
use crate::scenario::{PhaseWeights, Scenario};
use crate::sim::{Action, Env, StepResult, World};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The trajectory header for `n` pursuers: the state after each step, then the action and the reward
/// breakdown. `r_m` (the fast regime's mobility term) comes last so the paper's columns keep their order;
/// robot scenarios (`headings`) append `evader_heading, p1_heading, ...` in radians after it.
pub fn header(n: usize, headings: bool) -> String {
    let mut h = String::from("t,evader_x,evader_y,evader_vx,evader_vy");
    for i in 1..=n {
        let _ = write!(h, ",p{i}_x,p{i}_y,p{i}_vx,p{i}_vy");
    }
    h.push_str(",action,r_g,r_v,r_c,r_ce,r_su,d,reward,terminated,truncated,r_m");
    if headings {
        h.push_str(",evader_heading");
        for i in 1..=n {
            let _ = write!(h, ",p{i}_heading");
        }
    }
    h
}

/// Appends one CSV row: the world, then (except for the start row) the action and reward terms,
/// then with `headings` every robot's heading.
pub fn push_row(
    out: &mut String,
    world: &World,
    step: Option<(Action, &StepResult)>,
    headings: bool,
) {
    let e = &world.evader;
    let _ = write!(
        out,
        "{},{},{},{},{}",
        world.time, e.pos.x, e.pos.y, e.vel.x, e.vel.y
    );
    for p in world.pursuers() {
        let _ = write!(out, ",{},{},{},{}", p.pos.x, p.pos.y, p.vel.x, p.vel.y);
    }
    match step {
        None => out.push_str(",,,,,,,,,false,false,"),
        Some((action, r)) => {
            let b = &r.reward;
            let _ = write!(
                out,
                // The game never truncates; the `truncated` column stays so the CSV keeps its
                // columns.
                ",{},{},{},{},{},{},{},{},{},false,{}",
                action.index(),
                b.r_g,
                b.r_v,
                b.r_c,
                b.r_ce,
                b.r_su,
                b.bias,
                b.total,
                r.terminated,
                b.r_m
            );
        }
    }
    if headings {
        let _ = write!(out, ",{}", world.evader.heading);
        for p in world.pursuers() {
            let _ = write!(out, ",{}", p.heading);
        }
    }
    out.push('\n');
}

/// The sidecar: resolved scenario values under the paper's symbols, and the episode's outcome.
#[derive(Debug, Serialize)]
pub struct RolloutMeta {
    pub scenario: String,
    pub evader: String,
    pub seed: u64,
    /// L: the arena's half width, m.
    #[serde(rename = "L")]
    pub half_width: f64,
    /// The step, s.
    pub dt: f64,
    /// T: the horizon, s.
    #[serde(rename = "T")]
    pub horizon: f64,
    /// t_min: the least time played, s.
    #[serde(rename = "t_min")]
    pub min_play: f64,
    /// c: the capture radius, m.
    #[serde(rename = "c")]
    pub capture_radius: f64,
    /// rho_0: the potentials' influence radius, m.
    #[serde(rename = "rho0")]
    pub influence_radius: f64,
    /// delta: the position potential's gain.
    #[serde(rename = "delta")]
    pub position_gain: f64,
    /// beta: the velocity potential's gain.
    #[serde(rename = "beta")]
    pub velocity_gain: f64,
    /// w: the surround term's weight.
    #[serde(rename = "w")]
    pub surround_weight: f64,
    /// c_1: the capture penalty.
    #[serde(rename = "c1")]
    pub fail_penalty: f64,
    /// c_2: the escape bonus.
    #[serde(rename = "c2")]
    pub success_bonus: f64,
    /// theta: the weights this episode used, in eq. 31's order.
    #[serde(rename = "theta")]
    pub phase_weights: [f64; 5],
    pub mobility_weight: f64,
    /// d: the per-step bias.
    #[serde(rename = "d")]
    pub bias: f64,
    /// m: the mass, kg.
    #[serde(rename = "m")]
    pub mass: f64,
    /// k_d: the drag coefficient.
    #[serde(rename = "k_d")]
    pub drag: f64,
    /// a_e: the evader's thrust acceleration, m/s^2.
    #[serde(rename = "a_e")]
    pub evader_accel: f64,
    /// a_p: a pursuer's thrust acceleration, m/s^2.
    #[serde(rename = "a_p")]
    pub pursuer_accel: f64,
    #[serde(rename = "v_e_max")]
    pub evader_max_speed: f64,
    #[serde(rename = "v_p_max")]
    pub pursuer_max_speed: f64,
    /// N: the pursuer count.
    #[serde(rename = "n")]
    pub pursuers: usize,
    pub regime: &'static str,
    pub strategy: &'static str,
    pub shaping: crate::scenario::Shaping,
    pub observation_layout: &'static str,
    /// Robot scenarios: the robots' disc radius, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub body_radius: Option<f64>,
    /// Robot scenarios: the turn-rate cap, rad/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_turn_rate: Option<f64>,
    /// Robot scenarios: the wheel base, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wheel_base: Option<f64>,
    /// Robot scenarios: the physics substep, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub substep: Option<f64>,
    pub outcome: &'static str,
    pub steps: u32,
    pub survival_s: f64,
    pub closest_m: f64,
    pub episode_return: f64,
}

impl RolloutMeta {
    pub fn new(
        s: &Scenario,
        evader: &str,
        seed: u64,
        weights: PhaseWeights,
        summary: &EpisodeSummary,
    ) -> Self {
        let p = &s.physics;
        let r = &s.reward;
        RolloutMeta {
            scenario: s.name.clone(),
            evader: evader.to_string(),
            seed,
            half_width: s.arena.half_width,
            dt: s.time.dt,
            horizon: s.time.horizon,
            min_play: s.time.min_play,
            capture_radius: s.capture.radius,
            influence_radius: r.influence_radius,
            position_gain: r.position_gain,
            velocity_gain: r.velocity_gain,
            surround_weight: r.surround_weight,
            fail_penalty: r.fail_penalty,
            success_bonus: r.success_bonus,
            phase_weights: weights.theta,
            mobility_weight: weights.mobility,
            bias: s.bias(),
            mass: p.mass,
            drag: p.drag,
            evader_accel: p.evader_thrust_ratio * p.gravity,
            pursuer_accel: p.pursuer_thrust_ratio * p.gravity,
            evader_max_speed: p.evader_max_speed,
            pursuer_max_speed: p.pursuer_max_speed,
            pursuers: s.pursuers,
            regime: s.regime.as_str(),
            strategy: s.strategy.as_str(),
            shaping: r.shaping,
            observation_layout: s.observation.layout.as_str(),
            body_radius: s.robot.as_ref().map(|r| r.body_radius),
            max_turn_rate: s.robot.as_ref().map(|r| r.max_turn_rate),
            wheel_base: s.robot.as_ref().map(|r| r.wheel_base),
            substep: s.robot.as_ref().map(|r| r.substep),
            outcome: summary.outcome.as_str(),
            steps: summary.steps,
            survival_s: summary.survival_s,
            closest_m: summary.closest_m,
            episode_return: summary.episode_return,
        }
    }
}

/// Where the sidecar of `csv_path` goes: `FILE.csv` -> `FILE.meta.json`.
pub fn meta_path(csv_path: &Path) -> PathBuf {
    csv_path.with_extension("meta.json")
}

/// Plays one episode with `agent` from `seed` and writes its trajectory and sidecar.
pub fn record_episode(
    env: &mut Env,
    agent: &mut dyn crate::agents::Agent,
    seed: u64,
    mode: crate::agents::ActMode,
    rng: &mut dyn rand::RngCore,
    csv_path: &Path,
) -> std::io::Result<EpisodeSummary> {
    let headings = env.robots().is_some();
    let mut text = header(env.world().pursuer_count(), headings);
    text.push('\n');
    let weights = env.weights();
    let summary = play_episode(env, agent, seed, mode, rng, |world, step| {
        push_row(&mut text, world, step, headings)
    });
    let meta = RolloutMeta::new(env.scenario(), agent.name(), seed, weights, &summary);
    write_atomic(csv_path, text.as_bytes())?;
    let json = serde_json::to_string_pretty(&meta).expect("meta serializes");
    write_atomic(&meta_path(csv_path), json.as_bytes())?;
    Ok(summary)
}

/// `evasion rollout`: one greedy episode of a baseline evader from `seed`, written as a CSV at
/// `csv_path` (with its sidecar) and/or as an MCAP file at `mcap_path`; returns the line the
/// command prints.
pub fn rollout_baseline(
    scenario: &Scenario,
    evader: crate::agents::BaselineKind,
    seed: u64,
    csv_path: Option<&Path>,
    mcap_path: Option<&Path>,
) -> Result<String, crate::experiment::ExperimentError> {
    let player = crate::experiment::player::Player::Baseline(evader);
    rollout(scenario, &player, seed, csv_path, mcap_path)
}

/// One greedy episode of `evader` (a baseline or a trained policy,
/// [`crate::experiment::player::resolve`]) on `scenario`, written as a trajectory CSV and/or a
/// ROS 2 bag; returns the line `evasion rollout` prints.
pub fn rollout(
    scenario: &Scenario,
    evader: &crate::experiment::player::Player,
    seed: u64,
    csv_path: Option<&Path>,
    mcap_path: Option<&Path>,
) -> Result<String, crate::experiment::ExperimentError> {
    use crate::agents::ActMode;
    use rand::SeedableRng;
    let mut env = Env::new(scenario);
    // Each writer plays the episode from the same fresh start, so both files hold the same one.
    let rng = || rand_chacha::ChaCha8Rng::seed_from_u64(crate::sim::seeds::agent_seed(seed));
    let mut wrote = Vec::new();
    let mut summary = None;
    // The bag first: its path is the likelier to be refused, and then no CSV is left behind.
    #[cfg(not(feature = "record"))]
    if let Some(mcap) = mcap_path {
        return Err(crate::experiment::ExperimentError::NoRecorder(
            mcap.display().to_string(),
        ));
    }
    #[cfg(feature = "record")]
    if let Some(mcap) = mcap_path {
        let mut agent = evader.agent(scenario)?;
        let s = crate::record::record_episode_mcap(
            &mut env,
            agent.as_mut(),
            seed,
            ActMode::Greedy,
            &mut rng(),
            mcap,
        )?;
        summary = Some(s);
        wrote.push(mcap.display().to_string());
    }
    if let Some(csv) = csv_path {
        let mut agent = evader.agent(scenario)?;
        let s = record_episode(
            &mut env,
            agent.as_mut(),
            seed,
            ActMode::Greedy,
            &mut rng(),
            csv,
        )
        .map_err(|e| crate::experiment::ExperimentError::io(csv, e))?;
        summary = Some(s);
        wrote.push(csv.display().to_string());
        wrote.push(meta_path(csv).display().to_string());
    }
    let summary = summary.ok_or(crate::experiment::ExperimentError::Invalid {
        key: "out",
        message: "or mcap must name a file to write".into(),
    })?;
    Ok(format!(
        "{}: {} after {:.0} s (closest approach {:.1} m); wrote {}",
        scenario.name,
        summary.outcome.as_str(),
        summary.survival_s,
        summary.closest_m,
        wrote.join(" and ")
    ))
}
