//! The ROS 2 message types the recorder writes: their `.msg` definitions (ROS 2 **Jazzy**), the
//! rosbag2 schema text built from them, and CDR serializers for each.
//!
//! The field lists (names, types, order, constants, defaults) are those of Jazzy's
//! `common_interfaces` (std_msgs, geometry_msgs, nav_msgs, sensor_msgs, visualization_msgs),
//! `geometry2` (tf2_msgs) and `rcl_interfaces` (builtin_interfaces). The upstream files' comments
//! are left out: they do not change the wire format, and every decoder ignores them. Jazzy's
//! `visualization_msgs/Marker` is Humble's plus the `ARROW_STRIP = 12` constant, so the wire
//! format is the same on both distros.
//!
//! A schema is encoded `ros2msg` the way rosbag2 writes it: the top type's text, then for every
//! dependency (depth first, each once, a type's dependencies in sorted order) a newline, a line of
//! 80 `=`, a line `MSG: pkg/Type`, and that type's text.

use super::cdr::CdrWriter;

/// One message type: its full ROS 2 name and `.msg` text.
#[derive(Debug, Clone, Copy)]
pub struct MsgDef {
    /// `pkg/msg/Type`.
    pub name: &'static str,
    pub text: &'static str,
}

macro_rules! defs {
    ($($ident:ident = $name:literal : $text:expr;)*) => {
        $(pub const $ident: MsgDef = MsgDef { name: $name, text: $text };)*
        /// Every type this module knows, dependencies included.
        pub const ALL: &[MsgDef] = &[$($ident),*];
    };
}

defs! {
    TIME = "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec\n";
    DURATION = "builtin_interfaces/msg/Duration": "int32 sec\nuint32 nanosec\n";
    HEADER = "std_msgs/msg/Header": "builtin_interfaces/Time stamp\nstring frame_id\n";
    COLOR_RGBA = "std_msgs/msg/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n";
    POINT = "geometry_msgs/msg/Point": "float64 x\nfloat64 y\nfloat64 z\n";
    QUATERNION = "geometry_msgs/msg/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
    VECTOR3 = "geometry_msgs/msg/Vector3": "float64 x\nfloat64 y\nfloat64 z\n";
    POSE = "geometry_msgs/msg/Pose": "Point position\nQuaternion orientation\n";
    POSE_STAMPED = "geometry_msgs/msg/PoseStamped": "std_msgs/Header header\nPose pose\n";
    POSE_WITH_COVARIANCE = "geometry_msgs/msg/PoseWithCovariance": "Pose pose\nfloat64[36] covariance\n";
    TWIST = "geometry_msgs/msg/Twist": "Vector3 linear\nVector3 angular\n";
    TWIST_WITH_COVARIANCE = "geometry_msgs/msg/TwistWithCovariance": "Twist twist\nfloat64[36] covariance\n";
    TRANSFORM = "geometry_msgs/msg/Transform": "Vector3 translation\nQuaternion rotation\n";
    TRANSFORM_STAMPED = "geometry_msgs/msg/TransformStamped":
        "std_msgs/Header header\nstring child_frame_id\nTransform transform\n";
    TF_MESSAGE = "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms\n";
    ODOMETRY = "nav_msgs/msg/Odometry": "std_msgs/Header header\nstring child_frame_id\n\
        geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n";
    PATH = "nav_msgs/msg/Path": "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n";
    COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n";
    UV_COORDINATE = "visualization_msgs/msg/UVCoordinate": "float32 u\nfloat32 v\n";
    MESH_FILE = "visualization_msgs/msg/MeshFile": "string filename\nuint8[] data\n";
    MARKER = "visualization_msgs/msg/Marker": "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\n\
        int32 CYLINDER=3\nint32 LINE_STRIP=4\nint32 LINE_LIST=5\nint32 CUBE_LIST=6\n\
        int32 SPHERE_LIST=7\nint32 POINTS=8\nint32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\n\
        int32 TRIANGLE_LIST=11\nint32 ARROW_STRIP=12\n\n\
        int32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n\n\
        std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n\
        geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n\
        builtin_interfaces/Duration lifetime\nbool frame_locked\n\
        geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\n\
        string texture_resource\nsensor_msgs/CompressedImage texture\nUVCoordinate[] uv_coordinates\n\
        string text\n\
        string mesh_resource\nMeshFile mesh_file\nbool mesh_use_embedded_materials\n";
    MARKER_ARRAY = "visualization_msgs/msg/MarkerArray": "Marker[] markers\n";
    STEP_REWARD = "evasion_msgs/msg/StepReward": STEP_REWARD_MSG;
    EPISODE_INFO = "evasion_msgs/msg/EpisodeInfo": EPISODE_INFO_MSG;
}

/// `/reward`: one simulator step's reward breakdown (the project's own type; see
/// `evasion::sim::reward::RewardBreakdown`). Stamped at the time after the step.
const STEP_REWARD_MSG: &str = "\
# One simulator step of the evasion engine: the action and the reward terms before weighting.
uint8 ACTION_IDLE=0
uint8 ACTION_FORWARD=1
uint8 ACTION_BACKWARD=2
uint8 ACTION_LEFT=3
uint8 ACTION_RIGHT=4

std_msgs/Header header
uint32 episode          # index of the episode in this file, from 0
uint32 step             # steps taken, 1 for the first step
uint8 action            # the evader's action (eq. 20), one of ACTION_*
float64 r_g             # position-potential term (eq. 23)
float64 r_v             # velocity-potential term (eq. 26)
float64 r_c             # sparse term (eq. 21)
float64 r_ce            # pursuit-centre term (eq. 28)
float64 r_su            # surrounded term (eq. 30)
float64 r_m             # fast-regime mobility term
float64 bias            # d (eq. 31)
float64[5] theta        # weights of r_g, r_v, r_c, r_ce, r_su this step
float64 mobility_weight # weight of r_m this step
float64 total           # the reward
float64 min_distance    # smallest evader-pursuer distance during the step (swept), m
bool terminated
bool truncated
";

/// `/episode`: one message when an episode starts and one when it ends.
const EPISODE_INFO_MSG: &str = "\
# An episode boundary of the evasion engine.
uint8 EVENT_START=0
uint8 EVENT_END=1

std_msgs/Header header
uint8 event              # EVENT_START or EVENT_END
uint32 episode           # index of the episode in this file, from 0
string scenario
string policy            # the evader's policy or baseline
uint64 seed
uint32 pursuers
float64 arena_half_width # L, m: the arena is [-L, L]^2
float64 capture_radius   # c, m
float64 influence_radius # rho_0, m
float64 dt               # s
float64 horizon          # T, s
string outcome           # captured, escaped or timeout; empty at EVENT_START
uint32 steps             # steps taken (0 at EVENT_START)
float64 survival_s       # seconds played
float64 closest_m        # smallest evader-pursuer distance so far, m
float64 episode_return   # undiscounted sum of rewards so far
";

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
];

/// `pkg/msg/Type` or `pkg/Type` -> (`pkg`, `Type`).
fn split_name(name: &str) -> (&str, &str) {
    let (pkg, rest) = name.split_once('/').expect("a type name has a package");
    (pkg, rest.strip_prefix("msg/").unwrap_or(rest))
}

/// The type named `pkg/Type` (as it appears in field declarations).
fn find(short: &str) -> Option<&'static MsgDef> {
    ALL.iter().find(|d| {
        let (p, t) = split_name(d.name);
        let (q, u) = split_name(short);
        p == q && t == u
    })
}

/// The non-primitive field types of `def`, as `pkg/Type`, sorted and deduplicated (a type without
/// a package is in `def`'s package).
pub fn dependencies(def: &MsgDef) -> Vec<String> {
    let (pkg, _) = split_name(def.name);
    let mut deps: Vec<String> = def
        .text
        .lines()
        .filter_map(|line| {
            let line = line.trim_start();
            if line.is_empty() || line.starts_with('#') {
                return None;
            }
            let ty = line.split_whitespace().next()?;
            let ty = ty.split('[').next().unwrap_or(ty);
            if PRIMITIVES.contains(&ty) {
                None
            } else if ty.contains('/') {
                Some(ty.to_string())
            } else {
                Some(format!("{pkg}/{ty}"))
            }
        })
        .collect();
    deps.sort();
    deps.dedup();
    deps
}

/// The `ros2msg` schema data of `def`: its text, then each dependency once (depth first) after an
/// 80-`=` line and `MSG: pkg/Type`.
pub fn schema_text(def: &MsgDef) -> String {
    fn append(def: &MsgDef, seen: &mut Vec<String>, out: &mut String) {
        out.push_str(def.text);
        for dep in dependencies(def) {
            if seen.contains(&dep) {
                continue;
            }
            let dep_def = find(&dep).unwrap_or_else(|| panic!("no definition for {dep}"));
            seen.push(dep.clone());
            out.push('\n');
            out.push_str(&"=".repeat(80));
            out.push_str("\nMSG: ");
            out.push_str(&dep);
            out.push('\n');
            append(dep_def, seen, out);
        }
    }
    let mut out = String::new();
    append(def, &mut Vec::new(), &mut out);
    out
}

/// Nanoseconds as `builtin_interfaces/Time` (`int32 sec`, `uint32 nanosec`).
pub fn time(w: &mut CdrWriter, ns: u64) {
    w.i32((ns / 1_000_000_000) as i32);
    w.u32((ns % 1_000_000_000) as u32);
}

/// `std_msgs/Header`.
pub fn header(w: &mut CdrWriter, stamp_ns: u64, frame_id: &str) {
    time(w, stamp_ns);
    w.string(frame_id);
}

/// A planar pose as `geometry_msgs/Pose`: position (x, y, 0), orientation yaw about +z.
pub fn pose(w: &mut CdrWriter, x: f64, y: f64, yaw: f64) {
    pose_q(w, x, y, yaw_quaternion(yaw));
}

/// The `(z, w)` of the unit quaternion of a rotation by `yaw` about +z (x = y = 0).
pub fn yaw_quaternion(yaw: f64) -> (f64, f64) {
    (yaw * 0.5).sin_cos()
}

/// [`pose`] with the orientation given as [`yaw_quaternion`]'s `(z, w)`.
pub fn pose_q(w: &mut CdrWriter, x: f64, y: f64, (qz, qw): (f64, f64)) {
    vector3(w, x, y, 0.0);
    quaternion(w, 0.0, 0.0, qz, qw);
}

/// `geometry_msgs/Vector3` or `Point` (same layout).
pub fn vector3(w: &mut CdrWriter, x: f64, y: f64, z: f64) {
    w.f64(x);
    w.f64(y);
    w.f64(z);
}

/// `geometry_msgs/Quaternion`.
pub fn quaternion(w: &mut CdrWriter, x: f64, y: f64, z: f64, qw: f64) {
    w.f64(x);
    w.f64(y);
    w.f64(z);
    w.f64(qw);
}

/// `std_msgs/ColorRGBA`.
pub fn color(w: &mut CdrWriter, rgba: [f32; 4]) {
    for c in rgba {
        w.f32(c);
    }
}

/// `geometry_msgs/TransformStamped` of a planar pose.
pub fn transform_stamped(
    w: &mut CdrWriter,
    stamp_ns: u64,
    parent: &str,
    child: &str,
    x: f64,
    y: f64,
    yaw: f64,
) {
    transform_stamped_q(w, stamp_ns, parent, child, x, y, yaw_quaternion(yaw));
}

/// [`transform_stamped`] with the orientation as [`yaw_quaternion`]'s `(z, w)`.
pub fn transform_stamped_q(
    w: &mut CdrWriter,
    stamp_ns: u64,
    parent: &str,
    child: &str,
    x: f64,
    y: f64,
    q: (f64, f64),
) {
    header(w, stamp_ns, parent);
    w.string(child);
    // Transform {Vector3 translation, Quaternion rotation}: the same layout as a Pose.
    pose_q(w, x, y, q);
}

/// `nav_msgs/Odometry` of a planar agent; the twist is in the child (body) frame, as ROS asks.
#[allow(clippy::too_many_arguments)]
pub fn odometry(
    w: &mut CdrWriter,
    stamp_ns: u64,
    parent: &str,
    child: &str,
    x: f64,
    y: f64,
    yaw: f64,
    body_vx: f64,
    body_vy: f64,
    yaw_rate: f64,
) {
    let q = yaw_quaternion(yaw);
    odometry_q(
        w, stamp_ns, parent, child, x, y, q, body_vx, body_vy, yaw_rate,
    );
}

/// [`odometry`] with the orientation as [`yaw_quaternion`]'s `(z, w)`.
#[allow(clippy::too_many_arguments)]
pub fn odometry_q(
    w: &mut CdrWriter,
    stamp_ns: u64,
    parent: &str,
    child: &str,
    x: f64,
    y: f64,
    q: (f64, f64),
    body_vx: f64,
    body_vy: f64,
    yaw_rate: f64,
) {
    header(w, stamp_ns, parent);
    w.string(child);
    pose_q(w, x, y, q);
    w.f64_zeros(36);
    vector3(w, body_vx, body_vy, 0.0);
    vector3(w, 0.0, 0.0, yaw_rate);
    w.f64_zeros(36);
}

/// Marker `type` constants.
pub mod marker_type {
    pub const SPHERE: i32 = 2;
    pub const CYLINDER: i32 = 3;
    pub const LINE_STRIP: i32 = 4;
}

/// Marker `action` constants.
pub mod marker_action {
    pub const ADD: i32 = 0;
    pub const DELETEALL: i32 = 3;
}

/// The parts of a `visualization_msgs/Marker` the recorder sets; everything else (texture, uv
/// coordinates, per-point colours, text, mesh) is written empty.
#[derive(Debug, Clone, Copy)]
pub struct MarkerSpec<'a> {
    pub stamp_ns: u64,
    pub frame_id: &'a str,
    pub ns: &'a str,
    pub id: i32,
    pub kind: i32,
    pub action: i32,
    /// Position of the marker in its frame (z included, to lift discs above lines).
    pub position: [f64; 3],
    pub scale: [f64; 3],
    pub color: [f32; 4],
    pub frame_locked: bool,
    /// Points of a LINE_STRIP, in the marker's frame, z = 0.
    pub points: &'a [[f64; 2]],
}

/// `visualization_msgs/Marker` (Jazzy layout).
pub fn marker(w: &mut CdrWriter, m: &MarkerSpec<'_>) {
    header(w, m.stamp_ns, m.frame_id);
    w.string(m.ns);
    w.i32(m.id);
    w.i32(m.kind);
    w.i32(m.action);
    vector3(w, m.position[0], m.position[1], m.position[2]);
    quaternion(w, 0.0, 0.0, 0.0, 1.0);
    vector3(w, m.scale[0], m.scale[1], m.scale[2]);
    color(w, m.color);
    // lifetime: 0 = forever.
    w.i32(0);
    w.u32(0);
    w.bool(m.frame_locked);
    w.sequence_len(m.points.len());
    for p in m.points {
        vector3(w, p[0], p[1], 0.0);
    }
    w.sequence_len(0); // colors
    w.string(""); // texture_resource

    // texture: sensor_msgs/CompressedImage {header, format, data}
    header(w, 0, "");
    w.string("");
    w.bytes(&[]);
    w.sequence_len(0); // uv_coordinates
    w.string(""); // text
    w.string(""); // mesh_resource

    // mesh_file: visualization_msgs/MeshFile {filename, data}
    w.string("");
    w.bytes(&[]);
    w.bool(false); // mesh_use_embedded_materials
}
