//! The arena drawn as Rviz markers: walls, capture circles, trails.

use super::*;

impl McapRecorder {
    pub(super) fn write_markers(&mut self, ns: u64, clear_first: bool) -> Result<(), RecordError> {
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
        // Walls L/75 wide (20 m on the shipped arenas): Rviz draws a line as a ribbon turned to a
        // camera 500 m above the view's centre, so a top-down view of the whole arena sees the
        // walls' ribbons at a slant, a third of their width at the wall's middle and less towards
        // the corners; narrower walls vanish in parts (docs/recordings.md).
        msgs::marker(
            w,
            &MarkerSpec {
                ns: "arena",
                kind: marker_type::LINE_STRIP,
                scale: [(l / 75.0).max(1.0), 0.0, 0.0],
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
}
