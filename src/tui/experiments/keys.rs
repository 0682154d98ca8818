//! Keys and the mouse on the Experiments screen: the prompts and boxes first, then the tab
//! keys, then the keys of the tab in view.

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers, MouseEvent, MouseEventKind};

use super::new_tab::{edit_key, new_key};
use super::past_tab::past_key;
use super::runs_tab::runs_key;
use super::state::{Experiments, Tab};
use crate::tui::effects::Effect;
use crate::tui::{Action, Ctx};

// ---------------------------------------------------------------------------------------------
// Events
// ---------------------------------------------------------------------------------------------

pub fn handle_key(e: &mut Experiments, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
    if let Some(p) = e.confirm.take() {
        return match key.code {
            KeyCode::Char('y') | KeyCode::Char('Y') => e.start(p, ctx.lab),
            // Keep both: the same runs in folders with the date and time in their names.
            KeyCode::Char('d') | KeyCode::Char('D') => {
                e.form.set("datestamp", "yes");
                e.validate(&ctx.lab.data_dir);
                e.launch(ctx)
            }
            KeyCode::Char('c') | KeyCode::Char('C') if p.resumable().is_some() => {
                let dir = p.resumable().map(|i| i.dir.clone()).unwrap_or_default();
                if ctx.lab.is_training_in(&dir) {
                    return Action::Status(format!("{} is running already", dir.display()));
                }
                // Its epochs so far are read with the checkpoint, on a worker thread.
                Action::Run(Effect::Resume {
                    dir,
                    rows: Vec::new(),
                })
            }
            _ => Action::Status(
                "Not launched; the old runs are kept (d keeps both, another Experiment name too)"
                    .into(),
            ),
        };
    }
    if e.problems_open {
        // Any key closes the box.
        e.problems_open = false;
        return Action::None;
    }
    if let Some(q) = e.search.as_mut() {
        match key.code {
            KeyCode::Esc => e.search = None,
            KeyCode::Enter => {
                let q = q.clone();
                e.search = None;
                return e.find(&q, ctx);
            }
            KeyCode::Backspace => {
                q.pop();
            }
            KeyCode::Char(c) if !ctrl => q.push(c),
            _ => {}
        }
        return Action::None;
    }
    if e.form.editing.is_some() {
        return edit_key(e, key, ctx);
    }
    match key.code {
        KeyCode::Tab => {
            let next = Tab::ALL[(e.tab.index() + 1) % 3];
            return e.set_tab(next, ctx);
        }
        KeyCode::BackTab => {
            let prev = Tab::ALL[(e.tab.index() + 2) % 3];
            return e.set_tab(prev, ctx);
        }
        KeyCode::Char('1') => {
            return e.set_tab(Tab::New, ctx);
        }
        KeyCode::Char('2') => {
            return e.set_tab(Tab::Runs, ctx);
        }
        KeyCode::Char('3') => {
            return e.set_tab(Tab::Past, ctx);
        }
        KeyCode::Char('/') => {
            e.search = Some(String::new());
            return Action::None;
        }
        KeyCode::Char('q') | KeyCode::Esc => return Action::Back,
        _ => {}
    }
    match e.tab {
        Tab::New => new_key(e, key, ctx),
        Tab::Runs => runs_key(e, key, ctx),
        Tab::Past => past_key(e, key, ctx),
    }
}

pub fn handle_mouse(e: &mut Experiments, m: MouseEvent, ctx: &mut Ctx<'_>) -> Action {
    let delta = match m.kind {
        MouseEventKind::ScrollDown => 1,
        MouseEventKind::ScrollUp => -1,
        _ => return Action::None,
    };
    match e.tab {
        Tab::New if e.form.editing.is_none() => {
            let n = e.form.fields.len() as isize;
            e.form.focus = (e.form.focus as isize + delta).clamp(0, n) as usize;
        }
        Tab::Runs => {
            let n = ctx.lab.experiments.len() as isize;
            e.selected = (e.selected as isize + delta).clamp(0, (n - 1).max(0)) as usize;
            e.seed_view = None;
        }
        Tab::Past => e.history.move_by(delta),
        _ => {}
    }
    Action::None
}
