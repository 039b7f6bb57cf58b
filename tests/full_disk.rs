//! A disk that fills during a run: the run stops with one line naming the file it could not write,
//! the last good checkpoint and the metrics rows it vouches for are intact, and once space is freed
//! the same command (`train --resume`, or `compare` rerun) ends in the files an uninterrupted run
//! writes.
//!
//! The disk is a small tmpfs mounted for the test, which needs root: CI runs as root; elsewhere the
//! tests say they are skipped, and under `CI=true` without root they fail.

use evasion::experiment::run::{self, Checkpoint};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_evasion");

/// Whether the test can mount a tmpfs; says why not, and fails in CI.
fn can_mount(test: &str) -> bool {
    let root = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    if !root {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "{test}: mounting a tmpfs needs root, and CI=true"
        );
        eprintln!("skipping {test}: mounting a small tmpfs needs root (CI runs this test as root)");
    }
    root
}

/// A tmpfs mounted at `path`, unmounted on drop.
struct Tmpfs {
    path: PathBuf,
}

impl Tmpfs {
    fn mount(path: &Path, bytes: u64) -> Tmpfs {
        fs::create_dir_all(path).unwrap();
        let status = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={bytes}"), "tmpfs"])
            .arg(path)
            .status()
            .unwrap();
        assert!(status.success(), "mount -t tmpfs failed");
        Tmpfs {
            path: path.to_path_buf(),
        }
    }

    /// Frees space: the same files on a larger disk.
    fn grow(&self, bytes: u64) {
        let status = Command::new("mount")
            .args(["-o", &format!("remount,size={bytes}")])
            .arg(&self.path)
            .status()
            .unwrap();
        assert!(status.success(), "remount failed");
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.path).status();
    }
}

fn evasion(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

/// `metrics.csv` rows without the wall-time column, the one that differs between two runs.
fn metrics_without_wall(dir: &Path) -> Vec<String> {
    fs::read_to_string(dir.join(run::METRICS_FILE))
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect()
}

/// Asserts a one-line `error: ... No space left on device` naming a file under `under`.
fn assert_disk_full_error(out: &Output, under: &Path) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    // Progress lines come first; the error is one line, the last.
    let lines: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(lines.len(), 1, "not one error line: {stderr}");
    assert_eq!(stderr.trim_end().lines().last(), Some(lines[0]), "{stderr}");
    assert!(
        lines[0].starts_with("error: ")
            && lines[0].contains("No space left on device")
            && lines[0].contains(&under.display().to_string()),
        "{stderr}"
    );
    lines[0].to_string()
}

fn temporaries(dir: &Path) -> Vec<String> {
    fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp"))
        .collect()
}

const STEPS: u64 = 10_000;

fn train_args(out: &str) -> Vec<String> {
    // A DQN: its checkpoint carries the replay buffer, so each one is larger than the one before,
    // and a disk that holds the early ones fills before the run ends.
    [
        "train",
        "--scenario",
        "slow-3",
        "--agent",
        "dqn",
        "--preset",
        "paper",
        "--seed",
        "3",
        "--steps",
        &STEPS.to_string(),
        "--checkpoint-every",
        "1000",
        "--quiet",
        "--out",
        out,
    ]
    .map(String::from)
    .to_vec()
}

#[test]
fn train_into_a_full_disk_stops_cleanly_and_resumes_to_the_same_files() {
    if !can_mount("train_into_a_full_disk") {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    let args = train_args(whole.to_str().unwrap());
    let out = Command::new(BIN).args(&args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A disk as large as the last checkpoint: the one before it plus the new one's temporary
    // copy do not fit, long before the end.
    let last = fs::metadata(whole.join(run::CHECKPOINT_FILE))
        .unwrap()
        .len();
    let disk = Tmpfs::mount(&tmp.path().join("small"), last);
    let dir = disk.path.join("run");
    let args = train_args(dir.to_str().unwrap());
    let out = Command::new(BIN).args(&args).output().unwrap();
    let line = assert_disk_full_error(&out, &dir);
    println!("full disk, train: {line}");

    // The last good checkpoint decodes, and the rows it vouches for are the uninterrupted run's.
    let ck = Checkpoint::load(&dir)
        .unwrap()
        .expect("a checkpoint before the disk filled");
    assert!(
        ck.env_steps() > 0 && ck.env_steps() < STEPS,
        "{}",
        ck.env_steps()
    );
    assert_eq!(ck.env_steps() % 1000, 0);
    let (rows, _) = run::read_vouched_metrics(
        &dir.join(run::METRICS_FILE),
        ck.metrics_rows(),
        ck.env_steps(),
        ck.envs(),
    )
    .unwrap();
    let reference = metrics_without_wall(&whole);
    let here = metrics_without_wall(&dir);
    assert_eq!(
        here[..=rows.len()],
        reference[..=rows.len()],
        "vouched rows (and header) intact"
    );
    assert!(temporaries(&dir).is_empty(), "{:?}", temporaries(&dir));
    assert!(!dir.join(run::POLICY_FILE).exists());

    disk.grow(64 << 20);
    let resumed = evasion(&["train", "--resume", dir.to_str().unwrap(), "--quiet"]);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    assert_eq!(metrics_without_wall(&dir), reference);
    assert_eq!(
        fs::read(dir.join(run::POLICY_FILE)).unwrap(),
        fs::read(whole.join(run::POLICY_FILE)).unwrap()
    );
    assert_eq!(
        fs::read(dir.join(run::CONFIG_FILE)).unwrap(),
        fs::read(whole.join(run::CONFIG_FILE)).unwrap()
    );
    println!(
        "full disk, train: stopped with a checkpoint at env step {} ({} rows vouched), resumed to the uninterrupted run's metrics and policy bytes",
        ck.env_steps(),
        rows.len()
    );
}

fn compare_args(out: &str) -> Vec<String> {
    [
        "compare",
        "--scenarios",
        "slow-3",
        "--agents",
        "qtable",
        "flee",
        "--seeds",
        "1",
        "--steps",
        "3000",
        "--checkpoint-every",
        "1000",
        "--eval-episodes",
        "20",
        "--jobs",
        "1",
        "--quiet",
        "--out",
        out,
    ]
    .map(String::from)
    .to_vec()
}

/// A CSV without its wall-time columns (the ones that differ between two runs).
fn without_wall_columns(bytes: &[u8]) -> Vec<Vec<String>> {
    let mut reader = csv::Reader::from_reader(bytes);
    let header = reader.headers().unwrap().clone();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !header[i].contains("wall"))
        .collect();
    let mut rows = vec![keep.iter().map(|&i| header[i].to_string()).collect()];
    for r in reader.records() {
        let r = r.unwrap();
        rows.push(keep.iter().map(|&i| r[i].to_string()).collect());
    }
    rows
}

/// Every file under `dir` with its bytes, by relative path.
fn tree(dir: &Path) -> Vec<(String, Vec<u8>)> {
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

#[test]
fn compare_into_a_full_disk_stops_cleanly_and_a_rerun_writes_the_same_results() {
    if !can_mount("compare_into_a_full_disk") {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    let out = Command::new(BIN)
        .args(compare_args(whole.to_str().unwrap()))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let files = tree(&whole);
    let total: u64 = files.iter().map(|(_, b)| b.len() as u64).sum();
    // Room for the runs, not for the report and plots that come last.
    let report_bytes: u64 = files
        .iter()
        .filter(|(n, _)| n.starts_with("plots") || n.ends_with("report.md"))
        .map(|(_, b)| b.len() as u64)
        .sum();
    let disk = Tmpfs::mount(&tmp.path().join("small"), total - report_bytes / 2);
    let dir = disk.path.join("cmp");
    let out = Command::new(BIN)
        .args(compare_args(dir.to_str().unwrap()))
        .output()
        .unwrap();
    let line = assert_disk_full_error(&out, &dir);
    println!("full disk, compare: {line}");
    assert!(
        !dir.join("report.md").exists(),
        "no report from a failed compare"
    );

    disk.grow(64 << 20);
    let out = Command::new(BIN)
        .args(compare_args(dir.to_str().unwrap()))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let strip = |t: Vec<(String, Vec<u8>)>| -> Vec<(String, Vec<u8>)> {
        t.into_iter()
            .filter(|(n, _)| {
                // Files that carry wall times or timestamps, or name their own folder.
                !(n.ends_with("log.txt")
                    || n.ends_with("checkpoint.bin")
                    || n.ends_with("metrics.csv")
                    || n.ends_with("report.md")
                    || n.ends_with(".lock")
                    || n.starts_with("plots"))
            })
            .collect()
    };
    let (a, b) = (strip(tree(&whole)), strip(tree(&dir)));
    let names = |t: &[(String, Vec<u8>)]| t.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b));
    for ((n, x), (_, y)) in a.iter().zip(&b) {
        if n == "results.csv" {
            assert_eq!(
                without_wall_columns(x),
                without_wall_columns(y),
                "results.csv"
            );
        } else {
            assert!(x == y, "{n} differs from the uninterrupted compare's");
        }
    }
    assert!(dir.join("report.md").is_file());
    println!(
        "full disk, compare: rerun after freeing space wrote {} files identical to an uninterrupted compare's, and its report",
        a.len()
    );
}
