//! The ROS 1 route of docs/recordings.md, run for real: tests/rviz_ros1/run.sh records a rollout
//! with the binary (`--mcap` and the trajectory CSV), converts the bag with `rosbags-convert` (the
//! pinned rosbags of tests/mcap_requirements.txt, in the .venv of scripts/py-test-env.sh), reads
//! it back with Debian's rosbag, plays it with `rosbag play --clock` into Rviz 1 on
//! data/rviz/evasion_ros1.rviz under Xvfb and takes a screenshot. This test checks the ROS 1 bag
//! against the MCAP file (topics, types, counts, the last reward and episode record), then the
//! picture alone: the evader's and the pursuers' colours where the CSV's last state and the config's
//! fixed view put them (and not the other's colour there), and the walls on the arena's edges
//! (and not 50 m off them).
//!
//! Needs Debian's rviz, ros-core, python3-rosbag, xvfb, x11-apps and netpbm (.ci/run installs
//! them) and PyPI for the venv. It runs with `CI=true` (as .ci/run sets) or `EVASION_FULL_TESTS=1`
//! and then fails if a tool is missing; otherwise it prints SKIPPED. The run's files stay in
//! target/tmp/rviz_ros1/ to look at (shot.png; docs/img/rviz1.png is one).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn opted_in() -> bool {
    std::env::var("CI").as_deref() == Ok("true")
        || std::env::var("EVASION_FULL_TESTS").as_deref() == Ok("1")
}

/// A line on the terminal even when the test passes (the harness captures `println!`).
fn say(line: &str) {
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// `rosbags-convert` of the pinned test venv, made (or brought up to its requirements) on first use.
fn rosbags_convert() -> PathBuf {
    let exe = root().join(".venv/bin/rosbags-convert");
    if !exe.exists() {
        let made = Command::new("bash")
            .arg(root().join("scripts/py-test-env.sh"))
            .status()
            .is_ok_and(|s| s.success());
        assert!(
            made && exe.exists(),
            "scripts/py-test-env.sh could not install rosbags into .venv (python3 -m venv and PyPI \
             access needed)"
        );
    }
    exe
}

/// The colours of the evader's and the pursuers' spheres (src/record/markers.rs), which Rviz shades.
const EVADER: [u8; 3] = [255, 0, 0];
const PURSUER: [u8; 3] = [51, 115, 255];

/// What the test needs of the shipped config: its fixed view and background.
struct View {
    scale: f64,
    x: f64,
    y: f64,
    angle: f64,
    background: [u8; 3],
}

/// The value of `key` among `section`'s lines indented by `indent` spaces.
fn value<'a>(section: &'a str, indent: usize, key: &str) -> &'a str {
    let prefix = format!("{}{key}: ", " ".repeat(indent));
    section
        .lines()
        .find_map(|l| l.strip_prefix(&prefix))
        .unwrap_or_else(|| panic!("no `{key}` in the config's section:\n{section}"))
        .trim()
}

fn colour(text: &str) -> [u8; 3] {
    let v: Vec<u8> = text.split(';').map(|c| c.trim().parse().unwrap()).collect();
    [v[0], v[1], v[2]]
}

fn view_of(config: &str) -> View {
    let start = config
        .find("\n  Views:\n    Current:\n")
        .expect("a current view");
    let rest = &config[start..];
    let current = &rest[..rest.find("\n    Saved:").expect("the view's end")];
    assert_eq!(value(current, 6, "Class"), "rviz/TopDownOrtho");
    assert_eq!(value(current, 6, "Target Frame"), "<Fixed Frame>");
    assert_eq!(value(config, 4, "Fixed Frame"), "map");
    let num = |k: &str| value(current, 6, k).parse::<f64>().unwrap();
    View {
        scale: num("Scale"),
        x: num("X"),
        y: num("Y"),
        angle: num("Angle"),
        background: colour(value(config, 4, "Background Color")),
    }
}

/// An 8-bit binary PPM (P6), as netpbm writes it.
struct Image {
    w: usize,
    h: usize,
    rgb: Vec<u8>,
}

impl Image {
    fn read(path: &Path) -> Image {
        let bytes = std::fs::read(path).unwrap();
        // Four whitespace-separated header fields, then one whitespace byte, then the pixels.
        let mut fields = Vec::new();
        let mut i = 0;
        while fields.len() < 4 {
            while bytes[i].is_ascii_whitespace() {
                i += 1;
            }
            let start = i;
            while !bytes[i].is_ascii_whitespace() {
                i += 1;
            }
            fields.push(std::str::from_utf8(&bytes[start..i]).unwrap().to_string());
        }
        assert_eq!(fields[0], "P6", "{} is not a binary PPM", path.display());
        assert_eq!(fields[3], "255", "8-bit samples");
        let (w, h) = (fields[1].parse().unwrap(), fields[2].parse().unwrap());
        let rgb = bytes[i + 1..].to_vec();
        assert_eq!(rgb.len(), w * h * 3, "{} is truncated", path.display());
        Image { w, h, rgb }
    }

    fn at(&self, x: i64, y: i64) -> [u8; 3] {
        assert!(
            (0..self.w as i64).contains(&x) && (0..self.h as i64).contains(&y),
            "pixel ({x}, {y}) is off the {}x{} screen",
            self.w,
            self.h
        );
        let k = (y as usize * self.w + x as usize) * 3;
        [self.rgb[k], self.rgb[k + 1], self.rgb[k + 2]]
    }
}

/// Rviz's render panel: the first and last columns and rows in which the background colour is
/// common (the rest of the window is Qt's light widgets); returns its centre in pixel units.
fn panel_centre(img: &Image, bg: [u8; 3]) -> (f64, f64) {
    let mut cols = vec![0usize; img.w];
    let mut rows = vec![0usize; img.h];
    for (y, row) in rows.iter_mut().enumerate() {
        for (x, col) in cols.iter_mut().enumerate() {
            if img.at(x as i64, y as i64) == bg {
                *col += 1;
                *row += 1;
            }
        }
    }
    let span = |counts: &[usize]| {
        let common = counts.iter().max().unwrap() / 8;
        let first = counts.iter().position(|&c| c > common).unwrap();
        let last = counts.iter().rposition(|&c| c > common).unwrap();
        (first, last + 1)
    };
    let (x0, x1) = span(&cols);
    let (y0, y1) = span(&rows);
    assert!(
        x1 - x0 > img.w / 2 && y1 - y0 > img.h / 2,
        "no render panel of the background colour {bg:?}: columns {x0}..{x1}, rows {y0}..{y1}"
    );
    ((x0 + x1) as f64 / 2.0, (y0 + y1) as f64 / 2.0)
}

/// Where TopDownOrtho puts the point (x, y) of the fixed frame: the panel's centre is the view's
/// (X, Y), `Scale` pixels a metre, the view turned by `Angle`, screen y downwards.
fn to_pixel(view: &View, centre: (f64, f64), x: f64, y: f64) -> (f64, f64) {
    let (s, c) = view.angle.sin_cos();
    let (dx, dy) = (x - view.x, y - view.y);
    (
        centre.0 + view.scale * (c * dx + s * dy),
        centre.1 - view.scale * (-s * dx + c * dy),
    )
}

/// `p` is `c` lit: a multiple of it (Rviz shades a sphere from its full colour at the middle to
/// about half at the rim).
fn shade_of(p: [u8; 3], c: [u8; 3]) -> bool {
    let (p, c) = (p.map(f64::from), c.map(f64::from));
    let k = (p[0] * c[0] + p[1] * c[1] + p[2] * c[2]) / (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
    (0.45..=1.1).contains(&k) && (0..3).all(|i| (p[i] - k * c[i]).abs() <= 24.0)
}

/// The most pixels of colour `c` in a 5x5 block centred within `reach` pixels of `at`: a sphere
/// 10 px across fills such a block (but for the frame's axes drawn over it), a 1-px trail never.
fn blob(img: &Image, at: (f64, f64), c: [u8; 3], reach: i64) -> usize {
    let (u, v) = (at.0.floor() as i64, at.1.floor() as i64);
    let mut best = 0;
    for dv in -reach..=reach {
        for du in -reach..=reach {
            let n = (-2..=2)
                .flat_map(|j| (-2..=2).map(move |i| (i, j)))
                .filter(|&(i, j)| shade_of(img.at(u + du + i, v + dv + j), c))
                .count();
            best = best.max(n);
        }
    }
    best
}

/// Across a line at `at` (horizontal or not), within 4 px: whether a coloured pixel (a trail, an
/// agent, a circle) is there, and how much brighter than the background its grey pixels are in
/// sum (a wall: 100 or more, a grid line along the profile: about 35, the background: 0).
fn across(img: &Image, bg: [u8; 3], at: (f64, f64), horizontal: bool) -> (bool, f64) {
    let (u, v) = (at.0.floor() as i64, at.1.floor() as i64);
    let base = bg.iter().map(|&b| f64::from(b)).sum::<f64>() / 3.0;
    let mut coloured = false;
    let mut excess = 0.0;
    for k in -4..=4 {
        let p = if horizontal {
            img.at(u, v + k)
        } else {
            img.at(u + k, v)
        };
        let (lo, hi) = (*p.iter().min().unwrap(), *p.iter().max().unwrap());
        if hi - lo > 40 {
            coloured = true;
        } else if hi - lo <= 12 {
            let mean = p.iter().map(|&b| f64::from(b)).sum::<f64>() / 3.0;
            excess += (mean - base).max(0.0);
        }
    }
    (coloured, excess)
}

/// Along the square of half-width `a`: per edge (bottom, top, left, right), the samples where a
/// wall is seen, where something coloured hides the line, and where nothing is. Samples lie
/// between the grid's 100 m lines, so a grid line never runs along a profile.
fn walls_along(img: &Image, view: &View, centre: (f64, f64), a: f64, l: f64) -> Vec<[usize; 3]> {
    const WALL: f64 = 60.0;
    let mut edges = Vec::new();
    for edge in 0..4 {
        let mut seen = [0usize; 3];
        let mut t = -l + 50.0;
        while t < l {
            let (x, y, horizontal) = match edge {
                0 => (t, -a, true),
                1 => (t, a, true),
                2 => (-a, t, false),
                _ => (a, t, false),
            };
            let (coloured, excess) = across(
                img,
                view.background,
                to_pixel(view, centre, x, y),
                horizontal,
            );
            seen[if excess >= WALL {
                0
            } else if coloured {
                1
            } else {
                2
            }] += 1;
            t += 100.0;
        }
        edges.push(seen);
    }
    edges
}

/// `rosbag info --yaml`'s topics: name -> (type, messages).
fn rosbag_topics(yaml: &str) -> BTreeMap<String, (String, u64)> {
    let mut topics = BTreeMap::new();
    let mut lines = yaml.lines().skip_while(|l| *l != "topics:").skip(1);
    while let Some(l) = lines.next() {
        let Some(name) = l.strip_prefix("    - topic: ") else {
            break;
        };
        let ty = lines.next().unwrap().trim().strip_prefix("type: ").unwrap();
        let n = lines
            .next()
            .unwrap()
            .trim()
            .strip_prefix("messages: ")
            .unwrap();
        topics.insert(name.to_string(), (ty.to_string(), n.parse().unwrap()));
    }
    topics
}

#[test]
fn rviz1_draws_a_converted_rollout_where_the_trajectory_says() {
    if !opted_in() {
        say(
            "SKIPPED rviz1_draws_a_converted_rollout_where_the_trajectory_says: set \
             EVASION_FULL_TESTS=1 to run it (needs apt-get install rviz ros-core python3-rosbag \
             xvfb x11-apps netpbm; CI=true runs it too)",
        );
        return;
    }
    let scratch = Path::new(env!("CARGO_TARGET_TMPDIR")).join("rviz_ros1");
    let _ = std::fs::remove_dir_all(&scratch);
    let config_path = root().join("data/rviz/evasion_ros1.rviz");
    let out = Command::new("bash")
        .arg(root().join("tests/rviz_ros1/run.sh"))
        .arg(env!("CARGO_BIN_EXE_evasion"))
        .arg(rosbags_convert())
        .arg(&config_path)
        .arg(&scratch)
        .output()
        .expect("bash runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    say(&format!("{stdout}{stderr}"));
    assert_ne!(
        out.status.code(),
        Some(77),
        "the Rviz test was asked for but cannot run: {}",
        stdout.trim()
    );
    assert!(
        out.status.success(),
        "tests/rviz_ros1/run.sh failed (its files are in {})",
        scratch.display()
    );

    // The ROS 1 bag holds every topic of the MCAP file, each with the ROS 1 name of its type and
    // all of its messages, and Debian's rosbag decodes them all.
    let mcap_bytes = std::fs::read(scratch.join("r.mcap")).unwrap();
    let summary = mcap::Summary::read(&mcap_bytes).unwrap().unwrap();
    let stats = summary.stats.as_ref().unwrap();
    let mut expected = BTreeMap::new();
    for (id, c) in &summary.channels {
        let ty = c.schema.as_ref().unwrap().name.replace("/msg/", "/");
        expected.insert(c.topic.clone(), (ty, stats.channel_message_counts[id]));
    }
    assert_eq!(expected.len(), 12, "slow-3's topics: {expected:?}");
    let info = std::fs::read_to_string(scratch.join("info.yaml")).unwrap();
    assert_eq!(
        rosbag_topics(&info),
        expected,
        "rosbag info of the converted bag"
    );
    let decoded = std::fs::read_to_string(scratch.join("decoded.txt")).unwrap();
    let counts: BTreeMap<String, (String, u64)> = decoded
        .lines()
        .filter_map(|l| l.strip_prefix("count "))
        .map(|l| {
            let (topic, n) = l.split_once(' ').unwrap();
            (
                topic.to_string(),
                (expected[topic].0.clone(), n.parse().unwrap()),
            )
        })
        .collect();
    assert_eq!(counts, expected, "messages Debian's rosbag decoded");

    // Our own messages keep their fields: the last step's reward and the episode's end record
    // are the CSV's and the rollout's.
    let csv = std::fs::read_to_string(scratch.join("r.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let last: Vec<&str> = csv.lines().last().unwrap().split(',').collect();
    let col = |name: &str| last[header.iter().position(|h| *h == name).unwrap()];
    let reward: f64 = col("reward").parse().unwrap();
    let steps = csv.lines().count() - 2;
    let line = |prefix: &str| {
        decoded
            .lines()
            .find_map(|l| l.strip_prefix(prefix))
            .unwrap_or_else(|| panic!("no `{prefix}` line in decoded.txt:\n{decoded}"))
            .to_string()
    };
    let r = line("reward ");
    let (step, total) = r.split_once(' ').unwrap();
    assert_eq!(step.parse::<usize>().unwrap(), steps);
    assert_eq!(
        total.parse::<f64>().unwrap(),
        reward,
        "the last /reward's total"
    );
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(scratch.join("r.meta.json")).unwrap())
            .unwrap();
    assert_eq!(
        line("episode "),
        format!(
            "slow-3 planner 3 {} {steps}",
            meta["outcome"].as_str().unwrap()
        ),
        "the last /episode record"
    );

    // The picture. The view from the shipped config, the render panel found by its background.
    let config = std::fs::read_to_string(&config_path).unwrap();
    let view = view_of(&config);
    let img = Image::read(&scratch.join("shot.ppm"));
    let centre = panel_centre(&img, view.background);
    let at = |x: &str, y: &str| {
        let (x, y) = (col(x).parse().unwrap(), col(y).parse().unwrap());
        to_pixel(&view, centre, x, y)
    };
    let evader = at("evader_x", "evader_y");
    let n = meta["n"].as_u64().unwrap() as usize;
    let pursuers: Vec<_> = (1..=n)
        .map(|i| at(&format!("p{i}_x"), &format!("p{i}_y")))
        .collect();
    // A 5x5 block is 25 pixels: 15 of the colour is the sphere. The other side's colour may be
    // there as a 1-px trail that passed the place, crossing itself at most a few times (a
    // pursuer can end on the evader's trail: 8/25 seen), never as the block a sphere fills.
    let e = blob(&img, evader, EVADER, 3);
    assert!(
        e >= 15,
        "the evader's red at {evader:?}: {e}/25 pixels (see {})",
        scratch.display()
    );
    let e = blob(&img, evader, PURSUER, 3);
    assert!(
        e < 15,
        "the pursuers' blue at the evader's place {evader:?}: {e}/25"
    );
    for (i, &p) in pursuers.iter().enumerate() {
        let b = blob(&img, p, PURSUER, 3);
        assert!(b >= 15, "pursuer {}'s blue at {p:?}: {b}/25 pixels", i + 1);
        let b = blob(&img, p, EVADER, 3);
        assert!(
            b < 15,
            "the evader's red at pursuer {}'s place {p:?}: {b}/25",
            i + 1
        );
    }

    // The walls: on every edge of the arena a grey line wherever no trail or agent hides it, and
    // none on the squares 50 m inside and outside.
    let l = meta["L"].as_f64().unwrap();
    let edges = ["bottom", "top", "left", "right"];
    for (name, [wall, hidden, nothing]) in edges.iter().zip(walls_along(&img, &view, centre, l, l))
    {
        assert!(
            nothing == 0 && wall >= 5,
            "{name} wall: seen at {wall}, hidden at {hidden}, missing at {nothing} of {} places",
            wall + hidden + nothing
        );
    }
    for off in [-50.0, 50.0] {
        for (name, [wall, _, _]) in edges
            .iter()
            .zip(walls_along(&img, &view, centre, l + off, l))
        {
            assert!(
                wall <= 1,
                "a wall {off} m off the {name} edge at {wall} places"
            );
        }
    }
    say(&format!(
        "rviz-ros1: picture checked: {} (evader at {evader:.0?}, panel centre {centre:?})",
        scratch.join("shot.png").display()
    ));
}
