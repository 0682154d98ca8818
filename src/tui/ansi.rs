//! Coloured program output (cargo's, the checker's) turned into ratatui text.
//!
//! Programs colour their output with ANSI *SGR* escape sequences: `ESC [ n ; n ... m`, where
//! each number switches a style on or off (`1` bold, `31` red text, `0` back to normal, ...).
//! [`parse_line`] reads one line of such output and returns a [`Line`] of styled spans, so the
//! build pane of the exercises screen keeps cargo's colours. Other escape sequences (cursor
//! movement, clearing the line) mean nothing in a pane and are dropped, as are carriage returns.
//!
//! The `ansi-to-tui` crate does the same for whole texts; this small parser avoids a dependency
//! and shows how little there is to it.

use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};

/// One line of output (without its `\n`) as styled spans, starting from `Style::default()`.
pub fn parse_line(text: &str) -> Line<'static> {
    parse_line_from(text, Style::default()).0
}

/// Like [`parse_line`] from a given style; also returns the style in force at the end of the
/// line, for output whose styles carry over from one line to the next.
pub fn parse_line_from(text: &str, start: Style) -> (Line<'static>, Style) {
    let mut spans: Vec<Span<'static>> = Vec::new();
    let mut style = start;
    let mut current = String::new();
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\u{1b}' => {
                if chars.peek() != Some(&'[') {
                    // A lone ESC or another kind of sequence (`ESC ]` ...): drop the ESC.
                    continue;
                }
                chars.next();
                // Parameters, then one final byte in '@'..='~'.
                let mut params = String::new();
                let mut fin = None;
                for p in chars.by_ref() {
                    if ('@'..='~').contains(&p) {
                        fin = Some(p);
                        break;
                    }
                    params.push(p);
                }
                if fin == Some('m') {
                    if !current.is_empty() {
                        spans.push(Span::styled(std::mem::take(&mut current), style));
                    }
                    style = apply_sgr(style, &params);
                }
            }
            '\r' => {}
            '\t' => current.push_str("    "),
            c if c.is_control() => {}
            c => current.push(c),
        }
    }
    if !current.is_empty() {
        spans.push(Span::styled(current, style));
    }
    (Line::from(spans), style)
}

/// Remove every escape sequence, keeping the plain text.
pub fn strip(text: &str) -> String {
    parse_line(text)
        .spans
        .iter()
        .map(|s| s.content.as_ref())
        .collect()
}

/// The style after the SGR parameters `params` (`"1;31"`; empty means reset).
fn apply_sgr(mut style: Style, params: &str) -> Style {
    let codes: Vec<u16> = if params.is_empty() {
        vec![0]
    } else {
        // `ESC[;1m` has an empty first parameter, which counts as 0.
        params
            .split([';', ':'])
            .map(|p| p.parse().unwrap_or(0))
            .collect()
    };
    let mut i = 0;
    while i < codes.len() {
        let code = codes[i];
        match code {
            0 => style = Style::default(),
            1 => style = style.add_modifier(Modifier::BOLD),
            2 => style = style.add_modifier(Modifier::DIM),
            3 => style = style.add_modifier(Modifier::ITALIC),
            4 => style = style.add_modifier(Modifier::UNDERLINED),
            7 => style = style.add_modifier(Modifier::REVERSED),
            9 => style = style.add_modifier(Modifier::CROSSED_OUT),
            21 | 22 => style = style.remove_modifier(Modifier::BOLD | Modifier::DIM),
            23 => style = style.remove_modifier(Modifier::ITALIC),
            24 => style = style.remove_modifier(Modifier::UNDERLINED),
            27 => style = style.remove_modifier(Modifier::REVERSED),
            29 => style = style.remove_modifier(Modifier::CROSSED_OUT),
            30..=37 => style = style.fg(basic(code - 30, false)),
            39 => style.fg = None,
            40..=47 => style = style.bg(basic(code - 40, false)),
            49 => style.bg = None,
            90..=97 => style = style.fg(basic(code - 90, true)),
            100..=107 => style = style.bg(basic(code - 100, true)),
            38 | 48 => {
                // Extended colours: `38;5;N` (256 colours) or `38;2;R;G;B` (24-bit).
                let colour = match codes.get(i + 1) {
                    Some(5) => {
                        let c = codes.get(i + 2).map(|&n| Color::Indexed(n.min(255) as u8));
                        i += 2;
                        c
                    }
                    Some(2) => {
                        let part = |k: usize| codes.get(i + k).map_or(0, |&n| n.min(255) as u8);
                        let c = Color::Rgb(part(2), part(3), part(4));
                        i += 4;
                        Some(c)
                    }
                    _ => None,
                };
                if let Some(c) = colour {
                    style = if code == 38 { style.fg(c) } else { style.bg(c) };
                }
            }
            _ => {}
        }
        i += 1;
    }
    style
}

/// The eight basic colours, normal or bright.
fn basic(n: u16, bright: bool) -> Color {
    match (n, bright) {
        (0, false) => Color::Black,
        (1, false) => Color::Red,
        (2, false) => Color::Green,
        (3, false) => Color::Yellow,
        (4, false) => Color::Blue,
        (5, false) => Color::Magenta,
        (6, false) => Color::Cyan,
        (7, false) => Color::Gray,
        (0, true) => Color::DarkGray,
        (1, true) => Color::LightRed,
        (2, true) => Color::LightGreen,
        (3, true) => Color::LightYellow,
        (4, true) => Color::LightBlue,
        (5, true) => Color::LightMagenta,
        (6, true) => Color::LightCyan,
        _ => Color::White,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cargo_error_line_keeps_its_colours() {
        let line = parse_line("\u{1b}[0m\u{1b}[1m\u{1b}[38;5;9merror[E0308]\u{1b}[0m\u{1b}[0m\u{1b}[1m: mismatched types\u{1b}[0m");
        assert_eq!(line.spans.len(), 2);
        assert_eq!(line.spans[0].content, "error[E0308]");
        assert_eq!(line.spans[0].style.fg, Some(Color::Indexed(9)));
        assert!(line.spans[0].style.add_modifier.contains(Modifier::BOLD));
        assert_eq!(line.spans[1].content, ": mismatched types");
        assert_eq!(line.spans[1].style.fg, None);
        assert!(line.spans[1].style.add_modifier.contains(Modifier::BOLD));
    }

    #[test]
    fn basic_bright_rgb_and_reset() {
        let line = parse_line("\u{1b}[32mok\u{1b}[m plain \u{1b}[94;41mx\u{1b}[38;2;1;2;3my");
        let styles: Vec<(String, Style)> = line
            .spans
            .iter()
            .map(|s| (s.content.to_string(), s.style))
            .collect();
        assert_eq!(styles[0], ("ok".into(), Style::default().fg(Color::Green)));
        assert_eq!(styles[1], (" plain ".into(), Style::default()));
        assert_eq!(
            styles[2],
            (
                "x".into(),
                Style::default().fg(Color::LightBlue).bg(Color::Red)
            )
        );
        assert_eq!(styles[3].1.fg, Some(Color::Rgb(1, 2, 3)));
    }

    #[test]
    fn other_sequences_and_control_characters_are_dropped() {
        assert_eq!(strip("\u{1b}[2K\r   Compiling x\u{1b}[K"), "   Compiling x");
        assert_eq!(strip("a\u{1b}"), "a");
        assert_eq!(strip("bad \u{1b}[38;5m"), "bad ");
    }
}
