//! Parts on a belt in a colour image (seed 001 §2.4.3, Figure 14): Gaussian blur, HSV
//! segmentation of coloured parts and grey thresholding of metal ones, morphology (opening, then
//! closing), connected regions, and per region its sub-pixel centre, its angle (minimum-area
//! rectangle) and template matching against the part types' top faces to tell them apart.
//!
//! The centre is the region's coverage-weighted centroid: a pixel inside the part counts fully,
//! and one at its edge (or a hole's) by where its value (in the unblurred image) lies between the
//! belt's and the part's top face, so an anti-aliased edge pixel counts as far as the part covers
//! it. A tall part's side walls, lit at a glancing angle, fall below the region's level and
//! count only in the ring. It is the centroid of the top face's material; a type's template knows
//! how far that lies from its outline's centre.
//!
//! Image coordinates: pixel (0, 0) is the centre of the top-left pixel, u right, v down.

use image::{GrayImage, Luma, RgbImage};

use super::fit::min_area_rect;
use super::preprocess::{FOREGROUND, Hsv, StructuringElement, close, gaussian_blur, open, otsu_level, rgb_to_hsv};
use super::{PointPx, VisionError};
use crate::geom::{P2, Polygon};

/// How one class of part is told from the belt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    /// A coloured part: hue within `hue_deg ± width_deg` and saturation at least `min_s`.
    Hue {
        /// The part's hue, degrees.
        hue_deg: f64,
        /// Half the hue window, degrees.
        width_deg: f64,
        /// Least saturation, 0–1.
        min_s: f64,
    },
    /// A metal part: brighter than the belt (Otsu's level on the value channel) and saturated
    /// less than `max_s`.
    Grey {
        /// Most saturation, 0–1.
        max_s: f64,
    },
}

impl Segment {
    /// The hue window around a nominal colour (red, green, blue albedo 0–1): ±`width_deg`, at
    /// least half its saturation.
    pub fn around(rgb: [f64; 3], width_deg: f64) -> Segment {
        let c = rgb.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8);
        let hsv = rgb_to_hsv(c[0], c[1], c[2]);
        Segment::Hue { hue_deg: hsv.h_deg, width_deg, min_s: hsv.s / 2.0 }
    }
}

/// Detection settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectParams {
    /// Gaussian blur before segmentation, σ px.
    pub blur_sigma_px: f64,
    /// Opening (speck removal) element size, px.
    pub open_px: u32,
    /// Closing (gap filling) element size, px.
    pub close_px: u32,
    /// Least region area, px².
    pub min_area_px: usize,
    /// Least brightness of a coloured part's pixel, value 0–1 (the belt is darker).
    pub min_value: f64,
}

impl Default for DetectParams {
    fn default() -> Self {
        DetectParams { blur_sigma_px: 1.0, open_px: 3, close_px: 5, min_area_px: 150, min_value: 0.15 }
    }
}

/// One part-like region of the image.
#[derive(Debug, Clone, PartialEq)]
pub struct Blob {
    /// Which [`Segment`] found it (its index in the list given).
    pub segment: usize,
    /// The top face's material centroid, px.
    pub centroid_px: PointPx,
    /// The minimum-area rectangle's angle of its long side against +u, degrees in (−90, 90].
    pub angle_deg: f64,
    /// The rectangle's long and short sides, px.
    pub size_px: [f64; 2],
    /// Region area, px².
    pub area_px: usize,
    /// The region's bounding box `[u0, v0, u1, v1]` (inclusive), px.
    pub bbox: [u32; 4],
    /// The region's mask over its bounding box, row by row (true: the part's material).
    pub mask: Vec<bool>,
}

impl Blob {
    /// Whether the region's pixel (u, v) belongs to it.
    pub fn contains(&self, u: i64, v: i64) -> bool {
        let [u0, v0, u1, v1] = self.bbox.map(i64::from);
        if u < u0 || v < v0 || u > u1 || v > v1 {
            return false;
        }
        self.mask[((v - v0) * (u1 - u0 + 1) + (u - u0)) as usize]
    }
}

/// A part type's top face as drawn: outline and holes in the part's frame (its outline centre at
/// the origin), m.
#[derive(Debug, Clone, PartialEq)]
pub struct Template {
    /// The outline.
    pub outline: Polygon,
    /// The holes.
    pub holes: Vec<Polygon>,
    /// The material's centroid, m.
    pub centroid_m: P2,
}

impl Template {
    /// A template from the drawing's polygons.
    pub fn new(outline: Polygon, holes: Vec<Polygon>) -> Template {
        let mut area = outline.area().abs();
        let mut moment = outline.centroid().coords * area;
        for h in &holes {
            let a = h.area().abs();
            area -= a;
            moment -= h.centroid().coords * a;
        }
        let centroid_m = if area > 0.0 { P2::from(moment / area) } else { outline.centroid() };
        Template { outline, holes, centroid_m }
    }

    /// Whether a point of the part's frame (m) lies on material.
    pub fn on_material(&self, p: P2) -> bool {
        self.outline.contains(p) && !self.holes.iter().any(|h| h.contains(p))
    }
}

/// A template placed on a blob: where the part's outline centre is and how it is turned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Match {
    /// The outline centre, px.
    pub centre_px: PointPx,
    /// The part's x axis against +u, degrees (turning from +u toward +v).
    pub angle_deg: f64,
    /// Intersection over union of the placed template and the region, 0–1.
    pub score: f64,
}

/// The regions of `image` that each segment finds, fully inside the image (a region touching the
/// border is not yet, or no longer, wholly in view).
pub fn find_blobs(image: &RgbImage, segments: &[Segment], params: &DetectParams) -> Result<Vec<Blob>, VisionError> {
    let (w, h) = image.dimensions();
    if w < 8 || h < 8 {
        return Err(VisionError::ImageTooSmall { width: w, height: h, min_width: 8, min_height: 8 });
    }
    let blurred = blur_rgb(image, params.blur_sigma_px)?;
    let hsv: Vec<Hsv> = blurred.pixels().map(|p| rgb_to_hsv(p[0], p[1], p[2])).collect();
    let value = GrayImage::from_raw(w, h, hsv.iter().map(|c| (c.v * 255.0).round() as u8).collect()).expect("buffer size matches");
    let grey_level = f64::from(otsu_level(&value)) / 255.0;
    let raw_value = GrayImage::from_raw(w, h, image.pixels().map(|p| p[0].max(p[1]).max(p[2])).collect()).expect("buffer size matches");
    let mut out = Vec::new();
    for (k, seg) in segments.iter().enumerate() {
        let raw: Vec<u8> = hsv
            .iter()
            .map(|c| {
                let on = match *seg {
                    Segment::Hue { hue_deg, width_deg, min_s } => {
                        let d = (c.h_deg - hue_deg + 540.0).rem_euclid(360.0) - 180.0;
                        d.abs() <= width_deg && c.s >= min_s && c.v >= params.min_value
                    }
                    Segment::Grey { max_s } => c.s <= max_s && c.v > grey_level.max(params.min_value),
                };
                if on { FOREGROUND } else { 0 }
            })
            .collect();
        let mask = GrayImage::from_raw(w, h, raw).expect("buffer size matches");
        let mask = close(&open(&mask, StructuringElement::Ellipse { width: params.open_px, height: params.open_px })?, StructuringElement::Ellipse { width: params.close_px, height: params.close_px })?;
        for region in regions(&mask) {
            if region.len() < params.min_area_px || region.iter().any(|&(u, v)| u == 0 || v == 0 || u == w - 1 || v == h - 1) {
                continue;
            }
            out.push(blob(k, &region, &raw_value));
        }
    }
    Ok(out)
}

/// Each channel blurred alike.
fn blur_rgb(image: &RgbImage, sigma: f64) -> Result<RgbImage, VisionError> {
    let (w, h) = image.dimensions();
    let channels: Vec<GrayImage> = (0..3)
        .map(|c| gaussian_blur(&GrayImage::from_fn(w, h, |x, y| Luma([image.get_pixel(x, y)[c]])), sigma))
        .collect::<Result<_, _>>()?;
    Ok(RgbImage::from_fn(w, h, |x, y| image::Rgb([0, 1, 2].map(|c| channels[c].get_pixel(x, y)[0]))))
}

/// The 8-connected foreground regions of a binary image, each as its pixels.
fn regions(mask: &GrayImage) -> Vec<Vec<(u32, u32)>> {
    let (w, h) = mask.dimensions();
    let mut seen = vec![false; (w * h) as usize];
    let mut out = Vec::new();
    for start in 0..(w * h) {
        if seen[start as usize] || mask.as_raw()[start as usize] == 0 {
            continue;
        }
        seen[start as usize] = true;
        let mut stack = vec![(start % w, start / w)];
        let mut region = Vec::new();
        while let Some((u, v)) = stack.pop() {
            region.push((u, v));
            for dv in -1i64..=1 {
                for du in -1i64..=1 {
                    let (x, y) = (u as i64 + du, v as i64 + dv);
                    if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                        continue;
                    }
                    let i = (y as u32 * w + x as u32) as usize;
                    if !seen[i] && mask.as_raw()[i] != 0 {
                        seen[i] = true;
                        stack.push((x as u32, y as u32));
                    }
                }
            }
        }
        out.push(region);
    }
    out
}

/// A region's blob: bounding box and mask, the minimum-area rectangle of its pixels, and the
/// coverage-weighted centroid (on `value`, the unblurred value channel) over it and the ring of
/// pixels next to it.
fn blob(segment: usize, region: &[(u32, u32)], value: &GrayImage) -> Blob {
    let (w, h) = value.dimensions();
    let u0 = region.iter().map(|p| p.0).min().unwrap_or(0);
    let v0 = region.iter().map(|p| p.1).min().unwrap_or(0);
    let u1 = region.iter().map(|p| p.0).max().unwrap_or(0);
    let v1 = region.iter().map(|p| p.1).max().unwrap_or(0);
    let bw = (u1 - u0 + 1) as usize;
    let mut mask = vec![false; bw * (v1 - v0 + 1) as usize];
    for &(u, v) in region {
        mask[(v - v0) as usize * bw + (u - u0) as usize] = true;
    }
    let points: Vec<PointPx> = region.iter().map(|&(u, v)| [u as f64, v as f64]).collect();
    let rect = min_area_rect(&points);
    // The top face's level: the median value inside; the belt's: the median of a ring just outside.
    let inside = |u: i64, v: i64| u >= u0 as i64 && v >= v0 as i64 && u <= u1 as i64 && v <= v1 as i64 && mask[(v - v0 as i64) as usize * bw + (u - u0 as i64) as usize];
    let mut top: Vec<f64> = region.iter().map(|&(u, v)| f64::from(value.get_pixel(u, v)[0])).collect();
    let level_top = median_of(&mut top);
    let margin = 1i64;
    let (x0, y0) = ((u0 as i64 - margin - 2).max(0), (v0 as i64 - margin - 2).max(0));
    let (x1, y1) = ((u1 as i64 + margin + 2).min(w as i64 - 1), (v1 as i64 + margin + 2).min(h as i64 - 1));
    let mut ring = Vec::new();
    for y in y0..=y1 {
        for x in x0..=x1 {
            if (x < x0 + 2 || y < y0 + 2 || x > x1 - 2 || y > y1 - 2) && !inside(x, y) {
                ring.push(f64::from(value.get_pixel(x as u32, y as u32)[0]));
            }
        }
    }
    let level_belt = if ring.is_empty() { 0.0 } else { median_of(&mut ring) };
    let span = (level_top - level_belt).max(1.0);
    let coverage = |x: i64, y: i64| (f64::from(value.get_pixel(x as u32, y as u32)[0]) - level_belt) / span;
    let (mut sw, mut su, mut sv) = (0.0, 0.0, 0.0);
    for y in (y0 + 2)..=(y1 - 2) {
        for x in (x0 + 2)..=(x1 - 2) {
            // A pixel whose 3 × 3 neighbourhood lies on the part counts fully (the top face's
            // shading varies across a large part); one at an edge by its coverage.
            let c = coverage(x, y);
            let interior = c >= 0.5 && (-1..=1).all(|dy| (-1..=1).all(|dx| coverage(x + dx, y + dy) >= 0.5));
            let weight = if interior { 1.0 } else { c.clamp(0.0, 1.0) };
            // Only the region and the pixels next to it: a neighbour's edge does not count.
            let near = (-margin..=margin).any(|dy| (-margin..=margin).any(|dx| inside(x + dx, y + dy)));
            if weight > 0.0 && near {
                sw += weight;
                su += weight * x as f64;
                sv += weight * y as f64;
            }
        }
    }
    let centroid_px = if sw > 0.0 { [su / sw, sv / sw] } else { rect.map_or([0.0; 2], |r| r.center) };
    Blob {
        segment,
        centroid_px,
        angle_deg: rect.map_or(0.0, |r| r.angle_deg),
        size_px: rect.map_or([0.0; 2], |r| [r.length, r.width]),
        area_px: region.len(),
        bbox: [u0, v0, u1, v1],
        mask,
    }
}

fn median_of(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { 0.0 } else { v[v.len() / 2] }
}

/// Place `template` on `blob` at `px_per_m` (the image scale at the part's top face), as a camera
/// facing the top face sees it — mirrored: with the part's z toward the camera, the image's v
/// (down) runs against the part's y, so a part turned by `a` maps its point (x, y) to the image
/// offset `scale · (x cos a + y sin a, x sin a − y cos a)` from its origin. Its
/// material centroid on the blob's, turned by each candidate angle (the rectangle's long side as
/// the template's long side, and its opposite; every quarter turn for a square-ish part), and
/// scored by the intersection over union of the two masks. The best placement.
pub fn match_template(blob: &Blob, template: &Template, px_per_m: f64) -> Match {
    let (lo, hi) = template.outline.bounding_box();
    let (tl, tw) = ((hi.x - lo.x).abs(), (hi.y - lo.y).abs());
    let template_long_along_x = tl >= tw;
    let square = (tl - tw).abs() < 0.1 * tl.max(tw);
    let base = if template_long_along_x { blob.angle_deg } else { blob.angle_deg - 90.0 };
    let turns: &[f64] = if square { &[0.0, 90.0, 180.0, 270.0] } else { &[0.0, 180.0] };
    let mut best = Match { centre_px: blob.centroid_px, angle_deg: base, score: -1.0 };
    for t in turns {
        let angle = wrap_deg(base + t);
        let (s, c) = angle.to_radians().sin_cos();
        // The image offset of the material centroid from the outline centre (mirrored, turned,
        // scaled); the centroid on the blob's.
        let off = template.centroid_m;
        let centre = [blob.centroid_px[0] - (c * off.x + s * off.y) * px_per_m, blob.centroid_px[1] - (s * off.x - c * off.y) * px_per_m];
        let score = iou(blob, template, centre, (s, c), px_per_m);
        if score > best.score {
            best = Match { centre_px: centre, angle_deg: angle, score };
        }
    }
    best
}

/// Intersection over union of the blob's mask and the template placed with its origin at
/// `centre` (px), turned by (sin, cos), at `px_per_m`, over the blob's box grown by a quarter.
fn iou(blob: &Blob, template: &Template, centre: PointPx, (s, c): (f64, f64), px_per_m: f64) -> f64 {
    let [u0, v0, u1, v1] = blob.bbox.map(i64::from);
    let grow = ((u1 - u0).max(v1 - v0) / 4).max(2);
    let (mut both, mut either) = (0usize, 0usize);
    for v in (v0 - grow)..=(v1 + grow) {
        for u in (u0 - grow)..=(u1 + grow) {
            let (du, dv) = ((u as f64 - centre[0]) / px_per_m, (v as f64 - centre[1]) / px_per_m);
            let p = P2::new(c * du + s * dv, s * du - c * dv);
            let (a, b) = (template.on_material(p), blob.contains(u, v));
            both += usize::from(a && b);
            either += usize::from(a || b);
        }
    }
    if either == 0 { 0.0 } else { both as f64 / either as f64 }
}

/// An angle in degrees wrapped to (−180, 180].
fn wrap_deg(a: f64) -> f64 {
    let w = a.rem_euclid(360.0);
    if w > 180.0 { w - 360.0 } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A belt image with an anti-aliased coloured square (side `side` px, centre `c`, turned by
    /// `angle` degrees), rendered by 16 × 16 supersampling.
    fn square_scene(c: PointPx, side: f64, angle: f64, colour: [u8; 3]) -> RgbImage {
        let (s, co) = angle.to_radians().sin_cos();
        RgbImage::from_fn(320, 240, |x, y| {
            let mut n = 0;
            for j in 0..16 {
                for i in 0..16 {
                    let (du, dv) = (x as f64 + (i as f64 + 0.5) / 16.0 - 0.5 - c[0], y as f64 + (j as f64 + 0.5) / 16.0 - 0.5 - c[1]);
                    let (px, py) = (co * du + s * dv, -s * du + co * dv);
                    n += usize::from(px.abs() <= side / 2.0 && py.abs() <= side / 2.0);
                }
            }
            let f = n as f64 / 256.0;
            image::Rgb([0, 1, 2].map(|k| (30.0 * (1.0 - f) + colour[k] as f64 * f).round() as u8))
        })
    }

    #[test]
    fn a_red_square_is_found_at_its_centre_within_a_twentieth_of_a_pixel_and_a_green_one_is_not_red() {
        let segments = [Segment::around([0.8, 0.1, 0.1], 20.0), Segment::around([0.1, 0.7, 0.15], 20.0)];
        for (c, angle) in [([100.3, 120.7], 0.0), ([200.55, 90.2], 17.0), ([160.0, 130.0], -33.0)] {
            let img = square_scene(c, 60.0, angle, [200, 30, 30]);
            let blobs = find_blobs(&img, &segments, &DetectParams::default()).unwrap();
            assert_eq!(blobs.len(), 1, "{blobs:?}");
            let b = &blobs[0];
            assert_eq!(b.segment, 0);
            let e = ((b.centroid_px[0] - c[0]).powi(2) + (b.centroid_px[1] - c[1]).powi(2)).sqrt();
            assert!(e < 0.05, "centre {:?} vs {c:?}: {e} px", b.centroid_px);
            let da = (b.angle_deg - angle).rem_euclid(90.0);
            assert!(da.min(90.0 - da) < 1.5, "angle {} vs {angle}", b.angle_deg);
        }
    }

    #[test]
    fn template_matching_tells_a_square_from_a_long_part_and_a_region_on_the_border_is_left_out() {
        let square = Template::new(Polygon::new(vec![P2::new(-0.02, -0.02), P2::new(0.02, -0.02), P2::new(0.02, 0.02), P2::new(-0.02, 0.02)]), vec![]);
        let long = Template::new(Polygon::new(vec![P2::new(-0.04, -0.01), P2::new(0.04, -0.01), P2::new(0.04, 0.01), P2::new(-0.04, 0.01)]), vec![]);
        let img = square_scene([150.0, 120.0], 60.0, 10.0, [200, 30, 30]);
        let seg = [Segment::around([0.8, 0.1, 0.1], 20.0)];
        let b = &find_blobs(&img, &seg, &DetectParams::default()).unwrap()[0];
        let px_per_m = 60.0 / 0.04;
        let (a, l) = (match_template(b, &square, px_per_m), match_template(b, &long, px_per_m));
        assert!(a.score > 0.9 && l.score < 0.6, "square {a:?}, long {l:?}");
        let edge = square_scene([10.0, 120.0], 60.0, 0.0, [200, 30, 30]);
        assert!(find_blobs(&edge, &seg, &DetectParams::default()).unwrap().is_empty());
    }

    #[test]
    fn an_asymmetric_part_is_placed_at_its_outline_centre_and_turned_the_right_way_round() {
        // A 40 mm square with a hole off its centre, seen from above at 1.5 px/mm, turned 30°.
        let square = Polygon::new(vec![P2::new(-0.02, -0.02), P2::new(0.02, -0.02), P2::new(0.02, 0.02), P2::new(-0.02, 0.02)]);
        let hole = Polygon::new((0..24).map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 24.0;
            P2::new(0.01 + 0.005 * a.cos(), 0.006 + 0.005 * a.sin())
        }).collect());
        let t = Template::new(square, vec![hole]);
        let (centre, angle, scale) = ([160.4, 118.8], 30.0f64, 1500.0);
        let (s, c) = angle.to_radians().sin_cos();
        let img = RgbImage::from_fn(320, 240, |x, y| {
            let mut n = 0;
            for j in 0..8 {
                for i in 0..8 {
                    let (du, dv) = ((x as f64 + (i as f64 + 0.5) / 8.0 - 0.5 - centre[0]) / scale, (y as f64 + (j as f64 + 0.5) / 8.0 - 0.5 - centre[1]) / scale);
                    n += usize::from(t.on_material(P2::new(c * du + s * dv, s * du - c * dv)));
                }
            }
            let f = n as f64 / 64.0;
            image::Rgb([(30.0 + 170.0 * f) as u8; 3])
        });
        let b = &find_blobs(&img, &[Segment::Grey { max_s: 0.2 }], &DetectParams::default()).unwrap()[0];
        let m = match_template(b, &t, scale);
        let e = ((m.centre_px[0] - centre[0]).powi(2) + (m.centre_px[1] - centre[1]).powi(2)).sqrt();
        assert!(e < 0.1, "{m:?}: {e} px off");
        let da = (m.angle_deg - angle + 540.0).rem_euclid(360.0) - 180.0;
        assert!(da.abs() < 1.5, "{m:?}");
    }
}
