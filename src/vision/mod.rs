//! `vision`: plain images in, measurements out (seed 000 §4.1 and §4.3, seed 001 §2.4,
//! seed 002 §2.2–2.3).
//!
//! The module is pure: it reads only the images and parameters it is given, never the world or the
//! renderer, so the same code runs on a real cell's photos. Image coordinates everywhere: pixel
//! (0, 0) is the centre of the top-left pixel, `u` grows to the right and `v` grows downwards;
//! every sub-pixel result is expressed in those coordinates.
//!
//! Stages, one file each: [`preprocess`] (blur, thresholds, morphology, HSV), [`edges`] (Canny with
//! sub-pixel edge points), [`contours`] (borders with hierarchy, sub-pixel refinement), [`fit`]
//! (hull, minimum-area rectangle, enclosing circle, circle and line fits), [`register`] (a frame
//! model's outline registered onto the image: the frame's pose for any outline), [`offline`] (the
//! offline frame measurement), [`mod@locate`] (edge template matching for the online camera), [`parts`]
//! (seed 001's parts on a belt in a colour image: segmentation, centres, angles, template
//! matching of the types), [`skeleton`]
//! (medial axis split into segments), [`change`] (change detection in a region of attention),
//! [`stereo`] (depth from a rectified infrared pair by block matching, deprojection, registration
//! to the colour imager: seed 001 eqs. 5–7), [`checkerboard`] (a calibration checkerboard's inner
//! corners, sub-pixel), and [`synth`] (exactly known anti-aliased test scenes for tests, benches and accuracy sweeps).
//!
//! ```
//! use celltwin::vision::{analyze, synth::offline_scene, OfflineParams};
//! // A 1720 × 840 px frame at -7° on a 2592 × 1944 image with σ = 3 noise.
//! let scene = offline_scene([1150.3, 822.7], -7.0, 3.0, 1);
//! let result = analyze(&scene.render(), &OfflineParams::default()).unwrap();
//! assert!((result.outline.angle_deg + 7.0).abs() < 0.02);
//! assert!((result.outline.length_px - 1720.0).abs() < 0.1);
//! assert_eq!(result.holes.len(), 12);
//! ```

pub mod change;
pub mod checkerboard;
pub mod contour_match;
pub mod contours;
pub mod edges;
pub mod fit;
pub mod locate;
pub mod offline;
pub mod parts;
pub mod preprocess;
pub mod register;
pub mod skeleton;
pub mod stereo;
pub mod synth;
pub mod triangulate;

use std::path::{Path, PathBuf};

use image::GrayImage;

pub use locate::{locate, locate_outline, LocateParams, Location, Template};
pub use offline::{analyze, analyze_frame, FrameFit, Hole, ModelFit, OfflineParams, OfflineResult, Outline, TurnCheck};
pub use register::{FramePose, HoleProbes, OutlineModel, Registration};

/// A point in image coordinates (pixels; (0, 0) is the centre of the top-left pixel, v down).
pub type PointPx = [f64; 2];

/// Everything that can go wrong in `vision`.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    /// The image file could not be read or decoded.
    #[error("{path}: {reason}")]
    BadImage {
        /// The file that was read.
        path: PathBuf,
        /// What was wrong with it.
        reason: String,
    },
    /// A parameter is outside its valid range.
    #[error("bad parameter {name} = {value}: expected {expected}")]
    BadParameter {
        /// Parameter name.
        name: &'static str,
        /// The value given.
        value: String,
        /// What was expected.
        expected: &'static str,
    },
    /// The image is too small (or empty) for the operation.
    #[error("image of {width}x{height} px is too small: need at least {min_width}x{min_height} px")]
    ImageTooSmall {
        /// Image width, px.
        width: u32,
        /// Image height, px.
        height: u32,
        /// Minimum width, px.
        min_width: u32,
        /// Minimum height, px.
        min_height: u32,
    },
    /// Two images that must match in size do not.
    #[error("image sizes differ: {first:?} vs {second:?}")]
    SizeMismatch {
        /// First image (width, height).
        first: (u32, u32),
        /// Second image (width, height).
        second: (u32, u32),
    },
    /// No frame outline was found in the image.
    #[error("no outline found ({reason})")]
    NoOutline {
        /// Why the candidates were rejected.
        reason: String,
    },
    /// The frame cannot be told from itself turned by 180°.
    #[error("the frame's turn cannot be told: {reason}")]
    Ambiguous {
        /// What was compared.
        reason: String,
    },
    /// The template was not found with enough confidence.
    #[error("template not found: score {score:.3} (need {min_score:.3}), {reason}")]
    NotFound {
        /// Best score reached (0 = nothing matched, 1 = perfect).
        score: f64,
        /// Score needed to accept a match.
        min_score: f64,
        /// Why the best candidate was rejected.
        reason: String,
    },
    /// A template file is malformed.
    #[error("{path}: bad template: {reason}")]
    BadTemplate {
        /// The template file.
        path: PathBuf,
        /// What was wrong with it.
        reason: String,
    },
}

/// Reads a PNG (or any format the `image` crate was built with) as an 8-bit grayscale image.
///
/// Colour images are converted to luma. Empty, truncated or undecodable files give
/// [`VisionError::BadImage`] naming the file.
pub fn load_gray(path: &Path) -> Result<GrayImage, VisionError> {
    let bad = |reason: String| VisionError::BadImage { path: path.to_path_buf(), reason };
    let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    if bytes.is_empty() {
        return Err(bad("empty file".into()));
    }
    let img = image::load_from_memory(&bytes).map_err(|e| bad(format!("not a readable image: {e}")))?;
    if img.width() == 0 || img.height() == 0 {
        return Err(bad("image has zero size".into()));
    }
    Ok(img.into_luma8())
}

/// Returns an error unless the image is at least `min_width` x `min_height` pixels.
pub(crate) fn require_size(img: &GrayImage, min_width: u32, min_height: u32) -> Result<(), VisionError> {
    if img.width() < min_width || img.height() < min_height {
        return Err(VisionError::ImageTooSmall {
            width: img.width(),
            height: img.height(),
            min_width,
            min_height,
        });
    }
    Ok(())
}
