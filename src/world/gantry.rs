//! The 4-axis right-angle gantry of seed 000 (X, Y, Z, R): a kinematic body driven by one
//! trapezoidal profile per axis under the scenario's speed and acceleration limits, with seeded
//! repeatability noise between where the encoders say the head is and where it really is.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;

use super::to_pose;
use crate::port::{Axis, CommandError, GantryReading, GantryTarget};
use crate::scenario;

/// Encoder resolution of the linear axes, m.
const LINEAR_COUNT_M: f64 = 1e-6;
/// Encoder resolution of the R axis, rad.
const ROTARY_COUNT_RAD: f64 = 1e-5;

/// A one-axis motion: piecewise-constant acceleration segments from a start state.
#[derive(Debug, Clone)]
struct Profile {
    t0: f64,
    p0: f64,
    v0: f64,
    /// `(duration, acceleration)` segments.
    segs: Vec<(f64, f64)>,
    /// Where the motion ends.
    p1: f64,
}

impl Profile {
    fn rest(p: f64) -> Profile {
        Profile { t0: 0.0, p0: p, v0: 0.0, segs: Vec::new(), p1: p }
    }

    /// The time-optimal motion from `(p0, v0)` at `t0` to rest at `p1` under `|v| ≤ vmax`,
    /// `|a| ≤ amax`: decelerate first if the target is behind or too close to stop for, then
    /// accelerate, cruise and decelerate (a trapezoid, or a triangle on short moves).
    fn plan(t0: f64, p0: f64, v0: f64, p1: f64, vmax: f64, amax: f64) -> Profile {
        let mut segs = Vec::with_capacity(4);
        let (mut p, mut v) = (p0, v0);
        let d = p1 - p;
        let stop = v * v / (2.0 * amax);
        if v != 0.0 && (v.signum() != d.signum() || stop > d.abs()) {
            let t = v.abs() / amax;
            segs.push((t, -v.signum() * amax));
            p += v * t / 2.0;
            v = 0.0;
        }
        let d = p1 - p;
        if d != 0.0 {
            let s = d.signum();
            let (dist, w) = (d.abs(), v.abs());
            let vp = (amax * dist + w * w / 2.0).sqrt().min(vmax);
            let (t1, t3) = ((vp - w) / amax, vp / amax);
            let ramp = (vp * vp - w * w) / (2.0 * amax) + vp * vp / (2.0 * amax);
            let t2 = ((dist - ramp) / vp).max(0.0);
            segs.extend([(t1, s * amax), (t2, 0.0), (t3, -s * amax)]);
        }
        Profile { t0, p0, v0, segs, p1 }
    }

    fn end_time(&self) -> f64 {
        self.t0 + self.segs.iter().map(|s| s.0).sum::<f64>()
    }

    /// Position, velocity and acceleration at time `t`.
    fn eval(&self, t: f64) -> (f64, f64, f64) {
        let (mut p, mut v) = (self.p0, self.v0);
        let mut tau = (t - self.t0).max(0.0);
        for &(dur, a) in &self.segs {
            if tau < dur {
                return (p + v * tau + a * tau * tau / 2.0, v + a * tau, a);
            }
            p += v * dur + a * dur * dur / 2.0;
            v += a * dur;
            tau -= dur;
        }
        (self.p1, 0.0, 0.0)
    }
}

/// The head's motion at an instant, in the cell frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct HeadMotion {
    /// The TCP's true pose.
    pub(crate) pose: Isometry3<f64>,
    /// The TCP's linear acceleration, m/s².
    pub(crate) accel: Vector3<f64>,
    /// Angular velocity about z, rad/s.
    pub(crate) omega: f64,
    /// Angular acceleration about z, rad/s².
    pub(crate) alpha: f64,
}

/// The gantry's state.
pub(crate) struct Gantry {
    pub(crate) body: RigidBodyHandle,
    axes: [Profile; 4],
    limits: [[f64; 2]; 4],
    vmax: [f64; 4],
    amax: [f64; 4],
    z0: f64,
    repeatability_m: f64,
    offset_from: Vector3<f64>,
    offset_to: Vector3<f64>,
    move_span: [f64; 2],
}

impl Gantry {
    /// The gantry at its home: the photo position (clamped to the travel), Z at the top, R at 0.
    pub(crate) fn new(g: &scenario::Gantry, phys: &mut PhysicsWorld) -> Gantry {
        let limits = [
            g.travel_x_mm.map(|v| v * 1e-3),
            g.travel_y_mm.map(|v| v * 1e-3),
            g.travel_z_mm.map(|v| v * 1e-3),
            g.travel_r_deg.map(f64::to_radians),
        ];
        let home = [
            (g.photo_position_mm[0] * 1e-3).clamp(limits[0][0], limits[0][1]),
            (g.photo_position_mm[1] * 1e-3).clamp(limits[1][0], limits[1][1]),
            0.0f64.clamp(limits[2][0], limits[2][1]),
            0.0f64.clamp(limits[3][0], limits[3][1]),
        ];
        let (v, a) = (g.max_speed_mm_s * 1e-3, g.max_accel_mm_s2 * 1e-3);
        let mut gantry = Gantry {
            body: RigidBodyHandle::invalid(),
            axes: home.map(Profile::rest),
            limits,
            vmax: [v, v, v, g.max_speed_deg_s.to_radians()],
            amax: [a, a, a, g.max_accel_deg_s2.to_radians()],
            z0: g.z_zero_height_mm * 1e-3,
            repeatability_m: g.repeatability_mm * 1e-3,
            offset_from: Vector3::zeros(),
            offset_to: Vector3::zeros(),
            move_span: [0.0, 0.0],
        };
        let pose = gantry.motion(0.0).pose;
        gantry.body = phys.insert_body(RigidBodyBuilder::kinematic_position_based().pose(to_pose(&pose)));
        gantry
    }

    /// Start a move to `target` at time `t`; refused (and nothing changes) if any axis' target is
    /// outside its travel or not finite.
    pub(crate) fn command(&mut self, target: GantryTarget, t: f64, rng: &mut ChaCha8Rng) -> Result<(), CommandError> {
        let goal = [target.x_m, target.y_m, target.z_m, target.r_rad];
        for (i, axis) in [Axis::X, Axis::Y, Axis::Z, Axis::R].into_iter().enumerate() {
            if !goal[i].is_finite() {
                return Err(CommandError::NonFinite { what: "gantry target" });
            }
            let [lo, hi] = self.limits[i];
            if goal[i] < lo || goal[i] > hi {
                let k = if axis == Axis::R { 180.0 / std::f64::consts::PI } else { 1e3 };
                return Err(CommandError::OutOfTravel { axis, target: goal[i] * k, min: lo * k, max: hi * k });
            }
        }
        let offset_now = self.offset(t);
        for (i, axis) in self.axes.iter_mut().enumerate() {
            let (p, v, _) = axis.eval(t);
            *axis = Profile::plan(t, p, v, goal[i], self.vmax[i], self.amax[i]);
        }
        let r = self.repeatability_m;
        self.offset_from = offset_now;
        self.offset_to = Vector3::from_fn(|_, _| if r > 0.0 { rng.random_range(-r..=r) } else { 0.0 });
        let end = self.axes.iter().map(Profile::end_time).fold(t, f64::max);
        self.move_span = [t, end];
        Ok(())
    }

    /// The mechanical error between the encoders' position and the TCP's, which changes
    /// gradually over each move to a new seeded draw.
    fn offset(&self, t: f64) -> Vector3<f64> {
        let [t0, t1] = self.move_span;
        let f = if t1 > t0 { ((t - t0) / (t1 - t0)).clamp(0.0, 1.0) } else { 1.0 };
        self.offset_from + (self.offset_to - self.offset_from) * f
    }

    /// The head's true motion at `t`.
    pub(crate) fn motion(&self, t: f64) -> HeadMotion {
        let [x, y, z, r] = self.axes.each_ref().map(|p| p.eval(t));
        let o = self.offset(t);
        HeadMotion {
            pose: Isometry3::from_parts(
                Translation3::new(x.0 + o.x, y.0 + o.y, self.z0 - z.0 + o.z),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), r.0),
            ),
            accel: Vector3::new(x.2, y.2, -z.2),
            omega: r.1,
            alpha: r.2,
        }
    }

    /// Move the kinematic head to where it is at `t` (called before each physics step).
    pub(crate) fn drive(&self, phys: &mut PhysicsWorld, t: f64) {
        phys.bodies[self.body].set_next_kinematic_position(to_pose(&self.motion(t).pose));
    }

    /// The encoders and the in-position signal at `t`.
    pub(crate) fn reading(&self, t: f64) -> GantryReading {
        let q = |v: f64, c: f64| (v / c).round() * c;
        let [x, y, z, r] = self.axes.each_ref().map(|p| p.eval(t).0);
        GantryReading {
            position: GantryTarget {
                x_m: q(x, LINEAR_COUNT_M),
                y_m: q(y, LINEAR_COUNT_M),
                z_m: q(z, LINEAR_COUNT_M),
                r_rad: q(r, ROTARY_COUNT_RAD),
            },
            in_position: self.axes.iter().all(|p| t >= p.end_time()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Profile;

    #[test]
    fn a_profile_respects_its_limits_and_ends_at_rest_on_target() {
        for &(p0, v0, p1) in &[(0.0, 0.0, 1.0), (0.0, 0.0, 0.01), (0.5, 0.8, 0.0), (0.0, 0.9, 0.05), (0.2, -0.5, 0.9)] {
            let pr = Profile::plan(0.0, p0, v0, p1, 1.0, 5.0);
            let end = pr.end_time();
            let (mut last_p, mut last_v) = (p0, v0);
            let n = 2000;
            for i in 1..=n {
                let t = end * i as f64 / n as f64;
                let (p, v, a) = pr.eval(t);
                assert!(v.abs() <= 1.0 + 1e-9 && a.abs() <= 5.0 + 1e-9, "{p0} {v0} {p1}: v {v} a {a}");
                assert!(((p - last_p) - (v + last_v) / 2.0 * end / n as f64).abs() < 1e-6);
                (last_p, last_v) = (p, v);
            }
            let (p, v, _) = pr.eval(end + 1.0);
            assert!((p - p1).abs() < 1e-12 && v == 0.0);
            let (pe, ve, _) = pr.eval(end - 1e-9);
            assert!((pe - p1).abs() < 1e-6 && ve.abs() < 1e-6, "{p0} {v0} {p1}: {pe} {ve}");
        }
    }
}
