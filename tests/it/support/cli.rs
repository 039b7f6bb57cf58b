//! Driving the `evasion` binary and reading what it leaves behind.

use std::fs;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_evasion");

/// Runs `evasion args` in this process's directory.
pub fn evasion(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("the binary runs")
}

/// The stdout of a command that must have succeeded (its stderr in the failure message).
pub fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "command failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}

/// The stderr of a command that must have failed.
pub fn refused(out: &Output) -> String {
    assert!(!out.status.success(), "command succeeded");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Runs `evasion args` in `cwd`.
pub fn evasion_in(cwd: &Path, args: &[&str]) -> Output {
    Command::new(BIN)
        .current_dir(cwd)
        .args(args)
        .output()
        .expect("the binary runs")
}

/// Starts `evasion args` (stdout discarded, stderr piped) in this process's directory.
pub fn spawn(args: &[&str]) -> Child {
    spawn_in(Path::new("."), args)
}

/// Starts `evasion args` (stdout discarded, stderr piped) in `cwd`.
pub fn spawn_in(cwd: &Path, args: &[&str]) -> Child {
    Command::new(BIN)
        .current_dir(cwd)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts")
}

/// Waits until `ready` holds, failing after a minute.
pub fn wait_until(what: &str, ready: impl FnMut() -> bool) {
    wait_until_within(what, Duration::from_secs(60), ready)
}

/// [`wait_until`] with a deadline of `limit` for what takes longer than a minute.
pub fn wait_until_within(what: &str, limit: Duration, mut ready: impl FnMut() -> bool) {
    let deadline = Instant::now() + limit;
    while !ready() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// A run folder's `metrics.csv` rows without the wall-time column (the last), the one column
/// two runs of the same request may differ in.
pub fn metrics_without_wall(dir: &Path) -> Vec<String> {
    fs::read_to_string(dir.join(evasion::experiment::run::METRICS_FILE))
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect()
}

/// Every file under `dir` with its bytes, by relative path (`/`-separated), sorted.
pub fn tree(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().display().to_string();
                out.push((rel, fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}
