//! The `?` overlay: every key of the current screen.

use ratatui::layout::Rect;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Clear, Paragraph};
use ratatui::Frame;
use unicode_width::UnicodeWidthStr;

use super::theme::Theme;

/// Keys that work on every screen.
pub const GLOBAL_KEYS: &[(&str, &str)] = &[
    (
        "p a e x",
        "open the key papers, algorithms, experiments or exercises (not while typing in a \
         field, nor where the screen lists the letter above for itself)",
    ),
    ("? or F1", "show or hide this help"),
    ("Ctrl-C", "quit at once (progress is saved)"),
];

/// The widest the box gets: wider terminals get margins rather than very long lines.
const MAX_WIDTH: u16 = 100;

/// `text` cut into lines of at most `width` columns at spaces (a word longer than that is cut).
pub fn wrap_words(text: &str, width: usize) -> Vec<String> {
    let width = width.max(1);
    let mut out = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        let mut word = word.to_string();
        loop {
            let sep = usize::from(!line.is_empty());
            if line.width() + sep + word.width() <= width {
                if sep == 1 {
                    line.push(' ');
                }
                line.push_str(&word);
                break;
            }
            if !line.is_empty() {
                out.push(std::mem::take(&mut line));
                continue;
            }
            // A word wider than a whole line: cut it.
            let mut head = String::new();
            let mut rest = word.chars().peekable();
            while let Some(&c) = rest.peek() {
                if (head.clone() + &c.to_string()).width() > width {
                    break;
                }
                head.push(c);
                rest.next();
            }
            out.push(head);
            word = rest.collect();
            if word.is_empty() {
                break;
            }
        }
    }
    if !line.is_empty() || out.is_empty() {
        out.push(line);
    }
    out
}

/// The help's lines for a box `inner` columns wide: each key with its description wrapped
/// under the description's first column.
pub fn lines(keys: &[(&str, &str)], inner: usize, theme: &Theme) -> Vec<Line<'static>> {
    let key_w = keys
        .iter()
        .filter(|(_, what)| !what.is_empty())
        .chain(GLOBAL_KEYS)
        .map(|(k, _)| k.width())
        .max()
        .unwrap_or(0)
        // A very long key name must not squeeze the descriptions to nothing.
        .min(inner / 3);
    let mut out = Vec::new();
    let row = |out: &mut Vec<Line<'static>>, k: &str, what: &str| {
        let indent = 1 + key_w + 2;
        let desc_w = inner.saturating_sub(indent).max(10);
        // Keys keep their own spacing ("↑ ↓  j k") unless they are too wide.
        let key_lines = if k.width() <= key_w {
            vec![k.to_string()]
        } else {
            wrap_words(k, key_w.max(1))
        };
        let desc_lines = wrap_words(what, desc_w);
        for i in 0..key_lines.len().max(desc_lines.len()) {
            let k = key_lines.get(i).map_or("", String::as_str);
            let d = desc_lines.get(i).map_or("", String::as_str);
            let pad = key_w.saturating_sub(k.width());
            out.push(Line::from(vec![
                Span::styled(format!(" {k}{}  ", " ".repeat(pad)), theme.strong),
                Span::styled(d.to_string(), theme.text),
            ]));
        }
    };
    for (k, what) in keys {
        if what.is_empty() {
            // A heading between groups of keys.
            out.push(Line::from(Span::styled(format!(" {k}"), theme.h3)));
        } else {
            row(&mut out, k, what);
        }
    }
    out.push(Line::from(""));
    out.push(Line::from(Span::styled(" Everywhere", theme.h3)));
    for (k, what) in GLOBAL_KEYS {
        row(&mut out, k, what);
    }
    out.push(Line::from(""));
    out.push(Line::from(Span::styled(
        " Esc, ? or Enter closes this help.",
        theme.dim,
    )));
    out
}

/// Draw the help box centred in `area`. Long descriptions wrap inside the box; when the keys
/// do not fit, the box scrolls: `scroll` is the first line shown (clamped here).
pub fn draw(
    frame: &mut Frame<'_>,
    area: Rect,
    title: &str,
    keys: &[(&str, &str)],
    theme: &Theme,
    scroll: &mut usize,
) {
    // As wide as the longest line wants, within the screen (1 column of margin each side) and
    // MAX_WIDTH; then the text is wrapped to that.
    let natural = keys
        .iter()
        .chain(GLOBAL_KEYS)
        .map(|(k, w)| 1 + k.width() + 2 + w.width())
        .max()
        .unwrap_or(20);
    let width = (natural as u16 + 4)
        .min(area.width.saturating_sub(2))
        .min(MAX_WIDTH)
        .max(20.min(area.width));
    // Borders and one space of padding on the right.
    let inner = usize::from(width.saturating_sub(3));
    let lines = lines(keys, inner, theme);
    let height = (lines.len() as u16 + 2).min(area.height);
    let rect = super::widgets::centered(area, width, height);
    let inner_h = height.saturating_sub(2) as usize;
    let max_scroll = lines.len().saturating_sub(inner_h);
    *scroll = (*scroll).min(max_scroll);
    let more = if max_scroll > 0 {
        " (↑↓ for more)"
    } else {
        ""
    };
    let block = Block::default()
        .borders(Borders::ALL)
        .border_style(theme.h2)
        .title(Span::styled(format!(" Keys: {title}{more} "), theme.h2));
    frame.render_widget(Clear, rect);
    frame.render_widget(
        Paragraph::new(lines)
            .scroll((*scroll as u16, 0))
            .block(block),
        rect,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_wrap_at_spaces_and_long_words_are_cut() {
        assert_eq!(
            wrap_words("the one with a focused choice, else", 12),
            vec!["the one with", "a focused", "choice, else"]
        );
        assert_eq!(
            wrap_words("abcdefghij xy", 4),
            vec!["abcd", "efgh", "ij", "xy"]
        );
        assert_eq!(wrap_words("", 5), vec![""]);
    }

    #[test]
    fn every_word_of_every_key_is_shown_at_80_columns() {
        let theme = Theme::plain();
        let keys: &[(&str, &str)] = &[
            ("a b c d …", "answer the quiz marked ▶ (the one with a focused choice, else the one chosen with < >, else the first in view)"),
            ("q", "back"),
        ];
        let text: Vec<String> = lines(keys, 75, &theme)
            .iter()
            .map(|l| l.to_string())
            .collect();
        assert!(text.iter().all(|l| l.width() <= 75), "{text:#?}");
        let joined = text.join(" ");
        for word in keys
            .iter()
            .chain(GLOBAL_KEYS)
            .flat_map(|(_, w)| w.split_whitespace())
        {
            assert!(joined.contains(word), "{word} missing from {text:#?}");
        }
        // Continuation lines start under the description, not under the key.
        let at = text[0].find("answer").map_or(0, |i| text[0][..i].width());
        assert!(text[1].starts_with(&" ".repeat(at)), "{text:#?}");
        assert!(text[1][at..].starts_with("the one"), "{text:#?}");
    }
}
