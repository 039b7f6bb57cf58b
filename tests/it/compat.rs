//! Files written by earlier builds still read, and the same command still trains the same run.
//!
//! `tests/data/v0-*-run/` are run folders written by the build before the configuration, episode
//! records and file framing were reorganised (evasion 0.1.0 at a472ac6):
//! `evasion train --scenario slow-3 --agent dqn --seed 5 --steps 3000 --checkpoint-every 1000`
//! and `evasion train --scenario fast-3 --agent qtable --seed 2 --steps 3000 --checkpoint-every 1000`.
//! The Q-table run keeps only its config, metrics and the FNV-1a hash of its 830 kB policy.
//!
//! `tests/data/pqn-section-v1-run/` is a PQN run whose checkpoint holds learner section version 1
//! (written by the build before decisions told a cut-short episode apart, at 0b32335):
//! `evasion train --scenario slow-3 --agent pqn --config tiny.toml --seed 5 --steps 60000
//! --checkpoint-every 999`, interrupted with SIGINT at env step 19980 (mid-rollout, decisions
//! held); `uninterrupted-*` are that build's policy and metrics of the same command run through.

use evasion::agents::policy::PolicyFile;
use evasion::experiment::eval::{evaluate_policy, EvalSettings};
use evasion::experiment::progress::Silent;
use evasion::experiment::run::{self, RunConfig, RunOutcome};
use evasion::learn::train::EpisodeEnd;
use evasion::persist::codec::fnv1a64;
use evasion::scenario::Scenario;
use std::fs;
use std::path::Path;
use std::sync::atomic::AtomicBool;

fn fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// `metrics.csv` without its last column (the wall time, the one that differs between runs).
fn without_wall_time(text: &str) -> String {
    text.lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(head, _)| head))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Trains the fixture's config afresh in a new folder; returns that folder.
fn retrain(config: &RunConfig) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    run::create_run(dir.path(), config).unwrap();
    let outcome = run::train(dir.path(), &mut Silent, &AtomicBool::new(false)).unwrap();
    assert!(matches!(outcome, RunOutcome::Finished(_)), "{outcome:?}");
    dir
}

#[test]
fn an_old_dqn_run_folder_reads_whole_and_retrains_to_the_same_bytes() {
    let old = fixture("v0-dqn-run");
    let copy = tempfile::tempdir().unwrap();
    for f in [
        "config.toml",
        "metrics.csv",
        "checkpoint.bin",
        "policy.bin",
        "log.txt",
    ] {
        fs::copy(old.join(f), copy.path().join(f)).unwrap();
    }
    let config = RunConfig::load(copy.path()).unwrap();
    assert_eq!(config.scenario().name, "slow-3");
    let rows = run::read_metrics(&copy.path().join(run::METRICS_FILE)).unwrap();
    assert_eq!(rows.len(), 25);
    assert_eq!(rows.last().unwrap().env_steps, 3000);
    assert_eq!(rows.last().unwrap().outcome, EpisodeEnd::Truncated);
    assert!(rows[..24].iter().all(|r| r.outcome.is_complete()));
    // The old checkpoint decodes (its reward schedule included) and says the run is complete.
    match run::train(copy.path(), &mut Silent, &AtomicBool::new(false)).unwrap() {
        RunOutcome::Finished(s) => {
            assert!(s.already_finished);
            assert_eq!((s.env_steps, s.episodes), (3000, 25));
        }
        other => panic!("{other:?}"),
    }

    let fresh = retrain(&config);
    assert_eq!(
        fs::read(fresh.path().join(run::POLICY_FILE)).unwrap(),
        fs::read(old.join("policy.bin")).unwrap(),
        "the same command must train the same policy bytes"
    );
    assert_eq!(
        without_wall_time(&fs::read_to_string(fresh.path().join(run::METRICS_FILE)).unwrap()),
        without_wall_time(&fs::read_to_string(old.join("metrics.csv")).unwrap())
    );
}

#[test]
fn an_old_qtable_run_retrains_to_the_same_metrics_and_policy() {
    let old = fixture("v0-qtable-run");
    let text = fs::read_to_string(old.join("config.toml")).unwrap();
    let config = RunConfig::from_toml(&text, "config.toml").unwrap();
    let fresh = retrain(&config);
    let policy = fs::read(fresh.path().join(run::POLICY_FILE)).unwrap();
    let expected = fs::read_to_string(old.join("policy.fnv")).unwrap();
    assert_eq!(format!("{:016x}", fnv1a64(&policy)), expected.trim());
    assert_eq!(
        without_wall_time(&fs::read_to_string(fresh.path().join(run::METRICS_FILE)).unwrap()),
        without_wall_time(&fs::read_to_string(old.join("metrics.csv")).unwrap())
    );
}

#[test]
fn a_pqn_run_interrupted_under_section_version_1_resumes_to_the_uninterrupted_bytes() {
    let old = fixture("pqn-section-v1-run");
    let copy = tempfile::tempdir().unwrap();
    for f in [
        "config.toml",
        "metrics.csv",
        "checkpoint.bin",
        "log.txt",
        "validation.csv",
    ] {
        fs::copy(old.join(f), copy.path().join(f)).unwrap();
    }
    match run::train(copy.path(), &mut Silent, &AtomicBool::new(false)).unwrap() {
        RunOutcome::Finished(s) => {
            assert!(!s.already_finished, "the fixture is a run in progress");
            assert_eq!(s.env_steps, 60000);
        }
        other => panic!("{other:?}"),
    }
    let resumed = fs::read(copy.path().join(run::POLICY_FILE)).unwrap();
    assert_eq!(
        resumed,
        fs::read(old.join("uninterrupted-policy.bin")).unwrap(),
        "the resumed run must end where the old build's uninterrupted run did"
    );
    assert_eq!(
        without_wall_time(&fs::read_to_string(copy.path().join(run::METRICS_FILE)).unwrap()),
        without_wall_time(&fs::read_to_string(old.join("uninterrupted-metrics.csv")).unwrap())
    );
    // This build, run through from nothing, trains the same bytes: no episode is cut short
    // in training, so the decisions' new end flag changes no target.
    let config = RunConfig::load(copy.path()).unwrap();
    let fresh = retrain(&config);
    assert_eq!(
        fs::read(fresh.path().join(run::POLICY_FILE)).unwrap(),
        resumed
    );
}

/// Every shipped policy loads and reproduces the held-out evaluation recorded beside it.
#[test]
fn shipped_policies_load_and_reproduce_their_recorded_evaluation() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("policies");
    let mut checked = 0;
    for entry in fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "bin") {
            continue;
        }
        let sidecar: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(path.with_extension("json")).unwrap())
                .unwrap();
        let recorded = &sidecar["evaluation"];
        let file = PolicyFile::load(&path).unwrap();
        let scenario = Scenario::load(recorded["scenario"].as_str().unwrap()).unwrap();
        let settings = EvalSettings::new(
            recorded["episodes"].as_u64().unwrap(),
            recorded["seed_base"].as_u64().unwrap(),
        );
        let summary =
            evaluate_policy(&file, &path.display().to_string(), &scenario, &settings).unwrap();
        assert_eq!(
            summary.escaped,
            recorded["escaped"].as_u64().unwrap(),
            "{}",
            path.display()
        );
        assert_eq!(summary.captured, recorded["captured"].as_u64().unwrap());
        checked += 1;
    }
    assert!(checked >= 6, "only {checked} shipped policies found");
}
