//! Small drawing helpers shared by the screens: a tab bar, a confirmation box, learning-curve
//! charts that respect the theme, and a diagnostics table.

use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Clear, Paragraph, Wrap};
use ratatui::Frame;

use super::theme::Theme;
use crate::plot::Curve;

/// `s` cut to `width` characters, with `…` when cut.
pub fn truncate(s: &str, width: usize) -> String {
    if s.chars().count() <= width {
        return s.to_string();
    }
    let mut out: String = s.chars().take(width.saturating_sub(1)).collect();
    out.push('…');
    out
}

/// `s` padded (or cut) to exactly `width` characters.
pub fn pad(s: &str, width: usize) -> String {
    let t = truncate(s, width);
    format!("{t:<width$}")
}

/// A one-line tab bar: the current tab highlighted.
pub fn tab_bar(names: &[String], current: usize, theme: &Theme) -> Line<'static> {
    let mut spans = vec![Span::raw(" ")];
    for (i, name) in names.iter().enumerate() {
        let style = if i == current {
            theme.selected
        } else {
            theme.text
        };
        spans.push(Span::styled(format!(" {name} "), style));
        spans.push(Span::styled(" │ ", theme.dim));
    }
    spans.pop();
    spans.push(Span::styled("   Tab: next", theme.dim));
    Line::from(spans)
}

/// A box in the middle of `area` asking a yes/no question.
pub fn confirm(frame: &mut Frame<'_>, area: Rect, title: &str, lines: &[String], theme: &Theme) {
    let mut text: Vec<Line<'static>> = lines
        .iter()
        .map(|l| Line::from(Span::styled(l.clone(), theme.text)))
        .collect();
    text.push(Line::from(""));
    text.push(Line::from(vec![
        Span::styled(" y ", theme.focus),
        Span::styled(" yes    ", theme.text),
        Span::styled(" n ", theme.strong),
        Span::styled(" no (Esc)", theme.text),
    ]));
    let width = (area.width.saturating_sub(4)).min(64);
    let inner = width.saturating_sub(4).max(1) as usize;
    let wrapped: usize = text
        .iter()
        .map(|l| l.width().max(1).div_ceil(inner))
        .sum();
    let height = (wrapped as u16 + 2).min(area.height);
    let rect = Rect {
        x: area.x + (area.width - width) / 2,
        y: area.y + (area.height - height) / 2,
        width,
        height,
    };
    frame.render_widget(Clear, rect);
    frame.render_widget(
        Paragraph::new(text).wrap(Wrap { trim: false }).block(
            Block::default()
                .borders(Borders::ALL)
                .border_style(theme.warning)
                .title(Span::styled(format!(" {title} "), theme.warning)),
        ),
        rect,
    );
}

/// A learning-curve chart in `area`, framed and titled; a note instead of an empty chart.
/// With the plain theme (NO_COLOR) its colours are removed after drawing.
pub fn chart(
    frame: &mut Frame<'_>,
    area: Rect,
    curves: &[Curve],
    title: &str,
    empty_note: &str,
    theme: &Theme,
) {
    if area.width < 10 || area.height < 4 {
        return;
    }
    let has_points = curves.iter().any(|c| !c.points.is_empty());
    if !has_points {
        let block = Block::default()
            .borders(Borders::ALL)
            .border_style(theme.rule)
            .title(Span::styled(format!(" {title} "), theme.h2));
        frame.render_widget(
            Paragraph::new(Line::from(Span::styled(empty_note.to_string(), theme.dim)))
                .wrap(Wrap { trim: true })
                .block(block),
            area,
        );
        return;
    }
    let chart = crate::plot::chart_widget(curves, super::jobs::X_AXIS, "Performance").block(
        Block::default()
            .borders(Borders::ALL)
            .border_style(theme.rule)
            .title(Span::styled(format!(" {title} "), theme.h2)),
    );
    frame.render_widget(chart, area);
    if theme.plain {
        strip_colours(frame, area);
    }
}

/// Remove foreground and background colours from the cells of `area`.
pub fn strip_colours(frame: &mut Frame<'_>, area: Rect) {
    let buf = frame.buffer_mut();
    let area = area.intersection(buf.area);
    for y in area.top()..area.bottom() {
        for x in area.left()..area.right() {
            if let Some(cell) = buf.cell_mut((x, y)) {
                cell.fg = Color::Reset;
                cell.bg = Color::Reset;
            }
        }
    }
}

/// Remove colours from a style (for text from other programs under NO_COLOR).
pub fn plain_style(style: Style) -> Style {
    Style {
        fg: None,
        bg: None,
        ..style
    }
}

/// The cells of a diagnostics table: `(name, value)` laid out column by column in columns of
/// `col_w` characters; returns the lines and how many entries did not fit in `max_lines`.
pub fn table_lines(
    row: &[(String, f64)],
    width: usize,
    max_lines: usize,
    theme: &Theme,
) -> (Vec<Line<'static>>, usize) {
    if row.is_empty() || max_lines == 0 {
        return (Vec::new(), row.len());
    }
    let key_w = row
        .iter()
        .map(|(k, _)| k.chars().count())
        .max()
        .unwrap_or(8)
        .min(18);
    let col_w = key_w + 12;
    let cols = (width / col_w).max(1);
    let needed = row.len().div_ceil(cols);
    let lines_n = needed.min(max_lines);
    let shown = (lines_n * cols).min(row.len());
    let mut lines = Vec::with_capacity(lines_n);
    for i in 0..lines_n {
        let mut spans = Vec::new();
        for c in 0..cols {
            let k = c * lines_n + i;
            if k >= shown {
                continue;
            }
            let (name, v) = &row[k];
            spans.push(Span::styled(
                format!("{:>key_w$} ", truncate(name, key_w)),
                theme.dim,
            ));
            spans.push(Span::styled(
                format!("{:<11}", crate::logx::format_g(*v)),
                theme.text,
            ));
        }
        lines.push(Line::from(spans));
    }
    (lines, row.len() - shown)
}
