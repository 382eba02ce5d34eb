//! Line plots as PNG images (the tracking error against time of seed 001's Figures 23–26): axes,
//! a grid with labelled ticks, one polyline per series, a legend, drawn with a built-in 5 × 7
//! pixel font (upper-case letters, digits and a few signs) so that no font file is needed.

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_rect_mut, draw_line_segment_mut};
use imageproc::rect::Rect;

/// One series: a name, its points `(x, y)`, its colour.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The legend's name.
    pub name: String,
    /// The points, in order of x.
    pub points: Vec<(f64, f64)>,
    /// The line's colour.
    pub colour: Rgb<u8>,
}

const WIDTH: u32 = 720;
const HEIGHT: u32 = 420;
const LEFT: i32 = 70;
const RIGHT: i32 = 20;
const TOP: i32 = 36;
const BOTTOM: i32 = 50;
const INK: Rgb<u8> = Rgb([30, 30, 30]);
const GRID: Rgb<u8> = Rgb([222, 222, 222]);

/// A line plot of `series` with a title and axis labels (drawn in capitals).
pub fn line_plot(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> RgbImage {
    let mut img = RgbImage::from_pixel(WIDTH, HEIGHT, Rgb([255, 255, 255]));
    let pts = series.iter().flat_map(|s| s.points.iter()).filter(|p| p.0.is_finite() && p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in pts {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, -1.0, 1.0);
    }
    let (xt, yt) = (ticks(x0, x1), ticks(y0.min(0.0), y1.max(0.0)));
    let (x0, x1) = (xt[0], *xt.last().expect("ticks"));
    let (y0, y1) = (yt[0], *yt.last().expect("ticks"));
    let (pw, ph) = ((WIDTH as i32 - LEFT - RIGHT) as f64, (HEIGHT as i32 - TOP - BOTTOM) as f64);
    let px = |x: f64| LEFT as f64 + (x - x0) / (x1 - x0).max(1e-12) * pw;
    let py = |y: f64| TOP as f64 + (y1 - y) / (y1 - y0).max(1e-12) * ph;
    for &t in &xt {
        let x = px(t) as f32;
        draw_line_segment_mut(&mut img, (x, TOP as f32), (x, (HEIGHT as i32 - BOTTOM) as f32), GRID);
        let label = number(t);
        text(&mut img, x as i32 - 3 * label.len() as i32, HEIGHT as i32 - BOTTOM + 8, &label, INK);
    }
    for &t in &yt {
        let y = py(t) as f32;
        draw_line_segment_mut(&mut img, (LEFT as f32, y), ((WIDTH as i32 - RIGHT) as f32, y), if t == 0.0 { Rgb([170, 170, 170]) } else { GRID });
        let label = number(t);
        text(&mut img, LEFT - 8 - 6 * label.len() as i32, y as i32 - 3, &label, INK);
    }
    let (l, r, t, b) = (LEFT as f32, (WIDTH as i32 - RIGHT) as f32, TOP as f32, (HEIGHT as i32 - BOTTOM) as f32);
    for (a, z) in [((l, t), (l, b)), ((l, b), (r, b))] {
        draw_line_segment_mut(&mut img, a, z, INK);
    }
    for s in series {
        for w in s.points.windows(2) {
            let (a, z) = (w[0], w[1]);
            if [a.0, a.1, z.0, z.1].iter().all(|v| v.is_finite()) {
                // Two pixels thick (the second line one below), kept right of the y axis and above
                // the x axis (the line's rasteriser may round a pixel outward).
                let u = |x: f64| (px(x) as f32).max(l + 1.0);
                let below = |y: f64| (py(y) as f32 + 1.0).min(b - 1.0);
                draw_line_segment_mut(&mut img, (u(a.0), py(a.1) as f32), (u(z.0), py(z.1) as f32), s.colour);
                draw_line_segment_mut(&mut img, (u(a.0), below(a.1)), (u(z.0), below(z.1)), s.colour);
            }
        }
    }
    text(&mut img, LEFT, 12, title, INK);
    text(&mut img, LEFT + (pw as i32) / 2 - 3 * x_label.len() as i32, HEIGHT as i32 - 20, x_label, INK);
    text(&mut img, 4, TOP - 14, y_label, INK);
    for (k, s) in series.iter().enumerate() {
        let y = TOP + 8 + 14 * k as i32;
        let x = WIDTH as i32 - RIGHT - 12 - 6 * s.name.len() as i32 - 22;
        draw_filled_rect_mut(&mut img, Rect::at(x, y).of_size(14, 4), s.colour);
        text(&mut img, x + 20, y - 2, &s.name, INK);
    }
    img
}

/// Round tick values spanning `[lo, hi]` (about five to ten).
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let (lo, hi) = if hi - lo < 1e-9 { (lo - 1.0, hi + 1.0) } else { (lo, hi) };
    let raw = (hi - lo) / 6.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let start = (lo / step).floor() as i64;
    let end = (hi / step).ceil() as i64;
    (start..=end).map(|k| k as f64 * step).collect()
}

/// A tick label: as few decimals as the value needs (at most three).
fn number(v: f64) -> String {
    for d in 0..=3 {
        let s = format!("{v:.d$}");
        if (s.parse::<f64>().unwrap_or(v) - v).abs() < 1e-9 {
            return s;
        }
    }
    format!("{v:.3}")
}

/// Draw `s` (upper-cased) at (x, y), the glyphs' top-left corner, 6 px a character.
pub fn text(img: &mut RgbImage, x: i32, y: i32, s: &str, colour: Rgb<u8>) {
    for (k, c) in s.chars().enumerate() {
        let rows = glyph(c.to_ascii_uppercase());
        for (j, row) in rows.iter().enumerate() {
            for i in 0..5 {
                if row & (0b10000 >> i) != 0 {
                    let (u, v) = (x + 6 * k as i32 + i, y + j as i32);
                    if u >= 0 && v >= 0 && (u as u32) < img.width() && (v as u32) < img.height() {
                        img.put_pixel(u as u32, v as u32, colour);
                    }
                }
            }
        }
    }
}

/// A 5 × 7 glyph, one row of five bits (the leftmost the highest) from the top.
fn glyph(c: char) -> [u8; 7] {
    match c {
        '0' => [14, 17, 19, 21, 25, 17, 14],
        '1' => [4, 12, 4, 4, 4, 4, 14],
        '2' => [14, 17, 1, 2, 4, 8, 31],
        '3' => [31, 2, 4, 2, 1, 17, 14],
        '4' => [2, 6, 10, 18, 31, 2, 2],
        '5' => [31, 16, 30, 1, 1, 17, 14],
        '6' => [6, 8, 16, 30, 17, 17, 14],
        '7' => [31, 1, 2, 4, 8, 8, 8],
        '8' => [14, 17, 17, 14, 17, 17, 14],
        '9' => [14, 17, 17, 15, 1, 2, 12],
        'A' => [14, 17, 17, 31, 17, 17, 17],
        'B' => [30, 17, 17, 30, 17, 17, 30],
        'C' => [14, 17, 16, 16, 16, 17, 14],
        'D' => [28, 18, 17, 17, 17, 18, 28],
        'E' => [31, 16, 16, 30, 16, 16, 31],
        'F' => [31, 16, 16, 30, 16, 16, 16],
        'G' => [14, 17, 16, 23, 17, 17, 15],
        'H' => [17, 17, 17, 31, 17, 17, 17],
        'I' => [14, 4, 4, 4, 4, 4, 14],
        'J' => [7, 2, 2, 2, 2, 18, 12],
        'K' => [17, 18, 20, 24, 20, 18, 17],
        'L' => [16, 16, 16, 16, 16, 16, 31],
        'M' => [17, 27, 21, 21, 17, 17, 17],
        'N' => [17, 17, 25, 21, 19, 17, 17],
        'O' => [14, 17, 17, 17, 17, 17, 14],
        'P' => [30, 17, 17, 30, 16, 16, 16],
        'Q' => [14, 17, 17, 17, 21, 18, 13],
        'R' => [30, 17, 17, 30, 20, 18, 17],
        'S' => [15, 16, 16, 14, 1, 1, 30],
        'T' => [31, 4, 4, 4, 4, 4, 4],
        'U' => [17, 17, 17, 17, 17, 17, 14],
        'V' => [17, 17, 17, 17, 17, 10, 4],
        'W' => [17, 17, 17, 21, 21, 21, 10],
        'X' => [17, 17, 10, 4, 10, 17, 17],
        'Y' => [17, 17, 10, 4, 4, 4, 4],
        'Z' => [31, 1, 2, 4, 8, 16, 31],
        '-' => [0, 0, 0, 31, 0, 0, 0],
        '+' => [0, 4, 4, 31, 4, 4, 0],
        '.' => [0, 0, 0, 0, 0, 12, 12],
        ',' => [0, 0, 0, 0, 12, 4, 8],
        ':' => [0, 12, 12, 0, 12, 12, 0],
        '(' => [2, 4, 8, 8, 8, 4, 2],
        ')' => [8, 4, 2, 2, 2, 4, 8],
        '/' => [1, 1, 2, 4, 8, 16, 16],
        '=' => [0, 0, 31, 0, 31, 0, 0],
        '%' => [24, 25, 2, 4, 8, 19, 3],
        '_' => [0, 0, 0, 0, 0, 0, 31],
        _ => [0; 7],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plot_draws_its_series_inside_the_axes_and_round_ticks_span_the_data() {
        assert_eq!(ticks(0.0, 1.0), vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]);
        let t = ticks(-3.7, 12.2);
        assert!(t[0] <= -3.7 && *t.last().unwrap() >= 12.2 && t.len() <= 12, "{t:?}");
        let red = Rgb([220, 30, 30]);
        let img = line_plot("X ERROR", "T (S)", "MM", &[Series { name: "X".into(), points: (0..50).map(|k| (k as f64 * 0.02, (k as f64 * 0.3).sin())).collect(), colour: red }]);
        let reds: Vec<(u32, u32)> = img.enumerate_pixels().filter(|(_, _, p)| **p == red).map(|(x, y, _)| (x, y)).collect();
        assert!(reds.len() > 300, "{} red pixels", reds.len());
        // Every red pixel but the legend's lies within the plotting area.
        let outside: Vec<_> = reds.iter().filter(|(x, y)| (*x as i32) < LEFT || (*y as i32) > HEIGHT as i32 - BOTTOM).collect();
        assert!(outside.is_empty(), "{outside:?}");
    }
}
