//! Contours with hierarchy (imageproc's Suzuki–Abe border following), polygon measures, and the
//! sub-pixel refinement of a traced border onto the grey-level edge. Coordinates: pixel (0, 0) is
//! the centre of the top-left pixel, u right, v down.

use image::GrayImage;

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

/// All borders of the non-zero regions of a binary image, with their hierarchy (Suzuki–Abe
/// border following, the same algorithm and output order as `imageproc::contours::find_contours`,
/// on a zero-padded copy so the inner loops need no bounds checks; pixels outside the image are
/// background).
pub fn find_contours(binary: &GrayImage) -> Vec<Contour> {
    let (w, h) = (binary.width() as usize, binary.height() as usize);
    let stride = w + 2;
    let mut f = vec![0i32; stride * (h + 2)];
    for (y, row) in binary.as_raw().chunks_exact(w.max(1)).enumerate().take(h) {
        for (dst, &p) in f[(y + 1) * stride + 1..(y + 1) * stride + 1 + w].iter_mut().zip(row) {
            *dst = (p != 0) as i32;
        }
    }
    // Neighbour offsets clockwise on screen, starting west: w, nw, n, ne, e, se, s, sw.
    let s = stride as isize;
    let dirs: [isize; 8] = [-1, -s - 1, -s, -s + 1, 1, s + 1, s, s - 1];
    const EAST: usize = 4;
    let direction_of = |from: usize, to: usize| dirs.iter().position(|&d| d == to as isize - from as isize).expect("8-neighbour");
    let point = |i: usize| [(i % stride) as i32 - 1, (i / stride) as i32 - 1];
    let mut contours: Vec<Contour> = Vec::new();
    let mut nbd = 1i32;
    for y in 1..=h {
        let mut lnbd = 1i32;
        for i in y * stride + 1..y * stride + 1 + w {
            let v = f[i];
            if v == 0 {
                continue;
            }
            let start = if v == 1 && f[i - 1] == 0 {
                Some((i - 1, false))
            } else if v > 0 && f[i + 1] == 0 && i % stride != w {
                if v > 1 {
                    lnbd = v;
                }
                Some((i + 1, true))
            } else {
                None
            };
            if let Some((adjacent, is_hole)) = start {
                nbd += 1;
                let parent = if lnbd > 1 {
                    let index = (lnbd - 2) as usize;
                    if is_hole != contours[index].is_hole { Some(index) } else { contours[index].parent }
                } else {
                    None
                };
                let mut points = Vec::new();
                let d0 = direction_of(i, adjacent);
                let first = (0..8).map(|k| (d0 + k) % 8).map(|d| (i as isize + dirs[d]) as usize).find(|&j| f[j] != 0);
                match first {
                    Some(pos1) => {
                        let (mut pos2, mut pos3) = (pos1, i);
                        loop {
                            points.push(point(pos3));
                            let back = direction_of(pos3, pos2);
                            let mut east_examined = false;
                            let mut pos4 = pos2;
                            for k in 1..=8 {
                                let d = (back + 8 - k) % 8;
                                let j = (pos3 as isize + dirs[d]) as usize;
                                if f[j] != 0 {
                                    pos4 = j;
                                    break;
                                }
                                east_examined |= d == EAST;
                            }
                            let last_column = pos3 % stride == w;
                            if east_examined || last_column {
                                f[pos3] = -nbd;
                            } else if f[pos3] == 1 {
                                f[pos3] = nbd;
                            }
                            if pos4 == i && pos3 == pos1 {
                                break;
                            }
                            pos2 = pos3;
                            pos3 = pos4;
                        }
                    }
                    None => {
                        points.push(point(i));
                        f[i] = -nbd;
                    }
                }
                contours.push(Contour { points, is_hole, parent });
            }
            if f[i] != 1 {
                lnbd = f[i].abs();
            }
        }
    }
    contours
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
        // A region filling the whole image still has its outer border (imageproc misses it).
        let full = find_contours(&GrayImage::from_pixel(6, 4, image::Luma([255])));
        assert_eq!(full.len(), 1);
        assert_eq!(full[0].points.len(), 2 * (6 + 4) - 4);
    }

    #[test]
    fn contours_match_imageproc_on_random_images() {
        use imageproc::contours::BorderType;
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        for case in 0..200 {
            // imageproc starts no outer border in column 0, so regions keep off the image border.
            let (w, h) = (rng.random_range(1..40u32), rng.random_range(1..40u32));
            let density = rng.random_range(0.2..0.8);
            let img = GrayImage::from_fn(w, h, |x, y| {
                let border = x == 0 || y == 0 || x + 1 == w || y + 1 == h;
                image::Luma([if !border && rng.random_bool(density) { 255 } else { 0 }])
            });
            let ours = find_contours(&img);
            let reference = imageproc::contours::find_contours::<i32>(&img);
            assert_eq!(ours.len(), reference.len(), "case {case}");
            for (a, b) in ours.iter().zip(&reference) {
                assert_eq!(a.is_hole, b.border_type == BorderType::Hole, "case {case}");
                assert_eq!(a.parent, b.parent, "case {case}");
                assert_eq!(a.points, b.points.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(), "case {case}");
            }
        }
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
