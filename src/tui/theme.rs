//! Colours and text styles for the whole TUI.
//!
//! Every style the screens and the Markdown renderer use lives in one [`Theme`], so there are
//! exactly two looks to keep consistent: [`Theme::colored`] and [`Theme::plain`]. The plain one
//! uses no colour at all (only bold, italic, underline and reverse video); it is chosen when the
//! `NO_COLOR` environment variable is set to anything non-empty (see <https://no-color.org>).

use ratatui::style::{Color, Modifier, Style};

use crate::math::MathStyle;

/// Styles for everything drawn on screen.
#[derive(Debug, Clone, PartialEq)]
pub struct Theme {
    /// True for the colourless variant.
    pub plain: bool,
    pub text: Style,
    pub dim: Style,
    pub h1: Style,
    pub h2: Style,
    pub h3: Style,
    pub emph: Style,
    pub strong: Style,
    pub code: Style,
    pub link: Style,
    /// The link, choice or button the keyboard focus is on.
    pub focus: Style,
    pub quote: Style,
    pub rule: Style,
    /// Call-out boxes by label.
    pub note: Style,
    pub know: Style,
    pub warning: Style,
    pub tip: Style,
    pub exercise: Style,
    pub proof: Style,
    /// Code blocks.
    pub code_frame: Style,
    pub keyword: Style,
    pub string: Style,
    pub comment: Style,
    pub number: Style,
    /// Quizzes and "try it" boxes.
    pub quiz: Style,
    pub correct: Style,
    pub wrong: Style,
    pub tryit: Style,
    pub error: Style,
    /// The highlighted row of a list.
    pub selected: Style,
    pub search_match: Style,
    pub title_bar: Style,
    pub footer: Style,
    pub footer_key: Style,
    pub math: MathStyle,
}

impl Theme {
    /// The plain theme if `NO_COLOR` is set (and not empty), else the coloured one.
    pub fn from_env() -> Theme {
        match std::env::var_os("NO_COLOR") {
            Some(v) if !v.is_empty() => Theme::plain(),
            _ => Theme::colored(),
        }
    }

    pub fn colored() -> Theme {
        let fg = |c: Color| Style::new().fg(c);
        let bold = Modifier::BOLD;
        Theme {
            plain: false,
            text: Style::new(),
            dim: fg(Color::DarkGray),
            h1: fg(Color::LightCyan).add_modifier(bold),
            h2: fg(Color::Cyan).add_modifier(bold),
            h3: fg(Color::Blue).add_modifier(bold),
            emph: Style::new().add_modifier(Modifier::ITALIC),
            strong: Style::new().add_modifier(bold),
            code: fg(Color::Yellow),
            link: fg(Color::LightBlue).add_modifier(Modifier::UNDERLINED),
            focus: Style::new()
                .fg(Color::Black)
                .bg(Color::LightYellow)
                .add_modifier(bold),
            quote: fg(Color::Gray),
            rule: fg(Color::DarkGray),
            note: fg(Color::LightBlue),
            know: fg(Color::LightMagenta),
            warning: fg(Color::LightRed),
            tip: fg(Color::LightGreen),
            exercise: fg(Color::Yellow),
            proof: fg(Color::Gray),
            code_frame: fg(Color::DarkGray),
            keyword: fg(Color::Magenta).add_modifier(bold),
            string: fg(Color::Green),
            comment: fg(Color::DarkGray).add_modifier(Modifier::ITALIC),
            number: fg(Color::LightRed),
            quiz: fg(Color::LightMagenta),
            correct: fg(Color::LightGreen).add_modifier(bold),
            wrong: fg(Color::LightRed).add_modifier(bold),
            tryit: fg(Color::LightGreen),
            error: fg(Color::White).bg(Color::Red),
            selected: Style::new().fg(Color::Black).bg(Color::Cyan),
            search_match: Style::new().fg(Color::Black).bg(Color::Yellow),
            title_bar: Style::new()
                .fg(Color::Black)
                .bg(Color::Cyan)
                .add_modifier(bold),
            // 256-colour grey: works in terminals without 24-bit colour.
            footer: fg(Color::Gray).bg(Color::Indexed(236)),
            footer_key: fg(Color::LightCyan)
                .bg(Color::Indexed(236))
                .add_modifier(bold),
            math: MathStyle {
                ord: fg(Color::LightYellow),
                op: fg(Color::LightCyan),
                func: fg(Color::LightGreen),
                text: Style::new(),
                frame: fg(Color::Cyan),
                bold: fg(Color::LightYellow).add_modifier(bold),
            },
        }
    }

    /// No colours: bold, italic, underline and reverse video only.
    pub fn plain() -> Theme {
        let m = |modifier: Modifier| Style::new().add_modifier(modifier);
        let none = Style::new();
        Theme {
            plain: true,
            text: none,
            dim: none,
            h1: m(Modifier::BOLD | Modifier::UNDERLINED),
            h2: m(Modifier::BOLD),
            h3: m(Modifier::BOLD),
            emph: m(Modifier::ITALIC),
            strong: m(Modifier::BOLD),
            code: none,
            link: m(Modifier::UNDERLINED),
            focus: m(Modifier::REVERSED),
            quote: none,
            rule: none,
            note: m(Modifier::BOLD),
            know: m(Modifier::BOLD),
            warning: m(Modifier::BOLD),
            tip: m(Modifier::BOLD),
            exercise: m(Modifier::BOLD),
            proof: m(Modifier::BOLD),
            code_frame: none,
            keyword: m(Modifier::BOLD),
            string: none,
            comment: m(Modifier::ITALIC),
            number: none,
            quiz: m(Modifier::BOLD),
            correct: m(Modifier::BOLD),
            wrong: m(Modifier::BOLD),
            tryit: m(Modifier::BOLD),
            error: m(Modifier::REVERSED),
            selected: m(Modifier::REVERSED),
            search_match: m(Modifier::REVERSED | Modifier::UNDERLINED),
            title_bar: m(Modifier::REVERSED | Modifier::BOLD),
            footer: m(Modifier::REVERSED),
            footer_key: m(Modifier::REVERSED | Modifier::BOLD),
            math: MathStyle {
                ord: none,
                op: none,
                func: none,
                text: none,
                frame: none,
                bold: m(Modifier::BOLD),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_theme_has_no_colours() {
        let t = Theme::plain();
        let styles = [
            t.text,
            t.dim,
            t.h1,
            t.h2,
            t.h3,
            t.code,
            t.link,
            t.focus,
            t.note,
            t.warning,
            t.keyword,
            t.string,
            t.quiz,
            t.correct,
            t.wrong,
            t.error,
            t.selected,
            t.search_match,
            t.title_bar,
            t.footer,
            t.footer_key,
            t.math.ord,
            t.math.op,
            t.math.frame,
        ];
        for s in styles {
            assert_eq!(s.fg, None);
            assert_eq!(s.bg, None);
        }
    }
}
