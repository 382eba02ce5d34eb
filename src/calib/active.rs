//! Online active-vision self-calibration (seed 000, eqs. 9–10): the robot moves the eye-in-hand
//! camera by known steps and the fixed target's pixel shift gives the pixel size along robot X and
//! Y (`d_x = L_x / P_x`, `d_y = L_y / P_y`).
//!
//! Generalised to any number of stations: the target's pixel position is fitted by least squares as
//! an affine function of the robot position, `p = p0 + J·r`, so noise averages out and a camera
//! that is rotated against the robot axes (every real one) is measured instead of assumed away.
//! With three stations (start, one X step, one Y step) and aligned axes this is exactly eqs. 9–10.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::affine::{apply, check_spread, fit_affine};
use super::error::CalibError;

/// One station: where the robot was, and where the (fixed) target appeared in the image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActiveStation {
    /// Robot position (encoder reading or commanded move) [X, Y], mm.
    pub robot_mm: [f64; 2],
    /// Target position in the image [u, v], pixels.
    pub target_px: [f64; 2],
}

/// The result of an active-vision calibration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActiveCalibration {
    /// Eq. 9: robot X travel per pixel of target shift, mm/px.
    pub d_x_mm_per_px: f64,
    /// Eq. 10: robot Y travel per pixel of target shift, mm/px.
    pub d_y_mm_per_px: f64,
    /// Angle from image +u to the image direction of robot +X, degrees, positive towards +v.
    /// The camera rides on the robot, so the target shifts the opposite way: this is the direction
    /// of `−J·x̂`.
    pub x_axis_angle_deg: f64,
    /// Angle from image +u to the image direction of robot +Y, degrees, positive towards +v.
    pub y_axis_angle_deg: f64,
    /// How far the two robot axes are from perpendicular in the image, degrees
    /// (|angle between them| − 90).
    pub skew_deg: f64,
    /// `J`: target shift in pixels per mm of robot motion, row by row ([du/dX, du/dY], [dv/dX, dv/dY]).
    pub px_per_mm: [[f64; 2]; 2],
    /// RMS distance between the observed and the fitted target positions, pixels.
    pub residual_rms_px: f64,
}

/// Fit eqs. 9–10 over `stations` (at least three, robot positions not collinear).
pub fn active_vision_calibration(stations: &[ActiveStation]) -> Result<ActiveCalibration, CalibError> {
    let robot: Vec<Vector2<f64>> = stations.iter().map(|s| Vector2::from(s.robot_mm)).collect();
    let px: Vec<Vector2<f64>> = stations.iter().map(|s| Vector2::from(s.target_px)).collect();
    let fit = fit_affine(&robot, &px, "active-calibration robot positions")?;
    let jx = Vector2::new(fit.m[(0, 0)], fit.m[(1, 0)]);
    let jy = Vector2::new(fit.m[(0, 1)], fit.m[(1, 1)]);
    // The target must visibly shift along two independent image directions.
    check_spread(&[Vector2::zeros(), jx, jy], "active-calibration target shifts per robot step")?;
    let angle = |d: Vector2<f64>| (-d.y).atan2(-d.x).to_degrees();
    let (ax, ay) = (angle(jx), angle(jy));
    let between = (ay - ax + 540.0).rem_euclid(360.0) - 180.0;
    let rms = (robot.iter().zip(&px).map(|(r, p)| (p - apply(&fit.m, r)).norm_squared()).sum::<f64>() / stations.len() as f64).sqrt();
    Ok(ActiveCalibration {
        d_x_mm_per_px: 1.0 / jx.norm(),
        d_y_mm_per_px: 1.0 / jy.norm(),
        x_axis_angle_deg: ax,
        y_axis_angle_deg: ay,
        skew_deg: between.abs() - 90.0,
        px_per_mm: [[jx.x, jy.x], [jx.y, jy.y]],
        residual_rms_px: rms,
    })
}
