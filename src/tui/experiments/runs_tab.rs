//! The Runs tab: this session's experiments, a live chart of each, its diagnostics, stop and
//! "save the chart as a PNG".

use crossterm::event::{KeyCode, KeyEvent};
use ratatui::layout::Rect;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Wrap};
use ratatui::Frame;

use super::state::{Experiments, Tab};
use crate::text::first_line;
use crate::tui::effects::Effect;
use crate::tui::jobs::{format_duration, Experiment, RunState, RunStatus};
use crate::tui::series::{value, Row};
use crate::tui::theme::Theme;
use crate::tui::widgets::{self, pad, truncate};
use crate::tui::{Action, Ctx};

/// Write the experiment's chart as a PNG next to its runs (on a worker thread).
fn save_plot(exp: &Experiment) -> Action {
    let Some(path) = exp.plot_path() else {
        return Action::Status("This experiment has no runs".to_string());
    };
    if exp.curves().is_empty() {
        return Action::Status("Nothing to plot yet: wait for the first epoch".to_string());
    }
    Action::Run(Effect::SavePlot {
        path,
        figure: exp.figure(),
    })
}

/// Two lines per experiment for the side list: its title, then its progress.
fn experiment_lines(
    exp: &Experiment,
    width: usize,
    selected: bool,
    theme: &Theme,
) -> [Line<'static>; 2] {
    let (done, total) = exp.epochs();
    let failed = exp
        .runs
        .iter()
        .any(|r| matches!(r.status, RunStatus::Failed(_)));
    let stopped = exp.runs.iter().any(|r| r.status == RunStatus::Stopped);
    let (mark, word, style) = if exp.is_active() {
        ("▶", "running", theme.tryit)
    } else if failed {
        ("✗", "failed", theme.wrong)
    } else if stopped {
        ("■", "stopped", theme.warning)
    } else {
        ("✓", "finished", theme.correct)
    };
    let title = format!("{mark} {}", exp.title);
    let progress = format!("  {word} · {done}/{total} epochs");
    if selected {
        [
            Line::from(Span::styled(pad(&title, width), theme.selected)),
            Line::from(Span::styled(pad(&progress, width), theme.selected)),
        ]
    } else {
        [
            Line::from(Span::styled(truncate(&title, width), style)),
            Line::from(Span::styled(truncate(&progress, width), theme.dim)),
        ]
    }
}

pub(super) fn draw_runs(e: &Experiments, frame: &mut Frame<'_>, area: Rect, ctx: &Ctx<'_>) {
    let theme = ctx.theme;
    let exps = &ctx.lab.experiments;
    if exps.is_empty() {
        let text = vec![
            Line::from(Span::styled(
                "No experiments in this session yet.",
                theme.strong,
            )),
            Line::from(""),
            Line::from(
                "Fill in the New tab (Tab or 1) and press r, press r on an algorithm in the",
            ),
            Line::from("Algorithms screen, or Enter on a “Try it” box of a lesson."),
            Line::from(""),
            Line::from("Earlier runs are in the Past runs tab (3)."),
        ];
        frame.render_widget(
            Paragraph::new(text).wrap(Wrap { trim: false }).block(
                Block::default()
                    .borders(Borders::ALL)
                    .border_style(theme.rule),
            ),
            area,
        );
        return;
    }
    let i = e.selected.min(exps.len() - 1);
    let exp = &exps[i];
    // The side list on wide screens.
    let main = if area.width >= 110 {
        let lw = 34;
        let list = Rect { width: lw, ..area };
        let inner = lw.saturating_sub(2) as usize;
        // Keep the selected experiment in view.
        let fit = (list.height.saturating_sub(2) / 2).max(1) as usize;
        let first = (i + 1).saturating_sub(fit);
        let lines: Vec<Line<'static>> = exps
            .iter()
            .enumerate()
            .skip(first)
            .take(fit)
            .flat_map(|(k, x)| experiment_lines(x, inner, k == i, theme))
            .collect();
        frame.render_widget(
            Paragraph::new(lines).block(
                Block::default()
                    .borders(Borders::ALL)
                    .border_style(theme.rule)
                    .title(Span::styled(" Experiments ", theme.h2)),
            ),
            list,
        );
        Rect {
            x: area.x + lw,
            width: area.width - lw,
            ..area
        }
    } else {
        area
    };
    let width = main.width as usize;

    // Header: title and position, then status and ETA.
    let mut header: Vec<Line<'static>> = Vec::new();
    let pos = format!("{}/{} ↑↓ ", i + 1, exps.len());
    let title_w = width.saturating_sub(pos.chars().count() + 2);
    header.push(Line::from(vec![
        Span::styled(format!(" {}", pad(&exp.title, title_w)), theme.h2),
        Span::styled(format!(" {pos}"), theme.dim),
    ]));
    let (done, total) = exp.epochs();
    let count = |f: &dyn Fn(&RunState) -> bool| exp.runs.iter().filter(|r| f(r)).count();
    let running = count(&|r| r.status == RunStatus::Running && !r.stopping());
    let stopping = count(&|r| r.status == RunStatus::Running && r.stopping());
    let queued = count(&|r| r.status == RunStatus::Queued);
    let finished = count(&|r| r.status == RunStatus::Done);
    let stopped = count(&|r| r.status == RunStatus::Stopped);
    let failed = count(&|r| matches!(r.status, RunStatus::Failed(_)));
    let mut parts = vec![format!("epochs {done}/{total}")];
    for (n, word) in [
        (running, "running"),
        (stopping, "stopping after this epoch"),
        (queued, "queued"),
        (finished, "done"),
        (stopped, "stopped"),
        (failed, "failed"),
    ] {
        if n > 0 {
            parts.push(format!("{n} {word}"));
        }
    }
    let eta = if exp.is_active() && running + queued == 0 {
        "finishing the current epoch".to_string()
    } else if exp.is_active() {
        match exp.eta() {
            Some(d) => format!("ETA {}", format_duration(d)),
            None => "ETA after the first epoch".to_string(),
        }
    } else {
        "finished".to_string()
    };
    parts.push(eta);
    header.push(Line::from(Span::styled(
        truncate(&format!(" {}", parts.join(" · ")), width),
        if exp.is_active() {
            theme.tryit
        } else {
            theme.dim
        },
    )));
    // Failed runs say why.
    let labels = exp.labels();
    for (r, label) in exp.runs.iter().zip(&labels) {
        if let RunStatus::Failed(msg) = &r.status {
            header.push(Line::from(vec![
                Span::styled(format!(" {label} failed: "), theme.wrong),
                Span::styled(first_line(msg).to_string(), theme.text),
            ]));
        }
    }
    let header_h = (header.len() as u16).min(main.height / 3).max(2);
    frame.render_widget(
        Paragraph::new(header).wrap(Wrap { trim: false }),
        Rect {
            height: header_h,
            ..main
        },
    );
    let rest = Rect {
        y: main.y + header_h,
        height: main.height.saturating_sub(header_h),
        ..main
    };

    // The value maps instead of the chart (`v`), two side by side at most, read anew on every
    // draw so that a running run's map changes as it learns.
    if e.value_map {
        draw_value_maps(exp, frame, rest, theme);
        return;
    }

    // The diagnostics of one run's latest epoch.
    let view = e
        .seed_view
        .filter(|&k| k < exp.runs.len())
        .or_else(|| exp.latest_run());
    let table_title;
    let mut table_body: Vec<Line<'static>> = Vec::new();
    let mut hidden = 0;
    // The chart gets its least height first; the latest epoch's table has the rest (with a
    // line saying what does not fit).
    let chart_min = widgets::CHART_MIN_HEIGHT.min(rest.height.saturating_sub(3));
    let max_table = if e.full_table {
        rest.height.saturating_sub(1) as usize
    } else {
        (rest.height.saturating_sub(chart_min) as usize)
            .saturating_sub(2)
            .max(1)
    };
    match view.and_then(|k| Some((k, exp.runs.get(k)?))) {
        Some((k, r)) if !r.rows.is_empty() => {
            let epoch = r.rows.len();
            table_title = format!(
                " {} · epoch {epoch}/{} · {} · ← → other runs{}",
                labels.get(k).cloned().unwrap_or_default(),
                r.epochs,
                r.status_word(),
                if e.full_table {
                    " · ↑↓ scroll · d chart"
                } else {
                    ""
                }
            );
            if e.full_table {
                table_body = over_epochs(&r.rows, width, max_table, e.diag_scroll, theme);
            } else if let Some(row) = r.rows.last() {
                let (lines, h) = widgets::table_lines(row, width, max_table, theme);
                table_body = lines;
                hidden = h;
            }
        }
        _ => {
            table_title = " Diagnostics appear after the first epoch".to_string();
        }
    }
    if hidden > 0 {
        table_body.push(Line::from(Span::styled(
            format!(" … {hidden} more: d shows them all"),
            theme.dim,
        )));
    }
    let table_h = (table_body.len() as u16 + 1).min(rest.height);
    let chart_h = if e.full_table {
        0
    } else {
        rest.height.saturating_sub(table_h)
    };
    if chart_h >= 4 {
        // The learning curve; for value and policy iteration, the residual per sweep.
        let curves = exp.curves();
        let axes = exp.axes();
        widgets::chart_on(
            frame,
            Rect {
                height: chart_h,
                ..rest
            },
            &curves,
            &axes,
            axes.title(),
            "The chart fills in after the first epoch.",
            theme,
        );
    }
    let table_area = Rect {
        y: rest.y + chart_h,
        height: rest.height.saturating_sub(chart_h),
        ..rest
    };
    let mut lines = vec![Line::from(Span::styled(
        truncate(&table_title, width),
        theme.strong,
    ))];
    lines.extend(table_body);
    frame.render_widget(Paragraph::new(lines), table_area);
}

pub(super) fn runs_key(e: &mut Experiments, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    let n = ctx.lab.experiments.len();
    if n == 0 {
        return match key.code {
            KeyCode::Enter => {
                e.tab = Tab::New;
                Action::None
            }
            _ => Action::None,
        };
    }
    let i = e.selected.min(n - 1);
    let runs = ctx.lab.experiments[i].runs.len();
    if e.full_table {
        match key.code {
            KeyCode::Down | KeyCode::Char('j') => {
                e.diag_scroll += 1;
                return Action::None;
            }
            KeyCode::Up | KeyCode::Char('k') => {
                e.diag_scroll = e.diag_scroll.saturating_sub(1);
                return Action::None;
            }
            KeyCode::PageDown => {
                e.diag_scroll += 10;
                return Action::None;
            }
            KeyCode::PageUp => {
                e.diag_scroll = e.diag_scroll.saturating_sub(10);
                return Action::None;
            }
            _ => {}
        }
    }
    match key.code {
        KeyCode::Down | KeyCode::Char('j') => {
            e.selected = (i + 1).min(n - 1);
            e.seed_view = None;
        }
        KeyCode::Up | KeyCode::Char('k') => {
            e.selected = i.saturating_sub(1);
            e.seed_view = None;
        }
        KeyCode::Right | KeyCode::Char('l') | KeyCode::Left | KeyCode::Char('h') if runs > 0 => {
            let cur = e
                .seed_view
                .or_else(|| ctx.lab.experiments[i].latest_run())
                .unwrap_or(0);
            let forward = matches!(key.code, KeyCode::Right | KeyCode::Char('l'));
            e.seed_view = Some(if forward {
                (cur + 1) % runs
            } else {
                (cur + runs - 1) % runs
            });
        }
        KeyCode::Char('d') => {
            e.full_table = !e.full_table;
            e.diag_scroll = 0;
        }
        KeyCode::Char('v') => {
            if !e.value_map && value_map_dirs(&ctx.lab.experiments[i]).is_empty() {
                return Action::Status(
                    "No value map: only tabular runs (value_iteration, policy_iteration, \
                     q_learning, sarsa) on a grid env write value_map.jsonl"
                        .to_string(),
                );
            }
            e.value_map = !e.value_map;
        }
        KeyCode::Char('s') => {
            if !ctx.lab.experiments[i].is_active() {
                return Action::Status("This experiment has already finished".to_string());
            }
            ctx.lab.stop(i, None);
            return Action::Status(
                "Stopping after the current epoch; the finished epochs are kept".to_string(),
            );
        }
        KeyCode::Char('p') => return save_plot(&ctx.lab.experiments[i]),
        _ => {}
    }
    Action::None
}

/// Every logged column over the epochs of a run: its name, a sparkline of all its values
/// (what the chart does not show) and its last value, with the lowest and highest when there
/// is room. One column a line when they all fit, else two side by side; `scroll` is the first
/// line in view and the last line says what is out of view.
fn over_epochs(
    rows: &[Row],
    width: usize,
    height: usize,
    scroll: usize,
    theme: &Theme,
) -> Vec<Line<'static>> {
    let Some(last) = rows.last() else {
        return Vec::new();
    };
    let columns: Vec<&str> = last.iter().map(|(k, _)| k.as_str()).collect();
    let name_w = columns
        .iter()
        .map(|c| c.chars().count())
        .max()
        .unwrap_or(0)
        .min(20);
    let num_w = 9;
    let room = height.saturating_sub(1).max(1);
    // Side by side when one a line would not fit and the halves still have room.
    let pairs = columns.len() > room && width >= 2 * (name_w + 2 + 8 + num_w + 2);
    let per_line = if pairs { 2 } else { 1 };
    let cell_w = width.saturating_sub(1) / per_line;
    let extra = if pairs { 0 } else { 2 * (num_w + 1) };
    let spark_w = cell_w
        .saturating_sub(name_w + 2 + num_w + 2 + extra)
        .clamp(4, 60);
    let show = |v: f64| {
        if v.is_finite() {
            crate::logx::format_g(v)
        } else {
            "-".to_string()
        }
    };
    let header = if pairs {
        let one = format!(
            " {:<name_w$}  {:<spark_w$} {:>num_w$} ",
            "column",
            truncate(&format!("epochs 1–{}", rows.len()), spark_w),
            "last"
        );
        format!("{one}{one}")
    } else {
        format!(
            " {:<name_w$}  {:<spark_w$} {:>num_w$} {:>num_w$} {:>num_w$}",
            "column",
            truncate(&format!("epochs 1–{}", rows.len()), spark_w),
            "last",
            "min",
            "max"
        )
    };
    let mut lines = vec![Line::from(Span::styled(header, theme.dim))];
    let cells: Vec<Vec<Span<'static>>> = columns
        .iter()
        .map(|column| {
            let values: Vec<f64> = rows
                .iter()
                .map(|r| value(r, column).unwrap_or(f64::NAN))
                .collect();
            let finite = values.iter().copied().filter(|v| v.is_finite());
            let lo = finite.clone().fold(f64::INFINITY, f64::min);
            let hi = finite.fold(f64::NEG_INFINITY, f64::max);
            let latest = show(values.last().copied().unwrap_or(f64::NAN));
            let numbers = if pairs {
                format!(" {latest:>num_w$} ")
            } else {
                format!(
                    " {latest:>num_w$} {:>num_w$} {:>num_w$}",
                    show(lo),
                    show(hi)
                )
            };
            vec![
                Span::styled(
                    format!(" {:<name_w$}  ", truncate(column, name_w)),
                    theme.strong,
                ),
                Span::styled(
                    format!("{:<spark_w$}", sparkline(&values, spark_w)),
                    theme.tryit,
                ),
                Span::styled(numbers, theme.text),
            ]
        })
        .collect();
    // Column-major when side by side: the left half reads down, then the right half.
    let n_lines = cells.len().div_ceil(per_line);
    let body_room = room.saturating_sub(1).max(1);
    let fits = n_lines <= room;
    let shown = if fits { room } else { body_room };
    let scroll = scroll.min(n_lines.saturating_sub(shown));
    for line in (0..n_lines).skip(scroll).take(shown) {
        let mut spans = Vec::new();
        for half in 0..per_line {
            if let Some(cell) = cells.get(half * n_lines + line) {
                spans.extend(cell.iter().cloned());
            }
        }
        lines.push(Line::from(spans));
    }
    let below = n_lines.saturating_sub(scroll + shown);
    if !fits {
        lines.push(Line::from(Span::styled(
            format!(" ↑ {scroll} above · ↓ {below} more (↑↓ PgUp PgDn)"),
            theme.dim,
        )));
    }
    lines
}

/// Values as a row of block characters `▁▂▃▄▅▆▇█`, at most `width` of them (the epochs
/// evenly sampled when there are more); gaps for values that are not finite.
fn sparkline(values: &[f64], width: usize) -> String {
    const BARS: [char; 8] = ['▁', '▂', '▃', '▄', '▅', '▆', '▇', '█'];
    let n = values.len();
    if n == 0 || width == 0 {
        return String::new();
    }
    let cells = n.min(width);
    let picked: Vec<f64> = (0..cells).map(|i| values[i * n / cells]).collect();
    let finite = picked.iter().copied().filter(|v| v.is_finite());
    let lo = finite.clone().fold(f64::INFINITY, f64::min);
    let hi = finite.fold(f64::NEG_INFINITY, f64::max);
    picked
        .iter()
        .map(|&v| {
            if !v.is_finite() {
                ' '
            } else if hi > lo {
                BARS[(((v - lo) / (hi - lo)) * 7.0).round().clamp(0.0, 7.0) as usize]
            } else {
                BARS[3]
            }
        })
        .collect()
}

/// The run directories of an experiment that hold a value map.
fn value_map_dirs(exp: &Experiment) -> Vec<std::path::PathBuf> {
    exp.runs
        .iter()
        .map(|r| r.output_dir.join(crate::tui::valuemap::FILE))
        .filter(|p| p.is_file())
        .collect()
}

/// The newest value map of (at most) the first two runs that have one, side by side.
fn draw_value_maps(exp: &Experiment, frame: &mut Frame<'_>, area: Rect, theme: &Theme) {
    use crate::tui::valuemap::{self, ValueMap};
    let mut maps = Vec::new();
    let mut notes = Vec::new();
    for path in value_map_dirs(exp).into_iter().take(2) {
        match ValueMap::read_last(&path) {
            Ok(Some(m)) => maps.push(m),
            Ok(None) => notes.push(format!("{}: no complete map yet", path.display())),
            Err(e) => notes.push(e),
        }
    }
    let refs: Vec<&ValueMap> = maps.iter().collect();
    if refs.is_empty() {
        let mut lines = vec![Line::from(Span::styled(
            "No value map to show yet (v goes back to the chart).",
            theme.strong,
        ))];
        lines.extend(
            notes
                .into_iter()
                .map(|n| Line::from(Span::styled(n, theme.dim))),
        );
        frame.render_widget(Paragraph::new(lines).wrap(Wrap { trim: false }), area);
        return;
    }
    valuemap::draw(frame, area, &refs, theme);
}

#[cfg(test)]
mod tests {
    use super::sparkline;

    #[test]
    fn a_sparkline_rises_with_its_values_and_fits_its_width() {
        assert_eq!(
            sparkline(&[0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0], 8),
            "▁▂▃▄▅▆▇█"
        );
        assert_eq!(sparkline(&[1.0, 1.0], 8), "▄▄");
        assert_eq!(sparkline(&[0.0, f64::NAN, 2.0], 8), "▁ █");
        assert_eq!(
            sparkline(&(0..100).map(f64::from).collect::<Vec<_>>(), 10)
                .chars()
                .count(),
            10
        );
    }
}
