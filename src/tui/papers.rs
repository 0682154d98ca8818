//! The key-papers screen: the reading list, grouped by topic, filtered by typing after `/`.

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers, MouseEvent, MouseEventKind};
use ratatui::layout::Rect;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Wrap};
use ratatui::Frame;

use super::{Action, Ctx};
use crate::lessons::{Course, Paper};

pub const KEYS: &[(&str, &str)] = &[
    (
        "/",
        "filter: type words from the title, authors, year, algorithm or topic",
    ),
    (
        "Enter  Esc",
        "while typing the filter: keep it / clear it (papers must match every word)",
    ),
    (
        "Backspace  Ctrl-U",
        "while typing: delete a letter / clear the filter",
    ),
    ("↑ ↓  j k", "move the selection"),
    ("PgUp PgDn  Home End  g G", "move a page / to the ends"),
    ("Space  Ctrl-R", "mark the selected paper read / unread"),
    ("Enter", "show the paper's link"),
    ("Esc", "clear the filter, or go back when it is empty"),
    ("q  h  ←", "back"),
];

pub const FOOTER: &[(&str, &str)] = &[
    ("/", "filter"),
    ("↑↓", "move"),
    ("Space", "read"),
    ("Enter", "link"),
    ("q", "back"),
];

/// The footer while the filter is being typed.
pub const FOOTER_TYPING: &[(&str, &str)] = &[
    ("type", "filter"),
    ("↑↓", "move"),
    ("Enter", "keep"),
    ("Esc", "clear"),
];

// ---------------------------------------------------------------------------------------------
// State
// ---------------------------------------------------------------------------------------------

/// One row of the list.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Row {
    Topic(String),
    Subtopic(String),
    Paper(u32),
}

/// Papers screen state.
#[derive(Debug, Clone, Default)]
pub struct Papers {
    pub filter: String,
    /// Typing the filter (after `/`): letters go into it.
    pub editing: bool,
    /// The selected paper's number.
    pub selected: Option<u32>,
    scroll: usize,
    height: usize,
}

/// Whether a paper matches a filter (case-insensitive). The filter is split into words at
/// spaces, and every word must appear somewhere in the paper's fields (not necessarily all in
/// the same field): "soft actor" finds "Soft Actor-Critic", "schulman 2017" Schulman's 2017
/// papers. A word that is the paper's number also matches ("14").
pub fn matches(p: &Paper, filter: &str) -> bool {
    let fields = [
        &p.title,
        &p.authors,
        &p.algorithm,
        &p.topic,
        &p.subtopic,
        &p.year,
        &p.note,
    ]
    .map(|field| field.to_lowercase());
    let number = p.number.to_string();
    filter
        .to_lowercase()
        .split_whitespace()
        .all(|word| word == number || fields.iter().any(|field| field.contains(word)))
}

/// The rows for a filter: topic and subtopic headings with their matching papers.
pub fn rows(course: &Course, filter: &str) -> Vec<Row> {
    let mut out = Vec::new();
    let mut topic = None;
    let mut subtopic = None;
    let mut papers: Vec<&Paper> = course.papers.iter().collect();
    papers.sort_by_key(|p| p.number);
    for p in papers.into_iter().filter(|p| matches(p, filter)) {
        if topic.as_ref() != Some(&p.topic) {
            out.push(Row::Topic(p.topic.clone()));
            topic = Some(p.topic.clone());
            subtopic = None;
        }
        let general = p.subtopic.is_empty() || p.subtopic == "General";
        if !general && subtopic.as_ref() != Some(&p.subtopic) {
            out.push(Row::Subtopic(p.subtopic.clone()));
            subtopic = Some(p.subtopic.clone());
        }
        out.push(Row::Paper(p.number));
    }
    out
}

impl Papers {
    /// Whether the filter is being typed (then every letter goes into it).
    pub fn takes_text(&self) -> bool {
        self.editing
    }

    pub fn footer(&self) -> &'static [(&'static str, &'static str)] {
        if self.editing {
            FOOTER_TYPING
        } else {
            FOOTER
        }
    }

    pub fn new(course: &Course, selected: Option<u32>) -> Papers {
        let selected = selected
            .filter(|n| course.paper(*n).is_some())
            .or_else(|| course.papers.iter().map(|p| p.number).min());
        Papers {
            selected,
            ..Papers::default()
        }
    }

    /// Paper numbers in list order for the current filter.
    pub fn visible(&self, course: &Course) -> Vec<u32> {
        rows(course, &self.filter)
            .into_iter()
            .filter_map(|r| match r {
                Row::Paper(n) => Some(n),
                _ => None,
            })
            .collect()
    }

    fn move_by(&mut self, delta: isize, course: &Course) {
        let vis = self.visible(course);
        if vis.is_empty() {
            self.selected = None;
            return;
        }
        let pos = self
            .selected
            .and_then(|s| vis.iter().position(|&n| n == s))
            .unwrap_or(0) as isize;
        let new = (pos + delta).clamp(0, vis.len() as isize - 1) as usize;
        self.selected = Some(vis[new]);
    }

    /// Mark the selected paper read, or unread when it was read.
    fn toggle_read(&self, ctx: &mut Ctx<'_>) {
        if let Some(n) = self.selected {
            if !ctx.progress.papers_read.remove(&n) {
                ctx.progress.papers_read.insert(n);
            }
        }
    }

    /// Keep the selection on a visible paper after the filter changed.
    fn refilter(&mut self, course: &Course) {
        let vis = self.visible(course);
        if !self.selected.is_some_and(|s| vis.contains(&s)) {
            self.selected = vis.first().copied();
        }
        self.scroll = 0;
    }

    pub fn layout(&mut self, area: Rect, ctx: &mut Ctx<'_>) {
        let (list, _) = split(area);
        self.height = list.height.saturating_sub(3) as usize;
        let rows = rows(ctx.course, &self.filter);
        if let Some(i) = rows
            .iter()
            .position(|r| self.selected.is_some_and(|s| *r == Row::Paper(s)))
        {
            // Keep the selection in view, with its headings when there is room.
            let top = i.saturating_sub(2);
            if top < self.scroll {
                self.scroll = top;
            }
            if self.height > 0 && i >= self.scroll + self.height {
                self.scroll = i + 1 - self.height;
            }
        }
        self.scroll = self.scroll.min(rows.len().saturating_sub(1));
    }
}

/// The list area and the details area.
fn split(area: Rect) -> (Rect, Rect) {
    if area.width >= 110 {
        let lw = area.width * 3 / 5;
        (
            Rect { width: lw, ..area },
            Rect {
                x: area.x + lw,
                width: area.width - lw,
                ..area
            },
        )
    } else {
        let dh = 9.min(area.height / 2);
        (
            Rect {
                height: area.height - dh,
                ..area
            },
            Rect {
                y: area.y + area.height - dh,
                height: dh,
                ..area
            },
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Events
// ---------------------------------------------------------------------------------------------

pub fn handle_key(p: &mut Papers, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    let page = p.height.max(1) as isize;
    let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
    // Keys that work whether or not the filter is being typed.
    match key.code {
        KeyCode::Down => p.move_by(1, ctx.course),
        KeyCode::Up => p.move_by(-1, ctx.course),
        KeyCode::PageDown => p.move_by(page, ctx.course),
        KeyCode::PageUp => p.move_by(-page, ctx.course),
        KeyCode::Home => p.move_by(-10_000, ctx.course),
        KeyCode::End => p.move_by(10_000, ctx.course),
        KeyCode::Char('r') if ctrl => p.toggle_read(ctx),
        KeyCode::Char('u') if ctrl => {
            p.filter.clear();
            p.refilter(ctx.course);
        }
        _ if p.editing => return filter_key(p, key, ctx),
        KeyCode::Esc => {
            if p.filter.is_empty() {
                return Action::Back;
            }
            p.filter.clear();
            p.refilter(ctx.course);
        }
        KeyCode::Char('q') | KeyCode::Char('h') | KeyCode::Left => return Action::Back,
        KeyCode::Char('/') => p.editing = true,
        KeyCode::Char('j') => p.move_by(1, ctx.course),
        KeyCode::Char('k') => p.move_by(-1, ctx.course),
        KeyCode::Char('g') => p.move_by(-10_000, ctx.course),
        KeyCode::Char('G') => p.move_by(10_000, ctx.course),
        KeyCode::Char(' ') => p.toggle_read(ctx),
        KeyCode::Enter => {
            if let Some(paper) = p.selected.and_then(|n| ctx.course.paper(n)) {
                return Action::Status(format!("Open in your browser: {}", paper.url));
            }
        }
        KeyCode::Backspace => {
            p.filter.pop();
            p.refilter(ctx.course);
        }
        KeyCode::Char(c) if !ctrl && c.is_alphanumeric() => {
            return Action::Status("Press / to filter the papers, then type".to_string());
        }
        _ => {}
    }
    Action::None
}

/// A key while the filter is being typed.
fn filter_key(p: &mut Papers, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
    match key.code {
        KeyCode::Enter => p.editing = false,
        KeyCode::Esc => {
            p.editing = false;
            p.filter.clear();
            p.refilter(ctx.course);
        }
        KeyCode::Backspace => {
            p.filter.pop();
            p.refilter(ctx.course);
        }
        KeyCode::Char(c) if !ctrl && !c.is_control() => {
            p.filter.push(c);
            p.refilter(ctx.course);
        }
        _ => {}
    }
    Action::None
}

pub fn handle_mouse(p: &mut Papers, m: MouseEvent, ctx: &mut Ctx<'_>) -> Action {
    match m.kind {
        MouseEventKind::ScrollDown => p.move_by(1, ctx.course),
        MouseEventKind::ScrollUp => p.move_by(-1, ctx.course),
        _ => {}
    }
    Action::None
}

// ---------------------------------------------------------------------------------------------
// Drawing
// ---------------------------------------------------------------------------------------------

use crate::text::truncate;

pub fn draw(p: &Papers, frame: &mut Frame<'_>, area: Rect, ctx: &Ctx<'_>) {
    let theme = ctx.theme;
    let course = ctx.course;
    let (list_area, detail_area) = split(area);
    let inner_w = list_area.width.saturating_sub(2) as usize;
    let rows = rows(course, &p.filter);
    let shown = rows.iter().filter(|r| matches!(r, Row::Paper(_))).count();

    let filter = if p.editing {
        vec![
            Span::styled(p.filter.clone(), theme.text),
            Span::styled("█", theme.dim),
        ]
    } else if p.filter.is_empty() {
        vec![Span::styled("press / to type one", theme.dim)]
    } else {
        vec![Span::styled(p.filter.clone(), theme.text)]
    };
    let mut first = vec![Span::styled("Filter: ", theme.strong)];
    first.extend(filter);
    first.push(Span::styled(
        format!("  {shown} of {} papers", course.papers.len()),
        theme.dim,
    ));
    let mut lines = vec![Line::from(first)];
    if rows.is_empty() {
        lines.push(Line::from(Span::styled(
            "No paper matches; Backspace or Esc to change the filter.",
            theme.dim,
        )));
    }
    for row in rows.iter().skip(p.scroll).take(p.height) {
        let line = match row {
            Row::Topic(t) => Line::from(Span::styled(truncate(t, inner_w), theme.h2)),
            Row::Subtopic(s) => {
                Line::from(Span::styled(truncate(&format!("  {s}"), inner_w), theme.h3))
            }
            Row::Paper(n) => {
                let Some(paper) = course.paper(*n) else {
                    continue;
                };
                let read = ctx.progress.papers_read.contains(n);
                let mark = if read { "✓" } else { " " };
                let text = format!("  {mark} [{n}] {} ({})", paper.title, paper.year);
                let text = truncate(&text, inner_w);
                if p.selected == Some(*n) {
                    Line::from(Span::styled(format!("{text:<inner_w$}"), theme.selected))
                } else if read {
                    Line::from(Span::styled(text, theme.dim))
                } else {
                    Line::from(Span::styled(text, theme.text))
                }
            }
        };
        lines.push(line);
    }
    frame.render_widget(
        Paragraph::new(lines).block(
            Block::default()
                .borders(Borders::ALL)
                .border_style(theme.rule)
                .title(Span::styled(" Key papers ", theme.h2)),
        ),
        list_area,
    );

    let detail: Vec<Line<'static>> = match p.selected.and_then(|n| course.paper(n)) {
        None => vec![Line::from("No paper selected.")],
        Some(paper) => {
            let field = |name: &str, value: &str| {
                Line::from(vec![
                    Span::styled(format!("{name}: "), theme.strong),
                    Span::styled(value.to_string(), theme.text),
                ])
            };
            let mut d = vec![Line::from(Span::styled(
                format!("[{}] {}", paper.number, paper.title),
                theme.h1,
            ))];
            d.push(field(
                "Authors",
                &format!("{}, {}", paper.authors, paper.year),
            ));
            if !paper.algorithm.is_empty() {
                d.push(field("Algorithm", &paper.algorithm));
            }
            let topic = if paper.subtopic.is_empty() || paper.subtopic == "General" {
                paper.topic.clone()
            } else {
                format!("{} › {}", paper.topic, paper.subtopic)
            };
            d.push(field("Topic", &topic));
            if !paper.note.is_empty() {
                d.push(Line::from(Span::styled(paper.note.clone(), theme.emph)));
            }
            d.push(Line::from(vec![
                Span::styled("Link: ", theme.strong),
                Span::styled(paper.url.clone(), theme.link),
            ]));
            let read = ctx.progress.papers_read.contains(&paper.number);
            // Space marks read only while the filter is empty (else it types a space).
            let keys = if p.filter.is_empty() {
                "Space or Ctrl-R"
            } else {
                "Ctrl-R"
            };
            let status = if read {
                format!("✓ read ({keys} to unmark)")
            } else {
                format!("not read yet ({keys} to mark read)")
            };
            d.push(Line::from(Span::styled(status, theme.dim)));
            d
        }
    };
    frame.render_widget(
        Paragraph::new(detail).wrap(Wrap { trim: false }).block(
            Block::default()
                .borders(Borders::ALL)
                .border_style(theme.rule)
                .title(Span::styled(" Details ", theme.h2)),
        ),
        detail_area,
    );
}

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lessons::LessonSource;
    use crate::tui::jobs::Lab;
    use crate::tui::state::Progress;
    use crate::tui::theme::Theme;

    fn press(p: &mut Papers, code: KeyCode, modifiers: KeyModifiers, ctx: &mut Ctx<'_>) {
        handle_key(p, KeyEvent::new(code, modifiers), ctx);
    }

    #[test]
    fn space_in_a_filter_types_a_space_and_marks_nothing() {
        let course = Course::load(LessonSource::Embedded).unwrap_or_else(|e| panic!("{e}"));
        let sac = course
            .papers
            .iter()
            .find(|p| p.title.starts_with("Soft Actor-Critic: Off-Policy"))
            .map(|p| p.number)
            .unwrap_or_else(|| panic!("the SAC paper is in the list"));
        let mut progress = Progress::default();
        let theme = Theme::plain();
        let mut lab = Lab::default();
        let mut ctx = Ctx {
            course: &course,
            progress: &mut progress,
            theme: &theme,
            lab: &mut lab,
        };
        let mut p = Papers::new(&course, None);
        press(&mut p, KeyCode::Char('/'), KeyModifiers::NONE, &mut ctx);
        for c in "soft actor".chars() {
            press(&mut p, KeyCode::Char(c), KeyModifiers::NONE, &mut ctx);
        }
        assert_eq!(p.filter, "soft actor");
        assert!(
            p.visible(&course).contains(&sac),
            "{:?}",
            p.visible(&course)
        );
        assert!(ctx.progress.papers_read.is_empty());
        // Every paper shown matches both words.
        assert!(p.visible(&course).iter().all(|n| {
            let paper = course.paper(*n).unwrap_or_else(|| panic!("paper {n}"));
            matches(paper, "soft") && matches(paper, "actor")
        }));
        // Ctrl-R marks the selected paper read, even while typing.
        p.selected = Some(sac);
        press(&mut p, KeyCode::Char('r'), KeyModifiers::CONTROL, &mut ctx);
        assert!(ctx.progress.papers_read.contains(&sac));
        assert_eq!(p.filter, "soft actor");
        // With the filter cleared and typing done (Enter), Space toggles the mark again.
        press(&mut p, KeyCode::Char('u'), KeyModifiers::CONTROL, &mut ctx);
        assert!(p.filter.is_empty());
        press(&mut p, KeyCode::Enter, KeyModifiers::NONE, &mut ctx);
        assert!(!p.editing);
        p.selected = Some(sac);
        press(&mut p, KeyCode::Char(' '), KeyModifiers::NONE, &mut ctx);
        assert!(!ctx.progress.papers_read.contains(&sac));
        assert!(p.filter.is_empty());
    }

    #[test]
    fn every_word_of_a_filter_must_match_somewhere() {
        let paper = Paper {
            number: 14,
            topic: "1. Model-Free RL".into(),
            subtopic: "e. Entropy-Regularized RL".into(),
            title: "Soft Actor-Critic: Off-Policy Maximum Entropy Deep RL".into(),
            authors: "Haarnoja et al".into(),
            year: "2018".into(),
            algorithm: "SAC".into(),
            note: String::new(),
            url: String::new(),
        };
        assert!(matches(&paper, ""));
        assert!(matches(&paper, "soft actor"));
        assert!(matches(&paper, "SOFT   Actor "));
        // Words may come from different fields: title, authors, topic.
        assert!(matches(&paper, "haarnoja entropy-regularized soft"));
        assert!(matches(&paper, "14"));
        assert!(!matches(&paper, "soft schulman"));
        assert!(!matches(&paper, "soft actor q-prop"));
    }
}
