//! What a researcher meets in a first hour: a policy plays the scenario it learned and
//! refuses another unless asked, shipped policies resolve by name from any directory, `info`
//! says what a file holds, and natural mistakes get errors that say what to do.

use crate::support::cli::{evasion_in, ok};
use std::fs;
use std::path::Path;
use std::process::Output;

/// The single line of a failed command's stderr.
fn one_line_error(out: &Output) -> String {
    assert!(!out.status.success(), "command should have failed");
    let err = String::from_utf8_lossy(&out.stderr).trim().to_string();
    assert_eq!(err.lines().count(), 1, "not one line: {err}");
    assert!(err.starts_with("error: "), "{err}");
    err
}

fn shipped(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("policies")
        .join(name)
        .display()
        .to_string()
}

#[test]
fn a_policy_for_another_scenario_is_refused_unless_asked() {
    let tmp = tempfile::tempdir().unwrap();
    let fast = shipped("fast-3-dqn.bin");
    let args = [
        "eval",
        "--policy",
        &fast,
        "--scenario",
        "slow-3",
        "--episodes",
        "2",
    ];
    let err = one_line_error(&evasion_in(tmp.path(), &args));
    assert_eq!(
        err,
        format!(
            "error: policy {fast} learned scenario `fast-3`, not `slow-3` (regime fast vs slow); \
             --any-scenario plays it there anyway"
        )
    );
    let anyway = ok(&evasion_in(
        tmp.path(),
        &[&args[..], &["--any-scenario"]].concat(),
    ));
    assert!(
        anyway.starts_with("dqn on slow-3: 2 held-out episodes"),
        "{anyway}"
    );
    // The robot world is another scenario too: the transfer study asks for it.
    let err = one_line_error(&evasion_in(
        tmp.path(),
        &[
            "eval",
            "--policy",
            &shipped("slow-3-dqn.bin"),
            "--scenario",
            "robot-slow-3",
        ],
    ));
    assert!(err.contains("(dynamics point-mass vs diff-drive)"), "{err}");
    let study =
        fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/study/transfer.sh"))
            .unwrap();
    assert!(
        study.contains("--any-scenario"),
        "the transfer study plays policies on robots"
    );
}

#[test]
fn a_shipped_policy_plays_by_name_on_its_own_scenario_from_an_empty_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let out = ok(&evasion_in(
        tmp.path(),
        &[
            "eval",
            "--policy",
            "slow-3-dqn",
            "--episodes",
            "20",
            "--json",
        ],
    ));
    let summary: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(summary["scenario"], "slow-3");
    assert_eq!(summary["agent"], "dqn");
    assert_eq!(summary["episodes"], 20);
    // The same numbers as the file played by its path on the scenario named.
    let by_path = ok(&evasion_in(
        tmp.path(),
        &[
            "eval",
            "--policy",
            &shipped("slow-3-dqn.bin"),
            "--scenario",
            "slow-3",
            "--episodes",
            "20",
            "--json",
        ],
    ));
    assert_eq!(out, by_path);
    assert_eq!(
        fs::read_dir(tmp.path()).unwrap().count(),
        0,
        "eval wrote nothing"
    );
}

#[test]
fn the_policies_folder_can_be_named_by_the_environment() {
    let tmp = tempfile::tempdir().unwrap();
    let mine = tmp.path().join("mine");
    fs::create_dir(&mine).unwrap();
    fs::copy(shipped("fast-3-pqn.bin"), mine.join("my-fast.bin")).unwrap();
    let out = std::process::Command::new(crate::support::cli::BIN)
        .current_dir(tmp.path())
        .env("EVASION_POLICIES", &mine)
        .args(["eval", "--policy", "my-fast", "--episodes", "2"])
        .output()
        .unwrap();
    assert!(ok(&out).starts_with("pqn on fast-3: 2 held-out episodes"));
}

#[test]
fn mistaken_policy_arguments_say_what_they_are_and_what_reads_them() {
    let tmp = tempfile::tempdir().unwrap();
    let cwd = tmp.path();
    let err = one_line_error(&evasion_in(cwd, &["eval", "--policy", "flees"]));
    assert!(
        err.starts_with("error: `flees` is neither a policy file, a run folder, a baseline (random, straight, flee, planner) nor a shipped policy (fast-3-distilled,"),
        "{err}"
    );
    // A run folder stands for its policy.bin.
    let run = cwd.join("run");
    let train = [
        "train",
        "--scenario",
        "slow-3",
        "--agent",
        "qtable",
        "--seed",
        "1",
        "--steps",
        "2000",
        "--checkpoint-every",
        "500",
        "--out",
        "run",
        "--quiet",
    ];
    assert!(evasion_in(cwd, &train).status.success());
    let by_folder = ok(&evasion_in(
        cwd,
        &["eval", "--policy", "run", "--episodes", "2"],
    ));
    let by_file = ok(&evasion_in(
        cwd,
        &["eval", "--policy", "run/policy.bin", "--episodes", "2"],
    ));
    assert_eq!(by_folder, by_file);
    // Its checkpoint is not a policy: the error names the command that reads it.
    assert!(run.join("checkpoint.bin").is_file());
    let err = one_line_error(&evasion_in(
        cwd,
        &["eval", "--policy", "run/checkpoint.bin"],
    ));
    assert_eq!(
        err,
        "error: run/checkpoint.bin is a training checkpoint, not a policy: `evasion train --resume run` reads it, and writes the run's policy as run/policy.bin"
    );
    // A run folder without its policy yet.
    fs::remove_file(run.join("policy.bin")).unwrap();
    let err = one_line_error(&evasion_in(cwd, &["eval", "--policy", "run"]));
    assert!(
        err.contains("run is a run folder without a policy.bin yet"),
        "{err}"
    );
}

#[test]
fn info_says_what_a_policy_a_run_folder_and_a_checkpoint_hold() {
    let tmp = tempfile::tempdir().unwrap();
    let cwd = tmp.path();
    let pqn = ok(&evasion_in(cwd, &["info", "slow-3-pqn"]));
    let lines: Vec<&str> = pqn.lines().collect();
    assert_eq!(
        lines[0],
        format!(
            "{}: a pqn policy (policy format 1)",
            shipped("slow-3-pqn.bin")
        )
    );
    assert_eq!(
        lines[1],
        "  scenario     slow-3 (slow regime, 3 voronoi pursuers, point-mass)"
    );
    assert_eq!(
        lines[3],
        "  network      MLP, hidden layers 256-256, LayerNorm"
    );
    assert_eq!(
        lines[4],
        "  trained      30000000 env steps from seed 1 (evasion 0.1.0)"
    );
    assert!(pqn.contains("    decision_interval = 4\n"), "{pqn}");
    // The evaluation its sidecar records, the README's number.
    assert!(
        pqn.contains("  evaluation   success 0.900 [0.880, 0.917] on 1000 held-out episodes of slow-3 (seed base 2000000)"),
        "{pqn}"
    );
    // The DQN's network names what its settings add: LayerNorm and a quantile head.
    let dqn = ok(&evasion_in(cwd, &["info", "slow-3-dqn"]));
    assert_eq!(
        dqn.lines().nth(3),
        Some("  network      MLP, hidden layers 256-256, LayerNorm, 32 quantiles an action"),
        "{dqn}"
    );

    let train = [
        "train",
        "--scenario",
        "fast-3",
        "--agent",
        "qtable",
        "--seed",
        "2",
        "--steps",
        "1500",
        "--checkpoint-every",
        "500",
        "--out",
        "run",
        "--quiet",
    ];
    assert!(evasion_in(cwd, &train).status.success());
    let run = ok(&evasion_in(cwd, &["info", "run"]));
    assert!(
        run.starts_with(
            "run: a run folder of qtable-grid on fast-3 from seed 2 for 1500 env steps\n"
        ),
        "{run}"
    );
    assert!(
        run.contains("  state        finished; its policy is run/policy.bin\n"),
        "{run}"
    );
    assert!(
        run.contains("    trained      1500 env steps from seed 2"),
        "{run}"
    );
    let checkpoint = ok(&evasion_in(cwd, &["info", "run/checkpoint.bin"]));
    assert!(
        checkpoint.starts_with("run/checkpoint.bin: a training checkpoint at env step 1500 (")
            && checkpoint.contains("  read by      `evasion train --resume run`\n"),
        "{checkpoint}"
    );
    let err = one_line_error(&evasion_in(cwd, &["info", "run/metrics.csv"]));
    assert_eq!(
        err,
        "error: run/metrics.csv is neither a policy file, a checkpoint nor a run folder"
    );
}

#[test]
fn rollout_plays_a_trained_evader_by_name_or_path() {
    let tmp = tempfile::tempdir().unwrap();
    let cwd = tmp.path();
    let line = ok(&evasion_in(
        cwd,
        &[
            "rollout",
            "--evader",
            "fast-3-pqn",
            "--seed",
            "5",
            "--out",
            "r.csv",
        ],
    ));
    assert!(line.starts_with("fast-3: "), "{line}");
    let meta: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(cwd.join("r.meta.json")).unwrap()).unwrap();
    assert_eq!(meta["seed"], 5, "{meta}");
    let path = shipped("fast-3-pqn.bin");
    ok(&evasion_in(
        cwd,
        &[
            "rollout",
            "--evader",
            &path,
            "--scenario",
            "fast-3",
            "--seed",
            "5",
            "--out",
            "p.csv",
        ],
    ));
    let rows = fs::read(cwd.join("r.csv")).unwrap();
    assert!(rows.len() > 1000);
    assert_eq!(rows, fs::read(cwd.join("p.csv")).unwrap());
    let err = one_line_error(&evasion_in(
        cwd,
        &[
            "rollout",
            "--evader",
            "fast-3-pqn",
            "--scenario",
            "slow-3",
            "--out",
            "s.csv",
        ],
    ));
    assert!(
        err.contains("--any-scenario plays it there anyway"),
        "{err}"
    );
    assert!(!cwd.join("s.csv").exists());
}

/// `evasion plot DIR` draws a run's own curves: validation with its interval and the training
/// episodes' rolling success, against env steps and against wall time, as SVG and PNG; a folder
/// that is not a run is refused in one line.
#[test]
fn a_run_plots_its_own_learning_curves() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("select.toml");
    fs::write(&config, "[selection]\nevery = 5000\nepisodes = 10\n").unwrap();
    let run = tmp.path().join("run");
    ok(&evasion_in(
        tmp.path(),
        &[
            "train",
            "--scenario",
            "slow-3",
            "--agent",
            "qtable",
            "--seed",
            "1",
            "--steps",
            "20000",
            "--config",
            config.to_str().unwrap(),
            "--out",
            run.to_str().unwrap(),
            "--quiet",
        ],
    ));
    let out = ok(&evasion_in(tmp.path(), &["plot", run.to_str().unwrap()]));
    assert_eq!(out.lines().count(), 4, "{out}");
    for (suffix, axis) in [("steps", "env steps"), ("wall", "training wall time (s)")] {
        let svg = fs::read_to_string(run.join(format!("curves-{suffix}.svg"))).unwrap();
        assert!(svg.contains("<svg"), "{suffix}");
        assert!(svg.contains(axis), "{suffix}: no axis title {axis}");
        assert!(
            svg.contains("validation (10 episodes, 95% interval)"),
            "{suffix}"
        );
        assert!(svg.contains("training episodes (last 100)"), "{suffix}");
        let png = fs::read(run.join(format!("curves-{suffix}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{suffix}");
    }
    let err = one_line_error(&evasion_in(
        tmp.path(),
        &["plot", tmp.path().to_str().unwrap()],
    ));
    assert!(
        err.contains("config.toml") || err.contains("not a run"),
        "{err}"
    );
}

/// `evasion draw` turns recorded episodes into pictures: a folder from `eval --record` gives each
/// episode its SVG and PNG beside its CSV, one CSV with `--gif` an animation a GIF decoder reads
/// (every k-th state and the last, at most 150 frames), and a CSV without its sidecar is refused
/// in one line.
#[test]
fn recorded_episodes_are_drawn_as_pictures_and_animations() {
    let tmp = tempfile::tempdir().unwrap();
    let cwd = tmp.path();
    ok(&evasion_in(
        cwd,
        &[
            "eval",
            "--policy",
            "flee",
            "--scenario",
            "fast-3",
            "--episodes",
            "2",
            "--record",
            "rec",
        ],
    ));
    let out = ok(&evasion_in(cwd, &["draw", "rec"]));
    assert_eq!(out.lines().count(), 2, "{out}");
    for i in 0..2 {
        let meta: serde_json::Value = serde_json::from_str(
            &fs::read_to_string(cwd.join(format!("rec/episode_{i}.meta.json"))).unwrap(),
        )
        .unwrap();
        let svg = fs::read_to_string(cwd.join(format!("rec/episode_{i}.svg"))).unwrap();
        let title = format!(
            "flee on fast-3, seed {}: {}",
            meta["seed"],
            meta["outcome"].as_str().unwrap()
        );
        assert!(svg.contains(&title), "episode {i}: no title {title}");
        assert!(svg.contains("pursuer 3") && !svg.contains("pursuer 4"));
        let png = fs::read(cwd.join(format!("rec/episode_{i}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    }
    ok(&evasion_in(
        cwd,
        &["draw", "rec/episode_1.csv", "--out", "pics/one", "--gif"],
    ));
    let states = fs::read_to_string(cwd.join("rec/episode_1.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let file = fs::File::open(cwd.join("pics/one.gif")).unwrap();
    let mut decoder = options.read_info(file).unwrap();
    let mut frames = 0;
    while decoder.read_next_frame().unwrap().is_some() {
        frames += 1;
    }
    // At most 150 frames: every k-th state, and the last.
    let stride = states.div_ceil(150);
    assert_eq!(
        frames,
        states.div_ceil(stride) + usize::from(!(states - 1).is_multiple_of(stride))
    );
    assert!(cwd.join("pics/one.svg").is_file() && cwd.join("pics/one.png").is_file());

    fs::copy(cwd.join("rec/episode_0.csv"), cwd.join("bare.csv")).unwrap();
    let err = one_line_error(&evasion_in(cwd, &["draw", "bare.csv"]));
    assert!(err.contains("bare.meta.json: missing"), "{err}");
    let err = one_line_error(&evasion_in(cwd, &["draw", "rec", "--out", "x"]));
    assert!(err.contains("is a folder"), "{err}");
}

/// `calibrate --evaders` plays only the named baselines (the planner's seconds an episode are
/// left out unless asked for), and a scenario's verdict is printed only when its rule's two
/// evaders were played.
#[test]
fn calibrate_plays_the_evaders_it_is_given() {
    let tmp = tempfile::tempdir().unwrap();
    let cwd = tmp.path();
    let out = ok(&evasion_in(
        cwd,
        &[
            "calibrate",
            "--scenarios",
            "slow-3",
            "--evaders",
            "random",
            "flee",
            "--episodes",
            "20",
        ],
    ));
    let rows: Vec<&str> = out
        .lines()
        .filter(|l| l.starts_with("| slow-3 |"))
        .collect();
    assert_eq!(rows.len(), 2, "{out}");
    assert!(rows[0].starts_with("| slow-3 | random | 20 |"), "{out}");
    assert!(rows[1].starts_with("| slow-3 | flee | 20 |"), "{out}");
    assert!(out.contains("slow-3: calibration rule met"), "{out}");
    let out = ok(&evasion_in(
        cwd,
        &[
            "calibrate",
            "--scenarios",
            "slow-3",
            "--evaders",
            "straight",
            "--episodes",
            "5",
        ],
    ));
    assert_eq!(
        out.lines().filter(|l| l.starts_with("| slow-3 |")).count(),
        1
    );
    assert!(!out.contains("calibration rule"), "{out}");
}

/// A policy that learned with the elapsed time and the start margins observed plays the built-in
/// scenario of its game with them, by name and with `--scenario`: the same episodes, the same
/// outcomes, as on the scenario file it learned on. The sensors travel with the policy; the
/// game (here the pursuer count) is still checked.
#[test]
fn a_policy_brings_the_observation_it_learned_with_to_its_built_in_scenario() {
    let tmp = tempfile::tempdir().unwrap();
    let cwd = tmp.path();
    let own = fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("data/scenarios/slow-3.toml"),
    )
    .unwrap();
    assert!(own.contains("\ntime_aware = false\n"));
    let timed = own.replace(
        "\ntime_aware = false\n",
        "\ntime_aware = true\nstart_margin = true\n",
    );
    fs::write(cwd.join("timed.toml"), timed).unwrap();
    ok(&evasion_in(
        cwd,
        &[
            "train",
            "--scenario",
            "timed.toml",
            "--agent",
            "dqn",
            "--seed",
            "1",
            "--steps",
            "600",
            "--out",
            "run",
            "--quiet",
        ],
    ));
    let info = ok(&evasion_in(cwd, &["info", "run/policy.bin"]));
    assert!(info.contains("time-aware, start margins"), "{info}");
    let eval = |scenario: Option<&str>| {
        let mut args = vec![
            "eval",
            "--policy",
            "run/policy.bin",
            "--episodes",
            "4",
            "--json",
        ];
        if let Some(s) = scenario {
            args.extend(["--scenario", s]);
        }
        let out: serde_json::Value = serde_json::from_str(&ok(&evasion_in(cwd, &args))).unwrap();
        out
    };
    let learned = eval(Some("timed.toml"));
    assert_eq!(learned["episodes"], 4, "{learned}");
    assert_eq!(eval(Some("slow-3")), learned);
    assert_eq!(eval(None), learned);
    let err = one_line_error(&evasion_in(
        cwd,
        &[
            "eval",
            "--policy",
            "run/policy.bin",
            "--scenario",
            "slow-4",
            "--any-scenario",
        ],
    ));
    assert!(err.contains("pursuer count"), "{err}");
}
