//! Camera calibration by Zhang's method performed in the twin (issues 14 and 17): the twin plays
//! the technician, holding a printed checkerboard in front of a camera (or a stereo pair) at
//! several poses; the renderer draws each view through the camera's true lens; the pipeline finds
//! the corners (`vision::checkerboard`) and calibrates (`calib::calibrate_zhang`,
//! `calib::calibrate_stereo`) from the images and the board's nominal geometry only. The truth
//! (the camera's intrinsics and lens, the pair's relative pose) is kept beside the result to
//! score it.

use std::time::Instant;

use nalgebra::{Isometry3, Point2, Point3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::TrialError;
use crate::calib::{calibrate_stereo, calibrate_zhang, LensTerms, StereoCalibration, ZhangCalibration};
use crate::geom::{Polygon, P2};
use crate::render::{Camera, Instance, Intrinsics, Mesh, MeshId, Renderer, RingLight, Scene, Sensor};
use crate::vision::checkerboard::{find_checkerboard, Checkerboard};

/// Albedo of the board's printed squares.
const DARK_ALBEDO: f64 = 0.08;
/// Albedo of the board's paper (its margin and light squares), 1 mm behind the printed squares.
const LIGHT_ALBEDO: f64 = 0.85;
/// Depth of the paper behind the printed squares' face, m: far enough that the depth buffer
/// never mixes them, so near that no parallax shows at the squares' edges (they are the only
/// edges measured).
const PAPER_DEPTH_M: f64 = 1e-3;
/// Thickness of the printed squares, m (their walls must not show under tilt).
const INK_THICKNESS_M: f64 = 1e-6;
/// The board's outer corners stay this far inside the image, px.
const IMAGE_MARGIN_PX: f64 = 12.0;
/// Poses drawn per view before giving up on keeping the board in the image.
const POSE_ATTEMPTS: usize = 200;
/// Times a view whose board the detector misses is retaken.
const VIEW_RETAKES: usize = 5;

/// A printed checkerboard: `squares` (columns, rows; one even, one odd) of `square_m`, the square
/// at the board's −x, −y corner dark, with a margin of one square of paper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Board {
    /// Squares along x and y.
    pub squares: (usize, usize),
    /// Square side, m.
    pub square_m: f64,
}

impl Board {
    /// 10 × 7 squares of 20 mm (9 × 6 inner corners), the board's face 200 × 140 mm.
    pub const DEFAULT: Board = Board { squares: (10, 7), square_m: 0.02 };

    /// What the detector looks for.
    pub fn inner_corners(&self) -> Checkerboard {
        Checkerboard { nx: self.squares.0 - 1, ny: self.squares.1 - 1 }
    }

    /// The inner corners' nominal positions in the board's face (z = 0), m, centred, in the
    /// detector's order (index `i + nx·j` at column `i`, row `j`).
    pub fn corners_m(&self) -> Vec<Point2<f64>> {
        let Checkerboard { nx, ny } = self.inner_corners();
        let s = self.square_m;
        (0..ny).flat_map(|j| (0..nx).map(move |i| Point2::new((i as f64 - (nx as f64 - 1.0) / 2.0) * s, (j as f64 - (ny as f64 - 1.0) / 2.0) * s))).collect()
    }

    /// The printed (dark) squares as one mesh, face at z = 0.
    fn ink(&self) -> Result<Mesh, TrialError> {
        let (sx, sy) = self.squares;
        let s = self.square_m;
        let mut mesh = Mesh::default();
        for b in 0..sy {
            for a in (0..sx).filter(|a| (a + b) % 2 == 0) {
                let (x0, y0) = ((a as f64 - sx as f64 / 2.0) * s, (b as f64 - sy as f64 / 2.0) * s);
                let square = Polygon::new(vec![P2::new(x0, y0), P2::new(x0 + s, y0), P2::new(x0 + s, y0 + s), P2::new(x0, y0 + s)]);
                mesh.append(Mesh::extruded("checkerboard square", &square, &[], -INK_THICKNESS_M, 0.0)?);
            }
        }
        Ok(mesh)
    }

    /// The paper: the board's face plus a one-square margin, [`PAPER_DEPTH_M`] behind the ink.
    fn paper(&self) -> Result<Mesh, TrialError> {
        let (sx, sy) = self.squares;
        Ok(Mesh::cuboid([(sx + 2) as f64 * self.square_m, (sy + 2) as f64 * self.square_m, 1e-3])?)
    }

    /// The board's outer corners (margin included), m.
    fn outline_m(&self) -> [Point3<f64>; 4] {
        let (hx, hy) = ((self.squares.0 + 2) as f64 * self.square_m / 2.0, (self.squares.1 + 2) as f64 * self.square_m / 2.0);
        [Point3::new(-hx, -hy, 0.0), Point3::new(hx, -hy, 0.0), Point3::new(hx, hy, 0.0), Point3::new(-hx, hy, 0.0)]
    }
}

/// The board uploaded to a renderer; released when dropped.
struct BoardMeshes<'a> {
    renderer: &'a Renderer,
    ink: MeshId,
    paper: MeshId,
}

impl<'a> BoardMeshes<'a> {
    fn upload(renderer: &'a Renderer, board: &Board) -> Result<BoardMeshes<'a>, TrialError> {
        let ink = renderer.upload(&board.ink()?)?;
        let paper = renderer.upload(&board.paper()?).inspect_err(|_| renderer.release(ink))?;
        Ok(BoardMeshes { renderer, ink, paper })
    }

    /// The board at the world origin, lit evenly.
    fn scene(&self) -> Scene {
        Scene {
            instances: vec![
                Instance { mesh: self.ink, pose_world_from_model: Isometry3::identity(), albedo: DARK_ALBEDO },
                Instance { mesh: self.paper, pose_world_from_model: Isometry3::translation(0.0, 0.0, -PAPER_DEPTH_M - 1e-3), albedo: LIGHT_ALBEDO },
            ],
            light: RingLight { intensity: 0.0, radius_m: 0.0, ambient: 1.0, working_distance_m: 1.0 },
        }
    }
}

impl Drop for BoardMeshes<'_> {
    fn drop(&mut self) {
        self.renderer.release(self.ink);
        self.renderer.release(self.paper);
    }
}

/// A calibration in the twin: the pipeline's result, the truth, and where the time went.
#[derive(Debug, Clone, PartialEq)]
pub struct ZhangRun {
    /// The pipeline's calibration.
    pub calibration: ZhangCalibration,
    /// The camera's true intrinsics and lens.
    pub truth: Intrinsics,
    /// RMS over every corner of every view of (detection − true projection), px.
    pub detection_rms_px: f64,
    /// Time spent rendering, s.
    pub render_s: f64,
    /// Time spent finding the corners, s.
    pub detect_s: f64,
    /// Time spent calibrating, s.
    pub fit_s: f64,
}

/// A stereo calibration in the twin.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoRun {
    /// The pipeline's calibration.
    pub calibration: StereoCalibration,
    /// The true cameras (left, right).
    pub truth: [Intrinsics; 2],
    /// The true left-in-right pose.
    pub true_left_in_right: Isometry3<f64>,
    /// RMS of (detection − true projection) over both cameras, px.
    pub detection_rms_px: f64,
}

/// How the twin holds the board for view `v` of `views`: at distances that make the board fill about
/// two thirds of the image width face-on, tilted 10–40° at spread azimuths, rolled ±30°; views
/// 1–4 of every 5 push the board's image towards one of the image's corners (the distortion is
/// largest there, and a real technician covers them), view 0 keeps it central. Every pose keeps
/// the whole board inside every camera of `rig` (camera poses relative to the first); a pose
/// that does not fit is retried with a smaller offset from a larger distance.
fn board_pose(cameras: &[Intrinsics], rig: &[Isometry3<f64>], board: &Board, v: usize, views: usize, rng: &mut ChaCha8Rng) -> Result<Isometry3<f64>, TrialError> {
    let k = &cameras[0];
    let (width_m, height_m) = (board.squares.0 as f64 * board.square_m, board.squares.1 as f64 * board.square_m);
    let fill = 0.65;
    let distance = width_m / fill * k.fx / f64::from(k.width);
    let quadrant = [(0.0, 0.0), (1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)][v % 5];
    for attempt in 0..POSE_ATTEMPTS {
        let shrink = 1.0 - attempt as f64 / POSE_ATTEMPTS as f64;
        let azimuth = std::f64::consts::TAU * (v as f64 + rng.random_range(-0.3..=0.3)) / views as f64;
        let tilt = rng.random_range(10.0f64..=40.0).to_radians();
        let dir = Vector3::new(tilt.sin() * azimuth.cos(), tilt.sin() * azimuth.sin(), tilt.cos());
        // Looking at `aim` puts the board's centre on the other side of the image's centre.
        let aim = Vector3::new(-quadrant.0 * shrink * 0.3 * width_m + rng.random_range(-0.05..=0.05) * width_m, quadrant.1 * shrink * 0.3 * height_m + rng.random_range(-0.05..=0.05) * height_m, 0.0);
        let eye = aim + dir * distance * rng.random_range(0.9..=1.15) * (2.0 - shrink);
        let camera_in_board = super::calibrate::look_at(eye, aim, rng.random_range(-30.0f64..=30.0).to_radians());
        let inside = cameras.iter().zip(rig).all(|(k, rel)| {
            let cam = Camera { intrinsics: *k, pose_world_from_camera: camera_in_board * rel };
            board.outline_m().iter().all(|p| {
                cam.project(p).is_some_and(|[u, v]| (IMAGE_MARGIN_PX..f64::from(k.width) - IMAGE_MARGIN_PX).contains(&u) && (IMAGE_MARGIN_PX..f64::from(k.height) - IMAGE_MARGIN_PX).contains(&v))
            })
        });
        if inside {
            return Ok(camera_in_board);
        }
    }
    Err(TrialError::CameraCalibration { view: Some(v), reason: "no pose keeps the whole board in view".into() })
}

/// View `v` of `views` in every camera of `rig`: a pose from [`board_pose`], rendered and its
/// corners found in each camera; a pose whose board the detector does not find in every image
/// (a view too oblique near a wide-angle lens' corner) is retaken, as a technician would, up to
/// [`VIEW_RETAKES`] times. The corners per camera and the pose.
fn take_view(meshes: &BoardMeshes, truth: &[Intrinsics], rig: &[Isometry3<f64>], sensor: &Sensor, board: &Board, v: usize, views: usize, rng: &mut ChaCha8Rng, timing: &mut [f64; 2]) -> Result<(Vec<Vec<Point2<f64>>>, Isometry3<f64>), TrialError> {
    let mut last = None;
    for _ in 0..=VIEW_RETAKES {
        let pose = board_pose(truth, rig, board, v, views, rng)?;
        let seen: Result<Vec<_>, _> = truth.iter().zip(rig).map(|(k, rel)| view_corners(meshes, &Camera { intrinsics: *k, pose_world_from_camera: pose * rel }, sensor, board, v, rng, timing)).collect();
        match seen {
            Ok(corners) => return Ok((corners, pose)),
            Err(e) => last = Some(e),
        }
    }
    Err(last.unwrap_or(TrialError::CameraCalibration { view: Some(v), reason: "no view taken".into() }))
}

/// Render one view and find the board's corners in it (pipeline side: the image only).
fn view_corners(meshes: &BoardMeshes, camera: &Camera, sensor: &Sensor, board: &Board, view: usize, rng: &mut ChaCha8Rng, timing: &mut [f64; 2]) -> Result<Vec<Point2<f64>>, TrialError> {
    let t = Instant::now();
    let image = meshes.renderer.render(&meshes.scene(), camera, sensor, false, rng)?.image;
    timing[0] += t.elapsed().as_secs_f64();
    let t = Instant::now();
    let corners = find_checkerboard(&image, &board.inner_corners()).map_err(|e| TrialError::CameraCalibration { view: Some(view), reason: e.to_string() })?;
    timing[1] += t.elapsed().as_secs_f64();
    Ok(corners.into_iter().map(|[u, v]| Point2::new(u, v)).collect())
}

/// Sum of squared (detection − true projection) and the count, for scoring.
fn detection_error(camera: &Camera, board: &Board, detected: &[Point2<f64>]) -> (f64, usize) {
    let sum = board.corners_m().iter().zip(detected).map(|(p, d)| camera.project(&Point3::new(p.x, p.y, 0.0)).map_or(f64::NAN, |[u, v]| (u - d.x).powi(2) + (v - d.y).powi(2))).sum();
    (sum, detected.len())
}

/// Calibrate the camera `truth` (intrinsics and lens; noise and blur from `sensor`) from `views`
/// rendered views of `board`, fitting the distortion `terms`.
pub fn zhang_calibration(renderer: &Renderer, truth: Intrinsics, sensor: &Sensor, board: &Board, views: usize, terms: LensTerms, rng: &mut ChaCha8Rng) -> Result<ZhangRun, TrialError> {
    let meshes = BoardMeshes::upload(renderer, board)?;
    let mut timing = [0.0; 2];
    let (mut detected, mut sq, mut count) = (Vec::with_capacity(views), 0.0, 0);
    for v in 0..views {
        let (mut corners, pose) = take_view(&meshes, &[truth], &[Isometry3::identity()], sensor, board, v, views, rng, &mut timing)?;
        let corners = corners.remove(0);
        let (s, n) = detection_error(&Camera { intrinsics: truth, pose_world_from_camera: pose }, board, &corners);
        (sq, count) = (sq + s, count + n);
        detected.push(corners);
    }
    let t = Instant::now();
    let calibration = calibrate_zhang(&board.corners_m(), &detected, terms).map_err(|e| TrialError::CameraCalibration { view: None, reason: e.to_string() })?;
    let fit_s = t.elapsed().as_secs_f64();
    Ok(ZhangRun { calibration, truth, detection_rms_px: (sq / count as f64).sqrt(), render_s: timing[0], detect_s: timing[1], fit_s })
}

/// Calibrate the stereo pair `truth` (left, right), the right camera at `left_in_right.inverse()`
/// in the left camera's frame, from `views` rendered view pairs of `board`.
pub fn stereo_calibration(renderer: &Renderer, truth: [Intrinsics; 2], left_in_right: Isometry3<f64>, sensor: &Sensor, board: &Board, views: usize, terms: LensTerms, rng: &mut ChaCha8Rng) -> Result<StereoRun, TrialError> {
    let meshes = BoardMeshes::upload(renderer, board)?;
    let rig = [Isometry3::identity(), left_in_right.inverse()];
    let mut timing = [0.0; 2];
    let (mut detected, mut sq, mut count) = ([Vec::with_capacity(views), Vec::with_capacity(views)], 0.0, 0);
    for v in 0..views {
        let (corners, pose) = take_view(&meshes, &truth, &rig, sensor, board, v, views, rng, &mut timing)?;
        for (side, corners) in corners.into_iter().enumerate() {
            let (s, n) = detection_error(&Camera { intrinsics: truth[side], pose_world_from_camera: pose * rig[side] }, board, &corners);
            (sq, count) = (sq + s, count + n);
            detected[side].push(corners);
        }
    }
    let calibration = calibrate_stereo(&board.corners_m(), &detected[0], &detected[1], terms).map_err(|e| TrialError::CameraCalibration { view: None, reason: e.to_string() })?;
    Ok(StereoRun { calibration, truth, true_left_in_right: left_in_right, detection_rms_px: (sq / count as f64).sqrt() })
}
