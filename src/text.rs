//! Small text helpers used across the layers: cutting a string to a display width, the first
//! line of a message, and quoting words for a shell.

use unicode_width::{UnicodeWidthChar, UnicodeWidthStr};

/// `s` cut to `width` terminal columns, ending in `…` when cut. Wide characters (CJK, most
/// emoji) count two columns and are never split.
pub fn truncate(s: &str, width: usize) -> String {
    if s.width() <= width {
        return s.to_string();
    }
    if width == 0 {
        return String::new();
    }
    let mut out = String::new();
    let mut used = 0;
    for c in s.chars() {
        let w = c.width().unwrap_or(0);
        if used + w > width - 1 {
            break;
        }
        out.push(c);
        used += w;
    }
    out.push('…');
    out
}

/// `s` cut or padded with spaces to exactly `width` terminal columns.
pub fn pad(s: &str, width: usize) -> String {
    let t = truncate(s, width);
    let fill = width.saturating_sub(t.width());
    format!("{t}{}", " ".repeat(fill))
}

/// The first line of a message, without surrounding spaces (error chains and backtraces
/// follow on later lines).
pub fn first_line(s: &str) -> &str {
    s.lines().next().unwrap_or("").trim()
}

/// Words joined for a shell, quoting those with spaces, brackets, quotes or wildcards.
pub fn quote_words(words: &[String]) -> String {
    words
        .iter()
        .map(|w| {
            if w.is_empty() || w.contains([' ', '[', ']', '"', '\'', '*', '?']) {
                format!("\"{}\"", w.replace('"', "\\\""))
            } else {
                w.clone()
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncate_counts_columns_not_characters() {
        assert_eq!(truncate("abcdef", 6), "abcdef");
        assert_eq!(truncate("abcdef", 4), "abc…");
        assert_eq!(truncate("abc", 0), "");
        // Two columns each: 3 of them fill 6 columns, so 5 columns hold 2 and the ellipsis.
        assert_eq!(truncate("日本語", 6), "日本語");
        assert_eq!(truncate("日本語", 5), "日本…");
        assert_eq!(truncate("日本語", 4), "日…");
        assert_eq!(pad("日本", 6), "日本  ");
        assert_eq!(pad("abcdef", 3), "ab…");
    }

    #[test]
    fn first_line_of_a_message() {
        assert_eq!(
            first_line("  bad value \nStack backtrace:\n  0: x"),
            "bad value"
        );
        assert_eq!(first_line(""), "");
        assert_eq!(first_line("\nsecond"), "");
    }

    #[test]
    fn words_are_quoted_for_a_shell() {
        let w: Vec<String> = ["ppo", "--hid", "[32,32]", "a b", ""]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(quote_words(&w), "ppo --hid \"[32,32]\" \"a b\" \"\"");
    }
}
