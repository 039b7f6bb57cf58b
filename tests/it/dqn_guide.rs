//! `evasion train --guide`: a DQN held towards another DQN policy's choices (`learn::dqn::guide`).
//! A guided run changes what is learned, resumes bit for bit (the guide read again on resume),
//! and is refused in one line when the guide is of another learner or game, is named without its
//! settings or settings without it, or is gone or changed when the run goes on.

use crate::experiment_resume::check_resume;
use evasion::experiment::progress::Silent;
use evasion::experiment::run::{self, RunRequest};
use evasion::learn::presets::{LearnerKind, Preset};
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

fn request(scenario: &str, steps: u64, seed: u64) -> RunRequest {
    RunRequest {
        scenario: scenario.into(),
        pursuers: None,
        agent: LearnerKind::Dqn,
        discretizer: None,
        preset: Preset::Paper,
        config: None,
        seed,
        steps,
        init: None,
        guide: None,
        checkpoint_every: 1000,
    }
}

/// A short DQN run's policy on `scenario` from `seed`, the guide of the tests.
fn trained_policy(dir: &Path, scenario: &str, seed: u64) -> PathBuf {
    let run_dir = dir.join(format!("guide-{scenario}-{seed}"));
    run::create_run(&run_dir, &request(scenario, 1500, seed).resolve().unwrap()).unwrap();
    run::train(&run_dir, &mut Silent, &AtomicBool::new(false)).unwrap();
    run_dir.join(run::POLICY_FILE)
}

fn guided(guide: &Path, config: &Path, steps: u64) -> RunRequest {
    RunRequest {
        guide: Some(guide.to_path_buf()),
        config: Some(config.to_path_buf()),
        ..request("fast-3", steps, 5)
    }
}

#[test]
fn a_guided_run_learns_otherwise_and_resumes_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let guide = trained_policy(tmp.path(), "fast-3", 9);
    let config = tmp.path().join("guided.toml");
    fs::write(&config, "[dqn.guide]\nweight = 2.0\nsteps = 3000\n").unwrap();
    // Updates start at 1000 steps; the stops land mid-episode, before and after the weight's end.
    check_resume(guided(&guide, &config, 4000), &[1300, 3100]);

    let r = guided(&guide, &config, 2500).resolve().unwrap();
    assert_eq!(r.run().guide.as_deref(), guide.to_str());
    assert!(r
        .run()
        .guide_digest
        .as_deref()
        .unwrap()
        .starts_with("fnv1a64:"));
    assert!(
        r.run()
            .command
            .ends_with(&format!("--guide {}", guide.display())),
        "{}",
        r.run().command
    );
    let policy = |request: &RunRequest, name: &str| {
        let dir = tmp.path().join(name);
        run::create_run(&dir, &request.resolve().unwrap()).unwrap();
        run::train(&dir, &mut Silent, &AtomicBool::new(false)).unwrap();
        fs::read(dir.join(run::POLICY_FILE)).unwrap()
    };
    let alone = RunRequest {
        config: None,
        ..request("fast-3", 2500, 5)
    };
    assert_ne!(
        policy(&guided(&guide, &config, 2500), "with"),
        policy(&alone, "without")
    );

    // --guide alone takes the settings' defaults, and the run records them.
    let defaults = RunRequest {
        guide: Some(guide.clone()),
        ..request("fast-3", 2500, 5)
    };
    let text = defaults.resolve().unwrap().to_toml();
    assert!(text.contains("[learner.dqn.guide]"), "{text}");
}

#[test]
fn a_guide_is_refused_in_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let guide = trained_policy(tmp.path(), "fast-3", 9);
    let config = tmp.path().join("guided.toml");
    fs::write(&config, "[dqn.guide]\nweight = 2.0\n").unwrap();
    let error = |r: RunRequest| {
        let e = r.resolve().unwrap_err().to_string();
        assert!(!e.contains('\n'), "{e}");
        e
    };

    let qtable = RunRequest {
        agent: LearnerKind::Qtable,
        ..guided(&guide, &config, 2000)
    };
    let e = error(qtable);
    assert!(e.contains("guide") && e.contains("dqn agent"), "{e}");
    let unnamed = RunRequest {
        guide: None,
        ..guided(&guide, &config, 2000)
    };
    let e = error(unnamed);
    assert!(e.contains("dqn.guide") && e.contains("--guide"), "{e}");
    let other_game = RunRequest {
        scenario: "fast-4".into(),
        ..guided(&guide, &config, 2000)
    };
    let e = error(other_game);
    assert!(
        e.contains(guide.to_str().unwrap()) && e.contains("pursuer count"),
        "{e}"
    );
    let missing = tmp.path().join("no-such.bin");
    let e = error(guided(&missing, &config, 2000));
    assert!(e.contains("no-such.bin"), "{e}");

    // Gone or changed when the run goes on: refused, the run's files untouched.
    let copy = tmp.path().join("guide-copy.bin");
    fs::copy(&guide, &copy).unwrap();
    let dir = tmp.path().join("run");
    run::create_run(&dir, &guided(&copy, &config, 2000).resolve().unwrap()).unwrap();
    fs::remove_file(&copy).unwrap();
    let e = run::train(&dir, &mut Silent, &AtomicBool::new(false))
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("guide ") && e.contains("missing"), "{e}");
    let other = trained_policy(tmp.path(), "fast-3", 10);
    fs::copy(&other, &copy).unwrap();
    let e = run::train(&dir, &mut Silent, &AtomicBool::new(false))
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("guide ") && e.contains("changed"), "{e}");
    assert!(!dir.join(run::POLICY_FILE).exists());
}
