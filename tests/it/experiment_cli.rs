//! The batch CLI end to end, through the real binary: `train` (determinism, kill and resume,
//! Ctrl-C), `eval`, `compare` (parallel runs equal standalone ones, rerun after an interrupt),
//! and bad input (one-line error, non-zero exit, nothing overwritten).

use crate::support::cli::{evasion_in, ok, spawn_in};
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};
use std::time::{Duration, Instant};

/// The command failed with exactly one `error:` line on stderr; returns it.
fn one_line_error(out: &Output) -> String {
    assert!(!out.status.success(), "command should have failed");
    let err = String::from_utf8_lossy(&out.stderr).trim().to_string();
    assert_eq!(err.lines().count(), 1, "not one line: {err}");
    assert!(err.starts_with("error: "), "{err}");
    err
}

/// metrics.csv without its wall-time column, the one column allowed to differ.
fn metrics_without_wall(dir: &Path) -> Vec<String> {
    let lines = crate::support::cli::metrics_without_wall(dir);
    assert!(lines[0]
        .starts_with("episode,env_steps,return,length,outcome,epsilon,td_loss,q_mean,phase"));
    assert!(lines.len() > 2, "too few episodes: {}", lines.len());
    lines
}

fn same_run_results(a: &Path, b: &Path) {
    assert_eq!(metrics_without_wall(a), metrics_without_wall(b));
    assert_eq!(
        fs::read(a.join("policy.bin")).unwrap(),
        fs::read(b.join("policy.bin")).unwrap(),
        "policy bytes differ between {} and {}",
        a.display(),
        b.display()
    );
}

/// Every file under `dir` with its bytes, to check that a refused command changed nothing.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    if dir.is_dir() {
        for e in fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                out.extend(snapshot(&p));
            } else {
                out.insert(p.clone(), fs::read(&p).unwrap());
            }
        }
    }
    out
}

fn wait_for(path: &Path, child: &mut Child) {
    let start = Instant::now();
    while !path.exists() {
        if let Some(status) = child.try_wait().unwrap() {
            panic!(
                "process ended ({status}) before {} appeared",
                path.display()
            );
        }
        assert!(start.elapsed() < Duration::from_secs(60), "timed out");
        std::thread::sleep(Duration::from_millis(1));
    }
}

const SHORT: &[&str] = &[
    "--scenario",
    "slow-3",
    "--agent",
    "qtable",
    "--seed",
    "7",
    "--steps",
    "3000",
];

#[test]
fn train_twice_gives_identical_metrics_and_policy() {
    let tmp = tempfile::tempdir().unwrap();
    let cwd = tmp.path();
    // One run in the default folder, one in an explicit one.
    ok(&evasion_in(
        cwd,
        &[&["train"], SHORT, &["--quiet"]].concat(),
    ));
    let runs: Vec<PathBuf> = fs::read_dir(cwd.join("data/runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(runs.len(), 1);
    let default = &runs[0];
    let name = default.file_name().unwrap().to_string_lossy().to_string();
    assert!(name.starts_with("slow-3__qtable-"), "{name}");
    assert!(name.contains("__7__") && name.ends_with('Z'), "{name}");
    ok(&evasion_in(
        cwd,
        &[
            &["train"],
            SHORT,
            &["--out", "b", "--checkpoint-every", "700"],
        ]
        .concat(),
    ));
    same_run_results(default, &cwd.join("b"));
    for f in ["config.toml", "checkpoint.bin", "log.txt"] {
        assert!(cwd.join("b").join(f).is_file(), "{f} missing");
    }
}

#[test]
fn killed_or_interrupted_runs_resume_to_the_uninterrupted_result() {
    let tmp = tempfile::tempdir().unwrap();
    let cwd = tmp.path();
    let args = |out: &'static str| -> Vec<&'static str> {
        vec![
            "train",
            "--scenario",
            "slow-3",
            "--agent",
            "qtable",
            "--seed",
            "11",
            "--steps",
            "600000",
            "--checkpoint-every",
            "5000",
            "--quiet",
            "--out",
            out,
        ]
    };
    ok(&evasion_in(cwd, &args("whole")));

    // SIGKILL once the first checkpoint exists.
    let mut child = spawn_in(cwd, &args("killed"));
    wait_for(&cwd.join("killed/checkpoint.bin"), &mut child);
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !cwd.join("killed/policy.bin").exists(),
        "the run finished before it was killed; raise --steps"
    );
    let err = one_line_error(&evasion_in(cwd, &args("killed")));
    assert!(err.contains("--resume"), "{err}");
    ok(&evasion_in(
        cwd,
        &["train", "--resume", "killed", "--quiet"],
    ));
    same_run_results(&cwd.join("whole"), &cwd.join("killed"));

    // Ctrl-C: a checkpoint, a non-zero exit, and how to resume.
    let mut child = spawn_in(cwd, &args("stopped"));
    wait_for(&cwd.join("stopped/checkpoint.bin"), &mut child);
    // While it trains, nobody else may.
    let err = one_line_error(&evasion_in(cwd, &["train", "--resume", "stopped"]));
    assert!(err.contains("another process"), "{err}");
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("evasion train --resume stopped"),
        "{stderr}"
    );
    assert!(!cwd.join("stopped/policy.bin").exists());
    ok(&evasion_in(
        cwd,
        &["train", "--resume", "stopped", "--quiet"],
    ));
    same_run_results(&cwd.join("whole"), &cwd.join("stopped"));
    let log = fs::read_to_string(cwd.join("stopped/log.txt")).unwrap();
    assert!(log.contains("interrupted at env step"), "{log}");
    assert!(log.contains("resumed at env step"), "{log}");
    assert!(log.contains("finished: 600000 env steps"), "{log}");

    // Resuming a finished run changes nothing.
    let before = snapshot(&cwd.join("stopped"));
    ok(&evasion_in(
        cwd,
        &["train", "--resume", "stopped", "--quiet"],
    ));
    assert_eq!(before, snapshot(&cwd.join("stopped")));
}

#[test]
fn eval_reports_json_and_records_episodes() {
    let tmp = tempfile::tempdir().unwrap();
    let cwd = tmp.path();
    ok(&evasion_in(
        cwd,
        &[&["train"], SHORT, &["--out", "run", "--quiet"]].concat(),
    ));
    let json = ok(&evasion_in(
        cwd,
        &[
            "eval",
            "--policy",
            "run/policy.bin",
            "--scenario",
            "slow-3",
            "--episodes",
            "6",
            "--json",
            "--record",
            "rec",
        ],
    ));
    let v: serde_json::Value = serde_json::from_str(json.trim()).unwrap();
    for key in [
        "episodes",
        "success_rate",
        "wilson_low",
        "wilson_high",
        "mean_survival_s",
        "mean_closest_m",
    ] {
        assert!(v.get(key).is_some_and(|x| x.is_number()), "{key} in {v}");
    }
    assert_eq!(v["episodes"], 6);
    let (lo, p, hi) = (
        v["wilson_low"].as_f64().unwrap(),
        v["success_rate"].as_f64().unwrap(),
        v["wilson_high"].as_f64().unwrap(),
    );
    assert!(lo <= p && p <= hi && hi > 0.0);
    for i in 0..6 {
        assert!(cwd.join(format!("rec/episode_{i}.csv")).is_file());
        assert!(cwd.join(format!("rec/episode_{i}.meta.json")).is_file());
    }
    // The same evaluation without recording gives the same numbers.
    let again = ok(&evasion_in(
        cwd,
        &[
            "eval",
            "--policy",
            "run/policy.bin",
            "--scenario",
            "slow-3",
            "--episodes",
            "6",
            "--json",
        ],
    ));
    assert_eq!(json, again);
    let text = ok(&evasion_in(
        cwd,
        &[
            "eval",
            "--policy",
            "flee",
            "--scenario",
            "fast-3",
            "--episodes",
            "4",
        ],
    ));
    assert!(
        text.contains("success rate") && text.contains("Wilson"),
        "{text}"
    );
}

#[test]
fn compare_in_parallel_matches_standalone_runs_and_resumes_after_an_interrupt() {
    let tmp = tempfile::tempdir().unwrap();
    let cwd = tmp.path();
    let compare: Vec<&str> = vec![
        "compare",
        "--scenarios",
        "slow-3",
        "--agents",
        "qtable",
        "flee",
        "--pursuers",
        "3",
        "4",
        "--seeds",
        "2",
        "--steps",
        "60000",
        "--jobs",
        "2",
        "--eval-episodes",
        "8",
        "--checkpoint-every",
        "3000",
        "--quiet",
        "--out",
        "cmp",
    ];
    // Interrupt it once a run has checkpointed, then rerun the same command.
    let mut child = spawn_in(cwd, &compare);
    wait_for(
        &cwd.join("cmp/runs/slow-3__qtable-grid__0/checkpoint.bin"),
        &mut child,
    );
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("rerun the same command"), "{stderr}");
    assert!(!cwd.join("cmp/report.md").exists());
    let table = ok(&evasion_in(cwd, &compare));
    let resumed = fs::read_dir(cwd.join("cmp/runs"))
        .unwrap()
        .filter_map(|e| fs::read_to_string(e.unwrap().path().join("log.txt")).ok())
        .filter(|log| log.contains("resumed at env step"))
        .count();
    assert!(resumed >= 1, "no run was resumed");
    assert!(
        table.contains("| slow-3 | 3 | qtable-grid | 2 |"),
        "{table}"
    );
    assert!(table.contains("| slow-3@n4 | 4 | flee | 1 |"), "{table}");

    for (scenario, extra, seed) in [("slow-3", "3", "0"), ("slow-3@n4", "4", "1")] {
        let out = format!("alone_{seed}");
        ok(&evasion_in(
            cwd,
            &[
                "train",
                "--scenario",
                "slow-3",
                "--pursuers",
                extra,
                "--agent",
                "qtable",
                "--seed",
                seed,
                "--steps",
                "60000",
                "--quiet",
                "--out",
                &out,
            ],
        ));
        same_run_results(
            &cwd.join(format!("cmp/runs/{scenario}__qtable-grid__{seed}")),
            &cwd.join(&out),
        );
    }

    let results = fs::read_to_string(cwd.join("cmp/results.csv")).unwrap();
    assert_eq!(results.lines().count(), 1 + 2 * 2 + 2, "{results}");
    let report = fs::read_to_string(cwd.join("cmp/report.md")).unwrap();
    assert!(report.contains("10000 replicates"), "{report}");
    for f in [
        "plots/learning_slow-3.svg",
        "plots/learning_slow-3.png",
        "plots/learning_slow-3_n4.png",
        "plots/success_vs_pursuers_slow.svg",
        "plots/success_vs_pursuers_slow.png",
    ] {
        assert!(cwd.join("cmp").join(f).is_file(), "{f} missing");
    }

    // A finished grid reruns without training; a different grid in the same folder is refused.
    let before = snapshot(&cwd.join("cmp/runs"));
    ok(&evasion_in(cwd, &compare));
    assert_eq!(before, snapshot(&cwd.join("cmp/runs")));
    let mut other = compare.clone();
    let at = other.iter().position(|a| *a == "60000").unwrap();
    other[at] = "50000";
    let err = one_line_error(&evasion_in(cwd, &other));
    assert!(err.contains("different"), "{err}");
    assert_eq!(before, snapshot(&cwd.join("cmp/runs")));
}

#[test]
fn bad_input_gets_a_one_line_error_and_overwrites_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let cwd = tmp.path();
    ok(&evasion_in(
        cwd,
        &[&["train"], SHORT, &["--out", "run", "--quiet"]].concat(),
    ));
    let run_files = snapshot(&cwd.join("run"));

    // Unknown config key, and an impossible value.
    fs::write(cwd.join("typo.toml"), "[qtable]\nlearnin_rate = 0.1\n").unwrap();
    let err = one_line_error(&evasion_in(
        cwd,
        &[
            &["train"],
            SHORT,
            &["--config", "typo.toml", "--out", "new"],
        ]
        .concat(),
    ));
    assert!(err.contains("learnin_rate"), "{err}");
    fs::write(cwd.join("neg.toml"), "[qtable]\nlearning_rate = -1.0\n").unwrap();
    let err = one_line_error(&evasion_in(
        cwd,
        &[&["train"], SHORT, &["--config", "neg.toml", "--out", "new"]].concat(),
    ));
    assert!(err.contains("learning_rate"), "{err}");
    let err = one_line_error(&evasion_in(
        cwd,
        &[
            "train",
            "--scenario",
            "slow-3",
            "--agent",
            "qtable",
            "--seed",
            "1",
            "--steps",
            "0",
            "--out",
            "new",
        ],
    ));
    assert!(err.contains("--steps"), "{err}");
    let err = one_line_error(&evasion_in(
        cwd,
        &[&["train"], SHORT, &["--pursuers", "0", "--out", "new"]].concat(),
    ));
    assert!(err.contains("pursuers"), "{err}");
    assert!(!cwd.join("new").exists());

    // Missing and mismatched policies.
    let err = one_line_error(&evasion_in(
        cwd,
        &[
            "eval",
            "--policy",
            "nowhere.bin",
            "--scenario",
            "slow-3",
            "--episodes",
            "2",
        ],
    ));
    assert!(err.contains("nowhere.bin"), "{err}");
    let err = one_line_error(&evasion_in(
        cwd,
        &[
            "eval",
            "--policy",
            "run/policy.bin",
            "--scenario",
            "slow-3",
            "--pursuers",
            "4",
            "--episodes",
            "2",
        ],
    ));
    assert!(
        err.contains("pursuer count is 3 in the policy but 4 here"),
        "{err}"
    );

    // --resume on folders that are not runs.
    fs::create_dir(cwd.join("empty")).unwrap();
    let err = one_line_error(&evasion_in(cwd, &["train", "--resume", "empty"]));
    assert!(err.contains("not a run folder"), "{err}");
    let err = one_line_error(&evasion_in(cwd, &["train", "--resume", "missing"]));
    assert_eq!(err, "error: run folder missing does not exist");
    assert!(snapshot(&cwd.join("empty")).is_empty() && !cwd.join("missing").exists());

    // --out onto a run: the same run points to --resume, a different one is refused.
    let err = one_line_error(&evasion_in(
        cwd,
        &[&["train"], SHORT, &["--out", "run"]].concat(),
    ));
    assert!(err.contains("evasion train --resume run"), "{err}");
    let err = one_line_error(&evasion_in(
        cwd,
        &[
            "train",
            "--scenario",
            "slow-3",
            "--agent",
            "qtable",
            "--seed",
            "8",
            "--steps",
            "3000",
            "--out",
            "run",
        ],
    ));
    assert!(
        err.contains("different run") && err.contains("seed 7 vs 8"),
        "{err}"
    );
    fs::write(cwd.join("notes.txt"), "keep me").unwrap();
    fs::create_dir(cwd.join("busy")).unwrap();
    fs::write(cwd.join("busy/notes.txt"), "keep me").unwrap();
    let err = one_line_error(&evasion_in(
        cwd,
        &[&["train"], SHORT, &["--out", "busy"]].concat(),
    ));
    assert!(err.contains("not empty"), "{err}");
    assert_eq!(fs::read(cwd.join("busy/notes.txt")).unwrap(), b"keep me");

    // A recording folder that already holds files.
    let err = one_line_error(&evasion_in(
        cwd,
        &[
            "eval",
            "--policy",
            "flee",
            "--scenario",
            "slow-3",
            "--episodes",
            "2",
            "--record",
            "busy",
        ],
    ));
    assert!(err.contains("not empty"), "{err}");

    // An unknown compare agent.
    let err = one_line_error(&evasion_in(
        cwd,
        &[
            "compare",
            "--scenarios",
            "slow-3",
            "--agents",
            "qtable-hex",
            "--steps",
            "10",
            "--out",
            "c",
        ],
    ));
    assert!(err.contains("qtable-hex"), "{err}");
    assert!(!cwd.join("c").exists());

    assert_eq!(run_files, snapshot(&cwd.join("run")));
}

#[test]
fn compare_dqn_runs_match_standalone_dqn_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let cwd = tmp.path();
    ok(&evasion_in(
        cwd,
        &[
            "compare",
            "--scenarios",
            "fast-3",
            "--agents",
            "dqn",
            "qtable",
            "--seeds",
            "2",
            "--steps",
            "3000",
            "--jobs",
            "2",
            "--eval-episodes",
            "4",
            "--quiet",
            "--out",
            "cmp",
        ],
    ));
    ok(&evasion_in(
        cwd,
        &[
            "train",
            "--scenario",
            "fast-3",
            "--agent",
            "dqn",
            "--seed",
            "1",
            "--steps",
            "3000",
            "--quiet",
            "--out",
            "alone",
        ],
    ));
    same_run_results(&cwd.join("cmp/runs/fast-3__dqn__1"), &cwd.join("alone"));
}

/// `train --init`: a curriculum step from a 3-pursuer PQN policy to 4 pursuers trains, records
/// the start in its config and provenance, reruns to the same bytes, and a file that cannot be
/// a start is refused in one line before any run folder exists.
#[test]
fn a_run_starts_from_a_smaller_games_policy() {
    let tmp = tempfile::tempdir().unwrap();
    let cwd = tmp.path();
    fs::write(
        cwd.join("small.toml"),
        "[pqn]\nenvs = 4\nrollout_steps = 8\nminibatches = 2\nhidden = [16, 16]\n",
    )
    .unwrap();
    let pqn = |pursuers: &str, seed: &str, extra: &[&str]| {
        let args = [
            &[
                "train",
                "--scenario",
                "slow-3",
                "--pursuers",
                pursuers,
                "--agent",
                "pqn",
                "--seed",
                seed,
                "--steps",
                "2000",
                "--config",
                "small.toml",
                "--quiet",
            ][..],
            extra,
        ]
        .concat();
        evasion_in(cwd, &args)
    };
    ok(&pqn("3", "1", &["--out", "three"]));
    let init = ["--init", "three/policy.bin"];
    ok(&pqn("4", "2", &[&init[..], &["--out", "four"]].concat()));
    ok(&pqn("4", "2", &[&init[..], &["--out", "again"]].concat()));
    same_run_results(&cwd.join("four"), &cwd.join("again"));
    let config = fs::read_to_string(cwd.join("four/config.toml")).unwrap();
    assert!(config.contains("init = \"three/policy.bin\""), "{config}");
    let policy = evasion::agents::policy::PolicyFile::load(&cwd.join("four/policy.bin")).unwrap();
    assert!(
        policy
            .provenance
            .command
            .ends_with("--init three/policy.bin"),
        "{}",
        policy.provenance.command
    );
    assert_eq!(policy.facts.pursuers, 4);
    // The start changes the run: the same seed from random weights learns something else.
    ok(&pqn("4", "2", &["--out", "cold"]));
    assert_ne!(
        fs::read(cwd.join("four/policy.bin")).unwrap(),
        fs::read(cwd.join("cold/policy.bin")).unwrap()
    );

    // Fewer pursuers, another learner, a missing file: refused, nothing written.
    let err = one_line_error(&pqn(
        "3",
        "1",
        &["--init", "four/policy.bin", "--out", "no"],
    ));
    assert!(
        err.contains("four/policy.bin") && err.contains("4 pursuers"),
        "{err}"
    );
    let err = one_line_error(&evasion_in(
        cwd,
        &[
            &["train"],
            SHORT,
            &["--init", "three/policy.bin", "--out", "no"],
        ]
        .concat(),
    ));
    assert!(
        err.contains("three/policy.bin") && err.contains("`pqn`"),
        "{err}"
    );
    let err = one_line_error(&pqn("4", "1", &["--init", "absent.bin", "--out", "no"]));
    assert!(err.contains("absent.bin"), "{err}");
    assert!(!cwd.join("no").exists());

    // A run created but not yet started starts from the bytes it was created with: a start
    // replaced or moved since is refused in one line naming it, nothing written.
    use evasion::experiment::run::init_digest;
    let original = fs::read(cwd.join("three/policy.bin")).unwrap();
    let recorded = init_digest(&original);
    assert!(
        config.contains(&format!("init_digest = \"{recorded}\"")),
        "{config}"
    );
    let created = |name: &str, text: &str| {
        fs::create_dir(cwd.join(name)).unwrap();
        fs::write(cwd.join(name).join("config.toml"), text).unwrap();
    };
    created("later", &config);
    let replaced = fs::read(cwd.join("cold/policy.bin")).unwrap();
    fs::write(cwd.join("three/policy.bin"), &replaced).unwrap();
    let resume_later = || evasion_in(cwd, &["train", "--resume", "later", "--quiet"]);
    assert_eq!(
        one_line_error(&resume_later()),
        format!(
            "error: warm start three/policy.bin changed since the run was created (its digest is {}, the run recorded {recorded}); put the original back or start a new run",
            init_digest(&replaced)
        )
    );
    fs::remove_file(cwd.join("three/policy.bin")).unwrap();
    assert_eq!(
        one_line_error(&resume_later()),
        "error: warm start three/policy.bin is missing since the run was created; put it back or start a new run"
    );
    assert!(!cwd.join("later/metrics.csv").exists());
    fs::write(cwd.join("three/policy.bin"), &original).unwrap();
    ok(&resume_later());
    same_run_results(&cwd.join("four"), &cwd.join("later"));
    // A folder of a build that recorded no digest still starts, from the file as it is.
    let undigested: String = config
        .lines()
        .filter(|l| !l.starts_with("init_digest"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(undigested, config);
    created("older", &undigested);
    ok(&evasion_in(cwd, &["train", "--resume", "older", "--quiet"]));
    same_run_results(&cwd.join("four"), &cwd.join("older"));
    assert_eq!(
        fs::read_to_string(cwd.join("older/config.toml")).unwrap(),
        undigested
    );
}
