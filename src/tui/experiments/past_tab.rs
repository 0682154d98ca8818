//! The Past runs tab: the runs found in the data directory, the comparison of those selected,
//! and resuming an interrupted one.

use std::path::Path;

use crossterm::event::{KeyCode, KeyEvent};
use ratatui::layout::Rect;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph};
use ratatui::Frame;

use super::state::Experiments;
use crate::run::ResumeInfo;
use crate::text::quote_words;
use crate::tui::effects::Effect;
use crate::tui::history::{self, History};
use crate::tui::jobs::{Experiment, RunState};
use crate::tui::series::Row;
use crate::tui::widgets::{self, pad, truncate};
use crate::tui::{Action, Ctx};

/// The Resume action: continue the interrupted run under the cursor from its checkpoint, as
/// `spinup-tutor run ... --resume DIR` would. Its checkpoint is read on a worker thread; then
/// [`resumed_experiment`] starts it and the Runs tab shows it.
fn resume_past(e: &mut Experiments, ctx: &mut Ctx<'_>) -> Action {
    let Some(history::Row::Run(i)) = e.history.rows().get(e.history.cursor).cloned() else {
        return Action::Status("Put the cursor on a run (not a group) to resume it".to_string());
    };
    let past = &e.history.runs[i];
    let busy = ctx
        .lab
        .experiments
        .iter()
        .flat_map(|x| &x.runs)
        .any(|r| r.is_active() && r.output_dir == past.dir);
    if busy {
        return Action::Status(format!("{} is running already", past.exp_name));
    }
    // The chart keeps the epochs already done (those up to the checkpoint).
    let p = &past.progress;
    let rows: Vec<Row> = p
        .rows
        .iter()
        .map(|r| p.columns.iter().cloned().zip(r.iter().copied()).collect())
        .collect();
    Action::Run(Effect::Resume {
        dir: past.dir.clone(),
        rows,
    })
}

/// The experiment that continues an interrupted run, and the message saying so.
pub fn resumed_experiment(info: ResumeInfo, rows: Vec<Row>) -> (Experiment, String) {
    let command = format!(
        "spinup-tutor run {} --resume {}",
        info.algo,
        quote_words(&[info.dir.display().to_string()])
    );
    let status = format!(
        "Resuming {} at epoch {} of {}",
        info.exp_name,
        info.epochs_done + 1,
        info.epochs
    );
    let title = format!("{} (resumed)", info.exp_name);
    let exp = Experiment::new(title, vec![command], vec![RunState::resuming(info, rows)]);
    (exp, status)
}

/// Write the comparison chart into the data directory (on a worker thread).
fn save_comparison(h: &History, data_dir: &Path) -> Action {
    let fig = match h.figure() {
        Ok(f) => f,
        Err(e) => return Action::Status(e),
    };
    let names: Vec<String> = fig
        .curves
        .iter()
        .map(|c| crate::run::grid::valid_str(&c.label))
        .collect();
    let stem: String = truncate(&names.join("_vs_"), 80)
        .trim_end_matches('…')
        .to_string();
    let path = data_dir.join(format!("compare_{stem}.png"));
    Action::Run(Effect::SavePlot { path, figure: fig })
}

pub(super) fn draw_past(e: &Experiments, frame: &mut Frame<'_>, area: Rect, ctx: &Ctx<'_>) {
    let theme = ctx.theme;
    let h = &e.history;
    let data_dir = &ctx.lab.data_dir;
    let (list_area, chart_area) = if e.zoom {
        (Rect { width: 0, ..area }, area)
    } else {
        let lw = (area.width * 2 / 5).max(32).min(area.width);
        (
            Rect { width: lw, ..area },
            Rect {
                x: area.x + lw,
                width: area.width - lw,
                ..area
            },
        )
    };
    if list_area.width > 0 {
        let inner = list_area.width.saturating_sub(2) as usize;
        let mut lines: Vec<Line<'static>> = Vec::new();
        let rows = h.rows();
        if rows.is_empty() {
            lines.push(Line::from(Span::styled(
                "No runs here yet: finished runs appear after r.",
                theme.dim,
            )));
        }
        for (k, row) in rows.iter().enumerate().skip(h.scroll).take(e.past_height) {
            let (text, style) = match row {
                history::Row::Group(g) => {
                    let n = h.runs.iter().filter(|r| &r.exp_name == g).count();
                    (format!("{g} ({n})"), theme.h3)
                }
                history::Row::Run(i) => {
                    let r = &h.runs[*i];
                    let mark = if h.selected.contains(i) { "[x]" } else { "[ ]" };
                    let name = h.label(*i, data_dir);
                    let perf = r
                        .last_performance()
                        .map_or_else(String::new, |p| format!(" {}", crate::logx::format_g(p)));
                    // A run still training here shows so (its epochs are those read last); one
                    // that ended early is marked, with the key that resumes it.
                    let training = ctx.lab.is_training_in(&r.dir);
                    let (epochs, live, style) = match r.interrupted() {
                        _ if training => {
                            (format!("{}ep", r.progress.len()), " ● running", theme.text)
                        }
                        Some((done, of)) => (
                            format!("⏸ {done}/{of}ep"),
                            " interrupted: R resumes",
                            theme.warning,
                        ),
                        None => (format!("{}ep", r.progress.len()), "", theme.text),
                    };
                    (format!(" {mark} {name} {epochs}{perf}{live}"), style)
                }
            };
            let text = truncate(&text, inner);
            if k == h.cursor {
                lines.push(Line::from(Span::styled(pad(&text, inner), theme.selected)));
            } else {
                lines.push(Line::from(Span::styled(text, style)));
            }
        }
        // The run under the cursor, if interrupted, says so in full (its row may be cut).
        if let Some(history::Row::Run(i)) = rows.get(h.cursor) {
            let r = &h.runs[*i];
            if let (Some((done, of)), false) = (r.interrupted(), ctx.lab.is_training_in(&r.dir)) {
                let note = Line::from(Span::styled(
                    format!("⏸ {} was interrupted after epoch {done} of {of}: R resumes it from its last checkpoint", h.label(*i, data_dir)),
                    theme.warning,
                ));
                lines.extend(widgets::wrap_line(&note, inner));
            }
        }
        if !h.problems.is_empty() {
            let n = h.problems.len();
            let note = Line::from(Span::styled(
                format!(
                    "⚠ {n} unreadable run{} (u: why)",
                    if n == 1 { "" } else { "s" }
                ),
                theme.warning,
            ));
            lines.extend(widgets::wrap_line(&note, inner));
        }
        // The folder's name only: the full path is in the message of r (look again).
        let folder = data_dir.file_name().map_or_else(
            || data_dir.display().to_string(),
            |n| n.to_string_lossy().into(),
        );
        let title = format!(
            " {} · {} selected ",
            truncate(&folder, inner.saturating_sub(16)),
            h.selected.len()
        );
        frame.render_widget(
            Paragraph::new(lines).block(
                Block::default()
                    .borders(Borders::ALL)
                    .border_style(theme.rule)
                    .title(Span::styled(title, theme.h2)),
            ),
            list_area,
        );
    }
    let (curves, note) = match h.figure() {
        Ok(f) => (f.curves, String::new()),
        Err(msg) => (Vec::new(), msg),
    };
    let title = if h.selected.is_empty() {
        "Under the cursor (Space selects runs to compare)"
    } else {
        "Comparison: mean ± std over seeds"
    };
    let axes = h.axes().unwrap_or(crate::tui::series::PERFORMANCE);
    widgets::chart_on(frame, chart_area, &curves, &axes, title, &note, theme);
}

pub(super) fn past_key(e: &mut Experiments, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    let page = e.past_height.max(1) as isize;
    match key.code {
        KeyCode::Down | KeyCode::Char('j') => e.history.move_by(1),
        KeyCode::Up | KeyCode::Char('k') => e.history.move_by(-1),
        KeyCode::PageDown => e.history.move_by(page),
        KeyCode::PageUp => e.history.move_by(-page),
        KeyCode::Home | KeyCode::Char('g') => e.history.move_by(-100_000),
        KeyCode::End | KeyCode::Char('G') => e.history.move_by(100_000),
        KeyCode::Char(' ') => e.history.toggle(),
        KeyCode::Enter => e.zoom = !e.zoom,
        KeyCode::Char('c') => e.history.selected.clear(),
        KeyCode::Char('r') => {
            return Action::Run(Effect::ScanPast {
                data_dir: ctx.lab.data_dir.clone(),
                say: true,
            });
        }
        KeyCode::Char('p') => return save_comparison(&e.history, &ctx.lab.data_dir),
        KeyCode::Char('R') => return resume_past(e, ctx),
        KeyCode::Char('u') => {
            if e.history.problems.is_empty() {
                return Action::Status("Every run here could be read".to_string());
            }
            e.problems_open = true;
        }
        _ => {}
    }
    Action::None
}
