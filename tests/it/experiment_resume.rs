//! Resume through the library for every learner: a run stopped part-way (mid-episode, after
//! updates have started, with a replay buffer / k-means codebook / visit counts in flight) and
//! continued ends with the same metrics and policy bytes as the same run uninterrupted.
//! A run asked for fewer steps, finished or stopped, and extended (`train --resume --steps`) ends
//! with the bytes of the run asked for the longer budget from the start.

use crate::support::cli::metrics_without_wall;
use crate::support::stop_at::StopAt;
use evasion::experiment::progress::Silent;
use evasion::experiment::run::{self, DiscretizerKind, RunOutcome, RunRequest};
use evasion::learn::presets::LearnerKind;
use std::fs;
use std::sync::atomic::AtomicBool;

pub(crate) fn check_resume(request: RunRequest, stops: &[u64]) {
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
        guide: None,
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

/// A run asked for `first` env steps, finished (or, with `stop`, stopped past that step) and
/// extended to the request's budget, then resumed, ends with the files of the run asked for that
/// budget from the start: `config.toml`, metrics (wall time aside), validation checks, policy.
fn check_extend(request: RunRequest, first: u64, stop: Option<u64>) -> run::Extension {
    let tmp = tempfile::tempdir().unwrap();
    let never = AtomicBool::new(false);
    let whole = tmp.path().join("whole");
    run::create_run(&whole, &request.resolve().unwrap()).unwrap();
    run::train(&whole, &mut Silent, &never).unwrap();

    let short = RunRequest {
        steps: first,
        ..request.clone()
    }
    .resolve()
    .unwrap();
    let extended = tmp.path().join("extended");
    match stop {
        Some(at) => crate::support::stop_at::interrupted_at(&extended, &short, at),
        None => {
            run::create_run(&extended, &short).unwrap();
            run::train(&extended, &mut Silent, &never).unwrap();
            assert!(run::is_finished(&extended));
            // The budget's `truncated` rows, which the longer run does not have.
            let rows = metrics_without_wall(&extended);
            assert!(rows.last().unwrap().contains(",truncated,"), "{rows:?}");
            assert!(!metrics_without_wall(&whole).starts_with(&rows));
        }
    }
    let extension = run::extend(&extended, request.steps).unwrap();
    assert_eq!(
        (extension.from, extension.to, extension.was_finished),
        (first, request.steps, stop.is_none())
    );
    match run::train(&extended, &mut Silent, &never).unwrap() {
        RunOutcome::Finished(s) => {
            assert!(!s.already_finished);
            assert_eq!(s.env_steps, request.steps);
        }
        other => panic!("expected the extended run to finish, got {other:?}"),
    }
    let log = fs::read_to_string(extended.join(run::LOG_FILE)).unwrap();
    assert!(
        log.contains(&format!(
            "extended from {first} to {} env steps",
            request.steps
        )),
        "{log}"
    );
    let (a, b) = (
        metrics_without_wall(&whole),
        metrics_without_wall(&extended),
    );
    assert!(a.len() > 3, "too few episodes");
    assert_eq!(a, b);
    // With a note, the check at the old budget stays: the validation checks and the policy
    // may differ (see the test of that case).
    let compared = match extension.note {
        None => &[run::CONFIG_FILE, run::POLICY_FILE, "validation.csv"][..],
        Some(_) => &[run::CONFIG_FILE][..],
    };
    for file in compared {
        let (x, y) = (fs::read(whole.join(file)), fs::read(extended.join(file)));
        assert_eq!(x.ok(), y.ok(), "{file} differs");
    }
    extension
}

#[test]
fn qtable_extended_past_its_budget_gives_the_longer_runs_bytes() {
    // 7001 steps: mid-episode, so the finished run closed an episode as truncated.
    let e = check_extend(request(LearnerKind::Qtable, 12_000), 7001, None);
    assert_eq!(e.note, None);
}

#[test]
fn dqn_extended_past_its_budget_gives_the_longer_runs_bytes() {
    let e = check_extend(request(LearnerKind::Dqn, 4000), 2501, None);
    assert_eq!(e.note, None);
}

#[test]
fn pqn_extended_past_its_budget_gives_the_longer_runs_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("pqn.toml");
    fs::write(
        &config,
        "[pqn]\nenvs = 10\nrollout_steps = 16\nminibatches = 4\ndecision_interval = 3\n",
    )
    .unwrap();
    let mut r = request(LearnerKind::Pqn, 12_000);
    r.config = Some(config);
    // 7003: mid-round (rounds of 10), mid-rollout (160 steps), with an episode in progress in
    // every environment, so ten truncated rows are taken back.
    let e = check_extend(r, 7003, None);
    assert_eq!(e.note, None);
}

#[test]
fn a_run_stopped_part_way_extends_to_the_longer_runs_bytes() {
    // Asked for 3000, stopped mid-episode past 1300 and past 2300, and raised to 4000.
    for stop in [1300, 2300] {
        let e = check_extend(request(LearnerKind::Dqn, 4000), 3000, Some(stop));
        assert_eq!(e.note, None);
    }
}

#[test]
fn a_finished_run_with_selection_extends_past_its_last_check() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("selection.toml");
    fs::write(&config, "[selection]\nevery = 1000\nepisodes = 4\n").unwrap();
    let mut r = request(LearnerKind::Dqn, 4000);
    r.config = Some(config);
    // The check the run made at its budget of 2500 (none was due there) is taken back.
    let e = check_extend(r.clone(), 2500, None);
    assert_eq!(e.note, None);

    // At a budget of 500 it is the run's only check: it goes, and best.bin with it.
    let e = check_extend(r.clone(), 500, None);
    assert_eq!(e.note, None);

    // At 1500 it beat the check at 1000, whose best.bin it replaced: that cannot be taken
    // back, so it stays, and the note says so.
    let e = check_extend(r, 1500, None);
    let note = e.note.expect("a note on the check that stays");
    assert!(
        note.starts_with("the validation check at env step 1500 (made because the run ended there) set a new best and stays a candidate"),
        "{note}"
    );
}

#[test]
fn train_resume_steps_extends_from_the_cli_and_refuses_fewer_steps_in_one_line() {
    use crate::support::cli::{evasion, ok};
    let tmp = tempfile::tempdir().unwrap();
    let train = |dir: &std::path::Path, steps: &str| {
        let args = [
            "train",
            "--scenario",
            "fast-3",
            "--agent",
            "qtable",
            "--seed",
            "5",
        ];
        let rest = [
            "--preset",
            "paper",
            "--quiet",
            "--out",
            dir.to_str().unwrap(),
        ];
        ok(&evasion(
            &[&args[..], &["--steps", steps], &rest[..]].concat(),
        ));
    };
    let dir = tmp.path().join("run");
    train(&dir, "1501");
    let d = dir.to_str().unwrap();
    let config = fs::read(dir.join(run::CONFIG_FILE)).unwrap();

    let out = evasion(&["train", "--resume", d, "--steps", "1000", "--quiet"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr).trim().to_string();
    assert_eq!(err.lines().count(), 1, "not one line: {err}");
    assert!(
        err.starts_with("error: --steps 1000 is below the budget of run")
            && err.contains("(1501 env steps); a run can be extended, not shortened"),
        "{err}"
    );
    assert_eq!(fs::read(dir.join(run::CONFIG_FILE)).unwrap(), config);

    let out = evasion(&["train", "--resume", d, "--steps", "3000", "--quiet"]);
    ok(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("extending the finished run {d} to 3000 env steps")),
        "{err}"
    );
    let fresh = tmp.path().join("fresh");
    train(&fresh, "3000");
    assert_eq!(metrics_without_wall(&dir), metrics_without_wall(&fresh));
    for file in [run::CONFIG_FILE, run::POLICY_FILE] {
        assert_eq!(
            fs::read(dir.join(file)).unwrap(),
            fs::read(fresh.join(file)).unwrap(),
            "{file}"
        );
    }
}
