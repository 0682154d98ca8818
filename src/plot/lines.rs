//! Thick lines for PNG figures: constant width whatever the slope, with anti-aliased edges.
//!
//! plotters' bitmap backend draws a line of width w as w one-pixel lines side by side, offset
//! along one axis, so a steep segment comes out thinner than a flat one, with jagged edges.
//! Here a polyline is drawn as the set of points within w / 2 of it (a round-capped, round-
//! joined stroke, like matplotlib's), each pixel's ink the share of it that the stroke covers,
//! estimated from the distance of its centre to the polyline.

/// The pixels of the polyline through `points` drawn `width` pixels wide, inside a `size`
/// image: `(x, y, coverage)` with coverage in (0, 1]. Each pixel appears once, so a
/// semi-transparent colour is not blended twice where segments meet.
pub fn stroke_pixels(points: &[(i32, i32)], width: f64, size: (u32, u32)) -> Vec<(i32, i32, f32)> {
    if points.is_empty() || width <= 0.0 || size.0 == 0 || size.1 == 0 {
        return Vec::new();
    }
    let half = width / 2.0;
    let reach = half + 1.0;
    let (min_x, max_x, min_y, max_y) = points.iter().fold(
        (i32::MAX, i32::MIN, i32::MAX, i32::MIN),
        |(a, b, c, d), &(x, y)| (a.min(x), b.max(x), c.min(y), d.max(y)),
    );
    let pad = reach.ceil() as i32;
    let x0 = (min_x - pad).max(0);
    let y0 = (min_y - pad).max(0);
    let x1 = (max_x + pad).min(size.0 as i32 - 1);
    let y1 = (max_y + pad).min(size.1 as i32 - 1);
    if x0 > x1 || y0 > y1 {
        return Vec::new();
    }
    let w = (x1 - x0 + 1) as usize;
    let h = (y1 - y0 + 1) as usize;
    // The distance of each pixel centre to the nearest segment.
    let mut nearest = vec![f64::INFINITY; w * h];
    let segments: Vec<((i32, i32), (i32, i32))> = if points.len() == 1 {
        vec![(points[0], points[0])]
    } else {
        points.windows(2).map(|p| (p[0], p[1])).collect()
    };
    for ((ax, ay), (bx, by)) in segments {
        let sx0 = (ax.min(bx) - pad).max(x0);
        let sx1 = (ax.max(bx) + pad).min(x1);
        let sy0 = (ay.min(by) - pad).max(y0);
        let sy1 = (ay.max(by) + pad).min(y1);
        let (dx, dy) = ((bx - ax) as f64, (by - ay) as f64);
        let len2 = dx * dx + dy * dy;
        for y in sy0..=sy1 {
            for x in sx0..=sx1 {
                let (px, py) = ((x - ax) as f64, (y - ay) as f64);
                let t = if len2 > 0.0 {
                    ((px * dx + py * dy) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (ex, ey) = (px - t * dx, py - t * dy);
                let d = (ex * ex + ey * ey).sqrt();
                let cell = &mut nearest[(y - y0) as usize * w + (x - x0) as usize];
                if d < *cell {
                    *cell = d;
                }
            }
        }
    }
    let mut out = Vec::new();
    for (i, d) in nearest.iter().enumerate() {
        // A pixel is a unit square: fully inside when its centre is half a pixel within the
        // edge, and its coverage falls linearly to 0 half a pixel outside it.
        let coverage = (half + 0.5 - d).clamp(0.0, 1.0);
        if coverage > 0.0 {
            let (x, y) = (x0 + (i % w) as i32, y0 + (i / w) as i32);
            out.push((x, y, coverage as f32));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ink per pixel of length along a long segment from the centre of a large image.
    fn ink_per_length(angle_deg: f64, width: f64) -> f64 {
        let len = 300.0;
        let (c, s) = (angle_deg.to_radians().cos(), angle_deg.to_radians().sin());
        let a = (500, 500);
        let b = (
            500 + (len * c).round() as i32,
            500 + (len * s).round() as i32,
        );
        let real_len = (((b.0 - a.0).pow(2) + (b.1 - a.1).pow(2)) as f64).sqrt();
        let ink: f64 = stroke_pixels(&[a, b], width, (1000, 1000))
            .iter()
            .map(|p| p.2 as f64)
            .sum();
        // Without the two round caps (half a disc each).
        (ink - std::f64::consts::PI * (width / 2.0).powi(2)) / real_len
    }

    #[test]
    fn the_width_does_not_change_with_the_slope() {
        for width in [2.0, 3.0] {
            for angle in [0.0, 10.0, 30.0, 45.0, 60.0, 80.0, 89.0, 90.0, 135.0] {
                let ink = ink_per_length(angle, width);
                assert!(
                    (ink - width).abs() < 0.1 * width,
                    "width {width} at {angle} degrees: {ink:.3} pixels of ink per pixel of length"
                );
            }
        }
    }

    #[test]
    fn edges_are_anti_aliased_and_the_core_is_solid() {
        // A flat line at y = 10: rows 9..=11 are at distance <= 1 from it, solid for width 2.
        let px = stroke_pixels(&[(10, 10), (40, 10)], 2.0, (60, 30));
        let at = |x: i32, y: i32| {
            px.iter()
                .find(|p| p.0 == x && p.1 == y)
                .map_or(0.0, |p| p.2)
        };
        assert_eq!(at(25, 10), 1.0);
        assert!(at(25, 9) > 0.0 && at(25, 11) > 0.0);
        assert_eq!(at(25, 13), 0.0);
        // A steep line has fractional coverage somewhere (no staircase of full pixels only).
        let steep = stroke_pixels(&[(10, 0), (17, 29)], 2.0, (60, 30));
        assert!(steep.iter().any(|p| p.2 > 0.05 && p.2 < 0.95));
    }

    #[test]
    fn pixels_are_listed_once_and_clipped_to_the_image() {
        let px = stroke_pixels(&[(0, 0), (20, 20), (40, 0), (45, 50)], 3.0, (30, 30));
        let mut seen = std::collections::HashSet::new();
        for p in &px {
            assert!(seen.insert((p.0, p.1)), "{p:?} twice");
            assert!((0..30).contains(&p.0) && (0..30).contains(&p.1), "{p:?}");
        }
        assert!(stroke_pixels(&[], 2.0, (10, 10)).is_empty());
        assert!(!stroke_pixels(&[(5, 5)], 2.0, (10, 10)).is_empty(), "a dot");
    }
}
