//! Small drawing helpers shared by the screens: a tab bar, a confirmation box, learning-curve
//! charts that respect the theme, and a diagnostics table.

use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Clear, Paragraph, Wrap};
use ratatui::Frame;

use super::series::{Axes, PERFORMANCE};
use super::theme::Theme;
use crate::plot::{log10_curves, log_ticks, Curve};

pub use crate::text::{pad, truncate};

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
    question_box(frame, area, title, text, theme);
}

/// A box in the middle of `area` offering `choices`, one a line: (key, what it does); the
/// first is the one the box stands for, and any other key answers "no".
pub fn choose(
    frame: &mut Frame<'_>,
    area: Rect,
    title: &str,
    lines: &[String],
    choices: &[(String, String)],
    theme: &Theme,
) {
    let mut text: Vec<Line<'static>> = lines
        .iter()
        .map(|l| Line::from(Span::styled(l.clone(), theme.text)))
        .collect();
    text.push(Line::from(""));
    for (i, (key, what)) in choices.iter().enumerate() {
        let key_style = if i == 0 { theme.focus } else { theme.strong };
        text.push(Line::from(vec![
            Span::styled(format!(" {key} "), key_style),
            Span::styled(format!(" {what}"), theme.text),
        ]));
    }
    question_box(frame, area, title, text, theme);
}

fn question_box(
    frame: &mut Frame<'_>,
    area: Rect,
    title: &str,
    text: Vec<Line<'static>>,
    theme: &Theme,
) {
    let width = (area.width.saturating_sub(4)).min(64);
    let inner = width.saturating_sub(4).max(1) as usize;
    let wrapped: usize = text.iter().map(|l| l.width().max(1).div_ceil(inner)).sum();
    let height = (wrapped as u16 + 2).min(area.height);
    let rect = centered(area, width, height);
    frame.render_widget(Clear, rect);
    frame.render_widget(
        Paragraph::new(text)
            .wrap(Wrap { trim: false })
            .block(warning_block(title, theme)),
        rect,
    );
}

/// A `width` x `height` rectangle in the middle of `area`.
pub fn centered(area: Rect, width: u16, height: u16) -> Rect {
    Rect {
        x: area.x + area.width.saturating_sub(width) / 2,
        y: area.y + area.height.saturating_sub(height) / 2,
        width,
        height,
    }
}

/// The bordered, titled block of the boxes drawn over a screen.
fn warning_block<'a>(title: &str, theme: &Theme) -> Block<'a> {
    Block::default()
        .borders(Borders::ALL)
        .border_style(theme.warning)
        .title(Span::styled(format!(" {title} "), theme.warning))
}

/// A box in the middle of `area` showing `lines`, wrapped to fit (long paths and error
/// messages are read in full here).
pub fn message_box(
    frame: &mut Frame<'_>,
    area: Rect,
    title: &str,
    lines: &[String],
    theme: &Theme,
) {
    let width = area.width.saturating_sub(4).min(72);
    let inner = width.saturating_sub(2).max(1) as usize;
    let text: Vec<Line<'static>> = lines
        .iter()
        .map(|l| Line::from(Span::styled(l.clone(), theme.text)))
        .collect();
    let text = wrap_lines(&text, inner);
    let height = (text.len() as u16 + 2).min(area.height);
    let rect = centered(area, width, height);
    frame.render_widget(Clear, rect);
    frame.render_widget(
        Paragraph::new(text).block(warning_block(title, theme)),
        rect,
    );
}

/// What a scrolled pane has out of view, for its bottom border: `↑ 3 · ↓ 21 more (PgUp PgDn)`.
/// `None` when everything is in view.
pub fn scroll_hint(scroll: usize, visible: usize, total: usize) -> Option<String> {
    let below = total.saturating_sub(scroll + visible);
    match (scroll, below) {
        (0, 0) => None,
        (0, b) => Some(format!(" ↓ {b} more (PgDn) ")),
        (a, 0) => Some(format!(" ↑ {a} above (PgUp) ")),
        (a, b) => Some(format!(" ↑ {a} · ↓ {b} more (PgUp PgDn) ")),
    }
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
    chart_on(frame, area, curves, &PERFORMANCE, title, empty_note, theme);
}

/// [`chart`] on other axes: `axes` names the x and y columns, and with `log_y` the y values
/// (which must then be positive; a 0 is drawn a decade below the smallest positive value) are
/// drawn on a log scale with ticks at powers of ten.
pub fn chart_on(
    frame: &mut Frame<'_>,
    area: Rect,
    curves: &[Curve],
    axes: &Axes,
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
    let legend = legend_line(curves, area.width.saturating_sub(4) as usize, theme);
    let block = Block::default()
        .borders(Borders::ALL)
        .border_style(theme.rule)
        .title(Span::styled(format!(" {title} "), theme.h2))
        .title_bottom(legend);
    let logged;
    let curves = if axes.log_y {
        logged = log10_curves(curves);
        &logged
    } else {
        curves
    };
    frame.render_widget(learning_chart(curves, axes).block(block), area);
    if theme.plain {
        strip_colours(frame, area);
    }
}

/// The rows a chart should get at least (frame, 5 y labels with room between, the x labels
/// and the axis title); screens lay themselves out to give it that.
pub const CHART_MIN_HEIGHT: u16 = 10;

/// Bounds of all points (lines and bands): x as is, y with 5% of its span above and below,
/// never below 0 for values that are all 0 or more (returns that never go negative).
pub fn chart_bounds(curves: &[Curve]) -> Option<((f64, f64), (f64, f64))> {
    let mut xs = (f64::INFINITY, f64::NEG_INFINITY);
    let mut ys = (f64::INFINITY, f64::NEG_INFINITY);
    let all = curves
        .iter()
        .flat_map(|c| c.points.iter().chain(&c.lower).chain(&c.upper));
    for &(x, y) in all {
        if x.is_finite() && y.is_finite() {
            xs = (xs.0.min(x), xs.1.max(x));
            ys = (ys.0.min(y), ys.1.max(y));
        }
    }
    if xs.0 > xs.1 {
        return None;
    }
    if xs.1 <= xs.0 {
        xs = (xs.0 - 1.0, xs.1 + 1.0);
    }
    let span = ys.1 - ys.0;
    let pad = if span > 0.0 {
        span * 0.05
    } else if ys.0 == 0.0 {
        1.0
    } else {
        ys.0.abs() * 0.1
    };
    let mut lo = ys.0 - pad;
    if ys.0 >= 0.0 && lo < 0.0 {
        lo = 0.0;
    }
    Some((xs, (lo, ys.1 + pad)))
}

/// The legend for a chart's bottom border: `─ seed 0 ─ seed 10` in the lines' colours, cut
/// with `…` to `width`. Off the plot, so it never covers the axes or their labels.
fn legend_line(curves: &[Curve], width: usize, theme: &Theme) -> Line<'static> {
    let mut spans = vec![Span::styled(" ", theme.dim)];
    let mut used = 1;
    for (i, c) in curves.iter().enumerate() {
        let colour = crate::plot::TERM_PALETTE[i % crate::plot::TERM_PALETTE.len()];
        let label = format!(" {} ", c.label);
        let need = 2 + label.chars().count();
        if used + need > width {
            spans.push(Span::styled("… ", theme.dim));
            break;
        }
        spans.push(Span::styled("━━", Style::default().fg(colour)));
        spans.push(Span::styled(label, theme.text));
        used += need;
    }
    Line::from(spans)
}

/// The ratatui chart of learning curves: braille lines in the plot palette, bands as dark
/// grey lines, y range from the data ([`chart_bounds`]; for a log scale, [`log_ticks`]), no
/// legend inside the plot.
fn learning_chart<'a>(curves: &'a [Curve], axes: &Axes) -> ratatui::widgets::Chart<'a> {
    use ratatui::symbols::Marker;
    use ratatui::widgets::{Axis, Chart, Dataset, GraphType};
    let line = |data: &'a [(f64, f64)], colour: Color| {
        Dataset::default()
            .data(data)
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(Style::default().fg(colour))
    };
    let mut datasets = Vec::new();
    for c in curves {
        datasets.push(line(&c.lower, Color::DarkGray));
        datasets.push(line(&c.upper, Color::DarkGray));
    }
    for (i, c) in curves.iter().enumerate() {
        let colour = crate::plot::TERM_PALETTE[i % crate::plot::TERM_PALETTE.len()];
        datasets.push(line(&c.points, colour));
    }
    let ((x0, x1), (y0, y1)) = chart_bounds(curves).unwrap_or(((0.0, 1.0), (0.0, 1.0)));
    let ticks = |lo: f64, hi: f64, n: usize| -> Vec<String> {
        let suffix = lo.abs().max(hi.abs()) > 5e3;
        (0..n)
            .map(|i| {
                let v = lo + (hi - lo) * i as f64 / (n - 1) as f64;
                crate::plot::format_tick(v, hi - lo, suffix)
            })
            .collect()
    };
    let axis_style = Style::default().fg(Color::Gray);
    let (y_bounds, y_labels, y_title) = if axes.log_y {
        let (b, labels) = log_ticks(curves);
        (b, labels, format!("{} (log)", axes.y))
    } else {
        ((y0, y1), ticks(y0, y1, 5), axes.y.to_string())
    };
    Chart::new(datasets)
        .x_axis(
            Axis::default()
                .title(axes.x)
                .style(axis_style)
                .bounds([x0, x1])
                .labels(ticks(x0, x1, 3)),
        )
        .y_axis(
            Axis::default()
                .title(y_title)
                .style(axis_style)
                .bounds([y_bounds.0, y_bounds.1])
                .labels(y_labels),
        )
        .legend_position(None)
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

/// A diagnostics table: the `(name, value)` pairs of a row laid out column by column, with
/// as many columns as fit in `width` (each as wide as its longest name and value). Returns the
/// lines and how many pairs did not fit in `max_lines`.
pub fn table_lines(
    row: &[(String, f64)],
    width: usize,
    max_lines: usize,
    theme: &Theme,
) -> (Vec<Line<'static>>, usize) {
    if row.is_empty() || max_lines == 0 {
        return (Vec::new(), row.len());
    }
    let cells: Vec<(String, String)> = row
        .iter()
        .map(|(k, v)| (truncate(k, 20), crate::logx::format_g(*v)))
        .collect();
    let n = cells.len();
    // The widths of each column for a given number of columns.
    let widths = |cols: usize| -> Vec<(usize, usize)> {
        let rows = n.div_ceil(cols);
        cells
            .chunks(rows)
            .map(|col| {
                let k = col
                    .iter()
                    .map(|(k, _)| k.chars().count())
                    .max()
                    .unwrap_or(0);
                let v = col
                    .iter()
                    .map(|(_, v)| v.chars().count())
                    .max()
                    .unwrap_or(0);
                (k, v)
            })
            .collect()
    };
    let fits = |w: &[(usize, usize)]| w.iter().map(|(k, v)| k + v + 4).sum::<usize>() <= width;
    let cols = (1..=n.min(8))
        .rev()
        .find(|&c| fits(&widths(c)))
        .unwrap_or(1);
    let rows = n.div_ceil(cols);
    let col_w = widths(cols);
    let lines_n = rows.min(max_lines);
    let mut lines = Vec::with_capacity(lines_n);
    let mut shown = 0;
    for i in 0..lines_n {
        let mut spans = vec![Span::raw(" ")];
        for (c, (kw, vw)) in col_w.iter().enumerate() {
            let Some((name, v)) = cells.get(c * rows + i) else {
                continue;
            };
            shown += 1;
            spans.push(Span::styled(format!("{name:>kw$} "), theme.dim));
            spans.push(Span::styled(format!("{v:<vw$}   "), theme.text));
        }
        lines.push(Line::from(spans));
    }
    (lines, n - shown)
}

/// Wrap a styled line to `width` columns, at spaces where possible (long words are cut).
/// Styles are kept across the breaks.
pub fn wrap_line(line: &Line<'static>, width: usize) -> Vec<Line<'static>> {
    use unicode_width::UnicodeWidthChar;
    if width == 0 || line.width() <= width {
        return vec![line.clone()];
    }
    let cells: Vec<(char, Style)> = line
        .spans
        .iter()
        .flat_map(|s| s.content.chars().map(move |c| (c, s.style)))
        .collect();
    let mut out = Vec::new();
    let mut start = 0;
    while start < cells.len() {
        let mut w = 0;
        let mut end = start;
        let mut last_space = None;
        while end < cells.len() {
            let cw = cells[end].0.width().unwrap_or(0);
            if w + cw > width {
                break;
            }
            if cells[end].0 == ' ' {
                last_space = Some(end);
            }
            w += cw;
            end += 1;
        }
        if end < cells.len() {
            if let Some(sp) = last_space.filter(|&sp| sp > start) {
                end = sp + 1;
            }
        }
        if end == start {
            end = start + 1;
        }
        out.push(cells_to_line(&cells[start..end]));
        start = end;
    }
    out
}

/// Wrap every line (see [`wrap_line`]).
pub fn wrap_lines(lines: &[Line<'static>], width: usize) -> Vec<Line<'static>> {
    lines.iter().flat_map(|l| wrap_line(l, width)).collect()
}

fn cells_to_line(cells: &[(char, Style)]) -> Line<'static> {
    let mut spans: Vec<Span<'static>> = Vec::new();
    let mut text = String::new();
    let mut style = cells.first().map(|c| c.1).unwrap_or_default();
    for &(c, s) in cells {
        if s != style && !text.is_empty() {
            spans.push(Span::styled(std::mem::take(&mut text), style));
        }
        style = s;
        text.push(c);
    }
    if !text.is_empty() {
        spans.push(Span::styled(text, style));
    }
    Line::from(spans)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratatui::style::Color;

    #[test]
    fn wrapping_keeps_styles_and_breaks_at_spaces() {
        let red = Style::default().fg(Color::Red);
        let line = Line::from(vec![
            Span::styled("error: ", red),
            Span::raw("mismatched types here"),
        ]);
        let lines = wrap_line(&line, 12);
        let text: Vec<String> = lines
            .iter()
            .map(|l| l.spans.iter().map(|s| s.content.as_ref()).collect())
            .collect();
        assert_eq!(text, vec!["error: ", "mismatched ", "types here"]);
        assert_eq!(lines[0].spans[0].style, red);
        // A word longer than the width is cut.
        let long = wrap_line(&Line::from("abcdefghij"), 4);
        assert_eq!(long.len(), 3);
    }

    #[test]
    fn scroll_hint_says_what_is_out_of_view() {
        assert_eq!(scroll_hint(0, 10, 8), None);
        assert_eq!(scroll_hint(0, 10, 10), None);
        assert_eq!(
            scroll_hint(0, 10, 31).as_deref(),
            Some(" ↓ 21 more (PgDn) ")
        );
        assert_eq!(
            scroll_hint(3, 10, 31).as_deref(),
            Some(" ↑ 3 · ↓ 18 more (PgUp PgDn) ")
        );
        assert_eq!(
            scroll_hint(21, 10, 31).as_deref(),
            Some(" ↑ 21 above (PgUp) ")
        );
    }

    #[test]
    fn table_fits_the_width() {
        let row: Vec<(String, f64)> = (0..20).map(|i| (format!("Column{i}"), i as f64)).collect();
        let theme = Theme::plain();
        let (lines, hidden) = table_lines(&row, 80, 100, &theme);
        assert_eq!(hidden, 0);
        assert!(lines.iter().all(|l| l.width() <= 80));
        assert!(lines.len() < 20);
        let (lines, hidden) = table_lines(&row, 80, 2, &theme);
        assert_eq!(lines.len(), 2);
        assert!(hidden > 0);
    }
}
