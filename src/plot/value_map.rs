//! A grid world's value map: the lines of a tabular run's `value_map.jsonl`, and
//! `spinup-tutor plot RUN_DIR --value-map` (one of them as a PNG or SVG heat map).
//!
//! Tabular algorithms (value and policy iteration, Q-learning, SARSA) append one JSON object per
//! sweep or epoch to `<run_dir>/value_map.jsonl`; the last complete line is the newest map. A
//! line still being written (no closing brace yet) is skipped, so the map can be followed live
//! (the TUI's value map does). The figure shows each state's value V(s) as a coloured cell, the
//! greedy action as an arrow, and the holes, the cliff and the goal as dark or gold cells with
//! their letters, in the colours of the TUI's map.

use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Result};
use plotters::coord::Shift;
use plotters::prelude::{DrawingArea, DrawingBackend, PathElement, Polygon, Rectangle, Text};
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{Color as _, IntoFont as _, RGBColor, TextStyle};
use serde::Deserialize;

use super::{FONT, IMAGE_SIZE};

/// The name of the file in a run directory.
pub const FILE: &str = "value_map.jsonl";

/// One line of `value_map.jsonl`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ValueMap {
    pub epoch: i64,
    pub rows: usize,
    pub cols: usize,
    /// `rows * cols` map characters: S start, F free, H hole, G goal, C cliff.
    pub cells: String,
    pub v: Vec<f64>,
    pub greedy: Vec<usize>,
    /// The arrow of each action index, in the env's own numbering.
    pub arrows: Vec<String>,
    pub terminal: Vec<bool>,
    #[serde(default)]
    pub algo: String,
    #[serde(default)]
    pub env: String,
}

impl ValueMap {
    /// Parse one line, checking that every per-cell list has `rows * cols` entries.
    pub fn parse(line: &str) -> Result<ValueMap, String> {
        let m: ValueMap = serde_json::from_str(line).map_err(|e| e.to_string())?;
        let n = m.rows * m.cols;
        if n == 0 {
            return Err("the map has no cells (rows or cols is 0)".to_string());
        }
        for (what, len) in [
            ("cells", m.cells.chars().count()),
            ("v", m.v.len()),
            ("greedy", m.greedy.len()),
            ("terminal", m.terminal.len()),
        ] {
            if len != n {
                return Err(format!(
                    "`{what}` has {len} entries, but rows x cols is {} x {} = {n}",
                    m.rows, m.cols
                ));
            }
        }
        if let Some(a) = m.greedy.iter().find(|&&a| a >= m.arrows.len()) {
            return Err(format!(
                "greedy action {a} has no arrow (`arrows` has {})",
                m.arrows.len()
            ));
        }
        Ok(m)
    }

    /// Every map of `path`, oldest first. A last line still being written is left out; any
    /// other line that does not parse is an error naming the file, the line and the problem.
    pub fn read_all(path: &Path) -> Result<Vec<ValueMap>, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let lines: Vec<(usize, &str)> = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i, l.trim()))
            .filter(|(_, l)| !l.is_empty())
            .collect();
        let mut maps = Vec::with_capacity(lines.len());
        for (k, &(i, line)) in lines.iter().enumerate() {
            match ValueMap::parse(line) {
                Ok(m) => maps.push(m),
                // The last line may still be being written.
                Err(_) if k + 1 == lines.len() && !line.ends_with('}') => {}
                Err(e) => {
                    return Err(format!(
                        "{}:{}: {e} (each line must be one value-map object)",
                        path.display(),
                        i + 1
                    ))
                }
            }
        }
        Ok(maps)
    }

    /// The newest map of `path`: its last line that parses. `Ok(None)` when the file has no
    /// complete line yet; an error names the file, the line and the problem when no line parses.
    pub fn read_last(path: &Path) -> Result<Option<ValueMap>, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let mut last_err = None;
        let lines: Vec<&str> = text.lines().collect();
        for (i, line) in lines.iter().enumerate().rev() {
            let line = line.trim();
            if line.is_empty() {
                continue;
            }
            match ValueMap::parse(line) {
                Ok(m) => return Ok(Some(m)),
                // The last line may still be being written.
                Err(e) if last_err.is_none() && !line.ends_with('}') => {
                    last_err = Some(format!("{}:{}: {e}", path.display(), i + 1));
                }
                Err(e) => {
                    return Err(format!(
                        "{}:{}: {e} (each line must be one value-map object)",
                        path.display(),
                        i + 1
                    ))
                }
            }
        }
        Ok(None)
    }

    /// The map character of cell `i` (S, F, H, G or C).
    pub fn cell(&self, i: usize) -> char {
        self.cells.chars().nth(i).unwrap_or('F')
    }

    /// Whether cell `i` is drawn as its letter rather than its value: a terminal cell (a hole,
    /// the goal) or the cliff, whose cells send the agent back to the start, so that it never
    /// acts there and their values stay as they started.
    pub fn is_mark(&self, i: usize) -> bool {
        self.terminal[i] || self.cell(i) == 'C'
    }

    /// The smallest and largest value over the cells that show one (all cells if none does):
    /// not the terminal cells nor the cliff.
    pub fn range(&self) -> (f64, f64) {
        let vals: Vec<f64> = (0..self.v.len())
            .filter(|&i| !self.is_mark(i))
            .map(|i| self.v[i])
            .filter(|v| v.is_finite())
            .collect();
        let vals = if vals.is_empty() {
            self.v.clone()
        } else {
            vals
        };
        let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if lo.is_finite() && hi.is_finite() {
            (lo, hi)
        } else {
            (0.0, 0.0)
        }
    }

    /// Where cell `i`'s value lies in [`ValueMap::range`], from 0 (lowest) to 1 (highest); 0.5
    /// when all values are equal.
    pub fn level(&self, i: usize) -> f64 {
        let (lo, hi) = self.range();
        if hi > lo {
            (self.v[i] - lo) / (hi - lo)
        } else {
            0.5
        }
    }

    /// "sweep" for the planning algorithms (one line per sweep or iteration), else "epoch".
    pub fn step_word(&self) -> &'static str {
        if self.algo.contains("iteration") {
            "sweep"
        } else {
            "epoch"
        }
    }
}

/// The colour of level `t` in 0..=1: dark blue (low) through green to yellow (high).
pub fn heat_rgb(t: f64) -> (u8, u8, u8) {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let stops = [
        (40.0, 30.0, 110.0),
        (30.0, 140.0, 120.0),
        (250.0, 220.0, 40.0),
    ];
    let (a, b, u) = if t < 0.5 {
        (stops[0], stops[1], t * 2.0)
    } else {
        (stops[1], stops[2], (t - 0.5) * 2.0)
    };
    let mix = |x: f64, y: f64| (x + (y - x) * u).round() as u8;
    (mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The colour of a goal cell: near white, outside the heat scale (whose blue never exceeds 120
/// where its red and green are high), so the goal never reads as a value.
pub const GOAL_RGB: (u8, u8, u8) = (235, 235, 235);
/// The colour of a hole or cliff cell (any marked cell but the goal): near black, darker than
/// the scale's low end.
pub const PIT_RGB: (u8, u8, u8) = (20, 20, 20);

/// Pixel geometry of a figure: the top-left corner of the grid and the side of one cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    pub x0: i32,
    pub y0: i32,
    pub cell: i32,
}

/// Space above the grid (title) and to its right (colour bar), in pixels.
const TOP: i32 = 70;
const BAR: i32 = 110;
const MARGIN: i32 = 30;

impl Layout {
    /// The grid of `m` as large as fits in an [`IMAGE_SIZE`] figure, centred.
    pub fn of(m: &ValueMap) -> Layout {
        let (w, h) = (IMAGE_SIZE.0 as i32, IMAGE_SIZE.1 as i32);
        let (avail_w, avail_h) = (w - 2 * MARGIN - BAR, h - TOP - MARGIN - 30);
        let cell = (avail_w / m.cols.max(1) as i32)
            .min(avail_h / m.rows.max(1) as i32)
            .clamp(8, 140);
        let (gw, gh) = (cell * m.cols as i32, cell * m.rows as i32);
        Layout {
            x0: MARGIN + (avail_w - gw) / 2,
            y0: TOP + (avail_h - gh) / 2,
            cell,
        }
    }

    /// The pixel rectangle of cell `i` of `m`: (left, top, right, bottom), right and bottom
    /// excluded.
    pub fn cell_rect(&self, m: &ValueMap, i: usize) -> (i32, i32, i32, i32) {
        let (r, c) = ((i / m.cols) as i32, (i % m.cols) as i32);
        let (x, y) = (self.x0 + c * self.cell, self.y0 + r * self.cell);
        (x, y, x + self.cell, y + self.cell)
    }
}

/// The direction of an arrow character, in pixels (y grows downwards); `None` for any other.
fn arrow_direction(arrow: &str) -> Option<(f64, f64)> {
    match arrow {
        "←" => Some((-1.0, 0.0)),
        "→" => Some((1.0, 0.0)),
        "↑" => Some((0.0, -1.0)),
        "↓" => Some((0.0, 1.0)),
        _ => None,
    }
}

/// A value as few characters: `0.54`, `-13.2`, `1.00`.
fn label(v: f64) -> String {
    if v.abs() < 10.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.1}")
    }
}

fn rgb((r, g, b): (u8, u8, u8)) -> RGBColor {
    RGBColor(r, g, b)
}

/// Draw `m` on `root`: title, cells, arrows, marks, and a colour bar with the range.
fn draw_map<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, m: &ValueMap) -> Result<()> {
    let err = |e: plotters::drawing::DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e}");
    const WHITE: RGBColor = RGBColor(255, 255, 255);
    const BLACK: RGBColor = RGBColor(0, 0, 0);
    const LIGHT: RGBColor = RGBColor(200, 200, 200);
    let (white, black): (&'static RGBColor, &'static RGBColor) = (&WHITE, &BLACK);
    root.fill(white).map_err(err)?;
    let centre = Pos::new(HPos::Center, VPos::Center);
    let text = |size: f64, colour: &'static RGBColor| -> TextStyle<'static> {
        TextStyle::from((FONT, size).into_font())
            .color(colour)
            .pos(centre)
    };
    let algo = if m.algo.is_empty() { "run" } else { &m.algo };
    let title = format!("{algo} on {} · {} {}", m.env, m.step_word(), m.epoch);
    let w = IMAGE_SIZE.0 as i32;
    root.draw(&Text::new(title, (w / 2, 30), text(24.0, black)))
        .map_err(err)?;

    let lay = Layout::of(m);
    let cs = lay.cell;
    let size = |f: f64| (cs as f64 * f).clamp(9.0, 40.0);
    for i in 0..m.rows * m.cols {
        let (x0, y0, x1, y1) = lay.cell_rect(m, i);
        let kind = m.cell(i);
        let (fill, ink, mark) = if m.is_mark(i) {
            if kind == 'G' {
                (GOAL_RGB, black, "G".to_string())
            } else {
                (PIT_RGB, &LIGHT, kind.to_string())
            }
        } else {
            let t = m.level(i);
            let ink = if t > 0.6 { black } else { white };
            (heat_rgb(t), ink, String::new())
        };
        root.draw(&Rectangle::new([(x0, y0), (x1, y1)], rgb(fill).filled()))
            .map_err(err)?;
        root.draw(&Rectangle::new([(x0, y0), (x1, y1)], white.stroke_width(1)))
            .map_err(err)?;
        let (cx, cy) = ((x0 + x1) / 2, (y0 + y1) / 2);
        if !mark.is_empty() {
            root.draw(&Text::new(mark, (cx, cy), text(size(0.4), ink)))
                .map_err(err)?;
            continue;
        }
        // The greedy arrow in the upper part of the cell, the value below it.
        let arrow = &m.arrows[m.greedy[i]];
        let (ax, ay) = (cx as f64, cy as f64 - cs as f64 * 0.1);
        match arrow_direction(arrow) {
            Some((dx, dy)) => {
                let len = cs as f64 * 0.22;
                let tail = ((ax - dx * len) as i32, (ay - dy * len) as i32);
                let tip = (ax + dx * len, ay + dy * len);
                let head = cs as f64 * 0.12;
                let (bx, by) = (tip.0 - dx * head, tip.1 - dy * head);
                let stem_end = (bx as i32, by as i32);
                let width = (cs as f64 / 30.0).clamp(1.0, 4.0) as u32;
                root.draw(&PathElement::new(
                    vec![tail, stem_end],
                    ink.stroke_width(width),
                ))
                .map_err(err)?;
                let wing = head * 0.7;
                let corners = vec![
                    (tip.0 as i32, tip.1 as i32),
                    ((bx - dy * wing) as i32, (by + dx * wing) as i32),
                    ((bx + dy * wing) as i32, (by - dx * wing) as i32),
                ];
                root.draw(&Polygon::new(corners, ink.filled()))
                    .map_err(err)?;
            }
            None => {
                root.draw(&Text::new(
                    arrow.clone(),
                    (ax as i32, ay as i32),
                    text(size(0.35), ink),
                ))
                .map_err(err)?;
            }
        }
        if cs >= 36 {
            let value = (cx, cy + (cs as f64 * 0.28) as i32);
            root.draw(&Text::new(label(m.v[i]), value, text(size(0.2), ink)))
                .map_err(err)?;
        }
        if kind == 'S' && cs >= 36 {
            let corner = (
                x0 + (cs as f64 * 0.15) as i32,
                y0 + (cs as f64 * 0.15) as i32,
            );
            root.draw(&Text::new("S", corner, text(size(0.2), ink)))
                .map_err(err)?;
        }
    }

    // The colour bar: highest value at the top.
    let (lo, hi) = m.range();
    let grid_bottom = lay.y0 + cs * m.rows as i32;
    let bx0 = lay.x0 + cs * m.cols as i32 + 30;
    let (bx1, by0, by1) = (bx0 + 24, lay.y0, grid_bottom);
    let steps = (by1 - by0).max(1);
    for k in 0..steps {
        let t = 1.0 - k as f64 / (steps - 1).max(1) as f64;
        root.draw(&Rectangle::new(
            [(bx0, by0 + k), (bx1, by0 + k + 1)],
            rgb(heat_rgb(t)).filled(),
        ))
        .map_err(err)?;
    }
    let side = Pos::new(HPos::Left, VPos::Center);
    let small = |s: String, y: i32| Text::new(s, (bx1 + 8, y), text(15.0, black).pos(side));
    root.draw(&small(label(hi), by0)).map_err(err)?;
    root.draw(&small(label(lo), by1)).map_err(err)?;
    root.draw(&small("V(s)".to_string(), (by0 + by1) / 2))
        .map_err(err)?;
    let legend = "arrows: greedy action · H hole · C cliff · G goal · S start";
    root.draw(&Text::new(
        legend,
        (w / 2, grid_bottom + 28),
        text(15.0, black),
    ))
    .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

impl super::Drawing for ValueMap {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        draw_map(root, self)
    }
}

/// Write `m` as a PNG or SVG figure (by the file name's extension).
pub fn write_value_map(path: &Path, m: &ValueMap) -> Result<()> {
    super::write_image(path, m)
}

/// The map of `run_dir`'s `value_map.jsonl` after sweep or epoch `epoch` (its last line for
/// it), or the newest map; errors say what is missing and what to do.
pub fn load_value_map(run_dir: &Path, epoch: Option<i64>) -> Result<ValueMap> {
    if !run_dir.is_dir() {
        bail!(
            "{} is not a directory: give a run directory (data/EXP/EXP_sSEED) of a tabular run",
            run_dir.display()
        );
    }
    let path = run_dir.join(FILE);
    if !path.is_file() {
        bail!(
            "{} has no {FILE}: only value_iteration, policy_iteration, q_learning and sarsa runs \
             on a grid world (FrozenLake-v1, FrozenLake8x8-v1, CliffWalking-v1) write one",
            run_dir.display()
        );
    }
    let maps = ValueMap::read_all(&path).map_err(|e| anyhow!(e))?;
    let (Some(first), Some(last)) = (maps.first(), maps.last()) else {
        bail!(
            "{} has no map yet: the run has not finished its first sweep or epoch",
            path.display()
        );
    };
    let Some(n) = epoch else {
        return Ok(last.clone());
    };
    maps.iter()
        .rev()
        .find(|m| m.epoch == n)
        .cloned()
        .ok_or_else(|| {
            anyhow!(
                "{} has no {} {n}: its maps are of {} {} to {} (--epoch picks one; without it the last is drawn)",
                path.display(),
                last.step_word(),
                last.step_word(),
                first.epoch,
                last.epoch
            )
        })
}

/// `spinup-tutor plot RUN_DIR --value-map [--epoch N] [-o FILE]`: the map as a figure, by default
/// `value_map.png` in the current directory. Returns the file written.
pub fn plot_value_map(
    logdirs: &[String],
    epoch: Option<i64>,
    output: Option<&Path>,
) -> Result<PathBuf> {
    let [run_dir] = logdirs else {
        bail!(
            "--value-map draws one run: give one run directory, not {}",
            logdirs.len()
        );
    };
    let m = load_value_map(Path::new(run_dir), epoch)?;
    let path = output.map_or_else(|| PathBuf::from("value_map.png"), Path::to_path_buf);
    write_value_map(&path, &m)?;
    Ok(path)
}
