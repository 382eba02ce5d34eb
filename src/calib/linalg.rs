//! Dense linear-algebra helpers built on nalgebra's QR and symmetric eigen-decomposition.
//!
//! nalgebra 0.35's general SVD can lose accuracy when singular values are close (its
//! `U·Σ·Vᵀ` was off by 0.07 on a well-conditioned 6×3 design matrix here; see
//! dimforge/nalgebra#1172), so least squares goes through Householder QR, null vectors and spreads
//! through the symmetric eigen-decomposition, and the nearest rotation through Horn's quaternion
//! method.

use nalgebra::{DMatrix, Matrix3, Matrix4, Quaternion, Rotation3, SymmetricEigen, UnitQuaternion};

/// Least-squares solution of `a·x = b` (`a` with full column rank) and the leverage of each row
/// (diagonal of the hat matrix); `None` if `a` is rank-deficient.
pub(crate) fn least_squares(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Option<(DMatrix<f64>, Vec<f64>)> {
    let qr = a.clone().qr();
    let (q, r) = (qr.q(), qr.r());
    let scale = r.diagonal().amax();
    if scale.is_nan() || scale <= 0.0 || r.diagonal().iter().any(|d| d.abs() <= 1e-12 * scale) {
        return None;
    }
    let x = r.solve_upper_triangular(&q.tr_mul(b))?;
    let leverage = (0..a.nrows()).map(|i| q.row(i).norm_squared()).collect();
    Some((x, leverage))
}

/// Eigenvalues and eigenvectors (as columns) of a symmetric matrix, eigenvalues in descending order.
pub(crate) fn sorted_eigen(m: &DMatrix<f64>) -> (Vec<f64>, DMatrix<f64>) {
    let eig = SymmetricEigen::new(m.clone());
    let mut order: Vec<usize> = (0..m.nrows()).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
    let values = order.iter().map(|&i| eig.eigenvalues[i]).collect();
    let vectors = DMatrix::from_fn(m.nrows(), m.ncols(), |r, c| eig.eigenvectors[(r, order[c])]);
    (values, vectors)
}

/// Singular values of `m` in descending order (square roots of the eigenvalues of `mᵀm`).
pub(crate) fn singular_values(m: &DMatrix<f64>) -> Vec<f64> {
    sorted_eigen(&m.tr_mul(m)).0.into_iter().map(|l| l.max(0.0).sqrt()).collect()
}

/// The rotation `R` maximising `tr(Rᵀ·m)` (the nearest rotation to `m` in the Frobenius norm,
/// and the orthogonal-Procrustes solution for `m = Σ aᵢ bᵢᵀ`, `aᵢ ≈ R bᵢ`), by Horn's method.
pub(crate) fn nearest_rotation(m: &Matrix3<f64>) -> Rotation3<f64> {
    let s = m.transpose();
    let (xx, xy, xz, yx, yy, yz, zx, zy, zz) = (s[(0, 0)], s[(0, 1)], s[(0, 2)], s[(1, 0)], s[(1, 1)], s[(1, 2)], s[(2, 0)], s[(2, 1)], s[(2, 2)]);
    #[rustfmt::skip]
    let n = Matrix4::new(
        xx + yy + zz, yz - zy,       zx - xz,       xy - yx,
        yz - zy,      xx - yy - zz,  xy + yx,       zx + xz,
        zx - xz,      xy + yx,       -xx + yy - zz, yz + zy,
        xy - yx,      zx + xz,       yz + zy,       -xx - yy + zz,
    );
    let (_, vectors) = sorted_eigen(&DMatrix::from_iterator(4, 4, n.iter().copied()));
    let q = Quaternion::new(vectors[(0, 0)], vectors[(1, 0)], vectors[(2, 0)], vectors[(3, 0)]);
    UnitQuaternion::from_quaternion(q).to_rotation_matrix()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn nearest_rotation_recovers_a_rotation_from_a_scaled_copy() {
        let r = Rotation3::from_scaled_axis(Vector3::new(0.3, -1.2, 2.5));
        let m = r.matrix() * Matrix3::from_diagonal(&Vector3::new(3.0, 2.0, 0.5));
        let m = m + Matrix3::from_fn(|i, j| 1e-3 * (i as f64 - j as f64));
        // For m = R·D with D positive diagonal, the polar factor is R (up to the small perturbation).
        assert!(nearest_rotation(&(r.matrix() * 2.0)).angle_to(&r) < 1e-12);
        assert!(nearest_rotation(&m).angle_to(&r) < 1e-2);
    }

    #[test]
    fn least_squares_solves_the_design_matrix_that_nalgebra_svd_gets_wrong() {
        let pts = [(39.927, 29.853), (413.293, 150.015), (146.640, 270.187), (253.531, 29.851), (626.606, 150.136), (359.986, 269.861)];
        let (mu, mv) = (pts.iter().map(|p| p.0).sum::<f64>() / 6.0, pts.iter().map(|p| p.1).sum::<f64>() / 6.0);
        let scale = 469.2535789974046 / 6f64.sqrt();
        let a = DMatrix::from_fn(6, 3, |i, j| match j {
            0 => (pts[i].0 - mu) / scale,
            1 => (pts[i].1 - mv) / scale,
            _ => 1.0,
        });
        let b = DMatrix::from_fn(6, 1, |i, _| 0.245 * pts[i].0 - 0.1 * pts[i].1 + 3.0);
        let (x, leverage) = least_squares(&a, &b).unwrap();
        assert!((&a * x - b).norm() < 1e-9);
        assert!((leverage.iter().sum::<f64>() - 3.0).abs() < 1e-12);
    }
}
