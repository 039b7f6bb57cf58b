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
