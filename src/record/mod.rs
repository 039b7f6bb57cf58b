//! Recording episodes as rosbag2 MCAP files that Rviz 2 (through `ros2 bag play`) and Foxglove
//! open directly (issue #12).
//!
//! # The file
//!
//! A rosbag2 bag in MCAP, as the ROS 2 **Jazzy** `rosbag2_storage_mcap` plugin writes one:
//! header profile `ros2`; one schema per message type, encoded `ros2msg` (the type's `.msg`
//! text with its dependencies appended, see [`msgs::schema_text`]); messages encoded `cdr`
//! (little-endian XCDR1, see [`cdr`]); every channel carries `offered_qos_profiles` (the YAML
//! rosbag2 writes, metadata version 9); a metadata record `rosbag2` with `ROS_DISTRO` and
//! `serialized_metadata` (the bag's `metadata.yaml` content); zstd chunks, message indexes,
//! chunk indexes, statistics and summary offsets (the `mcap` crate's writer, pinned).
//!
//! # Time
//!
//! Log time, publish time and every `header.stamp` are *simulated* time: episode time `t` of the
//! file's episode k is stamped `EPOCH_NS + start_k + t`, where [`EPOCH_NS`] is
//! 2001-09-09T01:46:40Z (10^9 s after the Unix epoch; fixed so that files are reproducible, and not
//! zero because a stamp of 0 means "latest" to tf2). Episode 0 starts at the epoch; each next one
//! starts on the first whole second at least one second after the previous one ended, so episodes
//! follow each other in time without overlapping.
//!
//! # Topics
//!
//! Fixed frame `map`, metres, z = 0; an agent's heading is the direction of its velocity (point
//! masses have no other), kept while it is at rest, and +y (yaw pi/2, the simulator's body frame
//! at rest) before it first moves. A robot's heading is its body's, and its yaw rate its turn rate.
//!
//! | topic | type | when |
//! |---|---|---|
//! | `/tf` | `tf2_msgs/msg/TFMessage` | every state: `map -> evader`, `map -> pursuer_i` |
//! | `/evader/odom`, `/pursuer_i/odom` | `nav_msgs/msg/Odometry` | every state; twist in the body frame |
//! | `/evader/path`, `/pursuer_i/path` | `nav_msgs/msg/Path` | start, every `path_period_s` (10 s), end |
//! | `/markers` | `visualization_msgs/msg/MarkerArray` | episode start, then every `marker_period_s` (60 s) |
//! | `/reward` | `evasion_msgs/msg/StepReward` | every step |
//! | `/episode` | `evasion_msgs/msg/EpisodeInfo` | episode start and end |
//!
//! Paths are decimated (see [`RecordOptions`]): a trail point is kept only once the agent has
//! moved `trail_spacing_m` (default L/50 = 30 m on the shipped arenas, 1% of the arena's width,
//! two steps of travel) from the previous one, and a path is published every 10 s of simulated
//! time and at the end rather than every step. A path holds the whole trail so far, so the full
//! trail at every step would grow the file with the square of the episode length (about 36 MB of
//! raw path messages per agent for a 1000-step episode); decimated, the paths are some 6% of a
//! file, and a trail drawn at arena scale looks the same. Odometry and `/tf` are never decimated:
//! they carry the exact trajectory, and with `/reward` and the MCAP message indexes they are most
//! of a file (a 400-step slow-3 episode is about 180 KB: chunks 120 KB, message indexes 41 KB,
//! schemas and metadata 20 KB; zstd level 1).
//!
//! Markers: the arena walls (grey line strip in `map`), capture circles of radius c (blue) and
//! influence circles of radius rho_0 (orange) around every pursuer, pursuers as blue and the
//! evader as red spheres, and, when [`RecordOptions::body_radius_m`] is set, a disc footprint of
//! that radius around every agent. Moving markers live in the agent's frame with `frame_locked`,
//! so they follow `/tf` between re-publications; they never change within an episode, so they are
//! re-published only every 60 s, for a player that starts or seeks into the middle of one.
//!
//! Each episode is also marked by an MCAP metadata record `evasion_episode` (index, seed,
//! start and end log time, outcome) and the `/episode` messages; the file-level metadata record
//! `evasion` holds the scenario (TOML), the policy label and the epoch.

pub mod cdr;
pub mod msgs;

use crate::agent::{ActMode, Agent};
use crate::episode::{play_episode, EpisodeSummary};
use crate::scenario::{Scenario, MAX_PURSUERS};
use crate::sim::{Action, Env, Outcome, StepResult, World};
use cdr::CdrWriter;
use mcap::records::{MessageHeader, Metadata};
use msgs::{marker_action, marker_type, MarkerSpec, MsgDef};
use rand::RngCore;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The fixed epoch of simulated time: 10^9 s after the Unix epoch (2001-09-09T01:46:40Z), in ns.
pub const EPOCH_NS: u64 = 1_000_000_000 * 1_000_000_000;

/// The ROS 2 distribution whose message definitions and rosbag2 conventions the files follow.
pub const ROS_DISTRO: &str = "jazzy";

/// The fixed frame.
pub const MAP_FRAME: &str = "map";

/// zstd level of the chunks. On these files level 1 is both faster and smaller than zstd's
/// default 3 (measured on a 1000-episode `eval` file: 3% smaller and about 10% faster); levels 6
/// and up save 2-5% more at three to sixty times the time.
const ZSTD_LEVEL: u32 = 1;

/// Target uncompressed chunk size: 4 MiB (the mcap crate defaults to 1 MiB). A metadata
/// record closes the open chunk, so an `eval` file has about one chunk per episode; a whole
/// episode in one chunk compresses 11-15% smaller than in 1 MiB ones (a path repeats the trail of
/// the previous one, which may be a chunk away).
const CHUNK_SIZE: u64 = 4 * 1024 * 1024;

const NS_PER_S: f64 = 1e9;
/// Below this speed (m/s) an agent is at rest and keeps its last heading.
const REST_SPEED: f64 = 1e-9;

/// Why recording failed. Every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot create MCAP file {path}: {source}")]
    Create {
        path: String,
        source: std::io::Error,
    },
    /// The disk refused the bytes (full, read-only, gone): the OS's reason, not the `mcap` crate's
    /// generic "I/O error", so that a full disk says "No space left on device".
    #[error("cannot write MCAP file {path}: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
    /// The `mcap` writer refused the record itself.
    #[error("cannot write MCAP file {path}: {source}")]
    Mcap {
        path: String,
        source: mcap::McapError,
    },
    #[error("cannot finish MCAP file {path}: {source}")]
    Finish {
        path: String,
        source: std::io::Error,
    },
    #[error("MCAP file {path}: {what}")]
    Usage { path: String, what: String },
}

impl RecordError {
    /// A writer's error on `path`, its I/O cause unwrapped.
    fn write(path: &Path, error: mcap::McapError) -> RecordError {
        let path = path.display().to_string();
        match error {
            mcap::McapError::Io(source) => RecordError::Write { path, source },
            source => RecordError::Mcap { path, source },
        }
    }
}

/// What the recorder writes, beyond the scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordOptions {
    /// Keep a trail point once the agent is this far (m) from the previous one; `None` is L/50.
    pub trail_spacing_m: Option<f64>,
    /// Publish the paths every this many simulated seconds (and at each episode's start and end).
    pub path_period_s: f64,
    /// Re-publish the markers every this many simulated seconds (after the episode start).
    pub marker_period_s: f64,
    /// Radius (m) of the agents' bodies, drawn as footprints. The simulator's agents are point
    /// masses, so `None` (the default) draws no footprint; a body model with a size sets it.
    pub body_radius_m: Option<f64>,
}

impl Default for RecordOptions {
    fn default() -> Self {
        RecordOptions {
            trail_spacing_m: None,
            path_period_s: 10.0,
            marker_period_s: 60.0,
            body_radius_m: None,
        }
    }
}

/// What a finished file holds.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordSummary {
    pub path: PathBuf,
    pub episodes: u32,
    pub messages: u64,
    pub bytes: u64,
}

#[derive(Debug, Clone, Copy)]
struct Chan {
    id: u16,
    seq: u32,
    count: u64,
}

#[derive(Debug, Clone, Copy)]
struct TrailPoint {
    ns: u64,
    x: f64,
    y: f64,
    /// The heading as [`msgs::yaw_quaternion`]'s `(z, w)`, computed once per state.
    q: (f64, f64),
}

/// The state of the open episode.
#[derive(Debug)]
struct Episode {
    index: u32,
    seed: u64,
    start_ns: u64,
    last_ns: u64,
    started: bool,
    steps: u32,
    episode_return: f64,
    closest: f64,
    /// Heading of the evader (0) and of each pursuer (1..=n).
    yaw: [f64; MAX_PURSUERS + 1],
    /// `yaw` as [`msgs::yaw_quaternion`]'s `(z, w)`.
    q: [(f64, f64); MAX_PURSUERS + 1],
    last_path_t: f64,
    last_marker_t: f64,
    /// Position of the evader (0) and of each pursuer (1..=n) in the last recorded state.
    pos: [(f64, f64); MAX_PURSUERS + 1],
}

/// The topics, frames and fixed marker geometry of one file.
struct Topics {
    tf: Chan,
    odom: Vec<Chan>,
    path: Vec<Chan>,
    markers: Chan,
    reward: Chan,
    episode: Chan,
    /// `evader`, `pursuer_1`, ...
    frames: Vec<String>,
    /// (topic, type, qos depth) of every channel, in channel order, for the rosbag2 metadata.
    listing: Vec<(String, &'static str, u32)>,
}

/// Writes episodes of one scenario to one MCAP file: [`McapRecorder::create`], then for each
/// episode [`begin_episode`](McapRecorder::begin_episode), [`record_step`](McapRecorder::record_step)
/// for the start state and after every step (the shape of [`play_episode`]'s `on_step`), and
/// [`end_episode`](McapRecorder::end_episode); finally [`finish`](McapRecorder::finish).
///
/// The file is written under a temporary name beside `path` and renamed on `finish`, so a failure
/// or a recorder dropped without `finish` never leaves a partial file under the final name.
pub struct McapRecorder {
    path: PathBuf,
    tmp: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    topics: Topics,
    cdr: CdrWriter,
    options: RecordOptions,
    scenario_name: String,
    policy: String,
    n: usize,
    half_width: f64,
    capture_radius: f64,
    influence_radius: f64,
    dt: f64,
    /// Robot scenarios: headings and yaw rates are the bodies' own.
    robots: bool,
    horizon: f64,
    trail_spacing: f64,
    capture_circle: Vec<[f64; 2]>,
    influence_circle: Vec<[f64; 2]>,
    trails: Vec<Vec<TrailPoint>>,
    episode: Option<Episode>,
    episodes: u32,
    next_start_ns: u64,
    first_ns: Option<u64>,
    last_ns: u64,
}

/// Where the file is written until it is complete.
fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp{}", std::process::id()))
}

/// `offered_qos_profiles` of one publisher as rosbag2 (metadata version 9) serializes it: keep
/// last `depth`, reliable, volatile, automatic liveliness, unset (0) durations. `indent` spaces
/// start every line.
fn qos_yaml(depth: u32, indent: &str) -> String {
    let mut s = String::new();
    let lines = [
        "- history: keep_last".to_string(),
        format!("  depth: {depth}"),
        "  reliability: reliable".into(),
        "  durability: volatile".into(),
        "  deadline:".into(),
        "    sec: 0".into(),
        "    nsec: 0".into(),
        "  lifespan:".into(),
        "    sec: 0".into(),
        "    nsec: 0".into(),
        "  liveliness: automatic".into(),
        "  liveliness_lease_duration:".into(),
        "    sec: 0".into(),
        "    nsec: 0".into(),
        "  avoid_ros_namespace_conventions: false".into(),
    ];
    for l in lines {
        let _ = writeln!(s, "{indent}{l}");
    }
    s
}

/// A YAML double-quoted scalar.
fn yaml_str(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\x{:02x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn circle(radius: f64, segments: usize) -> Vec<[f64; 2]> {
    (0..=segments)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / segments as f64;
            [radius * a.cos(), radius * a.sin()]
        })
        .collect()
}

fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut a = a % t;
    if a > std::f64::consts::PI {
        a -= t;
    } else if a < -std::f64::consts::PI {
        a += t;
    }
    a
}

fn secs_to_ns(t: f64) -> u64 {
    (t * NS_PER_S).round().max(0.0) as u64
}

impl McapRecorder {
    /// Opens `path` (written as a temporary file until [`finish`](Self::finish)) for episodes of
    /// `scenario` played by `policy` (a label such as `flee` or a policy file name).
    pub fn create(
        path: impl AsRef<Path>,
        scenario: &Scenario,
        policy: &str,
    ) -> Result<Self, RecordError> {
        Self::create_with(path, scenario, policy, RecordOptions::default())
    }

    /// [`create`](Self::create) with explicit options.
    pub fn create_with(
        path: impl AsRef<Path>,
        scenario: &Scenario,
        policy: &str,
        options: RecordOptions,
    ) -> Result<Self, RecordError> {
        let path = path.as_ref().to_path_buf();
        let shown = path.display().to_string();
        if path.file_name().is_none() {
            return Err(RecordError::Usage {
                path: shown,
                what: "the path has no file name".into(),
            });
        }
        // Fail before any episode is played, not at the final rename: a trailing slash or an
        // existing directory can never become the file.
        if shown.ends_with(std::path::is_separator) || path.is_dir() {
            return Err(RecordError::Usage {
                path: shown,
                what: "the path names a directory, not a file".into(),
            });
        }
        let tmp = temp_path(&path);
        let file = File::create(&tmp).map_err(|source| RecordError::Create {
            path: shown,
            source,
        })?;
        let wopts = mcap::WriteOptions::new()
            .profile("ros2")
            .library(format!(
                "evasion {} (mcap-rs 0.26)",
                env!("CARGO_PKG_VERSION")
            ))
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .compression_level(ZSTD_LEVEL)
            .chunk_size(Some(CHUNK_SIZE));
        let werr = |source| RecordError::write(&path, source);
        let mut writer = match wopts.create(BufWriter::new(file)) {
            Ok(w) => w,
            Err(source) => {
                let _ = std::fs::remove_file(&tmp);
                return Err(werr(source));
            }
        };
        let n = scenario.pursuers;
        let setup = (|| -> Result<Topics, mcap::McapError> {
            let mut schema_ids: BTreeMap<&'static str, u16> = BTreeMap::new();
            let mut listing = Vec::new();
            let mut add = |writer: &mut mcap::Writer<_>,
                           topic: &str,
                           def: &MsgDef,
                           depth: u32|
             -> Result<Chan, mcap::McapError> {
                let schema = match schema_ids.get(def.name) {
                    Some(&id) => id,
                    None => {
                        let text = msgs::schema_text(def);
                        let id = writer.add_schema(def.name, "ros2msg", text.as_bytes())?;
                        schema_ids.insert(def.name, id);
                        id
                    }
                };
                let mut meta = BTreeMap::new();
                meta.insert("offered_qos_profiles".to_string(), qos_yaml(depth, ""));
                let id = writer.add_channel(schema, topic, "cdr", &meta)?;
                listing.push((topic.to_string(), def.name, depth));
                Ok(Chan {
                    id,
                    seq: 0,
                    count: 0,
                })
            };
            // File-level metadata first: a metadata record closes the open chunk, and the
            // schemas and channels should share the first chunk with the messages.
            let mut meta = BTreeMap::new();
            meta.insert("scenario".to_string(), scenario.name.clone());
            meta.insert("scenario_toml".to_string(), scenario.to_toml());
            meta.insert("policy".to_string(), policy.to_string());
            meta.insert("epoch_ns".to_string(), EPOCH_NS.to_string());
            meta.insert(
                "time".to_string(),
                "simulated: episode k's time t is stamped epoch_ns + start_k + t".to_string(),
            );
            meta.insert("ros_distro".to_string(), ROS_DISTRO.to_string());
            writer.write_metadata(&Metadata {
                name: "evasion".into(),
                metadata: meta,
            })?;
            let mut frames = vec!["evader".to_string()];
            frames.extend((1..=n).map(|i| format!("pursuer_{i}")));
            let episode = add(&mut writer, "/episode", &msgs::EPISODE_INFO, 10)?;
            let tf = add(&mut writer, "/tf", &msgs::TF_MESSAGE, 100)?;
            let mut odom = Vec::new();
            for f in &frames {
                odom.push(add(
                    &mut writer,
                    &format!("/{f}/odom"),
                    &msgs::ODOMETRY,
                    10,
                )?);
            }
            let mut paths = Vec::new();
            for f in &frames {
                paths.push(add(&mut writer, &format!("/{f}/path"), &msgs::PATH, 10)?);
            }
            let markers = add(&mut writer, "/markers", &msgs::MARKER_ARRAY, 10)?;
            let reward = add(&mut writer, "/reward", &msgs::STEP_REWARD, 10)?;
            Ok(Topics {
                tf,
                odom,
                path: paths,
                markers,
                reward,
                episode,
                frames,
                listing,
            })
        })();
        let topics = match setup {
            Ok(t) => t,
            Err(source) => {
                drop(writer);
                let _ = std::fs::remove_file(&tmp);
                return Err(werr(source));
            }
        };
        let l = scenario.arena.half_width;
        let c = scenario.capture.radius;
        let rho0 = scenario.reward.influence_radius;
        Ok(McapRecorder {
            path,
            tmp,
            writer: Some(writer),
            topics,
            cdr: CdrWriter::new(),
            trail_spacing: options.trail_spacing_m.unwrap_or(l / 50.0),
            options,
            scenario_name: scenario.name.clone(),
            policy: policy.to_string(),
            n,
            half_width: l,
            capture_radius: c,
            influence_radius: rho0,
            dt: scenario.time.dt,
            robots: scenario.robot.is_some(),
            horizon: scenario.time.horizon,
            capture_circle: circle(c, 32),
            influence_circle: circle(rho0, 64),
            trails: vec![Vec::new(); n + 1],
            episode: None,
            episodes: 0,
            next_start_ns: EPOCH_NS,
            first_ns: None,
            last_ns: EPOCH_NS,
        })
    }

    /// The final path of the file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Episodes begun so far.
    pub fn episodes(&self) -> u32 {
        self.episodes
    }

    fn usage(&self, what: impl Into<String>) -> RecordError {
        RecordError::Usage {
            path: self.path.display().to_string(),
            what: what.into(),
        }
    }

    /// Starts the next episode (played from `seed`). Its first [`record_step`](Self::record_step)
    /// must be the start state (`None`).
    pub fn begin_episode(&mut self, seed: u64) -> Result<(), RecordError> {
        if let Some(e) = &self.episode {
            return Err(self.usage(format!(
                "episode {} was not ended before the next began",
                e.index
            )));
        }
        let start_ns = self.next_start_ns;
        self.episode = Some(Episode {
            index: self.episodes,
            seed,
            start_ns,
            last_ns: start_ns,
            started: false,
            steps: 0,
            episode_return: 0.0,
            closest: f64::INFINITY,
            yaw: [std::f64::consts::FRAC_PI_2; MAX_PURSUERS + 1],
            q: [msgs::yaw_quaternion(std::f64::consts::FRAC_PI_2); MAX_PURSUERS + 1],
            last_path_t: 0.0,
            last_marker_t: 0.0,
            pos: [(0.0, 0.0); MAX_PURSUERS + 1],
        });
        self.episodes += 1;
        for t in &mut self.trails {
            t.clear();
        }
        Ok(())
    }

    /// Records the world: the start state with `step = None`, then the state after every step
    /// with the action and what the step reported (the arguments of [`play_episode`]'s `on_step`).
    pub fn record_step(
        &mut self,
        world: &World,
        step: Option<(Action, &StepResult)>,
    ) -> Result<(), RecordError> {
        let Some(mut ep) = self.episode.take() else {
            return Err(self.usage("record_step called outside an episode (call begin_episode)"));
        };
        let start = step.is_none();
        let result = self.record_step_in(&mut ep, world, step, start);
        self.episode = Some(ep);
        result
    }

    /// Records a world without the step that led to it (a recording of states alone, such as
    /// the dashboard's): poses, trails and markers, no `/reward`. The first frame of an episode is
    /// its start state.
    pub fn record_frame(&mut self, world: &World) -> Result<(), RecordError> {
        let Some(mut ep) = self.episode.take() else {
            return Err(self.usage("record_frame called outside an episode (call begin_episode)"));
        };
        let start = !ep.started;
        let result = self.record_step_in(&mut ep, world, None, start);
        self.episode = Some(ep);
        result
    }

    fn record_step_in(
        &mut self,
        ep: &mut Episode,
        world: &World,
        step: Option<(Action, &StepResult)>,
        start: bool,
    ) -> Result<(), RecordError> {
        if world.pursuer_count() != self.n {
            return Err(self.usage(format!(
                "the world has {} pursuers but the file was opened for {}",
                world.pursuer_count(),
                self.n
            )));
        }
        match (ep.started, !start) {
            (false, true) => {
                return Err(self.usage(format!(
                    "episode {}: the first record_step must be the start state (None)",
                    ep.index
                )))
            }
            (true, false) => {
                return Err(self.usage(format!(
                    "episode {}: the start state was recorded twice",
                    ep.index
                )))
            }
            _ => {}
        }
        let t = world.time;
        let ns = ep.start_ns + secs_to_ns(t);
        ep.last_ns = ns;
        self.first_ns.get_or_insert(ns);
        self.last_ns = self.last_ns.max(ns);

        // Headings and yaw rates.
        let mut yaw_rate = [0.0; MAX_PURSUERS + 1];
        for (k, a) in std::iter::once(&world.evader)
            .chain(world.pursuers())
            .enumerate()
        {
            ep.pos[k] = (a.pos.x, a.pos.y);
            if self.robots {
                yaw_rate[k] = a.turn_rate;
                ep.yaw[k] = a.heading;
                ep.q[k] = msgs::yaw_quaternion(a.heading);
            } else if a.vel.norm() > REST_SPEED {
                let new = a.vel.y.atan2(a.vel.x);
                if ep.started && self.dt > 0.0 {
                    yaw_rate[k] = wrap_angle(new - ep.yaw[k]) / self.dt;
                }
                ep.yaw[k] = new;
                ep.q[k] = msgs::yaw_quaternion(new);
            }
        }
        let nearest = world.nearest_distance();
        ep.closest = ep.closest.min(nearest);
        if let Some((_, r)) = step {
            ep.steps = world.step;
            ep.episode_return += r.reward.total;
            ep.closest = ep.closest.min(r.min_distance);
        }

        if !ep.started {
            ep.started = true;
            self.write_episode_info(ep, ns, 0, "")?;
        }
        self.write_tf(ep, world, ns)?;
        self.write_odom(ep, world, ns, &yaw_rate)?;
        if let Some((action, r)) = step {
            self.write_reward(ep, ns, world.step, action, r)?;
        }
        // Trails: the first state, then a point every trail_spacing metres.
        for (k, a) in std::iter::once(&world.evader)
            .chain(world.pursuers())
            .enumerate()
        {
            let trail = &mut self.trails[k];
            let far = trail
                .last()
                .is_none_or(|p| (p.x - a.pos.x).hypot(p.y - a.pos.y) >= self.trail_spacing);
            if far {
                trail.push(TrailPoint {
                    ns,
                    x: a.pos.x,
                    y: a.pos.y,
                    q: ep.q[k],
                });
            }
        }
        let eps = 1e-9;
        if start || t - ep.last_path_t >= self.options.path_period_s - eps {
            ep.last_path_t = t;
            self.write_paths(ep, world, ns)?;
        }
        if start {
            ep.last_marker_t = t;
            self.write_markers(ns, true)?;
        } else if t - ep.last_marker_t >= self.options.marker_period_s - eps {
            ep.last_marker_t = t;
            self.write_markers(ns, false)?;
        }
        Ok(())
    }

    /// Ends the open episode with `outcome`: the final paths, the `/episode` end message and the
    /// `evasion_episode` metadata record.
    pub fn end_episode(&mut self, outcome: Outcome) -> Result<(), RecordError> {
        self.end_episode_as(outcome.as_str())
    }

    fn end_episode_as(&mut self, outcome: &str) -> Result<(), RecordError> {
        let Some(ep) = self.episode.take() else {
            return Err(self.usage("end_episode called outside an episode"));
        };
        if !ep.started {
            return Err(self.usage(format!(
                "episode {} ended before its start state was recorded",
                ep.index
            )));
        }
        let ns = ep.last_ns;
        // The final trail, unless the last periodic publication already had this state.
        if ep.steps > 0 && secs_to_ns(ep.last_path_t) + ep.start_ns != ns {
            self.write_final_paths(&ep, ns)?;
        }
        self.write_episode_info(&ep, ns, 1, outcome)?;
        let mut meta = BTreeMap::new();
        meta.insert("episode".to_string(), ep.index.to_string());
        meta.insert("seed".to_string(), ep.seed.to_string());
        meta.insert("start_log_time_ns".to_string(), ep.start_ns.to_string());
        meta.insert("end_log_time_ns".to_string(), ns.to_string());
        meta.insert("outcome".to_string(), outcome.to_string());
        meta.insert("steps".to_string(), ep.steps.to_string());
        meta.insert("policy".to_string(), self.policy.clone());
        meta.insert("scenario".to_string(), self.scenario_name.clone());
        let md = Metadata {
            name: "evasion_episode".into(),
            metadata: meta,
        };
        self.with_writer(|w| w.write_metadata(&md))?;
        // The next episode: on the first whole second at least 1 s after this one ended.
        let s = 1_000_000_000;
        self.next_start_ns = (ns / s + 2) * s;
        Ok(())
    }

    /// Writes the `rosbag2` metadata record and the summary, then moves the file to its final
    /// name. An episode still open is ended with outcome `unfinished`.
    pub fn finish(mut self) -> Result<RecordSummary, RecordError> {
        if self.episode.as_ref().is_some_and(|e| e.started) {
            self.end_episode_as("unfinished")?;
        }
        self.episode = None;
        let rosbag2 = self.rosbag2_metadata();
        self.with_writer(|w| w.write_metadata(&rosbag2))?;
        let shown = self.path.display().to_string();
        let mut writer = self.writer.take().expect("writer present until finish");
        let summary = writer
            .finish()
            .map_err(|source| RecordError::write(&self.path, source))?;
        let ferr = |source| RecordError::Finish {
            path: shown.clone(),
            source,
        };
        let file = writer
            .into_inner()
            .into_inner()
            .map_err(|e| ferr(e.into_error()))?;
        file.sync_all().map_err(ferr)?;
        let bytes = file.metadata().map_err(ferr)?.len();
        drop(file);
        std::fs::rename(&self.tmp, &self.path).map_err(ferr)?;
        if let Some(dir) = self.path.parent() {
            let dir = if dir.as_os_str().is_empty() {
                Path::new(".")
            } else {
                dir
            };
            if let Ok(d) = File::open(dir) {
                let _ = d.sync_all();
            }
        }
        Ok(RecordSummary {
            path: self.path.clone(),
            episodes: self.episodes,
            messages: summary.stats.map(|s| s.message_count).unwrap_or(0),
            bytes,
        })
    }

    /// Records one whole [`EpisodeTrace`].
    pub fn write_trace(&mut self, trace: &EpisodeTrace) -> Result<(), RecordError> {
        self.begin_episode(trace.seed)?;
        for (world, step) in &trace.states {
            self.record_step(world, step.as_ref().map(|(a, r)| (*a, r)))?;
        }
        self.end_episode(trace.outcome)
    }

    fn with_writer<T>(
        &mut self,
        f: impl FnOnce(&mut mcap::Writer<BufWriter<File>>) -> Result<T, mcap::McapError>,
    ) -> Result<T, RecordError> {
        let w = self.writer.as_mut().expect("writer present until finish");
        f(w).map_err(|source| RecordError::write(&self.path, source))
    }

    /// Sends the message in `self.cdr` on `chan` at `ns`.
    fn send(&mut self, chan: fn(&mut Topics) -> &mut Chan, ns: u64) -> Result<(), RecordError> {
        let header = next_header(chan(&mut self.topics), ns);
        self.write_message(&header)
    }

    /// As [`send`](Self::send) for a channel held in a per-agent list.
    fn send_indexed(
        &mut self,
        list: fn(&mut Topics) -> &mut Vec<Chan>,
        k: usize,
        ns: u64,
    ) -> Result<(), RecordError> {
        let header = next_header(&mut list(&mut self.topics)[k], ns);
        self.write_message(&header)
    }

    /// Writes `self.cdr` under `header`.
    fn write_message(&mut self, header: &MessageHeader) -> Result<(), RecordError> {
        let writer = self.writer.as_mut().expect("writer present until finish");
        writer
            .write_to_known_channel(header, self.cdr.as_bytes())
            .map_err(|source| RecordError::write(&self.path, source))
    }

    fn write_tf(&mut self, ep: &Episode, world: &World, ns: u64) -> Result<(), RecordError> {
        let w = &mut self.cdr;
        w.reset();
        w.sequence_len(self.n + 1);
        for (k, a) in std::iter::once(&world.evader)
            .chain(world.pursuers())
            .enumerate()
        {
            msgs::transform_stamped_q(
                w,
                ns,
                MAP_FRAME,
                &self.topics.frames[k],
                a.pos.x,
                a.pos.y,
                ep.q[k],
            );
        }
        self.send(|t| &mut t.tf, ns)
    }

    fn write_odom(
        &mut self,
        ep: &Episode,
        world: &World,
        ns: u64,
        yaw_rate: &[f64; MAX_PURSUERS + 1],
    ) -> Result<(), RecordError> {
        for (k, a) in std::iter::once(&world.evader)
            .chain(world.pursuers())
            .enumerate()
        {
            // World velocity in the body frame (x along the heading). A moving agent heads along
            // its velocity, so that is (speed, 0) exactly; at rest, the (tiny) velocity rotated.
            let speed = a.vel.norm();
            let (bx, by) = if speed > REST_SPEED && !self.robots {
                (speed, 0.0)
            } else {
                let (s, c) = ep.yaw[k].sin_cos();
                (c * a.vel.x + s * a.vel.y, -s * a.vel.x + c * a.vel.y)
            };
            self.cdr.reset();
            msgs::odometry_q(
                &mut self.cdr,
                ns,
                MAP_FRAME,
                &self.topics.frames[k],
                a.pos.x,
                a.pos.y,
                ep.q[k],
                bx,
                by,
                yaw_rate[k],
            );
            self.send_indexed(|t| &mut t.odom, k, ns)?;
        }
        Ok(())
    }

    fn write_reward(
        &mut self,
        ep: &Episode,
        ns: u64,
        step: u32,
        action: Action,
        r: &StepResult,
    ) -> Result<(), RecordError> {
        let b = &r.reward;
        let w = &mut self.cdr;
        w.reset();
        msgs::header(w, ns, MAP_FRAME);
        w.u32(ep.index);
        w.u32(step);
        w.u8(action.index() as u8);
        for v in [b.r_g, b.r_v, b.r_c, b.r_ce, b.r_su, b.r_m, b.bias] {
            w.f64(v);
        }
        w.f64_array(&b.theta);
        w.f64(b.mobility_weight);
        w.f64(b.total);
        w.f64(r.min_distance);
        w.bool(r.terminated);
        w.bool(false); // the game never truncates (`truncated` stays in the message for tools)
        self.send(|t| &mut t.reward, ns)
    }

    fn write_episode_info(
        &mut self,
        ep: &Episode,
        ns: u64,
        event: u8,
        outcome: &str,
    ) -> Result<(), RecordError> {
        let w = &mut self.cdr;
        w.reset();
        msgs::header(w, ns, MAP_FRAME);
        w.u8(event);
        w.u32(ep.index);
        w.string(&self.scenario_name);
        w.string(&self.policy);
        w.u64(ep.seed);
        w.u32(self.n as u32);
        w.f64(self.half_width);
        w.f64(self.capture_radius);
        w.f64(self.influence_radius);
        w.f64(self.dt);
        w.f64(self.horizon);
        w.string(outcome);
        w.u32(ep.steps);
        w.f64((ns - ep.start_ns) as f64 / NS_PER_S);
        w.f64(ep.closest);
        w.f64(ep.episode_return);
        self.send(|t| &mut t.episode, ns)
    }

    /// One agent's path: its trail, then `current` if that is not the trail's last point.
    fn write_path(
        &mut self,
        k: usize,
        ns: u64,
        current: Option<TrailPoint>,
    ) -> Result<(), RecordError> {
        let trail = &self.trails[k];
        let extra = current.filter(|c| trail.last().is_none_or(|p| p.ns != c.ns));
        let w = &mut self.cdr;
        w.reset();
        msgs::header(w, ns, MAP_FRAME);
        w.sequence_len(trail.len() + extra.is_some() as usize);
        for p in trail.iter().chain(extra.iter()) {
            msgs::header(w, p.ns, MAP_FRAME);
            msgs::pose_q(w, p.x, p.y, p.q);
        }
        self.send_indexed(|t| &mut t.path, k, ns)
    }

    fn write_paths(&mut self, ep: &Episode, world: &World, ns: u64) -> Result<(), RecordError> {
        for k in 0..=self.n {
            let a = if k == 0 {
                world.evader
            } else {
                world.pursuers()[k - 1]
            };
            let current = TrailPoint {
                ns,
                x: a.pos.x,
                y: a.pos.y,
                q: ep.q[k],
            };
            self.write_path(k, ns, Some(current))?;
        }
        Ok(())
    }

    /// The paths at the end of an episode: the trail, closed by the last recorded state (which the
    /// trail holds only if it was far enough from the point before).
    fn write_final_paths(&mut self, ep: &Episode, ns: u64) -> Result<(), RecordError> {
        for k in 0..=self.n {
            let (x, y) = ep.pos[k];
            let current = TrailPoint {
                ns,
                x,
                y,
                q: ep.q[k],
            };
            self.write_path(k, ns, Some(current))?;
        }
        Ok(())
    }

    fn write_markers(&mut self, ns: u64, clear_first: bool) -> Result<(), RecordError> {
        let l = self.half_width;
        let c = self.capture_radius;
        let line = (c * 0.15).max(l / 1500.0);
        let body = self.options.body_radius_m;
        let sphere = match body {
            Some(r) => 2.0 * r,
            None => (2.0 * c).max(l / 100.0),
        };
        let corners = [[-l, -l], [l, -l], [l, l], [-l, l], [-l, -l]];
        let blue = [0.2, 0.45, 1.0, 1.0];
        let red = [1.0, 0.0, 0.0, 1.0];
        let n = self.n;
        let count = clear_first as usize + 1 + 1 + 3 * n + if body.is_some() { n + 1 } else { 0 };
        let frames = &self.topics.frames;
        let w = &mut self.cdr;
        w.reset();
        w.sequence_len(count);
        let base = MarkerSpec {
            stamp_ns: ns,
            frame_id: MAP_FRAME,
            ns: "",
            id: 0,
            kind: marker_type::SPHERE,
            action: marker_action::ADD,
            position: [0.0; 3],
            scale: [1.0; 3],
            color: [1.0; 4],
            frame_locked: false,
            points: &[],
        };
        if clear_first {
            msgs::marker(
                w,
                &MarkerSpec {
                    action: marker_action::DELETEALL,
                    ..base
                },
            );
        }
        msgs::marker(
            w,
            &MarkerSpec {
                ns: "arena",
                kind: marker_type::LINE_STRIP,
                scale: [(l / 300.0).max(1.0), 0.0, 0.0],
                color: [0.6, 0.6, 0.6, 1.0],
                points: &corners,
                ..base
            },
        );
        msgs::marker(
            w,
            &MarkerSpec {
                frame_id: &frames[0],
                ns: "evader",
                scale: [sphere; 3],
                color: red,
                frame_locked: true,
                ..base
            },
        );
        for (i, f) in frames.iter().enumerate().skip(1) {
            msgs::marker(
                w,
                &MarkerSpec {
                    frame_id: f,
                    ns: "pursuers",
                    id: i as i32,
                    scale: [sphere; 3],
                    color: blue,
                    frame_locked: true,
                    ..base
                },
            );
            msgs::marker(
                w,
                &MarkerSpec {
                    frame_id: f,
                    ns: "capture_radius",
                    id: i as i32,
                    kind: marker_type::LINE_STRIP,
                    scale: [line, 0.0, 0.0],
                    color: [0.2, 0.45, 1.0, 0.9],
                    frame_locked: true,
                    points: &self.capture_circle,
                    ..base
                },
            );
            msgs::marker(
                w,
                &MarkerSpec {
                    frame_id: f,
                    ns: "influence_radius",
                    id: i as i32,
                    kind: marker_type::LINE_STRIP,
                    scale: [line, 0.0, 0.0],
                    color: [1.0, 0.6, 0.0, 0.6],
                    frame_locked: true,
                    points: &self.influence_circle,
                    ..base
                },
            );
        }
        if let Some(r) = body {
            for (k, f) in frames.iter().enumerate() {
                msgs::marker(
                    w,
                    &MarkerSpec {
                        frame_id: f,
                        ns: "footprint",
                        id: k as i32,
                        kind: marker_type::CYLINDER,
                        scale: [2.0 * r, 2.0 * r, 0.1],
                        color: if k == 0 {
                            [1.0, 0.0, 0.0, 0.35]
                        } else {
                            [0.2, 0.45, 1.0, 0.35]
                        },
                        frame_locked: true,
                        ..base
                    },
                );
            }
        }
        self.send(|t| &mut t.markers, ns)
    }

    /// The `rosbag2` metadata record: `ROS_DISTRO`, and `serialized_metadata`, the YAML of
    /// rosbag2's `BagMetadata` (version 9) as `ros2 bag record` leaves it in `metadata.yaml`.
    fn rosbag2_metadata(&self) -> Metadata {
        let first = self.first_ns.unwrap_or(EPOCH_NS);
        let duration = self.last_ns.saturating_sub(first);
        let mut all = vec![self.topics.tf, self.topics.markers];
        all.extend(&self.topics.odom);
        all.extend(&self.topics.path);
        all.push(self.topics.reward);
        all.push(self.topics.episode);
        let total: u64 = all.iter().map(|c| c.count).sum();
        let count_of = |topic: &str| -> u64 {
            let t = &self.topics;
            match topic {
                "/tf" => t.tf.count,
                "/markers" => t.markers.count,
                "/reward" => t.reward.count,
                "/episode" => t.episode.count,
                other => t
                    .frames
                    .iter()
                    .enumerate()
                    .find_map(|(k, f)| {
                        if other == format!("/{f}/odom") {
                            Some(t.odom[k].count)
                        } else if other == format!("/{f}/path") {
                            Some(t.path[k].count)
                        } else {
                            None
                        }
                    })
                    .unwrap_or(0),
            }
        };
        let file_name = self
            .path
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut y = String::new();
        let _ = writeln!(y, "version: 9");
        let _ = writeln!(y, "storage_identifier: mcap");
        let _ = writeln!(y, "duration:\n  nanoseconds: {duration}");
        let _ = writeln!(y, "starting_time:\n  nanoseconds_since_epoch: {first}");
        let _ = writeln!(y, "message_count: {total}");
        let _ = writeln!(y, "topics_with_message_count:");
        for (topic, ty, depth) in &self.topics.listing {
            let _ = writeln!(y, "  - topic_metadata:");
            let _ = writeln!(y, "      name: {}", yaml_str(topic));
            let _ = writeln!(y, "      type: {}", yaml_str(ty));
            let _ = writeln!(y, "      serialization_format: cdr");
            let _ = writeln!(y, "      offered_qos_profiles:");
            y.push_str(&qos_yaml(*depth, "        "));
            let _ = writeln!(y, "      type_description_hash: \"\"");
            let _ = writeln!(y, "    message_count: {}", count_of(topic));
        }
        let _ = writeln!(y, "compression_format: \"\"");
        let _ = writeln!(y, "compression_mode: \"\"");
        let _ = writeln!(y, "relative_file_paths:\n  - {}", yaml_str(&file_name));
        let _ = writeln!(y, "files:");
        let _ = writeln!(y, "  - path: {}", yaml_str(&file_name));
        let _ = writeln!(
            y,
            "    starting_time:\n      nanoseconds_since_epoch: {first}"
        );
        let _ = writeln!(y, "    duration:\n      nanoseconds: {duration}");
        let _ = writeln!(y, "    message_count: {total}");
        let _ = writeln!(y, "custom_data:");
        let _ = writeln!(y, "  evasion.scenario: {}", yaml_str(&self.scenario_name));
        let _ = writeln!(y, "  evasion.policy: {}", yaml_str(&self.policy));
        let _ = writeln!(y, "  evasion.episodes: \"{}\"", self.episodes);
        let _ = writeln!(y, "  evasion.epoch_ns: \"{EPOCH_NS}\"");
        let _ = writeln!(y, "ros_distro: {ROS_DISTRO}");
        let mut meta = BTreeMap::new();
        meta.insert("ROS_DISTRO".to_string(), ROS_DISTRO.to_string());
        meta.insert("serialized_metadata".to_string(), y);
        Metadata {
            name: "rosbag2".into(),
            metadata: meta,
        }
    }
}

impl Drop for McapRecorder {
    /// A recorder dropped without a successful [`finish`](McapRecorder::finish) removes its
    /// temporary file (after a successful one there is none left).
    fn drop(&mut self) {
        drop(self.writer.take());
        let _ = std::fs::remove_file(&self.tmp);
    }
}

/// Writes one episode known only by its states (`frames`: the start state, then the world after
/// every step) as a one-episode MCAP file; what the dashboard's `m` key saves.
pub fn write_frames(
    path: &Path,
    scenario: &Scenario,
    label: &str,
    seed: u64,
    frames: &[World],
    outcome: Outcome,
) -> Result<RecordSummary, RecordError> {
    let mut rec = McapRecorder::create(path, scenario, label)?;
    rec.begin_episode(seed)?;
    for world in frames {
        rec.record_frame(world)?;
    }
    rec.end_episode(outcome)?;
    rec.finish()
}

/// The header of the next message on `c`, counted.
fn next_header(c: &mut Chan, ns: u64) -> MessageHeader {
    c.seq = c.seq.wrapping_add(1);
    c.count += 1;
    MessageHeader {
        channel_id: c.id,
        sequence: c.seq,
        log_time: ns,
        publish_time: ns,
    }
}

/// One episode kept in memory, to be written later with [`McapRecorder::write_trace`]: parallel
/// evaluation workers each record their episodes as traces, and one thread writes them in order.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeTrace {
    pub seed: u64,
    pub outcome: Outcome,
    /// The start state (with `None`), then the state after every step with its action and result.
    pub states: Vec<(World, Option<(Action, StepResult)>)>,
}

impl EpisodeTrace {
    /// Plays one episode like [`play_episode`] and keeps every state.
    pub fn play(
        env: &mut Env,
        agent: &mut dyn Agent,
        seed: u64,
        mode: ActMode,
        rng: &mut dyn RngCore,
    ) -> (EpisodeSummary, EpisodeTrace) {
        let mut states = Vec::with_capacity(env.scenario().horizon_steps() as usize + 1);
        let summary = play_episode(env, agent, seed, mode, rng, |world, step| {
            states.push((*world, step.map(|(a, r)| (a, *r))));
        });
        let trace = EpisodeTrace {
            seed,
            outcome: summary.outcome,
            states,
        };
        (summary, trace)
    }
}

/// Plays one episode with `agent` from `seed` and writes it as a one-episode MCAP file at `path`;
/// the counterpart of [`crate::rollout::record_episode`] (same arguments, same episode).
pub fn record_episode_mcap(
    env: &mut Env,
    agent: &mut dyn Agent,
    seed: u64,
    mode: ActMode,
    rng: &mut dyn RngCore,
    path: &Path,
) -> Result<EpisodeSummary, RecordError> {
    let mut rec = McapRecorder::create(path, env.scenario(), agent.name())?;
    rec.begin_episode(seed)?;
    let mut failure = None;
    let summary = play_episode(env, agent, seed, mode, rng, |world, step| {
        if failure.is_none() {
            if let Err(e) = rec.record_step(world, step) {
                failure = Some(e);
            }
        }
    });
    if let Some(e) = failure {
        return Err(e);
    }
    rec.end_episode(summary.outcome)?;
    rec.finish()?;
    Ok(summary)
}
