//! The MCAP writers behind the command line: `eval --record-mcap` (every episode in one file, in
//! index order, the same file for any thread count) and `rollout --mcap` (the same episode as the
//! CSV).

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

fn evasion(cwd: &Path, threads: &str, args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_evasion"))
        .current_dir(cwd)
        .env("RAYON_NUM_THREADS", threads)
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "evasion {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Messages per topic in an MCAP file, from its summary statistics.
fn counts(path: &Path) -> BTreeMap<String, u64> {
    let buf = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&buf).unwrap().expect("a summary");
    let stats = summary.stats.expect("statistics");
    summary
        .channels
        .values()
        .map(|c| (c.topic.clone(), stats.channel_message_counts[&c.id]))
        .collect()
}

#[test]
fn eval_records_every_episode_in_order_and_rollout_matches_its_csv() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The bag's metadata names its file, so both runs write the same name in two folders.
    let args = |file: &'static str| {
        [
            "eval",
            "--policy",
            "flee",
            "--scenario",
            "fast-3",
            "--episodes",
            "5",
            "--record-mcap",
            file,
        ]
    };
    std::fs::create_dir(d.join("one")).unwrap();
    std::fs::create_dir(d.join("two")).unwrap();
    evasion(d, "1", &args("one/eval.mcap"));
    evasion(d, "2", &args("two/eval.mcap"));
    let one = std::fs::read(d.join("one/eval.mcap")).unwrap();
    assert!(
        one == std::fs::read(d.join("two/eval.mcap")).unwrap(),
        "the file depends on the thread count"
    );
    let c = counts(&d.join("one/eval.mcap"));
    // A start and an end message per episode.
    assert_eq!(c["/episode"], 10, "{c:?}");
    // One /reward per step, one /evader/odom per state (the start state included).
    assert_eq!(c["/evader/odom"], c["/reward"] + 5);

    evasion(
        d,
        "1",
        &[
            "rollout",
            "--scenario",
            "fast-3",
            "--seed",
            "4",
            "--out",
            "r.csv",
            "--mcap",
            "r.mcap",
        ],
    );
    let rows = std::fs::read_to_string(d.join("r.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    let c = counts(&d.join("r.mcap"));
    assert_eq!(
        c["/evader/odom"] as usize, rows,
        "one odometry message per CSV row"
    );
    assert_eq!(c["/episode"], 2);
}
