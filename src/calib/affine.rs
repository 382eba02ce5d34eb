//! The least-squares 2D affine fit shared by the nine-point and the active-vision calibrations.

use nalgebra::{DMatrix, Matrix2x3, Vector2};

use super::linalg::{least_squares, singular_values};

use super::error::{check_values, CalibError};

/// Smallest allowed ratio of the smaller to the larger singular value of the centred inputs: below
/// it the points lie (numerically) on a line and the map across that line is not determined.
pub(crate) const MIN_SPREAD_RATIO: f64 = 1e-3;

/// A fitted map `output = m · [input; 1]` and the leverage of each point.
pub(crate) struct AffineFit {
    /// The 2×3 map.
    pub m: Matrix2x3<f64>,
    /// Diagonal of the hat matrix: how strongly each point pulls the fit towards itself (0..1).
    pub leverage: Vec<f64>,
}

/// Least-squares affine map from `inputs` to `outputs` (≥ 3 pairs, not collinear), solved on
/// centred and scaled inputs (QR). `what` names the points in errors.
pub(crate) fn fit_affine(inputs: &[Vector2<f64>], outputs: &[Vector2<f64>], what: &'static str) -> Result<AffineFit, CalibError> {
    if inputs.len() != outputs.len() {
        return Err(CalibError::LengthMismatch { what, left: inputs.len(), right: outputs.len() });
    }
    let n = inputs.len();
    if n < 3 {
        return Err(CalibError::TooFew { what, needed: 3, got: n });
    }
    let flat: Vec<f64> = inputs.iter().chain(outputs).flat_map(|p| [p.x, p.y]).collect();
    check_values(what, &flat, false)?;

    let (mean, spread) = check_spread(inputs, what)?;
    let centred = DMatrix::from_fn(n, 2, |i, j| inputs[i][j] - mean[j]);
    let scale = spread / (n as f64).sqrt();
    let design = DMatrix::from_fn(n, 3, |i, j| if j < 2 { centred[(i, j)] / scale } else { 1.0 });
    let rhs = DMatrix::from_fn(n, 2, |i, j| outputs[i][j]);
    let (coef, leverage) = least_squares(&design, &rhs).ok_or(CalibError::Degenerate { what, ratio: 0.0, min_ratio: MIN_SPREAD_RATIO })?;

    let mut m = Matrix2x3::zeros();
    for r in 0..2 {
        let (a, b, c) = (coef[(0, r)] / scale, coef[(1, r)] / scale, coef[(2, r)]);
        m[(r, 0)] = a;
        m[(r, 1)] = b;
        m[(r, 2)] = c - a * mean.x - b * mean.y;
    }
    Ok(AffineFit { m, leverage })
}

/// Check that 2D points span the plane; returns their centroid and the larger singular value of
/// the centred points (their spread along the main direction).
pub(crate) fn check_spread(points: &[Vector2<f64>], what: &'static str) -> Result<(Vector2<f64>, f64), CalibError> {
    let n = points.len();
    let mean = points.iter().sum::<Vector2<f64>>() / n as f64;
    let centred = DMatrix::from_fn(n, 2, |i, j| points[i][j] - mean[j]);
    let spread = singular_values(&centred);
    let ratio = if spread[0] > 0.0 { spread[1] / spread[0] } else { 0.0 };
    if ratio < MIN_SPREAD_RATIO {
        return Err(CalibError::Degenerate { what, ratio, min_ratio: MIN_SPREAD_RATIO });
    }
    Ok((mean, spread[0]))
}

/// Apply a 2×3 affine map to a point.
pub(crate) fn apply(m: &Matrix2x3<f64>, p: &Vector2<f64>) -> Vector2<f64> {
    m.fixed_view::<2, 2>(0, 0) * p + m.column(2)
}
