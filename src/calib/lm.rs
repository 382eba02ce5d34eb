//! A small Levenberg–Marquardt least-squares solver with a numerical Jacobian, and the pose
//! perturbation it works in.

use nalgebra::{DMatrix, DVector, Isometry3, Translation3, UnitQuaternion, Vector3};

/// `pose · exp(δ)` for `δ = [ω; t]` (rotation vector, translation): a local, singularity-free
/// update around `pose`.
pub(crate) fn perturb(pose: &Isometry3<f64>, delta: &[f64]) -> Isometry3<f64> {
    let step = Isometry3::from_parts(
        Translation3::new(delta[3], delta[4], delta[5]),
        UnitQuaternion::from_scaled_axis(Vector3::new(delta[0], delta[1], delta[2])),
    );
    pose * step
}

/// Minimise `|f(x)|²` from `x0`; returns the best `x` found. Central differences with step `h`
/// give the Jacobian; stops after `max_iter` accepted steps or when the cost stops decreasing.
pub(crate) fn levenberg_marquardt(x0: DVector<f64>, f: impl Fn(&DVector<f64>) -> DVector<f64>, h: f64, max_iter: usize) -> DVector<f64> {
    let n = x0.len();
    let mut x = x0;
    let mut r = f(&x);
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    for _ in 0..max_iter {
        let mut jac = DMatrix::zeros(r.len(), n);
        for k in 0..n {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[k] += h;
            xm[k] -= h;
            jac.set_column(k, &((f(&xp) - f(&xm)) / (2.0 * h)));
        }
        let jtj = jac.tr_mul(&jac);
        let jtr = jac.tr_mul(&r);
        loop {
            let mut a = jtj.clone();
            for i in 0..n {
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
            }
            let step = a.cholesky().map(|c| c.solve(&(-&jtr)));
            if let Some(dx) = step {
                let xn = &x + &dx;
                let rn = f(&xn);
                let cn = rn.norm_squared();
                if cn.is_finite() && cn <= cost {
                    let converged = cost - cn <= 1e-14 * cost.max(1e-300) || dx.norm() < 1e-14;
                    (x, r, cost) = (xn, rn, cn);
                    lambda = (lambda / 10.0).max(1e-12);
                    if converged {
                        return x;
                    }
                    break;
                }
            }
            lambda *= 10.0;
            if lambda > 1e12 {
                return x;
            }
        }
    }
    x
}
