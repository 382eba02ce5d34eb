//! The UR5's nominal model, as the pipeline knows it from the data sheet (seed 001 Table 1 and
//! eqs. 1–4): the DH table, forward kinematics, the closed-form inverse kinematics with all eight
//! solutions, singularities, joint limits and the choice of the solution nearest the arm's
//! current joints; trajectories ([`trajectory`]) and the arm's collision geometry
//! ([`collision`]) build on it.
//!
//! The world's arm is the URDF multibody (the truth, which a scenario may make differ from the
//! data sheet); this model is what the controller plans with.
//!
//! Frames: the DH base frame (z up along joint 1) and DH frame 6, `tool0` (the flange, z out of
//! it). Standard DH: `ⁱ⁻¹Tᵢ = Rz(θᵢ) · Tz(dᵢ) · Tx(aᵢ) · Rx(αᵢ)`.

pub mod collision;
pub mod trajectory;

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// One row of a DH table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhRow {
    /// Link length aᵢ, m.
    pub a_m: f64,
    /// Link twist αᵢ, rad.
    pub alpha_rad: f64,
    /// Link offset dᵢ, m.
    pub d_m: f64,
}

/// The UR5's DH table as its data sheet gives it (seed 001 Table 1; the paper prints d₁ as
/// 89.459 mm, the data sheet and the URDF have 89.159 mm).
pub const UR5_DH: [DhRow; 6] = [
    DhRow { a_m: 0.0, alpha_rad: FRAC_PI_2, d_m: 0.089159 },
    DhRow { a_m: -0.425, alpha_rad: 0.0, d_m: 0.0 },
    DhRow { a_m: -0.39225, alpha_rad: 0.0, d_m: 0.0 },
    DhRow { a_m: 0.0, alpha_rad: FRAC_PI_2, d_m: 0.10915 },
    DhRow { a_m: 0.0, alpha_rad: -FRAC_PI_2, d_m: 0.09465 },
    DhRow { a_m: 0.0, alpha_rad: 0.0, d_m: 0.0823 },
];

/// The UR5's joint limits, rad: ±360° on every joint but the elbow's ±180° (as the URDF has them;
/// seed 001 Table 1 lists tighter working ranges, which a scenario can set).
pub const UR5_LIMITS_RAD: [[f64; 2]; 6] = [[-TAU, TAU], [-TAU, TAU], [-PI, PI], [-TAU, TAU], [-TAU, TAU], [-TAU, TAU]];

/// Below this |sin θ₅| the wrist is singular: θ₄ and θ₆ turn about the same axis and only their
/// sum is determined.
pub const WRIST_SINGULAR_EPS: f64 = 1e-9;

/// What the kinematics refuse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// The DH table is not of the UR family's form that the closed-form solution needs.
    #[error("DH row {row}: {problem} (the closed-form inverse kinematics needs the UR form: α = 90°, 0, 0, 90°, −90°, 0; a₁ = a₄ = a₅ = a₆ = 0; d₂ = d₃ = 0)")]
    NotUrForm {
        /// The row, 1–6.
        row: usize,
        /// What differs.
        problem: String,
    },
    /// A joint limit that is not an interval.
    #[error("joint {joint}: limits [{min_deg}, {max_deg}]° are not an interval")]
    BadLimits {
        /// Joint, 1–6.
        joint: usize,
        /// Lower limit, degrees.
        min_deg: f64,
        /// Upper limit, degrees.
        max_deg: f64,
    },
    /// No joint vector reaches the pose.
    #[error("the pose is out of reach")]
    OutOfReach,
    /// Every solution has a joint outside its limits.
    #[error("every solution has a joint outside its limits (nearest: joint {joint} at {angle_deg:.2}°, limits [{min_deg:.1}, {max_deg:.1}]°)")]
    OutsideLimits {
        /// Joint, 1–6.
        joint: usize,
        /// Its angle, degrees.
        angle_deg: f64,
        /// Lower limit, degrees.
        min_deg: f64,
        /// Upper limit, degrees.
        max_deg: f64,
    },
    /// A value that is not a finite number.
    #[error("{what} is not finite")]
    NonFinite {
        /// Which value.
        what: &'static str,
    },
}

/// One closed-form solution of the inverse kinematics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// The joint angles, rad, each in (−π, π].
    pub joints_rad: [f64; 6],
    /// The wrist is singular (sin θ₅ ≈ 0): θ₆ was taken from the hint and θ₄ made up the rest.
    pub wrist_singular: bool,
}

/// The arm's nominal model: DH table and joint limits.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmModel {
    dh: [DhRow; 6],
    limits_rad: [[f64; 2]; 6],
    /// Each row's twist as a rotation about x.
    twists: [UnitQuaternion<f64>; 6],
}

impl ArmModel {
    /// The UR5 of the data sheet.
    pub fn ur5() -> ArmModel {
        ArmModel::new(UR5_DH, UR5_LIMITS_RAD).expect("the UR5's table has the UR form")
    }

    /// A model of the UR family from its DH table and joint limits (rad); refused unless the table
    /// has the form the closed-form inverse kinematics solves.
    pub fn new(dh: [DhRow; 6], limits_rad: [[f64; 2]; 6]) -> Result<ArmModel, KinematicsError> {
        let alphas = [FRAC_PI_2, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2, 0.0];
        for (i, (row, alpha)) in dh.iter().zip(alphas).enumerate() {
            let bad = |problem: String| Err(KinematicsError::NotUrForm { row: i + 1, problem });
            if ![row.a_m, row.alpha_rad, row.d_m].iter().all(|v| v.is_finite()) {
                return bad("a value is not finite".into());
            }
            if (row.alpha_rad - alpha).abs() > 1e-12 {
                return bad(format!("α = {:.6}°", row.alpha_rad.to_degrees()));
            }
            if matches!(i, 0 | 3 | 4 | 5) && row.a_m != 0.0 {
                return bad(format!("a = {} m", row.a_m));
            }
            if matches!(i, 1 | 2) && row.d_m != 0.0 {
                return bad(format!("d = {} m", row.d_m));
            }
        }
        if dh[1].a_m == 0.0 || dh[2].a_m == 0.0 || dh[5].d_m == 0.0 {
            return Err(KinematicsError::NotUrForm { row: 2, problem: "a₂, a₃ and d₆ must not be 0".into() });
        }
        for (j, [lo, hi]) in limits_rad.iter().enumerate() {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(KinematicsError::BadLimits { joint: j + 1, min_deg: lo.to_degrees(), max_deg: hi.to_degrees() });
            }
        }
        let twists = dh.map(|r| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), r.alpha_rad));
        Ok(ArmModel { dh, limits_rad, twists })
    }

    /// The same model with other joint limits (rad).
    pub fn with_limits(&self, limits_rad: [[f64; 2]; 6]) -> Result<ArmModel, KinematicsError> {
        ArmModel::new(self.dh, limits_rad)
    }

    /// The DH table.
    pub fn dh(&self) -> &[DhRow; 6] {
        &self.dh
    }

    /// The joint limits, rad.
    pub fn limits_rad(&self) -> &[[f64; 2]; 6] {
        &self.limits_rad
    }

    /// Link `i`'s transform ⁱ⁻¹Tᵢ at joint angle `theta` (`i` 0-based).
    pub fn link(&self, i: usize, theta: f64) -> Isometry3<f64> {
        let r = &self.dh[i];
        let (s, c) = theta.sin_cos();
        let (sh, ch) = (theta / 2.0).sin_cos();
        let rz = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(ch, 0.0, 0.0, sh));
        Isometry3::from_parts(Translation3::new(r.a_m * c, r.a_m * s, r.d_m), rz * self.twists[i])
    }

    /// Every DH frame's pose in the base frame: frames 1 to 6 (frame 6 is `tool0`).
    pub fn frames(&self, q: &[f64; 6]) -> [Isometry3<f64>; 6] {
        let mut t = Isometry3::identity();
        std::array::from_fn(|i| {
            t *= self.link(i, q[i]);
            t
        })
    }

    /// Forward kinematics (eq. 4): `tool0` in the base frame.
    pub fn forward(&self, q: &[f64; 6]) -> Isometry3<f64> {
        (0..6).fold(Isometry3::identity(), |t, i| t * self.link(i, q[i]))
    }

    /// The closed-form inverse kinematics: every joint vector (angles in (−π, π]) whose `tool0`
    /// is at `pose` in the base frame — up to eight: shoulder left/right × wrist flipped or not
    /// × elbow up/down; fewer where branches coincide (the arm stretched, the wrist centre on the
    /// shoulder's circle) and none out of reach. At a wrist singularity θ₆ is `q6_hint` (the
    /// current θ₆, so that the wrist does not spin) and θ₄ takes the rest.
    pub fn inverse(&self, pose: &Isometry3<f64>, q6_hint: f64) -> Vec<IkSolution> {
        let [a2, a3, d4, d6] = [self.dh[1].a_m, self.dh[2].a_m, self.dh[3].d_m, self.dh[5].d_m];
        let r = pose.rotation.to_rotation_matrix();
        let m = r.matrix();
        let (n, o, a) = (m.column(0), m.column(1), m.column(2));
        let p = pose.translation.vector;
        let mut out = Vec::with_capacity(8);
        // The wrist centre, and θ₁ from its distance to the base axis (the shoulder offset d₄).
        let p5 = p - a * d6;
        let rho = p5.x.hypot(p5.y);
        if rho < d4.abs() || !rho.is_finite() {
            return out;
        }
        let phi = p5.y.atan2(p5.x);
        let s = (d4 / rho).clamp(-1.0, 1.0).asin();
        let shoulder = if (rho - d4.abs()).abs() < 1e-15 { vec![phi + s] } else { vec![phi + s, phi + PI - s] };
        for q1 in shoulder {
            let (s1, c1) = q1.sin_cos();
            // w: joint 2's axis direction; the tool's axes along it give θ₅ and θ₆.
            let (nw, ow, aw) = (n.x * s1 - n.y * c1, o.x * s1 - o.y * c1, a.x * s1 - a.y * c1);
            let s5_abs = nw.hypot(ow);
            let wrists: Vec<(f64, f64, bool)> = if s5_abs < WRIST_SINGULAR_EPS {
                vec![(if aw > 0.0 { 0.0 } else { PI }, q6_hint, true)]
            } else {
                [1.0, -1.0].iter().map(|&sign| {
                    let s5 = sign * s5_abs;
                    (s5.atan2(aw), (-ow / s5).atan2(nw / s5), false)
                }).collect()
            };
            for (q5, q6, wrist_singular) in wrists {
                // The planar 3R chain of joints 2–4: ¹T₄ = ⁰T₁⁻¹ · T · ⁵T₆⁻¹ · ⁴T₅⁻¹.
                let t14 = self.link(0, q1).inverse() * pose * self.link(5, q6).inverse() * self.link(4, q5).inverse();
                let (x, y) = (t14.translation.x, t14.translation.y);
                let r14 = t14.rotation.to_rotation_matrix();
                let q234 = r14[(1, 0)].atan2(r14[(0, 0)]);
                let c3 = (x * x + y * y - a2 * a2 - a3 * a3) / (2.0 * a2 * a3);
                if !(c3.abs() <= 1.0 + 1e-10) {
                    continue;
                }
                let q3a = c3.clamp(-1.0, 1.0).acos();
                let elbows = if q3a == 0.0 || q3a == PI { vec![q3a] } else { vec![q3a, -q3a] };
                for q3 in elbows {
                    let q2 = y.atan2(x) - (a3 * q3.sin()).atan2(a2 + a3 * q3.cos());
                    let q4 = q234 - q2 - q3;
                    out.push(IkSolution { joints_rad: [q1, q2, q3, q4, q5, q6].map(wrap_pi), wrist_singular });
                }
            }
        }
        out
    }

    /// Whether every joint of `q` lies within the limits.
    pub fn within_limits(&self, q: &[f64; 6]) -> bool {
        q.iter().zip(&self.limits_rad).all(|(v, [lo, hi])| *v >= *lo && *v <= *hi)
    }

    /// The joint vector reaching `pose` nearest to `current` (largest joint difference smallest,
    /// then the sum of squares): among the closed-form solutions and their copies shifted by
    /// whole turns, those within the limits. At a wrist singularity θ₆ stays at `current`'s.
    pub fn nearest(&self, pose: &Isometry3<f64>, current: &[f64; 6]) -> Result<[f64; 6], KinematicsError> {
        if !current.iter().all(|v| v.is_finite()) {
            return Err(KinematicsError::NonFinite { what: "the current joint vector" });
        }
        let solutions = self.inverse(pose, current[5]);
        if solutions.is_empty() {
            return Err(KinematicsError::OutOfReach);
        }
        let mut best: Option<([f64; 6], (f64, f64))> = None;
        let mut nearest_violation: Option<(usize, f64, f64)> = None;
        for s in &solutions {
            let mut q = [0.0; 6];
            let mut ok = true;
            for j in 0..6 {
                match self.nearest_turn(j, s.joints_rad[j], current[j]) {
                    Some(v) => q[j] = v,
                    None => {
                        ok = false;
                        let [lo, hi] = self.limits_rad[j];
                        let excess = (lo - s.joints_rad[j]).max(s.joints_rad[j] - hi);
                        if nearest_violation.is_none_or(|(_, _, e)| excess < e) {
                            nearest_violation = Some((j, s.joints_rad[j], excess));
                        }
                    }
                }
            }
            if !ok {
                continue;
            }
            let key = joint_distance(&q, current);
            if best.as_ref().is_none_or(|(_, k)| key < *k) {
                best = Some((q, key));
            }
        }
        match best {
            Some((q, _)) => Ok(q),
            None => {
                let (j, v, _) = nearest_violation.expect("a refused solution was recorded");
                let [lo, hi] = self.limits_rad[j];
                Err(KinematicsError::OutsideLimits { joint: j + 1, angle_deg: v.to_degrees(), min_deg: lo.to_degrees(), max_deg: hi.to_degrees() })
            }
        }
    }

    /// Of `angle + 2πk` within joint `j`'s limits, the one nearest `reference`.
    fn nearest_turn(&self, j: usize, angle: f64, reference: f64) -> Option<f64> {
        let [lo, hi] = self.limits_rad[j];
        let k = ((reference - angle) / TAU).round();
        [k, k - 1.0, k + 1.0]
            .iter()
            .map(|k| angle + k * TAU)
            .filter(|v| *v >= lo && *v <= hi)
            .min_by(|a, b| (a - reference).abs().total_cmp(&(b - reference).abs()))
    }
}

/// How far apart two joint vectors are: the largest joint difference, then the sum of squares.
pub fn joint_distance(a: &[f64; 6], b: &[f64; 6]) -> (f64, f64) {
    let d = a.iter().zip(b).map(|(x, y)| (x - y).abs());
    (d.clone().fold(0.0, f64::max), d.map(|v| v * v).sum())
}

/// An angle wrapped to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    if w > PI { w - TAU } else { w }
}

/// A rotation from roll, pitch, yaw (rad) with R = Rz(yaw) · Ry(pitch) · Rx(roll).
pub fn rotation_rpy(rx: f64, ry: f64, rz: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(rx, ry, rz)
}

/// A rotation's roll, pitch, yaw (rad) with R = Rz(yaw) · Ry(pitch) · Rx(roll).
pub fn rpy(r: &UnitQuaternion<f64>) -> [f64; 3] {
    let (x, y, z) = r.euler_angles();
    [x, y, z]
}

/// The tool pointing straight down (its z along the base's −z), turned by `yaw` about the
/// vertical: tool x at `yaw` from the base's x.
pub fn tool_down(yaw_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad) * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_closed_form_returns_the_joint_vector_it_came_from() {
        let m = ArmModel::ur5();
        for q in [[0.3, -1.2, 1.4, -0.5, 1.1, 0.7], [-2.0, -0.6, -1.9, 2.2, -0.8, -2.5], [1.0, -2.0, 0.5, 0.3, 2.0, 0.1]] {
            let t = m.forward(&q);
            let sols = m.inverse(&t, 0.0);
            assert_eq!(sols.len(), 8, "{q:?}");
            for s in &sols {
                let e = m.forward(&s.joints_rad).inverse() * t;
                assert!(e.translation.vector.norm() < 1e-12 && e.rotation.angle() < 1e-12, "{q:?} -> {s:?}");
            }
            assert!(sols.iter().any(|s| s.joints_rad.iter().zip(&q).all(|(a, b)| wrap_pi(a - b).abs() < 1e-9)), "{q:?} not in {sols:?}");
        }
    }

    #[test]
    fn at_the_wrist_singularity_theta6_is_the_hint_and_the_pose_is_kept() {
        let m = ArmModel::ur5();
        let q = [0.4, -1.3, 1.2, -1.0, 0.0, 0.9];
        let t = m.forward(&q);
        let sols = m.inverse(&t, 0.9);
        // The shoulder configuration the joints came from is singular; the other is not.
        assert!(sols.iter().any(|s| s.wrist_singular) && sols.iter().any(|s| !s.wrist_singular), "{sols:?}");
        for s in &sols {
            let e = m.forward(&s.joints_rad).inverse() * t;
            assert!(e.translation.vector.norm() < 1e-9 && e.rotation.angle() < 1e-9, "{s:?}");
        }
        assert!(sols.iter().any(|s| s.joints_rad.iter().zip(&q).all(|(a, b)| wrap_pi(a - b).abs() < 1e-9)));
    }

    #[test]
    fn nearest_keeps_the_configuration_and_unwraps_whole_turns() {
        let m = ArmModel::ur5();
        let q = [0.3, -1.2, 1.4, -0.5, 1.1, 5.9];
        let near = m.nearest(&m.forward(&q), &[0.31, -1.21, 1.39, -0.49, 1.1, 5.8]).unwrap();
        assert!(near.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-9), "{near:?}");
        let tight = m.with_limits([[-1.0, 1.0]; 6]).unwrap();
        assert!(matches!(tight.nearest(&m.forward(&[0.0, -2.0, 2.5, 0.0, 1.0, 0.0]), &[0.0; 6]), Err(KinematicsError::OutsideLimits { .. })));
        assert_eq!(m.nearest(&Isometry3::translation(2.0, 0.0, 0.0), &[0.0; 6]), Err(KinematicsError::OutOfReach));
    }

    #[test]
    fn a_table_not_of_the_ur_form_is_refused() {
        let mut dh = UR5_DH;
        dh[3].a_m = 0.01;
        assert!(matches!(ArmModel::new(dh, UR5_LIMITS_RAD), Err(KinematicsError::NotUrForm { row: 4, .. })));
        assert!(matches!(ArmModel::new(UR5_DH, [[1.0, -1.0]; 6]), Err(KinematicsError::BadLimits { joint: 1, .. })));
    }
}
