//! A hand-designed feature grid: a few features of the evader's situation, each cut into bins,
//! combined into one state index.
//!
//! The features, read from the observation vector of either layout (`paper` or `relative`):
//!
//! | feature | bins | how |
//! |---|---|---|
//! | bearing of the nearest pursuer | 8 | 45° sectors centred on E, NE, N, NW, W, SW, S, SE (0..8, counter-clockwise from east) |
//! | distance of the nearest pursuer | `distance_edges_m.len() + 1` (default 4) | edges 100, 300, 900 m: roughly log-spaced, fine where it matters |
//! | bearing of the second-nearest pursuer | 8 (1 when n = 1) | same sectors; with the first, tells a pincer from a chase |
//! | evader velocity | 9 | the 8 sectors of its direction, or 8 = "slow" below `slow_speed_fraction` of v_e |
//! | x wall | 3 | 0 none, 1 within `wall_margin_m` of the west wall, 2 of the east wall |
//! | y wall | 3 | 0 none, 1 near the south wall, 2 near the north wall |
//! | elapsed time t/T | `time_bins` (default 4), only if the observation is time-aware | equal-width bins |
//!
//! Sectors are centred on the axes because the actions drive along the axes (eq. 20): "pursuer due
//! south" then reads directly as "E1 runs from it". With the defaults the grid has
//! 8 * 4 * 8 * 9 * 3 * 3 = 20,736 states (82,944 when time-aware).
//!
//! The index is mixed-radix, the nearest pursuer's bearing varying fastest:
//! `((((((time * 3 + x_wall) * 3 + y_wall) * 9 + velocity) * S2 + second) * D + distance) * 8 + bearing)`.

use super::{Discretizer, QTableError};
use crate::scenario::{ObservationLayout, Scenario};
use serde::{Deserialize, Serialize};

/// Settings of the feature grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GridConfig {
    /// Edges of the nearest-pursuer distance bins, metres, strictly increasing: k edges give k + 1
    /// bins.
    pub distance_edges_m: Vec<f64>,
    /// Within this distance of a wall, metres, the evader counts as near it.
    pub wall_margin_m: f64,
    /// Below this share of the evader's top speed v_e its heading counts as "slow" (no direction).
    pub slow_speed_fraction: f64,
    /// Bins of elapsed time t/T, used only when the observation is time-aware.
    pub time_bins: usize,
}

impl Default for GridConfig {
    fn default() -> Self {
        GridConfig {
            distance_edges_m: vec![100.0, 300.0, 900.0],
            wall_margin_m: 300.0,
            slow_speed_fraction: 0.25,
            time_bins: 4,
        }
    }
}

/// Most distance edges a grid may have (keeps the state count and the lookup small).
pub const MAX_DISTANCE_EDGES: usize = 15;
/// Most time bins a grid may have.
pub const MAX_TIME_BINS: usize = 64;

impl GridConfig {
    /// Checks every value (part of [`super::QTableConfig::check`]); errors name the key (under
    /// `prefix`) and the value.
    pub fn check(&self, prefix: &str) -> Result<(), QTableError> {
        let key = |k: &str| format!("{prefix}.{k}");
        let invalid = |key, message| QTableError::Invalid { key, message };
        let edges = &self.distance_edges_m;
        if edges.len() > MAX_DISTANCE_EDGES {
            return Err(invalid(
                key("distance_edges_m"),
                format!(
                    "must have at most {MAX_DISTANCE_EDGES} edges, got {}",
                    edges.len()
                ),
            ));
        }
        if edges.iter().any(|e| !(e.is_finite() && *e > 0.0))
            || edges.windows(2).any(|w| w[0] >= w[1])
        {
            return Err(invalid(
                key("distance_edges_m"),
                format!("must be positive and strictly increasing, got {edges:?}"),
            ));
        }
        if !(self.wall_margin_m.is_finite() && self.wall_margin_m >= 0.0) {
            return Err(invalid(
                key("wall_margin_m"),
                format!("must be >= 0, got {}", self.wall_margin_m),
            ));
        }
        if !(0.0..1.0).contains(&self.slow_speed_fraction) {
            return Err(invalid(
                key("slow_speed_fraction"),
                format!("must be in [0, 1), got {}", self.slow_speed_fraction),
            ));
        }
        if !(1..=MAX_TIME_BINS).contains(&self.time_bins) {
            return Err(invalid(
                key("time_bins"),
                format!("must be in 1..={MAX_TIME_BINS}, got {}", self.time_bins),
            ));
        }
        Ok(())
    }
}

/// Bins per bearing feature.
pub const SECTORS: usize = 8;
/// Index of the "slow" velocity bin, after the 8 directions.
pub const SLOW: usize = SECTORS;
const VELOCITY_BINS: usize = SECTORS + 1;
const WALL_BINS: usize = 3;
/// tan(22.5°): the sector boundaries, compared without trigonometry.
const TAN_PI_8: f32 = 0.414_213_57;

/// The bins of one observation, feature by feature (see the module table).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GridFeatures {
    /// Sector of the nearest pursuer as seen from the evader, 0..8.
    pub nearest_bearing: usize,
    /// Distance bin of the nearest pursuer, 0..=edges.
    pub nearest_distance: usize,
    /// Sector of the second-nearest pursuer (0 when there is only one).
    pub second_bearing: usize,
    /// Sector of the evader's velocity, or [`SLOW`].
    pub velocity: usize,
    /// 0 away from the x walls, 1 near the west wall, 2 near the east wall.
    pub x_wall: usize,
    /// 0 away from the y walls, 1 near the south wall, 2 near the north wall.
    pub y_wall: usize,
    /// Elapsed-time bin (0 unless time-aware).
    pub time: usize,
}

/// The feature grid for one scenario: knows the layout and the scales it reads the vector with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridDiscretizer {
    layout: ObservationLayout,
    pursuers: usize,
    time_aware: bool,
    observation_size: usize,
    /// Squared distance edges in units of L^2, so binning needs no square root.
    distance_edges_sq: Vec<f32>,
    /// Wall margin in units of L.
    wall_margin: f32,
    /// Squared "slow" threshold in units of v_e^2.
    slow_speed_sq: f32,
    time_bins: usize,
}

impl GridDiscretizer {
    /// The grid for `scenario`'s observation; `config` must have passed [`GridConfig::check`].
    pub fn new(config: &GridConfig, scenario: &Scenario) -> Self {
        let l = scenario.arena.half_width;
        GridDiscretizer {
            layout: scenario.observation.layout,
            pursuers: scenario.pursuers,
            time_aware: scenario.observation.time_aware,
            observation_size: scenario.observation_size(),
            distance_edges_sq: config
                .distance_edges_m
                .iter()
                .map(|e| ((e / l) * (e / l)) as f32)
                .collect(),
            wall_margin: (config.wall_margin_m / l) as f32,
            slow_speed_sq: (config.slow_speed_fraction * config.slow_speed_fraction) as f32,
            time_bins: config.time_bins,
        }
    }

    pub fn layout(&self) -> ObservationLayout {
        self.layout
    }

    pub fn pursuers(&self) -> usize {
        self.pursuers
    }

    pub fn time_aware(&self) -> bool {
        self.time_aware
    }

    /// Length of the observation vectors it reads.
    pub fn observation_size(&self) -> usize {
        self.observation_size
    }

    fn distance_bins(&self) -> usize {
        self.distance_edges_sq.len() + 1
    }

    fn second_bins(&self) -> usize {
        if self.pursuers >= 2 {
            SECTORS
        } else {
            1
        }
    }

    fn time_bin_count(&self) -> usize {
        if self.time_aware {
            self.time_bins
        } else {
            1
        }
    }

    /// The bins of `obs`, feature by feature.
    pub fn features(&self, obs: &[f32]) -> GridFeatures {
        // Everything in units of L: the evader's velocity over v_e, its gaps to the west, east,
        // south and north walls, and each pursuer's offset from it.
        let (vx, vy, west, east, south, north, first, stride, scale) = match self.layout {
            // [x_e, y_e, vx_e, vy_e, then per pursuer x, y, vx, vy], positions over L.
            ObservationLayout::Paper => {
                let (x, y) = (obs[0], obs[1]);
                (
                    obs[2],
                    obs[3],
                    x + 1.0,
                    1.0 - x,
                    y + 1.0,
                    1.0 - y,
                    4,
                    4,
                    1.0,
                )
            }
            // [vx_e, vy_e, east, west, north, south gaps over 2L, then per pursuer dx, dy over 2L].
            ObservationLayout::Relative => (
                obs[0],
                obs[1],
                2.0 * obs[3],
                2.0 * obs[2],
                2.0 * obs[5],
                2.0 * obs[4],
                6,
                4,
                2.0,
            ),
        };
        let offset = |i: usize| -> (f32, f32) {
            let k = first + stride * i;
            match self.layout {
                ObservationLayout::Paper => (obs[k] - obs[0], obs[k + 1] - obs[1]),
                ObservationLayout::Relative => (scale * obs[k], scale * obs[k + 1]),
            }
        };

        // The two nearest pursuers; strict comparisons, so ties go to the lower index.
        let (mut best, mut best_d2) = (0usize, f32::INFINITY);
        let (mut second, mut second_d2) = (usize::MAX, f32::INFINITY);
        for i in 0..self.pursuers {
            let (dx, dy) = offset(i);
            let d2 = dx * dx + dy * dy;
            if d2 < best_d2 {
                (second, second_d2) = (best, best_d2);
                (best, best_d2) = (i, d2);
            } else if d2 < second_d2 || second == usize::MAX {
                (second, second_d2) = (i, d2);
            }
        }
        let (nx, ny) = offset(best);
        let nearest_distance = self
            .distance_edges_sq
            .iter()
            .take_while(|&&edge| best_d2 >= edge)
            .count();
        let second_bearing = if self.pursuers >= 2 {
            let (sx, sy) = offset(second);
            sector(sx, sy)
        } else {
            0
        };
        let velocity = if vx * vx + vy * vy < self.slow_speed_sq {
            SLOW
        } else {
            sector(vx, vy)
        };
        let wall = |low_gap: f32, high_gap: f32| {
            if low_gap < self.wall_margin && low_gap <= high_gap {
                1
            } else if high_gap < self.wall_margin {
                2
            } else {
                0
            }
        };
        let time = if self.time_aware {
            // The feature is the remaining fraction 1 - t/T; bin the elapsed share.
            let elapsed = 1.0 - obs[self.observation_size - 1];
            ((elapsed * self.time_bins as f32) as usize).min(self.time_bins - 1)
        } else {
            0
        };
        GridFeatures {
            nearest_bearing: sector(nx, ny),
            nearest_distance,
            second_bearing,
            velocity,
            x_wall: wall(west, east),
            y_wall: wall(south, north),
            time,
        }
    }

    /// The state index of a set of bins (the module doc's mixed-radix formula).
    pub fn index(&self, f: &GridFeatures) -> usize {
        let mut i = f.time;
        i = i * WALL_BINS + f.x_wall;
        i = i * WALL_BINS + f.y_wall;
        i = i * VELOCITY_BINS + f.velocity;
        i = i * self.second_bins() + f.second_bearing;
        i = i * self.distance_bins() + f.nearest_distance;
        i * SECTORS + f.nearest_bearing
    }
}

/// The 45° sector of direction (x, y): 0 = east, counter-clockwise, sectors centred on the axes
/// and diagonals. The zero vector (and anything non-finite) lands in a valid sector.
pub fn sector(x: f32, y: f32) -> usize {
    let (ax, ay) = (x.abs(), y.abs());
    if ay <= TAN_PI_8 * ax {
        if x >= 0.0 {
            0
        } else {
            4
        }
    } else if ax <= TAN_PI_8 * ay {
        if y > 0.0 {
            2
        } else {
            6
        }
    } else {
        match (x > 0.0, y > 0.0) {
            (true, true) => 1,
            (false, true) => 3,
            (false, false) => 5,
            (true, false) => 7,
        }
    }
}

impl Discretizer for GridDiscretizer {
    fn state_count(&self) -> usize {
        self.time_bin_count()
            * WALL_BINS
            * WALL_BINS
            * VELOCITY_BINS
            * self.second_bins()
            * self.distance_bins()
            * SECTORS
    }

    fn state(&self, obs: &[f32]) -> usize {
        self.index(&self.features(obs))
    }
}

#[cfg(test)]
mod tests;
