//! How the Experiments screen fits its area: the heights of the form, the information box
//! and the past-runs list, measured from what the New tab will draw.

use ratatui::layout::Rect;

use super::new_tab::info_lines;
use super::state::{env_choices, Experiments};
use super::{FORM_MIN_ROWS, INFO_MIN_HEIGHT, WIDE};
use crate::tui::jobs::GymStatus;
use crate::tui::widgets;
use crate::tui::Ctx;

impl Experiments {
    pub fn layout(&mut self, area: Rect, ctx: &mut Ctx<'_>) {
        // Gymnasium's ids join the environment list (or leave it) when a probe has answered.
        let gym = ctx.lab.gym();
        if gym != self.gym_used && gym != GymStatus::Unknown {
            self.envs = env_choices(&gym);
            self.form.set_envs(&self.envs);
            self.gym_used = gym;
        }
        let n = ctx.lab.experiments.len();
        self.selected = self.selected.min(n.saturating_sub(1));
        // Body rows: tab bar, form, and the information below it (narrow screens): at least
        // INFO_MIN_HEIGHT lines, at most half the body; when there are errors, as many as they
        // need (every problem in full, as the command line prints it) while the form keeps
        // FORM_MIN_ROWS rows.
        let info_h = if area.width >= WIDE {
            0
        } else {
            let body_h = area.height.saturating_sub(1);
            let lines = info_lines(self, ctx.lab.gym(), &ctx.lab.data_dir, ctx.theme);
            let wrapped = widgets::wrap_lines(&lines, area.width as usize).len() as u16;
            let errors = matches!(&self.check, Err(p) if !p.is_empty());
            let most = if errors {
                body_h.saturating_sub(2 + FORM_MIN_ROWS)
            } else {
                body_h / 2
            };
            (wrapped + 1).clamp(INFO_MIN_HEIGHT, most.max(INFO_MIN_HEIGHT))
        };
        self.info_height = info_h;
        self.form_height = area.height.saturating_sub(3 + info_h) as usize;
        let rows = self.form.fields.len() + 1;
        let focus = self.form.focus;
        if focus < self.form.scroll {
            self.form.scroll = focus;
        }
        if self.form_height > 0 && focus >= self.form.scroll + self.form_height {
            self.form.scroll = focus + 1 - self.form_height;
        }
        self.form.scroll = self
            .form
            .scroll
            .min(rows.saturating_sub(self.form_height.max(1)));
        self.past_height = area.height.saturating_sub(4) as usize;
        let cursor = self.history.cursor;
        if cursor < self.history.scroll {
            self.history.scroll = cursor;
        }
        if self.past_height > 0 && cursor >= self.history.scroll + self.past_height {
            self.history.scroll = cursor + 1 - self.past_height;
        }
    }
}
