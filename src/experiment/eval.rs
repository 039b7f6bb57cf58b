//! Held-out evaluation: greedy play on episode seeds that no training run can draw
//! ([`crate::sim::seeds::eval_episode_seed`] sets the top bit that training seeds clear).
//!
//! Episodes run in parallel on rayon's current pool; each episode's start state and agent RNG
//! come from its index alone, and results are reduced in index order, so the numbers do not depend
//! on the thread count.

use super::{ExperimentError, ImpossibleValue};
use crate::agents::episode::{play_episode, EpisodeSummary};
use crate::agents::policy::PolicyFile;
use crate::agents::BaselineKind;
use crate::agents::{ActMode, Agent};
use crate::analysis::stats::{wilson_interval, Z_95};
use crate::experiment::rollout::record_episode;
use crate::learn::registry::agent_from_policy;
use crate::scenario::Scenario;
use crate::sim::seeds::{agent_seed, eval_episode_seed};
use crate::sim::{Env, Outcome};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What to evaluate: a policy file, or a hand-written baseline by name.
pub type EvalAgent = crate::learn::registry::PlayerName;

/// How to evaluate.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EvalSettings {
    /// Number of held-out episodes, M.
    pub episodes: u64,
    /// Seed base of the held-out stream: episode i starts from `eval_episode_seed(seed_base, i)`.
    pub seed_base: u64,
    /// Write every episode as `episode_<i>.csv` (+ `.meta.json`) into this folder.
    pub record: Option<PathBuf>,
    /// Write every episode, one after another, into this rosbag2 MCAP file ([`crate::record`]).
    pub record_mcap: Option<PathBuf>,
    /// Show a bar of episodes done, their rate and an ETA on stderr, when it is a terminal
    /// ([`crate::experiment::progress::use_bar`]); never on a pipe or a file.
    pub progress: bool,
}

impl EvalSettings {
    /// `episodes` held-out episodes from the stream of `seed_base`, recorded nowhere.
    pub fn new(episodes: u64, seed_base: u64) -> EvalSettings {
        EvalSettings {
            episodes,
            seed_base,
            record: None,
            record_mcap: None,
            progress: false,
        }
    }
}

/// The result of an evaluation (what `evasion eval --json` prints).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalSummary {
    /// The agent: `random`/`straight`/`flee`, or the policy's learner.
    pub agent: String,
    pub scenario: String,
    pub episodes: u64,
    pub seed_base: u64,
    pub escaped: u64,
    pub captured: u64,
    pub timeout: u64,
    /// escaped / episodes.
    pub success_rate: f64,
    /// 95% Wilson score interval of the success rate.
    pub wilson_low: f64,
    pub wilson_high: f64,
    /// Mean time survived (episode length), seconds.
    pub mean_survival_s: f64,
    /// Mean over episodes of the smallest evader-pursuer distance, metres.
    pub mean_closest_m: f64,
    pub mean_return: f64,
}

impl EvalSummary {
    fn from_episodes(
        agent: &str,
        scenario: &Scenario,
        seed_base: u64,
        eps: &[EpisodeSummary],
    ) -> Self {
        let count = |o: Outcome| eps.iter().filter(|e| e.outcome == o).count() as u64;
        let n = eps.len() as u64;
        let escaped = count(Outcome::Escaped);
        let (wilson_low, wilson_high) = wilson_interval(escaped, n, Z_95);
        let mean = |f: fn(&EpisodeSummary) -> f64| eps.iter().map(f).sum::<f64>() / n as f64;
        EvalSummary {
            agent: agent.to_string(),
            scenario: scenario.name.clone(),
            episodes: n,
            seed_base,
            escaped,
            captured: count(Outcome::Captured),
            timeout: count(Outcome::Timeout),
            success_rate: escaped as f64 / n as f64,
            wilson_low,
            wilson_high,
            mean_survival_s: mean(|e| e.survival_s),
            mean_closest_m: mean(|e| e.closest_m),
            mean_return: mean(|e| e.episode_return),
        }
    }

    /// Whether a summary read back (a run's `eval.json`) holds what an evaluation can give:
    /// every episode ends in one of the three outcomes, rates in [0, 1] around the success rate,
    /// finite means. The error names the field and the value.
    pub fn check(&self) -> Result<(), ImpossibleValue> {
        let bad = |key, message| ImpossibleValue { key, message };
        let outcomes = [self.escaped, self.captured, self.timeout]
            .iter()
            .try_fold(0u64, |sum, &n| sum.checked_add(n));
        if self.episodes == 0 || outcomes != Some(self.episodes) {
            return Err(bad(
                "episodes",
                format!(
                    "must be >= 1 and equal escaped + captured + timeout, got {} ({} + {} + {})",
                    self.episodes, self.escaped, self.captured, self.timeout
                ),
            ));
        }
        for (key, v) in [
            ("success_rate", self.success_rate),
            ("wilson_low", self.wilson_low),
            ("wilson_high", self.wilson_high),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(bad(key, format!("must be in [0, 1], got {v}")));
            }
        }
        if !(self.wilson_low <= self.success_rate && self.success_rate <= self.wilson_high) {
            return Err(bad(
                "success_rate",
                format!(
                    "must lie in [wilson_low, wilson_high] = [{}, {}], got {}",
                    self.wilson_low, self.wilson_high, self.success_rate
                ),
            ));
        }
        for (key, v) in [
            ("mean_survival_s", self.mean_survival_s),
            ("mean_closest_m", self.mean_closest_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(key, format!("must be finite and >= 0, got {v}")));
            }
        }
        if !self.mean_return.is_finite() {
            return Err(bad(
                "mean_return",
                format!("must be finite, got {}", self.mean_return),
            ));
        }
        Ok(())
    }

    /// The human-readable lines of `evasion eval`.
    pub fn text(&self) -> String {
        format!(
            "{} on {}: {} held-out episodes (seed base {})\n\
             success rate {:.3} (95% Wilson {:.3}-{:.3}): {} escaped, {} captured, {} timeout\n\
             mean survival {:.1} s, mean closest approach {:.1} m\n",
            self.agent,
            self.scenario,
            self.episodes,
            self.seed_base,
            self.success_rate,
            self.wilson_low,
            self.wilson_high,
            self.escaped,
            self.captured,
            self.timeout,
            self.mean_survival_s,
            self.mean_closest_m
        )
    }
}

fn check_settings(settings: &EvalSettings) -> Result<(), ExperimentError> {
    if settings.episodes == 0 {
        return Err(ExperimentError::Invalid {
            key: "episodes",
            message: "must be >= 1, got 0".into(),
        });
    }
    if let Some(dir) = &settings.record {
        // Recording into a folder that already holds files could overwrite an earlier recording.
        if dir.exists()
            && std::fs::read_dir(dir)
                .map_err(|e| ExperimentError::io(dir, e))?
                .next()
                .is_some()
        {
            return Err(ExperimentError::NotEmpty(dir.display().to_string()));
        }
        std::fs::create_dir_all(dir).map_err(|e| ExperimentError::io(dir, e))?;
    }
    Ok(())
}

/// Evaluates agents made by `make_agent` (called once per worker thread; agents act greedily and
/// keep nothing between episodes that changes their choices).
pub fn evaluate_with(
    make_agent: &(dyn Fn() -> Box<dyn Agent> + Sync),
    label: &str,
    scenario: &Scenario,
    settings: &EvalSettings,
) -> Result<EvalSummary, ExperimentError> {
    check_settings(settings)?;
    if let Some(path) = &settings.record_mcap {
        return evaluate_into_mcap(make_agent, label, scenario, settings, path);
    }
    let bar = episodes_bar(label, scenario, settings);
    let episodes: Vec<EpisodeSummary> = (0..settings.episodes)
        .into_par_iter()
        .map_init(
            || (Env::new(scenario), make_agent()),
            |(env, agent), i| {
                let seed = eval_episode_seed(settings.seed_base, i);
                let mut rng = ChaCha8Rng::seed_from_u64(agent_seed(seed));
                let played = match &settings.record {
                    Some(dir) => {
                        let path = dir.join(format!("episode_{i}.csv"));
                        record_episode(env, agent.as_mut(), seed, ActMode::Greedy, &mut rng, &path)
                            .map_err(|e| ExperimentError::io(&path, e))
                    }
                    None => Ok(play_episode(
                        env,
                        agent.as_mut(),
                        seed,
                        ActMode::Greedy,
                        &mut rng,
                        |_, _| {},
                    )),
                };
                bar.inc(1);
                played
            },
        )
        .collect::<Result<_, _>>()?;
    bar.finish_and_clear();
    let summary = EvalSummary::from_episodes(label, scenario, settings.seed_base, &episodes);
    write_summary(settings, &summary)?;
    Ok(summary)
}

/// The bar of an evaluation's episodes: drawn only when asked and stderr is a terminal.
fn episodes_bar(label: &str, scenario: &Scenario, settings: &EvalSettings) -> ProgressBar {
    if !(settings.progress && crate::experiment::progress::use_bar(false)) {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(settings.episodes), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:30.cyan/blue}] {human_pos}/{human_len} episodes, {rate}, ETA {eta}",
        )
        .expect("a valid template")
        .with_key(
            "rate",
            |state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{:.2} episodes/s", state.per_sec());
            },
        )
        .progress_chars("=> "),
    );
    bar.set_prefix(format!("{label} on {}", scenario.name));
    bar
}

/// With `--record DIR`, the summary beside the episodes as `DIR/summary.json`.
fn write_summary(settings: &EvalSettings, summary: &EvalSummary) -> Result<(), ExperimentError> {
    if let Some(dir) = &settings.record {
        let path = dir.join("summary.json");
        let json = serde_json::to_string_pretty(summary).expect("summary serializes");
        crate::persist::atomic::write_atomic(&path, json.as_bytes())
            .map_err(|e| ExperimentError::io(&path, e))?;
    }
    Ok(())
}

/// Episodes recorded in parallel per chunk and written in index order, so the file is the same
/// for any thread count and memory holds one chunk of traces at a time.
#[cfg(feature = "record")]
const MCAP_CHUNK: u64 = 64;

/// [`evaluate_with`] that also writes every episode into one MCAP file: refused by a build
/// without the recorder.
#[cfg(not(feature = "record"))]
fn evaluate_into_mcap(
    _make_agent: &(dyn Fn() -> Box<dyn Agent> + Sync),
    _label: &str,
    _scenario: &Scenario,
    _settings: &EvalSettings,
    path: &Path,
) -> Result<EvalSummary, ExperimentError> {
    Err(ExperimentError::NoRecorder(path.display().to_string()))
}

/// [`evaluate_with`] that also writes every episode into one MCAP file (and the CSVs, if asked).
#[cfg(feature = "record")]
fn evaluate_into_mcap(
    make_agent: &(dyn Fn() -> Box<dyn Agent> + Sync),
    label: &str,
    scenario: &Scenario,
    settings: &EvalSettings,
    path: &Path,
) -> Result<EvalSummary, ExperimentError> {
    use crate::record::{EpisodeTrace, McapRecorder};
    let mut recorder = McapRecorder::create(path, scenario, label)?;
    let bar = episodes_bar(label, scenario, settings);
    let mut episodes = Vec::with_capacity(settings.episodes as usize);
    let mut start = 0;
    while start < settings.episodes {
        let end = (start + MCAP_CHUNK).min(settings.episodes);
        let played: Vec<(EpisodeSummary, EpisodeTrace)> = (start..end)
            .into_par_iter()
            .map_init(
                || (Env::new(scenario), make_agent()),
                |(env, agent), i| {
                    let seed = eval_episode_seed(settings.seed_base, i);
                    let mut rng = ChaCha8Rng::seed_from_u64(agent_seed(seed));
                    EpisodeTrace::play(env, agent.as_mut(), seed, ActMode::Greedy, &mut rng)
                },
            )
            .collect();
        bar.inc(end - start);
        for (i, (summary, trace)) in (start..end).zip(played) {
            recorder.write_trace(&trace)?;
            if let Some(dir) = &settings.record {
                // The same episode again for its CSV: the game and greedy agents are
                // deterministic, and the RNG is seeded from the episode alone.
                let csv = dir.join(format!("episode_{i}.csv"));
                let mut env = Env::new(scenario);
                let mut agent = make_agent();
                let mut rng = ChaCha8Rng::seed_from_u64(agent_seed(trace.seed));
                record_episode(
                    &mut env,
                    agent.as_mut(),
                    trace.seed,
                    ActMode::Greedy,
                    &mut rng,
                    &csv,
                )
                .map_err(|e| ExperimentError::io(&csv, e))?;
            }
            episodes.push(summary);
        }
        start = end;
    }
    recorder.finish()?;
    bar.finish_and_clear();
    let summary = EvalSummary::from_episodes(label, scenario, settings.seed_base, &episodes);
    write_summary(settings, &summary)?;
    Ok(summary)
}

/// Evaluates a loaded policy on `scenario`; a policy that does not fit the scenario is refused
/// before any episode is played.
pub fn evaluate_policy(
    file: &PolicyFile,
    origin: &str,
    scenario: &Scenario,
    settings: &EvalSettings,
) -> Result<EvalSummary, ExperimentError> {
    // Built once here so a mismatch is an error, not a panic in a worker.
    agent_from_policy(file, scenario, origin)?;
    let make = || agent_from_policy(file, scenario, origin).expect("checked above");
    evaluate_with(&make, file.learner.as_str(), scenario, settings)
}

/// Evaluates the policy file at `path`.
pub fn evaluate_policy_file(
    path: &Path,
    scenario: &Scenario,
    settings: &EvalSettings,
) -> Result<EvalSummary, ExperimentError> {
    let file = PolicyFile::load(path)?;
    evaluate_policy(&file, &path.display().to_string(), scenario, settings)
}

/// Evaluates a hand-written baseline.
pub fn evaluate_baseline(
    kind: BaselineKind,
    scenario: &Scenario,
    settings: &EvalSettings,
) -> Result<EvalSummary, ExperimentError> {
    let make = || kind.build(scenario);
    evaluate_with(&make, kind.as_str(), scenario, settings)
}

/// Evaluates a resolved player ([`crate::experiment::player::resolve`]) on its scenario.
pub fn evaluate_player(
    player: &crate::experiment::player::Player,
    scenario: &Scenario,
    settings: &EvalSettings,
) -> Result<EvalSummary, ExperimentError> {
    use crate::experiment::player::Player;
    match player {
        Player::Baseline(kind) => evaluate_baseline(*kind, scenario, settings),
        Player::Policy { file, path } => {
            evaluate_policy(file, &path.display().to_string(), scenario, settings)
        }
    }
}

/// Evaluates either kind of [`EvalAgent`].
pub fn evaluate(
    agent: &EvalAgent,
    scenario: &Scenario,
    settings: &EvalSettings,
) -> Result<EvalSummary, ExperimentError> {
    match agent {
        EvalAgent::Policy(path) => evaluate_policy_file(path, scenario, settings),
        EvalAgent::Baseline(kind) => evaluate_baseline(*kind, scenario, settings),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let s = Scenario::load("slow-3").unwrap();
        let settings = EvalSettings::new(12, 5);
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| evaluate_baseline(BaselineKind::Random, &s, &settings).unwrap())
        };
        assert_eq!(run(1), run(3));
    }

    #[test]
    fn zero_episodes_is_refused() {
        let s = Scenario::load("slow-3").unwrap();
        let settings = EvalSettings::new(0, 0);
        assert!(evaluate_baseline(BaselineKind::Flee, &s, &settings).is_err());
    }
}
