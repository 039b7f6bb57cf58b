//! A seeded, structure-aware mutation fuzzer for everything the program parses, on stable Rust:
//! scenario TOML, learner TOML, policy files and checkpoints.
//!
//! Each target starts from its saved corpus (`fuzz/corpus/<target>/`) and applies one to four
//! mutations per execution. TOML mutations keep the text mostly TOML: a number replaced by an
//! extreme one (0, -1, 1e308, nan, inf, i64::MAX, ...), a dictionary token or a line from another
//! corpus file inserted, lines swapped or duplicated, bytes flipped or cut. Binary mutations work on
//! the body inside the frame and frame it again with a correct checksum (most of the time), so
//! they reach the decoders behind the checksum: extreme u64 lengths and counts, NaN and infinite
//! floats, cut or grown bodies. What the parser accepts is then *used*: a scenario plays an
//! episode, a learner config builds its learner and trains, a policy plays, a checkpoint resumes
//! a run and trains on. A panic anywhere is a crash; a refusal must be one line naming the file.
//!
//! `cargo test --test it fuzz::` runs a bounded pass (`EXECS` executions per target, seed 0). For a
//! longer search, `scripts/fuzz.sh` sets `EVASION_FUZZ_EXECS` and `EVASION_FUZZ_SEED`. A crash's
//! input is written to `target/fuzz-crashes/`; once fixed it belongs in `fuzz/regressions/<target>/`,
//! which every pass replays first.

use evasion::agents::policy::PolicyFile;
use evasion::agents::BaselineKind;
use evasion::agents::{ActMode, Percept};
use evasion::experiment::progress::{Progress, RunObserver};
use evasion::experiment::run::{self, RunOutcome};
use evasion::learn::presets::{LearnerConfig, LearnerKind, Preset};
use evasion::learn::qtable::DiscretizerConfig;
use evasion::learn::registry::{agent_from_policy, build_learner};
use evasion::learn::train::Trainer;
use evasion::persist::codec;
use evasion::scenario::{Regime, Scenario};
use evasion::sim::Env;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fs;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// Executions per target in `cargo test` (about 10-20 s per target in a debug build).
const EXECS: u64 = 1500;
/// Fewer for checkpoints: each one resumes a run and trains on.
const CHECKPOINT_EXECS: u64 = 300;
/// Env steps a parsed scenario, policy or learner is exercised for.
const EXERCISE_STEPS: u32 = 300;

fn execs(default: u64) -> u64 {
    match std::env::var("EVASION_FUZZ_EXECS") {
        Ok(v) => {
            let n: u64 = v.parse().expect("EVASION_FUZZ_EXECS is a count");
            // The checkpoint target keeps its ratio to the others.
            n * default / EXECS
        }
        Err(_) => default,
    }
}

fn seed() -> u64 {
    std::env::var("EVASION_FUZZ_SEED")
        .map_or(0, |v| v.parse().expect("EVASION_FUZZ_SEED is a number"))
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// The files of `fuzz/<kind>/<target>/`, sorted (none if the folder is missing).
fn inputs(kind: &str, target: &str) -> Vec<(String, Vec<u8>)> {
    let dir = repo(&format!("fuzz/{kind}/{target}"));
    let Ok(entries) = fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut v: Vec<_> = entries
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                fs::read(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "1",
    "-1",
    "2",
    "8",
    "9",
    "1e308",
    "-1e308",
    "1e-320",
    "nan",
    "inf",
    "-inf",
    "+inf",
    "9223372036854775807",
    "-9223372036854775808",
    "4294967296",
    "65536",
    "100000000",
    "0.5",
    "1.0000001",
    "1e9",
    "3000",
    "-1500.0",
];

const TOKENS: &[&str] = &[
    "=",
    "\n",
    "[",
    "]",
    "[[",
    "]]",
    "\"",
    "'",
    ",",
    "#",
    "{",
    "}",
    ".",
    "true",
    "false",
    "\"\"",
    "[]",
    "{}",
    "x = 1\n",
    "[qtable]\n",
    "[dqn]\n",
    "[selection]\n",
    "[arena]\n",
    "[reward]\n",
    "hidden = []\n",
    "hidden = [0]\n",
    "pursuers = 0\n",
];

/// One mutation of TOML text, keeping it text.
fn mutate_text(bytes: &mut Vec<u8>, others: &[(String, Vec<u8>)], rng: &mut ChaCha8Rng) {
    let n = bytes.len();
    match rng.random_range(0..9) {
        // Replace a run of digits (a number) by an extreme number.
        0..=2 => {
            let starts: Vec<usize> = (0..n)
                .filter(|&i| {
                    bytes[i].is_ascii_digit() && (i == 0 || !bytes[i - 1].is_ascii_alphanumeric())
                })
                .collect();
            if starts.is_empty() {
                return;
            }
            let s = starts[rng.random_range(0..starts.len())];
            let mut e = s;
            while e < n && (bytes[e].is_ascii_alphanumeric() || b".-+_".contains(&bytes[e])) {
                e += 1;
            }
            let with = NUMBERS[rng.random_range(0..NUMBERS.len())].as_bytes();
            bytes.splice(s..e, with.iter().copied());
        }
        3 => {
            let at = rng.random_range(0..=n);
            let t = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
            bytes.splice(at..at, t.iter().copied());
        }
        // A line of another corpus file inserted at a line start.
        4 => {
            let (_, other) = &others[rng.random_range(0..others.len())];
            let lines: Vec<&[u8]> = other.split(|&b| b == b'\n').collect();
            let line = lines[rng.random_range(0..lines.len())];
            let at = line_start(bytes, rng);
            let mut ins = line.to_vec();
            ins.push(b'\n');
            bytes.splice(at..at, ins);
        }
        // Swap or duplicate a line.
        5 => {
            let mut lines: Vec<Vec<u8>> =
                bytes.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
            let (a, b) = (
                rng.random_range(0..lines.len()),
                rng.random_range(0..lines.len()),
            );
            if rng.random_bool(0.5) {
                lines.swap(a, b);
            } else {
                let l = lines[a].clone();
                lines.insert(b, l);
            }
            *bytes = lines.join(&b'\n');
        }
        6 if n > 0 => {
            let s = rng.random_range(0..n);
            let e = (s + rng.random_range(1..=16)).min(n);
            bytes.drain(s..e);
        }
        7 if n > 0 => {
            let i = rng.random_range(0..n);
            bytes[i] ^= 1 << rng.random_range(0..8);
        }
        _ => {
            let at = rng.random_range(0..=n);
            bytes.insert(at, rng.random_range(0x20..0x7f));
        }
    }
}

fn line_start(bytes: &[u8], rng: &mut ChaCha8Rng) -> usize {
    let starts: Vec<usize> = std::iter::once(0)
        .chain(
            (0..bytes.len())
                .filter(|&i| bytes[i] == b'\n')
                .map(|i| i + 1),
        )
        .collect();
    starts[rng.random_range(0..starts.len())]
}

const U64S: &[u64] = &[
    0,
    1,
    2,
    3,
    5,
    255,
    65_536,
    1 << 31,
    1 << 32,
    u32::MAX as u64,
    1 << 40,
    u64::MAX / 2,
    u64::MAX,
];

/// One mutation of a bincode body.
fn mutate_body(body: &mut Vec<u8>, rng: &mut ChaCha8Rng) {
    let n = body.len();
    if n < 8 {
        body.extend((0..8).map(|_| rng.random::<u8>()));
        return;
    }
    match rng.random_range(0..7) {
        // An extreme u64 (a length, a count, a size) at any offset.
        0 | 1 => {
            let at = rng.random_range(0..=n - 8);
            let v = U64S[rng.random_range(0..U64S.len())];
            body[at..at + 8].copy_from_slice(&v.to_le_bytes());
        }
        // A small change to a u64 (lengths off by one).
        2 => {
            let at = rng.random_range(0..=n - 8);
            let v = u64::from_le_bytes(body[at..at + 8].try_into().unwrap());
            let d = [1u64, 2, 4, 8][rng.random_range(0..4)];
            let v = if rng.random_bool(0.5) {
                v.wrapping_add(d)
            } else {
                v.wrapping_sub(d)
            };
            body[at..at + 8].copy_from_slice(&v.to_le_bytes());
        }
        // A NaN, infinite or huge float.
        3 => {
            let at = rng.random_range(0..=n - 4) & !3;
            let f = [
                f32::NAN,
                f32::INFINITY,
                f32::NEG_INFINITY,
                f32::MAX,
                -0.0,
                1e-45,
            ][rng.random_range(0..6)];
            body[at..at + 4].copy_from_slice(&f.to_le_bytes());
        }
        4 => {
            let at = rng.random_range(0..=n - 8);
            let f = [f64::NAN, f64::INFINITY, f64::MAX, -1.0][rng.random_range(0..4)];
            body[at..at + 8].copy_from_slice(&f.to_le_bytes());
        }
        5 => {
            let keep = rng.random_range(0..n);
            body.truncate(keep);
        }
        _ => {
            for _ in 0..rng.random_range(1..8) {
                let i = rng.random_range(0..n);
                body[i] ^= 1 << rng.random_range(0..8);
            }
        }
    }
}

/// A mutated framed file: usually the body mutated and framed again with a valid checksum.
fn mutate_framed(original: &[u8], magic: &[u8; 8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let (version, body) =
        codec::decode(original, magic, 0..=u32::MAX).expect("corpus files are valid");
    let mut body = body.to_vec();
    for _ in 0..rng.random_range(1..=3) {
        mutate_body(&mut body, rng);
    }
    if rng.random_bool(0.9) {
        codec::encode(magic, version, &body)
    } else {
        let mut raw = codec::encode(magic, version, &body);
        let i = rng.random_range(0..raw.len());
        raw[i] ^= 1 << rng.random_range(0..8);
        raw
    }
}

/// Plays up to [`EXERCISE_STEPS`] steps of `agent` on `scenario`.
fn play(scenario: &Scenario, agent: &mut dyn evasion::agents::Agent) {
    let mut env = Env::new(scenario);
    env.reset(7);
    let mut obs = vec![0.0f32; env.observation_size()];
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..EXERCISE_STEPS {
        env.observe(&mut obs);
        let action = agent.act(
            &Percept {
                observation: &obs,
                world: env.world(),
            },
            ActMode::Greedy,
            &mut rng,
        );
        if env.step(action).outcome.is_some() {
            env.reset(rng.next_u64());
        }
    }
}

/// What one target's pass came to.
#[derive(Default, Debug)]
struct Stats {
    execs: u64,
    accepted: u64,
    refused: u64,
    crashes: Vec<String>,
    bad_messages: Vec<String>,
}

/// Runs `exec` on the regression inputs (`fuzz/regressions/<target>/`), then on `n` mutants of
/// `corpus` (name, bytes). `exec` gets the name of the corpus entry the input came from (for a
/// regression input, its file name) and returns `Ok` for an accepted input, else the error line,
/// which must name `origin`.
fn fuzz(
    target: &str,
    corpus: &[(String, Vec<u8>)],
    n: u64,
    origin: &str,
    mut mutate: impl FnMut(&[u8], &mut ChaCha8Rng) -> Vec<u8>,
    mut exec: impl FnMut(&str, &[u8]) -> Result<(), String>,
) -> Stats {
    assert!(!corpus.is_empty(), "fuzz/corpus/{target}/ is empty");
    let mut rng = ChaCha8Rng::seed_from_u64(seed() ^ codec::fnv1a64(target.as_bytes()));
    let crash_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/fuzz-crashes");
    let mut stats = Stats::default();
    let cases = inputs("regressions", target)
        .into_iter()
        .map(|(name, bytes)| (format!("regression {name}"), name, bytes))
        .chain((0..n).map(|i| {
            let (name, base) = &corpus[rng.random_range(0..corpus.len())];
            (
                format!("mutant {i} of {name}"),
                name.clone(),
                mutate(base, &mut rng),
            )
        }));
    for (what, source, input) in cases {
        stats.execs += 1;
        match catch_unwind(AssertUnwindSafe(|| exec(&source, &input))) {
            Ok(Ok(())) => stats.accepted += 1,
            Ok(Err(message)) => {
                stats.refused += 1;
                if message.contains('\n') || !message.contains(origin) {
                    stats.bad_messages.push(format!("{what}: {message}"));
                }
            }
            Err(_) => {
                fs::create_dir_all(&crash_dir).unwrap();
                let file =
                    crash_dir.join(format!("{target}-{source}-{:016x}", codec::fnv1a64(&input)));
                fs::write(&file, &input).unwrap();
                stats
                    .crashes
                    .push(format!("{what} (input saved as {})", file.display()));
            }
        }
    }
    println!(
        "fuzz {target}: {} executions (seed {}), {} accepted, {} refused, {} crashes",
        stats.execs,
        seed(),
        stats.accepted,
        stats.refused,
        stats.crashes.len()
    );
    assert!(
        stats.crashes.is_empty(),
        "{target}: crashes: {:?}",
        stats.crashes
    );
    assert!(
        stats.bad_messages.is_empty(),
        "{target}: errors that are not one line naming {origin}: {:?}",
        &stats.bad_messages[..stats.bad_messages.len().min(5)]
    );
    assert!(
        stats.accepted > 0 && stats.refused > 0,
        "{target}: {stats:?}"
    );
    stats
}

fn text_mutator(target: &str) -> impl FnMut(&[u8], &mut ChaCha8Rng) -> Vec<u8> {
    let others = inputs("corpus", target);
    move |base, rng| {
        let mut bytes = base.to_vec();
        for _ in 0..rng.random_range(1..=4) {
            mutate_text(&mut bytes, &others, rng);
        }
        bytes
    }
}

#[test]
fn fuzz_scenario_toml() {
    let origin = "fuzzed-scenario.toml";
    let corpus = inputs("corpus", "scenario");
    fuzz(
        "scenario",
        &corpus,
        execs(EXECS),
        origin,
        text_mutator("scenario"),
        |_, bytes| {
            let text = std::str::from_utf8(bytes).map_err(|e| format!("{origin}: {e}"))?;
            let scenario = Scenario::from_toml(text, origin).map_err(|e| e.to_string())?;
            // Accepted: it must play.
            play(&scenario, BaselineKind::Flee.build(&scenario).as_mut());
            Ok(())
        },
    );
}

/// Whether building this learner would take more memory or time than a fuzz pass should spend;
/// such configs are parsed and checked, not built.
fn too_large_to_build(c: &LearnerConfig, kind: LearnerKind) -> bool {
    match kind {
        LearnerKind::Dqn => {
            let widths: u64 = c.dqn.hidden.iter().map(|&w| w as u64).sum();
            c.dqn.buffer_capacity > 200_000
                || widths > 2048
                || c.dqn.hidden.len() > 8
                || c.dqn.batch_size > 4096
        }
        LearnerKind::Pqn => {
            let widths: u64 = c.pqn.hidden.iter().map(|&w| w as u64).sum();
            widths > 2048 || c.pqn.hidden.len() > 8 || c.pqn.envs * c.pqn.rollout_steps > 100_000
        }
        // Fitting a codebook takes seconds; the grid builds at once.
        LearnerKind::Qtable => matches!(c.qtable.discretizer, DiscretizerConfig::KMeans(_)),
    }
}

#[test]
fn fuzz_learner_toml() {
    let origin = "fuzzed-learner.toml";
    let scenario = Scenario::load("slow-3").unwrap();
    let base = LearnerConfig::preset(Preset::Tuned, Regime::Slow);
    let mut built = 0u64;
    let corpus = inputs("corpus", "learner");
    fuzz(
        "learner",
        &corpus,
        execs(EXECS),
        origin,
        text_mutator("learner"),
        |_, bytes| {
            let text = std::str::from_utf8(bytes).map_err(|e| format!("{origin}: {e}"))?;
            let config =
                LearnerConfig::from_toml_over(&base, text, origin).map_err(|e| e.to_string())?;
            for kind in [LearnerKind::Qtable, LearnerKind::Dqn, LearnerKind::Pqn] {
                if too_large_to_build(&config, kind) {
                    continue;
                }
                let learner =
                    build_learner(kind, &config, &scenario, 3).map_err(|e| e.to_string())?;
                let mut trainer = Trainer::new(&scenario, learner, 3);
                for _ in 0..EXERCISE_STEPS {
                    trainer.step();
                }
                built += 1;
            }
            Ok(())
        },
    );
    println!("fuzz learner: {built} accepted configs built and trained {EXERCISE_STEPS} steps");
}

#[test]
fn fuzz_policy_files() {
    let origin = "fuzzed-policy.bin";
    let magic = b"EVASIONP";
    fuzz(
        "policy",
        &inputs("corpus", "policy"),
        execs(EXECS),
        origin,
        |base, rng| mutate_framed(base, magic, rng),
        |_, bytes| {
            let file = PolicyFile::from_bytes(bytes, origin).map_err(|e| e.to_string())?;
            let scenario = Scenario::load(&file.facts.scenario)
                .or_else(|_| Scenario::load("slow-3"))
                .unwrap();
            let mut agent =
                agent_from_policy(&file, &scenario, origin).map_err(|e| e.to_string())?;
            play(&scenario, agent.as_mut());
            Ok(())
        },
    );
}

/// Stops a resumed run a few hundred steps after it resumed.
struct StopAfter<'a> {
    flag: &'a AtomicBool,
    start: Option<u64>,
}

impl RunObserver for StopAfter<'_> {
    fn started(&mut self, p: &Progress) {
        self.start = Some(p.env_steps);
    }
    fn progress(&mut self, p: &Progress) {
        if p.env_steps >= self.start.unwrap_or(0) + u64::from(EXERCISE_STEPS) {
            self.flag.store(true, Ordering::Relaxed);
        }
    }
}

#[test]
fn fuzz_checkpoints() {
    // The corpus holds interrupted run folders (`fuzz/corpus/checkpoint/<name>/`); a mutant of
    // one's checkpoint replaces it in a copy of the folder, and the run is resumed from it,
    // trained on and stopped again. Regression inputs are named `<corpus folder>-...`.
    let runs_dir = repo("fuzz/corpus/checkpoint");
    let mut corpus: Vec<(String, Vec<u8>)> = fs::read_dir(&runs_dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .map(|d| {
            let name = d.file_name().unwrap().to_string_lossy().into_owned();
            (name, fs::read(d.join(run::CHECKPOINT_FILE)).unwrap())
        })
        .collect();
    corpus.sort();
    let tmp = tempfile::tempdir().unwrap();
    let work = tmp.path().join("run");
    let origin = work.join(run::CHECKPOINT_FILE).display().to_string();
    let magic = b"EVASIONK";
    fuzz(
        "checkpoint",
        &corpus,
        execs(CHECKPOINT_EXECS),
        &origin,
        |base, rng| mutate_framed(base, magic, rng),
        |source, bytes| {
            let folder = source.split('-').next().unwrap();
            let _ = fs::remove_dir_all(&work);
            fs::create_dir_all(&work).unwrap();
            for name in [run::CONFIG_FILE, run::METRICS_FILE, run::LOG_FILE] {
                fs::copy(runs_dir.join(folder).join(name), work.join(name)).unwrap();
            }
            fs::write(work.join(run::CHECKPOINT_FILE), bytes).unwrap();
            let flag = AtomicBool::new(false);
            let mut observer = StopAfter {
                flag: &flag,
                start: None,
            };
            match run::train(&work, &mut observer, &flag).map_err(|e| e.to_string())? {
                RunOutcome::Interrupted { .. } | RunOutcome::Finished(_) => Ok(()),
            }
        },
    );
}
