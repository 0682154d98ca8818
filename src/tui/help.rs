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

/// Draw the help box centred in `area`. When the keys do not fit, the box scrolls: `scroll`
/// is the first line shown (clamped here).
pub fn draw(
    frame: &mut Frame<'_>,
    area: Rect,
    title: &str,
    keys: &[(&str, &str)],
    theme: &Theme,
    scroll: &mut usize,
) {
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
        if what.is_empty() {
            // A heading between groups of keys.
            lines.push(Line::from(Span::styled(format!(" {k}"), theme.h3)));
        } else {
            lines.push(row(k, what));
        }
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
    let rect = super::widgets::centered(area, width, height);
    let inner_h = height.saturating_sub(2) as usize;
    let max_scroll = lines.len().saturating_sub(inner_h);
    *scroll = (*scroll).min(max_scroll);
    let more = if max_scroll > 0 {
        " (↑↓ for more)"
    } else {
        ""
    };
    let block = Block::default()
        .borders(Borders::ALL)
        .border_style(theme.h2)
        .title(Span::styled(format!(" Keys: {title}{more} "), theme.h2));
    frame.render_widget(Clear, rect);
    frame.render_widget(
        Paragraph::new(lines)
            .scroll((*scroll as u16, 0))
            .block(block),
        rect,
    );
}
