use super::*;
use crate::scenario::Scenario;
use crate::sim::observation::ObservationSpec;
use crate::sim::{AgentState, Vec2, World};
use proptest::prelude::*;

fn scenario(layout: ObservationLayout, time_aware: bool, n: usize) -> Scenario {
    crate::scenario::with_observation(layout, time_aware, false, n)
}

/// The observation of a hand-placed world, through the simulator's own encoder.
fn observe(s: &Scenario, world: &World) -> Vec<f32> {
    let spec = ObservationSpec {
        layout: s.observation.layout,
        time_aware: s.observation.time_aware,
        start_margin: false,
        half_width: s.arena.half_width,
        evader_max_speed: s.physics.evader_max_speed,
        pursuer_max_speed: s.physics.pursuer_max_speed,
        horizon: s.time.horizon,
    };
    let mut out = vec![0.0; s.observation_size()];
    spec.encode(world, &mut out);
    out
}

fn at(x: f64, y: f64, vx: f64, vy: f64) -> AgentState {
    AgentState::new(Vec2::new(x, y), Vec2::new(vx, vy))
}

#[test]
fn sectors_are_centred_on_the_axes() {
    let cases = [
        ((1.0, 0.0), 0),
        ((1.0, 0.3), 0),
        ((1.0, 1.0), 1),
        ((0.0, 1.0), 2),
        ((-0.3, 1.0), 2),
        ((-1.0, 1.0), 3),
        ((-1.0, 0.0), 4),
        ((-1.0, -1.0), 5),
        ((0.0, -1.0), 6),
        ((1.0, -1.0), 7),
        ((1.0, -0.5), 7),
        ((0.0, 0.0), 0),
    ];
    for ((x, y), want) in cases {
        assert_eq!(sector(x, y), want, "({x}, {y})");
    }
}

#[test]
fn default_state_counts() {
    let g = GridConfig::default();
    let grid = |l, t, n| GridDiscretizer::new(&g, &scenario(l, t, n)).state_count();
    assert_eq!(grid(ObservationLayout::Paper, false, 3), 20_736);
    assert_eq!(grid(ObservationLayout::Relative, true, 3), 82_944);
    assert_eq!(grid(ObservationLayout::Paper, false, 1), 2_592);
}

/// A hand-built situation: evader near the north-east corner (150 m from the east wall, 200 m
/// from the north wall) moving west; nearest pursuer 150 m due east (distance bin 1 of
/// [100, 300, 900]), second 250 m due south, a third about 1100 m to the south-west.
fn corner_world() -> World {
    let mut w = World::new(
        at(1350.0, 1300.0, -12.0, 0.0),
        &[
            at(1500.0, 1300.0, 0.0, 0.0),
            at(1350.0, 1050.0, 0.0, 0.0),
            at(600.0, 500.0, 0.0, 0.0),
        ],
    );
    w.time = 150.0;
    w
}

#[test]
fn hand_built_observations_map_to_the_expected_bins_in_both_layouts() {
    for layout in [ObservationLayout::Paper, ObservationLayout::Relative] {
        let s = scenario(layout, true, 3);
        let grid = GridDiscretizer::new(&GridConfig::default(), &s);
        let obs = observe(&s, &corner_world());
        let f = grid.features(&obs);
        let want = GridFeatures {
            nearest_bearing: 0,  // due east
            nearest_distance: 1, // 150 m
            second_bearing: 6,   // due south
            velocity: 4,         // moving west at 12 of 15 m/s
            x_wall: 2,           // 150 m from the east wall
            y_wall: 2,           // 200 m from the north wall
            time: 1,             // t/T = 0.375 of 4 bins
        };
        assert_eq!(f, want, "{layout:?}");
        let (time, x_wall, y_wall, velocity, second, distance, bearing) = (1, 2, 2, 4, 6, 1, 0);
        let index =
            (((((time * 3 + x_wall) * 3 + y_wall) * 9 + velocity) * 8 + second) * 4 + distance) * 8
                + bearing;
        assert_eq!(grid.state(&obs), index, "{layout:?}");
    }
}

#[test]
fn open_field_slow_evader_and_distance_bins() {
    for layout in [ObservationLayout::Paper, ObservationLayout::Relative] {
        let s = scenario(layout, false, 2);
        let grid = GridDiscretizer::new(&GridConfig::default(), &s);
        for (dist, bin) in [(50.0, 0), (299.0, 1), (301.0, 2), (950.0, 3)] {
            // Nearest to the north-west, second to the south-east; evader nearly at rest.
            let d = dist / std::f64::consts::SQRT_2;
            let w = World::new(
                at(0.0, 0.0, 1.0, 1.0),
                &[at(-d, d, 0.0, 0.0), at(1100.0, -1100.0, 0.0, 0.0)],
            );
            let f = grid.features(&observe(&s, &w));
            assert_eq!(
                f,
                GridFeatures {
                    nearest_bearing: 3,
                    nearest_distance: bin,
                    second_bearing: 7,
                    velocity: SLOW,
                    x_wall: 0,
                    y_wall: 0,
                    time: 0,
                },
                "{layout:?} at {dist} m"
            );
        }
    }
}

#[test]
fn pursuer_order_does_not_matter() {
    // The paper layout lists pursuers by number; the grid must find the nearest itself.
    let s = scenario(ObservationLayout::Paper, false, 3);
    let grid = GridDiscretizer::new(&GridConfig::default(), &s);
    let w = corner_world();
    let mut p = w.pursuers().to_vec();
    p.reverse();
    let reordered = World::new(w.evader, &p);
    assert_eq!(
        grid.state(&observe(&s, &w)),
        grid.state(&observe(&s, &reordered))
    );
}

/// The key and the message of a refusal.
fn parts(e: QTableError) -> (String, String) {
    match e {
        QTableError::Invalid { key, message } => (key, message),
        other => panic!("not a refused value: {other}"),
    }
}

#[test]
fn validation_names_the_key_and_value() {
    let bad = GridConfig {
        distance_edges_m: vec![300.0, 100.0],
        ..GridConfig::default()
    };
    let (key, msg) = parts(bad.check("qtable.discretizer").unwrap_err());
    assert_eq!(key, "qtable.discretizer.distance_edges_m");
    assert!(msg.contains("[300.0, 100.0]"), "{msg}");
    let bad = GridConfig {
        time_bins: 0,
        ..GridConfig::default()
    };
    assert_eq!(parts(bad.check("g").unwrap_err()).0, "g.time_bins");
    let bad = GridConfig {
        slow_speed_fraction: 1.5,
        ..GridConfig::default()
    };
    assert!(parts(bad.check("g").unwrap_err()).1.contains("got 1.5"));
    assert!(GridConfig::default().check("g").is_ok());
}

fn layouts() -> impl Strategy<Value = (ObservationLayout, bool, usize)> {
    (
        prop_oneof![
            Just(ObservationLayout::Paper),
            Just(ObservationLayout::Relative)
        ],
        any::<bool>(),
        1usize..=8,
    )
}

proptest! {
    #[test]
    fn every_state_is_below_the_state_count(
        (layout, time_aware, n) in layouts(),
        values in proptest::collection::vec(-1.0f32..=1.0, 6 + 4 * 8 + 1),
    ) {
        let s = scenario(layout, time_aware, n);
        let grid = GridDiscretizer::new(&GridConfig::default(), &s);
        let obs = &values[..s.observation_size()];
        prop_assert!(grid.state(obs) < grid.state_count());
    }
}
