//! The value map of a grid environment: each state's value V(s) as a coloured cell, with the
//! greedy action as an arrow, read from a run's `value_map.jsonl`.
//!
//! Tabular algorithms (value and policy iteration, Q-learning, SARSA) append one JSON object per
//! sweep or epoch to `<run_dir>/value_map.jsonl`; the last complete line is the newest map. A
//! line still being written (no closing brace yet) is skipped, so the map can be followed live.
//! [`crate::plot::value_map`] reads the file (and draws the same map as a PNG).

use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph};
use ratatui::Frame;
use unicode_width::UnicodeWidthStr;

use super::theme::Theme;

// The file's format and its reading live with the PNG figure of the same map (`plot
// --value-map`), below the TUI.
pub use crate::plot::value_map::{ValueMap, FILE};

/// A value as few characters: `.54`, `-13`, `1.0`.
fn short(v: f64, width: usize) -> String {
    let s = if v.abs() < 1.0 {
        let s = format!("{v:.2}");
        s.replacen("0.", ".", 1)
    } else if v.abs() < 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.0}")
    };
    if s.width() > width {
        String::new()
    } else {
        s
    }
}

/// The backgrounds of the goal and of holes and the cliff: the PNG's colours, off the heat scale.
const GOAL_BG: Color = rgb(crate::plot::value_map::GOAL_RGB);
const PIT_BG: Color = rgb(crate::plot::value_map::PIT_RGB);

const fn rgb((r, g, b): (u8, u8, u8)) -> Color {
    Color::Rgb(r, g, b)
}

/// A colour from dark blue (low) through green to yellow (high), for `t` in 0..=1 (the PNG's
/// colours too).
fn heat(t: f64) -> Color {
    let (r, g, b) = crate::plot::value_map::heat_rgb(t);
    Color::Rgb(r, g, b)
}

/// The columns and rows one cell takes in `width` x `height` (inside the borders).
fn cell_size(m: &ValueMap, width: usize, height: usize) -> (usize, usize) {
    let w = (width / m.cols.max(1)).clamp(2, 8);
    let h = (height.saturating_sub(2) / m.rows.max(1)).clamp(1, 3);
    (w, h)
}

/// The map as lines of text (and colour): a grid of cells `cw` columns by `ch` rows, each with
/// the greedy arrow and, where it fits, the value; holes, the goal and the cliff as their
/// letters. The plain theme marks cells with no colour (as in the snapshots).
pub fn grid_lines(m: &ValueMap, cw: usize, ch: usize, theme: &Theme) -> Vec<Line<'static>> {
    let (lo, hi) = m.range();
    let mut out = Vec::new();
    for r in 0..m.rows {
        for sub in 0..ch {
            let mut spans = Vec::new();
            for c in 0..m.cols {
                let i = r * m.cols + c;
                let kind = m.cell(i);
                // Holes, the goal and the cliff show their letter.
                let terminal = m.is_mark(i);
                let label = if terminal {
                    match kind {
                        'H' => "H".to_string(),
                        'G' => "G".to_string(),
                        'C' => "C".to_string(),
                        other => other.to_string(),
                    }
                } else {
                    let arrow = m.arrows[m.greedy[i]].clone();
                    let val = short(m.v[i], cw.saturating_sub(2));
                    if ch == 1 && !val.is_empty() && cw >= 6 {
                        format!("{arrow}{val}")
                    } else {
                        arrow
                    }
                };
                // Row of the cell that shows the label; the value goes on the next when the
                // cell is two or more rows high.
                let mid = ch.saturating_sub(1) / 2;
                let text = if sub == mid {
                    let start = if kind == 'S' && !terminal && cw >= 4 {
                        format!("S{label}")
                    } else {
                        label
                    };
                    start
                } else if sub == mid + 1 && !terminal {
                    short(m.v[i], cw.saturating_sub(1))
                } else {
                    String::new()
                };
                let pad = cw.saturating_sub(text.width());
                let left = pad / 2;
                let cell = format!("{}{}{}", " ".repeat(left), text, " ".repeat(pad - left));
                let style = if theme.plain {
                    theme.text
                } else if terminal {
                    match kind {
                        'G' => Style::default()
                            .fg(Color::Black)
                            .bg(GOAL_BG)
                            .add_modifier(Modifier::BOLD),
                        _ => Style::default().fg(Color::Gray).bg(PIT_BG),
                    }
                } else {
                    let t = if hi > lo {
                        (m.v[i] - lo) / (hi - lo)
                    } else {
                        0.5
                    };
                    let fg = if t > 0.6 { Color::Black } else { Color::White };
                    Style::default()
                        .fg(fg)
                        .bg(heat(t))
                        .add_modifier(Modifier::BOLD)
                };
                spans.push(Span::styled(cell, style));
            }
            out.push(Line::from(spans));
        }
    }
    out
}

/// The title of a map's box: `value_iteration on FrozenLake-v1 · sweep 570`.
pub fn title(m: &ValueMap) -> String {
    let step = if m.algo.contains("iteration") {
        "sweep"
    } else {
        "epoch"
    };
    let algo = if m.algo.is_empty() { "run" } else { &m.algo };
    format!(" {algo} on {} · {step} {} ", m.env, m.epoch)
}

/// Draw one map or several side by side (SARSA next to Q-learning), each in its own box with
/// its range and a legend below.
pub fn draw(frame: &mut Frame<'_>, area: Rect, maps: &[&ValueMap], theme: &Theme) {
    if maps.is_empty() {
        return;
    }
    let n = maps.len() as u16;
    let each = area.width / n;
    for (k, m) in maps.iter().enumerate() {
        let rect = Rect {
            x: area.x + each * k as u16,
            width: if k as u16 == n - 1 {
                area.width - each * (n - 1)
            } else {
                each
            },
            ..area
        };
        let inner_w = rect.width.saturating_sub(2) as usize;
        let inner_h = rect.height.saturating_sub(2) as usize;
        // Two rows stay for the range and the legend.
        let (cw, ch) = cell_size(m, inner_w, inner_h.saturating_sub(1));
        let mut lines = grid_lines(m, cw, ch, theme);
        let (lo, hi) = m.range();
        lines.push(Line::from(""));
        lines.push(Line::from(Span::styled(
            format!("V from {lo:.3} to {hi:.3}; arrows: greedy action"),
            theme.dim,
        )));
        let legend = "H hole · G goal · C cliff · S start";
        lines.push(Line::from(Span::styled(legend.to_string(), theme.dim)));
        frame.render_widget(
            Paragraph::new(lines).block(
                Block::default()
                    .borders(Borders::ALL)
                    .border_style(theme.rule)
                    .title(Span::styled(title(m), theme.h2)),
            ),
            rect,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn fixture() -> ValueMap {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/value_map/frozenlake4x4_value_map.jsonl");
        match ValueMap::read_last(&path) {
            Ok(Some(m)) => m,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_last_complete_line_is_the_map() {
        let m = fixture();
        assert_eq!(m.epoch, 570);
        assert_eq!((m.rows, m.cols), (4, 4));
        // The optimal policy of FrozenLake 4x4 (slippery, γ = 0.99): Left at the start.
        assert_eq!(m.greedy[0], 0);
        assert!((m.v[0] - 0.542).abs() < 1e-3);
        // A line still being written is skipped.
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let path = dir.path().join(FILE);
        let good = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/fixtures/value_map/frozenlake4x4_value_map.jsonl"),
        )
        .unwrap_or_default();
        std::fs::write(&path, format!("{good}{{\"epoch\": 571, \"rows\"")).unwrap_or(());
        assert_eq!(
            ValueMap::read_last(&path).ok().flatten().map(|m| m.epoch),
            Some(570)
        );
    }

    #[test]
    fn bad_lines_are_named() {
        let e = ValueMap::parse(
            r#"{"epoch":0,"rows":2,"cols":2,"cells":"SFHG","v":[0,0,0],"greedy":[0,0,0,0],"arrows":["←"],"terminal":[false,false,true,true]}"#,
        )
        .err()
        .unwrap_or_default();
        assert!(
            e.contains("`v` has 3 entries") && e.contains("2 x 2 = 4"),
            "{e}"
        );
    }

    #[test]
    fn arrows_and_marks_per_cell() {
        let m = fixture();
        let lines: Vec<String> = grid_lines(&m, 6, 1, &Theme::plain())
            .iter()
            .map(|l| l.spans.iter().map(|s| s.content.as_ref()).collect())
            .collect();
        assert_eq!(
            lines,
            [
                "S←.54  ↑.50  ↑.47  ↑.46 ",
                " ←.56   H    ←.36   H   ",
                " ↑.59  ↓.64  ←.62   H   ",
                "  H    →.74  ↓.86   G   ",
            ]
        );
    }

    fn screen(maps: &[&ValueMap], w: u16, h: u16) -> String {
        use ratatui::backend::TestBackend;
        use ratatui::Terminal;
        let mut t = Terminal::new(TestBackend::new(w, h)).unwrap_or_else(|e| panic!("{e}"));
        let theme = Theme::plain();
        t.draw(|f| draw(f, f.area(), maps, &theme))
            .unwrap_or_else(|e| panic!("{e}"));
        let b = t.backend().buffer().clone();
        (0..h)
            .map(|y| {
                let row: String = (0..w).map(|x| b[(x, y)].symbol().to_string()).collect();
                format!("{}\n", row.trim_end())
            })
            .collect()
    }

    /// Compare with `tests/snapshots/NAME.txt` (`UPDATE_SNAPSHOTS=1` writes it).
    fn snapshot(name: &str, text: &str) {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/snapshots")
            .join(format!("{name}.txt"));
        if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
            std::fs::write(&path, text).unwrap_or_else(|e| panic!("{e}"));
            return;
        }
        let old = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (UPDATE_SNAPSHOTS=1 writes it)", path.display()));
        assert_eq!(
            old, text,
            "snapshot {name} differs (UPDATE_SNAPSHOTS=1 to accept)"
        );
    }

    /// The map drawn in colour on a test terminal.
    fn coloured(m: &ValueMap, w: u16, h: u16) -> ratatui::buffer::Buffer {
        use ratatui::backend::TestBackend;
        use ratatui::Terminal;
        let mut t = Terminal::new(TestBackend::new(w, h)).unwrap_or_else(|e| panic!("{e}"));
        let theme = Theme::colored();
        t.draw(|f| draw(f, f.area(), &[m], &theme))
            .unwrap_or_else(|e| panic!("{e}"));
        t.backend().buffer().clone()
    }

    /// Where `text` starts on the screen (each of its characters one cell wide).
    fn find(b: &ratatui::buffer::Buffer, text: &str) -> (u16, u16) {
        let area = b.area;
        for y in 0..area.height {
            let row: Vec<String> = (0..area.width)
                .map(|x| b[(x, y)].symbol().to_string())
                .collect();
            let want: Vec<String> = text.chars().map(String::from).collect();
            if let Some(x) = row.windows(want.len()).position(|w| w == want.as_slice()) {
                return (x as u16, y);
            }
        }
        panic!("“{text}” is not on the screen");
    }

    #[test]
    fn the_heat_map_colours_low_and_high_values_apart_and_terminal_cells_their_own() {
        let m = fixture();
        let b = coloured(&m, 80, 24);
        // The lowest non-terminal value (.36, right of the first hole) is dark blue with white
        // text; the highest (.86, above the goal) yellow with black text; one between them
        // (.59) neither.
        let low = &b[find(&b, ".36")];
        assert_eq!(low.bg, Color::Rgb(40, 30, 110));
        assert_eq!(low.fg, Color::White);
        let high = &b[find(&b, ".86")];
        assert_eq!(high.bg, Color::Rgb(250, 220, 40));
        assert_eq!(high.fg, Color::Black);
        let mid = b[find(&b, ".59")].bg;
        assert!(mid != low.bg && mid != high.bg, "{mid:?}");
        // Every cell of a value's row carries its colour (the padding too).
        let (x, y) = find(&b, ".86");
        assert_eq!(b[(x - 1, y)].bg, high.bg);
        // Holes and the goal have colours of their own, off the scale.
        let holes: Vec<&ratatui::buffer::Cell> = b
            .content()
            .iter()
            .filter(|c| c.symbol() == "H" && c.bg != Color::Reset)
            .collect();
        assert_eq!(holes.len(), 4);
        assert!(holes.iter().all(|c| c.bg == PIT_BG && c.fg == Color::Gray));
        let goal: Vec<&ratatui::buffer::Cell> = b
            .content()
            .iter()
            .filter(|c| c.symbol() == "G" && c.bg != Color::Reset)
            .collect();
        assert_eq!(goal.len(), 1);
        assert_eq!(goal[0].bg, GOAL_BG);
        for t in 0..=100 {
            let c = heat(f64::from(t) / 100.0);
            assert!(c != GOAL_BG && c != PIT_BG, "{t}: {c:?}");
        }
        // The plain theme (NO_COLOR) draws the same map with no colour at all.
        let plain = screen(&[&m], 80, 24);
        assert!(plain.contains(".86"), "{plain}");
    }

    #[test]
    fn value_map_snapshots_80x24_and_120x40() {
        let m = fixture();
        for (w, h) in [(80, 24), (120, 40)] {
            let s = screen(&[&m], w, h);
            assert!(
                s.contains("value_iteration on FrozenLake-v1 · sweep 570"),
                "{s}"
            );
            // Every hole and the goal are marked; the start shows its arrow.
            assert_eq!(s.matches(" H ").count(), 4, "{s}");
            assert!(s.contains(" G "), "{s}");
            assert!(s.contains("S←"), "{s}");
            snapshot(&format!("value_map_{w}x{h}"), &s);
        }
        // Two runs side by side.
        let mut other = m.clone();
        other.algo = "q_learning".to_string();
        other.epoch = 20;
        let s = screen(&[&m, &other], 120, 40);
        assert!(
            s.contains("sweep 570") && s.contains("q_learning on FrozenLake-v1 · epoch 20"),
            "{s}"
        );
        snapshot("value_map_two_120x40", &s);
    }
}
