//! Nine-point calibration (seed 000, eq. 11, Section 5.3.2, Table 9, eq. 19): the least-squares
//! affine map from image pixels to robot millimetres, with residuals and outlier rejection.
//!
//! Each pair is a target's pixel position in the online camera's image and the robot's encoder
//! reading once its nozzle-centre laser points at that target. Fitting the paper's own nine pairs
//! (Table 9) gives `M13 ≈ 88.92 mm`; eq. 19 prints 89.9156, a typo (the other five entries agree
//! with the fit to the printed digits): the data is trusted.

use nalgebra::{Matrix2x3, Vector2};
use serde::{Deserialize, Serialize};

use super::affine::{apply, fit_affine};
use super::error::CalibError;

/// One calibration pair: pixel position of the target and the robot's reading at it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PointPair {
    /// Pixel column of the target (0 = centre of the leftmost pixel).
    pub u_px: f64,
    /// Pixel row of the target (0 = centre of the top pixel, v down).
    pub v_px: f64,
    /// Robot X at the target, mm.
    pub x_mm: f64,
    /// Robot Y at the target, mm.
    pub y_mm: f64,
}

/// The map of eq. 11: `[X_w, Y_w] = M · [u, v, 1]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PixelToRobot {
    /// `M` row by row, mm per pixel in the first two columns and mm in the third.
    pub m: [[f64; 3]; 2],
}

impl PixelToRobot {
    /// Robot coordinates (mm) of a pixel position.
    pub fn apply(&self, u_px: f64, v_px: f64) -> [f64; 2] {
        let p = apply(&self.matrix(), &Vector2::new(u_px, v_px));
        [p.x, p.y]
    }

    /// Length in mm of one pixel step along u and along v (the paper's `d_x`, `d_y` from Table 9).
    pub fn mm_per_px(&self) -> [f64; 2] {
        let m = &self.m;
        [m[0][0].hypot(m[1][0]), m[0][1].hypot(m[1][1])]
    }

    /// `M` as a nalgebra matrix.
    pub fn matrix(&self) -> Matrix2x3<f64> {
        let m = &self.m;
        Matrix2x3::new(m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2])
    }

    fn from_matrix(m: &Matrix2x3<f64>) -> Self {
        Self { m: [[m[(0, 0)], m[(0, 1)], m[(0, 2)]], [m[(1, 0)], m[(1, 1)], m[(1, 2)]]] }
    }
}

/// When a point counts as an outlier during [`fit_nine_point`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OutlierRule {
    /// A point is dropped when its leave-one-out residual exceeds `k_mad` times the median
    /// leave-one-out residual (the median absolute deviation of the residual vectors about zero,
    /// about 1.18 σ for isotropic Gaussian noise) ...
    pub k_mad: f64,
    /// ... and also exceeds this floor (mm), so that a clean set is never thinned out.
    pub floor_mm: f64,
    /// Never drop more than this many points.
    pub max_dropped: usize,
    /// Never go below this many kept points (at least 4: three pairs fit exactly and test nothing).
    pub min_kept: usize,
}

impl OutlierRule {
    /// No outlier rejection: every pair is kept.
    pub const NONE: Self = Self { k_mad: f64::INFINITY, floor_mm: f64::INFINITY, max_dropped: 0, min_kept: 3 };
}

impl Default for OutlierRule {
    /// k = 3 MADs (about 3.5 σ), a 0.1 mm floor, at most three points dropped, at least six kept.
    fn default() -> Self {
        Self { k_mad: 3.0, floor_mm: 0.1, max_dropped: 3, min_kept: 6 }
    }
}

/// A pair that [`fit_nine_point`] left out.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DroppedPair {
    /// Index of the pair in the input.
    pub index: usize,
    /// Its leave-one-out residual when it was dropped (distance from the pair's robot reading to
    /// the prediction of a fit without it), mm.
    pub residual_mm: f64,
}

/// The result of a nine-point calibration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NinePointFit {
    /// The fitted map (on the kept pairs).
    pub map: PixelToRobot,
    /// Distance between each input pair's robot reading and the map's prediction, mm, in input
    /// order (dropped pairs included).
    pub residuals_mm: Vec<f64>,
    /// RMS of the kept pairs' residuals, mm.
    pub rms_mm: f64,
    /// Largest kept residual, mm.
    pub max_mm: f64,
    /// The pairs dropped as outliers, in the order they were dropped.
    pub dropped: Vec<DroppedPair>,
}

/// Fit eq. 11 to `pairs` by least squares (QR on normalised pixel coordinates), then reject
/// outliers one at a time under `rule` (worst leave-one-out residual first, refit after each).
///
/// Errors: fewer than three pairs, a non-finite value, or pixel positions that are collinear or
/// coincident (see [`CalibError::Degenerate`]).
pub fn fit_nine_point(pairs: &[PointPair], rule: &OutlierRule) -> Result<NinePointFit, CalibError> {
    const WHAT: &str = "nine-point calibration pairs";
    let px: Vec<Vector2<f64>> = pairs.iter().map(|p| Vector2::new(p.u_px, p.v_px)).collect();
    let mm: Vec<Vector2<f64>> = pairs.iter().map(|p| Vector2::new(p.x_mm, p.y_mm)).collect();
    let mut kept: Vec<usize> = (0..pairs.len()).collect();
    let mut dropped = Vec::new();
    let mut fit = fit_affine(&px, &mm, WHAT)?;
    let min_kept = rule.min_kept.max(4);
    while dropped.len() < rule.max_dropped && kept.len() > min_kept {
        // Leave-one-out residual of an affine least-squares fit: r_i / (1 − h_ii).
        let loo: Vec<f64> = kept
            .iter()
            .zip(&fit.leverage)
            .map(|(&i, &h)| if h < 1.0 - 1e-9 { (mm[i] - apply(&fit.m, &px[i])).norm() / (1.0 - h) } else { 0.0 })
            .collect();
        let threshold = (rule.k_mad * median(&loo)).max(rule.floor_mm);
        let Some((worst, &residual_mm)) = loo.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else { break };
        if residual_mm <= threshold {
            break;
        }
        // A candidate whose removal would make the rest degenerate is kept.
        let rest: Vec<usize> = kept.iter().copied().filter(|&i| i != kept[worst]).collect();
        let Ok(refit) = fit_affine(&pick(&px, &rest), &pick(&mm, &rest), WHAT) else { break };
        dropped.push(DroppedPair { index: kept[worst], residual_mm });
        kept = rest;
        fit = refit;
    }
    let residuals_mm: Vec<f64> = px.iter().zip(&mm).map(|(p, m)| (m - apply(&fit.m, p)).norm()).collect();
    let kept_res: Vec<f64> = kept.iter().map(|&i| residuals_mm[i]).collect();
    Ok(NinePointFit {
        map: PixelToRobot::from_matrix(&fit.m),
        rms_mm: (kept_res.iter().map(|r| r * r).sum::<f64>() / kept_res.len() as f64).sqrt(),
        max_mm: kept_res.iter().copied().fold(0.0, f64::max),
        residuals_mm,
        dropped,
    })
}

fn pick(v: &[Vector2<f64>], idx: &[usize]) -> Vec<Vector2<f64>> {
    idx.iter().map(|&i| v[i]).collect()
}

fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}
