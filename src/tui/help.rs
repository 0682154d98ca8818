//! The `?` overlay: every key of the current screen.

use ratatui::layout::Rect;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Clear, Paragraph};
use ratatui::Frame;

use super::theme::Theme;

/// Keys that work on every screen.
pub const GLOBAL_KEYS: &[(&str, &str)] = &[
    ("? or F1", "show or hide this help"),
    ("Ctrl-C", "quit at once (progress is saved)"),
];

/// Draw the help box centred in `area`.
pub fn draw(frame: &mut Frame<'_>, area: Rect, title: &str, keys: &[(&str, &str)], theme: &Theme) {
    let key_w = keys
        .iter()
        .chain(GLOBAL_KEYS)
        .map(|(k, _)| k.chars().count())
        .max()
        .unwrap_or(0);
    let mut lines = Vec::new();
    let row = |k: &str, what: &str| {
        Line::from(vec![
            Span::styled(format!(" {k:<key_w$}  "), theme.strong),
            Span::styled(what.to_string(), theme.text),
        ])
    };
    for (k, what) in keys {
        lines.push(row(k, what));
    }
    lines.push(Line::from(""));
    lines.push(Line::from(Span::styled(" Everywhere", theme.h3)));
    for (k, what) in GLOBAL_KEYS {
        lines.push(row(k, what));
    }
    lines.push(Line::from(""));
    lines.push(Line::from(Span::styled(
        " Esc, ? or Enter closes this help.",
        theme.dim,
    )));
    let text_w = lines.iter().map(|l| l.width()).max().unwrap_or(20) as u16;
    let width = (text_w + 4).min(area.width);
    let height = (lines.len() as u16 + 2).min(area.height);
    let rect = Rect {
        x: area.x + (area.width - width) / 2,
        y: area.y + (area.height - height) / 2,
        width,
        height,
    };
    let block = Block::default()
        .borders(Borders::ALL)
        .border_style(theme.h2)
        .title(Span::styled(format!(" Keys: {title} "), theme.h2));
    frame.render_widget(Clear, rect);
    frame.render_widget(Paragraph::new(lines).block(block), rect);
}
