//! A disk that fills during a run: the run stops with one line naming the file it could not write,
//! the last good checkpoint and the metrics rows it vouches for are intact, and once space is freed
//! the same command (`train --resume`, or `compare` or `eval --record-mcap` rerun) ends in the
//! files an uninterrupted run writes. The dashboard's save keys (`s`, `m`) on a full disk say so in
//! the status line, keep the files saved before, and the dashboard goes on.
//!
//! The disk is a small tmpfs mounted for the test, which needs root: CI runs as root; elsewhere the
//! tests say they are skipped, and under `CI=true` without root they fail.

use crate::support::cli::{evasion, metrics_without_wall, tree, BIN};
use evasion::agents::policy::PolicyFile;
use evasion::dashboard::app::{App, ScenarioInfo, StatusKind};
use evasion::dashboard::worker::{spawn_trainer, TrainerSpec, WorkerSettings};
use evasion::experiment::run::{self, Checkpoint};
use evasion::learn::presets::{DiscretizerKind, LearnerConfig, LearnerKind, Preset};
use evasion::learn::registry::build_learner;
use evasion::scenario::Scenario;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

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

fn eval_mcap_args(episodes: u64, file: &Path) -> Vec<String> {
    [
        "eval",
        "--policy",
        "flee",
        "--scenario",
        "slow-3",
        "--episodes",
        &episodes.to_string(),
        "--record-mcap",
        file.to_str().unwrap(),
    ]
    .map(String::from)
    .to_vec()
}

#[test]
fn eval_record_mcap_into_a_full_disk_keeps_the_old_file_and_a_rerun_writes_the_same_bytes() {
    if !can_mount("eval_record_mcap_into_a_full_disk") {
        return;
    }
    const EPISODES: u64 = 20;
    let tmp = tempfile::tempdir().unwrap();
    // The bag's metadata names its file, so every recording here is called `rec.mcap`.
    let whole_dir = tmp.path().join("whole");
    fs::create_dir(&whole_dir).unwrap();
    let whole = whole_dir.join("rec.mcap");
    let out = Command::new(BIN)
        .args(eval_mcap_args(EPISODES, &whole))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reference = fs::read(&whole).unwrap();

    // Half the recording fits: the earlier one-episode recording of the same name, and the new
    // one's temporary copy until the disk is full.
    let disk = Tmpfs::mount(&tmp.path().join("small"), reference.len() as u64 / 2);
    let file = disk.path.join("rec.mcap");
    let eval = |episodes| {
        Command::new(BIN)
            .args(eval_mcap_args(episodes, &file))
            .output()
            .unwrap()
    };
    let out = eval(1);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let earlier = fs::read(&file).unwrap();
    assert!(
        (earlier.len() as u64) * 4 < reference.len() as u64,
        "the earlier recording leaves room to start the new one: {} of {} bytes",
        earlier.len(),
        reference.len()
    );

    let out = eval(EPISODES);
    let line = assert_disk_full_error(&out, &file);
    assert!(line.contains("MCAP file"), "{line}");
    println!("full disk, eval --record-mcap: {line}");
    assert!(
        !String::from_utf8_lossy(&out.stdout).contains("success rate"),
        "no evaluation summary from a failed recording"
    );
    assert!(
        fs::read(&file).unwrap() == earlier,
        "the earlier recording of the same name is intact"
    );
    assert!(
        temporaries(&disk.path).is_empty(),
        "{:?}",
        temporaries(&disk.path)
    );

    disk.grow(64 << 20);
    let out = eval(EPISODES);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rerun = fs::read(&file).unwrap();
    assert!(
        rerun == reference,
        "the rerun's recording ({} bytes) differs from one made on a roomy disk ({} bytes)",
        rerun.len(),
        reference.len()
    );
    println!(
        "full disk, eval --record-mcap: the {}-byte earlier recording survived; rerun after freeing space wrote the same {} bytes as a recording on a roomy disk",
        earlier.len(),
        reference.len()
    );
}

/// Fills the disk holding `dir` with one file, until the disk refuses; returns the file.
fn fill(dir: &Path) -> PathBuf {
    let path = dir.join("filler");
    let mut f = fs::File::create(&path).unwrap();
    let block = vec![0x5au8; 1 << 20];
    loop {
        if let Err(e) = f.write_all(&block).and_then(|()| f.sync_all()) {
            assert_eq!(e.raw_os_error(), Some(28), "{e}");
            return path;
        }
    }
}

/// Ticks `app` (as the dashboard's loop does) until `done`; fails the test after a minute.
fn tick_until(app: &mut App, what: &str, mut done: impl FnMut(&App) -> bool) {
    let deadline = Instant::now() + Duration::from_secs(60);
    while !done(app) {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        app.on_tick();
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn press(app: &mut App, c: char) {
    use crossterm::event::{Event, KeyCode, KeyEvent};
    app.on_event(Event::Key(KeyEvent::from(KeyCode::Char(c))));
}

/// Presses `s` and waits for every thread's answer; returns the status line.
fn save_policies(app: &mut App) -> (StatusKind, String) {
    press(app, 's');
    tick_until(app, "the save report", |a| {
        a.status
            .as_ref()
            .is_some_and(|s| s.kind != StatusKind::Info)
    });
    let status = app.status.clone().unwrap();
    (status.kind, status.text)
}

fn env_steps(app: &App) -> Vec<u64> {
    app.learners
        .iter()
        .map(|l| l.live.map_or(0, |n| n.env_steps))
        .collect()
}

/// The dashboard's own save path (`App::save`, the training threads' `PolicyFile::save`, and
/// `m`'s MCAP writer), driven without a terminal: the learners are the ones `evasion watch`
/// trains.
#[test]
fn dashboard_save_keys_on_a_full_disk_say_so_and_keep_the_saved_files() {
    if !can_mount("dashboard_save_keys_on_a_full_disk") {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let disk = Tmpfs::mount(&tmp.path().join("small"), 64 << 20);
    let save_dir = disk.path.join("policies");
    let scenario = Scenario::load("slow-3").unwrap();
    let config = LearnerConfig::preset(Preset::Tuned, scenario.regime)
        .with_discretizer(DiscretizerKind::Grid);
    let kinds = [LearnerKind::Qtable, LearnerKind::Dqn];
    let names: Vec<&str> = kinds.iter().map(|k| k.as_str()).collect();
    let mut app = App::training(ScenarioInfo::from(&scenario), &names)
        .with_save_dir(&save_dir)
        .with_scenario(&scenario);
    let handles = kinds
        .iter()
        .map(|&kind| {
            spawn_trainer(TrainerSpec {
                name: kind.as_str().to_string(),
                scenario: scenario.clone(),
                learner: build_learner(kind, &config, &scenario, 3).unwrap(),
                seed: 3,
                command: "full_disk test".into(),
                settings: WorkerSettings::default(),
            })
            .unwrap()
        })
        .collect();
    app.attach_trainers(handles);
    tick_until(&mut app, "an episode on screen", |a| {
        a.playback.is_some() && env_steps(a).iter().all(|&n| n > 0)
    });
    // Paused, the learners and the episode on screen stay as they are between the saves.
    press(&mut app, 'p');
    let (kind, text) = save_policies(&mut app);
    assert_eq!(kind, StatusKind::Success, "{text}");
    let policies: Vec<PathBuf> = names.iter().map(|n| app.save_path(n)).collect();
    let saved: Vec<Vec<u8>> = policies.iter().map(|p| fs::read(p).unwrap()).collect();
    let steps_saved: Vec<u64> = policies
        .iter()
        .map(|p| PolicyFile::load(p).unwrap().provenance.env_steps)
        .collect();
    let episode = app.playback.as_ref().unwrap().episode.clone();
    let bag = app.episode_mcap_path(&episode.source, episode.index);
    press(&mut app, 'm');
    let status = app.status.clone().unwrap();
    assert_eq!(status.kind, StatusKind::Success, "{}", status.text);
    let bag_bytes = fs::read(&bag).unwrap();

    let filler = fill(&disk.path);
    let (kind, text) = save_policies(&mut app);
    println!("full disk, dashboard s: {text}");
    assert_eq!(kind, StatusKind::Error, "{text}");
    assert!(!text.contains('\n'), "not one line: {text:?}");
    assert!(
        text.starts_with("save failed: cannot write policy ")
            && text.contains(&save_dir.display().to_string())
            && text.contains("No space left on device"),
        "{text}"
    );
    for (p, before) in policies.iter().zip(&saved) {
        assert!(
            fs::read(p).unwrap() == *before,
            "{} changed by a failed save",
            p.display()
        );
    }
    press(&mut app, 'm');
    let status = app.status.clone().unwrap();
    println!("full disk, dashboard m: {}", status.text);
    assert_eq!(status.kind, StatusKind::Error, "{}", status.text);
    assert!(!status.text.contains('\n'), "{:?}", status.text);
    assert!(
        status.text.contains(&save_dir.display().to_string())
            && status.text.contains("No space left on device"),
        "{}",
        status.text
    );
    assert!(
        fs::read(&bag).unwrap() == bag_bytes,
        "the bag saved before is intact"
    );
    assert!(
        temporaries(&save_dir).is_empty(),
        "{:?}",
        temporaries(&save_dir)
    );

    // The dashboard goes on: unpaused, the learners train on.
    assert!(!app.should_quit() && app.failure.is_none());
    press(&mut app, 'p');
    let before = env_steps(&app);
    tick_until(&mut app, "training to go on", |a| {
        env_steps(a)
            .iter()
            .zip(&before)
            .all(|(now, then)| now > then)
    });

    // Space freed, `s` saves again: the newer policies under new names, the older ones kept.
    fs::remove_file(&filler).unwrap();
    let (kind, text) = save_policies(&mut app);
    assert_eq!(kind, StatusKind::Success, "{text}");
    for ((name, old), then) in names.iter().zip(&policies).zip(&steps_saved) {
        let new = app.save_path(name);
        assert_ne!(&new, old);
        let now = PolicyFile::load(&new).unwrap().provenance.env_steps;
        assert!(
            now > *then,
            "{}: env steps {now}, before {then}",
            new.display()
        );
        assert_eq!(PolicyFile::load(old).unwrap().provenance.env_steps, *then);
    }
    assert_eq!(app.shutdown(), None);
    println!(
        "full disk, dashboard: s and m failed in one status line each, kept the {} policy and {} bag bytes saved before, training went on, and s saved again once space was freed",
        saved.iter().map(Vec::len).sum::<usize>(),
        bag_bytes.len()
    );
}
