//! A real, independent client decodes our MCAP files: tests/mcap_read.py (Foxglove's `mcap` and
//! `mcap-ros2-support` from PyPI) decodes every message through the embedded schemas and checks
//! the values against the CSV trajectory of the same episode.
//!
//! Python: `$EVASION_PYTHON` if set, else `.venv/bin/python` in the repository (made by
//! `scripts/py-test-env.sh`), else `python3` on PATH. Without any python3 the test is skipped
//! with a message; a python without the packages fails, saying how to install them.

use evasion::agent::ActMode;
use evasion::episode::play_episode;
use evasion::evaders::baseline;
use evasion::record::{record_episode_mcap, McapRecorder, RecordOptions};
use evasion::rollout::record_episode;
use evasion::scenario::Scenario;
use evasion::seeds::agent_seed;
use evasion::sim::Env;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::process::Command;

fn find_python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("EVASION_PYTHON") {
        let p = PathBuf::from(p);
        assert!(p.exists(), "EVASION_PYTHON={} does not exist", p.display());
        return Some(p);
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let venv = root.join(".venv/bin/python");
    if venv.exists() {
        return Some(venv);
    }
    let ok = Command::new("python3")
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        return None;
    }
    // A fresh checkout: make the pinned environment once, so `cargo test` alone is enough.
    let made = Command::new("bash")
        .arg(root.join("scripts/py-test-env.sh"))
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    assert!(
        made,
        "scripts/py-test-env.sh could not create .venv (python3 -m venv and PyPI access needed)"
    );
    Some(venv)
}

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(agent_seed(seed))
}

fn run_reader(python: &Path, mcap: &Path, csv: &Path, episodes: usize) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/mcap_read.py");
    let out = Command::new(python)
        .arg(&script)
        .arg("--mcap")
        .arg(mcap)
        .arg("--csv")
        .arg(csv)
        .arg("--episodes")
        .arg(episodes.to_string())
        .output()
        .expect("run python");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    assert!(
        out.status.success(),
        "tests/mcap_read.py failed on {}:\n{stdout}\n{stderr}",
        mcap.display()
    );
    assert!(stdout.contains("mcap_read: OK"), "{stdout}");
}

#[test]
fn python_mcap_ros2_decodes_our_files() {
    let Some(python) = find_python() else {
        println!(
            "SKIPPED python_mcap_ros2_decodes_our_files: no python3 (run scripts/py-test-env.sh)"
        );
        return;
    };
    let probe = Command::new(&python)
        .args(["-c", "import mcap, mcap_ros2.reader"])
        .output()
        .expect("run python");
    assert!(
        probe.status.success(),
        "{} cannot import mcap / mcap_ros2 ({}); create the test environment with \
         `scripts/py-test-env.sh` (python3 -m venv .venv && .venv/bin/pip install -r \
         tests/mcap_requirements.txt) or point EVASION_PYTHON at a python that has them",
        python.display(),
        String::from_utf8_lossy(&probe.stderr).trim()
    );
    let dir = tempfile::tempdir().unwrap();

    // One episode, written by the rollout-style helper, against the CSV of the same episode.
    let s = Scenario::load("slow-3").unwrap();
    let mut env = Env::new(&s);
    let mut agent = baseline("flee", &s).unwrap();
    let csv = dir.path().join("flee.csv");
    let mcap = dir.path().join("flee.mcap");
    let a = record_episode(
        &mut env,
        agent.as_mut(),
        7,
        ActMode::Greedy,
        &mut rng(7),
        &csv,
    )
    .unwrap();
    let b = record_episode_mcap(
        &mut env,
        agent.as_mut(),
        7,
        ActMode::Greedy,
        &mut rng(7),
        &mcap,
    )
    .unwrap();
    assert_eq!(a, b);
    run_reader(&python, &mcap, &csv, 1);

    // Three episodes in one file (fast regime, a random evader, footprints on): episode 0 is the
    // CSV's episode.
    let s = Scenario::load("fast-4").unwrap();
    let mut env = Env::new(&s);
    let mut agent = baseline("random", &s).unwrap();
    let csv = dir.path().join("random.csv");
    let mcap = dir.path().join("random.mcap");
    record_episode(
        &mut env,
        agent.as_mut(),
        21,
        ActMode::Greedy,
        &mut rng(21),
        &csv,
    )
    .unwrap();
    let options = RecordOptions {
        body_radius_m: Some(3.0),
        ..RecordOptions::default()
    };
    let mut rec = McapRecorder::create_with(&mcap, &s, "random", options).unwrap();
    for seed in [21, 22, 23] {
        rec.begin_episode(seed).unwrap();
        let summary = play_episode(
            &mut env,
            agent.as_mut(),
            seed,
            ActMode::Greedy,
            &mut rng(seed),
            |w, st| rec.record_step(w, st).unwrap(),
        );
        rec.end_episode(summary.outcome).unwrap();
    }
    rec.finish().unwrap();
    run_reader(&python, &mcap, &csv, 3);
}
