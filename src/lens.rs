//! Lens distortion: the Brown–Conrady model in OpenCV's convention, on normalised image
//! coordinates (`x = X/Z`, `y = Y/Z` in the camera frame, before the intrinsic matrix).
//!
//! ```text
//! r² = x² + y²
//! x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²)
//! y_d = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2 y²) + 2 p2 x y
//! ```
//!
//! It is a formula, like the 2D shapes of `geom`, and shared the same way: the renderer uses it
//! as the true lens of a twin's camera, `calib` as the model it fits to its measurements (the
//! pipeline never sees the true coefficients, only its own estimates). The inverse has no closed
//! form; [`BrownConrady::undistort`] solves it by Newton's method to about 1e-15 in normalised
//! coordinates (1e-11 px for a 5000 px focal length).

use serde::{Deserialize, Serialize};

/// Newton iterations allowed when inverting the distortion; a warm start converges in two or
/// three, a cold start from the distorted point in five to eight over a realistic field of view.
const NEWTON_ITERATIONS: usize = 50;
/// Newton stops once its step is below this, in normalised coordinates.
const NEWTON_TOLERANCE: f64 = 1e-15;
/// A solution is accepted when it reproduces the distorted point to this, normalised.
const ACCEPT_RESIDUAL: f64 = 1e-12;

/// Brown–Conrady distortion coefficients (OpenCV's `k1, k2, p1, p2, k3`), normalised image
/// coordinates. All zero is the ideal pinhole.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct BrownConrady {
    /// First radial coefficient (r²).
    pub k1: f64,
    /// Second radial coefficient (r⁴).
    pub k2: f64,
    /// Third radial coefficient (r⁶).
    pub k3: f64,
    /// First tangential (decentring) coefficient.
    pub p1: f64,
    /// Second tangential (decentring) coefficient.
    pub p2: f64,
}

impl BrownConrady {
    /// No distortion.
    pub const NONE: BrownConrady = BrownConrady { k1: 0.0, k2: 0.0, k3: 0.0, p1: 0.0, p2: 0.0 };

    /// Whether every coefficient is zero.
    pub fn is_none(&self) -> bool {
        *self == BrownConrady::NONE
    }

    /// The coefficients in OpenCV's order `[k1, k2, p1, p2, k3]`.
    pub fn to_opencv(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// The distorted image `(x_d, y_d)` of the ideal normalised point `(x, y)`.
    pub fn distort(&self, x: f64, y: f64) -> [f64; 2] {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        [x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x), y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y]
    }

    /// The Jacobian `∂(x_d, y_d)/∂(x, y)` at `(x, y)`, rows `x_d`, `y_d`.
    pub fn jacobian(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        // d(radial)/d(r²)
        let slope = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        let dxx = radial + 2.0 * x * x * slope + 2.0 * self.p1 * y + 6.0 * self.p2 * x;
        let dxy = 2.0 * x * y * slope + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let dyx = 2.0 * x * y * slope + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let dyy = radial + 2.0 * y * y * slope + 6.0 * self.p1 * y + 2.0 * self.p2 * x;
        [[dxx, dxy], [dyx, dyy]]
    }

    /// The ideal normalised point whose distorted image is `(x_d, y_d)`, by Newton's method from
    /// the distorted point; `None` where there is none (beyond the fold of a strongly barrel
    /// lens, far outside any real field of view).
    pub fn undistort(&self, x_d: f64, y_d: f64) -> Option<[f64; 2]> {
        self.undistort_from(x_d, y_d, [x_d, y_d])
    }

    /// [`BrownConrady::undistort`] from the starting point `start` (a neighbour's solution: two
    /// or three iterations then suffice).
    pub fn undistort_from(&self, x_d: f64, y_d: f64, start: [f64; 2]) -> Option<[f64; 2]> {
        if self.is_none() {
            return Some([x_d, y_d]);
        }
        let [mut x, mut y] = start;
        for _ in 0..NEWTON_ITERATIONS {
            let [fx, fy] = self.distort(x, y);
            let (ex, ey) = (fx - x_d, fy - y_d);
            let [[a, b], [c, d]] = self.jacobian(x, y);
            let det = a * d - b * c;
            if !det.is_finite() || det.abs() < 1e-12 {
                return None;
            }
            let (dx, dy) = ((d * ex - b * ey) / det, (a * ey - c * ex) / det);
            x -= dx;
            y -= dy;
            if dx.abs().max(dy.abs()) < NEWTON_TOLERANCE {
                break;
            }
        }
        let [fx, fy] = self.distort(x, y);
        ((fx - x_d).abs().max((fy - y_d).abs()) < ACCEPT_RESIDUAL && x.is_finite() && y.is_finite()).then_some([x, y])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// OpenCV's `projectPoints` formula written out by hand, term by term, for one point.
    #[test]
    fn distortion_follows_opencvs_convention() {
        let lens = BrownConrady { k1: -0.1, k2: 0.02, k3: 0.003, p1: 0.001, p2: -0.002 };
        let (x, y) = (0.3, -0.2);
        let r2: f64 = 0.09 + 0.04;
        let radial = 1.0 - 0.1 * r2 + 0.02 * r2 * r2 + 0.003 * r2 * r2 * r2;
        let xd = x * radial + 2.0 * 0.001 * x * y + -0.002 * (r2 + 2.0 * x * x);
        let yd = y * radial + 0.001 * (r2 + 2.0 * y * y) + 2.0 * -0.002 * x * y;
        let [u, v] = lens.distort(x, y);
        assert!((u - xd).abs() < 1e-15 && (v - yd).abs() < 1e-15);
        // The same numbers, computed once by hand: r² = 0.13, radial = 0.987344591.
        assert!((u - 0.2954633773).abs() < 1e-10 && (v + 0.1970189182).abs() < 1e-10, "{u} {v}");
        assert_eq!(lens.to_opencv(), [-0.1, 0.02, 0.001, -0.002, 0.003]);
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let lens = BrownConrady { k1: -0.25, k2: 0.08, k3: -0.01, p1: 0.002, p2: 0.0015 };
        for &(x, y) in &[(0.0, 0.0), (0.31, -0.22), (-0.4, 0.1), (0.05, 0.45)] {
            let j = lens.jacobian(x, y);
            let h = 1e-6;
            for (k, (dx, dy)) in [(h, 0.0), (0.0, h)].into_iter().enumerate() {
                let (p, m) = (lens.distort(x + dx, y + dy), lens.distort(x - dx, y - dy));
                for row in 0..2 {
                    let numeric = (p[row] - m[row]) / (2.0 * h);
                    assert!((numeric - j[row][k]).abs() < 1e-8, "({x}, {y}) ∂{row}/∂{k}: {numeric} vs {}", j[row][k]);
                }
            }
        }
    }

    #[test]
    fn undistort_inverts_distort_to_1e_14_over_a_wide_field() {
        let lens = BrownConrady { k1: -0.3, k2: 0.1, k3: -0.02, p1: 2e-3, p2: -1.5e-3 };
        let mut worst = 0.0f64;
        for i in -20..=20 {
            for j in -15..=15 {
                let (x, y) = (i as f64 * 0.025, j as f64 * 0.025);
                let [xd, yd] = lens.distort(x, y);
                let [xu, yu] = lens.undistort(xd, yd).expect("inside the fold");
                worst = worst.max((xu - x).abs().max((yu - y).abs()));
            }
        }
        assert!(worst < 1e-14, "worst round trip {worst:e}");
        assert_eq!(BrownConrady::NONE.undistort(0.3, -0.1), Some([0.3, -0.1]));
    }

    #[test]
    fn undistort_refuses_a_point_beyond_the_fold() {
        // r (1 − r²) peaks at r = 1/√3 with 0.385: no ideal point distorts to radius 0.5.
        let lens = BrownConrady { k1: -1.0, ..BrownConrady::NONE };
        assert_eq!(lens.undistort(0.5, 0.0), None);
        assert!(lens.undistort(0.3, 0.0).is_some());
    }
}
