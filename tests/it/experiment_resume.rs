//! Resume through the library for every learner: a run stopped part-way (mid-episode, after
//! updates have started, with a replay buffer / k-means codebook / visit counts in flight) and
//! continued ends with the same metrics and policy bytes as the same run uninterrupted.

use crate::support::cli::metrics_without_wall;
use crate::support::stop_at::StopAt;
use evasion::experiment::progress::Silent;
use evasion::experiment::run::{self, DiscretizerKind, RunOutcome, RunRequest};
use evasion::learn::presets::LearnerKind;
use std::fs;
use std::sync::atomic::AtomicBool;

fn check_resume(request: RunRequest, stops: &[u64]) {
    let tmp = tempfile::tempdir().unwrap();
    let config = request.resolve().unwrap();
    let whole = tmp.path().join("whole");
    run::create_run(&whole, &config).unwrap();
    let never = AtomicBool::new(false);
    assert!(matches!(
        run::train(&whole, &mut Silent, &never).unwrap(),
        RunOutcome::Finished(_)
    ));

    let parts = tmp.path().join("parts");
    run::create_run(&parts, &config).unwrap();
    for &at in stops {
        let flag = AtomicBool::new(false);
        let outcome = run::train(&parts, &mut StopAt { flag: &flag, at }, &flag).unwrap();
        match outcome {
            RunOutcome::Interrupted { env_steps } => assert!(env_steps > at, "{env_steps}"),
            other => panic!("expected an interrupt after {at} steps, got {other:?}"),
        }
        assert!(!parts.join(run::POLICY_FILE).exists());
    }
    run::train(&parts, &mut Silent, &never).unwrap();

    let (a, b) = (metrics_without_wall(&whole), metrics_without_wall(&parts));
    assert!(a.len() > 3, "too few episodes");
    assert_eq!(a, b);
    assert_eq!(
        fs::read(whole.join(run::POLICY_FILE)).unwrap(),
        fs::read(parts.join(run::POLICY_FILE)).unwrap()
    );
}

fn request(agent: LearnerKind, steps: u64) -> RunRequest {
    RunRequest {
        scenario: "fast-3".into(),
        pursuers: None,
        agent,
        discretizer: None,
        preset: evasion::learn::presets::Preset::Paper,
        config: None,
        seed: 5,
        steps,
        init: None,
        checkpoint_every: 1000,
    }
}

#[test]
fn dqn_resumes_bit_for_bit() {
    // Updates start at 1000 steps; stops at odd step counts land mid-episode.
    check_resume(request(LearnerKind::Dqn, 4000), &[1300, 2900]);
}

#[test]
fn qtable_grid_resumes_bit_for_bit() {
    check_resume(request(LearnerKind::Qtable, 20_000), &[700, 9100, 15_000]);
}

#[test]
fn qtable_kmeans_resumes_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("small-kmeans.toml");
    // A small codebook keeps the fit fast; the run is rebuilt (and refitted) on each resume.
    fs::write(
        &config,
        "[qtable.discretizer]\nkind = \"kmeans\"\nk = 16\nsamples = 2000\n",
    )
    .unwrap();
    let mut r = request(LearnerKind::Qtable, 6000);
    r.discretizer = Some(DiscretizerKind::Kmeans);
    r.config = Some(config);
    check_resume(r, &[2500]);
}

#[test]
fn dqn_with_n_step_returns_lr_decay_and_selection_resumes_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("long.toml");
    fs::write(
        &config,
        "[dqn]\nn_step = 3\nlearning_rate_end = 1e-4\nlearning_rate_decay_steps = 3000\n\
         [selection]\nevery = 1000\nepisodes = 4\n",
    )
    .unwrap();
    let mut r = request(LearnerKind::Dqn, 4000);
    r.config = Some(config);
    // 2300 lands between two checks and mid-window; 3001 just after a check.
    check_resume(r.clone(), &[2300, 3001]);

    // Selection's own files: one check per 1000 steps, the chosen snapshot is policy.bin.
    let dir = tmp.path().join("again");
    run::create_run(&dir, &r.resolve().unwrap()).unwrap();
    run::train(&dir, &mut Silent, &AtomicBool::new(false)).unwrap();
    let checks = fs::read_to_string(dir.join("validation.csv")).unwrap();
    let steps: Vec<&str> = checks
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(steps, ["1000", "2000", "3000", "4000"], "{checks}");
    assert_eq!(
        fs::read(dir.join("best.bin")).unwrap(),
        fs::read(dir.join(run::POLICY_FILE)).unwrap()
    );
    assert!(dir.join("final.bin").is_file());
    let best_row = checks
        .lines()
        .skip(1)
        .filter(|l| l.ends_with("true"))
        .last()
        .unwrap();
    let log = fs::read_to_string(dir.join(run::LOG_FILE)).unwrap();
    let chosen = best_row.split(',').next().unwrap();
    assert!(
        log.contains(&format!("selected the snapshot of env step {chosen} ")),
        "{log}"
    );
}

#[test]
fn pqn_resumes_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("pqn.toml");
    fs::write(
        &config,
        "[pqn]\nenvs = 10\nrollout_steps = 16\nminibatches = 4\ndecision_interval = 3\n",
    )
    .unwrap();
    let mut r = request(LearnerKind::Pqn, 20_000);
    r.config = Some(config);
    // Stops at progress reports (every 256 steps): 3072 and 11008 fall mid-round (rounds of 10),
    // mid-rollout (160 steps) and inside held decisions; checkpoints every 10 000 steps.
    check_resume(r, &[3000, 10_900]);
}

#[test]
fn dqn_on_three_envs_resumes_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("envs.toml");
    fs::write(&config, "[dqn]\nn_step = 3\nenvs = 3\n").unwrap();
    let mut r = request(LearnerKind::Dqn, 4000);
    r.config = Some(config);
    // Stops land on progress reports (every 256 steps): 1280 and 2816 are in the middle of a
    // round of three, with an episode and an n-step window in progress in every environment.
    check_resume(r, &[1100, 2600]);
}

/// `fast-3` with a reward schedule that switches to the sparse phase after three episodes, as a
/// scenario file in `dir`: a short run then outlives its reward phase as well.
fn fast_3_switching_early(dir: &std::path::Path) -> String {
    let text = evasion::scenario::Scenario::load("fast-3")
        .unwrap()
        .to_toml();
    let (rule, episodes) = ("rule = \"adaptive\"", "switch_episodes = 200");
    assert!(text.contains(rule) && text.contains(episodes), "{text}");
    let text = text
        .replace(rule, "rule = \"after-episodes\"")
        .replace(episodes, "switch_episodes = 3");
    let path = dir.join("fast-3-switching-early.toml");
    fs::write(&path, text).unwrap();
    path.display().to_string()
}

/// A run of `agent` with `settings` on [`fast_3_switching_early`], stopped at `stops` after every
/// one of its schedules (exploration, step size, reward phase) has ended, resumes to the bytes
/// of the same run uninterrupted. The rows before the first stop show exploration at its floor
/// `epsilon_end` (to rounding) and the sparse phase, so the stops do fall after the schedules' ends.
fn check_resume_past_every_schedule(
    agent: LearnerKind,
    settings: &str,
    steps: u64,
    stops: &[u64],
    epsilon_end: f64,
) {
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("schedules.toml");
    fs::write(&config, settings).unwrap();
    let mut r = request(agent, steps);
    r.scenario = fast_3_switching_early(tmp.path());
    r.config = Some(config);

    let probe = tmp.path().join("probe");
    run::create_run(&probe, &r.resolve().unwrap()).unwrap();
    run::train(&probe, &mut Silent, &AtomicBool::new(false)).unwrap();
    let rows = fs::read_to_string(probe.join(run::METRICS_FILE)).unwrap();
    let ended = rows.lines().skip(1).any(|row| {
        let cells: Vec<&str> = row.split(',').collect();
        let (env_steps, epsilon, phase) = (cells[1], cells[5], cells[8]);
        env_steps.parse::<u64>().unwrap() < stops[0]
            && (epsilon.parse::<f64>().unwrap() - epsilon_end).abs() < 1e-12
            && phase == "sparse"
    });
    assert!(
        ended,
        "no row before env step {} past the schedules:\n{rows}",
        stops[0]
    );
    check_resume(r, stops);
}

#[test]
fn qtable_resumes_past_every_schedule() {
    // Exploration halves every episode to its floor; eq. 13's step size is constant.
    check_resume_past_every_schedule(
        LearnerKind::Qtable,
        "[qtable]\nepsilon_decay = 0.5\nepsilon_end = 0.02\n",
        20_000,
        &[9100, 15_000],
        0.02,
    );
}

#[test]
fn dqn_resumes_past_every_schedule() {
    check_resume_past_every_schedule(
        LearnerKind::Dqn,
        "[dqn]\nepsilon_decay_steps = 500\nepsilon_end = 0.02\n\
         learning_rate_end = 1e-4\nlearning_rate_decay_steps = 1000\n",
        4000,
        &[2300, 3001],
        0.02,
    );
}

#[test]
fn pqn_resumes_past_every_schedule() {
    // The step size decays to PQN's default end of 0 within 1000 env steps: the state a run
    // stopped after the decay holds (docs/learners.md).
    check_resume_past_every_schedule(
        LearnerKind::Pqn,
        "[pqn]\nenvs = 10\nrollout_steps = 16\nminibatches = 4\ndecision_interval = 3\n\
         epsilon_decay_steps = 1000\nepsilon_end = 0.05\nlearning_rate_decay_steps = 1000\n",
        20_000,
        &[3000, 10_900],
        0.05,
    );
}

#[test]
fn dqn_with_layer_norm_resumes_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("ln.toml");
    fs::write(
        &config,
        "[dqn]\nlayer_norm = true\npolicy_average = 0.01\nn_step = 3\n",
    )
    .unwrap();
    let mut r = request(LearnerKind::Dqn, 4000);
    r.config = Some(config);
    check_resume(r, &[1300, 2900]);
}
