//! Drawing the Experiments screen: the tab bar, the tab in view, and the prompt and boxes
//! drawn over it.

use ratatui::layout::Rect;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Clear, Paragraph};
use ratatui::Frame;

use super::new_tab::draw_new;
use super::past_tab::draw_past;
use super::runs_tab::draw_runs;
use super::state::{Experiments, Tab};
use crate::run::TakenRun;
use crate::tui::widgets;
use crate::tui::Ctx;

// ---------------------------------------------------------------------------------------------
// Drawing
// ---------------------------------------------------------------------------------------------

pub fn draw(e: &Experiments, frame: &mut Frame<'_>, area: Rect, ctx: &Ctx<'_>) {
    let theme = ctx.theme;
    let running = ctx.lab.active_runs();
    let runs_name = if running > 0 {
        format!("2 Runs ({running} going)")
    } else {
        format!("2 Runs ({})", ctx.lab.experiments.len())
    };
    let names = vec![
        "1 New experiment".to_string(),
        runs_name,
        "3 Past runs".to_string(),
    ];
    frame.render_widget(
        Paragraph::new(widgets::tab_bar(&names, e.tab.index(), theme)),
        Rect { height: 1, ..area },
    );
    let body = Rect {
        y: area.y + 1,
        height: area.height.saturating_sub(1),
        ..area
    };
    match e.tab {
        Tab::New => draw_new(e, frame, body, ctx),
        Tab::Runs => draw_runs(e, frame, body, ctx),
        Tab::Past => draw_past(e, frame, body, ctx),
    }
    if let Some(q) = &e.search {
        let line = Rect {
            y: area.bottom().saturating_sub(1),
            height: 1,
            ..area
        };
        frame.render_widget(Clear, line);
        frame.render_widget(
            Paragraph::new(Line::from(vec![
                Span::styled(" /", theme.strong),
                Span::styled(q.clone(), theme.text),
                Span::styled("█", theme.dim),
                Span::styled("  Enter find · Esc cancel", theme.dim),
            ])),
            line,
        );
    }
    if let Some(p) = &e.confirm {
        let n = p.existing.len();
        let mut lines = vec![format!(
            "{n} of these runs already exist{}:",
            if n == 1 { "s" } else { "" }
        )];
        for (d, taken) in p.existing.iter().take(4) {
            let what = match taken {
                TakenRun::Unfinished(i) => {
                    format!("stopped after {} of its {} epochs", i.epochs_done, i.epochs)
                }
                TakenRun::Finished(i) => format!("finished ({} epochs)", i.epochs),
                TakenRun::NotResumable => "no checkpoint to continue from".to_string(),
            };
            lines.push(format!("  {}", d.display()));
            lines.push(format!("    {what}"));
        }
        if n > 4 {
            lines.push(format!("  … and {} more", n - 4));
        }
        // The command line's choices: --overwrite, --datestamp, and --resume only for an
        // unfinished run.
        let mut choices = vec![
            (
                "y".to_string(),
                format!(
                    "replace {}: the old files are removed",
                    if n == 1 { "it" } else { "them" }
                ),
            ),
            (
                "d".to_string(),
                "keep both: date and time in the new folder names".to_string(),
            ),
        ];
        if let Some(i) = p.resumable() {
            choices.push((
                "c".to_string(),
                format!(
                    "continue the old run from epoch {} of {} (its own settings)",
                    i.epochs_done + 1,
                    i.epochs
                ),
            ));
        }
        choices.push(("n".to_string(), "not now (Esc)".to_string()));
        widgets::choose(frame, area, "Runs already there", &lines, &choices, theme);
    }
    if e.problems_open && e.tab == Tab::Past {
        let mut lines: Vec<String> = e
            .history
            .problems
            .iter()
            .map(|p| format!("• {p}"))
            .collect();
        lines.push(String::new());
        lines.push("Any key closes this.".to_string());
        widgets::message_box(frame, area, "Runs that could not be read", &lines, theme);
    }
}
