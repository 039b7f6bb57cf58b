//! The shipped Rviz configs show what the recorder writes, checked against the topics of a recorded
//! file so that neither can drift from it: data/rviz/evasion.rviz (Rviz 2, the MCAP bag as it is)
//! and data/rviz/evasion_ros1.rviz (Rviz 1, the bag converted to ROS 1; docs/recordings.md). Both
//! have fixed frame `map`, a TF display, the marker array and every agent's path for the shipped
//! scenarios' pursuer counts, each trail in the same colour; Rviz 2 also draws every agent's
//! odometry (Rviz 1's TF frames are the same poses). tests/it/rviz_ros1.rs opens the Rviz 1 one.

use evasion::record::McapRecorder;
use evasion::scenario::Scenario;
use std::collections::BTreeMap;

/// One display of a config: its class, the topic it subscribes to and its colour, if any.
#[derive(Debug)]
struct Display {
    class: String,
    topic: Option<String>,
    color: Option<String>,
}

/// The displays of an Rviz config (1 or 2), in order. A display is a list item indented by four
/// spaces under `Displays:`; its own keys are indented by six. Rviz 1 names a topic on the
/// `Topic:` (or `Marker Topic:`) line, Rviz 2 in the `Value:` under `Topic:`.
fn displays(text: &str) -> Vec<Display> {
    let start = text.find("\n  Displays:\n").expect("a Displays list") + "\n  Displays:\n".len();
    let mut blocks: Vec<Vec<String>> = Vec::new();
    for line in text[start..].lines() {
        if let Some(rest) = line.strip_prefix("    - ") {
            blocks.push(vec![format!("      {rest}")]);
        } else if line.starts_with("      ") {
            blocks
                .last_mut()
                .expect("a display first")
                .push(line.to_string());
        } else {
            break;
        }
    }
    blocks
        .iter()
        .map(|b| {
            let key = |k: &str| {
                let prefix = format!("      {k}:");
                b.iter().position(|l| l.starts_with(&prefix)).map(|i| {
                    let v = b[i][prefix.len()..].trim();
                    if v.is_empty() {
                        // A nested key (Rviz 2's topic): its `Value`.
                        b[i + 1..]
                            .iter()
                            .take_while(|l| l.starts_with("        "))
                            .find_map(|l| l.trim().strip_prefix("Value: "))
                            .unwrap_or_default()
                            .to_string()
                    } else {
                        v.to_string()
                    }
                })
            };
            Display {
                class: key("Class").expect("every display has a Class"),
                topic: key("Topic").or_else(|| key("Marker Topic")),
                color: key("Color"),
            }
        })
        .collect()
}

/// The topics of a 4-pursuer file (the most any shipped scenario has) and their types.
fn recorded_topics() -> BTreeMap<String, String> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.mcap");
    let s = Scenario::load("slow-4").unwrap();
    McapRecorder::create(&path, &s, "flee")
        .unwrap()
        .finish()
        .unwrap();
    let buf = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&buf).unwrap().unwrap();
    summary
        .channels
        .values()
        .map(|c| (c.topic.clone(), c.schema.as_ref().unwrap().name.clone()))
        .collect()
}

/// Checks one config against the recorded topics; returns each shown path's colour by topic.
fn check_config(file: &str, prefix: &str, odometry: bool) -> BTreeMap<String, String> {
    let text = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file))
        .unwrap();
    assert!(
        text.contains("    Fixed Frame: map\n"),
        "{file}: fixed frame"
    );
    let shown = displays(&text);
    assert!(
        shown.iter().any(|d| d.class == format!("{prefix}/TF")),
        "{file}: no TF display"
    );
    let mut wanted = 0;
    let mut colours = BTreeMap::new();
    for (topic, ty) in recorded_topics() {
        let class = match ty.as_str() {
            "nav_msgs/msg/Path" => "Path",
            "visualization_msgs/msg/MarkerArray" => "MarkerArray",
            "nav_msgs/msg/Odometry" if odometry => "Odometry",
            // /tf is the TF display; /reward and /episode are data, not drawn.
            _ => continue,
        };
        wanted += 1;
        let d = shown
            .iter()
            .find(|d| d.topic.as_deref() == Some(topic.as_str()))
            .unwrap_or_else(|| panic!("{file}: {topic} not displayed"));
        assert_eq!(
            d.class,
            format!("{prefix}/{class}"),
            "{file}: {topic} is not shown by a {class} display"
        );
        if class == "Path" {
            colours.insert(topic, d.color.clone().expect("a path's colour"));
        }
    }
    // No display of a topic the recorder does not write.
    let with_topic = shown.iter().filter(|d| d.topic.is_some()).count();
    assert_eq!(with_topic, wanted, "{file}: displays {shown:#?}");
    colours
}

#[test]
fn rviz_configs_display_the_recorded_topics() {
    let rviz2 = check_config("data/rviz/evasion.rviz", "rviz_default_plugins", true);
    let rviz1 = check_config("data/rviz/evasion_ros1.rviz", "rviz", false);
    assert_eq!(rviz2.len(), 5, "the evader's and 4 pursuers' trails");
    assert_eq!(rviz1, rviz2, "trail colours of the two configs");
    assert_eq!(
        rviz2["/evader/path"], "255; 0; 0",
        "the evader's trail in its red"
    );
}
