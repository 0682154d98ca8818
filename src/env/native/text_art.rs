//! A tiny character canvas for the environments' `render_text`.
//!
//! Coordinates are (column, row) with row 0 at the top. A terminal cell is about twice as
//! tall as it is wide, so the environments use twice as many columns as rows per metre.

pub(crate) struct Canvas {
    width: usize,
    height: usize,
    cells: Vec<char>,
}

impl Canvas {
    pub(crate) fn new(width: usize, height: usize) -> Self {
        Canvas {
            width,
            height,
            cells: vec![' '; width * height],
        }
    }

    /// Put `ch` at (`col`, `row`); anything outside the canvas is silently dropped.
    pub(crate) fn put(&mut self, col: i64, row: i64, ch: char) {
        if col >= 0 && row >= 0 && (col as usize) < self.width && (row as usize) < self.height {
            self.cells[row as usize * self.width + col as usize] = ch;
        }
    }

    /// Write `text` starting at (`col`, `row`).
    pub(crate) fn text(&mut self, col: i64, row: i64, text: &str) {
        for (i, ch) in text.chars().enumerate() {
            self.put(col.saturating_add(i as i64), row, ch);
        }
    }

    /// A horizontal run of `ch` from `col0` to `col1` inclusive.
    pub(crate) fn hline(&mut self, col0: i64, col1: i64, row: i64, ch: char) {
        for col in col0.min(col1)..=col0.max(col1) {
            self.put(col, row, ch);
        }
    }

    /// A straight segment between two points given in (fractional) cells. The character is
    /// chosen from the segment's direction on screen: `|`, `/`, `-` or `\`.
    pub(crate) fn segment(&mut self, from: (f64, f64), to: (f64, f64)) {
        if ![from.0, from.1, to.0, to.1].iter().all(|v| v.is_finite()) {
            return; // Nothing sensible to draw (e.g. a diverged state).
        }
        let (dc, dr) = (to.0 - from.0, to.1 - from.1);
        let ch = line_char(dc, dr);
        // One point per cell along the longer axis: no gaps, no doubled characters. Points
        // beyond the canvas are dropped anyway, so a few hundred are always enough.
        let steps = dc.abs().max(dr.abs()).ceil().clamp(1.0, 500.0) as usize;
        for i in 0..=steps {
            let t = i as f64 / steps as f64;
            let col = cell(from.0 + t * dc);
            let row = cell(from.1 + t * dr);
            self.put(col, row, ch);
        }
    }

    /// The canvas as lines of text, trailing spaces removed.
    pub(crate) fn render(&self) -> String {
        let lines: Vec<String> = self
            .cells
            .chunks(self.width.max(1))
            .map(|row| row.iter().collect::<String>().trim_end().to_string())
            .collect();
        lines.join("\n")
    }
}

/// The nearest cell to a fractional coordinate; far-off or non-finite ones land off-canvas.
pub(crate) fn cell(v: f64) -> i64 {
    if v.is_nan() {
        return -1;
    }
    v.round().clamp(-10_000.0, 10_000.0) as i64
}

/// The character that best draws a line going `dc` columns right and `dr` rows down.
fn line_char(dc: f64, dr: f64) -> char {
    // Angle on screen, with a row counted as two columns, folded into [0, 180) degrees.
    let degrees = (-dr * 2.0).atan2(dc).to_degrees().rem_euclid(180.0);
    match degrees {
        d if !(22.5..157.5).contains(&d) => '-',
        d if d < 67.5 => '/',
        d if d < 112.5 => '|',
        _ => '\\',
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_pick_their_character_from_the_direction() {
        assert_eq!(line_char(0.0, -3.0), '|');
        assert_eq!(line_char(4.0, 0.0), '-');
        assert_eq!(line_char(2.0, -1.0), '/');
        assert_eq!(line_char(-2.0, -1.0), '\\');
    }

    #[test]
    fn drawing_outside_is_ignored() {
        let mut canvas = Canvas::new(3, 2);
        canvas.put(-1, 0, 'x');
        canvas.put(5, 5, 'x');
        canvas.text(1, 1, "abc");
        canvas.segment((0.0, 0.0), (0.0, 5.0));
        canvas.segment((0.0, 0.0), (f64::INFINITY, 1e300));
        canvas.segment((f64::NAN, 0.0), (1.0, 1.0));
        assert_eq!(canvas.render(), "|\n|ab");
    }
}
