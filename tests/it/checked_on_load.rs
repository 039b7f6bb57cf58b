//! Every file the program reads, well-formed (a valid frame and checksum, text that parses) but
//! holding a value no run writes, is refused where it is read, in one line naming the file, the
//! key and the value (`docs/formats.md`, "Checked on load"). `damaged_inputs` covers bytes that
//! do not decode; these are bytes that do, re-signed after the edit where the file is framed.

use crate::support::stop_at::interrupted_at;
use evasion::agents::policy::PolicyFile;
use evasion::experiment::compare::AgentSpec;
use evasion::experiment::progress::Silent;
use evasion::experiment::run::{self, RunConfig, RunRequest};
use evasion::learn::presets::{LearnerConfig, LearnerKind, Preset};
use evasion::learn::registry::agent_from_policy;
use evasion::persist::codec;
use evasion::scenario::Scenario;
use evasion::{BaselineKind, CompareSpec};
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(name)
}

/// One line, as every refusal is.
fn one_line(err: String) -> String {
    assert!(!err.contains('\n'), "more than one line: {err}");
    err
}

/// Shipped policy `name` with `from` replaced by `to` in its settings, re-framed and read back as
/// a file written that way would be, and the line its loading on slow-3 is refused with.
fn policy_refusal(name: &str, edit: impl Fn(&mut PolicyFile)) -> String {
    let s = Scenario::load("slow-3").unwrap();
    let file = PolicyFile::load(&shipped(name)).unwrap();
    assert!(
        agent_from_policy(&file, &s, "p.bin").is_ok(),
        "{name} as shipped"
    );
    let mut edited = file.clone();
    edit(&mut edited);
    let resigned = PolicyFile::from_bytes(&edited.to_bytes(), "p.bin").unwrap();
    one_line(
        agent_from_policy(&resigned, &s, "p.bin")
            .err()
            .expect("refused")
            .to_string(),
    )
}

fn set(from: &'static str, to: &'static str) -> impl Fn(&mut PolicyFile) {
    move |file| {
        let edited = file.settings.replace(from, to);
        assert_ne!(edited, file.settings, "{from}");
        file.settings = edited;
    }
}

#[test]
fn qtable_policy_settings_are_checked() {
    for (from, to, expected) in [
        (
            "decision_interval = 4",
            "decision_interval = 0",
            "policy p.bin: bad settings: qtable.decision_interval must be in 1..=1000, got 0",
        ),
        (
            "learning_rate = 0.1",
            "learning_rate = -0.1",
            "policy p.bin: bad settings: qtable.learning_rate must be in (0, 1], got -0.1",
        ),
    ] {
        let err = policy_refusal("policies/slow-3-qtable.bin", set(from, to));
        assert_eq!(err, expected);
    }
}

#[test]
fn dqn_policy_settings_are_checked() {
    let err = policy_refusal(
        "policies/slow-3-dqn.bin",
        set("decision_interval = 4", "decision_interval = 0"),
    );
    assert_eq!(
        err,
        "p.bin could not be decoded: dqn.decision_interval must be in 1..=1000, got 0"
    );
}

#[test]
fn pqn_policy_settings_are_checked() {
    let file = PolicyFile::load(&shipped("policies/slow-3-pqn.bin")).unwrap();
    let line = file
        .settings
        .lines()
        .find(|l| l.starts_with("decision_interval = "))
        .expect("the shipped slow policy holds its decisions")
        .to_string();
    let err = policy_refusal("policies/slow-3-pqn.bin", move |f| {
        f.settings = f.settings.replace(&line, "decision_interval = 0");
    });
    assert_eq!(
        err,
        "p.bin could not be decoded: pqn.decision_interval must be in 1..=1000, got 0"
    );
}

/// The Q-table run every run-folder case starts from: slow-3, the paper's settings (one game,
/// decisions of one step), stopped after about 1200 of its 4000 env steps, so a resume reads
/// its checkpoint, metrics and config.
fn qtable_run(dir: &Path) {
    qtable_run_with(dir, None)
}

/// [`qtable_run`] with the learner settings of file `config` over the paper's.
fn qtable_run_with(dir: &Path, config: Option<PathBuf>) {
    let config = RunRequest {
        scenario: "slow-3".into(),
        pursuers: None,
        agent: LearnerKind::Qtable,
        discretizer: None,
        preset: Preset::Paper,
        config,
        seed: 3,
        steps: 4000,
        init: None,
        guide: None,
        checkpoint_every: 500,
    }
    .resolve()
    .unwrap();
    assert_eq!(config.learner().qtable.decision_interval, 1);
    interrupted_at(dir, &config, 1200);
}

/// `checkpoint.bin` of `dir` with the f64 at `from_end` bytes before the body's end replaced by
/// `value` and the frame re-signed; returns the value it held.
fn edit_checkpoint(dir: &Path, from_end: usize, value: f64) -> f64 {
    let path = dir.join(run::CHECKPOINT_FILE);
    let bytes = fs::read(&path).unwrap();
    let magic: [u8; 8] = bytes[..8].try_into().unwrap();
    let (version, body) = codec::decode(&bytes, &magic, 1..=1).expect("a one-game checkpoint");
    let mut body = body.to_vec();
    let at = body.len() - from_end;
    let was = f64::from_le_bytes(body[at..at + 8].try_into().unwrap());
    body[at..at + 8].copy_from_slice(&value.to_le_bytes());
    fs::write(&path, codec::encode(&magic, version, &body)).unwrap();
    was
}

/// A resume of `dir`, which must be refused; the line.
fn resume_refusal(dir: &Path) -> String {
    let err = run::train(dir, &mut Silent, &AtomicBool::new(true)).expect_err("refused");
    one_line(err.to_string())
}

/// The end of a one-game checkpoint's body: the learner's bytes, then `metrics_rows` and
/// `log_lines` (u64 each), `wall_s` (f64) and `complete` (one byte); the Q-table's bytes end with
/// epsilon (f64) and three u64 counters (`docs/formats.md`, "Checkpoints").
const WALL_S_FROM_END: usize = 8 + 1;
const EPSILON_FROM_END: usize = 8 + 8 + 8 + 1 + 3 * 8 + 8;

#[test]
fn checkpoint_wall_time_is_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    qtable_run(&dir);
    let path = dir.join(run::CHECKPOINT_FILE).display().to_string();
    for value in [f64::NAN, -1.0] {
        let was = edit_checkpoint(&dir, WALL_S_FROM_END, value);
        assert!(was.is_finite() && was >= 0.0, "wall_s {was}");
        assert_eq!(
            resume_refusal(&dir),
            format!("{path}: checkpoint wall_s must be finite and >= 0, got {value}")
        );
        edit_checkpoint(&dir, WALL_S_FROM_END, was);
    }
    assert!(run::train(&dir, &mut Silent, &AtomicBool::new(true)).is_ok());
}

#[test]
fn qtable_checkpoint_epsilon_is_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    qtable_run(&dir);
    let path = dir.join(run::CHECKPOINT_FILE).display().to_string();
    for value in [0.75, f64::NAN] {
        let was = edit_checkpoint(&dir, EPSILON_FROM_END, value);
        assert!((0.02..=0.5).contains(&was), "epsilon {was}");
        assert_eq!(
            resume_refusal(&dir),
            format!("{path}: learner checkpoint: qtable checkpoint epsilon must be in [epsilon_end, epsilon_start] = [0.02, 0.5], got {value}")
        );
        edit_checkpoint(&dir, EPSILON_FROM_END, was);
    }
    assert!(run::train(&dir, &mut Silent, &AtomicBool::new(true)).is_ok());
}

#[test]
fn run_config_values_are_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    qtable_run(&dir);
    let config = dir.join(run::CONFIG_FILE);
    let text = fs::read_to_string(&config).unwrap();
    let path = config.display().to_string();
    for (from, to, expected) in [
        ("steps = 4000", "steps = 0", "steps must be >= 1, got 0"),
        (
            "learning_rate = 0.1",
            "learning_rate = -0.1",
            "qtable.learning_rate must be in (0, 1], got -0.1",
        ),
        (
            "radius = 20.0",
            "radius = -20.0",
            "capture.radius must be > 0, got -20",
        ),
    ] {
        let edited = text.replacen(from, to, 1);
        assert_ne!(edited, text, "{from}");
        fs::write(&config, &edited).unwrap();
        let err = one_line(RunConfig::load(&dir).unwrap_err().to_string());
        assert!(
            err.starts_with(&format!("{path}: ")) && err.ends_with(expected),
            "{err}"
        );
        assert_eq!(resume_refusal(&dir), err);
    }
    fs::write(&config, &text).unwrap();
    assert!(RunConfig::load(&dir).is_ok());
}

#[test]
fn metrics_rows_are_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    qtable_run(&dir);
    let metrics = dir.join(run::METRICS_FILE);
    let text = fs::read_to_string(&metrics).unwrap();
    let header = text.lines().next().unwrap();
    let columns: Vec<&str> = header.split(',').collect();
    let epsilon = columns.iter().position(|&c| c == "epsilon").unwrap();
    let first = text.lines().nth(1).expect("a finished episode");
    let mut cells: Vec<String> = first.split(',').map(String::from).collect();
    cells[epsilon] = "1.5".into();
    let edited = text.replacen(first, &cells.join(","), 1);
    fs::write(&metrics, edited).unwrap();
    let err = one_line(run::read_metrics(&metrics).unwrap_err().to_string());
    assert_eq!(
        err,
        format!(
            "{}: row 1: epsilon must be in [0, 1], got 1.5",
            metrics.display()
        )
    );
    assert_eq!(resume_refusal(&dir), err);
}

#[test]
fn validation_rows_are_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let settings = tmp.path().join("selection.toml");
    fs::write(&settings, "[selection]\nevery = 500\nepisodes = 2\n").unwrap();
    let dir = tmp.path().join("run");
    qtable_run_with(&dir, Some(settings));
    let validation = dir.join(evasion::experiment::selection::VALIDATION_FILE);
    let text = fs::read_to_string(&validation).unwrap();
    let first = text.lines().nth(1).expect("a check before the stop");
    let mut cells: Vec<&str> = first.split(',').collect();
    cells[1] = "1.5";
    fs::write(&validation, text.replacen(first, &cells.join(","), 1)).unwrap();
    assert_eq!(
        resume_refusal(&dir),
        format!(
            "{}: row 1: success_rate must be in [0, 1], got 1.5",
            validation.display()
        )
    );
    fs::write(&validation, &text).unwrap();
    assert!(run::train(&dir, &mut Silent, &AtomicBool::new(true)).is_ok());
}

#[test]
fn compare_folder_files_are_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("c");
    let spec = CompareSpec {
        scenarios: vec!["slow-3".into()],
        pursuers: Vec::new(),
        agents: vec![AgentSpec::Baseline(BaselineKind::Random)],
        seeds: 1,
        steps: 1,
        jobs: 1,
        out: out.clone(),
        eval_episodes: 2,
        eval_seed_base: 0,
        threshold: 0.5,
        preset: Preset::Paper,
        config: None,
        checkpoint_every: 500,
        shard: None,
    };
    evasion::compare(&spec, false, &AtomicBool::new(false)).unwrap();
    let merge = || evasion::experiment::compare::merge(&out).map(drop);
    merge().unwrap();
    let edit_json = |path: &Path, key: &[&str], value: serde_json::Value| {
        let text = fs::read_to_string(path).unwrap();
        let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
        let mut at = &mut json;
        for k in key {
            at = &mut at[*k];
        }
        assert!(!at.is_null(), "{key:?}");
        *at = value;
        fs::write(path, json.to_string()).unwrap();
        text
    };
    let refused = |file: &Path, expected: &str| {
        let err = one_line(merge().unwrap_err().to_string());
        assert_eq!(err, format!("{}: {expected}", file.display()));
    };
    let eval = out.join("runs/slow-3__random/eval.json");
    let original = edit_json(&eval, &["summary", "success_rate"], 1.5.into());
    refused(&eval, "success_rate must be in [0, 1], got 1.5");
    fs::write(&eval, original).unwrap();
    let key = out.join("compare.json");
    let original = edit_json(&key, &["seeds"], 0.into());
    refused(&key, "seeds must be >= 1, got 0");
    fs::write(&key, original).unwrap();
    let shards = out.join("shards.json");
    fs::write(&shards, "{\"shards\":0}").unwrap();
    refused(&shards, "shards must be >= 1, got 0");
    fs::remove_file(&shards).unwrap();
    merge().unwrap();
}

#[test]
fn scenario_values_are_checked() {
    let text = fs::read_to_string(shipped("data/scenarios/slow-3.toml")).unwrap();
    let edited = text.replacen("radius = 20.0", "radius = -20.0", 1);
    assert_ne!(edited, text);
    let err = one_line(
        Scenario::from_toml(&edited, "s.toml")
            .unwrap_err()
            .to_string(),
    );
    assert_eq!(err, "scenario s.toml: capture.radius must be > 0, got -20");
}

#[test]
fn learner_config_values_are_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("c.toml");
    fs::write(&path, "[dqn]\ndecision_interval = 0\n").unwrap();
    let request = RunRequest {
        scenario: "slow-3".into(),
        pursuers: None,
        agent: LearnerKind::Dqn,
        discretizer: None,
        preset: Preset::Tuned,
        config: Some(path.clone()),
        seed: 0,
        steps: 10,
        init: None,
        guide: None,
        checkpoint_every: 500,
    };
    let err = one_line(request.resolve().unwrap_err().to_string());
    assert_eq!(
        err,
        format!(
            "config {}: dqn.decision_interval must be in 1..=1000, got 0",
            path.display()
        )
    );
    let err = LearnerConfig::from_toml("[pqn]\nlambda = 1.5\n", "c.toml").unwrap_err();
    assert_eq!(
        err.to_string(),
        "config c.toml: pqn.lambda must be in [0, 1], got 1.5"
    );
}

#[test]
fn policy_parameters_are_checked() {
    use evasion::learn::nn::mlp::MlpParams;
    use evasion::learn::nn::norm_mlp::NormMlpParams;
    use evasion::learn::qtable::FittedDiscretizer;
    // The fast DQN is the plain network (the slow one the LayerNorm network, whose payload is
    // the PQN policy's layout, checked below).
    let err = policy_refusal("policies/fast-3-dqn.bin", |f| {
        let mut params: MlpParams = bincode::deserialize(&f.payload).unwrap();
        params.weights[1][3] = f32::NAN;
        f.payload = bincode::serialize(&params).unwrap();
    });
    assert_eq!(
        err,
        "p.bin could not be decoded: weight tensor of layer 1 holds NaN, parameters must be finite"
    );
    let err = policy_refusal("policies/slow-3-pqn.bin", |f| {
        let mut params: NormMlpParams = bincode::deserialize(&f.payload).unwrap();
        params.mlp.biases[0][2] = f32::INFINITY;
        f.payload = bincode::serialize(&params).unwrap();
    });
    assert_eq!(
        err,
        "p.bin could not be decoded: bias tensor of layer 0 holds inf, parameters must be finite"
    );
    let err = policy_refusal("policies/slow-3-qtable.bin", |f| {
        let (d, mut values, visits): (FittedDiscretizer, Vec<f32>, Vec<u32>) =
            bincode::deserialize(&f.payload).unwrap();
        values[7] = f32::NAN;
        f.payload = bincode::serialize(&(d, values, visits)).unwrap();
    });
    assert_eq!(
        err,
        "policy p.bin: table value of state 1, action 2 must be finite, got NaN"
    );
}

/// The learner bytes of a fresh `kind` learner on slow-3 with Adam's `beta2` (the f32 after
/// `beta1` = 0.9 in its settings, `docs/formats.md`, "Checkpoints") set to 1.5, and the line a
/// restore refuses them with.
fn adam_refusal(kind: LearnerKind) -> String {
    let s = Scenario::load("slow-3").unwrap();
    let config = LearnerConfig::preset(Preset::Tuned, s.regime);
    let mut learner = evasion::build_learner(kind, &config, &s, 1).unwrap();
    let bytes = learner.checkpoint();
    learner.restore(&bytes).unwrap();
    let betas: Vec<u8> = [0.9f32, 0.999f32]
        .iter()
        .flat_map(|b| b.to_le_bytes())
        .collect();
    let at = bytes
        .windows(8)
        .position(|w| w == betas.as_slice())
        .expect("Adam's settings");
    let mut edited = bytes.clone();
    edited[at + 4..at + 8].copy_from_slice(&1.5f32.to_le_bytes());
    one_line(learner.restore(&edited).unwrap_err().0)
}

#[test]
fn optimiser_state_in_checkpoints_is_checked() {
    assert_eq!(
        adam_refusal(LearnerKind::Dqn),
        "dqn checkpoint: optimiser beta2 is 1.5, the settings give 0.999"
    );
    assert_eq!(
        adam_refusal(LearnerKind::Pqn),
        "pqn checkpoint: optimiser beta2 is 1.5, the settings give 0.999"
    );
}

/// A DQN checkpoint whose target network (the second network in its bytes, `docs/formats.md`,
/// "Checkpoints") is whole but one unit narrower in its first hidden layer than the online one.
#[test]
fn dqn_checkpoint_target_network_sizes_are_checked() {
    use evasion::learn::nn::mlp::MlpParams;
    let s = Scenario::load("slow-3").unwrap();
    // The plain network, whose checkpoint holds bare MLP parameters.
    let mut config = LearnerConfig::preset(Preset::Tuned, s.regime);
    config.dqn.layer_norm = false;
    let mut learner = evasion::build_learner(LearnerKind::Dqn, &config, &s, 1).unwrap();
    let bytes = learner.checkpoint();
    let mut rest = bytes.as_slice();
    let online: MlpParams = bincode::deserialize_from(&mut rest).unwrap();
    let _target: MlpParams = bincode::deserialize_from(&mut rest).unwrap();
    let mut sizes = online.sizes.clone();
    sizes[1] -= 1;
    let narrower = MlpParams {
        weights: sizes.windows(2).map(|w| vec![0.0; w[0] * w[1]]).collect(),
        biases: sizes[1..].iter().map(|&n| vec![0.0; n]).collect(),
        sizes: sizes.clone(),
    };
    let mut edited = bincode::serialize(&online).unwrap();
    bincode::serialize_into(&mut edited, &narrower).unwrap();
    edited.extend_from_slice(rest);
    assert_eq!(
        one_line(learner.restore(&edited).unwrap_err().0),
        format!(
            "dqn checkpoint target network is {sizes:?}, this run's is {:?}",
            online.sizes
        )
    );
}
