//! Synthetic test scenes with exactly known truth, for tests, benches and accuracy examples: a
//! bright frame — a rounded rectangle, or any simple polygon (notches, a tab, a slit) — with
//! circular, slot and rectangular holes on a darker background, anti-aliased by 8×8
//! supersampling of each edge pixel (pixel value = area coverage blend), plus seeded Gaussian
//! sensor noise. Pixel (i, j) covers [i − ½, i + ½] × [j − ½, j + ½], so (0, 0) is the centre of
//! the top-left pixel. A scene's frame model (outline and holes in frame-local mm, y up) and its
//! true pose come with it ([`FrameScene::outline_mm`], [`FrameScene::holes_mm`],
//! [`FrameScene::pose`]).

use image::GrayImage;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::fit::RotatedRect;
use super::register::FramePose;
use super::PointPx;
use crate::geom::{P2, Polygon, Shape};

/// A hole in the frame's own axes (x along the long side, y along the short side, origin at the
/// frame centre), px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HoleShape {
    /// A circle.
    Circle {
        /// Centre in frame axes, px.
        center: PointPx,
        /// Radius, px.
        radius: f64,
    },
    /// A slot (stadium): all points within `radius` of the segment `a`–`b`.
    Slot {
        /// Segment start in frame axes, px.
        a: PointPx,
        /// Segment end in frame axes, px.
        b: PointPx,
        /// Half-width, px.
        radius: f64,
    },
    /// An axis-aligned (in frame axes) rectangle.
    Rect {
        /// Centre in frame axes, px.
        center: PointPx,
        /// Half extents along x and y, px.
        half: [f64; 2],
    },
}

/// A frame on a background, in image px.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameScene {
    /// Image size (width, height), px.
    pub size: (u32, u32),
    /// The frame's pose and rounded rectangle: the centre is the frame's origin, the angle its
    /// +x axis (image sense), length and width the rounded rectangle's (unused with `outline`).
    pub frame: RotatedRect,
    /// Corner radius of the rounded rectangle, px.
    pub corner_radius: f64,
    /// A polygon outline in frame axes (x along the frame, y as the holes'), px, in place of the
    /// rounded rectangle.
    pub outline: Option<Vec<PointPx>>,
    /// Holes in frame axes.
    pub holes: Vec<HoleShape>,
    /// Grey level of the frame.
    pub frame_level: f64,
    /// Grey level of the background (also seen through the holes).
    pub background_level: f64,
    /// Standard deviation of the additive Gaussian noise, grey levels.
    pub noise_sigma: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl FrameScene {
    /// Image position of a point given in frame axes.
    pub fn to_image(&self, p: PointPx) -> PointPx {
        let a = self.frame.angle_deg.to_radians();
        let (c, s) = (a.cos(), a.sin());
        [self.frame.center[0] + c * p[0] - s * p[1], self.frame.center[1] + s * p[0] + c * p[1]]
    }

    /// Frame-axes position of an image point.
    pub fn to_frame(&self, p: PointPx) -> PointPx {
        let a = self.frame.angle_deg.to_radians();
        let (c, s) = (a.cos(), a.sin());
        let (dx, dy) = (p[0] - self.frame.center[0], p[1] - self.frame.center[1]);
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// Signed distance (negative inside the metal) at an image point.
    fn metal_distance(&self, p: PointPx, outline: Option<&Shape>) -> f64 {
        let q = self.to_frame(p);
        let outer = match outline {
            Some(shape) => shape.signed_distance(P2::new(q[0], q[1])),
            None => {
                let r = self.corner_radius;
                let (hx, hy) = (self.frame.length / 2.0 - r, self.frame.width / 2.0 - r);
                let (qx, qy) = (q[0].abs() - hx, q[1].abs() - hy);
                qx.max(0.0).hypot(qy.max(0.0)) + qx.max(qy).min(0.0) - r
            }
        };
        let hole = self.holes.iter().map(|h| hole_distance(h, q)).fold(f64::INFINITY, f64::min);
        outer.max(-hole)
    }

    /// Renders the scene: exact coverage blend at 8×8 samples on edge pixels, then noise, rounded
    /// and clamped to 0..=255.
    pub fn render(&self) -> GrayImage {
        const SS: usize = 8;
        let (w, h) = self.size;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let noise = Normal::new(0.0, self.noise_sigma.max(0.0)).expect("finite sigma");
        let outline = self.outline.as_ref().map(|pts| Shape::Polygon(Polygon::new(pts.iter().map(|p| P2::new(p[0], p[1])).collect())));
        let reach = match &self.outline {
            Some(pts) => pts.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max),
            None => self.frame.length.hypot(self.frame.width) / 2.0,
        } + 2.0;
        let mut out = GrayImage::new(w, h);
        for j in 0..h {
            for i in 0..w {
                let p = [i as f64, j as f64];
                let far = (p[0] - self.frame.center[0]).hypot(p[1] - self.frame.center[1]) > reach;
                let coverage = if far {
                    0.0
                } else {
                    let d = self.metal_distance(p, outline.as_ref());
                    if d > 0.75 {
                        0.0
                    } else if d < -0.75 {
                        1.0
                    } else {
                        let mut inside = 0;
                        for sy in 0..SS {
                            for sx in 0..SS {
                                let s = [p[0] - 0.5 + (sx as f64 + 0.5) / SS as f64, p[1] - 0.5 + (sy as f64 + 0.5) / SS as f64];
                                if self.metal_distance(s, outline.as_ref()) < 0.0 {
                                    inside += 1;
                                }
                            }
                        }
                        inside as f64 / (SS * SS) as f64
                    }
                };
                let n = if self.noise_sigma > 0.0 { noise.sample(&mut rng) } else { 0.0 };
                let value = self.background_level + coverage * (self.frame_level - self.background_level) + n;
                out.put_pixel(i, j, image::Luma([value.round().clamp(0.0, 255.0) as u8]));
            }
        }
        out
    }

    /// True circle (centre in image px, radius) of every circular hole, in the order given.
    pub fn circle_truth(&self) -> Vec<(PointPx, f64)> {
        self.holes
            .iter()
            .filter_map(|h| match h {
                HoleShape::Circle { center, radius } => Some((self.to_image(*center), *radius)),
                _ => None,
            })
            .collect()
    }
}

impl FrameScene {
    /// The frame's outline in frame axes, px (the polygon, or the rounded rectangle with its
    /// corners tessellated to a chord error of 0.01 px).
    fn outline_px(&self) -> Vec<PointPx> {
        match &self.outline {
            Some(pts) => pts.clone(),
            None => Shape::Rect { center: P2::origin(), size: [self.frame.length, self.frame.width], angle: 0.0, corner_radius: self.corner_radius }
                .to_polygon(0.01)
                .points
                .iter()
                .map(|p| [p.x, p.y])
                .collect(),
        }
    }

    /// The scene's frame model: its outline in frame-local mm (y up) at `mm_per_px`.
    pub fn outline_mm(&self, mm_per_px: f64) -> Polygon {
        Polygon::new(self.outline_px().iter().map(|p| P2::new(p[0] * mm_per_px, -p[1] * mm_per_px)).collect())
    }

    /// The scene's frame model: its holes in frame-local mm (y up) at `mm_per_px`, tessellated to
    /// a chord error of 0.01 px.
    pub fn holes_mm(&self, mm_per_px: f64) -> Vec<Polygon> {
        let shape = |h: &HoleShape| match *h {
            HoleShape::Circle { center, radius } => Shape::Circle { center: P2::new(center[0], center[1]), radius },
            HoleShape::Slot { a, b, radius } => {
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                Shape::Slot { center: P2::new((a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0), length: dx.hypot(dy) + 2.0 * radius, width: 2.0 * radius, angle: dy.atan2(dx) }
            }
            HoleShape::Rect { center, half } => Shape::Rect { center: P2::new(center[0], center[1]), size: [2.0 * half[0], 2.0 * half[1]], angle: 0.0, corner_radius: 0.0 },
        };
        self.holes
            .iter()
            .map(|h| Polygon::new(shape(h).to_polygon(0.01).points.iter().map(|p| P2::new(p.x * mm_per_px, -p.y * mm_per_px)).collect()))
            .collect()
    }

    /// The scene's frame model as a frame-model file (TOML: the outline and holes as polygons,
    /// frame-local mm at `mm_per_px`), named `name`.
    pub fn model_file(&self, name: &str, mm_per_px: f64) -> String {
        let points = |p: &Polygon| p.points.iter().map(|q| format!("[{}, {}]", q.x, q.y)).collect::<Vec<_>>().join(", ");
        let mut text = format!("name = \"{name}\"\nthickness_mm = 1.5\n\n[outline]\nkind = \"polygon\"\npoints_mm = [{}]\n", points(&self.outline_mm(mm_per_px)));
        for hole in self.holes_mm(mm_per_px) {
            text += &format!("\n[[holes]]\nkind = \"polygon\"\npoints_mm = [{}]\n", points(&hole));
        }
        text
    }

    /// The frame's true pose for a model at `mm_per_px`.
    pub fn pose(&self, mm_per_px: f64) -> FramePose {
        FramePose { origin_px: self.frame.center, axis_deg: self.frame.angle_deg, px_per_mm: 1.0 / mm_per_px }
    }

    /// The same frame scaled by `k` about its origin on a `size` image, placed so that the mark
    /// point p4 (its outline's bounding-rectangle corner at max x and max y of frame axes, the
    /// lower-right one of a frame lying square) is at `mark`.
    pub fn zoomed(&self, k: f64, size: (u32, u32), mark: PointPx) -> FrameScene {
        let mut scene = self.clone();
        scene.size = size;
        scene.frame.length *= k;
        scene.frame.width *= k;
        scene.corner_radius *= k;
        let sc = |p: PointPx| [p[0] * k, p[1] * k];
        scene.outline = self.outline.as_ref().map(|pts| pts.iter().map(|&p| sc(p)).collect());
        for h in &mut scene.holes {
            *h = match *h {
                HoleShape::Circle { center, radius } => HoleShape::Circle { center: sc(center), radius: radius * k },
                HoleShape::Slot { a, b, radius } => HoleShape::Slot { a: sc(a), b: sc(b), radius: radius * k },
                HoleShape::Rect { center, half } => HoleShape::Rect { center: sc(center), half: sc(half) },
            };
        }
        let corner = scene.outline_px().iter().fold([f64::NEG_INFINITY; 2], |m, p| [m[0].max(p[0]), m[1].max(p[1])]);
        scene.frame.center = [0.0, 0.0];
        let offset = scene.to_image(corner);
        scene.frame.center = [mark[0] - offset[0], mark[1] - offset[1]];
        scene
    }
}

/// Signed distance to a hole in frame axes (negative inside the hole).
fn hole_distance(hole: &HoleShape, q: PointPx) -> f64 {
    match *hole {
        HoleShape::Circle { center, radius } => (q[0] - center[0]).hypot(q[1] - center[1]) - radius,
        HoleShape::Slot { a, b, radius } => {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let t = (((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / (dx * dx + dy * dy).max(1e-12)).clamp(0.0, 1.0);
            (q[0] - a[0] - t * dx).hypot(q[1] - a[1] - t * dy) - radius
        }
        HoleShape::Rect { center, half } => {
            let (qx, qy) = ((q[0] - center[0]).abs() - half[0], (q[1] - center[1]).abs() - half[1]);
            qx.max(0.0).hypot(qy.max(0.0)) + qx.max(qy).min(0.0)
        }
    }
}

/// A phone mid-frame scene as the offline camera sees it: a 1720×840 px frame with corner radius
/// 71 px, nine circular holes of radius 4–30 px, two slots and a camera window, on a 2592×1944
/// image, at the given pose.
pub fn offline_scene(center: PointPx, angle_deg: f64, noise_sigma: f64, seed: u64) -> FrameScene {
    let circle = |x: f64, y: f64, r: f64| HoleShape::Circle { center: [x, y], radius: r };
    FrameScene {
        size: (2592, 1944),
        frame: RotatedRect { center, angle_deg, length: 1720.0, width: 840.0 },
        corner_radius: 71.0,
        outline: None,
        holes: vec![
            circle(-700.3, -300.2, 28.0),
            circle(-640.7, -298.9, 12.0),
            circle(-700.1, -230.6, 6.0),
            circle(-300.4, 250.3, 20.0),
            circle(0.2, 0.0, 24.5),
            circle(250.6, -200.1, 9.0),
            circle(500.5, 150.8, 16.0),
            circle(760.2, 330.7, 4.0),
            circle(780.9, -330.3, 30.0),
            HoleShape::Slot { a: [-200.0, -300.0], b: [100.0, -300.0], radius: 10.0 },
            HoleShape::Slot { a: [300.0, 100.0], b: [300.0, 300.0], radius: 7.0 },
            HoleShape::Rect { center: [-450.0, 0.0], half: [60.0, 120.0] },
        ],
        frame_level: 200.0,
        background_level: 60.0,
        noise_sigma,
        seed,
    }
}

/// Offline camera pixel size of the synthetic cell, mm/px (seed 000 Table 8).
pub const OFFLINE_MM_PER_PX: f64 = 0.08436;
/// Online camera pixel size of the synthetic cell, mm/px (6.9 µm pixels, 50 mm lens, ~290 mm away).
pub const ONLINE_MM_PER_PX: f64 = 0.04;

/// The frame of [`offline_scene`] as the online camera sees it: 720×540 px at
/// [`ONLINE_MM_PER_PX`], placed so that its lower-right corner p4 (of the bounding rectangle) is at
/// `mark` and its bottom side p1→p4 points along `angle_deg`.
pub fn online_scene(mark: PointPx, angle_deg: f64, noise_sigma: f64, seed: u64) -> FrameScene {
    offline_scene([0.0, 0.0], angle_deg, noise_sigma, seed).zoomed(OFFLINE_MM_PER_PX / ONLINE_MM_PER_PX, (720, 540), mark)
}

/// The twin cell's online pixel size, mm/px (6.9 µm pixels, 50 mm lens, 1775 mm away): the
/// whole frame is in view.
pub const CELL_ONLINE_MM_PER_PX: f64 = 0.245;

/// A non-convex version of [`offline_scene`]'s frame (same holes, same 1720 × 840 px body): 60 px
/// chamfered corners, two notches in its top side (20 and 18 px deep) and one in its bottom side
/// (22 px), a 24 px tab on its right end, a 24 px notch in its left end, and a 6 px slit 40 px
/// deep into its top side near the left end (an antenna break). Its outline's bounding rectangle
/// is not centred on the frame's origin.
pub fn notched_offline_scene(center: PointPx, angle_deg: f64, noise_sigma: f64, seed: u64) -> FrameScene {
    let (hx, hy, c) = (860.0, 420.0, 60.0);
    // Counter-clockwise on screen is clockwise in these y-down axes: start at the top left.
    let outline = vec![
        [-hx + c, -hy],
        [-706.0, -hy], [-706.0, -hy + 40.0], [-700.0, -hy + 40.0], [-700.0, -hy],
        [-480.0, -hy], [-480.0, -hy + 20.0], [-400.0, -hy + 20.0], [-400.0, -hy],
        [200.0, -hy], [200.0, -hy + 18.0], [320.0, -hy + 18.0], [320.0, -hy],
        [hx - c, -hy], [hx, -hy + c],
        [hx, -120.0], [hx + 24.0, -120.0], [hx + 24.0, 120.0], [hx, 120.0],
        [hx, hy - c], [hx - c, hy],
        [20.0, hy], [20.0, hy - 22.0], [-100.0, hy - 22.0], [-100.0, hy],
        [-hx + c, hy], [-hx, hy - c],
        [-hx, 60.0], [-hx + 24.0, 60.0], [-hx + 24.0, -60.0], [-hx, -60.0],
        [-hx, -hy + c],
    ];
    FrameScene { outline: Some(outline), ..offline_scene(center, angle_deg, noise_sigma, seed) }
}

/// An axis-aligned checkerboard of `squares` (columns, rows) with `pitch_px` squares (at least
/// 1 px), its outer corner at `origin_px`, the top-left square dark (grey 30) and the rest of the
/// image light (220), each pixel the exact area-weighted mean over the pixel (before rounding):
/// the board's inner corner at column `a`, row `b` of square boundaries is exactly at
/// `origin_px + (a, b)·pitch_px`.
pub fn checkerboard_image(squares: (usize, usize), pitch_px: f64, origin_px: PointPx, size: (u32, u32)) -> GrayImage {
    // The pieces of [c − ½, c + ½] between square boundaries: (square index, length).
    let pieces = |c: f64, origin: f64| {
        let (lo, hi) = ((c - 0.5 - origin) / pitch_px, (c + 0.5 - origin) / pitch_px);
        let mut out = Vec::with_capacity(3);
        let mut a = lo;
        while a < hi {
            let b = (a.floor() + 1.0).min(hi);
            out.push((a.floor() as i64, (b - a) * pitch_px));
            a = b;
        }
        out
    };
    GrayImage::from_fn(size.0, size.1, |x, y| {
        let mut sum = 0.0f64;
        for (a, du) in pieces(f64::from(x), origin_px[0]) {
            for &(b, dv) in &pieces(f64::from(y), origin_px[1]) {
                let inside = a >= 0 && b >= 0 && a < squares.0 as i64 && b < squares.1 as i64;
                sum += du * dv * if inside && (a + b) % 2 == 0 { 30.0 } else { 220.0 };
            }
        }
        image::Luma([sum.round() as u8])
    })
}
