//! The algorithms screen: every algorithm of the registry (the six reference algorithms, the
//! two simple policy gradients of Part 3, the tabular methods and DQN of the Foundations
//! lesson), each with its lesson, its hyperparameters and a "run it" that opens the
//! Experiments form preset with its defaults.

use crossterm::event::{KeyCode, KeyEvent, MouseEvent, MouseEventKind};
use ratatui::layout::Rect;
use ratatui::style::Style;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph};
use ratatui::Frame;

use super::widgets::{self, pad};
use super::{Action, Ctx, ExpView};
use std::sync::OnceLock;

use crate::algos::registry::{self, Actions, Algorithm, Observations, Policy, Section};
use crate::lessons::{scan_lesson, Course};

pub const KEYS: &[(&str, &str)] = &[
    ("↑ ↓  j k", "move the selection"),
    ("Enter  l  →", "read the algorithm's lesson"),
    ("r", "run it: the Experiments form with its defaults"),
    (
        "Tab",
        "switch between the list and the details (↑ ↓ then scroll them)",
    ),
    (
        "PgUp PgDn  mouse wheel",
        "scroll the details (its bottom border says what is out of view) / move in the list",
    ),
    ("/", "find an algorithm by name"),
    ("q  Esc  h  ←", "back"),
];

pub const FOOTER: &[(&str, &str)] = &[
    ("↑↓", "move"),
    ("Enter", "lesson"),
    ("r", "run it"),
    ("q", "back"),
];

/// What the list says about each algorithm, read from its entry in the registry
/// ([`crate::algos::registry::ALGORITHMS`]): adding an algorithm there adds it here.
pub struct Info {
    pub algo: &'static str,
    pub name: &'static str,
    /// Its policy (or planning) and observations, and what else sets it apart.
    pub kind: String,
    pub actions: &'static str,
    /// The lesson file, and a word of the heading to open it at.
    pub lesson: &'static str,
    pub heading: Option<&'static str>,
    pub section: Section,
}

impl Info {
    fn of(a: &'static Algorithm) -> Info {
        let policy = match a.policy {
            Policy::On => "on-policy",
            Policy::Off => "off-policy",
        };
        let mut kind = match a.observations {
            Observations::Model => "planning on the model P of a finite MDP".to_string(),
            Observations::Discrete => format!("{policy}, tabular (Discrete observations)"),
            Observations::Box | Observations::BoxOrOneHot => policy.to_string(),
        };
        if let Some(t) = a.traits {
            kind.push_str(", ");
            kind.push_str(t);
        }
        Info {
            algo: a.name,
            name: a.title,
            kind,
            actions: match a.actions {
                Actions::Any => "discrete or continuous",
                Actions::Continuous => "continuous only",
                Actions::Discrete => "discrete only",
            },
            lesson: a.lesson.0,
            heading: a.lesson.1,
            section: a.section,
        }
    }
}

/// Every algorithm of the registry, by section (in the registry's order within one).
pub fn infos() -> &'static [Info] {
    static INFOS: OnceLock<Vec<Info>> = OnceLock::new();
    INFOS.get_or_init(|| {
        let mut all: Vec<Info> = registry::ALGORITHMS.iter().map(Info::of).collect();
        all.sort_by_key(|i| i.section);
        all
    })
}

/// The heading the list shows above a section's first algorithm (none above the first).
fn section_heading(s: Section) -> Option<&'static str> {
    match s {
        Section::Reference => None,
        Section::Part3 => Some("From Part 3 of the introduction:"),
        Section::Tabular => Some("Tabular, from the Foundations lesson:"),
        Section::DeepQ => Some("Deep Q-learning, from the Foundations lesson:"),
    }
}

// ---------------------------------------------------------------------------------------------
// State
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Default)]
pub struct Algorithms {
    pub selected: usize,
    /// Scroll of the details pane.
    pub detail_scroll: usize,
    /// The `/` prompt, while typing.
    pub search: Option<String>,
    /// Whether ↑ ↓ scroll the details instead of moving in the list.
    pub details_focus: bool,
    /// The largest useful `detail_scroll` (set by `layout`).
    detail_max: usize,
}

impl Algorithms {
    pub fn layout(&mut self, area: Rect, ctx: &mut Ctx<'_>) {
        self.selected = self.selected.min(infos().len() - 1);
        let (_, right) = split(area);
        let n = detail_lines(self.info(), right.width.saturating_sub(2) as usize, ctx).len();
        self.detail_max = n.saturating_sub(right.height.saturating_sub(2) as usize);
        self.detail_scroll = self.detail_scroll.min(self.detail_max);
    }

    fn info(&self) -> &'static Info {
        &infos()[self.selected.min(infos().len() - 1)]
    }

    fn move_by(&mut self, delta: isize) {
        self.selected =
            (self.selected as isize + delta).clamp(0, infos().len() as isize - 1) as usize;
        self.detail_scroll = 0;
    }
}

/// The lesson (and heading slug) of an algorithm, if the course has it.
pub fn lesson_of(info: &Info, course: &Course) -> Option<(usize, Option<String>)> {
    let index = course.lesson_by_file(info.lesson)?;
    let anchor = info.heading.and_then(|word| {
        let text = course.lessons[index].text.as_deref()?;
        scan_lesson(text)
            .headings
            .into_iter()
            .find(|h| h.text.to_lowercase().contains(word))
            .map(|h| h.slug)
    });
    Some((index, anchor))
}

// ---------------------------------------------------------------------------------------------
// Events
// ---------------------------------------------------------------------------------------------

pub fn handle_key(a: &mut Algorithms, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    if let Some(q) = a.search.as_mut() {
        match key.code {
            KeyCode::Esc => a.search = None,
            KeyCode::Enter => {
                let q = q.to_lowercase();
                a.search = None;
                return match infos()
                    .iter()
                    .position(|i| i.algo.contains(&q) || i.name.to_lowercase().contains(&q))
                {
                    Some(i) => {
                        a.selected = i;
                        Action::None
                    }
                    None => Action::Status(format!("No algorithm matches “{q}”")),
                };
            }
            KeyCode::Backspace => {
                q.pop();
            }
            KeyCode::Char(c) => q.push(c),
            _ => {}
        }
        return Action::None;
    }
    match key.code {
        KeyCode::Tab | KeyCode::BackTab => a.details_focus = !a.details_focus,
        KeyCode::Down | KeyCode::Char('j') if a.details_focus => a.detail_scroll += 1,
        KeyCode::Up | KeyCode::Char('k') if a.details_focus => {
            a.detail_scroll = a.detail_scroll.saturating_sub(1)
        }
        KeyCode::Down | KeyCode::Char('j') => a.move_by(1),
        KeyCode::Up | KeyCode::Char('k') => a.move_by(-1),
        KeyCode::Home | KeyCode::Char('g') => a.move_by(-100),
        KeyCode::End | KeyCode::Char('G') => a.move_by(100),
        KeyCode::PageDown => a.detail_scroll += 5,
        KeyCode::PageUp => a.detail_scroll = a.detail_scroll.saturating_sub(5),
        KeyCode::Char('/') => a.search = Some(String::new()),
        KeyCode::Enter | KeyCode::Char('l') | KeyCode::Right => {
            let info = a.info();
            return match lesson_of(info, ctx.course) {
                Some((index, anchor)) => Action::OpenLesson { index, anchor },
                None => Action::Status(format!("{} is not part of the course", info.lesson)),
            };
        }
        KeyCode::Char('r') => {
            let algo = a.info().algo;
            if let Err(e) = crate::run::default_config(algo) {
                return Action::Status(format!("{algo} cannot run in this build: {e}"));
            }
            return Action::OpenExperiments(ExpView::New(Some(algo.to_string())));
        }
        KeyCode::Char('q') | KeyCode::Esc | KeyCode::Char('h') | KeyCode::Left => {
            return Action::Back
        }
        _ => {}
    }
    Action::None
}

pub fn handle_mouse(a: &mut Algorithms, m: MouseEvent, _ctx: &mut Ctx<'_>) -> Action {
    match (m.kind, a.details_focus) {
        (MouseEventKind::ScrollDown, true) => a.detail_scroll += 3,
        (MouseEventKind::ScrollUp, true) => a.detail_scroll = a.detail_scroll.saturating_sub(3),
        (MouseEventKind::ScrollDown, false) => a.move_by(1),
        (MouseEventKind::ScrollUp, false) => a.move_by(-1),
        _ => {}
    }
    Action::None
}

// ---------------------------------------------------------------------------------------------
// Drawing
// ---------------------------------------------------------------------------------------------

/// The list and the details.
fn split(area: Rect) -> (Rect, Rect) {
    let left_w = if area.width >= 110 { 44 } else { 30 }.min(area.width);
    (
        Rect {
            width: left_w,
            ..area
        },
        Rect {
            x: area.x + left_w,
            width: area.width - left_w,
            ..area
        },
    )
}

pub fn draw(a: &Algorithms, frame: &mut Frame<'_>, area: Rect, ctx: &Ctx<'_>) {
    let theme = ctx.theme;
    let (left, right) = split(area);
    let left_w = left.width;
    let inner = left_w.saturating_sub(2) as usize;
    let mut lines: Vec<Line<'static>> = Vec::new();
    let w = infos().iter().map(|i| i.algo.len()).max().unwrap_or(10);
    for (i, info) in infos().iter().enumerate() {
        let text = if left_w >= 44 {
            format!(" {:<w$} {}", info.algo, info.name)
        } else {
            format!(" {:<10} {}", info.algo, info.kind)
        };
        let style = match (i == a.selected, a.details_focus) {
            (true, false) => theme.selected,
            (true, true) => theme.strong,
            _ => theme.text,
        };
        lines.push(Line::from(Span::styled(pad(&text, inner), style)));
        let next = infos().get(i + 1).map(|n| n.section);
        if let Some(heading) = next
            .filter(|&n| n != info.section)
            .and_then(section_heading)
        {
            lines.extend(indented_wrap(heading, inner, theme.dim));
        }
    }
    if let Some(q) = &a.search {
        lines.push(Line::from(""));
        lines.push(Line::from(vec![
            Span::styled("/", theme.strong),
            Span::styled(q.clone(), theme.text),
            Span::styled("█", theme.dim),
        ]));
    }
    frame.render_widget(
        Paragraph::new(lines).block(
            Block::default()
                .borders(Borders::ALL)
                .border_style(theme.rule)
                .title(Span::styled(" Algorithms ", theme.h2)),
        ),
        left,
    );

    let inner = right.width.saturating_sub(2) as usize;
    let d = detail_lines(a.info(), inner, ctx);
    let scroll = a.detail_scroll.min(a.detail_max);
    let visible = right.height.saturating_sub(2) as usize;
    let mut block = Block::default()
        .borders(Borders::ALL)
        .border_style(if a.details_focus {
            theme.h2
        } else {
            theme.rule
        })
        .title(Span::styled(" Details ", theme.h2));
    // Lines out of view are announced in the bottom border.
    if let Some(hint) = widgets::scroll_hint(scroll, visible, d.len()) {
        block = block.title_bottom(Line::from(Span::styled(hint, theme.dim)).right_aligned());
    }
    frame.render_widget(
        Paragraph::new(d).scroll((scroll as u16, 0)).block(block),
        right,
    );
}

/// `text` wrapped to `width` columns, every line indented by one space (a list heading).
fn indented_wrap(text: &str, width: usize, style: Style) -> Vec<Line<'static>> {
    let line = Line::from(Span::styled(text.to_string(), style));
    widgets::wrap_line(&line, width.saturating_sub(1))
        .into_iter()
        .map(|l| {
            let mut spans = vec![Span::raw(" ")];
            spans.extend(l.spans);
            Line::from(spans)
        })
        .collect()
}

/// The details pane of an algorithm, wrapped to `inner` columns.
fn detail_lines(info: &Info, inner: usize, ctx: &Ctx<'_>) -> Vec<Line<'static>> {
    let theme = ctx.theme;
    let mut d: Vec<Line<'static>> = vec![
        Line::from(Span::styled(
            format!("{} ({})", info.name, info.algo),
            theme.h1,
        )),
        Line::from(Span::styled(
            format!("{}; {} actions", info.kind, info.actions),
            theme.dim,
        )),
    ];
    match lesson_of(info, ctx.course) {
        Some((index, _)) => {
            let l = &ctx.course.lessons[index];
            let read = ctx.progress.lessons_read.contains(&l.entry.id);
            d.push(Line::from(vec![
                Span::styled("Lesson: ", theme.strong),
                Span::styled(l.entry.title.clone(), theme.link),
                Span::styled(if read { "  ✓ read" } else { "" }, theme.correct),
                Span::styled("  (Enter)", theme.dim),
            ]));
        }
        None => d.push(Line::from(Span::styled(
            format!("Lesson {} is not in this course", info.lesson),
            theme.warning,
        ))),
    }
    d.push(Line::from(""));
    match crate::run::default_config(info.algo) {
        Ok(defaults) => {
            d.push(Line::from(vec![
                Span::styled("Hyperparameters", theme.strong),
                Span::styled(" and their defaults (r: run it with these)", theme.dim),
            ]));
            let flat = crate::run::flatten(&defaults);
            let entry = crate::algos::registry::get(info.algo);
            let help = |k: &str| entry.map_or("", |a| a.help(k));
            let key_w = flat.iter().map(|(k, _)| k.len()).max().unwrap_or(10);
            // Meanings beside the values when there is room, else below them.
            let beside = inner >= key_w + 11 + 50;
            for (k, v) in flat {
                let shown = super::form::show_value(&v);
                let meaning = help(&k).to_string();
                if beside {
                    d.push(Line::from(vec![
                        Span::styled(format!("{k:<key_w$} "), theme.code),
                        Span::styled(format!("{shown:<10} "), theme.text),
                        Span::styled(meaning, theme.dim),
                    ]));
                } else {
                    d.push(Line::from(vec![
                        Span::styled(format!("{k:<key_w$} "), theme.code),
                        Span::styled(shown, theme.text),
                    ]));
                    // Wrapped here so the continuation lines stay indented.
                    let wrapped = widgets::wrap_line(
                        &Line::from(Span::styled(meaning, theme.dim)),
                        inner.saturating_sub(2),
                    );
                    for l in wrapped.into_iter().filter(|l| l.width() > 0) {
                        let mut spans = vec![Span::raw("  ")];
                        spans.extend(l.spans);
                        d.push(Line::from(spans));
                    }
                }
            }
        }
        Err(e) => d.push(Line::from(Span::styled(
            format!("Not available in this build yet: {e}"),
            theme.warning,
        ))),
    }
    widgets::wrap_lines(&d, inner)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lessons::LessonSource;

    #[test]
    fn the_list_is_the_registry_by_section_and_every_entry_opens_its_lesson_heading() {
        let names: Vec<&str> = infos().iter().map(|i| i.algo).collect();
        let mut want: Vec<&str> = registry::ALGORITHMS.iter().map(|a| a.name).collect();
        assert_eq!(names.len(), want.len(), "{names:?}");
        let mut sorted = names.clone();
        sorted.sort_unstable();
        want.sort_unstable();
        assert_eq!(sorted, want, "every algorithm of the registry, once");
        // Sections follow each other in order; DQN has its own, after the tabular methods.
        assert!(infos().windows(2).all(|w| w[0].section <= w[1].section));
        assert_eq!(names.last(), Some(&"dqn"));
        let course = Course::load(LessonSource::Dir(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("lessons"),
        ))
        .unwrap_or_else(|e| panic!("{e:?}"));
        for info in infos() {
            let (index, anchor) = lesson_of(info, &course)
                .unwrap_or_else(|| panic!("{}: no lesson {}", info.algo, info.lesson));
            assert!(course.lessons[index].text.is_some(), "{}", info.lesson);
            if info.heading.is_some() {
                assert!(
                    anchor.is_some(),
                    "{}: no heading {:?}",
                    info.algo,
                    info.heading
                );
            }
        }
        // The policy and spaces come from the registry's entry.
        let get = |n: &str| {
            infos()
                .iter()
                .find(|i| i.algo == n)
                .map(|i| (i.kind.as_str(), i.actions))
        };
        assert_eq!(get("sac"), Some(("off-policy", "continuous only")));
        assert_eq!(get("ppo"), Some(("on-policy", "discrete or continuous")));
        assert_eq!(
            get("sarsa"),
            Some((
                "on-policy, tabular (Discrete observations)",
                "discrete only"
            ))
        );
        assert_eq!(
            get("dqn"),
            Some(("off-policy, replay and a target network", "discrete only"))
        );
    }
}
