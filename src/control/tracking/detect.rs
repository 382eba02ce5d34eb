//! Detection of parts on the belt in the eye-in-hand camera's frames, in the robot's base frame
//! (seed 001 §2.4.2–2.4.4, Figure 16): the colour frame's regions (`vision::parts`), each region's
//! depth, its centre deprojected (eq. 6) into the colour camera's frame, and that point carried
//! through the hand-eye transform and the flange's pose at the exposure (forward kinematics of the
//! encoders) into the base frame (eq. 7 read backwards). Template matching at the measured scale
//! tells the part types apart and fixes their angle.
//!
//! Depth comes from the stereo pair (the module's measured depth registered to the colour imager:
//! the median over the region's top face), or, as a comparison, from the nominal top plane (the
//! belt's height plus the part's drawn thickness): the ray through the region's centre meets it.

use image::RgbImage;
use nalgebra::{Isometry3, Point3, Vector3};

use crate::calib::PinholeIntrinsics;
use crate::geom::P2;
use crate::vision::parts::{Blob, DetectParams, Segment, Template, find_blobs, match_template};

/// What the detector knows of one part type: nominal specs from the scenario and the drawing.
#[derive(Debug, Clone, PartialEq)]
pub struct PartSpec {
    /// Its name (the frame model's).
    pub name: String,
    /// How it is segmented.
    pub segment: Segment,
    /// Its top face as drawn.
    pub template: Template,
    /// Its drawn thickness (top face above the belt), m.
    pub thickness_m: f64,
    /// Where the suction cup goes, in the part's frame (outline centre at the origin), m.
    pub grasp_m: P2,
}

/// Where depth comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthSource {
    /// The module's measured depth (stereo), registered to the colour imager.
    Stereo,
    /// The nominal top plane: belt height plus the drawn thickness.
    Plane,
}

/// A depth map registered to the colour imager: z along its axis, m (0: no measurement).
pub type ColorDepth = image::ImageBuffer<image::Luma<f32>, Vec<f32>>;

/// A part found in one frame, in the robot's base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Its type (index into the part specs).
    pub part_type: usize,
    /// The outline centre in the image, px.
    pub centre_px: [f64; 2],
    /// The part's x axis against the image's +u, degrees.
    pub angle_deg: f64,
    /// The template match's score, 0–1.
    pub score: f64,
    /// The top face's outline centre in the base frame, m.
    pub centre_base: Point3<f64>,
    /// The part's yaw in the base frame, rad.
    pub yaw_rad: f64,
    /// The grasp point on the top face in the base frame, m.
    pub grasp_base: Point3<f64>,
    /// The depth of the top face along the colour camera's axis, m.
    pub depth_m: f64,
}

/// The detector: part specs, the colour imager's intrinsics, the belt plane.
#[derive(Debug, Clone, PartialEq)]
pub struct Detector {
    /// The part types.
    pub parts: Vec<PartSpec>,
    /// The colour imager's nominal intrinsics.
    pub color: PinholeIntrinsics,
    /// Segmentation and morphology settings.
    pub params: DetectParams,
    /// The belt surface's height in the base frame, m.
    pub belt_z_m: f64,
    /// Least template score to accept a type.
    pub min_score: f64,
    /// Where depth comes from.
    pub depth: DepthSource,
}

/// What went wrong with one region (reported, not fatal).
#[derive(Debug, Clone, PartialEq)]
pub struct Rejected {
    /// The region's centre, px.
    pub centroid_px: [f64; 2],
    /// Why.
    pub reason: String,
}

impl Detector {
    /// The regions of a colour frame, fully in view (cheap: for polling the belt).
    pub fn blobs(&self, color: &RgbImage) -> Vec<Blob> {
        let segments: Vec<Segment> = self.segments();
        find_blobs(color, &segments, &self.params).unwrap_or_default()
    }

    /// One segment per distinct segmentation of the part types.
    fn segments(&self) -> Vec<Segment> {
        let mut out: Vec<Segment> = Vec::new();
        for p in &self.parts {
            if !out.contains(&p.segment) {
                out.push(p.segment);
            }
        }
        out
    }

    /// The parts of `blobs` (found in a frame whose colour camera was at `camera_in_base`, with
    /// `depth` registered to it when measured): type, centre, angle and position in the base frame.
    pub fn locate(&self, blobs: &[Blob], camera_in_base: &Isometry3<f64>, depth: Option<&ColorDepth>) -> (Vec<Detection>, Vec<Rejected>) {
        let segments = self.segments();
        let mut found = Vec::new();
        let mut rejected = Vec::new();
        for b in blobs {
            let reject = |reason: String| Rejected { centroid_px: b.centroid_px, reason };
            // Candidates: the types segmented as this region was.
            let candidates: Vec<usize> = (0..self.parts.len()).filter(|&k| self.parts[k].segment == segments[b.segment]).collect();
            let mut best: Option<(usize, crate::vision::parts::Match, f64)> = None;
            for &k in &candidates {
                let Some(z) = self.top_depth(b, camera_in_base, &self.parts[k], depth) else {
                    continue;
                };
                let m = match_template(b, &self.parts[k].template, self.color.fx_px / z);
                if best.as_ref().is_none_or(|(_, bm, _)| m.score > bm.score) {
                    best = Some((k, m, z));
                }
            }
            let Some((k, m, z)) = best else {
                rejected.push(reject("no depth on the region".into()));
                continue;
            };
            if m.score < self.min_score {
                rejected.push(reject(format!("no type matches (best {} at {:.2})", self.parts[k].name, m.score)));
                continue;
            }
            // The outline centre and a point along the part's x axis, deprojected at the top
            // face's depth (eq. 6) and carried into the base frame.
            let at = |u: f64, v: f64| camera_in_base * Point3::new((u - self.color.cx_px) / self.color.fx_px * z, (v - self.color.cy_px) / self.color.fy_px * z, z);
            let centre = at(m.centre_px[0], m.centre_px[1]);
            let (s, c) = m.angle_deg.to_radians().sin_cos();
            let ahead = at(m.centre_px[0] + 20.0 * c, m.centre_px[1] + 20.0 * s);
            let x_axis = ahead - centre;
            let yaw = x_axis.y.atan2(x_axis.x);
            let g = self.parts[k].grasp_m;
            let (sy, cy) = yaw.sin_cos();
            let grasp = centre + Vector3::new(cy * g.x - sy * g.y, sy * g.x + cy * g.y, 0.0);
            found.push(Detection { part_type: k, centre_px: m.centre_px, angle_deg: m.angle_deg, score: m.score, centre_base: centre, yaw_rad: yaw, grasp_base: grasp, depth_m: z });
        }
        (found, rejected)
    }

    /// The depth of a region's top face along the colour camera's axis: the median of the
    /// measured depth over the region (eroded by two pixels, away from its edges), or where the
    /// ray through its centre meets the nominal top plane of part `spec`.
    fn top_depth(&self, b: &Blob, camera_in_base: &Isometry3<f64>, spec: &PartSpec, depth: Option<&ColorDepth>) -> Option<f64> {
        match (self.depth, depth) {
            (DepthSource::Stereo, Some(d)) => {
                let mut zs: Vec<f32> = Vec::new();
                let [u0, v0, u1, v1] = b.bbox;
                for v in v0..=v1 {
                    for u in u0..=u1 {
                        let core = (-2i64..=2).all(|dv| (-2i64..=2).all(|du| b.contains(u as i64 + du, v as i64 + dv)));
                        if core && u < d.width() && v < d.height() {
                            let z = d.get_pixel(u, v)[0];
                            if z > 0.0 && z.is_finite() {
                                zs.push(z);
                            }
                        }
                    }
                }
                if zs.len() < 10 {
                    return None;
                }
                zs.sort_by(f32::total_cmp);
                Some(f64::from(zs[zs.len() / 2]))
            }
            (DepthSource::Stereo, None) => None,
            (DepthSource::Plane, _) => {
                let ray_cam = Vector3::new((b.centroid_px[0] - self.color.cx_px) / self.color.fx_px, (b.centroid_px[1] - self.color.cy_px) / self.color.fy_px, 1.0);
                let ray = camera_in_base.rotation * ray_cam;
                let origin = camera_in_base.translation.vector;
                let plane_z = self.belt_z_m + spec.thickness_m;
                if ray.z.abs() < 1e-9 {
                    return None;
                }
                let t = (plane_z - origin.z) / ray.z;
                (t > 0.0).then_some(t)
            }
        }
    }
}
