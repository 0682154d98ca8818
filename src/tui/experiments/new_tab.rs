//! The New tab: the form, each field's problem on its row, and the information box (what the
//! focused field means, the command the form stands for, and the plan or its errors).

use std::path::Path;

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use ratatui::layout::Rect;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph};
use ratatui::Frame;

use super::plan::{problems_summary, row_note};
use super::state::Experiments;
use super::WIDE;
use crate::text::first_line;
use crate::tui::form::{problem_for, Form, Kind, Problem};
use crate::tui::jobs::GymStatus;
use crate::tui::theme::Theme;
use crate::tui::widgets::{self, pad, truncate};
use crate::tui::{Action, Ctx};

pub(super) fn draw_new(e: &Experiments, frame: &mut Frame<'_>, area: Rect, ctx: &Ctx<'_>) {
    let theme = ctx.theme;
    let wide = area.width >= WIDE;
    let (form_area, info_area) = if wide {
        let w = area.width * 11 / 20;
        (
            Rect { width: w, ..area },
            Rect {
                x: area.x + w,
                width: area.width - w,
                ..area
            },
        )
    } else {
        // As `layout` measured it; the form's box keeps its borders and a row.
        let info_h = e.info_height.min(area.height.saturating_sub(3));
        (
            Rect {
                height: area.height - info_h,
                ..area
            },
            Rect {
                y: area.y + area.height - info_h,
                height: info_h,
                ..area
            },
        )
    };
    let inner_w = form_area.width.saturating_sub(2) as usize;
    let label_w = 22.min(inner_w / 2);
    let mut lines: Vec<Line<'static>> = Vec::new();
    let problems: &[Problem] = e.check.as_ref().err().map_or(&[], Vec::as_slice);
    let total = e.form.fields.len() + 1;
    for i in (e.form.scroll..total).take(e.form_height) {
        let focused = i == e.form.focus;
        if i == e.form.fields.len() {
            let style = if focused { theme.focus } else { theme.strong };
            lines.push(Line::from(vec![
                Span::raw(" ".repeat(label_w + 1)),
                Span::styled(" ▶ Start (r) ", style),
            ]));
            continue;
        }
        let f = &e.form.fields[i];
        let editing = focused && e.form.editing.is_some();
        let mut value = f.value.clone();
        if matches!(f.kind, Kind::Choice { .. } | Kind::Toggle) && !editing {
            value = format!("‹ {value} ›");
        }
        if editing {
            value.push('█');
        }
        let value_w = inner_w.saturating_sub(label_w + 2);
        // A field with a problem says so on its row (in full under Errors), also while it is
        // typed into: the form is checked at every key.
        let (note, note_style) = match problem_for(problems, &f.key) {
            Some(p) => (format!("  ✗ {}", row_note(&p.message)), theme.wrong),
            _ if f.is_default() || editing => (String::new(), theme.dim),
            _ => (format!("  (default {})", f.default), theme.dim),
        };
        let value_text = truncate(&value, value_w);
        let room =
            value_w.saturating_sub(unicode_width::UnicodeWidthStr::width(value_text.as_str()));
        let note = truncate(&note, room);
        let label_style = if focused {
            theme.selected
        } else {
            theme.strong
        };
        let value_style = if editing {
            theme.focus
        } else if focused {
            theme.selected
        } else if f.is_default() {
            theme.text
        } else {
            theme.code
        };
        lines.push(Line::from(vec![
            Span::styled(format!(" {}", pad(&f.label, label_w)), label_style),
            Span::styled(" ", label_style),
            Span::styled(value_text, value_style),
            Span::styled(note, note_style),
        ]));
    }
    let algo = e.form.algo();
    let mut block = Block::default()
        .borders(Borders::ALL)
        .border_style(theme.rule)
        .title(Span::styled(format!(" New experiment: {algo} "), theme.h2));
    // Rows out of view say so on the border: the Start button is the last row.
    let below = total.saturating_sub(e.form.scroll + e.form_height);
    let hint = match (e.form.scroll, below) {
        (_, 0) if e.form.scroll > 0 => Some(format!(" ↑ {} above ", e.form.scroll)),
        (_, 0) => None,
        (_, b) => Some(format!(" ↓ {b} more below, then ▶ Start (PgDn, End) ")),
    };
    if let Some(hint) = hint {
        block = block.title_bottom(Line::from(Span::styled(hint, theme.warning)).right_aligned());
    }
    frame.render_widget(Paragraph::new(lines).block(block), form_area);

    let info = info_lines(e, ctx.lab.gym(), &ctx.lab.data_dir, theme);
    let block = if wide {
        Block::default()
            .borders(Borders::ALL)
            .border_style(theme.rule)
            .title(Span::styled(" About ", theme.h2))
    } else {
        Block::default()
            .borders(Borders::TOP)
            .border_style(theme.rule)
    };
    let inner = block.inner(info_area);
    // Wrapped here, as `layout` counted them; what does not fit says so in its last row.
    let mut info = widgets::wrap_lines(&info, inner.width as usize);
    let rows = inner.height as usize;
    if info.len() > rows && rows > 0 {
        let hidden = info.len() - (rows - 1);
        info.truncate(rows - 1);
        info.push(Line::from(Span::styled(
            format!("… {hidden} more lines: each field marked ✗ shows its own problem"),
            theme.dim,
        )));
    }
    frame.render_widget(Paragraph::new(info).block(block), info_area);
}

/// The information box of the New tab: what the focused field means, the command the form
/// stands for (or that it cannot be written yet), and whether it would run: the plan, or
/// every problem under "Errors:".
pub(super) fn info_lines(
    e: &Experiments,
    gym: GymStatus,
    data_dir: &Path,
    theme: &Theme,
) -> Vec<Line<'static>> {
    let mut info: Vec<Line<'static>> = Vec::new();
    if let Some(f) = e.form.fields.get(e.form.focus) {
        let mut about = vec![
            Span::styled(format!("{}: ", f.label), theme.strong),
            Span::styled(f.help.clone(), theme.text),
        ];
        if !f.default.is_empty() {
            about.push(Span::styled(format!(" (default {})", f.default), theme.dim));
        }
        info.push(Line::from(about));
        if f.key == "env" {
            let note = match gym {
                GymStatus::Unknown => "Looking for Gymnasium…".to_string(),
                GymStatus::Available(_) => "Gymnasium works: its ids are in the list too.".into(),
                GymStatus::Unavailable(why) => {
                    format!("Native environments only: {}", first_line(&why))
                }
            };
            info.push(Line::from(Span::styled(note, theme.dim)));
        }
    } else {
        info.push(Line::from(Span::styled(
            "Enter or r launches the runs; they go on while you read.",
            theme.text,
        )));
    }
    if let Some(env) = &e.planning {
        info.push(Line::from(Span::styled(
            format!("Making {env} in Gymnasium to check it before the launch…"),
            theme.tryit,
        )));
    }
    let command = match e.form.command_line(data_dir) {
        Ok(c) => Span::styled(c, theme.code),
        Err(_) => Span::styled(
            "cannot be written until the fields marked ✗ are fixed",
            theme.wrong,
        ),
    };
    info.push(Line::from(vec![
        Span::styled("Command: ", theme.strong),
        command,
    ]));
    match &e.check {
        Ok(msg) => info.push(Line::from(Span::styled(format!("✓ {msg}"), theme.correct))),
        Err(problems) if !problems.is_empty() => {
            info.push(Line::from(Span::styled("Errors:", theme.wrong)));
            for p in problems {
                info.extend(problem_lines(p, &e.form, theme));
            }
        }
        Err(_) => {}
    }
    info
}

/// `✗ Epochs: --epochs 0: not a valid value (a whole number >= 1 expected)`; the lines
/// after a message's first (the native environments, say) follow indented.
fn problem_lines(p: &Problem, form: &Form, theme: &Theme) -> Vec<Line<'static>> {
    let label = p
        .key
        .as_deref()
        .and_then(|k| form.fields.iter().find(|f| f.key == k))
        .map(|f| format!("{}: ", f.label));
    let mut spans = vec![Span::styled("✗ ", theme.wrong)];
    if let Some(label) = label {
        spans.push(Span::styled(label, theme.strong));
    }
    spans.push(Span::styled(first_line(&p.message).to_string(), theme.text));
    let mut lines = vec![Line::from(spans)];
    for more in p.message.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        lines.push(Line::from(Span::styled(
            format!("  {}", more.trim()),
            theme.text,
        )));
    }
    lines
}

pub(super) fn new_key(e: &mut Experiments, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    let n = e.form.fields.len();
    let on_start = e.form.focus >= n;
    match key.code {
        KeyCode::Down | KeyCode::Char('j') => e.form.focus = (e.form.focus + 1).min(n),
        KeyCode::Up | KeyCode::Char('k') => e.form.focus = e.form.focus.saturating_sub(1),
        KeyCode::PageDown => e.form.focus = (e.form.focus + e.form_height.max(1)).min(n),
        KeyCode::PageUp => e.form.focus = e.form.focus.saturating_sub(e.form_height.max(1)),
        KeyCode::Home | KeyCode::Char('g') => e.form.focus = 0,
        KeyCode::End | KeyCode::Char('G') => e.form.focus = n,
        KeyCode::Left | KeyCode::Right | KeyCode::Char('h') | KeyCode::Char('l') if !on_start => {
            let forward = matches!(key.code, KeyCode::Right | KeyCode::Char('l'));
            let envs = e.envs.clone();
            let f = &mut e.form.fields[e.form.focus];
            if f.key == "algo" {
                f.cycle(forward);
                let algo = f.value.clone();
                e.form.set_algo(&algo, &envs);
            } else {
                f.cycle(forward);
            }
            e.validate(&ctx.lab.data_dir);
        }
        KeyCode::Delete if !on_start => {
            let f = &mut e.form.fields[e.form.focus];
            f.value = f.default.clone();
            e.validate(&ctx.lab.data_dir);
        }
        KeyCode::Enter if on_start => return e.launch(ctx),
        KeyCode::Enter => {
            let f = &mut e.form.fields[e.form.focus];
            if f.is_text() {
                e.form.editing = Some(f.value.clone());
            } else {
                f.cycle(true);
                if f.key == "algo" {
                    let (algo, envs) = (f.value.clone(), e.envs.clone());
                    e.form.set_algo(&algo, &envs);
                }
                e.validate(&ctx.lab.data_dir);
            }
        }
        KeyCode::Char('r') => return e.launch(ctx),
        _ => {}
    }
    Action::None
}

/// Keys while a field is typed into.
pub(super) fn edit_key(e: &mut Experiments, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
    let Some(f) = e.form.fields.get_mut(e.form.focus) else {
        e.form.editing = None;
        return Action::None;
    };
    match key.code {
        KeyCode::Esc => {
            if let Some(old) = e.form.editing.take() {
                f.value = old;
            }
            e.validate(&ctx.lab.data_dir);
        }
        KeyCode::Enter | KeyCode::Tab | KeyCode::Down | KeyCode::Up => {
            e.form.editing = None;
            match key.code {
                KeyCode::Down | KeyCode::Tab => {
                    e.form.focus = (e.form.focus + 1).min(e.form.fields.len())
                }
                KeyCode::Up => e.form.focus = e.form.focus.saturating_sub(1),
                _ => {}
            }
            e.validate(&ctx.lab.data_dir);
            if let Err(problems) = &e.check {
                if !problems.is_empty() {
                    return Action::Status(problems_summary(problems));
                }
            }
        }
        KeyCode::Backspace => {
            f.value.pop();
            e.validate(&ctx.lab.data_dir);
        }
        KeyCode::Char('u') if ctrl => {
            f.value.clear();
            e.validate(&ctx.lab.data_dir);
        }
        KeyCode::Char(c) if !ctrl => {
            f.value.push(c);
            e.validate(&ctx.lab.data_dir);
        }
        _ => {}
    }
    Action::None
}
