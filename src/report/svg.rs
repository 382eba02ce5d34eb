//! Small inline SVG charts written by hand: histograms, scatter plots and category lines, each a
//! self-contained `<svg>` element with axes, ticks and labels.

use std::fmt::Write as _;

use super::escape;

const W: f64 = 380.0;
const H: f64 = 260.0;
const LEFT: f64 = 56.0;
const RIGHT: f64 = 14.0;
const TOP: f64 = 28.0;
const BOTTOM: f64 = 44.0;
const OK: &str = "#2e7d32";
const FAIL: &str = "#c62828";

/// About five round tick values covering `[lo, hi]`.
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].into_iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + step * 1e-9 {
        out.push(if t.abs() < step * 1e-9 { 0.0 } else { t });
        t += step;
    }
    out
}

/// The range of values, widened when empty or flat.
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi - lo < 1e-12 {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo, hi)
    }
}

/// A plot area with data ranges; maps data to pixels.
struct Frame {
    x: (f64, f64),
    y: (f64, f64),
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        LEFT + (x - self.x.0) / (self.x.1 - self.x.0) * (W - LEFT - RIGHT)
    }

    fn py(&self, y: f64) -> f64 {
        H - BOTTOM - (y - self.y.0) / (self.y.1 - self.y.0) * (H - TOP - BOTTOM)
    }

    /// Open the `<svg>` with its title, axes, y ticks and (unless `x_ticks` is false) x ticks.
    fn open(&self, title: &str, xlabel: &str, ylabel: &str, x_ticks: bool) -> String {
        let mut s = format!("<svg class=\"plot\" xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{H}\" viewBox=\"0 0 {W} {H}\" font-family=\"sans-serif\" font-size=\"10\">");
        write!(s, "<title>{0}</title><text x=\"{1}\" y=\"16\" text-anchor=\"middle\" font-size=\"12\" font-weight=\"bold\">{0}</text>", escape(title), W / 2.0).unwrap();
        let (x0, x1, y0, y1) = (LEFT, W - RIGHT, H - BOTTOM, TOP);
        write!(s, "<path d=\"M{x0} {y1}V{y0}H{x1}\" fill=\"none\" stroke=\"#333\"/>").unwrap();
        for t in ticks(self.y.0, self.y.1) {
            let y = self.py(t);
            write!(s, "<path d=\"M{x0} {y:.1}h-4\" stroke=\"#333\"/><path d=\"M{x0} {y:.1}H{x1}\" stroke=\"#eee\"/><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>", x0 - 6.0, y + 3.0, fmt_tick(t)).unwrap();
        }
        if x_ticks {
            for t in ticks(self.x.0, self.x.1) {
                let x = self.px(t);
                write!(s, "<path d=\"M{x:.1} {y0}v4\" stroke=\"#333\"/><text x=\"{x:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>", y0 + 15.0, fmt_tick(t)).unwrap();
            }
        }
        write!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>", (x0 + x1) / 2.0, H - 8.0, escape(xlabel)).unwrap();
        write!(s, "<text transform=\"translate(14 {}) rotate(-90)\" text-anchor=\"middle\">{}</text>", (y0 + y1) / 2.0, escape(ylabel)).unwrap();
        s
    }
}

fn fmt_tick(t: f64) -> String {
    let s = format!("{t:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// A histogram of `values` in `bins` equal bins.
pub fn histogram(title: &str, xlabel: &str, values: &[f64], bins: usize) -> String {
    let (lo, hi) = range(values.iter().copied());
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0u32; bins];
    for v in values.iter().filter(|v| v.is_finite()) {
        counts[(((v - lo) / width) as usize).min(bins - 1)] += 1;
    }
    let top = f64::from(counts.iter().copied().max().unwrap_or(0).max(1));
    let f = Frame { x: (lo, hi), y: (0.0, top) };
    let mut s = f.open(title, xlabel, "trials", true);
    for (i, &c) in counts.iter().enumerate() {
        let (x0, x1) = (f.px(lo + i as f64 * width), f.px(lo + (i + 1) as f64 * width));
        let y = f.py(f64::from(c));
        write!(s, "<rect class=\"bar\" x=\"{x0:.1}\" y=\"{y:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#1565c0\" stroke=\"#fff\" stroke-width=\"0.5\"/>", (x1 - x0).max(0.5), f.py(0.0) - y).unwrap();
    }
    if values.is_empty() {
        write!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">no data</text>", W / 2.0, H / 2.0).unwrap();
    }
    s + "</svg>"
}

/// A scatter plot of `(x, y, success)` points, successes green and failures red.
pub fn scatter(title: &str, xlabel: &str, ylabel: &str, points: &[(f64, f64, bool)]) -> String {
    let (x0, x1) = range(points.iter().map(|p| p.0));
    let (_, y1) = range(points.iter().map(|p| p.1).chain([0.0]));
    let f = Frame { x: (x0, x1), y: (0.0, y1) };
    let mut s = f.open(title, xlabel, ylabel, true);
    for &(x, y, ok) in points.iter().filter(|p| p.0.is_finite() && p.1.is_finite()) {
        write!(s, "<circle class=\"dot\" cx=\"{:.1}\" cy=\"{:.1}\" r=\"2.2\" fill=\"{}\" fill-opacity=\"0.6\"/>", f.px(x), f.py(y), if ok { OK } else { FAIL }).unwrap();
    }
    s + "</svg>"
}

/// A line through one value per category (e.g. success rate per value of a swept key), the
/// categories evenly spaced in the order given.
pub fn category_line(title: &str, xlabel: &str, ylabel: &str, categories: &[String], values: &[f64], y_range: (f64, f64)) -> String {
    let n = categories.len().max(1);
    let f = Frame { x: (-0.5, n as f64 - 0.5), y: y_range };
    let mut s = f.open(title, xlabel, ylabel, false);
    let pts: Vec<String> = values.iter().enumerate().map(|(i, v)| format!("{:.1},{:.1}", f.px(i as f64), f.py(*v))).collect();
    write!(s, "<polyline points=\"{}\" fill=\"none\" stroke=\"#1565c0\" stroke-width=\"1.5\"/>", pts.join(" ")).unwrap();
    for (i, (c, v)) in categories.iter().zip(values).enumerate() {
        let x = f.px(i as f64);
        write!(s, "<circle class=\"dot\" cx=\"{x:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"#1565c0\"/><text x=\"{x:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>", f.py(*v), H - BOTTOM + 15.0, escape(c)).unwrap();
    }
    s + "</svg>"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_steps_inside_the_range() {
        assert_eq!(ticks(-0.37, 1.9), [0.0, 0.5, 1.0, 1.5]);
        assert_eq!(ticks(0.0, 1.0).iter().map(|&t| fmt_tick(t)).collect::<Vec<_>>(), ["0", "0.2", "0.4", "0.6", "0.8", "1"]);
    }
}
