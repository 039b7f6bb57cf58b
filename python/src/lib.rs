//! `evasion._core`: the Python face of the `evasion` library. It converts arguments, arrays and
//! errors and nothing more; the game, the batched core, the pursuer observations and the policies
//! are the library's (`evasion::sim`, `evasion::sim::batch`, `evasion::experiment::two_sided`,
//! `evasion::learn::registry::ObservationPolicy`).
//!
//! Each class keeps its Rust state in a `Mutex` only to be `Sync` as PyO3 requires; `&mut self`
//! methods reach it with `get_mut`, which takes no lock.

use evasion::agents::policy::PolicyFile;
use evasion::experiment::info::describe_policy;
use evasion::experiment::player::PlayerSource;
use evasion::experiment::two_sided::TwoSidedGame;
use evasion::learn::registry::ObservationPolicy;
use evasion::scenario::{Scenario, BUILTIN};
use evasion::sim::batch::{BatchEnv, BatchOutput};
use evasion::sim::seeds::{stream_episode_seed, validation_episode_seed};
use evasion::sim::{Action, StepResult};
use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::sync::Mutex;

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A built-in scenario or a TOML path, with the optional pursuer count and time-aware override.
fn load_scenario(name: &str, pursuers: Option<usize>, time_aware: bool) -> PyResult<Scenario> {
    let s = Scenario::load_with_pursuers(name, pursuers).map_err(value_error)?;
    if !time_aware || s.observation.time_aware {
        return Ok(s);
    }
    let mut spec = s.to_spec();
    spec.observation.time_aware = true;
    spec.check(name).map_err(value_error)
}

fn action(i: i64) -> PyResult<Action> {
    usize::try_from(i)
        .ok()
        .filter(|&i| i < Action::COUNT)
        .map(Action::from_index)
        .ok_or_else(|| value_error(format!("action must be in 0..{}, got {i}", Action::COUNT)))
}

/// A seed from Python: an integer (or numpy integer) in [0, 2**64).
fn seed_arg(seed: &Bound<'_, PyAny>) -> PyResult<u64> {
    seed.extract::<u64>()
        .map_err(|_| value_error(format!("seed must be an integer in [0, 2**64), got {seed}")))
}

/// Refuses an observation with a NaN or infinite entry: a policy's greedy choice on it would be
/// arbitrary. `size` is one observation's length (`obs` may hold a batch of them).
fn finite_observations(obs: &[f32], size: usize) -> PyResult<()> {
    match obs.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) if obs.len() == size => Err(value_error(format!(
            "observation entry {i} is {}; observations must be finite",
            obs[i]
        ))),
        Some(i) => Err(value_error(format!(
            "observation {} entry {} is {}; observations must be finite",
            i / size,
            i % size,
            obs[i]
        ))),
    }
}

/// Reward terms of a step in the order `Game.REWARD_TERMS` names them.
fn reward_terms(r: &StepResult) -> [f64; 8] {
    let b = &r.reward;
    [b.r_g, b.r_v, b.r_c, b.r_ce, b.r_su, b.r_m, b.bias, b.total]
}

/// The names of the built-in scenarios.
#[pyfunction]
fn scenarios() -> Vec<&'static str> {
    BUILTIN.iter().map(|(n, _)| *n).collect()
}

/// Start-state seed of episode `episode` of a stream seeded `seed` (`evasion::sim::seeds`).
#[pyfunction]
fn episode_seed(seed: u64, episode: u64) -> u64 {
    stream_episode_seed(seed, episode)
}

/// Start-state seeds of validation episodes `0..episodes` of the run seeded `run_seed`, as uint64:
/// the episodes evasion's snapshot selection plays (`evasion::sim::seeds::validation_episode_seed`,
/// the training half of the seed space). Env `i` of a vector env reset with them plays episode `i`.
#[pyfunction]
fn validation_seeds(py: Python<'_>, run_seed: u64, episodes: u64) -> Bound<'_, PyArray1<u64>> {
    let seeds: Vec<u64> = (0..episodes)
        .map(|i| validation_episode_seed(run_seed, i))
        .collect();
    PyArray1::from_vec(py, seeds)
}

/// `evasion eval --json` from Python: `player` (a baseline name, a policy file, a run folder or
/// a shipped policy's name) greedily on the CLI's held-out episodes `0..episodes` of `seed_base`,
/// on the scenario it learned unless `scenario` names one; the summary as a dict with the keys
/// and values of `evasion eval --json`.
#[pyfunction]
#[pyo3(signature = (player, scenario=None, episodes=100, seed_base=0, any_scenario=false))]
fn evaluate<'py>(
    py: Python<'py>,
    player: &str,
    scenario: Option<&str>,
    episodes: u64,
    seed_base: u64,
    any_scenario: bool,
) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    use evasion::experiment::eval::{evaluate_player, EvalSettings};
    use evasion::experiment::player::{resolve, PlayError, PlayRequest};
    let (player, s) = resolve(&PlayRequest {
        player: player.to_string(),
        scenario: scenario.map(str::to_string),
        pursuers: None,
        any_scenario,
    })
    .map_err(|e| match e {
        PlayError::OtherScenario(inner) => {
            value_error(format!("{inner}; any_scenario=True plays it there anyway"))
        }
        other => value_error(other),
    })?;
    let settings = EvalSettings::new(episodes, seed_base);
    let summary = py
        .detach(|| evaluate_player(&player, &s, &settings))
        .map_err(value_error)?;
    let d = pyo3::types::PyDict::new(py);
    d.set_item("agent", &summary.agent)?;
    d.set_item("scenario", &summary.scenario)?;
    for (key, n) in [
        ("episodes", summary.episodes),
        ("seed_base", summary.seed_base),
        ("escaped", summary.escaped),
        ("captured", summary.captured),
        ("timeout", summary.timeout),
    ] {
        d.set_item(key, n)?;
    }
    for (key, x) in [
        ("success_rate", summary.success_rate),
        ("wilson_low", summary.wilson_low),
        ("wilson_high", summary.wilson_high),
        ("mean_survival_s", summary.mean_survival_s),
        ("mean_closest_m", summary.mean_closest_m),
        ("mean_return", summary.mean_return),
    ] {
        d.set_item(key, x)?;
    }
    Ok(d)
}

/// One game. `evader`: None when the evader's action comes with each step, else a baseline name or
/// a policy path that plays it; `control_pursuers`: the pursuers' actions come with each step.
#[pyclass(module = "evasion._core")]
struct Game {
    game: Mutex<TwoSidedGame>,
    scenario: Scenario,
    pursuer_actions: Vec<Action>,
    /// The seed stream being played: its seed and the episode's index in it (None before the
    /// first reset).
    stream: Option<(u64, u64)>,
}

impl Game {
    fn game(&mut self) -> &mut TwoSidedGame {
        self.game
            .get_mut()
            .expect("never poisoned: no lock is taken")
    }
    fn game_ref(&self) -> std::sync::MutexGuard<'_, TwoSidedGame> {
        self.game.lock().expect("never poisoned")
    }
}

#[pymethods]
impl Game {
    #[classattr]
    const REWARD_TERMS: [&'static str; 8] =
        ["r_g", "r_v", "r_c", "r_ce", "r_su", "r_m", "bias", "total"];

    #[new]
    #[pyo3(signature = (scenario, pursuers=None, time_aware=false, evader=None, control_pursuers=false))]
    fn new(
        scenario: &str,
        pursuers: Option<usize>,
        time_aware: bool,
        evader: Option<&str>,
        control_pursuers: bool,
    ) -> PyResult<Self> {
        if evader.is_some() && !control_pursuers {
            return Err(value_error(
                "both sides scripted: control the evader or the pursuers",
            ));
        }
        let s = load_scenario(scenario, pursuers, time_aware)?;
        let game = TwoSidedGame::new(&s, evader, control_pursuers).map_err(value_error)?;
        Ok(Game {
            game: Mutex::new(game),
            pursuer_actions: vec![Action::Idle; s.pursuers],
            scenario: s,
            stream: None,
        })
    }

    /// Starts an episode and returns its start-state seed: with `seed`, episode 0 of the stream
    /// seeded `seed` (the start state `Env::reset(seed)` draws); without, the stream's next
    /// episode (`evasion::sim::seeds::stream_episode_seed`).
    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, seed: Option<&Bound<'_, PyAny>>) -> PyResult<u64> {
        let (stream, episode) = match (seed, self.stream) {
            (Some(seed), _) => (seed_arg(seed)?, 0),
            (None, Some((stream, episode))) => (stream, episode + 1),
            (None, None) => return Err(value_error("the first reset needs a seed")),
        };
        self.stream = Some((stream, episode));
        let start = stream_episode_seed(stream, episode);
        self.game().reset(start);
        Ok(start)
    }

    /// The start-state seed of the episode being played (None before the first reset).
    #[getter]
    fn episode_seed(&self) -> Option<u64> {
        self.stream
            .map(|(stream, episode)| stream_episode_seed(stream, episode))
    }

    /// One step; returns `(terms, outcome, min_distance)`: the reward terms (`REWARD_TERMS`), the
    /// outcome (`"captured"`, `"escaped"`, `"timeout"`) on the step that ends the episode, else
    /// None, and the step's swept closest distance.
    #[pyo3(signature = (evader_action, pursuer_actions=None))]
    fn step(
        &mut self,
        evader_action: i64,
        pursuer_actions: Option<PyReadonlyArray1<'_, i64>>,
    ) -> PyResult<([f64; 8], Option<&'static str>, f64)> {
        let evader = action(evader_action)?;
        if self.game().env().is_done() {
            return Err(value_error(
                "step after the episode ended; call reset first",
            ));
        }
        if let Some(acts) = pursuer_actions {
            if !self.game().pursuers_controlled() {
                return Err(value_error(
                    "the pursuers are scripted: pass no pursuer actions",
                ));
            }
            let acts = acts.as_slice().map_err(value_error)?;
            if acts.len() != self.pursuer_actions.len() {
                return Err(value_error(format!(
                    "{} pursuer actions given, {} pursuers",
                    acts.len(),
                    self.pursuer_actions.len()
                )));
            }
            for (slot, &a) in self.pursuer_actions.iter_mut().zip(acts) {
                *slot = action(a)?;
            }
        } else if self.game().pursuers_controlled() {
            return Err(value_error(
                "the pursuers are controlled: pass their actions",
            ));
        }
        let acts = std::mem::take(&mut self.pursuer_actions);
        let r = self.game().step(evader, &acts);
        self.pursuer_actions = acts;
        Ok((
            reward_terms(&r),
            r.outcome.map(|o| o.as_str()),
            r.min_distance,
        ))
    }

    /// Writes the evader's observation into `out` (float32, length `observation_size`).
    fn observe(&self, out: &Bound<'_, PyArray1<f32>>) -> PyResult<()> {
        let mut out = out.readwrite();
        let out = out.as_slice_mut().map_err(value_error)?;
        if out.len() != self.scenario.observation_size() {
            return Err(value_error("observation buffer of the wrong length"));
        }
        self.game_ref().env().observe(out);
        Ok(())
    }

    /// Writes pursuer `i`'s observation into `out` (float32, length `pursuer_observation_size`).
    fn observe_pursuer(&self, i: usize, out: &Bound<'_, PyArray1<f32>>) -> PyResult<()> {
        let game = self.game_ref();
        let env = game.env();
        if i >= env.world().pursuer_count() {
            return Err(value_error(format!("no pursuer {i}")));
        }
        let mut out = out.readwrite();
        let out = out.as_slice_mut().map_err(value_error)?;
        if out.len() != env.pursuer_observation_size() {
            return Err(value_error("observation buffer of the wrong length"));
        }
        env.observe_pursuer(i, out);
        Ok(())
    }

    /// The state as a float64 array of shape (1 + pursuers, 4): rows evader, pursuer 1..n; columns
    /// x, y, vx, vy (metres, m/s).
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let game = self.game_ref();
        let w = game.env().world();
        let rows: Vec<Vec<f64>> = std::iter::once(&w.evader)
            .chain(w.pursuers())
            .map(|a| vec![a.pos.x, a.pos.y, a.vel.x, a.vel.y])
            .collect();
        PyArray2::from_vec2(py, &rows).expect("rows of equal length")
    }

    #[getter]
    fn time(&self) -> f64 {
        self.game_ref().env().world().time
    }
    #[getter]
    fn step_count(&self) -> u32 {
        self.game_ref().env().world().step
    }
    #[getter]
    fn closest_approach(&self) -> f64 {
        self.game_ref().env().closest_approach()
    }
    #[getter]
    fn observation_size(&self) -> usize {
        self.scenario.observation_size()
    }
    #[getter]
    fn pursuer_observation_size(&self) -> usize {
        self.game_ref().env().pursuer_observation_size()
    }
    #[getter]
    fn pursuers(&self) -> usize {
        self.scenario.pursuers
    }
    #[getter]
    fn evader_controlled(&self) -> bool {
        self.game_ref().evader_controlled()
    }
    #[getter]
    fn pursuers_controlled(&self) -> bool {
        self.game_ref().pursuers_controlled()
    }
    #[getter]
    fn scenario_name(&self) -> String {
        self.scenario.name.clone()
    }
    #[getter]
    fn half_width(&self) -> f64 {
        self.scenario.arena.half_width
    }
    #[getter]
    fn capture_radius(&self) -> f64 {
        self.scenario.capture.radius
    }
    #[getter]
    fn horizon_steps(&self) -> u32 {
        self.scenario.horizon_steps()
    }
    /// `"slow"` or `"fast"`.
    #[getter]
    fn regime(&self) -> &'static str {
        match self.scenario.regime {
            evasion::scenario::Regime::Slow => "slow",
            evasion::scenario::Regime::Fast => "fast",
        }
    }
}

/// `num_envs` games stepped together in Rust (`evasion::sim::batch`), writing into numpy arrays
/// this object owns and keeps for its whole life (read them through the getters once).
#[pyclass(module = "evasion._core")]
struct Batch {
    core: Mutex<BatchEnv>,
    actions: Vec<Action>,
    observations: Py<PyArray2<f32>>,
    rewards: Py<PyArray1<f64>>,
    terminated: Py<PyArray1<bool>>,
    truncated: Py<PyArray1<bool>>,
    outcomes: Py<PyArray1<u8>>,
}

#[pymethods]
impl Batch {
    #[new]
    #[pyo3(signature = (scenario, num_envs, pursuers=None, time_aware=false, threads=1))]
    fn new(
        py: Python<'_>,
        scenario: &str,
        num_envs: usize,
        pursuers: Option<usize>,
        time_aware: bool,
        threads: usize,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(value_error("num_envs must be >= 1, got 0"));
        }
        if threads == 0 {
            return Err(value_error("threads must be >= 1, got 0"));
        }
        let s = load_scenario(scenario, pursuers, time_aware)?;
        let core = BatchEnv::new(&s, num_envs, threads);
        let size = core.observation_size();
        Ok(Batch {
            core: Mutex::new(core),
            actions: vec![Action::Idle; num_envs],
            observations: PyArray2::zeros(py, [num_envs, size], false).unbind(),
            rewards: PyArray1::zeros(py, num_envs, false).unbind(),
            terminated: PyArray1::zeros(py, num_envs, false).unbind(),
            truncated: PyArray1::zeros(py, num_envs, false).unbind(),
            outcomes: PyArray1::zeros(py, num_envs, false).unbind(),
        })
    }

    /// Starts env i's seed stream at `seeds[i]` (uint64, one per env) and writes the first
    /// observations into `observations`.
    fn reset(&mut self, py: Python<'_>, seeds: PyReadonlyArray1<'_, u64>) -> PyResult<()> {
        let seeds = seeds.as_slice().map_err(value_error)?;
        let core = self.core.get_mut().expect("never poisoned");
        if seeds.len() != core.num_envs() {
            return Err(value_error(format!(
                "{} seeds given, {} envs",
                seeds.len(),
                core.num_envs()
            )));
        }
        let mut obs = self.observations.bind(py).readwrite();
        let obs = obs.as_slice_mut().map_err(value_error)?;
        py.detach(|| core.reset(seeds, obs));
        Ok(())
    }

    /// Steps every env with `actions` (int64, one per env, in 0..5) without the GIL, writing the
    /// observations, rewards, terminated, truncated and outcome arrays in place.
    fn step(&mut self, py: Python<'_>, actions: PyReadonlyArray1<'_, i64>) -> PyResult<()> {
        let acts = actions.as_slice().map_err(value_error)?;
        if acts.len() != self.actions.len() {
            return Err(value_error(format!(
                "{} actions given, {} envs",
                acts.len(),
                self.actions.len()
            )));
        }
        for (slot, &a) in self.actions.iter_mut().zip(acts) {
            *slot = action(a)?;
        }
        let (mut obs, mut rew, mut term, mut trunc, mut outc) = (
            self.observations.bind(py).readwrite(),
            self.rewards.bind(py).readwrite(),
            self.terminated.bind(py).readwrite(),
            self.truncated.bind(py).readwrite(),
            self.outcomes.bind(py).readwrite(),
        );
        let out = BatchOutput {
            observations: obs.as_slice_mut().map_err(value_error)?,
            rewards: rew.as_slice_mut().map_err(value_error)?,
            terminated: term.as_slice_mut().map_err(value_error)?,
            truncated: trunc.as_slice_mut().map_err(value_error)?,
            outcomes: outc.as_slice_mut().map_err(value_error)?,
        };
        let core = self.core.get_mut().expect("never poisoned");
        let actions = &self.actions;
        py.detach(|| core.step(actions, out));
        Ok(())
    }

    #[getter]
    fn observations(&self, py: Python<'_>) -> Py<PyArray2<f32>> {
        self.observations.clone_ref(py)
    }
    #[getter]
    fn rewards(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.rewards.clone_ref(py)
    }
    #[getter]
    fn terminated(&self, py: Python<'_>) -> Py<PyArray1<bool>> {
        self.terminated.clone_ref(py)
    }
    #[getter]
    fn truncated(&self, py: Python<'_>) -> Py<PyArray1<bool>> {
        self.truncated.clone_ref(py)
    }
    /// 0 running, 1 captured, 2 escaped, 3 timeout (on the step that ended the episode).
    #[getter]
    fn outcomes(&self, py: Python<'_>) -> Py<PyArray1<u8>> {
        self.outcomes.clone_ref(py)
    }
    #[getter]
    fn num_envs(&self) -> usize {
        self.actions.len()
    }
    #[getter]
    fn observation_size(&self) -> usize {
        self.core.lock().expect("never poisoned").observation_size()
    }
    #[getter]
    fn threads(&self) -> usize {
        self.core.lock().expect("never poisoned").threads()
    }
}

/// A saved policy (`policies/*.bin`) played greedily from observations.
#[pyclass(module = "evasion._core")]
struct Policy {
    player: Mutex<ObservationPolicy>,
    /// What `evasion info` prints of the file: its repr.
    description: String,
    /// The file it was read from (a shipped name resolved to its path).
    path: String,
    learner: &'static str,
    scenario: String,
}

#[pymethods]
impl Policy {
    /// Loads `path` (a policy file, a run folder or a shipped policy's name), checked against
    /// `scenario` (default: the scenario the policy was trained on, with its pursuer count); a
    /// scenario other than the one it learned is refused unless `any_scenario`.
    #[staticmethod]
    #[pyo3(signature = (path, scenario=None, any_scenario=false))]
    fn load(path: &str, scenario: Option<&str>, any_scenario: bool) -> PyResult<Policy> {
        let resolved = match PlayerSource::resolve(path).map_err(value_error)? {
            PlayerSource::Policy(p) => p,
            PlayerSource::Baseline(kind) => {
                return Err(value_error(format!(
                    "`{}` is a baseline, not a policy file",
                    kind.as_str()
                )))
            }
        };
        let path = &resolved.display().to_string();
        let file = PolicyFile::load(&resolved).map_err(value_error)?;
        let s = match scenario {
            Some(name) => load_scenario(name, None, false)?,
            None => load_scenario(&file.facts.scenario, Some(file.facts.pursuers), false)?,
        };
        // The game observed as the policy learned it: the time and start margins are sensors.
        let s = file.facts.observing(&s).map_err(value_error)?;
        let player = ObservationPolicy::new(&file, &s, path).map_err(value_error)?;
        if !any_scenario {
            file.check_trained_on(&s, path).map_err(|e| {
                value_error(format!("{e}; any_scenario=True plays it there anyway"))
            })?;
        }
        Ok(Policy {
            description: describe_policy(&file, &resolved),
            path: path.clone(),
            player: Mutex::new(player),
            learner: file.learner.as_str(),
            scenario: s.name.clone(),
        })
    }

    /// The greedy action: an int for one observation of shape (size,), an int64 array for a
    /// batch of shape (batch, size).
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        obs: PyReadonlyArrayDyn<'py, f32>,
    ) -> PyResult<Py<PyAny>> {
        let player = self.player.get_mut().expect("never poisoned");
        let size = player.observation_size();
        let shape = obs.shape().to_vec();
        match shape.as_slice() {
            [n] if *n == size => {
                let data = obs.as_slice().map_err(value_error)?;
                finite_observations(data, size)?;
                let a = player.act(data).index();
                Ok(a.into_pyobject(py)?.into_any().unbind())
            }
            [_, n] if *n == size => {
                let data = obs.as_slice().map_err(value_error)?;
                finite_observations(data, size)?;
                let actions: Vec<i64> = data
                    .chunks_exact(size)
                    .map(|row| player.act(row).index() as i64)
                    .collect();
                Ok(PyArray1::from_vec(py, actions).into_any().unbind())
            }
            _ => Err(value_error(format!(
                "observations must have shape ({size},) or (batch, {size}), got {shape:?}"
            ))),
        }
    }

    /// What the file holds, as `evasion info` prints it.
    fn __repr__(&self) -> String {
        self.description.trim_end().to_string()
    }

    /// The file it was read from.
    #[getter]
    fn path(&self) -> String {
        self.path.clone()
    }

    /// Env steps each decision holds its action for: ask at steps 0, k, 2k, .. of an episode
    /// and play the answer until the next (1: every step).
    #[getter]
    fn decision_interval(&self) -> usize {
        self.player
            .lock()
            .expect("never poisoned")
            .decision_interval()
    }

    #[getter]
    fn observation_size(&self) -> usize {
        self.player
            .lock()
            .expect("never poisoned")
            .observation_size()
    }
    /// `"qtable"`, `"dqn"` or `"pqn"`.
    #[getter]
    fn learner(&self) -> &'static str {
        self.learner
    }
    #[getter]
    fn scenario(&self) -> String {
        self.scenario.clone()
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(episode_seed, m)?)?;
    m.add_function(wrap_pyfunction!(validation_seeds, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_class::<Game>()?;
    m.add_class::<Batch>()?;
    m.add_class::<Policy>()?;
    Ok(())
}
