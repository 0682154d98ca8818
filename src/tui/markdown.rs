//! Markdown to terminal lines.
//!
//! [`render`] turns a lesson into `Vec<Line<'static>>` for a given width, plus the metadata the
//! reader needs to make the page interactive: where headings, links, quizzes and "try it" boxes
//! ended up ([`Rendered`]). The lesson dialect is CommonMark with tables and `$` maths (see
//! `lessons.rs`); quizzes and "try it" blocks are fenced code blocks holding TOML.
//!
//! How it works: pulldown-cmark gives a stream of events (start of a paragraph, some text, end of
//! a paragraph, ...). The renderer keeps
//! - a stack of *containers* (list items, block quotes, boxes), each of which adds something to
//!   the left (a bullet, a `│ ` border) and possibly the right (a box's `│`) of every line inside
//!   it, and
//! - a buffer of inline pieces (words with their styles) for the paragraph being read.
//!
//! At the end of a paragraph the buffer is word-wrapped to the width left over by the containers
//! and emitted line by line.
//!
//! Code blocks are highlighted by a small hand-written highlighter ([`highlight`]) rather than
//! `syntect`: lessons hold short snippets in four languages, and keywords, strings, comments and
//! numbers are all a learner needs, while syntect brings a regex engine and megabytes of grammar
//! dumps that make the build much slower on small machines.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use pulldown_cmark::{Alignment, CodeBlockKind, Event, Parser, Tag, TagEnd};
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line, Span};
use unicode_width::{UnicodeWidthChar, UnicodeWidthStr};

use super::theme::Theme;
use crate::lessons::{self, Quiz, Slugger, TryAction, TryIt};
use crate::math;

/// The widest a display formula may be in text `width` columns wide: two columns are kept
/// for the indent that sets it off from the text.
pub fn display_math_width(width: usize) -> usize {
    width.saturating_sub(2)
}

/// What to render for.
pub struct RenderOptions<'a> {
    /// Width in terminal columns (at least 20 is sensible).
    pub width: usize,
    pub theme: &'a Theme,
    /// Answers the learner gave, by quiz number (0-based within the lesson): the chosen choice.
    pub answers: &'a HashMap<usize, usize>,
    /// The first answer given to each quiz, which alone counts: a later right answer is shown
    /// as right but "not counted".
    pub first_answers: &'a BTreeMap<usize, usize>,
    /// The ```` ```reveal ```` blocks shown open, by number (0-based within the lesson).
    pub revealed: &'a BTreeSet<usize>,
}

/// No first answers and no open reveals, for [`RenderOptions`] in tests and previews.
pub static NO_FIRST_ANSWERS: BTreeMap<usize, usize> = BTreeMap::new();
pub static NONE_REVEALED: BTreeSet<usize> = BTreeSet::new();

/// A heading's place in the rendered text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HeadingPos {
    pub level: u8,
    /// "2.1" style number ("" for the title).
    pub number: String,
    pub text: String,
    pub slug: String,
    pub line: usize,
}

/// A piece of a link on one rendered line. A link wrapped over two lines has two pieces with the
/// same `id`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkSpan {
    pub id: usize,
    pub line: usize,
    /// Display columns `start..end` of the line.
    pub start: usize,
    pub end: usize,
    pub target: String,
}

/// A quiz's place in the rendered text.
#[derive(Debug, Clone, PartialEq)]
pub struct QuizPos {
    /// 0-based number of the quiz within the lesson.
    pub index: usize,
    pub first_line: usize,
    pub last_line: usize,
    /// The quiz, or why it could not be read.
    pub quiz: Result<Quiz, String>,
    /// Rendered lines `start..end` of each choice.
    pub choices: Vec<(usize, usize)>,
}

/// A ```` ```reveal ```` block's place in the rendered text.
#[derive(Debug, Clone, PartialEq)]
pub struct RevealPos {
    /// 0-based number of the reveal block within the lesson.
    pub index: usize,
    /// The header line(s): `▸ Title — Enter to show`.
    pub first_line: usize,
    pub header_end: usize,
    /// The last line of the block (the header's when it is closed).
    pub last_line: usize,
    pub open: bool,
    pub title: String,
}

/// A "try it" box's place in the rendered text.
#[derive(Debug, Clone, PartialEq)]
pub struct TryItPos {
    pub index: usize,
    pub first_line: usize,
    pub last_line: usize,
    pub tryit: Result<TryIt, String>,
}

/// Something the renderer could not show as intended (bad maths, a bad quiz block).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RenderIssue {
    /// 1-based line in the Markdown source.
    pub source_line: usize,
    pub message: String,
}

/// A rendered lesson.
#[derive(Debug, Clone, Default)]
pub struct Rendered {
    pub lines: Vec<Line<'static>>,
    /// For each rendered line, the 1-based source line of the block it came from; used to keep
    /// the reading position when the width changes.
    pub source_lines: Vec<usize>,
    pub headings: Vec<HeadingPos>,
    pub links: Vec<LinkSpan>,
    pub quizzes: Vec<QuizPos>,
    pub tryits: Vec<TryItPos>,
    pub reveals: Vec<RevealPos>,
    pub issues: Vec<RenderIssue>,
}

/// Something the keyboard focus can rest on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Focus {
    Link(usize),
    Choice {
        quiz: usize,
        choice: usize,
    },
    TryIt(usize),
    /// A reveal block's header (Enter opens or closes it).
    Reveal(usize),
}

impl Rendered {
    /// Plain text of a rendered line.
    pub fn line_text(&self, i: usize) -> String {
        self.lines
            .get(i)
            .map(|l| l.spans.iter().map(|s| s.content.as_ref()).collect())
            .unwrap_or_default()
    }

    /// Every focusable item with its first line, in reading order.
    pub fn focusables(&self) -> Vec<(Focus, usize)> {
        let mut out: Vec<(Focus, usize)> = Vec::new();
        let mut seen = std::collections::HashSet::new();
        for l in &self.links {
            if seen.insert(l.id) {
                out.push((Focus::Link(l.id), l.line));
            }
        }
        for q in &self.quizzes {
            for (c, (start, _)) in q.choices.iter().enumerate() {
                out.push((
                    Focus::Choice {
                        quiz: q.index,
                        choice: c,
                    },
                    *start,
                ));
            }
        }
        for t in &self.tryits {
            out.push((Focus::TryIt(t.index), t.first_line));
        }
        for r in &self.reveals {
            out.push((Focus::Reveal(r.index), r.first_line));
        }
        out.sort_by_key(|(f, line)| {
            let col = match f {
                Focus::Link(id) => self
                    .links
                    .iter()
                    .find(|l| l.id == *id)
                    .map_or(0, |l| l.start),
                _ => 0,
            };
            (*line, col)
        });
        out
    }

    /// The rendered lines a focusable item covers.
    pub fn focus_lines(&self, f: Focus) -> (usize, usize) {
        match f {
            Focus::Link(id) => {
                let lines: Vec<usize> = self
                    .links
                    .iter()
                    .filter(|l| l.id == id)
                    .map(|l| l.line)
                    .collect();
                (
                    lines.first().copied().unwrap_or(0),
                    lines.last().map_or(0, |l| l + 1),
                )
            }
            Focus::Choice { quiz, choice } => self
                .quizzes
                .iter()
                .find(|q| q.index == quiz)
                .and_then(|q| q.choices.get(choice).copied())
                .unwrap_or((0, 0)),
            Focus::TryIt(i) => self
                .tryits
                .iter()
                .find(|t| t.index == i)
                .map_or((0, 0), |t| (t.first_line, t.last_line + 1)),
            Focus::Reveal(i) => self
                .reveals
                .iter()
                .find(|r| r.index == i)
                .map_or((0, 0), |r| (r.first_line, r.header_end)),
        }
    }

    /// The first rendered line that came from source line `source_line` or later.
    pub fn line_for_source(&self, source_line: usize) -> usize {
        self.source_lines
            .iter()
            .position(|&s| s >= source_line)
            .unwrap_or(self.lines.len().saturating_sub(1))
    }
}

// ---------------------------------------------------------------------------------------------
// Inline pieces and word wrapping
// ---------------------------------------------------------------------------------------------

/// A piece of inline text.
#[derive(Debug, Clone)]
enum Frag {
    Text {
        text: String,
        style: Style,
        link: Option<usize>,
    },
    /// Text that must not be broken (inline maths).
    Atom {
        spans: Vec<Span<'static>>,
        link: Option<usize>,
    },
    /// A hard line break.
    Break,
}

/// A word (possibly of several styles), a space, or a break, ready for wrapping.
#[derive(Debug, Clone)]
enum Token {
    Word(Vec<(Span<'static>, Option<usize>)>),
    Space(Style, Option<usize>),
    Break,
}

fn tokens(frags: &[Frag]) -> Vec<Token> {
    let mut out = Vec::new();
    let mut word: Vec<(Span<'static>, Option<usize>)> = Vec::new();
    let flush = |word: &mut Vec<(Span<'static>, Option<usize>)>, out: &mut Vec<Token>| {
        if !word.is_empty() {
            out.push(Token::Word(std::mem::take(word)));
        }
    };
    for f in frags {
        match f {
            Frag::Text { text, style, link } => {
                let mut cur = String::new();
                for c in text.chars() {
                    if c.is_whitespace() {
                        if !cur.is_empty() {
                            word.push((Span::styled(std::mem::take(&mut cur), *style), *link));
                        }
                        flush(&mut word, &mut out);
                        out.push(Token::Space(*style, *link));
                    } else {
                        cur.push(c);
                    }
                }
                if !cur.is_empty() {
                    word.push((Span::styled(cur, *style), *link));
                }
            }
            Frag::Atom { spans, link } => {
                for s in spans {
                    word.push((s.clone(), *link));
                }
            }
            Frag::Break => {
                flush(&mut word, &mut out);
                out.push(Token::Break);
            }
        }
    }
    flush(&mut word, &mut out);
    out
}

/// A wrapped line: spans with their link ids, and the width.
type WrappedLine = Vec<(Span<'static>, Option<usize>)>;

fn pieces_width(pieces: &[(Span<'static>, Option<usize>)]) -> usize {
    pieces.iter().map(|(s, _)| s.content.width()).sum()
}

/// Split a span so the first part is at most `width` columns.
fn split_span(span: &Span<'static>, width: usize) -> (Span<'static>, Span<'static>) {
    let mut w = 0;
    let mut cut = span.content.len();
    for (i, c) in span.content.char_indices() {
        let cw = c.width().unwrap_or(0);
        if w + cw > width {
            cut = i;
            break;
        }
        w += cw;
    }
    let (a, b) = span.content.split_at(cut);
    (
        Span::styled(a.to_string(), span.style),
        Span::styled(b.to_string(), span.style),
    )
}

/// Split pieces at `width` columns.
fn split_pieces(pieces: WrappedLine, width: usize) -> (WrappedLine, WrappedLine) {
    let mut head = Vec::new();
    let mut tail = Vec::new();
    let mut used = 0;
    for (span, link) in pieces {
        let w = span.content.width();
        if used >= width {
            tail.push((span, link));
        } else if used + w <= width {
            used += w;
            head.push((span, link));
        } else {
            let (a, b) = split_span(&span, width - used);
            used = width;
            if !a.content.is_empty() {
                head.push((a, link));
            }
            tail.push((b, link));
        }
    }
    (head, tail)
}

/// Greedy word wrap to `width` columns. Words wider than a line are cut.
fn wrap(frags: &[Frag], width: usize) -> Vec<WrappedLine> {
    let width = width.max(1);
    let mut lines: Vec<WrappedLine> = Vec::new();
    let mut line: WrappedLine = Vec::new();
    let mut line_w = 0;
    let mut pending_space: Option<(Style, Option<usize>)> = None;
    for tok in tokens(frags) {
        match tok {
            Token::Space(style, link) => {
                if line_w > 0 {
                    pending_space = Some((style, link));
                }
            }
            Token::Break => {
                lines.push(std::mem::take(&mut line));
                line_w = 0;
                pending_space = None;
            }
            Token::Word(mut pieces) => {
                let w = pieces_width(&pieces);
                let space_w = usize::from(pending_space.is_some());
                if line_w > 0 && line_w + space_w + w > width {
                    lines.push(std::mem::take(&mut line));
                    line_w = 0;
                    pending_space = None;
                }
                if let Some((style, link)) = pending_space.take() {
                    // A space inside a link keeps the link's underline.
                    let style = if link.is_some() { style } else { Style::new() };
                    line.push((Span::styled(" ", style), link));
                    line_w += 1;
                }
                // Cut words that are longer than a whole line.
                while pieces_width(&pieces) > width.saturating_sub(line_w) {
                    if line_w > 0 {
                        lines.push(std::mem::take(&mut line));
                        line_w = 0;
                        continue;
                    }
                    let (mut head, mut tail) = split_pieces(pieces, width);
                    if head.is_empty() && !tail.is_empty() {
                        // A double-width character in a one-column space: take it anyway.
                        head.push(tail.remove(0));
                    }
                    lines.push(head);
                    pieces = tail;
                }
                line_w += pieces_width(&pieces);
                line.extend(pieces);
            }
        }
    }
    if !line.is_empty() || lines.is_empty() {
        lines.push(line);
    }
    lines
}

// ---------------------------------------------------------------------------------------------
// Containers
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone)]
struct Frame {
    title: Vec<Span<'static>>,
    style: Style,
    opened: bool,
}

#[derive(Debug, Clone)]
struct Container {
    first_left: Vec<Span<'static>>,
    rest_left: Vec<Span<'static>>,
    right: Vec<Span<'static>>,
    used_first: bool,
    has_content: bool,
    /// A box drawn around the contents, its top border emitted with the first line inside.
    frame: Option<Frame>,
    /// A block quote waiting for its first paragraph to tell whether it is a call-out.
    quote_pending: bool,
}

impl Container {
    fn left_width(&self) -> usize {
        spans_width(&self.first_left).max(spans_width(&self.rest_left))
    }
    fn right_width(&self) -> usize {
        spans_width(&self.right)
    }
}

fn spans_width(spans: &[Span<'_>]) -> usize {
    spans.iter().map(|s| s.content.width()).sum()
}

/// The call-out labels and their styles.
fn callout_style(label: &str, theme: &Theme) -> Option<Style> {
    Some(match label {
        "Note" => theme.note,
        "You should know" => theme.know,
        "Warning" => theme.warning,
        "Tip" => theme.tip,
        "Exercise" => theme.exercise,
        "Proof" => theme.proof,
        _ => return None,
    })
}

// ---------------------------------------------------------------------------------------------
// The renderer
// ---------------------------------------------------------------------------------------------

struct ListState {
    next: Option<u64>,
    depth: usize,
    tight: Option<bool>,
}

struct TableState {
    aligns: Vec<Alignment>,
    rows: Vec<Vec<Vec<Frag>>>,
    header_rows: usize,
    in_head: bool,
}

struct Renderer<'a> {
    opts: &'a RenderOptions<'a>,
    out: Rendered,
    containers: Vec<Container>,
    inline: Vec<Frag>,
    styles: Vec<Style>,
    link: Option<(usize, String)>,
    /// Link targets by link id.
    link_targets: Vec<String>,
    /// Just after a call-out label: drop the `:` or `.` that follows it.
    trim_after_label: bool,
    lists: Vec<ListState>,
    blank_pending: bool,
    source_line: usize,
    heading: Option<u8>,
    heading_numbers: [usize; 6],
    slugger: Slugger,
    code: Option<(String, String)>,
    table: Option<TableState>,
    /// Set while reading a quote's first paragraph: collecting a possible bold label.
    label_probe: Option<String>,
    quiz_count: usize,
    tryit_count: usize,
    reveal_count: usize,
    image_alt: Option<String>,
}

/// Render Markdown to lines of `opts.width` columns.
pub fn render(markdown: &str, opts: &RenderOptions<'_>) -> Rendered {
    let mut r = Renderer {
        opts,
        out: Rendered::default(),
        containers: Vec::new(),
        inline: Vec::new(),
        styles: Vec::new(),
        link: None,
        link_targets: Vec::new(),
        trim_after_label: false,
        lists: Vec::new(),
        blank_pending: false,
        source_line: 1,
        heading: None,
        heading_numbers: [0; 6],
        slugger: Slugger::default(),
        code: None,
        table: None,
        label_probe: None,
        quiz_count: 0,
        tryit_count: 0,
        reveal_count: 0,
        image_alt: None,
    };
    let index = lessons::LineIndex::new(markdown);
    for (event, range) in Parser::new_ext(markdown, lessons::markdown_options()).into_offset_iter()
    {
        let line = index.line(range.start);
        r.event(event, line);
    }
    r.flush_inline();
    r.out
}

impl<'a> Renderer<'a> {
    fn theme(&self) -> &'a Theme {
        self.opts.theme
    }

    fn style(&self) -> Style {
        let mut s = self.theme().text;
        for st in &self.styles {
            s = s.patch(*st);
        }
        if self.link.is_some() {
            s = s.patch(self.theme().link);
        }
        s
    }

    /// Columns available at container depth `depth`.
    fn avail_at(&self, depth: usize) -> usize {
        let used: usize = self.containers[..depth]
            .iter()
            .map(|c| c.left_width() + c.right_width())
            .sum();
        self.opts.width.saturating_sub(used).max(8)
    }

    fn avail(&self) -> usize {
        self.avail_at(self.containers.len())
    }

    fn push_text(&mut self, text: &str) {
        if let Some(alt) = self.image_alt.as_mut() {
            alt.push_str(text);
            return;
        }
        if let Some(probe) = self.label_probe.as_mut() {
            probe.push_str(text);
        }
        let text = if self.trim_after_label {
            let t = text.trim_start_matches([':', '.', ' ', '\n']);
            if t.is_empty() {
                return;
            }
            self.trim_after_label = false;
            t
        } else {
            text
        };
        let style = self.style();
        let link = self.link.as_ref().map(|(id, _)| *id);
        self.inline.push(Frag::Text {
            text: text.to_string(),
            style,
            link,
        });
    }

    // ----- emitting lines -----

    /// Emit a line through the first `depth` containers. `content_w` is the width of `content`.
    fn emit_at(&mut self, depth: usize, content: Vec<(Span<'static>, Option<usize>)>) {
        let line_no = self.out.lines.len();
        let mut spans: Vec<Span<'static>> = Vec::new();
        let mut col = 0;
        for c in self.containers[..depth].iter_mut() {
            let left = if c.used_first {
                c.rest_left.clone()
            } else {
                c.first_left.clone()
            };
            let w = spans_width(&left);
            let pad = c.left_width() - w;
            spans.extend(left);
            if pad > 0 {
                spans.push(Span::raw(" ".repeat(pad)));
            }
            col += w + pad;
            c.used_first = true;
            c.has_content = true;
        }
        let mut content_w = 0;
        for (span, link) in content {
            let w = span.content.width();
            if let Some(id) = link {
                let target = self.link_targets.get(id).cloned().unwrap_or_default();
                match self.out.links.last_mut() {
                    Some(last) if last.id == id && last.line == line_no && last.end == col => {
                        last.end += w;
                    }
                    _ => self.out.links.push(LinkSpan {
                        id,
                        line: line_no,
                        start: col,
                        end: col + w,
                        target,
                    }),
                }
            }
            col += w;
            content_w += w;
            spans.push(span);
        }
        let has_right = self.containers[..depth].iter().any(|c| !c.right.is_empty());
        if has_right {
            let avail = self.avail_at(depth);
            if content_w < avail {
                spans.push(Span::raw(" ".repeat(avail - content_w)));
            }
            for c in self.containers[..depth].iter().rev() {
                spans.extend(c.right.clone());
            }
        }
        // Drop trailing blank spans (no right border): keeps lines tidy for tests and search.
        if !has_right {
            while spans.last().is_some_and(|s| s.content.trim().is_empty()) && spans.len() > 1 {
                spans.pop();
            }
        }
        self.out.lines.push(Line::from(spans));
        self.out.source_lines.push(self.source_line);
    }

    /// Open (draw the top border of) any framed containers that have not been opened yet.
    fn open_frames(&mut self) {
        for depth in 0..self.containers.len() {
            let Some(frame) = self.containers[depth].frame.clone() else {
                continue;
            };
            if frame.opened {
                continue;
            }
            if let Some(f) = self.containers[depth].frame.as_mut() {
                f.opened = true;
            }
            let width = self.avail_at(depth);
            let mut top = vec![(Span::styled("╭─", frame.style), None)];
            let mut used = 2;
            if !frame.title.is_empty() {
                top.push((Span::styled(" ", frame.style), None));
                used += 1;
                for s in &frame.title {
                    used += s.content.width();
                    top.push((s.clone(), None));
                }
                top.push((Span::styled(" ", frame.style), None));
                used += 1;
            }
            let fill = width.saturating_sub(used + 1);
            top.push((Span::styled("─".repeat(fill), frame.style), None));
            top.push((Span::styled("╮", frame.style), None));
            self.emit_at(depth, top);
        }
    }

    fn emit(&mut self, content: Vec<(Span<'static>, Option<usize>)>) {
        self.open_frames();
        let depth = self.containers.len();
        self.emit_at(depth, content);
    }

    fn emit_spans(&mut self, spans: Vec<Span<'static>>) {
        self.emit(spans.into_iter().map(|s| (s, None)).collect());
    }

    /// Before a block: a blank line if the previous block asked for one.
    fn start_block(&mut self) {
        if self.blank_pending {
            let inner_has_content = self.containers.last().is_none_or(|c| c.has_content);
            if inner_has_content && !self.out.lines.is_empty() {
                // The blank line belongs to the block before it.
                let here = self.source_line;
                self.source_line = self.out.source_lines.last().copied().unwrap_or(here);
                self.emit(Vec::new());
                self.source_line = here;
            }
        }
        self.blank_pending = false;
    }

    /// Wrap and emit the inline buffer as a paragraph.
    fn flush_inline(&mut self) {
        if self.inline.is_empty() {
            return;
        }
        let frags = std::mem::take(&mut self.inline);
        let only_space = frags.iter().all(|f| match f {
            Frag::Text { text, .. } => text.trim().is_empty(),
            Frag::Break => true,
            Frag::Atom { .. } => false,
        });
        if only_space {
            return;
        }
        self.start_block();
        let width = self.avail();
        for line in wrap(&frags, width) {
            self.emit(line);
        }
    }

    // ----- events -----

    fn event(&mut self, event: Event<'_>, line: usize) {
        if self.code.is_some() {
            match event {
                Event::Text(t) => {
                    if let Some((_, body)) = self.code.as_mut() {
                        body.push_str(&t);
                    }
                }
                Event::End(TagEnd::CodeBlock) => {
                    if let Some((info, body)) = self.code.take() {
                        self.code_block(&info, &body);
                    }
                }
                _ => {}
            }
            return;
        }
        match event {
            Event::Start(tag) => {
                self.source_line = line;
                self.start(tag);
            }
            Event::End(tag) => self.end(tag),
            Event::Text(t) => self.push_text(&t),
            Event::Code(t) => {
                if let Some(probe) = self.label_probe.as_mut() {
                    probe.push_str(&t);
                }
                let style = self.style().patch(self.theme().code);
                let link = self.link.as_ref().map(|(id, _)| *id);
                self.inline.push(Frag::Text {
                    text: t.to_string(),
                    style,
                    link,
                });
            }
            Event::InlineMath(m) => {
                let link = self.link.as_ref().map(|(id, _)| *id);
                let spans = match math::inline_spans(&m, &self.theme().math) {
                    Ok(spans) => spans,
                    Err(e) => {
                        self.out.issues.push(RenderIssue {
                            source_line: line,
                            message: format!("maths `{m}`: {e}"),
                        });
                        vec![Span::styled(format!("${m}$"), self.theme().error)]
                    }
                };
                self.inline.push(Frag::Atom { spans, link });
            }
            Event::DisplayMath(m) => {
                self.flush_inline();
                self.source_line = line;
                self.display_math(&m, line);
            }
            Event::SoftBreak => self.push_text(" "),
            Event::HardBreak => self.inline.push(Frag::Break),
            Event::Rule => {
                self.flush_inline();
                self.start_block();
                let w = self.avail();
                let rule = Span::styled("─".repeat(w), self.theme().rule);
                self.emit_spans(vec![rule]);
                self.blank_pending = true;
            }
            Event::Html(h) | Event::InlineHtml(h) => {
                let dim = self.theme().dim;
                self.inline.push(Frag::Text {
                    text: h.trim_end().to_string(),
                    style: dim,
                    link: None,
                });
            }
            Event::FootnoteReference(r) => self.push_text(&format!("[{r}]")),
            Event::TaskListMarker(done) => self.push_text(if done { "[x] " } else { "[ ] " }),
        }
    }

    fn start(&mut self, tag: Tag<'_>) {
        match tag {
            Tag::Paragraph => {
                self.flush_inline();
                if let Some(list) = self.lists.last_mut() {
                    let item_fresh = self.containers.last().is_some_and(|c| !c.has_content);
                    if item_fresh && list.tight.is_none() {
                        list.tight = Some(false);
                    }
                }
                if self.containers.last().is_some_and(|c| c.quote_pending) {
                    self.label_probe = Some(String::new());
                }
            }
            Tag::Heading { level, .. } => {
                self.flush_inline();
                self.heading = Some(lessons::heading_level(level));
                let style = match level {
                    pulldown_cmark::HeadingLevel::H1 => self.theme().h1,
                    pulldown_cmark::HeadingLevel::H2 => self.theme().h2,
                    _ => self.theme().h3,
                };
                self.styles.push(style);
            }
            Tag::BlockQuote(_) => {
                self.flush_inline();
                self.start_block();
                let quote = self.theme().quote;
                self.containers.push(Container {
                    first_left: vec![Span::styled("▌ ", quote)],
                    rest_left: vec![Span::styled("▌ ", quote)],
                    right: Vec::new(),
                    used_first: false,
                    has_content: false,
                    frame: None,
                    quote_pending: true,
                });
                self.styles.push(quote);
            }
            Tag::CodeBlock(kind) => {
                self.flush_inline();
                // The whole info string: a reveal block's title follows its language.
                let info = match kind {
                    CodeBlockKind::Fenced(l) => l.trim().to_string(),
                    CodeBlockKind::Indented => String::new(),
                };
                self.code = Some((info, String::new()));
            }
            Tag::List(start) => {
                self.flush_inline();
                if self.lists.is_empty() {
                    self.start_block();
                }
                let depth = self.lists.len();
                self.lists.push(ListState {
                    next: start,
                    depth,
                    tight: None,
                });
            }
            Tag::Item => {
                self.flush_inline();
                let (marker, tight) = match self.lists.last_mut() {
                    Some(list) => {
                        let marker = match list.next.as_mut() {
                            Some(n) => {
                                let m = format!("{n}. ");
                                *n += 1;
                                m
                            }
                            None => {
                                let bullet = ["• ", "◦ ", "▪ "][list.depth % 3];
                                bullet.to_string()
                            }
                        };
                        (marker, list.tight == Some(true))
                    }
                    None => ("• ".to_string(), true),
                };
                if tight {
                    self.blank_pending = false;
                } else {
                    self.start_block();
                }
                let w = marker.width();
                let marker_style = self.theme().strong;
                self.containers.push(Container {
                    first_left: vec![Span::styled(marker, marker_style)],
                    rest_left: vec![Span::raw(" ".repeat(w))],
                    right: Vec::new(),
                    used_first: false,
                    has_content: false,
                    frame: None,
                    quote_pending: false,
                });
            }
            Tag::Table(aligns) => {
                self.flush_inline();
                self.table = Some(TableState {
                    aligns,
                    rows: Vec::new(),
                    header_rows: 0,
                    in_head: false,
                });
            }
            Tag::TableHead => {
                if let Some(t) = self.table.as_mut() {
                    t.in_head = true;
                    t.rows.push(Vec::new());
                }
                let strong = self.theme().strong;
                self.styles.push(strong);
            }
            Tag::TableRow => {
                if let Some(t) = self.table.as_mut() {
                    t.rows.push(Vec::new());
                }
            }
            Tag::TableCell => {
                self.inline.clear();
            }
            Tag::Emphasis => {
                let s = self.theme().emph;
                self.styles.push(s);
            }
            Tag::Strong => {
                // A call-out label must be the very first thing in the quote.
                if self.label_probe.is_some() && !self.inline.is_empty() {
                    self.label_probe = None;
                }
                let s = self.theme().strong;
                self.styles.push(s);
            }
            Tag::Strikethrough => self
                .styles
                .push(Style::new().add_modifier(Modifier::CROSSED_OUT)),
            Tag::Superscript | Tag::Subscript => self.styles.push(Style::new()),
            Tag::Link { dest_url, .. } => {
                let id = self.link_targets.len();
                self.link_targets.push(dest_url.to_string());
                self.link = Some((id, dest_url.to_string()));
            }
            Tag::Image { .. } => self.image_alt = Some(String::new()),
            Tag::HtmlBlock
            | Tag::FootnoteDefinition(_)
            | Tag::DefinitionList
            | Tag::DefinitionListTitle
            | Tag::DefinitionListDefinition
            | Tag::MetadataBlock(_) => {}
        }
    }

    fn end(&mut self, tag: TagEnd) {
        match tag {
            TagEnd::Paragraph => {
                self.label_probe = None;
                self.trim_after_label = false;
                if let Some(c) = self.containers.last_mut() {
                    c.quote_pending = false;
                }
                self.flush_inline();
                self.blank_pending = true;
            }
            TagEnd::Heading(_) => {
                self.styles.pop();
                let level = self.heading.take().unwrap_or(2);
                self.heading(level);
            }
            TagEnd::BlockQuote(_) => {
                self.flush_inline();
                self.styles.pop();
                self.close_container();
                self.blank_pending = true;
            }
            TagEnd::CodeBlock => {}
            TagEnd::List(_) => {
                self.flush_inline();
                self.lists.pop();
                self.blank_pending = true;
            }
            TagEnd::Item => {
                self.flush_inline();
                if let Some(list) = self.lists.last_mut() {
                    if list.tight.is_none() {
                        list.tight = Some(true);
                    }
                }
                self.close_container();
            }
            TagEnd::Table => {
                if let Some(t) = self.table.take() {
                    self.table(t);
                }
                self.blank_pending = true;
            }
            TagEnd::TableHead => {
                self.styles.pop();
                if let Some(t) = self.table.as_mut() {
                    t.in_head = false;
                    t.header_rows = t.rows.len();
                }
            }
            TagEnd::TableRow => {}
            TagEnd::TableCell => {
                let cell = std::mem::take(&mut self.inline);
                if let Some(row) = self.table.as_mut().and_then(|t| t.rows.last_mut()) {
                    row.push(cell);
                }
            }
            TagEnd::Emphasis | TagEnd::Strikethrough | TagEnd::Superscript | TagEnd::Subscript => {
                self.styles.pop();
            }
            TagEnd::Strong => {
                self.styles.pop();
                self.check_callout_label();
            }
            TagEnd::Link => self.link = None,
            TagEnd::Image => {
                if let Some(alt) = self.image_alt.take() {
                    let dim = self.theme().dim;
                    self.inline.push(Frag::Text {
                        text: format!("[image: {alt}]"),
                        style: dim,
                        link: None,
                    });
                }
            }
            _ => {}
        }
    }

    fn close_container(&mut self) {
        let Some(c) = self.containers.last() else {
            return;
        };
        if let Some(frame) = c.frame.clone() {
            if !frame.opened {
                // An empty box still gets drawn.
                self.open_frames();
            }
            let depth = self.containers.len() - 1;
            let width = self.avail_at(depth);
            let bottom = format!("╰{}╯", "─".repeat(width.saturating_sub(2)));
            self.emit_at(depth, vec![(Span::styled(bottom, frame.style), None)]);
        }
        self.containers.pop();
    }

    /// At the end of a `**bold**` run: if it opened a block quote's first paragraph and is one
    /// of the call-out labels, turn the quote into a call-out box titled by it.
    fn check_callout_label(&mut self) {
        let Some(probe) = self.label_probe.take() else {
            return;
        };
        let label = probe.trim().trim_end_matches([':', '.']).trim().to_string();
        let Some(style) = callout_style(&label, self.theme()) else {
            return;
        };
        self.inline.clear();
        let Some(c) = self.containers.last_mut() else {
            return;
        };
        c.quote_pending = false;
        c.first_left = vec![Span::styled("│ ", style)];
        c.rest_left = vec![Span::styled("│ ", style)];
        c.right = vec![Span::styled(" │", style)];
        let icon = match label.as_str() {
            "Note" => "ℹ ",
            "Warning" => "⚠ ",
            "Tip" => "★ ",
            "Exercise" => "✎ ",
            "Proof" => "∴ ",
            _ => "! ",
        };
        c.frame = Some(Frame {
            title: vec![Span::styled(
                format!("{icon}{label}"),
                style.add_modifier(Modifier::BOLD),
            )],
            style,
            opened: false,
        });
        self.trim_after_label = true;
        // Text inside a call-out is ordinary text, not the dim quote style. (The style stack ends
        // with the quote's style here: the label's `Strong` was popped just before.)
        if let Some(last) = self.styles.last_mut() {
            *last = Style::new();
        }
    }

    fn heading(&mut self, level: u8) {
        let frags = std::mem::take(&mut self.inline);
        let text: String = frags
            .iter()
            .map(|f| match f {
                Frag::Text { text, .. } => text.clone(),
                Frag::Atom { spans, .. } => spans.iter().map(|s| s.content.to_string()).collect(),
                Frag::Break => " ".to_string(),
            })
            .collect();
        // Slugs come from the source text of the heading, like lessons::scan_lesson.
        let slug = self.slugger.slug(&text);
        let idx = usize::from(level.clamp(1, 6)) - 1;
        self.heading_numbers[idx] += 1;
        for n in self.heading_numbers.iter_mut().skip(idx + 1) {
            *n = 0;
        }
        let number = if level <= 1 {
            String::new()
        } else {
            self.heading_numbers[1..=idx]
                .iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(".")
        };
        if !self.out.lines.is_empty() {
            self.blank_pending = true;
        }
        self.start_block();
        let style = match level {
            1 => self.theme().h1,
            2 => self.theme().h2,
            _ => self.theme().h3,
        };
        let line = self.out.lines.len();
        let mut title = Vec::new();
        if !number.is_empty() {
            title.push(Frag::Text {
                text: format!("{number} "),
                style,
                link: None,
            });
        }
        title.extend(frags);
        let width = self.avail();
        let wrapped = wrap(&title, width);
        let mut longest = 0;
        for l in wrapped {
            longest = longest.max(pieces_width(&l));
            self.emit(l);
        }
        if level <= 2 {
            let ch = if level == 1 { "═" } else { "─" };
            let rule = Span::styled(ch.repeat(longest.min(width)), style);
            self.emit_spans(vec![rule]);
        }
        self.out.headings.push(HeadingPos {
            level,
            number,
            text: text.trim().to_string(),
            slug,
            line,
        });
        self.blank_pending = true;
    }

    fn display_math(&mut self, src: &str, line: usize) {
        self.start_block();
        let width = self.avail();
        let theme = self.theme();
        match math::display_lines(src, display_math_width(width), &theme.math) {
            Ok(lines) => {
                let w = lines.iter().map(|l| l.width()).max().unwrap_or(0);
                let indent = if w + 4 <= width {
                    (width - w) / 2
                } else {
                    2.min(width.saturating_sub(w))
                };
                for l in lines {
                    let mut spans = vec![Span::raw(" ".repeat(indent))];
                    spans.extend(l.spans);
                    self.emit_spans(spans);
                }
            }
            Err(e) => {
                self.out.issues.push(RenderIssue {
                    source_line: line,
                    message: format!("maths: {e}"),
                });
                for l in src.trim().lines() {
                    self.emit_spans(vec![Span::styled(l.to_string(), theme.error)]);
                }
                let msg = format!("(cannot show this formula: {e})");
                self.emit_spans(vec![Span::styled(msg, theme.error)]);
            }
        }
        self.blank_pending = true;
    }

    // ----- code, quizzes and try-it boxes -----

    fn code_block(&mut self, info: &str, body: &str) {
        let (lang, rest) = lessons::split_info(info);
        match lang {
            "quiz" => return self.quiz(body),
            "tryit" => return self.tryit(body),
            "reveal" => return self.reveal(rest, body),
            _ => {}
        }
        self.start_block();
        let theme = self.theme();
        let frame = theme.code_frame;
        let width = self.avail();
        let label = if lang.is_empty() { "code" } else { lang };
        let top = format!(
            "┌─ {label} {}",
            "─".repeat(width.saturating_sub(label.width() + 4))
        );
        self.emit_spans(vec![Span::styled(top, frame)]);
        let inner = width.saturating_sub(2).max(4);
        for src_line in body.trim_end_matches('\n').lines() {
            let expanded = src_line.replace('\t', "    ");
            let spans = highlight(lang, &expanded, theme);
            // Hard-wrap long code lines; the continuation is marked with ↪.
            let mut rest: Vec<Span<'static>> = spans;
            let mut first = true;
            loop {
                let w = spans_width(&rest);
                let room = if first {
                    inner
                } else {
                    inner.saturating_sub(2)
                };
                let mut line = vec![Span::styled("│ ", frame)];
                if !first {
                    line.push(Span::styled("↪ ", frame));
                }
                if w <= room {
                    line.extend(rest);
                    self.emit_spans(line);
                    break;
                }
                let (head, tail) = split_spans(rest, room);
                line.extend(head);
                self.emit_spans(line);
                rest = tail;
                first = false;
            }
        }
        let bottom = format!("└{}", "─".repeat(width.saturating_sub(1)));
        self.emit_spans(vec![Span::styled(bottom, frame)]);
        self.blank_pending = true;
    }

    fn boxed<F: FnOnce(&mut Self)>(&mut self, title: Vec<Span<'static>>, style: Style, body: F) {
        self.start_block();
        self.containers.push(Container {
            first_left: vec![Span::styled("│ ", style)],
            rest_left: vec![Span::styled("│ ", style)],
            right: vec![Span::styled(" │", style)],
            used_first: false,
            has_content: false,
            frame: Some(Frame {
                title,
                style,
                opened: false,
            }),
            quote_pending: false,
        });
        body(self);
        self.close_container();
        self.blank_pending = true;
    }

    /// Emit Markdown inline text (`code`, *emphasis*, $maths$) wrapped, with a hanging indent.
    fn emit_rich(&mut self, first_prefix: Vec<Span<'static>>, text: &str, base: Style) {
        let mut frags = vec![];
        let prefix_w = spans_width(&first_prefix);
        frags.extend(inline_frags(
            text,
            base,
            self.theme(),
            &mut self.out.issues,
            self.source_line,
        ));
        let width = self.avail().saturating_sub(prefix_w).max(4);
        for (i, line) in wrap(&frags, width).into_iter().enumerate() {
            let mut content: Vec<(Span<'static>, Option<usize>)> = Vec::new();
            if i == 0 {
                content.extend(first_prefix.iter().cloned().map(|s| (s, None)));
            } else {
                content.push((Span::raw(" ".repeat(prefix_w)), None));
            }
            content.extend(line);
            self.emit(content);
        }
    }

    fn quiz(&mut self, body: &str) {
        let index = self.quiz_count;
        self.quiz_count += 1;
        let theme = self.theme();
        let parsed = lessons::parse_quiz(body).map_err(|e| e.message);
        if let Err(e) = &parsed {
            self.out.issues.push(RenderIssue {
                source_line: self.source_line,
                message: format!("quiz: {e}"),
            });
        }
        let title = vec![Span::styled(
            format!("? Question {}", index + 1),
            theme.quiz.add_modifier(Modifier::BOLD),
        )];
        // The blank line before the box is not part of the quiz: its first line is the top
        // of the box.
        self.start_block();
        let first_line = self.out.lines.len();
        let answer = self.opts.answers.get(&index).copied();
        let mut choices = Vec::new();
        let q = parsed.clone();
        self.boxed(title, theme.quiz, |r| match &q {
            Err(e) => {
                r.emit_rich(
                    Vec::new(),
                    &format!("This quiz cannot be shown: {e}"),
                    theme.error,
                );
            }
            Ok(quiz) => {
                r.emit_rich(Vec::new(), &quiz.q, theme.strong);
                r.emit(Vec::new());
                for (i, choice) in quiz.choices.iter().enumerate() {
                    let letter = (b'a' + (i % 26) as u8) as char;
                    let (mark, style) = match answer {
                        Some(_) if i == quiz.answer => ("✓ ", theme.correct),
                        Some(a) if a == i => ("✗ ", theme.wrong),
                        _ => ("  ", theme.text),
                    };
                    let start = r.out.lines.len();
                    let prefix = vec![Span::styled(format!("{mark}{letter}) "), style)];
                    r.emit_rich(prefix, choice, style);
                    choices.push((start, r.out.lines.len()));
                }
                r.emit(Vec::new());
                match answer {
                    None => r.emit_spans(vec![Span::styled(
                        "Tab to a choice, Enter to answer (or press its letter).",
                        theme.dim,
                    )]),
                    Some(a) => {
                        let first = r.opts.first_answers.get(&index).copied().unwrap_or(a);
                        let verdict = if a != quiz.answer {
                            Span::styled("Not quite. ", theme.wrong)
                        } else if first != quiz.answer {
                            // The explanation was shown after the first answer: this one is
                            // right but does not count.
                            Span::styled(
                                "Right, but not counted (first answer wrong). ",
                                theme.correct,
                            )
                        } else {
                            Span::styled("Correct! ", theme.correct)
                        };
                        r.emit_rich(vec![verdict], &quiz.why, theme.text);
                    }
                }
            }
        });
        let last_line = self.out.lines.len().saturating_sub(1);
        self.out.quizzes.push(QuizPos {
            index,
            first_line,
            last_line,
            quiz: parsed,
            choices,
        });
    }

    /// A worked solution behind a reveal: one header line, `▸ Title — Enter to show`, and when
    /// open the body rendered as Markdown (maths and all) behind a rule in the margin.
    fn reveal(&mut self, title: &str, body: &str) {
        let index = self.reveal_count;
        self.reveal_count += 1;
        let theme = self.theme();
        let fence_line = self.source_line;
        if let Err(e) = lessons::parse_reveal(title, body) {
            self.out.issues.push(RenderIssue {
                source_line: fence_line,
                message: format!("reveal: {e}"),
            });
        }
        let open = self.opts.revealed.contains(&index);
        let shown = if title.trim().is_empty() {
            "Worked solution"
        } else {
            title.trim()
        };
        self.start_block();
        let first_line = self.out.lines.len();
        let (mark, hint) = if open {
            ("▾ ", " — Enter to hide")
        } else {
            ("▸ ", " — Enter to show")
        };
        let style = theme.strong;
        let mut frags = vec![Frag::Text {
            text: mark.to_string(),
            style,
            link: None,
        }];
        frags.extend(inline_frags(
            shown,
            style,
            theme,
            &mut self.out.issues,
            fence_line,
        ));
        frags.push(Frag::Text {
            text: hint.to_string(),
            style: theme.dim,
            link: None,
        });
        let width = self.avail();
        for line in wrap(&frags, width) {
            self.emit(line);
        }
        let header_end = self.out.lines.len();
        if open {
            self.containers.push(Container {
                first_left: vec![Span::styled("┃ ", theme.dim)],
                rest_left: vec![Span::styled("┃ ", theme.dim)],
                right: Vec::new(),
                used_first: false,
                has_content: false,
                frame: None,
                quote_pending: false,
            });
            let inner = render(
                body,
                &RenderOptions {
                    width: self.avail(),
                    theme,
                    answers: self.opts.answers,
                    first_answers: &NO_FIRST_ANSWERS,
                    revealed: &NONE_REVEALED,
                },
            );
            // Body line 1 is the line after the fence.
            for issue in inner.issues {
                self.out.issues.push(RenderIssue {
                    source_line: fence_line + issue.source_line,
                    message: issue.message,
                });
            }
            for (line, src) in inner.lines.into_iter().zip(inner.source_lines) {
                self.source_line = fence_line + src;
                self.emit_spans(line.spans);
            }
            self.containers.pop();
            self.source_line = fence_line;
        }
        let last_line = self.out.lines.len().saturating_sub(1);
        self.out.reveals.push(RevealPos {
            index,
            first_line,
            header_end,
            last_line,
            open,
            title: shown.to_string(),
        });
        self.blank_pending = true;
    }

    fn tryit(&mut self, body: &str) {
        let index = self.tryit_count;
        self.tryit_count += 1;
        let theme = self.theme();
        let parsed = lessons::parse_tryit(body).map_err(|e| e.message);
        if let Err(e) = &parsed {
            self.out.issues.push(RenderIssue {
                source_line: self.source_line,
                message: format!("tryit: {e}"),
            });
        }
        let title_text = match &parsed {
            Ok(t) => format!("▶ Try it: {}", t.title),
            Err(_) => "▶ Try it".to_string(),
        };
        let title = vec![Span::styled(
            title_text,
            theme.tryit.add_modifier(Modifier::BOLD),
        )];
        let first_line = self.out.lines.len();
        let p = parsed.clone();
        self.boxed(title, theme.tryit, |r| match &p {
            Err(e) => r.emit_rich(
                Vec::new(),
                &format!("This demo cannot run: {e}"),
                theme.error,
            ),
            Ok(t) => {
                match &t.action {
                    TryAction::Runs(runs) => {
                        for run in runs {
                            let cmd = run.command_line();
                            r.emit_rich(
                                vec![Span::styled("$ ", theme.dim)],
                                &format!("`{cmd}`"),
                                theme.code,
                            );
                        }
                    }
                    TryAction::Exercise(id) => {
                        r.emit_rich(
                            Vec::new(),
                            &format!("Opens exercise {id} (`spinup-tutor check {id}`)."),
                            theme.text,
                        );
                    }
                }
                r.emit_spans(vec![Span::styled(
                    "Tab here and press Enter to start.",
                    theme.dim,
                )]);
            }
        });
        let last_line = self.out.lines.len().saturating_sub(1);
        self.out.tryits.push(TryItPos {
            index,
            first_line,
            last_line,
            tryit: parsed,
        });
    }

    // ----- tables -----

    fn table(&mut self, t: TableState) {
        self.flush_inline();
        self.start_block();
        let theme = self.theme();
        let ncols = t
            .rows
            .iter()
            .map(|r| r.len())
            .max()
            .unwrap_or(0)
            .max(t.aligns.len());
        if ncols == 0 {
            return;
        }
        let avail = self.avail();
        // Natural width of each column, and the longest word (the narrowest it should get).
        let mut natural = vec![1usize; ncols];
        let mut min_w = vec![1usize; ncols];
        for row in &t.rows {
            for (j, cell) in row.iter().enumerate() {
                let toks = tokens(cell);
                let mut total = 0;
                for tok in &toks {
                    match tok {
                        Token::Word(p) => {
                            let w = pieces_width(p);
                            total += w;
                            min_w[j] = min_w[j].max(w.min(20));
                        }
                        Token::Space(..) => total += 1,
                        Token::Break => {}
                    }
                }
                natural[j] = natural[j].max(total);
            }
        }
        // Borders take 3 columns per column plus 1.
        let budget = avail.saturating_sub(3 * ncols + 1).max(ncols);
        let mut widths = natural.clone();
        while widths.iter().sum::<usize>() > budget {
            // Shrink the widest column that can still shrink (or, failing that, the widest).
            let candidate = (0..ncols)
                .filter(|&j| widths[j] > min_w[j])
                .max_by_key(|&j| widths[j])
                .or_else(|| {
                    (0..ncols)
                        .filter(|&j| widths[j] > 1)
                        .max_by_key(|&j| widths[j])
                });
            match candidate {
                Some(j) => widths[j] -= 1,
                None => break,
            }
        }
        let border = theme.rule;
        let hline = |l: &str, m: &str, r: &str| {
            let mut s = String::from(l);
            for (j, w) in widths.iter().enumerate() {
                s.push_str(&"─".repeat(w + 2));
                s.push_str(if j + 1 == ncols { r } else { m });
            }
            Span::styled(s, border)
        };
        self.emit_spans(vec![hline("┌", "┬", "┐")]);
        for (i, row) in t.rows.iter().enumerate() {
            if i > 0 && i == t.header_rows {
                self.emit_spans(vec![hline("├", "┼", "┤")]);
            }
            let wrapped: Vec<Vec<WrappedLine>> = (0..ncols)
                .map(|j| match row.get(j) {
                    Some(cell) => wrap(cell, widths[j]),
                    None => vec![Vec::new()],
                })
                .collect();
            let height = wrapped.iter().map(|c| c.len()).max().unwrap_or(1);
            for k in 0..height {
                let mut content: Vec<(Span<'static>, Option<usize>)> =
                    vec![(Span::styled("│", border), None)];
                for j in 0..ncols {
                    let piece = wrapped[j].get(k).cloned().unwrap_or_default();
                    let w = pieces_width(&piece);
                    let pad = widths[j].saturating_sub(w);
                    let (l, r) = match t.aligns.get(j) {
                        Some(Alignment::Right) => (pad, 0),
                        Some(Alignment::Center) => (pad / 2, pad - pad / 2),
                        _ => (0, pad),
                    };
                    content.push((Span::raw(" ".repeat(l + 1)), None));
                    content.extend(piece);
                    content.push((Span::raw(" ".repeat(r + 1)), None));
                    content.push((Span::styled("│", border), None));
                }
                self.emit(content);
            }
        }
        self.emit_spans(vec![hline("└", "┴", "┘")]);
    }
}

/// Split styled spans at `width` columns.
fn split_spans(
    spans: Vec<Span<'static>>,
    width: usize,
) -> (Vec<Span<'static>>, Vec<Span<'static>>) {
    let mut head = Vec::new();
    let mut tail = Vec::new();
    let mut used = 0;
    for s in spans {
        let w = s.content.width();
        if used >= width {
            tail.push(s);
        } else if used + w <= width {
            used += w;
            head.push(s);
        } else {
            let (a, b) = split_span(&s, width - used);
            used = width;
            head.push(a);
            tail.push(b);
        }
    }
    (head, tail)
}

/// Inline Markdown (from a quiz's TOML strings) as pieces: `code`, *emphasis*, **strong**, $maths$.
fn inline_frags(
    text: &str,
    base: Style,
    theme: &Theme,
    issues: &mut Vec<RenderIssue>,
    source_line: usize,
) -> Vec<Frag> {
    let mut out = Vec::new();
    let mut styles: Vec<Style> = vec![base];
    let cur = |styles: &Vec<Style>| styles.iter().fold(Style::new(), |a, s| a.patch(*s));
    for event in Parser::new_ext(text, lessons::markdown_options()) {
        match event {
            Event::Text(t) => out.push(Frag::Text {
                text: t.to_string(),
                style: cur(&styles),
                link: None,
            }),
            Event::Code(t) => out.push(Frag::Text {
                text: t.to_string(),
                style: cur(&styles).patch(theme.code),
                link: None,
            }),
            Event::InlineMath(m) | Event::DisplayMath(m) => {
                let spans = match math::inline_spans(&m, &theme.math) {
                    Ok(s) => s,
                    Err(e) => {
                        issues.push(RenderIssue {
                            source_line,
                            message: format!("maths `{m}`: {e}"),
                        });
                        vec![Span::styled(format!("${m}$"), theme.error)]
                    }
                };
                out.push(Frag::Atom { spans, link: None });
            }
            Event::Start(Tag::Emphasis) => styles.push(theme.emph),
            Event::Start(Tag::Strong) => styles.push(theme.strong),
            Event::End(TagEnd::Emphasis) | Event::End(TagEnd::Strong) if styles.len() > 1 => {
                styles.pop();
            }
            Event::SoftBreak | Event::HardBreak => out.push(Frag::Text {
                text: " ".into(),
                style: base,
                link: None,
            }),
            Event::End(TagEnd::Paragraph) => out.push(Frag::Text {
                text: " ".into(),
                style: base,
                link: None,
            }),
            _ => {}
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Syntax highlighting
// ---------------------------------------------------------------------------------------------

const RUST_KEYWORDS: &[&str] = &[
    "as", "break", "const", "continue", "crate", "else", "enum", "extern", "false", "fn", "for",
    "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return",
    "self", "Self", "static", "struct", "super", "trait", "true", "type", "unsafe", "use", "where",
    "while", "async", "await", "dyn", "Some", "None", "Ok", "Err",
];
const PYTHON_KEYWORDS: &[&str] = &[
    "False", "None", "True", "and", "as", "assert", "break", "class", "continue", "def", "del",
    "elif", "else", "except", "finally", "for", "from", "global", "if", "import", "in", "is",
    "lambda", "nonlocal", "not", "or", "pass", "raise", "return", "try", "while", "with", "yield",
];
const BASH_KEYWORDS: &[&str] = &[
    "if",
    "then",
    "else",
    "elif",
    "fi",
    "for",
    "in",
    "do",
    "done",
    "while",
    "case",
    "esac",
    "function",
    "export",
    "cd",
    "echo",
    "pip",
    "cargo",
    "python",
    "python3",
    "spinup-tutor",
    "source",
    "sudo",
    "apt",
    "apt-get",
];
const TOML_KEYWORDS: &[&str] = &["true", "false"];

/// Highlight one line of code: keywords, strings, comments and numbers.
pub fn highlight(lang: &str, line: &str, theme: &Theme) -> Vec<Span<'static>> {
    let (keywords, comment, rust_like): (&[&str], &str, bool) = match lang {
        "rust" | "rs" => (RUST_KEYWORDS, "//", true),
        "python" | "py" => (PYTHON_KEYWORDS, "#", false),
        "bash" | "sh" | "shell" | "console" => (BASH_KEYWORDS, "#", false),
        "toml" | "quiz" | "tryit" => (TOML_KEYWORDS, "#", false),
        _ => return vec![Span::styled(line.to_string(), theme.text)],
    };
    let mut out: Vec<Span<'static>> = Vec::new();
    let chars: Vec<char> = line.chars().collect();
    let mut i = 0;
    let mut plain = String::new();
    let flush = |plain: &mut String, out: &mut Vec<Span<'static>>| {
        if !plain.is_empty() {
            out.push(Span::styled(std::mem::take(plain), theme.text));
        }
    };
    let toml_section = lang == "toml" && line.trim_start().starts_with('[');
    if toml_section {
        return vec![Span::styled(line.to_string(), theme.keyword)];
    }
    while i < chars.len() {
        let c = chars[i];
        let rest: String = chars[i..].iter().collect();
        // Comments run to the end of the line (`#` starts one only at a word boundary in bash).
        let boundary = i == 0 || chars[i - 1].is_whitespace();
        if rest.starts_with(comment) && (comment != "#" || boundary || lang != "bash") {
            flush(&mut plain, &mut out);
            out.push(Span::styled(rest, theme.comment));
            return out;
        }
        if c == '"' || (c == '\'' && !rust_like) {
            flush(&mut plain, &mut out);
            let mut j = i + 1;
            while j < chars.len() && chars[j] != c {
                if chars[j] == '\\' {
                    j += 1;
                }
                j += 1;
            }
            let end = (j + 1).min(chars.len());
            out.push(Span::styled(
                chars[i..end].iter().collect::<String>(),
                theme.string,
            ));
            i = end;
            continue;
        }
        if c.is_alphanumeric() || c == '_' || (c == '-' && lang == "bash" && !plain.is_empty()) {
            let mut j = i;
            while j < chars.len()
                && (chars[j].is_alphanumeric()
                    || chars[j] == '_'
                    || chars[j] == '.' && chars[i].is_ascii_digit()
                    || (lang == "bash" && chars[j] == '-'))
            {
                j += 1;
            }
            let word: String = chars[i..j].iter().collect();
            let starts_word = i == 0 || !(chars[i - 1].is_alphanumeric() || chars[i - 1] == '_');
            if starts_word && word.chars().next().is_some_and(|d| d.is_ascii_digit()) {
                flush(&mut plain, &mut out);
                out.push(Span::styled(word, theme.number));
            } else if starts_word && keywords.contains(&word.as_str()) {
                flush(&mut plain, &mut out);
                out.push(Span::styled(word, theme.keyword));
            } else {
                plain.push_str(&word);
            }
            i = j;
            continue;
        }
        plain.push(c);
        i += 1;
    }
    flush(&mut plain, &mut out);
    out
}

// ---------------------------------------------------------------------------------------------
// Drawing helpers used by the reader
// ---------------------------------------------------------------------------------------------

/// Patch the style of display columns `start..end` of a line (for focus and search highlights).
pub fn restyle_columns(
    line: &Line<'static>,
    start: usize,
    end: usize,
    patch: Style,
) -> Line<'static> {
    let mut out: Vec<Span<'static>> = Vec::new();
    let mut col = 0;
    for span in &line.spans {
        let mut before = String::new();
        let mut inside = String::new();
        let mut after = String::new();
        for c in span.content.chars() {
            let w = c.width().unwrap_or(0);
            if col >= start && col < end {
                inside.push(c);
            } else if col < start {
                before.push(c);
            } else {
                after.push(c);
            }
            col += w;
        }
        if !before.is_empty() {
            out.push(Span::styled(before, span.style));
        }
        if !inside.is_empty() {
            out.push(Span::styled(inside, span.style.patch(patch)));
        }
        if !after.is_empty() {
            out.push(Span::styled(after, span.style));
        }
    }
    Line::from(out)
}

/// Display-column ranges where `needle` occurs in `haystack` (case-insensitive).
pub fn find_columns(haystack: &str, needle: &str) -> Vec<(usize, usize)> {
    if needle.is_empty() {
        return Vec::new();
    }
    let hay: Vec<char> = haystack.chars().collect();
    let low: Vec<char> = hay.iter().flat_map(|c| c.to_lowercase()).collect();
    let pat: Vec<char> = needle.chars().flat_map(|c| c.to_lowercase()).collect();
    if low.len() != hay.len() {
        // Lower-casing changed the length (rare letters): fall back to exact matching.
        return exact_columns(&hay, &needle.chars().collect::<Vec<_>>());
    }
    exact_columns_in(&low, &pat, &hay)
}

fn exact_columns(hay: &[char], pat: &[char]) -> Vec<(usize, usize)> {
    exact_columns_in(hay, pat, hay)
}

fn exact_columns_in(search: &[char], pat: &[char], widths: &[char]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    if pat.is_empty() || pat.len() > search.len() {
        return out;
    }
    let col_of =
        |idx: usize| -> usize { widths[..idx].iter().map(|c| c.width().unwrap_or(0)).sum() };
    let mut i = 0;
    while i + pat.len() <= search.len() {
        if search[i..i + pat.len()] == *pat {
            out.push((col_of(i), col_of(i + pat.len())));
            i += pat.len();
        } else {
            i += 1;
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    fn render_plain(md: &str, width: usize) -> Rendered {
        let theme = Theme::plain();
        let answers = HashMap::new();
        render(
            md,
            &RenderOptions {
                width,
                theme: &theme,
                answers: &answers,
                first_answers: &NO_FIRST_ANSWERS,
                revealed: &NONE_REVEALED,
            },
        )
    }

    fn text(r: &Rendered) -> Vec<String> {
        (0..r.lines.len()).map(|i| r.line_text(i)).collect()
    }

    #[test]
    fn wraps_paragraphs_to_width() {
        let r = render_plain("one two three four five six seven eight nine ten", 20);
        let t = text(&r);
        assert!(t.iter().all(|l| l.width() <= 20), "{t:?}");
        assert_eq!(t[0], "one two three four");
    }

    #[test]
    fn long_words_are_cut() {
        let r = render_plain("abcdefghijklmnopqrstuvwxyz", 10);
        assert_eq!(text(&r), vec!["abcdefghij", "klmnopqrst", "uvwxyz"]);
    }

    #[test]
    fn headings_are_numbered_and_recorded() {
        let r = render_plain(
            "# Title\n\nIntro.\n\n## First part\n\n### Detail\n\n## Second\n",
            40,
        );
        let t = text(&r);
        assert_eq!(t[0], "Title");
        assert_eq!(t[1], "═════");
        assert!(t.contains(&"1 First part".to_string()), "{t:?}");
        assert!(t.contains(&"1.1 Detail".to_string()), "{t:?}");
        assert!(t.contains(&"2 Second".to_string()), "{t:?}");
        let slugs: Vec<&str> = r.headings.iter().map(|h| h.slug.as_str()).collect();
        assert_eq!(slugs, vec!["title", "first-part", "detail", "second"]);
        assert_eq!(r.line_text(r.headings[1].line), "1 First part");
    }

    #[test]
    fn lists_nest_with_bullets_and_numbers() {
        let md = "- apple\n- banana\n  - inner\n\n1. first\n2. second\n";
        let t = text(&render_plain(md, 40));
        assert!(t.contains(&"• apple".to_string()), "{t:?}");
        assert!(t.contains(&"  ◦ inner".to_string()), "{t:?}");
        assert!(t.contains(&"1. first".to_string()), "{t:?}");
        assert!(t.contains(&"2. second".to_string()), "{t:?}");
        // A tight list has no blank lines between items.
        let apple = t.iter().position(|l| l == "• apple").unwrap_or(0);
        assert_eq!(t[apple + 1], "• banana");
    }

    #[test]
    fn list_items_wrap_with_hanging_indent() {
        let t = text(&render_plain("- aaa bbb ccc ddd eee fff", 12));
        assert_eq!(t, vec!["• aaa bbb", "  ccc ddd", "  eee fff"]);
    }

    #[test]
    fn callout_boxes_take_their_label() {
        let md = "> **Warning**\n>\n> Hot stove.\n";
        let t = text(&render_plain(md, 30));
        assert!(t[0].starts_with("╭─ ⚠ Warning ─"), "{t:?}");
        assert!(t[0].ends_with('╮'), "{t:?}");
        assert_eq!(t[0].width(), 30);
        assert!(
            t.iter()
                .any(|l| l.starts_with("│ Hot stove.") && l.ends_with(" │")),
            "{t:?}"
        );
        assert!(
            t.last()
                .is_some_and(|l| l.starts_with('╰') && l.width() == 30),
            "{t:?}"
        );
        let inline_label = text(&render_plain("> **Note**: see this.\n", 30));
        assert!(inline_label[0].contains("Note"), "{inline_label:?}");
        assert!(
            inline_label[1].starts_with("│ see this."),
            "{inline_label:?}"
        );
    }

    #[test]
    fn plain_quotes_get_a_bar() {
        let t = text(&render_plain("> just a quote\n", 30));
        assert_eq!(t, vec!["▌ just a quote"]);
    }

    #[test]
    fn tables_fit_the_width() {
        let md = "| Name | Meaning |\n|---|---:|\n| gamma | discount factor for future rewards |\n| lam | GAE parameter |\n";
        let r = render_plain(md, 30);
        let t = text(&r);
        assert!(t[0].starts_with('┌') && t[0].ends_with('┐'), "{t:?}");
        assert!(t.iter().all(|l| l.width() <= 30), "{t:#?}");
        assert!(t.iter().any(|l| l.starts_with('├')), "{t:?}");
        assert!(t.iter().any(|l| l.contains("gamma")), "{t:?}");
    }

    #[test]
    fn code_blocks_are_framed_and_highlighted() {
        let theme = Theme::colored();
        let spans = highlight("rust", "let x = 42; // answer", &theme);
        assert_eq!(spans[0].content, "let");
        assert_eq!(spans[0].style, theme.keyword);
        assert!(spans
            .iter()
            .any(|s| s.content == "42" && s.style == theme.number));
        assert!(spans
            .iter()
            .any(|s| s.content == "// answer" && s.style == theme.comment));
        let py = highlight("python", "s = 'hi'  # c", &theme);
        assert!(py
            .iter()
            .any(|s| s.content == "'hi'" && s.style == theme.string));
        let t = text(&render_plain("```bash\ncargo run\n```\n", 30));
        assert!(t[0].starts_with("┌─ bash"), "{t:?}");
        assert_eq!(t[1], "│ cargo run");
        assert!(t[2].starts_with('└'));
    }

    #[test]
    fn links_are_recorded_with_columns() {
        let r = render_plain("See [part one](rl_intro1_key_concepts.md) now.", 80);
        let l = r.links.first();
        let Some(l) = l else { panic!("no link") };
        assert_eq!(l.target, "rl_intro1_key_concepts.md");
        assert_eq!((l.start, l.end), (4, 12));
        assert_eq!(r.line_text(0), "See part one now.");
        assert_eq!(r.focusables(), vec![(Focus::Link(0), 0)]);
    }

    #[test]
    fn wrapped_links_have_a_piece_per_line() {
        let r = render_plain("aaaa [bbb ccc ddd](paper:3)", 10);
        let pieces: Vec<&LinkSpan> = r.links.iter().collect();
        assert_eq!(pieces.len(), 2, "{pieces:?}");
        assert!(pieces.iter().all(|p| p.id == 0 && p.target == "paper:3"));
        assert_eq!(r.focus_lines(Focus::Link(0)), (0, 2));
    }

    #[test]
    fn inline_and_display_math() {
        let md = "The return $R(\\tau)$ is\n\n$$\n\\frac{a+b}{c} = \\sum_{t=0}^{T} r_t\n$$\n\nend.";
        let r = render_plain(md, 60);
        let t = text(&r);
        assert!(t[0].contains("R(τ)"), "{t:?}");
        assert!(t.iter().any(|l| l.contains("───────")), "{t:?}");
        assert!(t.iter().any(|l| l.contains('∑')), "{t:?}");
        assert!(r.issues.is_empty(), "{:?}", r.issues);
        let bad = render_plain("$\\nope$", 40);
        assert_eq!(bad.issues.len(), 1);
        assert!(bad.issues[0].message.contains("\\nope"));
    }

    #[test]
    fn quizzes_render_and_show_the_answer() {
        let md = "```quiz\nq = \"Pick $x$\"\nchoices = [\"one\", \"two\"]\nanswer = 1\nwhy = \"Because two.\"\n```\n";
        let r = render_plain(md, 40);
        let t = text(&r);
        assert!(t[0].contains("Question 1"), "{t:?}");
        assert!(t.iter().any(|l| l.contains("a) one")), "{t:?}");
        assert!(t.iter().any(|l| l.contains("b) two")), "{t:?}");
        assert_eq!(r.quizzes.len(), 1);
        assert_eq!(r.quizzes[0].choices.len(), 2);
        let (start, _) = r.quizzes[0].choices[1];
        assert!(r.line_text(start).contains("b) two"));

        let theme = Theme::plain();
        let mut answers = HashMap::new();
        answers.insert(0, 0);
        let r = render(
            md,
            &RenderOptions {
                width: 40,
                theme: &theme,
                answers: &answers,
                first_answers: &NO_FIRST_ANSWERS,
                revealed: &NONE_REVEALED,
            },
        );
        let t = text(&r);
        assert!(t.iter().any(|l| l.contains("✗ a) one")), "{t:?}");
        assert!(t.iter().any(|l| l.contains("✓ b) two")), "{t:?}");
        assert!(t.iter().any(|l| l.contains("Because two.")), "{t:?}");
    }

    #[test]
    fn tryit_boxes() {
        let md = "```tryit\ntitle = \"PPO on CartPole\"\n[[run]]\nalgo = \"ppo\"\nenv = \"CartPole-v1\"\nargs = \"--epochs 20\"\n```\n";
        let r = render_plain(md, 70);
        let t = text(&r);
        assert!(t[0].contains("▶ Try it: PPO on CartPole"), "{t:?}");
        assert!(
            t.iter()
                .any(|l| l.contains("spinup-tutor run ppo --env CartPole-v1 --epochs 20")),
            "{t:?}"
        );
        assert_eq!(r.tryits.len(), 1);
        assert!(r.tryits[0].tryit.is_ok());
        let bad = render_plain(&md.replace("CartPole-v1", "Nope-v0"), 70);
        assert_eq!(bad.issues.len(), 1);
    }

    #[test]
    fn source_lines_map_back() {
        let md = "# T\n\npara one\n\n## H\n\npara two\n";
        let r = render_plain(md, 40);
        let i = r.line_for_source(7);
        assert_eq!(r.line_text(i), "para two");
    }

    /// Random Markdown at small widths must render without panicking.
    #[test]
    fn random_markdown_never_panics() {
        let pieces = [
            "word ",
            "**bold** ",
            "*em* ",
            "`code` ",
            "$x_t$ ",
            "\n",
            "\n\n",
            "# H\n",
            "## H\n",
            "- ",
            "1. ",
            "> ",
            "> **Note**\n",
            "| a | b |\n|---|---|\n| c | d |\n",
            "```rust\nlet x = 1;\n```\n",
            "```quiz\nq = \"?\"\n```\n",
            "[l](x.md) ",
            "$$\n\\frac{a}{b}\n$$\n",
            "longlonglonglonglonglonglongword ",
            "  ",
            "漢字 ",
            "```tryit\ntitle = \"t\"\n```\n",
            "---\n",
            "<br>",
            "![img](a.png)",
        ];
        let theme = Theme::colored();
        let answers = HashMap::from([(0, 1), (1, 7)]);
        let mut seed: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..600 {
            let mut md = String::new();
            let n = (seed % 25) as usize + 1;
            for _ in 0..n {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                md.push_str(pieces[(seed % pieces.len() as u64) as usize]);
            }
            for width in [1, 9, 23, 80] {
                let r = render(
                    &md,
                    &RenderOptions {
                        width,
                        theme: &theme,
                        answers: &answers,
                        first_answers: &NO_FIRST_ANSWERS,
                        revealed: &NONE_REVEALED,
                    },
                );
                assert_eq!(r.lines.len(), r.source_lines.len());
                let _ = r.focusables();
            }
        }
    }

    #[test]
    fn restyle_and_search_helpers() {
        let line = Line::from(vec![Span::raw("hello "), Span::raw("world")]);
        let out = restyle_columns(&line, 4, 8, Style::new().add_modifier(Modifier::REVERSED));
        let parts: Vec<&str> = out.spans.iter().map(|s| s.content.as_ref()).collect();
        assert_eq!(parts, vec!["hell", "o ", "wo", "rld"]);
        assert_eq!(
            find_columns("Policy policy", "POLICY"),
            vec![(0, 6), (7, 13)]
        );
        assert_eq!(find_columns("∇θ log", "log"), vec![(3, 6)]);
    }

    /// Every lesson rendered at the width the reader gives an 80-column terminal: no line is
    /// wider than the pane, so nothing (an equation's closing bracket, the end of a table) is
    /// cut off at its right edge.
    #[test]
    fn every_lesson_fits_the_80_column_pane() {
        let width = super::super::lesson::text_width(super::super::MIN_WIDTH);
        let files = crate::lessons::markdown_files_for_tests();
        assert!(files.len() > 10, "{} lessons", files.len());
        let mut too_wide = Vec::new();
        for file in &files {
            let md =
                std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            let r = render_plain(&md, width);
            for (i, line) in text(&r).iter().enumerate() {
                if line.width() > width {
                    too_wide.push(format!(
                        "{}:{}: {} columns: {line}",
                        file.display(),
                        r.source_lines.get(i).copied().unwrap_or(0),
                        line.width()
                    ));
                }
            }
        }
        assert!(too_wide.is_empty(), "{}", too_wide.join("\n"));
    }

    fn render_with(md: &str, width: usize, revealed: &BTreeSet<usize>) -> Rendered {
        let theme = Theme::plain();
        let answers = HashMap::new();
        render(
            md,
            &RenderOptions {
                width,
                theme: &theme,
                answers: &answers,
                first_answers: &NO_FIRST_ANSWERS,
                revealed,
            },
        )
    }

    const REVEAL: &str = "Before.\n\n```reveal Worked solution: why $\\mathbb{E}[\\nabla \\log \\pi] = 0$\nThe score has mean zero:\n\n$$\n\\sum_x \\nabla P(x) = \\nabla 1 = 0\n$$\n\n- so the baseline term vanishes.\n```\n\nAfter.\n";

    #[test]
    fn reveal_blocks_render_collapsed_then_expanded() {
        let closed = render_with(REVEAL, 60, &BTreeSet::new());
        let t = text(&closed);
        assert_eq!(
            t,
            vec![
                "Before.",
                "",
                "▸ Worked solution: why 𝔼[∇ log π] = 0 — Enter to show",
                "",
                "After."
            ],
            "{t:#?}"
        );
        assert!(closed.issues.is_empty(), "{:?}", closed.issues);
        assert_eq!(closed.reveals.len(), 1);
        let r = &closed.reveals[0];
        assert_eq!((r.first_line, r.header_end, r.open), (2, 3, false));
        // Tab reaches it.
        assert!(closed
            .focusables()
            .iter()
            .any(|(f, l)| *f == Focus::Reveal(0) && *l == 2));
        let open = render_with(REVEAL, 60, &BTreeSet::from([0]));
        let t = text(&open);
        assert!(
            t[2].starts_with("▾ Worked solution") && t[2].ends_with("Enter to hide"),
            "{t:#?}"
        );
        assert_eq!(t[3], "┃ The score has mean zero:", "{t:#?}");
        assert!(
            t.iter().any(|l| l.starts_with("┃") && l.contains("∑")),
            "{t:#?}"
        );
        assert!(
            t.iter().any(|l| l.starts_with("┃ • so the baseline")),
            "{t:#?}"
        );
        assert_eq!(t.last().map(String::as_str), Some("After."));
        assert!(!t.join("\n").contains('\\'), "{t:#?}");
        // Body lines map back to the body's source lines (the fence is line 3).
        let body_line = t.iter().position(|l| l.contains("mean zero")).unwrap_or(0);
        assert_eq!(open.source_lines[body_line], 4);
    }

    #[test]
    fn quiz_text_renders_inline_maths() {
        let md = "```quiz\nq = 'What is $A^{\\pi}(s,a)$?'\nchoices = ['$Q^{\\pi}(s,a) - V^{\\pi}(s)$', 'two']\nanswer = 0\nwhy = 'Since $V^{\\pi}(s) = \\mathbb{E}_{a \\sim \\pi}[Q^{\\pi}(s,a)]$.'\n```\n";
        let mut answers = HashMap::new();
        answers.insert(0, 0);
        let theme = Theme::plain();
        let r = render(
            md,
            &RenderOptions {
                width: 70,
                theme: &theme,
                answers: &answers,
                first_answers: &NO_FIRST_ANSWERS,
                revealed: &NONE_REVEALED,
            },
        );
        let t = text(&r).join("\n");
        assert!(r.issues.is_empty(), "{:?}", r.issues);
        assert!(
            t.contains("What is Aᵖ(s, a)?") || t.contains("What is A^π(s, a)?"),
            "{t}"
        );
        assert!(t.contains("Q^π(s, a) − V^π(s)") || t.contains("Qᵖ"), "{t}");
        assert!(t.contains("𝔼"), "{t}");
        assert!(!t.contains('$') && !t.contains('\\'), "{t}");
    }
}
