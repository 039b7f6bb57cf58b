//! Every file the program reads, damaged every way a crash, a disk or a hand damages a file: cut
//! short at every length (for large files every length up to 4 KiB and a sample beyond), every
//! single-bit flip of the header (for small text files, of the whole file) and a sample of body
//! flips, and random byte strings. Each case must be refused with one line naming the file, or
//! still be a valid file (a flipped digit in a TOML value is another valid value), and never
//! panic. The library sees every case; the CLI a sample, which must exit with code 1.
//!
//! Each test prints its counts (`damage <format>: tried N, refused R, still valid V, panics 0`);
//! the README's "Reliability" section quotes them.

use crate::support::cli::{evasion, ok, BIN};
use crate::support::stop_at::interrupted_at;
use evasion::agents::policy::PolicyFile;
use evasion::experiment::progress::Silent;
use evasion::experiment::run::{self, Checkpoint, RunConfig, RunRequest};
use evasion::learn::presets::{LearnerKind, Preset};
use evasion::learn::registry::agent_from_policy;
use evasion::persist::codec::PREAMBLE;
use evasion::scenario::Scenario;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fs;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;

/// Truncations tried at every length up to here; beyond it, a sample.
const EVERY_LENGTH_UP_TO: usize = 4096;
/// Sampled truncation lengths beyond [`EVERY_LENGTH_UP_TO`], and sampled body bit flips.
const SAMPLED: usize = 2000;
/// Random byte strings (half of them starting with the file's own first 8 bytes).
const RANDOM: usize = 400;
/// Cases of each format given to the CLI.
const CLI_SAMPLE: usize = 12;

/// One damaged copy of a file.
struct Case {
    what: String,
    bytes: Vec<u8>,
}

/// The damaged copies of `original`: truncations, every bit flip of the first `header` bytes,
/// [`SAMPLED`] flips beyond them, random strings. Seeded, so every run tries the same cases.
fn damage(original: &[u8], header: usize, seed: u64) -> Vec<Case> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = original.len();
    let mut cases = Vec::new();
    let mut lengths: Vec<usize> = (0..n.min(EVERY_LENGTH_UP_TO + 1)).collect();
    if n > EVERY_LENGTH_UP_TO + 1 {
        lengths.extend((0..SAMPLED).map(|_| rng.random_range(EVERY_LENGTH_UP_TO + 1..n)));
    }
    for len in lengths {
        cases.push(Case {
            what: format!("cut to {len} bytes"),
            bytes: original[..len].to_vec(),
        });
    }
    let header = header.min(n);
    let mut bits: Vec<usize> = (0..header * 8).collect();
    if n > header {
        bits.extend((0..SAMPLED).map(|_| rng.random_range(header * 8..n * 8)));
    }
    for bit in bits {
        let mut bytes = original.to_vec();
        bytes[bit / 8] ^= 1 << (bit % 8);
        cases.push(Case {
            what: format!("bit {} of byte {} flipped", bit % 8, bit / 8),
            bytes,
        });
    }
    for i in 0..RANDOM {
        let len = rng.random_range(0..(2 * n).clamp(64, 65_536));
        let mut bytes: Vec<u8> = (0..len).map(|_| rng.random()).collect();
        if i % 2 == 1 {
            let keep = 8.min(n).min(len);
            bytes[..keep].copy_from_slice(&original[..keep]);
        }
        cases.push(Case {
            what: format!("random string {i} of {len} bytes"),
            bytes,
        });
    }
    cases
}

/// What the cases of one format came to.
#[derive(Default)]
struct Tally {
    tried: usize,
    refused: usize,
    valid: usize,
    panics: usize,
    /// Refused cases (index into the case list) for the CLI sample.
    refused_cases: Vec<usize>,
    failures: Vec<String>,
}

impl Tally {
    /// Feeds every case to `read`, which reads the damaged file at `path` and returns `Ok` if it
    /// is (still) a valid file, else its error message.
    fn run(
        cases: &[Case],
        path: &Path,
        mut read: impl FnMut(&[u8]) -> Result<(), String>,
    ) -> Tally {
        let name = path.display().to_string();
        let mut t = Tally::default();
        for (i, case) in cases.iter().enumerate() {
            t.tried += 1;
            match catch_unwind(AssertUnwindSafe(|| read(&case.bytes))) {
                Ok(Ok(())) => t.valid += 1,
                Ok(Err(message)) => {
                    t.refused += 1;
                    t.refused_cases.push(i);
                    if message.contains('\n') || !message.contains(&name) {
                        t.failures.push(format!(
                            "{}: not one line naming {name}: {message}",
                            case.what
                        ));
                    }
                }
                Err(_) => {
                    t.panics += 1;
                    t.failures.push(format!("{}: panicked", case.what));
                }
            }
        }
        t
    }

    /// Prints the counts and fails on any panic or badly formed error.
    fn report(&self, format: &str) {
        println!(
            "damage {format}: tried {}, refused {}, still valid {}, panics {}",
            self.tried, self.refused, self.valid, self.panics
        );
        assert!(
            self.failures.is_empty(),
            "{format}: {} bad outcomes, first: {:?}",
            self.failures.len(),
            &self.failures[..self.failures.len().min(5)]
        );
        assert!(self.refused > 0);
    }

    /// An evenly spread sample of the refused cases, for the CLI.
    fn cli_sample(&self) -> Vec<usize> {
        let n = self.refused_cases.len();
        (0..CLI_SAMPLE.min(n))
            .map(|k| self.refused_cases[k * n / CLI_SAMPLE.min(n)])
            .collect()
    }
}

/// Runs the CLI and checks that it refused with exit code 1 and one line naming `file`.
fn assert_cli_refuses(args: &[&str], file: &Path, what: &str) {
    let out = Command::new(BIN).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{what}: {args:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{what}: not one line: {stderr}");
    assert!(
        lines[0].starts_with("error: ") && lines[0].contains(&file.display().to_string()),
        "{what}: does not name {}: {stderr}",
        file.display()
    );
}

fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(name)
}

/// A policy file, through what `eval` and `watch --policy` do with it: decode, then build the
/// agent for the scenario.
fn policy_case(policy: &str, scenario: &str, seed: u64) {
    let tmp = tempfile::tempdir().unwrap();
    let original = fs::read(shipped(policy)).unwrap();
    let s = Scenario::load(scenario).unwrap();
    let path = tmp.path().join("damaged.bin");
    let origin = path.display().to_string();
    let cases = damage(&original, PREAMBLE, seed);
    let tally = Tally::run(&cases, &path, |bytes| {
        let file = PolicyFile::from_bytes(bytes, &origin).map_err(|e| e.to_string())?;
        agent_from_policy(&file, &s, &origin)
            .map(drop)
            .map_err(|e| e.to_string())
    });
    tally.report(&format!("policy {policy}"));
    for i in tally.cli_sample() {
        fs::write(&path, &cases[i].bytes).unwrap();
        assert_cli_refuses(
            &[
                "eval",
                "--policy",
                &origin,
                "--scenario",
                scenario,
                "--episodes",
                "1",
            ],
            &path,
            &cases[i].what,
        );
    }
}

#[test]
fn damaged_dqn_policies_are_refused() {
    policy_case("policies/slow-3-dqn.bin", "slow-3", 1);
}

#[test]
fn damaged_pqn_policies_are_refused() {
    policy_case("policies/slow-3-pqn.bin", "slow-3", 9);
}

#[test]
fn damaged_qtable_policies_are_refused() {
    // A k-means Q-table, its codebook beside the table (the shipped grid tables are 0.8 MB of the
    // same frame, with the grid's few settings in place of the codebook).
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("kmeans");
    let run = run.to_str().unwrap();
    ok(&evasion(&[
        "train",
        "--scenario",
        "fast-3",
        "--agent",
        "qtable",
        "--discretizer",
        "kmeans",
        "--preset",
        "paper",
        "--seed",
        "2",
        "--steps",
        "3000",
        "--quiet",
        "--out",
        run,
    ]));
    policy_case(&format!("{run}/policy.bin"), "fast-3", 2);
}

/// A DQN run on slow-3 stopped after about 1200 env steps (checkpoints every 500), as Ctrl-C
/// leaves it: config, metrics, log and a checkpoint that vouches for part of the metrics.
fn interrupted_run(dir: &Path) {
    interrupted_run_of(dir, LearnerKind::Dqn)
}

/// [`interrupted_run`] of `agent`; PQN on 10 games, so the stop (at a progress report, every 256
/// env steps) falls mid-round and the checkpoint is of format 3.
fn interrupted_run_of(dir: &Path, agent: LearnerKind) {
    let settings = dir.with_extension("learner.toml");
    fs::write(
        &settings,
        "[pqn]\nenvs = 10\nrollout_steps = 16\nminibatches = 4\n",
    )
    .unwrap();
    let config = RunRequest {
        scenario: "slow-3".into(),
        pursuers: None,
        agent,
        discretizer: None,
        preset: Preset::Tuned,
        config: (agent == LearnerKind::Pqn).then(|| settings.clone()),
        seed: 4,
        steps: 4000,
        init: None,
        guide: None,
        checkpoint_every: 500,
    }
    .resolve()
    .unwrap();
    interrupted_at(dir, &config, 1200);
}

/// Copies the files of run folder `from` into `to` (created), as a fresh copy for one case.
fn copy_run(from: &Path, to: &Path) {
    let _ = fs::remove_dir_all(to);
    fs::create_dir_all(to).unwrap();
    for e in fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_file() {
            fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

/// The files of a run folder by name, for "nothing was changed" checks.
fn files_of(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.file_type().unwrap().is_file())
        .map(|e| {
            (
                e.file_name().to_string_lossy().to_string(),
                fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

/// Resumes `dir` through the library, stopping at once: `Ok` if it resumed.
fn resume_now(dir: &Path) -> Result<(), String> {
    let stop = AtomicBool::new(true);
    run::train(dir, &mut Silent, &stop)
        .map(drop)
        .map_err(|e| e.to_string())
}

/// A damaged file `name` of an interrupted run: every case through `read` (the library's own
/// reader of that file), a sample through a whole library resume, which must leave every file as
/// it was, and a sample through `evasion train --resume`.
fn run_file_case(
    name: &str,
    header: usize,
    seed: u64,
    read: impl Fn(&Path, &[u8]) -> Result<(), String>,
) {
    run_file_case_of(LearnerKind::Dqn, name, header, seed, read)
}

/// [`run_file_case`] on an interrupted run of `agent`.
fn run_file_case_of(
    agent: LearnerKind,
    name: &str,
    header: usize,
    seed: u64,
    read: impl Fn(&Path, &[u8]) -> Result<(), String>,
) {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join("base");
    interrupted_run_of(&base, agent);
    let original = fs::read(base.join(name)).unwrap();
    let cases = damage(&original, header, seed);
    let work = tmp.path().join("run");
    copy_run(&base, &work);
    let path = work.join(name);
    let tally = Tally::run(&cases, &path, |bytes| read(&work, bytes));
    tally.report(name);
    // The whole resume on a sample: refused with nothing changed.
    let sample = tally.cli_sample();
    let mut resumed_refusals = 0;
    for &i in &sample {
        copy_run(&base, &work);
        fs::write(&path, &cases[i].bytes).unwrap();
        let before = files_of(&work);
        let err = resume_now(&work).expect_err(&cases[i].what);
        assert!(
            err.contains(&path.display().to_string()),
            "{}: {err}",
            cases[i].what
        );
        assert_eq!(
            files_of(&work),
            before,
            "{}: a refused resume changed files",
            cases[i].what
        );
        resumed_refusals += 1;
        let work_s = work.display().to_string();
        assert_cli_refuses(&["train", "--resume", &work_s], &path, &cases[i].what);
    }
    println!("damage {name}: {resumed_refusals} of the refused cases also refused by a whole resume and by the CLI, files unchanged");
}

#[test]
fn damaged_checkpoints_are_refused() {
    run_file_case(run::CHECKPOINT_FILE, PREAMBLE, 3, |dir, bytes| {
        Checkpoint::from_bytes(bytes, &dir.join(run::CHECKPOINT_FILE))
            .map(drop)
            .map_err(|e| e.to_string())
    });
}

#[test]
fn damaged_pqn_checkpoints_are_refused() {
    run_file_case_of(
        LearnerKind::Pqn,
        run::CHECKPOINT_FILE,
        PREAMBLE,
        8,
        |dir, bytes| {
            let path = dir.join(run::CHECKPOINT_FILE);
            let ck = Checkpoint::from_bytes(bytes, &path).map_err(|e| e.to_string())?;
            // The undamaged file is the mid-round format this learner writes.
            assert_eq!(ck.envs(), 10);
            Ok(())
        },
    );
}

#[test]
fn damaged_run_configs_are_refused() {
    // A text file: every bit of its first 1 KiB, a sample beyond.
    run_file_case(run::CONFIG_FILE, 1024, 4, |dir, bytes| {
        fs::write(dir.join(run::CONFIG_FILE), bytes).unwrap();
        RunConfig::load(dir).map(drop).map_err(|e| e.to_string())
    });
}

#[test]
fn damaged_metrics_are_refused_on_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join("base");
    interrupted_run(&base);
    let ck = Checkpoint::load(&base).unwrap().unwrap();
    let (rows, _) = run::read_vouched_metrics(
        &base.join(run::METRICS_FILE),
        ck.metrics_rows(),
        ck.env_steps(),
        ck.envs(),
    )
    .unwrap();
    assert!(rows.len() >= 2, "the checkpoint should vouch for rows");
    run_file_case(run::METRICS_FILE, 2048, 5, |dir, bytes| {
        let path = dir.join(run::METRICS_FILE);
        fs::write(&path, bytes).unwrap();
        run::read_vouched_metrics(&path, ck.metrics_rows(), ck.env_steps(), ck.envs())
            .map(drop)
            .map_err(|e| e.to_string())
    });
}

#[test]
fn damaged_scenario_files_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let original = fs::read(shipped("data/scenarios/slow-3.toml")).unwrap();
    let path = tmp.path().join("damaged.toml");
    let origin = path.display().to_string();
    let cases = damage(&original, original.len(), 6);
    let tally = Tally::run(&cases, &path, |bytes| {
        fs::write(&path, bytes).unwrap();
        Scenario::load(&origin).map(drop).map_err(|e| e.to_string())
    });
    tally.report("scenario slow-3.toml");
    let out = tmp.path().join("out");
    for i in tally.cli_sample() {
        fs::write(&path, &cases[i].bytes).unwrap();
        let out_s = out.display().to_string();
        assert_cli_refuses(
            &[
                "train",
                "--scenario",
                &origin,
                "--agent",
                "qtable",
                "--seed",
                "0",
                "--steps",
                "10",
                "--out",
                &out_s,
            ],
            &path,
            &cases[i].what,
        );
        assert!(!out.exists(), "a refused scenario created the run folder");
    }
}

#[test]
fn damaged_learner_configs_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let original = fs::read(shipped("data/study/sweep/c5.toml")).unwrap();
    let path = tmp.path().join("damaged.toml");
    let cases = damage(&original, original.len(), 7);
    let request = |steps: u64| RunRequest {
        scenario: "slow-3".into(),
        pursuers: None,
        agent: LearnerKind::Dqn,
        discretizer: None,
        preset: Preset::Tuned,
        config: Some(path.clone()),
        seed: 0,
        steps,
        init: None,
        guide: None,
        checkpoint_every: 500,
    };
    let tally = Tally::run(&cases, &path, |bytes| {
        fs::write(&path, bytes).unwrap();
        request(10).resolve().map(drop).map_err(|e| e.to_string())
    });
    tally.report("learner config c5.toml");
    let out = tmp.path().join("out");
    for i in tally.cli_sample() {
        fs::write(&path, &cases[i].bytes).unwrap();
        let (path_s, out_s) = (path.display().to_string(), out.display().to_string());
        assert_cli_refuses(
            &[
                "train",
                "--scenario",
                "slow-3",
                "--agent",
                "dqn",
                "--seed",
                "0",
                "--steps",
                "10",
                "--config",
                &path_s,
                "--out",
                &out_s,
            ],
            &path,
            &cases[i].what,
        );
        assert!(!out.exists(), "a refused config created the run folder");
    }
}
