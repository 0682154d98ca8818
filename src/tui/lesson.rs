//! The lesson reader.
//!
//! Shows one lesson rendered by [`super::markdown`], with scrolling, search, a table of contents,
//! links that can be followed and quizzes that can be answered in place. The reading position is
//! saved per lesson (as a line of the Markdown source, so it survives a change of width).

use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers, MouseEvent, MouseEventKind};
use ratatui::layout::Rect;
use ratatui::text::{Line, Span};
use ratatui::widgets::{
    Block, Borders, Clear, Paragraph, Scrollbar, ScrollbarOrientation, ScrollbarState,
};
use ratatui::Frame;

use super::markdown::{self, Focus, RenderOptions, Rendered};
use super::state::Position;
use super::{Action, Ctx};
use crate::lessons::{parse_link, Course, LinkTarget};

pub const KEYS: &[(&str, &str)] = &[
    ("↑ ↓  j k", "scroll a line"),
    ("PgUp PgDn  Space", "scroll a page"),
    ("Home End  g G", "top / bottom"),
    ("mouse wheel", "scroll"),
    (
        "Tab  Shift-Tab",
        "next link, quiz choice, worked solution or demo after the reading position / the \
         previous one before it",
    ),
    (
        "Enter",
        "follow the link, answer with the choice, show / hide the worked solution, or start \
         the demo",
    ),
    (
        "a b c d …",
        "answer the quiz marked ▶ (chosen with < > or Tab, else the first one wholly on screen); only \
         the first answer to a quiz counts",
    ),
    ("<  >", "mark the previous / next quiz for the letter keys"),
    ("/", "search (Enter to search, Esc to cancel)"),
    ("n  N", "next / previous match"),
    ("t", "table of contents"),
    ("]  [", "next / previous lesson"),
    (
        "m",
        "mark the lesson read / unread (it is marked read once every part was on screen)",
    ),
    ("q  Esc  h  ←", "back to the previous screen"),
];

pub const FOOTER: &[(&str, &str)] = &[
    ("↑↓", "scroll"),
    ("Tab", "links"),
    ("/", "search"),
    ("t", "contents"),
    ("][", "next/prev"),
    ("q", "back"),
];

/// The footer while a quiz is in view: which keys answer it and how to pick another.
pub const FOOTER_QUIZ: &[(&str, &str)] = &[
    ("↑↓", "scroll"),
    ("a-d", "answer ▶"),
    ("< >", "other quiz"),
    ("Tab", "choices"),
    ("q", "back"),
];

/// Widest text column; wider terminals get margins rather than very long lines.
const MAX_TEXT_WIDTH: usize = 100;

/// The width the lesson text is rendered at in a screen `area_width` columns wide: room for
/// the margins and the scrollbar, never more than [`MAX_TEXT_WIDTH`].
pub fn text_width(area_width: u16) -> usize {
    (area_width as usize)
        .saturating_sub(3)
        .clamp(20, MAX_TEXT_WIDTH)
}

// ---------------------------------------------------------------------------------------------
// State
// ---------------------------------------------------------------------------------------------

/// Where to scroll once the lesson has been laid out.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Restore {
    Position(Position),
    Anchor(String),
}

#[derive(Debug, Clone, Default)]
struct Search {
    query: String,
    /// Typing the query.
    editing: bool,
    /// (line, start column, end column)
    matches: Vec<(usize, usize, usize)>,
    current: Option<usize>,
}

/// Reader state.
pub struct Reader {
    /// The lesson's position in the index.
    pub index: usize,
    markdown: String,
    rendered: Rendered,
    /// Width `rendered` was made for (0: not rendered yet).
    width: usize,
    needs_render: bool,
    answers: HashMap<usize, usize>,
    /// The first answer to each quiz: the one that counts (see [`Reader::answer`]).
    first_answers: BTreeMap<usize, usize>,
    /// The reveal blocks shown open.
    revealed: BTreeSet<usize>,
    /// Which rendered lines have been on screen during this visit: the lesson is read once
    /// every one was. `seen_sources` carries it over a re-render (a new width): the source
    /// lines all of whose rendered lines were seen.
    seen: Vec<bool>,
    seen_sources: HashSet<usize>,
    /// The lesson was marked read (or unmarked) during this visit: do not mark it again.
    read_settled: bool,
    /// First rendered line in view.
    pub scroll: usize,
    /// Lines of text in view.
    height: usize,
    focus: Option<Focus>,
    /// The quiz chosen with `<` `>` for the letter keys (see [`Reader::answering_quiz`]).
    active_quiz: Option<usize>,
    search: Search,
    /// The table of contents, when open: the selected heading.
    toc: Option<usize>,
    restore: Option<Restore>,
}

impl Reader {
    /// Open lesson `index`, at heading `anchor` or else where the learner left off.
    pub fn open(index: usize, anchor: Option<String>, ctx: &mut Ctx<'_>) -> Reader {
        let lesson = &ctx.course.lessons[index];
        let id = lesson.entry.id.clone();
        let markdown = match &lesson.text {
            Some(t) => t.clone(),
            None => format!(
                "# {}\n\n> **Note**\n>\n> This lesson has not been written yet: `{}` was not found \
                 in {}.\n",
                lesson.entry.title,
                lesson.entry.file,
                ctx.course.source.describe()
            ),
        };
        let answers: HashMap<usize, usize> = ctx
            .progress
            .quiz_answers
            .get(&id)
            .map(|m| m.iter().map(|(k, v)| (*k, *v)).collect())
            .unwrap_or_default();
        let first_answers = ctx
            .progress
            .quiz_first
            .get(&id)
            .cloned()
            .unwrap_or_default();
        let read_settled = ctx.progress.lessons_read.contains(&id);
        let restore = match anchor {
            Some(a) => Some(Restore::Anchor(a)),
            None => ctx
                .progress
                .positions
                .get(&id)
                .map(|&p| Restore::Position(p)),
        };
        ctx.progress.last_lesson = Some(id);
        Reader {
            index,
            markdown,
            rendered: Rendered::default(),
            width: 0,
            needs_render: true,
            answers,
            first_answers,
            revealed: BTreeSet::new(),
            seen: Vec::new(),
            seen_sources: HashSet::new(),
            read_settled,
            scroll: 0,
            height: 1,
            focus: None,
            active_quiz: None,
            search: Search::default(),
            toc: None,
            restore,
        }
    }

    pub fn title(&self, course: &Course) -> String {
        let l = &course.lessons[self.index];
        format!(
            "Lesson {}/{} · {}",
            self.index + 1,
            course.lessons.len(),
            l.entry.title
        )
    }

    pub fn takes_text(&self) -> bool {
        self.search.editing
    }

    /// Whether an overlay (the table of contents) is taking the keys.
    pub fn has_overlay(&self) -> bool {
        self.toc.is_some()
    }

    /// The footer keys: the quiz keys while a quiz is in view.
    pub fn footer(&self) -> &'static [(&'static str, &'static str)] {
        if self.quizzes_in_view().next().is_some() {
            FOOTER_QUIZ
        } else {
            FOOTER
        }
    }

    /// The rendered lesson (for tests and other screens).
    pub fn rendered(&self) -> &Rendered {
        &self.rendered
    }

    fn max_scroll(&self) -> usize {
        self.rendered.lines.len().saturating_sub(self.height)
    }

    fn scroll_to(&mut self, line: usize) {
        self.scroll = line.min(self.max_scroll());
    }

    fn scroll_by(&mut self, delta: isize) {
        let s = self.scroll as isize + delta;
        self.scroll_to(s.max(0) as usize);
    }

    /// Scroll so `line` is in view, a third of the way down if it has to move.
    fn reveal(&mut self, line: usize) {
        if line < self.scroll || line >= self.scroll + self.height {
            self.scroll_to(line.saturating_sub(self.height / 3));
        }
    }

    /// Scroll so that lines `first..=last` are in view (their start, if they are too many).
    fn reveal_range(&mut self, first: usize, last: usize) {
        let in_view = first >= self.scroll && last < self.scroll + self.height;
        if !in_view {
            let len = last.saturating_sub(first) + 1;
            // One line of context above when there is room for it.
            let above = usize::from(len < self.height);
            self.scroll_to(first.saturating_sub(above));
        }
    }

    /// The reading position: the source line of the top line in view, and how far into it.
    fn position(&self) -> Position {
        let source_line = self
            .rendered
            .source_lines
            .get(self.scroll)
            .copied()
            .unwrap_or(1);
        let first = self.rendered.line_for_source(source_line);
        Position {
            source_line,
            offset: self.scroll.saturating_sub(first),
        }
    }

    /// The rendered line for a saved position.
    fn line_for(&self, p: Position) -> usize {
        let first = self.rendered.line_for_source(p.source_line);
        let same_block = self
            .rendered
            .source_lines
            .iter()
            .skip(first)
            .take_while(|&&s| s == p.source_line)
            .count();
        first + p.offset.min(same_block.saturating_sub(1))
    }

    /// Save the reading position in the progress.
    pub fn remember_position(&self, ctx: &mut Ctx<'_>) {
        let id = ctx.course.lessons[self.index].entry.id.clone();
        ctx.progress.positions.insert(id.clone(), self.position());
        ctx.progress.last_lesson = Some(id);
    }

    /// Re-render for the area if needed, keep the position, and apply pending jumps.
    pub fn layout(&mut self, area: Rect, ctx: &mut Ctx<'_>) {
        self.height = area.height.saturating_sub(1).max(1) as usize;
        let width = text_width(area.width);
        if width != self.width || self.needs_render {
            self.keep_seen_sources();
            let keep = (self.width != 0).then(|| self.position());
            let was_render = self.width != 0;
            self.rendered = markdown::render(
                &self.markdown,
                &RenderOptions {
                    width,
                    theme: ctx.theme,
                    answers: &self.answers,
                    first_answers: &self.first_answers,
                    revealed: &self.revealed,
                },
            );
            self.seen = self
                .rendered
                .source_lines
                .iter()
                .map(|s| self.seen_sources.contains(s))
                .collect();
            // A width change keeps the reading position; a re-render for an answer keeps the
            // exact scroll.
            if let (Some(p), true) = (keep, width != self.width && was_render) {
                self.scroll = self.line_for(p);
            }
            self.width = width;
            self.needs_render = false;
            self.update_matches();
        }
        if let Some(r) = self.restore.take() {
            match r {
                Restore::Position(p) => self.scroll = self.line_for(p),
                Restore::Anchor(a) => {
                    // An unknown anchor leaves the lesson at its top.
                    self.jump_to_anchor(&a);
                }
            }
        }
        self.scroll = self.scroll.min(self.max_scroll());
        self.note_seen(ctx);
    }

    /// Remember which parts of the lesson have been on screen; once every part has been (the
    /// learner scrolled through it, not just jumped to the end), mark the lesson read.
    fn note_seen(&mut self, ctx: &mut Ctx<'_>) {
        let end = (self.scroll + self.height).min(self.seen.len());
        if let Some(view) = self.seen.get_mut(self.scroll..end) {
            view.fill(true);
        }
        let lesson = &ctx.course.lessons[self.index];
        if !self.read_settled
            && lesson.text.is_some()
            && !self.seen.is_empty()
            && self.seen.iter().all(|&s| s)
        {
            ctx.progress.lessons_read.insert(lesson.entry.id.clone());
            self.read_settled = true;
        }
    }

    /// How much of the lesson has been on screen during this visit, in percent.
    pub fn seen_percent(&self) -> usize {
        let seen = self.seen.iter().filter(|&&s| s).count();
        (seen * 100).checked_div(self.seen.len()).unwrap_or(100)
    }

    /// Before a re-render: remember the source lines whose rendered lines were all seen.
    fn keep_seen_sources(&mut self) {
        let mut partly: HashSet<usize> = HashSet::new();
        for (&src, &seen) in self.rendered.source_lines.iter().zip(&self.seen) {
            if seen {
                self.seen_sources.insert(src);
            } else {
                partly.insert(src);
            }
        }
        self.seen_sources.retain(|s| !partly.contains(s));
    }

    fn jump_to_anchor(&mut self, slug: &str) -> bool {
        match self.rendered.headings.iter().find(|h| h.slug == slug) {
            Some(h) => {
                let line = h.line;
                self.scroll_to(line);
                true
            }
            None => false,
        }
    }

    fn update_matches(&mut self) {
        self.search.matches.clear();
        if self.search.query.is_empty() {
            self.search.current = None;
            return;
        }
        for i in 0..self.rendered.lines.len() {
            let text = self.rendered.line_text(i);
            for (s, e) in markdown::find_columns(&text, &self.search.query) {
                self.search.matches.push((i, s, e));
            }
        }
        if self
            .search
            .current
            .is_some_and(|c| c >= self.search.matches.len())
        {
            self.search.current = None;
        }
    }

    /// Go to the next (or previous) match from the current one or from the view.
    fn next_match(&mut self, forward: bool) -> Option<String> {
        let n = self.search.matches.len();
        if n == 0 {
            return Some(if self.search.query.is_empty() {
                "Press / to search".to_string()
            } else {
                format!("No match for “{}”", self.search.query)
            });
        }
        let next = match self.search.current {
            Some(c) if forward => (c + 1) % n,
            Some(c) => (c + n - 1) % n,
            None if forward => self
                .search
                .matches
                .iter()
                .position(|m| m.0 >= self.scroll)
                .unwrap_or(0),
            None => self
                .search
                .matches
                .iter()
                .rposition(|m| m.0 < self.scroll + self.height)
                .unwrap_or(n - 1),
        };
        self.search.current = Some(next);
        let line = self.search.matches[next].0;
        self.reveal(line);
        None
    }

    /// Move the focus to the next (or previous) link, choice or demo.
    fn cycle_focus(&mut self, forward: bool) {
        let items = self.rendered.focusables();
        if items.is_empty() {
            return;
        }
        let visible = |line: usize, s: &Self| line >= s.scroll && line < s.scroll + s.height;
        let current = self
            .focus
            .and_then(|f| items.iter().position(|(g, _)| *g == f))
            .filter(|&i| visible(items[i].1, self));
        let next = match (current, forward) {
            (Some(i), true) => (i + 1) % items.len(),
            (Some(i), false) => (i + items.len() - 1) % items.len(),
            // From the quiz marked for the letter keys (after `<` `>`), else forwards from the
            // reading position (the top line in view): the first item at or below it.
            (None, true) => self
                .marked_quiz_choices(&items)
                .map(|(first, _)| first)
                .or_else(|| items.iter().position(|(_, l)| *l >= self.scroll))
                .unwrap_or(0),
            // Backwards from the reading position (the top line in view): the last item
            // above it, wrapping round to the lesson's last item.
            (None, false) => self
                .marked_quiz_choices(&items)
                .map(|(_, last)| last)
                .or_else(|| items.iter().rposition(|(_, l)| *l < self.scroll))
                .unwrap_or(items.len() - 1),
        };
        let (f, _) = items[next];
        self.focus = Some(f);
        let (start, end) = self.rendered.focus_lines(f);
        if end > self.scroll + self.height || start < self.scroll {
            self.reveal(start);
        }
    }

    /// Positions in `items` of the first and last choice of the quiz chosen with `<` `>`, when
    /// one is chosen and in view.
    fn marked_quiz_choices(&self, items: &[(Focus, usize)]) -> Option<(usize, usize)> {
        let marked = self.active_quiz?;
        if self.answering_quiz() != Some(marked) {
            return None;
        }
        let is_marked = |f: &Focus| matches!(f, Focus::Choice { quiz, .. } if *quiz == marked);
        let first = items.iter().position(|(f, _)| is_marked(f))?;
        let last = items.iter().rposition(|(f, _)| is_marked(f))?;
        Some((first, last))
    }

    /// Answer quiz `quiz` with `choice`.
    fn answer(&mut self, quiz: usize, choice: usize, ctx: &mut Ctx<'_>) -> Action {
        let Some(q) = self.rendered.quizzes.iter().find(|q| q.index == quiz) else {
            return Action::None;
        };
        let Ok(parsed) = &q.quiz else {
            return Action::Status("This quiz is broken; see the lesson test".to_string());
        };
        if choice >= parsed.choices.len() {
            return Action::None;
        }
        let correct = choice == parsed.answer;
        let right_letter = (b'a' + parsed.answer as u8) as char;
        let letter = |c: usize| (b'a' + c as u8) as char;
        // The first answer is the one that counts: a wrong one shows the explanation, so a
        // later right answer is shown as right but earns nothing.
        let repeat = self.first_answers.contains_key(&quiz);
        let first = *self.first_answers.entry(quiz).or_insert(choice);
        self.answers.insert(quiz, choice);
        self.active_quiz = Some(quiz);
        let id = ctx.course.lessons[self.index].entry.id.clone();
        ctx.progress
            .quiz_answers
            .entry(id.clone())
            .or_default()
            .insert(quiz, choice);
        ctx.progress
            .quiz_first
            .entry(id)
            .or_default()
            .entry(quiz)
            .or_insert(first);
        self.needs_render = true;
        self.focus = Some(Focus::Choice { quiz, choice });
        let n = quiz + 1;
        Action::Status(match (correct, first == parsed.answer) {
            (true, true) if repeat => {
                format!("Question {n}: correct, as your first answer was (it counts once).")
            }
            (true, true) => format!("Question {n}: correct! The explanation is below the choices."),
            (true, false) => format!(
                "Question {n}: right, but it does not count: your first answer, {}), showed the \
                 explanation.",
                letter(first)
            ),
            (false, _) => format!(
                "Question {n}: not quite, the answer is {right_letter}). The explanation is \
                 below the choices."
            ),
        })
    }

    /// The quizzes at least partly in view, in reading order.
    fn quizzes_in_view(&self) -> impl Iterator<Item = &markdown::QuizPos> {
        self.rendered
            .quizzes
            .iter()
            .filter(|q| q.last_line >= self.scroll && q.first_line < self.scroll + self.height)
    }

    /// Whether a quiz shows what the letters answer: its question and all its choices are on
    /// screen (or, for a quiz taller than the screen, part of them is).
    fn quiz_readable(&self, q: &markdown::QuizPos) -> bool {
        let first = q.first_line;
        let last = q
            .choices
            .last()
            .map_or(q.last_line, |c| c.1.saturating_sub(1));
        let bottom = self.scroll + self.height;
        if last + 1 - first <= self.height {
            first >= self.scroll && last < bottom
        } else {
            first < bottom && last >= self.scroll
        }
    }

    /// The quiz the letter keys answer, marked ▶ on screen: the one with a focused choice in
    /// view, else the one chosen with `<` `>` while it can be read, else the first quiz whose
    /// question and choices are all on screen. Never a quiz scrolled (even partly) away.
    pub fn answering_quiz(&self) -> Option<usize> {
        if let Some(f @ Focus::Choice { quiz, .. }) = self.focus {
            let (start, _) = self.rendered.focus_lines(f);
            if start >= self.scroll && start < self.scroll + self.height {
                return Some(quiz);
            }
        }
        let quiz = |i: usize| self.rendered.quizzes.iter().find(|q| q.index == i);
        if let Some(a) = self.active_quiz {
            if quiz(a).is_some_and(|q| self.quiz_readable(q)) {
                return Some(a);
            }
        }
        self.quizzes_in_view()
            .find(|q| self.quiz_readable(q))
            .map(|q| q.index)
    }

    /// Whether letter `c` is a quiz key here: a quiz is at least partly on screen, so the
    /// letters answer (or say how to choose a quiz) instead of opening other screens.
    pub fn letter_is_quiz_key(&self, c: char) -> bool {
        matches!(c, 'a'..='f') && self.quizzes_in_view().next().is_some()
    }

    /// What to do about letter `c` when no quiz is marked.
    fn how_to_choose(&self) -> String {
        if self.quizzes_in_view().next().is_some() {
            "No quiz is marked ▶ for the letter keys: press > or < to mark one (or Tab to a \
             choice and press Enter)"
                .to_string()
        } else if self.rendered.quizzes.is_empty() {
            "This lesson has no quiz".to_string()
        } else {
            "No quiz on screen: press > to go to the next one, < for the previous one".to_string()
        }
    }

    /// Mark the next (or previous) quiz of the lesson for the letter keys and bring it into
    /// view; a message when there is none that way.
    fn next_quiz(&mut self, forward: bool) -> Option<String> {
        let quizzes: Vec<(usize, usize, usize)> = self
            .rendered
            .quizzes
            .iter()
            .map(|q| (q.index, q.first_line, q.last_line))
            .collect();
        if quizzes.is_empty() {
            return Some("This lesson has no quiz".to_string());
        }
        let current = self
            .answering_quiz()
            .and_then(|a| quizzes.iter().position(|(i, _, _)| *i == a));
        let next = match (current, forward) {
            (Some(c), true) => (c + 1 < quizzes.len()).then_some(c + 1),
            (Some(c), false) => c.checked_sub(1),
            // None marked: the first quiz at least partly in view, else the next one below.
            (None, true) => quizzes.iter().position(|(_, _, last)| *last >= self.scroll),
            (None, false) => quizzes.iter().rposition(|(_, l, _)| *l < self.scroll),
        };
        let Some(k) = next else {
            return Some(if forward {
                "No quiz after this one".to_string()
            } else {
                "No quiz before this one".to_string()
            });
        };
        let (index, first, last) = quizzes[k];
        self.active_quiz = Some(index);
        // The letter keys follow the marked quiz, not a choice focused in another one.
        if matches!(self.focus, Some(Focus::Choice { .. })) {
            self.focus = None;
        }
        // The whole quiz in view: the letters must answer a question that can be read.
        self.reveal_range(first, last);
        None
    }

    fn activate(&mut self, ctx: &mut Ctx<'_>) -> Action {
        let Some(focus) = self.focus else {
            return Action::Status(
                "Tab to a link, quiz choice, worked solution or demo first".to_string(),
            );
        };
        match focus {
            Focus::Choice { quiz, choice } => self.answer(quiz, choice, ctx),
            Focus::Reveal(i) => {
                if !self.revealed.remove(&i) {
                    self.revealed.insert(i);
                }
                self.needs_render = true;
                Action::None
            }
            Focus::TryIt(i) => match self.rendered.tryits.iter().find(|t| t.index == i) {
                Some(t) => match &t.tryit {
                    Ok(t) => Action::TryIt(t.clone()),
                    Err(e) => Action::Status(format!("This demo is broken: {e}")),
                },
                None => Action::None,
            },
            Focus::Link(id) => {
                let Some(target) = self
                    .rendered
                    .links
                    .iter()
                    .find(|l| l.id == id)
                    .map(|l| l.target.clone())
                else {
                    return Action::None;
                };
                self.follow(&target, ctx)
            }
        }
    }

    fn follow(&mut self, target: &str, ctx: &mut Ctx<'_>) -> Action {
        let here = ctx.course.lessons[self.index].entry.file.clone();
        match parse_link(target) {
            LinkTarget::Anchor(a) => self.anchor_action(&a),
            LinkTarget::Lesson { file, anchor } if file == here => match anchor {
                Some(a) => self.anchor_action(&a),
                None => {
                    self.scroll = 0;
                    Action::None
                }
            },
            LinkTarget::Lesson { file, anchor } => match ctx.course.lesson_by_file(&file) {
                Some(index) => {
                    self.remember_position(ctx);
                    Action::OpenLesson { index, anchor }
                }
                None => Action::Status(format!("{file} is not part of the course")),
            },
            LinkTarget::Paper(n) => Action::OpenPapers(Some(n)),
            LinkTarget::Exercise(id) => Action::Exercise(id),
            LinkTarget::External(url) => Action::Status(format!("Open in your browser: {url}")),
            LinkTarget::Unknown(t) => Action::Status(format!("Unknown link target: {t}")),
        }
    }

    fn anchor_action(&mut self, slug: &str) -> Action {
        if self.jump_to_anchor(slug) {
            Action::None
        } else {
            Action::Status(format!("No heading #{slug} in this lesson"))
        }
    }

    /// Headings shown in the table of contents (the title is left out).
    fn toc_entries(&self) -> Vec<&markdown::HeadingPos> {
        self.rendered
            .headings
            .iter()
            .filter(|h| h.level >= 2)
            .collect()
    }
}

// ---------------------------------------------------------------------------------------------
// Events
// ---------------------------------------------------------------------------------------------

pub fn handle_key(r: &mut Reader, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    if r.search.editing {
        return search_key(r, key);
    }
    if r.toc.is_some() {
        return toc_key(r, key);
    }
    let page = r.height.saturating_sub(2).max(1) as isize;
    let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
    match key.code {
        KeyCode::Char('q') | KeyCode::Esc | KeyCode::Char('h') | KeyCode::Left => {
            return Action::Back
        }
        KeyCode::Down | KeyCode::Char('j') => r.scroll_by(1),
        KeyCode::Up | KeyCode::Char('k') => r.scroll_by(-1),
        KeyCode::PageDown | KeyCode::Char(' ') => r.scroll_by(page),
        KeyCode::Char('d') if ctrl => r.scroll_by(page / 2),
        KeyCode::Char('u') if ctrl => r.scroll_by(-page / 2),
        KeyCode::PageUp => r.scroll_by(-page),
        KeyCode::Home | KeyCode::Char('g') => r.scroll_to(0),
        KeyCode::End | KeyCode::Char('G') => r.scroll_to(usize::MAX),
        KeyCode::Char(']') => {
            return if r.index + 1 < ctx.course.lessons.len() {
                Action::SwitchLesson(r.index + 1)
            } else {
                Action::Status("This is the last lesson".to_string())
            }
        }
        KeyCode::Char('[') => {
            return if r.index > 0 {
                Action::SwitchLesson(r.index - 1)
            } else {
                Action::Status("This is the first lesson".to_string())
            }
        }
        KeyCode::Char('t') => {
            // Open the contents at the section in view.
            let entries = r.toc_entries();
            let here = entries
                .iter()
                .rposition(|h| h.line <= r.scroll)
                .unwrap_or(0);
            r.toc = Some(here);
        }
        KeyCode::Char('/') => {
            r.search = Search {
                editing: true,
                ..Search::default()
            };
        }
        KeyCode::Char('n') => {
            if let Some(msg) = r.next_match(true) {
                return Action::Status(msg);
            }
        }
        KeyCode::Char('N') => {
            if let Some(msg) = r.next_match(false) {
                return Action::Status(msg);
            }
        }
        KeyCode::Tab => r.cycle_focus(true),
        KeyCode::BackTab => r.cycle_focus(false),
        KeyCode::Enter => return r.activate(ctx),
        KeyCode::Char('m') => {
            let id = ctx.course.lessons[r.index].entry.id.clone();
            // Either way the learner has decided: scrolling on does not change it back. After
            // unmarking, reading it through again marks it again.
            return if ctx.progress.lessons_read.remove(&id) {
                r.seen.fill(false);
                r.seen_sources.clear();
                r.read_settled = false;
                Action::Status(
                    "Marked as not read; it is marked read again once you scroll through it"
                        .to_string(),
                )
            } else {
                ctx.progress.lessons_read.insert(id);
                r.read_settled = true;
                Action::Status("Marked as read (m again to unmark)".to_string())
            };
        }
        KeyCode::Char(c @ 'a'..='f') if !ctrl => {
            return match r.answering_quiz() {
                Some(quiz) => r.answer(quiz, (c as u8 - b'a') as usize, ctx),
                None => Action::Status(r.how_to_choose()),
            };
        }
        KeyCode::Char(c @ ('<' | '>')) => {
            if let Some(msg) = r.next_quiz(c == '>') {
                return Action::Status(msg);
            }
        }
        _ => {}
    }
    Action::None
}

fn search_key(r: &mut Reader, key: KeyEvent) -> Action {
    match key.code {
        KeyCode::Esc => {
            r.search = Search::default();
            r.update_matches();
        }
        KeyCode::Enter => {
            r.search.editing = false;
            r.search.current = None;
            r.update_matches();
            if let Some(msg) = r.next_match(true) {
                return Action::Status(msg);
            }
            let n = r.search.matches.len();
            return Action::Status(format!("{n} matches; n and N move between them"));
        }
        KeyCode::Backspace => {
            r.search.query.pop();
        }
        KeyCode::Char(c) if !key.modifiers.contains(KeyModifiers::CONTROL) => {
            r.search.query.push(c);
        }
        _ => {}
    }
    Action::None
}

fn toc_key(r: &mut Reader, key: KeyEvent) -> Action {
    let n = r.toc_entries().len();
    let Some(sel) = r.toc else {
        return Action::None;
    };
    match key.code {
        KeyCode::Esc | KeyCode::Char('t') | KeyCode::Char('q') => r.toc = None,
        KeyCode::Down | KeyCode::Char('j') => r.toc = Some((sel + 1).min(n.saturating_sub(1))),
        KeyCode::Up | KeyCode::Char('k') => r.toc = Some(sel.saturating_sub(1)),
        KeyCode::Home | KeyCode::Char('g') => r.toc = Some(0),
        KeyCode::End | KeyCode::Char('G') => r.toc = Some(n.saturating_sub(1)),
        KeyCode::Enter => {
            if let Some(line) = r.toc_entries().get(sel).map(|h| h.line) {
                r.scroll_to(line);
            }
            r.toc = None;
        }
        _ => {}
    }
    Action::None
}

pub fn handle_mouse(r: &mut Reader, m: MouseEvent, _ctx: &mut Ctx<'_>) -> Action {
    match m.kind {
        MouseEventKind::ScrollDown => r.scroll_by(3),
        MouseEventKind::ScrollUp => r.scroll_by(-3),
        _ => {}
    }
    Action::None
}

// ---------------------------------------------------------------------------------------------
// Drawing
// ---------------------------------------------------------------------------------------------

pub fn draw(r: &Reader, frame: &mut Frame<'_>, area: Rect, ctx: &Ctx<'_>) {
    let theme = ctx.theme;
    let text_w = r.width as u16;
    let margin = area.width.saturating_sub(text_w + 1).min(4) / 2;
    let body = Rect {
        x: area.x + margin,
        width: text_w.min(area.width),
        height: area.height.saturating_sub(1),
        ..area
    };
    let focus_lines = r.focus.map(|f| (f, r.rendered.focus_lines(f)));
    let answering = r
        .answering_quiz()
        .and_then(|a| r.rendered.quizzes.iter().find(|q| q.index == a))
        .map(|q| (q.first_line, q.last_line));
    let mut lines: Vec<Line<'static>> = Vec::new();
    for i in r.scroll..(r.scroll + r.height).min(r.rendered.lines.len()) {
        let mut line = r.rendered.lines[i].clone();
        for (k, (l, s, e)) in r.search.matches.iter().enumerate() {
            if *l == i {
                let style = if Some(k) == r.search.current {
                    theme.focus
                } else {
                    theme.search_match
                };
                line = markdown::restyle_columns(&line, *s, *e, style);
            }
        }
        if let Some((f, (start, end))) = focus_lines {
            if i >= start && i < end {
                line = match f {
                    Focus::Link(id) => {
                        let mut l = line;
                        for piece in r
                            .rendered
                            .links
                            .iter()
                            .filter(|p| p.id == id && p.line == i)
                        {
                            l = markdown::restyle_columns(&l, piece.start, piece.end, theme.focus);
                        }
                        l
                    }
                    Focus::Reveal(_) => markdown::restyle_columns(&line, 0, r.width, theme.focus),
                    // Inside a box: leave the borders alone.
                    _ => {
                        markdown::restyle_columns(&line, 2, r.width.saturating_sub(2), theme.focus)
                    }
                };
            }
        }
        // The quiz the letter keys answer: its top border stands out.
        if answering.is_some_and(|(first, _)| first == i) {
            line = markdown::restyle_columns(&line, 0, r.width, theme.focus);
        }
        lines.push(line);
    }
    frame.render_widget(Paragraph::new(lines), body);
    if let Some((first, last)) = answering {
        draw_quiz_mark(frame, area, body, r.scroll, (first, last), theme);
    }

    // Scrollbar on the right edge.
    let bar = Rect {
        x: area.right().saturating_sub(1),
        width: 1,
        height: area.height.saturating_sub(1),
        ..area
    };
    let mut state = ScrollbarState::new(r.max_scroll()).position(r.scroll);
    frame.render_stateful_widget(
        Scrollbar::new(ScrollbarOrientation::VerticalRight).style(theme.dim),
        bar,
        &mut state,
    );

    // The info line: search prompt or position.
    let info_area = Rect {
        y: area.bottom().saturating_sub(1),
        height: 1,
        ..area
    };
    let total = r.rendered.lines.len().max(1);
    let percent = if r.max_scroll() == 0 {
        100
    } else {
        r.scroll * 100 / r.max_scroll()
    };
    let pos = format!("line {}/{} · {percent}% ", (r.scroll + 1).min(total), total);
    let read = ctx
        .progress
        .lessons_read
        .contains(&ctx.course.lessons[r.index].entry.id);
    let left: Vec<Span<'static>> = if r.search.editing {
        vec![
            Span::styled("/", theme.strong),
            Span::styled(r.search.query.clone(), theme.text),
            Span::styled("█", theme.dim),
            Span::styled("  Enter search · Esc cancel", theme.dim),
        ]
    } else if !r.search.query.is_empty() {
        let n = r.search.matches.len();
        let cur = r.search.current.map_or(0, |c| c + 1);
        vec![Span::styled(
            format!("“{}”: {cur}/{n} (n/N)", r.search.query),
            theme.dim,
        )]
    } else if read {
        vec![Span::styled("✓ read", theme.correct)]
    } else {
        // How far the learner has come: the lesson is marked read at 100%.
        vec![Span::styled(
            format!("seen {}%", r.seen_percent()),
            theme.dim,
        )]
    };
    let left_w: usize = left.iter().map(|s| s.content.chars().count()).sum();
    let pad = (area.width as usize).saturating_sub(left_w + pos.chars().count() + 1);
    let mut spans = vec![Span::raw(" ")];
    spans.extend(left);
    spans.push(Span::raw(" ".repeat(pad)));
    spans.push(Span::styled(pos, theme.dim));
    frame.render_widget(Paragraph::new(Line::from(spans)), info_area);

    if let Some(sel) = r.toc {
        draw_toc(r, sel, frame, area, ctx);
    }
}

/// `▶` in the margin beside the quiz the letter keys answer (lines `first..=last`), on its
/// first line in view.
fn draw_quiz_mark(
    frame: &mut Frame<'_>,
    area: Rect,
    body: Rect,
    scroll: usize,
    (first, last): (usize, usize),
    theme: &super::theme::Theme,
) {
    let row = first.max(scroll);
    if body.x <= area.x || row > last || row >= scroll + body.height as usize {
        return;
    }
    let mark = Rect {
        x: body.x - 1,
        y: body.y + (row - scroll) as u16,
        width: 1,
        height: 1,
    };
    frame.render_widget(Paragraph::new(Span::styled("▶", theme.quiz)), mark);
}

fn draw_toc(r: &Reader, sel: usize, frame: &mut Frame<'_>, area: Rect, ctx: &Ctx<'_>) {
    let theme = ctx.theme;
    let entries = r.toc_entries();
    let width = area.width.saturating_sub(8).min(70);
    let height = (entries.len() as u16 + 2)
        .min(area.height.saturating_sub(2))
        .max(3);
    let rect = Rect {
        x: area.x + (area.width - width) / 2,
        y: area.y + 1,
        width,
        height,
    };
    let visible = height.saturating_sub(2) as usize;
    let first = sel.saturating_sub(visible.saturating_sub(1));
    let inner = width.saturating_sub(2) as usize;
    let lines: Vec<Line<'static>> = entries
        .iter()
        .enumerate()
        .skip(first)
        .take(visible)
        .map(|(i, h)| {
            let indent = "  ".repeat(usize::from(h.level.saturating_sub(2)));
            let text = format!(" {indent}{} {}", h.number, h.text);
            let text: String = text.chars().take(inner).collect();
            if i == sel {
                Line::from(Span::styled(format!("{text:<inner$}"), theme.selected))
            } else {
                Line::from(Span::styled(text, theme.text))
            }
        })
        .collect();
    let block = Block::default()
        .borders(Borders::ALL)
        .border_style(theme.h2)
        .title(Span::styled(
            " Contents (Enter to jump, Esc to close) ",
            theme.h2,
        ));
    frame.render_widget(Clear, rect);
    let body = if lines.is_empty() {
        vec![Line::from(" (no sections)")]
    } else {
        lines
    };
    frame.render_widget(Paragraph::new(body).block(block), rect);
}
