//! Contours with hierarchy (imageproc's Suzuki–Abe border following), polygon measures, and the
//! sub-pixel refinement of a traced border onto the grey-level edge. Coordinates: pixel (0, 0) is
//! the centre of the top-left pixel, u right, v down.

use image::GrayImage;
use imageproc::contours::BorderType;

use super::PointPx;

/// A traced border of an 8-connected foreground region.
#[derive(Debug, Clone, PartialEq)]
pub struct Contour {
    /// Border pixels (all inside the foreground), in tracing order.
    pub points: Vec<[i32; 2]>,
    /// `true` for the border of a background hole inside a region, `false` for an outer border.
    pub is_hole: bool,
    /// Index of the enclosing border in the list returned by [`find_contours`].
    pub parent: Option<usize>,
}

impl Contour {
    /// The border pixels as float points.
    pub fn points_px(&self) -> Vec<PointPx> {
        self.points.iter().map(|p| [p[0] as f64, p[1] as f64]).collect()
    }
}

/// All borders of the non-zero regions of a binary image, with their hierarchy.
pub fn find_contours(binary: &GrayImage) -> Vec<Contour> {
    imageproc::contours::find_contours::<i32>(binary)
        .into_iter()
        .map(|c| Contour {
            points: c.points.iter().map(|p| [p.x, p.y]).collect(),
            is_hole: c.border_type == BorderType::Hole,
            parent: c.parent,
        })
        .collect()
}

/// Signed area of a closed polygon (shoelace), px²; positive when the vertices run clockwise on
/// screen (counter-clockwise in (u, v) axes with v down).
pub fn polygon_signed_area(poly: &[PointPx]) -> f64 {
    let n = poly.len();
    (0..n).map(|i| {
        let (p, q) = (poly[i], poly[(i + 1) % n]);
        p[0] * q[1] - q[0] * p[1]
    }).sum::<f64>() / 2.0
}

/// Area of a closed polygon, px².
pub fn polygon_area(poly: &[PointPx]) -> f64 {
    polygon_signed_area(poly).abs()
}

/// Perimeter of a closed polygon, px.
pub fn polygon_perimeter(poly: &[PointPx]) -> f64 {
    let n = poly.len();
    (0..n).map(|i| {
        let (p, q) = (poly[i], poly[(i + 1) % n]);
        (q[0] - p[0]).hypot(q[1] - p[1])
    }).sum()
}

/// Area centroid of a closed polygon; `None` for a zero-area polygon.
pub fn polygon_centroid(poly: &[PointPx]) -> Option<PointPx> {
    let a = polygon_signed_area(poly);
    if a.abs() < 1e-12 {
        return None;
    }
    let n = poly.len();
    let (mut cx, mut cy) = (0.0, 0.0);
    for i in 0..n {
        let (p, q) = (poly[i], poly[(i + 1) % n]);
        let cross = p[0] * q[1] - q[0] * p[1];
        cx += (p[0] + q[0]) * cross;
        cy += (p[1] + q[1]) * cross;
    }
    Some([cx / (6.0 * a), cy / (6.0 * a)])
}

/// Bilinear sample of an 8-bit image at a sub-pixel position (borders clamped).
pub fn sample_bilinear(img: &GrayImage, p: PointPx) -> f64 {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let (x0, y0) = (p[0].floor(), p[1].floor());
    let (fx, fy) = (p[0] - x0, p[1] - y0);
    let at = |x: i64, y: i64| img.as_raw()[(y.clamp(0, h - 1) * w + x.clamp(0, w - 1)) as usize] as f64;
    let (x0, y0) = (x0 as i64, y0 as i64);
    let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
    let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
    top * (1.0 - fy) + bottom * fy
}

/// Unit normals of a closed traced border from the chord between the points `span` steps before
/// and after each point, pointing to the right of the tracing direction in (u, v) axes.
fn border_normals(points: &[PointPx], span: usize) -> Vec<[f64; 2]> {
    let n = points.len();
    (0..n).map(|i| {
        let (a, b) = (points[(i + n - span % n) % n], points[(i + span) % n]);
        let (tx, ty) = (b[0] - a[0], b[1] - a[1]);
        let len = tx.hypot(ty).max(1e-12);
        [-ty / len, tx / len]
    }).collect()
}

/// Grey levels on the two sides of an edge, estimated as medians of samples taken `offset` px
/// either side of a traced border along its normals. Returns (level on the normal's side, level on
/// the other side).
pub fn border_levels(img: &GrayImage, border: &[PointPx], offset: f64) -> (f64, f64) {
    let normals = border_normals(border, 2);
    let mut plus = Vec::with_capacity(border.len());
    let mut minus = Vec::with_capacity(border.len());
    for (p, n) in border.iter().zip(&normals) {
        plus.push(sample_bilinear(img, [p[0] + offset * n[0], p[1] + offset * n[1]]));
        minus.push(sample_bilinear(img, [p[0] - offset * n[0], p[1] - offset * n[1]]));
    }
    (median(&mut plus), median(&mut minus))
}

/// Median of a non-empty slice (the slice is reordered); NaN for an empty one.
pub fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

/// Moves each point of a traced closed border onto the sub-pixel crossing of the grey level
/// `level` along the border normal (searched within ±`reach` px, bilinear sampling every 0.25 px,
/// crossing nearest to the traced point, linear interpolation). Points whose normal profile does
/// not cross `level` are dropped. The result is a closed polygon in the tracing order.
pub fn refine_border(img: &GrayImage, border: &[PointPx], level: f64, reach: f64) -> Vec<PointPx> {
    const STEP: f64 = 0.25;
    let normals = border_normals(border, 2);
    let steps = (reach / STEP).round() as i64;
    let mut out = Vec::with_capacity(border.len());
    let mut profile = Vec::with_capacity(2 * steps as usize + 1);
    for (p, n) in border.iter().zip(&normals) {
        profile.clear();
        profile.extend((-steps..=steps).map(|k| {
            let t = k as f64 * STEP;
            sample_bilinear(img, [p[0] + t * n[0], p[1] + t * n[1]]) - level
        }));
        let mut best: Option<f64> = None;
        for k in 0..profile.len() - 1 {
            let (a, b) = (profile[k], profile[k + 1]);
            if (a <= 0.0) != (b <= 0.0) {
                let t = ((k as i64 - steps) as f64 + a / (a - b)) * STEP;
                if best.is_none_or(|bt| t.abs() < bt.abs()) {
                    best = Some(t);
                }
            }
        }
        if let Some(t) = best {
            out.push([p[0] + t * n[0], p[1] + t * n[1]]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hierarchy_marks_holes_with_their_parent() {
        let img = GrayImage::from_fn(20, 20, |x, y| {
            let ring = (2..18).contains(&x) && (2..18).contains(&y) && !((7..12).contains(&x) && (7..12).contains(&y));
            image::Luma([if ring { 255 } else { 0 }])
        });
        let cs = find_contours(&img);
        assert_eq!(cs.len(), 2);
        assert!(!cs[0].is_hole && cs[1].is_hole && cs[1].parent == Some(0));
    }

    #[test]
    fn polygon_measures_of_a_square() {
        let sq = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]];
        assert_eq!(polygon_area(&sq), 16.0);
        assert_eq!(polygon_perimeter(&sq), 16.0);
        assert_eq!(polygon_centroid(&sq), Some([2.0, 2.0]));
    }

    #[test]
    fn refine_border_finds_a_vertical_step_edge() {
        // Columns 0..=9 bright, 10.. dark, column 10 half covered: the edge is at u = 9.5 + 0.5.
        let img = GrayImage::from_fn(30, 20, |x, _| image::Luma([if x < 10 { 200 } else if x == 10 { 120 } else { 40 }]));
        let border: Vec<PointPx> = (2..18).map(|v| [9.0, v as f64]).collect();
        let refined = refine_border(&img, &border, 120.0, 3.0);
        assert_eq!(refined.len(), border.len());
        for p in refined {
            assert!((p[0] - 10.0).abs() < 1e-9, "{p:?}");
        }
    }
}
