//! The arena: walls, pursuers, evader, capture circles and fading trails on a Braille canvas.
//!
//! The world-to-screen mapping is fixed (the whole square [-L, L]^2, never zoomed) and keeps the
//! square square: a terminal cell is about twice as tall as it is wide, so the canvas takes two
//! columns per row. Agents are drawn as canvas labels, which land on whole cells, so their cell
//! and colour can be checked exactly (see `cell_of`).

use crate::sim::{Vec2, World};
use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::Span;
use ratatui::widgets::canvas::{Canvas, Circle, Line as CanvasLine, Rectangle};
use ratatui::widgets::Widget;

/// Pursuers: blue.
pub const PURSUER: Color = Color::Rgb(70, 130, 255);
/// The evader: orange.
pub const EVADER: Color = Color::Rgb(255, 140, 0);
/// Capture circles: a quieter blue than the pursuers they belong to.
pub const CAPTURE_CIRCLE: Color = Color::Rgb(60, 90, 170);
/// The circle of the pursuer that made the capture, on the final frame.
pub const CAPTURING: Color = Color::Rgb(230, 60, 60);
/// The arena walls.
pub const WALL: Color = Color::Rgb(140, 140, 140);
/// What the oldest trail segments fade towards.
const FADED: Color = Color::Rgb(45, 45, 55);
/// The symbol the evader is drawn with.
pub const EVADER_SYMBOL: &str = "●";
/// The symbol the pursuers are drawn with: another shape than the evader's, so the two are told
/// apart without colour (a colour-blind reader, a monochrome terminal, a screenshot in grey).
pub const PURSUER_SYMBOL: &str = "▲";
/// Capture circles are drawn at least this many cell widths in radius: at a 70-column arena one
/// cell is ~43 m, wider than the usual capture radius, and a circle hidden under its pursuer's own
/// symbol would tell nothing.
const MIN_CIRCLE_CELLS: f64 = 1.5;

/// One frame of a recorded episode, with the frames before it for the trails.
#[derive(Debug, Clone, Copy)]
pub struct ArenaView<'a> {
    /// The episode's frames; may be empty (only the walls are drawn).
    pub frames: &'a [World],
    /// The frame on screen.
    pub index: usize,
    /// L, metres.
    pub half_width: f64,
    /// c, metres.
    pub capture_radius: f64,
    /// Trail length, in steps.
    pub trail_steps: usize,
    /// Set on the final frame of a captured episode: that pursuer's circle is drawn in red.
    pub capturing: bool,
    /// Robot scenarios: each agent gets a tick along its heading.
    pub headings: bool,
}

/// A heading tick is this many cell widths long, so that it leaves the agent's own cell.
const TICK_CELLS: f64 = 2.5;

/// The largest area inside `area`, centred, whose width is twice its height (cells are ~2:1 tall),
/// so that the square arena looks square.
pub fn square_area(area: Rect) -> Rect {
    let height = area.height.min(area.width / 2).max(1).min(area.height);
    let width = (2 * height).min(area.width);
    Rect {
        x: area.x + (area.width - width) / 2,
        y: area.y + (area.height - height) / 2,
        width,
        height,
    }
}

/// The cell a world position is drawn in when the arena occupies `canvas` (a [`square_area`]):
/// the same rounding as the canvas's labels, x from the left wall, y from the top wall.
#[cfg(test)]
pub fn cell_of(canvas: Rect, half_width: f64, pos: Vec2) -> (u16, u16) {
    let span = 2.0 * half_width;
    let x = ((pos.x + half_width) * f64::from(canvas.width.saturating_sub(1)) / span) as u16;
    let y = ((half_width - pos.y) * f64::from(canvas.height.saturating_sub(1)) / span) as u16;
    (canvas.x + x, canvas.y + y)
}

/// `color` faded towards the background by `age` in [0, 1] (0: newest, 1: oldest).
pub fn faded(color: Color, age: f64) -> Color {
    let (Color::Rgb(r, g, b), Color::Rgb(fr, fg, fb)) = (color, FADED) else {
        return color;
    };
    // Never all the way: the oldest segment is still faintly there.
    let t = age.clamp(0.0, 1.0) * 0.85;
    let mix = |a: u8, b: u8| (f64::from(a) + (f64::from(b) - f64::from(a)) * t).round() as u8;
    Color::Rgb(mix(r, fr), mix(g, fg), mix(b, fb))
}

impl Widget for ArenaView<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        let canvas = square_area(area);
        if canvas.width < 2 || canvas.height < 2 {
            return;
        }
        let l = self.half_width;
        let cell_width = 2.0 * l / f64::from(canvas.width);
        let circle_radius = self.capture_radius.max(MIN_CIRCLE_CELLS * cell_width);
        let frame = self
            .frames
            .get(self.index.min(self.frames.len().saturating_sub(1)));
        let nearest = frame.and_then(nearest_pursuer);
        Canvas::default()
            .marker(Marker::Braille)
            .x_bounds([-l, l])
            .y_bounds([-l, l])
            .paint(|ctx| {
                ctx.draw(&Rectangle {
                    x: -l,
                    y: -l,
                    width: 2.0 * l,
                    height: 2.0 * l,
                    color: WALL,
                });
                let Some(world) = frame else {
                    return;
                };
                self.draw_trails(ctx);
                for (i, p) in world.pursuers().iter().enumerate() {
                    let color = if self.capturing && nearest == Some(i) {
                        CAPTURING
                    } else {
                        CAPTURE_CIRCLE
                    };
                    ctx.draw(&Circle {
                        x: p.pos.x,
                        y: p.pos.y,
                        radius: circle_radius,
                        color,
                    });
                }
                let symbol = |glyph, color| {
                    Span::styled(glyph, Style::new().fg(color).add_modifier(Modifier::BOLD))
                };
                if self.headings {
                    let tick = TICK_CELLS * cell_width;
                    for (a, color) in world
                        .pursuers()
                        .iter()
                        .map(|p| (p, PURSUER))
                        .chain(std::iter::once((&world.evader, EVADER)))
                    {
                        let tip = a.pos + Vec2::from_angle(a.heading) * tick;
                        ctx.draw(&segment(a.pos, tip, color));
                    }
                }
                for p in world.pursuers() {
                    ctx.print(p.pos.x, p.pos.y, symbol(PURSUER_SYMBOL, PURSUER));
                }
                // Last, so the evader stays visible when a pursuer is on top of it.
                ctx.print(
                    world.evader.pos.x,
                    world.evader.pos.y,
                    symbol(EVADER_SYMBOL, EVADER),
                );
            })
            .render(canvas, buf);
    }
}

impl ArenaView<'_> {
    /// Trail segments, oldest first so the newer (brighter) ones win a shared cell.
    fn draw_trails(&self, ctx: &mut ratatui::widgets::canvas::Context<'_>) {
        let end = self.index.min(self.frames.len().saturating_sub(1));
        let start = end.saturating_sub(self.trail_steps);
        let len = self.trail_steps.max(1) as f64;
        for i in start + 1..=end {
            let age = (end - i) as f64 / len;
            let (a, b) = (&self.frames[i - 1], &self.frames[i]);
            for (pa, pb) in a.pursuers().iter().zip(b.pursuers()) {
                ctx.draw(&segment(pa.pos, pb.pos, faded(PURSUER, age)));
            }
            ctx.draw(&segment(a.evader.pos, b.evader.pos, faded(EVADER, age)));
        }
    }
}

fn segment(a: Vec2, b: Vec2, color: Color) -> CanvasLine {
    CanvasLine {
        x1: a.x,
        y1: a.y,
        x2: b.x,
        y2: b.y,
        color,
    }
}

fn nearest_pursuer(world: &World) -> Option<usize> {
    world
        .pursuers()
        .iter()
        .enumerate()
        .map(|(i, p)| (i, p.pos.distance(world.evader.pos)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::AgentState;

    fn at(x: f64, y: f64) -> AgentState {
        AgentState::new(Vec2::new(x, y), Vec2::ZERO)
    }

    #[test]
    fn square_area_keeps_two_columns_per_row_and_centres() {
        assert_eq!(
            square_area(Rect::new(0, 0, 100, 20)),
            Rect::new(30, 0, 40, 20)
        );
        assert_eq!(
            square_area(Rect::new(0, 0, 40, 30)),
            Rect::new(0, 5, 40, 20)
        );
    }

    #[test]
    fn arena_draws_evader_at_centre_and_pursuer_in_corner() {
        let l = 1500.0;
        let world = World::new(at(0.0, 0.0), &[at(l, l), at(-l, -l), at(-l, l)]);
        let area = Rect::new(0, 0, 42, 21);
        let mut buf = Buffer::empty(area);
        ArenaView {
            frames: &[world],
            index: 0,
            half_width: l,
            capture_radius: 20.0,
            trail_steps: 10,
            capturing: false,
            headings: false,
        }
        .render(area, &mut buf);
        // 42x21 is already 2:1, so the canvas is the whole area; the centre is (20, 10).
        assert_eq!(square_area(area), area);
        assert_eq!(cell_of(area, l, Vec2::new(0.0, 0.0)), (20, 10));
        let centre = &buf[(20, 10)];
        assert_eq!(centre.symbol(), EVADER_SYMBOL);
        assert_eq!(centre.fg, EVADER);
        for (x, y) in [(41, 0), (0, 20), (0, 0)] {
            let cell = &buf[(x, y)];
            assert_eq!(cell.symbol(), PURSUER_SYMBOL, "pursuer at ({x}, {y})");
            assert_eq!(cell.fg, PURSUER, "pursuer colour at ({x}, {y})");
        }
        // The fourth corner has only the wall: a Braille dot in the wall colour.
        let wall = &buf[(0, 10)];
        assert_ne!(wall.symbol(), " ");
        assert_eq!(wall.fg, WALL);
        // The capture circle of the corner pursuer shows next to it, not only under its symbol.
        let near = &buf[(40, 0)];
        assert_eq!(near.fg, CAPTURE_CIRCLE);
        assert_ne!(near.symbol(), " ");
    }

    /// A robot's heading tick leaves its cell along the heading, in its colour; without robots
    /// the same cells stay empty.
    #[test]
    fn robots_are_drawn_with_a_heading_tick() {
        let l = 1500.0;
        let mut evader = at(0.0, 0.0);
        evader.heading = 0.0; // +x: the tick runs right of the centre cell
        let mut pursuer = at(-1000.0, 0.0);
        pursuer.heading = std::f64::consts::FRAC_PI_2; // +y: the tick runs up
        let world = World::new(evader, &[pursuer]);
        let area = Rect::new(0, 0, 42, 21);
        let draw = |headings| {
            let mut buf = Buffer::empty(area);
            ArenaView {
                frames: &[world],
                index: 0,
                half_width: l,
                capture_radius: 20.0,
                trail_steps: 10,
                capturing: false,
                headings,
            }
            .render(area, &mut buf);
            buf
        };
        let with = draw(true);
        let without = draw(false);
        // One cell is 3000 / 42 = 71 m wide; the tick is 2.5 cells, so it reaches two cells on.
        let (ex, ey) = cell_of(area, l, Vec2::new(0.0, 0.0));
        let right = &with[(ex + 2, ey)];
        assert_ne!(right.symbol(), " ");
        assert_eq!(right.fg, EVADER);
        assert_eq!(without[(ex + 2, ey)].symbol(), " ");
        // Up the screen from the pursuer (rows grow downwards; a row is 143 m): the tick, drawn
        // over the capture circle, colours the cell above in the pursuer's colour.
        let (px, py) = cell_of(area, l, Vec2::new(-1000.0, 0.0));
        let above = &with[(px, py - 1)];
        assert_ne!(above.symbol(), " ");
        assert_eq!(above.fg, PURSUER);
        assert_ne!(without[(px, py - 1)].fg, PURSUER);
    }

    #[test]
    fn trails_fade_with_age() {
        let l = 1500.0;
        let frames: Vec<World> = (0..=20)
            .map(|i| {
                let x = -1000.0 + 100.0 * i as f64;
                World::new(at(x, -1000.0), &[at(x, 1000.0), at(-l, 0.0), at(l, 0.0)])
            })
            .collect();
        let area = Rect::new(0, 0, 60, 30);
        let mut buf = Buffer::empty(area);
        ArenaView {
            frames: &frames,
            index: 20,
            half_width: l,
            capture_radius: 20.0,
            trail_steps: 20,
            capturing: false,
            headings: false,
        }
        .render(area, &mut buf);
        let canvas = square_area(area);
        let (_, row) = cell_of(canvas, l, Vec2::new(0.0, -1000.0));
        let (old_x, _) = cell_of(canvas, l, Vec2::new(-950.0, -1000.0));
        let (new_x, _) = cell_of(canvas, l, Vec2::new(850.0, -1000.0));
        let brightness = |c: Color| match c {
            Color::Rgb(r, g, b) => u32::from(r) + u32::from(g) + u32::from(b),
            _ => panic!("expected an RGB trail colour, got {c:?}"),
        };
        let old = brightness(buf[(old_x, row)].fg);
        let new = brightness(buf[(new_x, row)].fg);
        assert!(old < new, "old trail {old} should be dimmer than new {new}");
    }

    #[test]
    fn faded_goes_from_colour_towards_background() {
        assert_eq!(faded(EVADER, 0.0), EVADER);
        assert_ne!(faded(EVADER, 1.0), EVADER);
        assert_eq!(faded(Color::Blue, 0.5), Color::Blue);
    }
}
