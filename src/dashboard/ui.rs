//! Drawing: `impl Widget for &App`, one small `render_*` helper per panel.
//!
//! Layout, top to bottom: a title bar (scenario, regime, n, strategy, run state), the body (the
//! arena on the left, sized to stay square; stats and charts, or the replay tally, on the right),
//! a status line and the key footer.

use super::app::{App, LearnerView, Mode, Playback, StatusKind};
use super::arena::{ArenaView, EVADER, PURSUER};
use crate::analysis::stats::{wilson_interval, Z_95};
use crate::sim::Outcome;
use ratatui::buffer::Buffer;
use ratatui::layout::{Alignment, Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style, Stylize};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{
    Axis, Block, BorderType, Cell, Chart, Dataset, GraphType, Paragraph, Row, Table, Widget,
};

/// Smallest terminal width the layout is drawn in; below it a message says so.
pub const MIN_WIDTH: u16 = 80;
/// Smallest terminal height the layout is drawn in.
pub const MIN_HEIGHT: u16 = 24;
/// Columns the right-hand side never gets fewer of.
const SIDE_MIN_WIDTH: u16 = 38;
/// Trail length in steps: about a minute of play at dt = 1 s.
const TRAIL_STEPS: usize = 60;

/// One colour per learner, in the order they are shown.
pub const LEARNER_COLORS: [Color; 4] = [
    Color::Rgb(80, 200, 120),
    Color::Rgb(200, 120, 255),
    Color::Rgb(240, 200, 80),
    Color::Rgb(90, 200, 220),
];
const TITLE_BG: Color = Color::Rgb(30, 40, 65);
const KEY: Color = Color::Rgb(250, 210, 90);
const MUTED: Color = Color::Rgb(150, 150, 160);
const BORDER: Color = Color::Rgb(90, 95, 110);

/// The colour of learner `i`.
pub fn learner_color(i: usize) -> Color {
    LEARNER_COLORS[i % LEARNER_COLORS.len()]
}

/// The colour an outcome is written in.
pub fn outcome_color(outcome: Outcome) -> Color {
    match outcome {
        Outcome::Escaped => Color::Rgb(90, 210, 110),
        Outcome::Captured => Color::Rgb(235, 80, 80),
        Outcome::Timeout => Color::Rgb(230, 190, 70),
    }
}

impl Widget for &App {
    fn render(self, area: Rect, buf: &mut Buffer) {
        if area.width < MIN_WIDTH || area.height < MIN_HEIGHT {
            render_too_small(area, buf);
            return;
        }
        let [title, body, status, footer] = Layout::vertical([
            Constraint::Length(1),
            Constraint::Fill(1),
            Constraint::Length(1),
            Constraint::Length(1),
        ])
        .areas(area);
        render_title(self, title, buf);
        let [arena, side] = split_body(body);
        render_arena_panel(self, arena, buf);
        match self.mode {
            Mode::Training => render_training_side(self, side, buf),
            Mode::Replay => render_replay_side(self, side, buf),
        }
        render_status(self, status, buf);
        render_footer(self, footer, buf);
    }
}

/// The arena panel is as wide as a square canvas of the body's height needs, leaving the side at
/// least [`SIDE_MIN_WIDTH`] columns.
fn split_body(body: Rect) -> [Rect; 2] {
    let square = 2 * body.height.saturating_sub(2) + 2;
    let arena = square.min(body.width.saturating_sub(SIDE_MIN_WIDTH));
    Layout::horizontal([Constraint::Length(arena), Constraint::Fill(1)]).areas(body)
}

fn panel(title: impl Into<Line<'static>>) -> Block<'static> {
    Block::bordered()
        .border_type(BorderType::Rounded)
        .border_style(Style::new().fg(BORDER))
        .title(title.into().bold())
}

/// The message shown instead of the layout in a terminal below the minimum size.
pub fn render_too_small(area: Rect, buf: &mut Buffer) {
    let lines = vec![
        Line::from("Terminal too small").bold(),
        Line::from(format!(
            "need {MIN_WIDTH}x{MIN_HEIGHT}, have {}x{}",
            area.width, area.height
        )),
        Line::from("enlarge it, or press q to quit").fg(MUTED),
    ];
    let height = (lines.len() as u16).min(area.height);
    let [_, middle, _] = Layout::vertical([
        Constraint::Fill(1),
        Constraint::Length(height),
        Constraint::Fill(1),
    ])
    .areas(area);
    Paragraph::new(lines)
        .alignment(Alignment::Center)
        .render(middle, buf);
}

fn render_title(app: &App, area: Rect, buf: &mut Buffer) {
    let info = &app.info;
    let state = if app.paused {
        Span::raw(" ‖ PAUSED ").bold().fg(Color::Black).bg(KEY)
    } else {
        Span::raw(" ▶ running ").fg(Color::Rgb(90, 210, 110))
    };
    let what = match app.mode {
        Mode::Training => "live training".to_string(),
        Mode::Replay => format!("replay {}", app.replay.label),
    };
    let full = [
        what.clone(),
        format!("scenario {}", info.name),
        format!("{} regime", info.regime.as_str()),
        format!("n = {} pursuers", info.pursuers),
        format!("{} strategy", info.strategy.as_str()),
    ];
    // The same facts in fewer words, for narrow terminals.
    let short = [
        what,
        info.name.clone(),
        format!("{} regime", info.regime.as_str()),
        format!("n = {}", info.pursuers),
        info.strategy.as_str().to_string(),
    ];
    let width = |parts: &[String], sep: &str| {
        " evasion ".len()
            + parts
                .iter()
                .map(|p| p.chars().count() + sep.chars().count())
                .sum::<usize>()
    };
    let state_width = 12u16;
    let room = usize::from(area.width.saturating_sub(state_width));
    let (parts, sep) = if width(&full, "  │  ") <= room {
        (full, "  │  ")
    } else {
        (short, " │ ")
    };
    let mut spans = vec![Span::raw(" evasion ").bold().fg(EVADER)];
    for (i, part) in parts.into_iter().enumerate() {
        spans.push(Span::raw(sep).fg(MUTED));
        // The scenario name is what people look for first.
        spans.push(if i == 1 {
            Span::raw(part).bold()
        } else {
            Span::raw(part)
        });
    }
    buf.set_style(area, Style::new().bg(TITLE_BG));
    let [left, right] =
        Layout::horizontal([Constraint::Fill(1), Constraint::Length(state_width)]).areas(area);
    Line::from(spans).render(left, buf);
    Line::from(state).right_aligned().render(right, buf);
}

fn render_arena_panel(app: &App, area: Rect, buf: &mut Buffer) {
    let info = &app.info;
    let playback = app.playback.as_ref();
    // A narrow panel has room for the titles only in fewer words.
    let wide = area.width >= 60;
    let heading = match (app.mode, playback) {
        (Mode::Training, Some(p)) if wide => format!(
            " Arena · {} · training episode {} ",
            p.episode.source, p.episode.index
        ),
        (Mode::Training, Some(p)) => {
            format!(" {} · episode {} ", p.episode.source, p.episode.index)
        }
        (Mode::Replay, Some(p)) if wide => {
            format!(" Arena · replay episode {} ", p.episode.index + 1)
        }
        (Mode::Replay, Some(p)) => format!(" replay episode {} ", p.episode.index + 1),
        _ => " Arena ".to_string(),
    };
    let mut legend = vec![
        Span::raw(format!(" {} ", super::arena::EVADER_SYMBOL)).fg(EVADER),
        Span::raw("evader "),
        Span::raw(format!(" {} ", super::arena::PURSUER_SYMBOL)).fg(PURSUER),
        Span::raw("pursuers "),
    ];
    if wide {
        legend.push(Span::raw(format!(" ○ capture {:.0} m ", info.capture_radius)).fg(MUTED));
    }
    let legend = Line::from(legend);
    let mut block = panel(heading).title_bottom(legend);
    if let Some(p) = playback {
        block = block
            .title(clock_line(p, info.horizon).right_aligned())
            .title_bottom(outcome_line(p).right_aligned());
    }
    let inner = block.inner(area);
    block.render(area, buf);
    let frames = playback.map_or(&[][..], |p| &p.episode.frames[..]);
    ArenaView {
        frames,
        index: playback.map_or(0, Playback::frame_index),
        half_width: info.half_width,
        capture_radius: info.capture_radius,
        trail_steps: TRAIL_STEPS,
        headings: info.robots,
        capturing: playback.is_some_and(|p| p.at_end() && p.episode.outcome == Outcome::Captured),
    }
    .render(inner, buf);
    if playback.is_none() {
        let waiting = match app.mode {
            Mode::Training => "waiting for the first recorded episode ...",
            Mode::Replay => "playing the first episode ...",
        };
        let row = Rect {
            y: inner.y + inner.height / 2,
            height: 1,
            ..inner
        };
        Line::from(waiting).fg(MUTED).centered().render(row, buf);
    }
}

fn clock_line(p: &Playback, horizon: f64) -> Line<'static> {
    let time = p
        .episode
        .frames
        .get(p.frame_index())
        .map_or(0.0, |w| w.time);
    Line::from(format!(" t = {time:>3.0} / {horizon:.0} s "))
}

fn outcome_line(p: &Playback) -> Line<'static> {
    if p.at_end() {
        let o = p.episode.outcome;
        Line::from(format!(" {} ", o.as_str()))
            .bold()
            .fg(outcome_color(o))
    } else {
        Line::from(" in play ").fg(MUTED)
    }
}

fn render_training_side(app: &App, area: Rect, buf: &mut Buffer) {
    // Below ~31 rows the full table would squeeze the charts to a line each; drop the rows that
    // matter least then.
    let full = STAT_ROWS.len() as u16 + 3;
    let stats_height = if area.height >= full + 2 * CHART_MIN_HEIGHT {
        full
    } else {
        COMPACT_STAT_ROWS.len() as u16 + 3
    };
    let [stats, returns_row, success_row] = Layout::vertical([
        Constraint::Length(stats_height),
        Constraint::Fill(1),
        Constraint::Fill(1),
    ])
    .areas(area);
    render_stats(&app.learners, app.drawn, stats, buf);
    // One chart per learner, all over the same env-step range: a curve that ends early is a
    // learner that has seen fewer env steps so far, and equal x is equal experience. The same
    // metric sits side by side on a shared y range, so they stay comparable at a glance.
    let returns: Vec<Vec<(f64, f64)>> = app.learners.iter().map(|l| l.returns.points()).collect();
    let success: Vec<Vec<(f64, f64)>> = app.learners.iter().map(|l| l.success.points()).collect();
    let return_axis = YAxis {
        range: fitted_range(&returns),
        percent: false,
    };
    // Rates start low; a fixed 0-100% axis would flatten them into the bottom row. The top is the
    // highest rate rounded up to a tenth, so the scale stays honest and only grows.
    let top_rate = success.iter().flatten().map(|p| p.1).fold(0.0, f64::max);
    let success_axis = YAxis {
        range: (0.0, ((top_rate * 10.0).ceil() / 10.0).clamp(0.1, 1.0)),
        percent: true,
    };
    render_chart_row(app, "return", &returns, return_axis, returns_row, buf);
    render_chart_row(app, "success/100", &success, success_axis, success_row, buf);
}

/// Rows a chart needs to be worth drawing with the full stats table above it.
const CHART_MIN_HEIGHT: u16 = 9;

/// Row labels of the stats panel, in order.
pub const STAT_ROWS: [&str; 10] = [
    "episodes",
    "env steps",
    "steps/s",
    "epsilon",
    "reward phase",
    "success (100)",
    "last return",
    "TD loss",
    "table coverage",
    "updates",
];

/// The rows kept when the table must be short (indices into [`STAT_ROWS`]).
pub const COMPACT_STAT_ROWS: [usize; 7] = [0, 2, 3, 4, 5, 7, 8];

/// The stats table: one column per learner; the drawn learner's name is underlined. An area too
/// short for every row gets the [`COMPACT_STAT_ROWS`].
pub fn render_stats(learners: &[LearnerView], drawn: usize, area: Rect, buf: &mut Buffer) {
    let header = Row::new(
        std::iter::once(Cell::from("")).chain(learners.iter().enumerate().map(|(i, l)| {
            let mut style = Style::new().fg(learner_color(i)).bold();
            if i == drawn {
                style = style.add_modifier(Modifier::UNDERLINED);
            }
            Cell::from(Line::from(l.name.clone()).right_aligned()).style(style)
        })),
    );
    let shown: Vec<usize> = if area.height >= STAT_ROWS.len() as u16 + 3 {
        (0..STAT_ROWS.len()).collect()
    } else {
        COMPACT_STAT_ROWS.to_vec()
    };
    let rows = shown.into_iter().map(|r| {
        Row::new(
            std::iter::once(Cell::from(STAT_ROWS[r]).fg(MUTED)).chain(
                learners
                    .iter()
                    .map(|l| Cell::from(Line::from(stat_value(l, r)).right_aligned())),
            ),
        )
    });
    let widths = std::iter::once(Constraint::Length(14))
        .chain(learners.iter().map(|_| Constraint::Fill(1)))
        .collect::<Vec<_>>();
    Table::new(rows, widths)
        .header(header)
        .column_spacing(1)
        .block(panel(" Learners "))
        .render(area, buf);
}

/// The text of stats row `row` for one learner; a dash where there is nothing (yet).
fn stat_value(l: &LearnerView, row: usize) -> String {
    const NONE: &str = "—";
    let Some(live) = &l.live else {
        return NONE.to_string();
    };
    match row {
        0 => fmt_count(live.episodes),
        1 => fmt_count(live.env_steps),
        // A paused thread's last rate would be stale.
        2 if live.paused => "paused".to_string(),
        2 => fmt_count(live.steps_per_sec.round() as u64),
        3 => format!("{:.3}", live.stats.epsilon),
        4 => live.phase.as_str().to_string(),
        5 => l
            .rolling
            .rate()
            .map_or(NONE.to_string(), |r| format!("{:.1}%", 100.0 * r)),
        6 => l
            .last_episode
            .as_ref()
            .map_or(NONE.to_string(), |e| format!("{:.2}", e.episode_return)),
        7 => l.td_loss.map_or(NONE.to_string(), |v| format!("{v:.4}")),
        8 => live
            .stats
            .coverage
            .map_or(NONE.to_string(), |c| format!("{:.1}%", 100.0 * c)),
        9 => fmt_count(live.stats.updates),
        _ => NONE.to_string(),
    }
}

/// A count in at most five or six characters: `999`, `12.3k`, `4.56M`.
pub fn fmt_count(n: u64) -> String {
    match n {
        0..=9_999 => n.to_string(),
        10_000..=999_999 => format!("{:.1}k", n as f64 / 1e3),
        1_000_000..=999_999_999 => format!("{:.2}M", n as f64 / 1e6),
        _ => format!("{:.2}G", n as f64 / 1e9),
    }
}

/// The y axis of a row of charts.
#[derive(Debug, Clone, Copy)]
struct YAxis {
    range: (f64, f64),
    /// Label as percentages (for rates in [0, 1]).
    percent: bool,
}

impl YAxis {
    fn label(&self, v: f64) -> String {
        if self.percent {
            format!("{:.0}%", 100.0 * v)
        } else if v.abs() >= 100.0 {
            format!("{v:.0}")
        } else {
            format!("{v:.1}")
        }
    }
}

/// The y range that holds every point of every curve (a unit range around a flat curve).
fn fitted_range(curves: &[Vec<(f64, f64)>]) -> (f64, f64) {
    let (lo, hi) = curves
        .iter()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
    if lo.is_finite() && hi > lo {
        (lo, hi)
    } else if lo.is_finite() {
        (lo - 1.0, lo + 1.0)
    } else {
        (0.0, 1.0)
    }
}

/// One chart per learner, side by side, for one metric.
fn render_chart_row(
    app: &App,
    metric: &str,
    curves: &[Vec<(f64, f64)>],
    y: YAxis,
    area: Rect,
    buf: &mut Buffer,
) {
    let constraints = vec![Constraint::Fill(1); curves.len().max(1)];
    let areas = Layout::horizontal(constraints).split(area);
    let x_max = curves.iter().flatten().map(|p| p.0).fold(1.0, f64::max);
    for (i, (points, cell)) in curves.iter().zip(areas.iter()).enumerate() {
        let name = app.learners.get(i).map_or("", |l| l.name.as_str());
        let chart = ChartSpec {
            metric,
            name,
            color: learner_color(i),
            x_max,
        };
        render_chart(&chart, points, y, *cell, buf);
    }
}

/// What one learner's chart shows: its metric, its name and colour, and the row's env-step range.
struct ChartSpec<'a> {
    metric: &'a str,
    name: &'a str,
    color: Color,
    x_max: f64,
}

/// A line chart of one learner's metric over env steps.
fn render_chart(c: &ChartSpec<'_>, points: &[(f64, f64)], y: YAxis, area: Rect, buf: &mut Buffer) {
    let (metric, name, color, x_max) = (c.metric, c.name, c.color, c.x_max);
    let heading = Line::from(vec![
        Span::raw(format!(" {name} ")).fg(color),
        Span::raw(format!("{metric} ")),
    ]);
    let block = panel(heading);
    if points.is_empty() {
        let inner = block.inner(area);
        block.render(area, buf);
        let row = Rect {
            y: inner.y + inner.height / 2,
            height: 1.min(inner.height),
            ..inner
        };
        Line::from("no episodes yet")
            .fg(MUTED)
            .centered()
            .render(row, buf);
        return;
    }
    let (y_min, y_max) = y.range;
    // A short chart keeps its rows for the curve: no x labels (and so no x axis line), and only
    // the y range's ends.
    let inner_height = area.height.saturating_sub(2);
    let x_labels: Vec<String> = if inner_height >= 6 {
        vec![
            "0".to_string(),
            // Env steps; the words do not fit under a chart a third of the panel wide.
            fmt_count(x_max as u64),
        ]
    } else {
        Vec::new()
    };
    let y_labels = if inner_height >= 7 {
        vec![
            y.label(y_min),
            y.label((y_min + y_max) / 2.0),
            y.label(y_max),
        ]
    } else {
        vec![y.label(y_min), y.label(y_max)]
    };
    let dataset = Dataset::default()
        .marker(Marker::Braille)
        .graph_type(GraphType::Line)
        .style(Style::new().fg(color))
        .data(points);
    Chart::new(vec![dataset])
        .block(block)
        .x_axis(
            Axis::default()
                .bounds([0.0, x_max])
                .labels(x_labels)
                .style(Style::new().fg(MUTED)),
        )
        .y_axis(
            Axis::default()
                .bounds([y_min, y_max])
                .labels(y_labels)
                .style(Style::new().fg(MUTED)),
        )
        .legend_position(None)
        .render(area, buf);
}

fn render_replay_side(app: &App, area: Rect, buf: &mut Buffer) {
    let [tally, list] = Layout::vertical([Constraint::Length(7), Constraint::Fill(1)]).areas(area);
    render_tally(app, tally, buf);
    render_outcomes(app, list, buf);
}

fn render_tally(app: &App, area: Rect, buf: &mut Buffer) {
    let r = &app.replay;
    let share = |k: u64| {
        if r.episodes == 0 {
            String::new()
        } else {
            format!("{:5.1}%", 100.0 * k as f64 / r.episodes as f64)
        }
    };
    let mut escaped = vec![
        Span::raw("escaped   "),
        Span::raw(format!("{:>5}  {}", r.escaped, share(r.escaped)))
            .fg(outcome_color(Outcome::Escaped)),
    ];
    if r.episodes > 0 {
        let (lo, hi) = wilson_interval(r.escaped, r.episodes, Z_95);
        escaped.push(Span::raw(format!("  95% CI {:.0}-{:.0}%", 100.0 * lo, 100.0 * hi)).fg(MUTED));
    }
    let row = |label: &str, k: u64, o: Outcome| {
        Line::from(vec![
            Span::raw(format!("{label:<10}")),
            Span::raw(format!("{k:>5}  {}", share(k))).fg(outcome_color(o)),
        ])
    };
    let lines = vec![
        Line::from(vec![
            Span::raw("episodes  "),
            Span::raw(format!("{:>5}", r.episodes)).bold(),
        ]),
        Line::from(escaped),
        row("captured", r.captured, Outcome::Captured),
        row("timeout", r.timeout, Outcome::Timeout),
        Line::from("held-out evaluation seeds, greedy").fg(MUTED),
    ];
    Paragraph::new(lines)
        .block(panel(format!(" Replay · {} ", r.label)))
        .render(area, buf);
}

fn render_outcomes(app: &App, area: Rect, buf: &mut Buffer) {
    let header = Row::new(
        ["#", "outcome", "time", "closest", "return"]
            .map(|h| Cell::from(Line::from(h).right_aligned()).style(Style::new().fg(MUTED))),
    );
    let rows = app.replay.lines.iter().map(|l| {
        let right = |t: String| Cell::from(Line::from(t).right_aligned());
        Row::new([
            right(format!("{}", l.index + 1)).style(Style::new().fg(MUTED)),
            right(l.outcome.as_str().to_string()).style(Style::new().fg(outcome_color(l.outcome))),
            right(format!("{:.0} s", l.survival_s)),
            right(format!("{:.0} m", l.closest_m)),
            right(format!("{:.2}", l.episode_return)),
        ])
    });
    let widths = [
        Constraint::Length(5),
        Constraint::Length(9),
        Constraint::Length(6),
        Constraint::Length(8),
        Constraint::Length(8),
    ];
    Table::new(rows, widths)
        .header(header)
        .column_spacing(2)
        .block(panel(" Episodes, newest first "))
        .render(area, buf);
}

fn render_status(app: &App, area: Rect, buf: &mut Buffer) {
    let line = match &app.status {
        Some(s) => {
            let color = match s.kind {
                StatusKind::Info => Color::Rgb(170, 190, 230),
                StatusKind::Success => Color::Rgb(90, 210, 110),
                StatusKind::Error => Color::Rgb(235, 80, 80),
            };
            Line::from(format!(" {}", s.text)).fg(color)
        }
        None => Line::from(match app.mode {
            Mode::Training => " training the learners in the background; pause stops training too",
            Mode::Replay => " replaying greedily, episode after episode",
        })
        .fg(MUTED),
    };
    line.render(area, buf);
}

fn render_footer(app: &App, area: Rect, buf: &mut Buffer) {
    let key = |k: &'static str| Span::raw(k).bold().fg(KEY);
    let text = |t: String| Span::raw(t).fg(MUTED);
    let steps_per_sec = app.speed() * app.tick_rate;
    let mut spans = vec![
        Span::raw(" "),
        key("p"),
        text(if app.paused { " resume  " } else { " pause  " }.into()),
        key("+/-"),
        text(if app.is_realtime() {
            " speed: real time  ".to_string()
        } else {
            format!(" speed {steps_per_sec:.0} steps/s  ")
        }),
    ];
    if app.mode == Mode::Training {
        let drawn = app.drawn_learner().map_or("-", |l| l.name.as_str());
        spans.extend([
            key("tab"),
            text(format!(" drawn: {drawn}  ")),
            key("s"),
            text(" save  ".into()),
        ]);
    }
    spans.extend([key("m"), text(" bag  ".into())]);
    spans.extend([key("q"), text(" quit".into())]);
    Line::from(spans).render(area, buf);
}
