//! Seed 002's cell in the twin: the stereo head ([`StereoHead`]) calibrated by Zhang's method
//! from rendered views of a planar target (the paper used HALCON's multi-image calibration with a
//! 2D target, its ref. 17), and the calibration scored against the built head; the table scene
//! (an unknown object put down by a hand in front of the head, rendered frame by frame) and the
//! pipeline's two 3D grasp points scored against the object's true surface.

use std::time::Instant;

use image::GrayImage;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::zhang::{stereo_calibration, Board, StereoRun};
use super::TrialError;
use crate::calib::{LensTerms, StereoCalibration};
use crate::control::stereo_grasp::{grasp_from_views, StereoGrasp, StereoGraspError, StereoGraspParams};
use crate::geom::{P2, Shape};
use crate::render::{Camera, Instance, Intrinsics, MESH_SAGITTA_M, Mesh, MeshId, Renderer, RingLight, Scene, Sensor};
use crate::scenario::stereo::StereoHeadSpec;
use crate::vision::change::{Attention, ChangeParams, Region, Watch};
use crate::vision::PointPx;
use crate::world::stereo_head::StereoHead;
use crate::world::table::{random_object, Family, Hand, ObjectShape, Table, TableObject};

/// The head's calibration target: 10 × 7 squares of 40 mm (400 × 280 mm), about two thirds of
/// the image across at 70 cm, so that both verged cameras see all of it at once.
pub const HEAD_BOARD: Board = Board { squares: (12, 9), square_m: 0.025 };
/// View pairs of the target for the head's calibration.
pub const HEAD_VIEWS: usize = 20;
/// The seed's lens model: κ alone (no k2, no tangential terms).
pub const KAPPA_ONLY: LensTerms = LensTerms { radial: 1, tangential: false };

/// One camera's calibration against its truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CameraScore {
    /// (estimate − truth) / truth of fx and fy.
    pub focal_rel: [f64; 2],
    /// (estimate − truth) of cx and cy, px.
    pub principal_point_px: [f64; 2],
    /// (estimate − truth) / truth of cx and cy.
    pub principal_point_rel: [f64; 2],
    /// (estimate − truth) / truth of κ.
    pub kappa_rel: f64,
}

/// The head's calibration against the built head.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HeadCalibrationScore {
    /// Left and right camera.
    pub cameras: [CameraScore; 2],
    /// Estimated − true baseline, mm.
    pub baseline_error_mm: f64,
    /// Angle between the estimated and the true relative rotation, degrees.
    pub rotation_error_deg: f64,
    /// Joint reprojection RMS, px.
    pub reprojection_rms_px: f64,
    /// Corner detections against the true projections, RMS px.
    pub detection_rms_px: f64,
}

impl HeadCalibrationScore {
    /// The largest relative focal-length and principal-point errors over both cameras, and the
    /// largest relative κ error: the acceptance figures (0.1 %, 0.1 %, 2 %).
    pub fn worst(&self) -> (f64, f64, f64) {
        let fold = |f: &dyn Fn(&CameraScore) -> f64| self.cameras.iter().map(f).fold(0.0f64, f64::max);
        (fold(&|c| c.focal_rel[0].abs().max(c.focal_rel[1].abs())), fold(&|c| c.principal_point_rel[0].abs().max(c.principal_point_rel[1].abs())), fold(&|c| c.kappa_rel.abs()))
    }
}

/// Score `calibration` of cameras `truth` whose true relative pose is `left_in_right`.
pub fn score_head_calibration(calibration: &StereoCalibration, truth: &[Intrinsics; 2], left_in_right: &Isometry3<f64>, detection_rms_px: f64) -> HeadCalibrationScore {
    let score = |cal: &crate::calib::ZhangCalibration, t: &Intrinsics| {
        let k = cal.camera.intrinsics;
        CameraScore {
            focal_rel: [k.fx_px / t.fx - 1.0, k.fy_px / t.fy - 1.0],
            principal_point_px: [k.cx_px - t.cx, k.cy_px - t.cy],
            principal_point_rel: [k.cx_px / t.cx - 1.0, k.cy_px / t.cy - 1.0],
            kappa_rel: cal.camera.lens.k1 / t.k1 - 1.0,
        }
    };
    let est = calibration.left_in_right;
    HeadCalibrationScore {
        cameras: [score(&calibration.left, &truth[0]), score(&calibration.right, &truth[1])],
        baseline_error_mm: (est.translation.vector.norm() - left_in_right.translation.vector.norm()) * 1e3,
        rotation_error_deg: est.rotation.angle_to(&left_in_right.rotation).to_degrees(),
        reprojection_rms_px: calibration.rms_px,
        detection_rms_px,
    }
}

/// Calibrate `head` in the twin: `views` rendered view pairs of [`HEAD_BOARD`] through its true
/// cameras (noise from the spec), κ alone fitted; the run and its score.
pub fn calibrate_head(renderer: &Renderer, head: &StereoHead, views: usize, rng: &mut ChaCha8Rng) -> Result<(StereoRun, HeadCalibrationScore), TrialError> {
    let sensor = Sensor { gain: 1.0, noise_sigma: head.spec.camera.noise_sigma, defocus_px: 0.0 };
    let run = stereo_calibration(renderer, head.intrinsics, head.left_in_right(), &sensor, &HEAD_BOARD, views, KAPPA_ONLY, rng)?;
    let score = score_head_calibration(&run.calibration, &run.truth, &run.true_left_in_right, run.detection_rms_px);
    Ok((run, score))
}

/// The table cell: the head 35 cm above the table top, looking down at its middle.
pub fn cell_head_spec() -> StereoHeadSpec {
    StereoHeadSpec { position_mm: [0.0, 0.0, 350.0], ..StereoHeadSpec::MINERVA }
}

/// The table in front of the head (its top at z = 0).
pub const TABLE: Table = Table { centre_m: [0.6, 0.0], size_m: [1.2, 1.2], top_z_m: 0.0, albedo: 0.8 };

/// The ring of attention the pipeline watches in an image (a fixed fraction of the image: it
/// needs the image's size only, not the camera's true intrinsics).
pub fn attention_region(image: &GrayImage) -> Region {
    let (w, h) = image.dimensions();
    Region { x: w / 20, y: h / 10, width: w - w / 10, height: h - h / 10 - h / 40 }
}

/// The lighting of the table scene: room light and a weak light at the head.
const LIGHT: RingLight = RingLight { intensity: 0.35, radius_m: 0.1, ambient: 0.6, working_distance_m: 0.7 };

/// An object's mesh in its own frame and where that mesh's model frame sits in the object's
/// frame (meshes rest on their z = 0 and revolve or extrude along z).
pub fn object_mesh(shape: &ObjectShape) -> Result<(Mesh, Isometry3<f64>), TrialError> {
    let lay = |along: f64, radius: f64| Isometry3::from_parts(Translation3::new(-along / 2.0, 0.0, radius), UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2));
    Ok(match shape {
        ObjectShape::Cylinder { radius, length, standing } => {
            let circle = Shape::Circle { center: P2::origin(), radius: *radius }.to_polygon(MESH_SAGITTA_M * 5.0);
            let mesh = Mesh::extruded("cylinder", &circle, &[], 0.0, *length)?;
            (mesh, if *standing { Isometry3::identity() } else { lay(*length, *radius) })
        }
        ObjectShape::Cuboid { size } => (Mesh::cuboid(*size)?, Isometry3::identity()),
        ObjectShape::Capsule { radius, length } => (Mesh::capsule(*radius, *length)?, lay(length + 2.0 * radius, *radius)),
        ObjectShape::Sphere { radius } => (Mesh::sphere(*radius)?, Isometry3::identity()),
        ObjectShape::Prism { outline, holes, thickness } => (Mesh::extruded("prism", outline, holes, 0.0, *thickness)?, Isometry3::identity()),
    })
}

/// The table scene's meshes on a renderer: the table, one object, the hand; released when
/// dropped.
pub struct TableMeshes<'a> {
    renderer: &'a Renderer,
    ids: Vec<MeshId>,
    object_in_frame: Isometry3<f64>,
}

impl<'a> TableMeshes<'a> {
    /// Upload the table, `object` and the hand.
    pub fn upload(renderer: &'a Renderer, object: &TableObject) -> Result<TableMeshes<'a>, TrialError> {
        let (mesh, object_in_frame) = object_mesh(&object.shape)?;
        let [r, len] = Hand::FOREARM_M;
        let meshes = [Mesh::cuboid([TABLE.size_m[0], TABLE.size_m[1], 0.03])?, mesh, Mesh::cuboid(Hand::PALM_M)?, Mesh::capsule(r, len)?];
        let mut out = TableMeshes { renderer, ids: Vec::with_capacity(4), object_in_frame };
        for m in &meshes {
            let id = renderer.upload(m)?;
            out.ids.push(id);
        }
        Ok(out)
    }

    /// The scene with the object at `object_pose` (none: not yet there) and the hand's palm at
    /// `palm` (none: gone).
    pub fn scene(&self, object: &TableObject, object_pose: Option<&Isometry3<f64>>, hand: Option<(&Hand, &Isometry3<f64>)>) -> Scene {
        let mut instances = vec![Instance { mesh: self.ids[0], pose_world_from_model: Isometry3::translation(TABLE.centre_m[0], TABLE.centre_m[1], TABLE.top_z_m - 0.03), albedo: TABLE.albedo }];
        if let Some(pose) = object_pose {
            instances.push(Instance { mesh: self.ids[1], pose_world_from_model: pose * self.object_in_frame, albedo: object.albedo });
        }
        if let Some((hand, palm)) = hand {
            instances.push(Instance { mesh: self.ids[2], pose_world_from_model: *palm, albedo: Hand::ALBEDO });
            instances.push(Instance { mesh: self.ids[3], pose_world_from_model: hand.forearm_pose(palm), albedo: Hand::ALBEDO });
        }
        Scene { instances, light: LIGHT }
    }
}

impl Drop for TableMeshes<'_> {
    fn drop(&mut self) {
        for &id in &self.ids {
            self.renderer.release(id);
        }
    }
}

/// Render `scene` through both of the head's true cameras.
pub fn render_pair(renderer: &Renderer, head: &StereoHead, scene: &Scene, rng: &mut ChaCha8Rng) -> Result<[GrayImage; 2], TrialError> {
    let sensor = Sensor { gain: 1.0, noise_sigma: head.spec.camera.noise_sigma, defocus_px: 0.0 };
    let poses = head.camera_poses();
    let mut out = Vec::with_capacity(2);
    for side in 0..2 {
        let camera = Camera { intrinsics: head.intrinsics[side], pose_world_from_camera: poses[side] };
        out.push(renderer.render(scene, &camera, &sensor, false, rng)?.image);
    }
    Ok([out.remove(0), out.remove(0)])
}

/// The hand's path as (how far back along its approach, how high above the release point), m:
/// coming in with the object, putting it down, going away without it.
pub const HAND_IN: [[f64; 2]; 3] = [[0.45, 0.25], [0.2, 0.08], [0.0, 0.0]];
/// See [`HAND_IN`].
pub const HAND_OUT: [[f64; 2]; 3] = [[0.0, 0.05], [0.2, 0.15], [0.5, 0.35]];

/// The spot of the table the head is told to watch (the task's, drawn from the seed: 50–90 cm
/// from the cameras, within ±7° of straight ahead), and an object put down within 4 cm of it.
/// The head fixates the spot; the pipeline knows only the encoder angles.
pub fn place_object(family: Family, spec: &StereoHeadSpec, rng: &mut ChaCha8Rng) -> ([f64; 3], TableObject) {
    let head = Vector3::from(spec.position_mm.map(|v| v * 1e-3));
    let distance = rng.random_range(0.5..=0.9);
    let bearing = rng.random_range(-0.12..=0.12);
    // The object's middle is about half its height over the table; a first guess of 3 cm.
    let horizontal = (distance * distance - (head.z - 0.03).powi(2)).max(0.05).sqrt();
    let spot = [head.x + horizontal * f64::cos(bearing), head.y + horizontal * f64::sin(bearing), TABLE.top_z_m];
    let at = [spot[0] + rng.random_range(-0.04..=0.04), spot[1] + rng.random_range(-0.04..=0.04)];
    (spot, random_object(family, &TABLE, at, rng))
}

/// What one placement and grasp computation gave, against the truth.
#[derive(Debug, Clone)]
pub struct GraspPointTrial {
    /// The object's family.
    pub family: Family,
    /// Distance from the left camera to the object's centre, m.
    pub distance_m: f64,
    /// The pipeline's result, or why it failed.
    pub result: Result<StereoGrasp, StereoGraspError>,
    /// The frame (in the hand's path) at which the pipeline saw the scene settle.
    pub settled_at: Option<usize>,
    /// Per grasp point, the general triangulation's distance to the true point where the left
    /// pixel's ray grazes (or enters) the object, mm.
    pub general_error_mm: Option<[f64; 2]>,
    /// The same for the planar model, mm.
    pub planar_error_mm: Option<[f64; 2]>,
    /// Per grasp point, the general triangulation's distance to the object's surface, mm.
    pub surface_error_mm: Option<[f64; 2]>,
    /// The pipeline's time from the two images to the two 3D grasp points, s.
    pub compute_s: f64,
}

/// The point where the true ray of the left camera's pixel `px` meets the object: its entry, or
/// where it passes closest when it misses.
fn ray_truth(head: &StereoHead, object: &TableObject, px: &PointPx) -> Point3<f64> {
    let k = &head.intrinsics[0];
    let [u, v] = k.undistort_pixel(px[0], px[1]);
    let dir_cam = Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0).normalize();
    let pose = head.camera_poses()[0];
    let (origin, dir) = (Point3::from(pose.translation.vector), pose.rotation * dir_cam);
    let at = |t: f64| origin + dir * t;
    let (mut best_t, mut best_d) = (0.0, f64::INFINITY);
    let mut t = 0.2;
    while t < 1.6 {
        let d = object.signed_distance(&at(t));
        if d < 0.0 {
            // Entered between the previous sample and this one: bisect.
            let (mut lo, mut hi) = (t - 2e-4, t);
            for _ in 0..30 {
                let mid = (lo + hi) / 2.0;
                if object.signed_distance(&at(mid)) < 0.0 { hi = mid } else { lo = mid }
            }
            return at(hi);
        }
        if d < best_d {
            (best_t, best_d) = (t, d);
        }
        t += 2e-4;
    }
    at(best_t)
}

/// One object put down by the hand in front of the calibrated head, the pipeline watching and
/// then computing the grasp; scored against the truth.
pub fn grasp_point_trial(renderer: &Renderer, head: &StereoHead, calibration: &StereoCalibration, object: &TableObject, params: &StereoGraspParams, rng: &mut ChaCha8Rng) -> Result<GraspPointTrial, TrialError> {
    let meshes = TableMeshes::upload(renderer, object)?;
    let release = object.pose * Point3::new(0.0, 0.0, object.shape.height());
    let approach_yaw = rng.random_range(-0.5..=0.5f64);
    let hand = Hand { release_m: [release.x, release.y, release.z], approach: [-approach_yaw.cos(), approach_yaw.sin()] };
    let reference = render_pair(renderer, head, &meshes.scene(object, None, None), rng)?;
    let regions = [attention_region(&reference[0]), attention_region(&reference[1])];
    let mut watch = [0, 1].map(|s| Attention::new(reference[s].clone(), regions[s], params.segment.band_px, ChangeParams::default()));
    let up = nominal_up(head);
    let path: Vec<(Option<[f64; 2]>, bool)> = HAND_IN.iter().map(|p| (Some(*p), true)).chain(HAND_OUT.iter().map(|p| (Some(*p), false))).chain([(None, false), (None, false)]).collect();
    let mut settled_at = None;
    let mut result = Err(StereoGraspError::NoContour { side: "left" });
    let mut compute_s = 0.0;
    for (frame, (hand_at, holding)) in path.iter().enumerate() {
        let palm = hand_at.map(|[out, up_m]| hand.palm_pose(out, up_m));
        // The object rides in the hand until it is let go.
        let object_pose = match (hand_at, holding) {
            (Some([out, up_m]), true) => Some(Isometry3::translation(-hand.approach[0] * out, -hand.approach[1] * out, *up_m) * object.pose),
            _ => Some(object.pose),
        };
        let images = render_pair(renderer, head, &meshes.scene(object, object_pose.as_ref(), palm.as_ref().map(|p| (&hand, p))), rng)?;
        let seen = [watch[0].observe(&images[0]), watch[1].observe(&images[1])];
        let settled = seen.iter().all(|w| matches!(w, Ok(Watch::Settled)));
        if settled && frame >= HAND_IN.len() {
            let t = Instant::now();
            result = grasp_from_views([&reference[0], &reference[1]], [&images[0], &images[1]], regions, calibration, &up, params);
            compute_s = t.elapsed().as_secs_f64();
            settled_at = Some(frame);
            break;
        }
    }
    let left_pose = head.camera_poses()[0];
    let score = |points: &[Point3<f64>; 2], g: &StereoGrasp| [0, 1].map(|k| ((left_pose * points[k]) - ray_truth(head, object, &g.left.points[k])).norm() * 1e3);
    let (general_error_mm, planar_error_mm, surface_error_mm) = match &result {
        Ok(g) => (Some(score(&g.general_m, g)), Some(score(&g.planar_m, g)), Some([0, 1].map(|k| object.signed_distance(&(left_pose * g.general_m[k])).abs() * 1e3))),
        Err(_) => (None, None, None),
    };
    let distance_m = (left_pose.inverse() * (object.pose * Point3::new(0.0, 0.0, object.shape.height() / 2.0))).coords.norm();
    Ok(GraspPointTrial { family: object.family, distance_m, result, settled_at, general_error_mm, planar_error_mm, surface_error_mm, compute_s })
}

/// The two views of the empty table and of the table with `object` at rest (no hand): what the
/// pipeline segments once the scene has settled (for benches of the pipeline alone).
pub fn settled_views(renderer: &Renderer, head: &StereoHead, object: &TableObject, rng: &mut ChaCha8Rng) -> Result<([GrayImage; 2], [GrayImage; 2]), TrialError> {
    let meshes = TableMeshes::upload(renderer, object)?;
    let reference = render_pair(renderer, head, &meshes.scene(object, None, None), rng)?;
    let after = render_pair(renderer, head, &meshes.scene(object, Some(&object.pose), None), rng)?;
    Ok((reference, after))
}

/// The pipeline's vertical: the cell's z in the left camera frame, from the encoder angles and
/// the nominal mounting (what a real cell knows).
pub fn nominal_up(head: &StereoHead) -> Vector3<f64> {
    let nominal = head.spec.head_in_cell(head.pan_rad, head.tilt_rad) * head.spec.camera_in_head()[0];
    nominal.rotation.inverse() * Vector3::z()
}
