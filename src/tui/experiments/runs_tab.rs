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

    // The diagnostics of one run's latest epoch.
    let view = e
        .seed_view
        .filter(|&k| k < exp.runs.len())
        .or_else(|| exp.latest_run());
    let table_title;
    let mut table_body: Vec<Line<'static>> = Vec::new();
    let mut hidden = 0;
    let max_table = if e.full_table {
        rest.height.saturating_sub(1) as usize
    } else {
        (rest.height as usize / 2).saturating_sub(1).max(1)
    };
    match view.and_then(|k| Some((k, exp.runs.get(k)?))) {
        Some((k, r)) if !r.rows.is_empty() => {
            let epoch = r.rows.len();
            table_title = format!(
                " {} · epoch {epoch}/{} · {} · ← → other runs",
                labels.get(k).cloned().unwrap_or_default(),
                r.epochs,
                r.status_word()
            );
            if let Some(row) = r.rows.last() {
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
        let curves = exp.curves();
        widgets::chart(
            frame,
            Rect {
                height: chart_h,
                ..rest
            },
            &curves,
            "Performance",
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
        KeyCode::Char('d') => e.full_table = !e.full_table,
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
