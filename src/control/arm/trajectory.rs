//! Trajectories of the nominal arm under velocity and acceleration limits: joint-space moves
//! (every joint on one rest-to-rest trapezoidal time scaling, so that they start and arrive
//! together) and Cartesian lines (the tool's position on a straight line and its orientation on
//! the shortest arc, on one time scaling, solved by the inverse kinematics nearest to the last
//! sample and stretched in time until every joint keeps its limits). A line may be planned in a
//! frame that drifts at a constant velocity (a conveyor's): the tool then moves along the line
//! relative to the drifting frame, as industrial conveyor tracking plans it.

use nalgebra::{Isometry3, Translation3, Vector3};

use super::collision::{CellObstacles, Clearance, ToolGeometry};
use super::{ArmModel, KinematicsError};

/// Joint-space limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Largest speed per joint, rad/s.
    pub speed_rad_s: [f64; 6],
    /// Largest acceleration per joint, rad/s².
    pub accel_rad_s2: [f64; 6],
}

/// Cartesian limits of the tool.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianLimits {
    /// Largest linear speed, m/s.
    pub speed_m_s: f64,
    /// Largest linear acceleration, m/s².
    pub accel_m_s2: f64,
    /// Largest angular speed, rad/s.
    pub angular_speed_rad_s: f64,
    /// Largest angular acceleration, rad/s².
    pub angular_accel_rad_s2: f64,
}

/// What a planner refuses.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A pose on the way cannot be reached within the joint limits.
    #[error("at {at_s:.3} s of the move: {error}")]
    Kinematics {
        /// Time into the move, s.
        at_s: f64,
        /// Why.
        error: KinematicsError,
    },
    /// The line cannot be followed without a joint jumping (it passes a singularity or changes
    /// configuration) or without exceeding a joint's speed even slowed down.
    #[error("the line cannot be followed within the joint limits: joint {joint} would need {speed_rad_s:.2} rad/s at {at_s:.3} s")]
    JointSpeed {
        /// Joint, 1–6.
        joint: usize,
        /// The speed it would need, rad/s.
        speed_rad_s: f64,
        /// Time into the move, s.
        at_s: f64,
    },
    /// The arm or its tool would touch the cell.
    #[error("at {at_s:.3} s of the move the {part} would come within {clearance_mm:.1} mm of the {obstacle}")]
    Collision {
        /// Time into the move, s.
        at_s: f64,
        /// Which part of the arm.
        part: String,
        /// What it would hit.
        obstacle: String,
        /// Its clearance there, mm (negative: penetration).
        clearance_mm: f64,
    },
    /// A limit or a time that is not a positive finite number.
    #[error("{what} must be a positive finite number")]
    BadLimit {
        /// Which.
        what: &'static str,
    },
}

/// A rest-to-rest time scaling: `s` runs from 0 to 1 with a trapezoidal speed profile (a
/// triangle when the cruise vanishes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeScaling {
    /// Total duration, s.
    pub duration_s: f64,
    /// Duration of the acceleration (and of the deceleration), s.
    pub ramp_s: f64,
}

impl TimeScaling {
    /// The shortest scaling whose peak speed `1 / (T − ramp)` keeps `v_time_s` (the distance over
    /// the speed limit, s) and whose acceleration `1 / (ramp · (T − ramp))` keeps `a_time_s2`
    /// (the distance over the acceleration limit, s²).
    pub fn shortest(v_time_s: f64, a_time_s2: f64) -> TimeScaling {
        let (v, a) = (v_time_s.max(0.0), a_time_s2.max(0.0));
        if a == 0.0 {
            return TimeScaling { duration_s: 0.0, ramp_s: 0.0 };
        }
        if v * v >= a {
            TimeScaling { duration_s: v + a / v, ramp_s: a / v }
        } else {
            TimeScaling { duration_s: 2.0 * a.sqrt(), ramp_s: a.sqrt() }
        }
    }

    /// The same shape stretched in time by `factor` (≥ 1).
    pub fn stretched(&self, factor: f64) -> TimeScaling {
        TimeScaling { duration_s: self.duration_s * factor, ramp_s: self.ramp_s * factor }
    }

    /// `s`, `ds/dt` and `d²s/dt²` at time `t`.
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        let (tt, ta) = (self.duration_s, self.ramp_s);
        if tt <= 0.0 || t >= tt {
            return (1.0, 0.0, 0.0);
        }
        if t <= 0.0 {
            return (0.0, 0.0, 0.0);
        }
        let v = 1.0 / (tt - ta);
        let a = v / ta;
        if t < ta {
            (a * t * t / 2.0, a * t, a)
        } else if t <= tt - ta {
            (a * ta * ta / 2.0 + v * (t - ta), v, 0.0)
        } else {
            let r = tt - t;
            (1.0 - a * r * r / 2.0, a * r, -a)
        }
    }
}

/// A joint-space move: every joint from `start` by `delta` on one time scaling.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMove {
    /// The joints at the start, rad.
    pub start: [f64; 6],
    /// The joints' travel, rad.
    pub delta: [f64; 6],
    /// The time scaling.
    pub scaling: TimeScaling,
}

impl JointMove {
    /// The fastest synchronised move from `from` to `to` within `limits`.
    pub fn plan(from: [f64; 6], to: [f64; 6], limits: &JointLimits) -> Result<JointMove, PlanError> {
        check_limits(limits)?;
        let delta: [f64; 6] = std::array::from_fn(|j| to[j] - from[j]);
        let v = (0..6).map(|j| delta[j].abs() / limits.speed_rad_s[j]).fold(0.0, f64::max);
        let a = (0..6).map(|j| delta[j].abs() / limits.accel_rad_s2[j]).fold(0.0, f64::max);
        Ok(JointMove { start: from, delta, scaling: TimeScaling::shortest(v, a) })
    }

    /// The move's duration, s.
    pub fn duration_s(&self) -> f64 {
        self.scaling.duration_s
    }

    /// Joint positions (rad) and speeds (rad/s) at `t` s into the move.
    pub fn at(&self, t: f64) -> ([f64; 6], [f64; 6]) {
        let (s, ds, _) = self.scaling.at(t);
        (std::array::from_fn(|j| self.start[j] + self.delta[j] * s), std::array::from_fn(|j| self.delta[j] * ds))
    }

    /// Refused if any sample (every `dt_s`) brings the arm or the tool too near the cell.
    pub fn check_clearance(&self, model: &ArmModel, tool: &ToolGeometry, cell: &CellObstacles, dt_s: f64) -> Result<(), PlanError> {
        let n = (self.duration_s() / dt_s).ceil().max(1.0) as usize;
        for k in 0..=n {
            let t = self.duration_s() * k as f64 / n as f64;
            clear_at(model, tool, cell, &self.at(t).0, t)?;
        }
        Ok(())
    }
}

/// A Cartesian line of `tool0`, optionally relative to a frame drifting at a constant velocity,
/// with its joint solution sampled every `dt_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct CartesianLine {
    /// `tool0` at the start (in the drifting frame as it was at the start), base frame.
    pub from: Isometry3<f64>,
    /// `tool0` at the end, in the same frame.
    pub to: Isometry3<f64>,
    /// The drifting frame's velocity in the base frame, m/s (zero: a plain line).
    pub drift_m_s: Vector3<f64>,
    /// The time scaling.
    pub scaling: TimeScaling,
    /// Sample spacing, s.
    pub dt_s: f64,
    /// The joints at each sample, rad (the first is the start's, the last the end's).
    pub joints: Vec<[f64; 6]>,
}

/// How many times a line is stretched before it is refused, and by how much at most each time.
const MAX_STRETCHES: usize = 8;

impl CartesianLine {
    /// Plan the line from `from` (reached at joints `q_start`) to `to` within `cartesian` and
    /// `joint` limits, relative to a frame drifting at `drift_m_s`; the joints are solved every
    /// `dt_s` by the solution nearest the last, and the time stretched until every joint keeps its
    /// speed limit (refused after [`MAX_STRETCHES`], or if a joint would jump).
    pub fn plan(
        model: &ArmModel,
        from: Isometry3<f64>,
        to: Isometry3<f64>,
        q_start: [f64; 6],
        drift_m_s: Vector3<f64>,
        cartesian: &CartesianLimits,
        joint: &JointLimits,
        dt_s: f64,
    ) -> Result<CartesianLine, PlanError> {
        check_limits(joint)?;
        for (v, what) in [
            (cartesian.speed_m_s, "the tool's speed limit"),
            (cartesian.accel_m_s2, "the tool's acceleration limit"),
            (cartesian.angular_speed_rad_s, "the tool's angular speed limit"),
            (cartesian.angular_accel_rad_s2, "the tool's angular acceleration limit"),
            (dt_s, "the sample time"),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(PlanError::BadLimit { what });
            }
        }
        let distance = (to.translation.vector - from.translation.vector).norm();
        let angle = (from.rotation.inverse() * to.rotation).angle();
        let v = (distance / cartesian.speed_m_s).max(angle / cartesian.angular_speed_rad_s);
        let a = (distance / cartesian.accel_m_s2).max(angle / cartesian.angular_accel_rad_s2);
        let mut scaling = TimeScaling::shortest(v, a);
        let mut worst = None;
        for _ in 0..=MAX_STRETCHES {
            let mut line = CartesianLine { from, to, drift_m_s, scaling, dt_s, joints: Vec::new() };
            match line.solve(model, q_start, joint) {
                Ok(()) => return Ok(line),
                Err(e @ PlanError::JointSpeed { joint: j, speed_rad_s, .. }) => {
                    // A speed far beyond the limit is a jump (a singularity or a change of
                    // configuration), which no stretching cures.
                    let need = speed_rad_s / joint.speed_rad_s[j - 1];
                    worst = Some(e);
                    if need > 4.0 * MAX_STRETCHES as f64 {
                        break;
                    }
                    scaling = scaling.stretched(need.clamp(1.1, 4.0));
                }
                Err(e) => return Err(e),
            }
        }
        Err(worst.expect("a refusal was recorded"))
    }

    /// The line's duration, s.
    pub fn duration_s(&self) -> f64 {
        self.scaling.duration_s
    }

    /// `tool0`'s planned pose at `t` s into the move, with the drifting frame moved by
    /// `drift_m` since the start (the planned `drift_m_s · t`, or what an encoder measured).
    pub fn pose_at(&self, t: f64, drift_m: Vector3<f64>) -> Isometry3<f64> {
        let (s, _, _) = self.scaling.at(t);
        let p = self.from.translation.vector.lerp(&self.to.translation.vector, s) + drift_m;
        let r = self.from.rotation.slerp(&self.to.rotation, s);
        Isometry3::from_parts(Translation3::from(p), r)
    }

    /// `tool0`'s planned velocity at `t`, m/s (the line's and the drift's).
    pub fn velocity_at(&self, t: f64) -> Vector3<f64> {
        let (_, ds, _) = self.scaling.at(t);
        (self.to.translation.vector - self.from.translation.vector) * ds + self.drift_m_s
    }

    /// The sampled joints at `t`, linearly interpolated, rad.
    pub fn joints_at(&self, t: f64) -> [f64; 6] {
        let x = (t / self.dt_s).clamp(0.0, (self.joints.len() - 1) as f64);
        let (k, f) = (x.floor() as usize, x.fract());
        let (a, b) = (self.joints[k], self.joints[(k + 1).min(self.joints.len() - 1)]);
        std::array::from_fn(|j| a[j] + (b[j] - a[j]) * f)
    }

    /// Refused if any sample brings the arm or the tool too near the cell (the drift as planned).
    pub fn check_clearance(&self, model: &ArmModel, tool: &ToolGeometry, cell: &CellObstacles) -> Result<(), PlanError> {
        for (k, q) in self.joints.iter().enumerate() {
            clear_at(model, tool, cell, q, k as f64 * self.dt_s)?;
        }
        Ok(())
    }

    /// Solve the joints at every sample (the end included), nearest the last; refused where a
    /// joint would exceed its speed limit between samples.
    fn solve(&mut self, model: &ArmModel, q_start: [f64; 6], limits: &JointLimits) -> Result<(), PlanError> {
        let n = (self.duration_s() / self.dt_s).ceil().max(1.0) as usize;
        let dt = self.duration_s() / n as f64;
        self.dt_s = if dt > 0.0 { dt } else { self.dt_s };
        let mut q = q_start;
        self.joints = Vec::with_capacity(n + 1);
        self.joints.push(q);
        for k in 1..=n {
            let t = k as f64 * self.dt_s;
            let pose = self.pose_at(t, self.drift_m_s * t);
            let next = model.nearest(&pose, &q).map_err(|error| PlanError::Kinematics { at_s: t, error })?;
            for j in 0..6 {
                let speed = (next[j] - q[j]).abs() / self.dt_s;
                if speed > limits.speed_rad_s[j] * (1.0 + 1e-9) {
                    return Err(PlanError::JointSpeed { joint: j + 1, speed_rad_s: speed, at_s: t });
                }
            }
            q = next;
            self.joints.push(q);
        }
        Ok(())
    }
}

fn check_limits(limits: &JointLimits) -> Result<(), PlanError> {
    if limits.speed_rad_s.iter().chain(&limits.accel_rad_s2).all(|v| v.is_finite() && *v > 0.0) {
        Ok(())
    } else {
        Err(PlanError::BadLimit { what: "a joint's speed or acceleration limit" })
    }
}

/// Refused where the arm at `q` comes nearer the cell than its margin.
fn clear_at(model: &ArmModel, tool: &ToolGeometry, cell: &CellObstacles, q: &[f64; 6], t: f64) -> Result<(), PlanError> {
    match cell.clearance(model, tool, q) {
        Clearance::Clear => Ok(()),
        Clearance::Blocked { part, obstacle, clearance_m } => Err(PlanError::Collision { at_s: t, part, obstacle, clearance_mm: clearance_m * 1e3 }),
    }
}
