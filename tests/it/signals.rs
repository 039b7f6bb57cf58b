//! SIGTERM (what a cluster sends before it kills a job) and SIGHUP (a closed terminal) to `train`
//! and `compare` stop them the way Ctrl-C does: a checkpoint at the step reached, the command that
//! continues printed, exit code 1, nothing lost. (The dashboard's side is in `tests/tty.rs`.)

use crate::support::cli::{spawn, wait_until, wait_until_within};
use evasion::experiment::run::{self, Checkpoint};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// Rows in `metrics.csv` of `dir` (0 while it does not exist).
fn metrics_rows(dir: &Path) -> usize {
    fs::read_to_string(dir.join(run::METRICS_FILE))
        .map_or(0, |t| t.lines().count().saturating_sub(1))
}

/// Sends `signal` (`TERM`, `HUP`) to the child and returns its exit code and stderr.
fn signal_and_wait(mut child: Child, signal: &str) -> (Option<i32>, String) {
    let status = Command::new("kill")
        .args([format!("-{signal}"), child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success(), "kill -{signal}");
    let deadline = Instant::now() + Duration::from_secs(60);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("did not stop within a minute of SIG{signal}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The env step of `interrupted at env step N` in a train error line.
fn interrupted_step(stderr: &str) -> u64 {
    let line = stderr
        .lines()
        .find(|l| l.starts_with("error: interrupted at env step "))
        .unwrap_or_else(|| panic!("no interrupt line: {stderr}"));
    line["error: interrupted at env step ".len()..]
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

/// Stops a training run with `signal` once it has `rows` rows; checks the exit, the printed
/// command, and that the checkpoint is at the step reached and vouches for rows that are there.
fn stop_train(child: Child, dir: &Path, rows: usize, signal: &str) -> u64 {
    wait_until("training to write rows", || metrics_rows(dir) >= rows);
    let (code, stderr) = signal_and_wait(child, signal);
    assert_eq!(code, Some(1), "SIG{signal}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let resume = format!("continue with `evasion train --resume {}`", dir.display());
    assert!(stderr.contains(&resume), "SIG{signal}: {stderr}");
    let at = interrupted_step(&stderr);
    let ck = Checkpoint::load(dir).unwrap().expect("a checkpoint");
    assert_eq!(ck.env_steps(), at, "the checkpoint is at the step reached");
    // The rows it vouches for are on disk and check out.
    let (kept, _) = run::read_vouched_metrics(
        &dir.join(run::METRICS_FILE),
        ck.metrics_rows(),
        at,
        ck.envs(),
    )
    .unwrap();
    assert!(kept.len() as u64 == ck.metrics_rows() && kept.len() >= rows.min(1));
    assert!(!dir.join(run::POLICY_FILE).exists());
    at
}

#[test]
fn sigterm_then_sighup_stop_train_with_a_checkpoint_and_the_resume_command() {
    let tmp = tempfile::tempdir().unwrap();
    let dir: PathBuf = tmp.path().join("run");
    let dir_s = dir.display().to_string();
    let child = spawn(&[
        "train",
        "--scenario",
        "slow-3",
        "--agent",
        "qtable",
        "--seed",
        "1",
        "--steps",
        "50000000",
        "--checkpoint-every",
        "100000",
        "--out",
        &dir_s,
        "--quiet",
    ]);
    let first = stop_train(child, &dir, 5, "TERM");
    assert!(first > 0);
    // Resumed, it goes on from there, and SIGHUP stops it again further on.
    let rows_then = metrics_rows(&dir);
    let child = spawn(&["train", "--resume", &dir_s, "--quiet"]);
    let second = stop_train(child, &dir, rows_then + 5, "HUP");
    assert!(second > first, "{second} after {first}");
    let log = fs::read_to_string(dir.join(run::LOG_FILE)).unwrap();
    assert!(
        log.contains(&format!("resumed at env step {first}")),
        "{log}"
    );
    println!("signals: train stopped by SIGTERM at env step {first}, resumed, stopped by SIGHUP at {second}");
}

#[test]
fn sigterm_stops_compare_with_checkpoints_and_the_rerun_hint() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cmp");
    let out_s = out.display().to_string();
    let child = spawn(&[
        "compare",
        "--scenarios",
        "slow-3",
        "--agents",
        "qtable",
        "--seeds",
        "1",
        "--steps",
        "50000000",
        "--checkpoint-every",
        "100000",
        "--jobs",
        "1",
        "--out",
        &out_s,
        "--quiet",
    ]);
    let run_dir = || {
        fs::read_dir(out.join("runs"))
            .ok()
            .and_then(|mut d| d.next())
            .map(|e| e.unwrap().path())
    };
    wait_until("the compare run to write rows", || {
        run_dir().is_some_and(|d| metrics_rows(&d) >= 5)
    });
    let (code, stderr) = signal_and_wait(child, "TERM");
    assert_eq!(code, Some(1), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "interrupted; unfinished runs in {out_s} hold checkpoints; rerun the same command to continue"
        )),
        "{stderr}"
    );
    let dir = run_dir().unwrap();
    let ck = Checkpoint::load(&dir).unwrap().expect("a checkpoint");
    assert!(ck.env_steps() > 0);
    run::read_vouched_metrics(
        &dir.join(run::METRICS_FILE),
        ck.metrics_rows(),
        ck.env_steps(),
        ck.envs(),
    )
    .unwrap();
    println!(
        "signals: compare stopped by SIGTERM, its run checkpointed at env step {}",
        ck.env_steps()
    );
}

/// `evasion train` of PQN on fast-3 into `dir`, with an optional learner config.
fn pqn_train(dir: &Path, seed: u64, steps: u64, every: u64, config: Option<&Path>) -> Vec<String> {
    let mut args: Vec<String> = ["train", "--scenario", "fast-3", "--agent", "pqn", "--quiet"]
        .map(String::from)
        .to_vec();
    for (flag, value) in [
        ("--seed", seed.to_string()),
        ("--steps", steps.to_string()),
        ("--checkpoint-every", every.to_string()),
        ("--out", dir.display().to_string()),
    ] {
        args.extend([flag.to_string(), value]);
    }
    if let Some(config) = config {
        args.extend(["--config".to_string(), config.display().to_string()]);
    }
    args
}

/// The `&str`s of `args`, as the command helpers take them.
fn strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}

/// Two run folders end in the same rows (wall time aside) and the same policy bytes; the rows.
fn assert_same_files(whole: &Path, dir: &Path) -> Vec<String> {
    use crate::support::cli::metrics_without_wall;
    let (x, y) = (metrics_without_wall(whole), metrics_without_wall(dir));
    assert_eq!(x, y);
    assert_eq!(
        fs::read(whole.join(run::POLICY_FILE)).unwrap(),
        fs::read(dir.join(run::POLICY_FILE)).unwrap()
    );
    x
}

/// PQN, killed outright (`kill -9`) and stopped by SIGTERM, then resumed each time, ends in the
/// files of an uninterrupted run: the same rows (wall time aside) and the same policy bytes.
#[test]
fn pqn_killed_and_stopped_resumes_to_the_same_files() {
    use crate::support::cli::{evasion, ok};
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    ok(&evasion(&strs(&pqn_train(&whole, 2, 1_500_000, 100, None))));

    let dir = tmp.path().join("run");
    let dir_s = dir.display().to_string();
    let child = spawn(&strs(&pqn_train(&dir, 2, 1_500_000, 100, None)));
    wait_until("training to write a checkpoint and rows", || {
        metrics_rows(&dir) >= 200 && dir.join(run::CHECKPOINT_FILE).exists()
    });
    let (code, _) = signal_and_wait(child, "KILL");
    assert_eq!(code, None, "killed by the signal");
    let rows = metrics_rows(&dir);
    let child = spawn(&["train", "--resume", &dir_s, "--quiet"]);
    let at = stop_train(child, &dir, rows + 200, "TERM");
    assert!(at > 0);
    ok(&evasion(&["train", "--resume", &dir_s, "--quiet"]));
    let x = assert_same_files(&whole, &dir);
    assert!(x.len() > 1000, "episodes: {}", x.len());
    println!("signals: pqn killed at {rows} rows, stopped by SIGTERM at env step {at}, resumed to the uninterrupted run's files");
}

/// PQN with its step size decayed to 0 within 1000 env steps, killed outright after 2M env steps
/// (long past every schedule's end) and resumed, ends in the files of the same run uninterrupted.
#[test]
fn pqn_killed_past_its_step_size_schedule_resumes_to_the_same_files() {
    use crate::support::cli::{evasion, ok};
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("short-decay.toml");
    fs::write(
        &config,
        "[pqn]\nlearning_rate_decay_steps = 1000\nepsilon_decay_steps = 1000\n",
    )
    .unwrap();
    let whole = tmp.path().join("whole");
    ok(&evasion(&strs(&pqn_train(
        &whole,
        4,
        2_400_000,
        1000,
        Some(&config),
    ))));

    let dir = tmp.path().join("run");
    let dir_s = dir.display().to_string();
    let child = spawn(&strs(&pqn_train(&dir, 4, 2_400_000, 1000, Some(&config))));
    let checkpointed = || {
        Checkpoint::load(&dir)
            .ok()
            .flatten()
            .map_or(0, |ck| ck.env_steps())
    };
    // 2M env steps take minutes on a loaded debug build.
    wait_until_within(
        "a checkpoint past 2M env steps",
        Duration::from_secs(1200),
        || checkpointed() >= 2_000_000,
    );
    let (code, _) = signal_and_wait(child, "KILL");
    assert_eq!(code, None, "killed by the signal");
    let at = checkpointed();
    assert!((2_000_000..2_400_000).contains(&at), "checkpoint at {at}");
    ok(&evasion(&["train", "--resume", &dir_s, "--quiet"]));
    assert_same_files(&whole, &dir);
    println!("signals: pqn killed with a checkpoint at env step {at}, past its step-size decay, resumed to the uninterrupted run's files");
}
