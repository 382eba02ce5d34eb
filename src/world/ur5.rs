//! The UR5 of seed 001 in the world: the truth, loaded from `assets/ur5.urdf` through
//! rapier3d-urdf as a multibody whose joints are driven by position motors. (The pipeline's
//! nominal model of it — DH, kinematics, trajectories — is `control::arm`.)

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};

use super::gantry::HeadMotion;
use super::suction::Carrier;
use super::{DT_S, WorldError, to_iso, to_pose};
use crate::port::CommandError;
use crate::scenario;

/// The UR5 URDF the world mounts.
pub const UR5_URDF: &str = include_str!("../../assets/ur5.urdf");

/// Joint position motor stiffness (acceleration-based model), 1/s².
const MOTOR_STIFFNESS: Real = 1.0e6;
/// Joint position motor damping, 1/s.
const MOTOR_DAMPING: Real = 2.0e3;
/// The drives' reference filter: the servo setpoints pass a critically damped second-order
/// filter of this natural frequency (with their rates fed forward, so a steady ramp is followed
/// without lag) before they reach the motors, as a robot controller's trajectory smoothing keeps
/// its joint accelerations finite between setpoints, rad/s.
const REFERENCE_FILTER_RAD_S: f64 = 2.0 * std::f64::consts::PI * 6.0;
/// Time constant of the acceleration a held part's seal feels (the cup's bellows and lip), s.
const CUP_RESPONSE_S: f64 = 0.015;
/// A servo command no longer than this is part of a stream: its setpoint keeps its rate for up
/// to one step past its end, until the next command comes, s.
const STREAM_COMMAND_S: f64 = 0.05;

/// The mounted arm.
pub(crate) struct Ur5Arm {
    /// Link bodies in URDF order (`base`, six moving links, `tool0`).
    links: Vec<RigidBodyHandle>,
    tool0: RigidBodyHandle,
    joints: [MultibodyJointHandle; 6],
    limits: [[f64; 2]; 6],
    targets: [f64; 6],
    /// The servo ramp: the motors' setpoints move from `from` to `targets` over `ramp_s` from
    /// `ramp_start_s` (a robot controller's interpolation between its setpoints).
    from: [f64; 6],
    ramp_start_s: f64,
    ramp_s: f64,
    /// The targets changed since the motors were last written (the arm must wake).
    moved: bool,
    /// The reference filter's state: the filtered setpoints and their rates.
    reference: [f64; 6],
    reference_rate: [f64; 6],
    /// The tool's length along tool0's z to the suction cup's lip, m.
    tool_length_m: f64,
    /// tool0's velocity and acceleration at the last step, cell frame.
    tool0_vel: Vector3<f64>,
    tool0_accel: Vector3<f64>,
}

impl Ur5Arm {
    /// Load the URDF and mount the arm's base at the scenario's pose, joints at 0 and held there;
    /// with `ur5.link_error_mm`, every joint origin's offsets are moved by a draw from `geometry`
    /// within ± that (the true arm, which differs from its data sheet).
    pub(crate) fn mount(phys: &mut PhysicsWorld, u: &scenario::Ur5, geometry: &mut ChaCha8Rng) -> Result<Ur5Arm, WorldError> {
        let err = |reason: String| WorldError::Urdf { reason };
        let base = Isometry3::from_parts(
            Translation3::new(u.base_mm[0] * 1e-3, u.base_mm[1] * 1e-3, u.base_mm[2] * 1e-3),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), u.base_yaw_deg.to_radians()),
        );
        let options = UrdfLoaderOptions {
            make_roots_fixed: true,
            squeeze_empty_fixed_links: false,
            shift: to_pose(&base),
            ..UrdfLoaderOptions::default()
        };
        let mut urdf = urdf_rs::read_from_string(UR5_URDF).map_err(|e| err(e.to_string()))?;
        let e = u.link_error_mm * 1e-3;
        if e > 0.0 {
            for j in urdf.joints.iter_mut() {
                for c in j.origin.xyz.iter_mut().filter(|c| **c != 0.0) {
                    *c += geometry.random_range(-e..=e);
                }
            }
        }
        let robot = UrdfRobot::from_robot(&urdf, options, std::path::Path::new("."));
        let limits: Vec<[f64; 2]> = urdf.joints.iter().filter(|j| j.joint_type != urdf_rs::JointType::Fixed).map(|j| [j.limit.lower, j.limit.upper]).collect();
        let handles = robot.insert_using_multibody_joints(&mut phys.bodies, &mut phys.colliders, &mut phys.multibody_joints, UrdfMultibodyOptions::DISABLE_SELF_CONTACTS);
        let moving: Vec<MultibodyJointHandle> = handles.joints.iter().take(6).filter_map(|j| j.joint).collect();
        let (Ok(joints), Ok(limits)) = (<[MultibodyJointHandle; 6]>::try_from(moving), <[[f64; 2]; 6]>::try_from(limits)) else {
            return Err(err("expected six revolute joints before tool0's fixed joint".into()));
        };
        let links: Vec<RigidBodyHandle> = handles.links.iter().map(|l| l.body).collect();
        let tool0 = *links.last().ok_or_else(|| err("the URDF has no links".into()))?;
        let mut arm = Ur5Arm {
            links,
            tool0,
            joints,
            limits,
            targets: [0.0; 6],
            from: [0.0; 6],
            ramp_start_s: 0.0,
            ramp_s: 0.0,
            moved: true,
            reference: [0.0; 6],
            reference_rate: [0.0; 6],
            tool_length_m: u.tool_length_mm * 1e-3,
            tool0_vel: Vector3::zeros(),
            tool0_accel: Vector3::zeros(),
        };
        arm.drive(phys, 0.0);
        Ok(arm)
    }

    /// Set the joint position targets (checked against the URDF's limits), reached at once.
    pub(crate) fn set_targets(&mut self, q: [f64; 6]) -> Result<(), CommandError> {
        self.servo(q, 0.0, 0.0)
    }

    /// Move the motors' setpoints from where they are at `now_s` to `q` linearly over
    /// `duration_s` (0: at once), as a robot controller's servo command does.
    pub(crate) fn servo(&mut self, q: [f64; 6], duration_s: f64, now_s: f64) -> Result<(), CommandError> {
        if !(duration_s.is_finite() && duration_s >= 0.0) {
            return Err(CommandError::NonFinite { what: "UR5 servo duration" });
        }
        for (i, (&v, [lo, hi])) in q.iter().zip(self.limits).enumerate() {
            if !v.is_finite() {
                return Err(CommandError::NonFinite { what: "UR5 joint target" });
            }
            if v < lo || v > hi {
                return Err(CommandError::JointOutOfRange { joint: i + 1, target_deg: v.to_degrees(), min_deg: lo.to_degrees(), max_deg: hi.to_degrees() });
            }
        }
        self.from = self.setpoint(now_s).0;
        self.targets = q;
        self.ramp_start_s = now_s;
        self.ramp_s = duration_s;
        self.moved = true;
        Ok(())
    }

    /// The servo setpoints (rad) and their rates (rad/s) at `t`: linear over a command's
    /// duration; a streamed command's for one step more.
    fn setpoint(&self, t: f64) -> ([f64; 6], [f64; 6]) {
        let end = self.ramp_start_s + self.ramp_s;
        let lookahead = if self.ramp_s <= STREAM_COMMAND_S { DT_S + 1e-9 } else { 0.0 };
        if self.ramp_s <= 0.0 || t > end + lookahead {
            return (self.targets, [0.0; 6]);
        }
        let f = (t - self.ramp_start_s) / self.ramp_s;
        (std::array::from_fn(|j| self.from[j] + (self.targets[j] - self.from[j]) * f.max(0.0)), std::array::from_fn(|j| (self.targets[j] - self.from[j]) / self.ramp_s))
    }

    /// Advance the reference filter to `t` (the step about to be taken) and write it into the
    /// joints' position motors, its rates as their velocity targets (waking the arm while it
    /// moves).
    pub(crate) fn drive(&mut self, phys: &mut PhysicsWorld, t: f64) {
        let (sp, sv) = self.setpoint(t);
        let w = REFERENCE_FILTER_RAD_S;
        let mut settled = true;
        for j in 0..6 {
            let a = w * w * (sp[j] - self.reference[j]) + 2.0 * w * (sv[j] - self.reference_rate[j]);
            self.reference_rate[j] += a * DT_S;
            self.reference[j] += self.reference_rate[j] * DT_S;
            settled &= (sp[j] - self.reference[j]).abs() < 1e-9 && self.reference_rate[j].abs() < 1e-9 && sv[j] == 0.0;
        }
        if settled {
            self.reference = sp;
            self.reference_rate = [0.0; 6];
        }
        if !std::mem::take(&mut self.moved) && settled {
            return;
        }
        self.moved = !settled;
        for h in &self.links {
            phys.wake_up(*h, true);
        }
        let (q, v) = (self.reference, self.reference_rate);
        for (k, h) in self.joints.iter().enumerate() {
            if let Some((mb, id)) = phys.multibody_joints.get_mut(*h)
                && let Some(link) = mb.link_mut(id)
            {
                link.joint.data.set_motor(JointAxis::AngX, q[k] as Real, v[k] as Real, MOTOR_STIFFNESS, MOTOR_DAMPING);
            }
        }
    }

    /// The joint encoders, rad.
    pub(crate) fn joint_positions(&self, phys: &PhysicsWorld) -> [f64; 6] {
        self.joints.map(|h| phys.multibody_joints.get(h).and_then(|(mb, id)| mb.link(id)).map_or(f64::NAN, |l| l.joint.coords()[3] as f64))
    }

    /// Put the arm at joint angles `q` at rest (and make them the motors' targets).
    pub(crate) fn teleport(&mut self, phys: &mut PhysicsWorld, q: [f64; 6]) -> Result<(), WorldError> {
        self.set_targets(q)?;
        let now = self.joint_positions(phys);
        let ids: Vec<usize> = self.joints.iter().map(|h| phys.multibody_joints.get(*h).map(|(_, id)| id)).collect::<Option<_>>().ok_or(CommandError::NoArm)?;
        let (mb, _) = phys.multibody_joints.get_mut(self.joints[0]).ok_or(CommandError::NoArm)?;
        let mut disp: Vec<Real> = vec![0.0; mb.ndofs()];
        for (i, id) in ids.into_iter().enumerate() {
            if let Some(l) = mb.link(id) {
                disp[l.assembly_id()] = (q[i] - now[i]) as Real;
            }
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(&phys.bodies, true);
        mb.update_rigid_bodies(&mut phys.bodies, false);
        self.reference = q;
        self.reference_rate = [0.0; 6];
        self.moved = true;
        self.drive(phys, 0.0);
        Ok(())
    }

    /// After a step: differentiate tool0's velocity into its acceleration, low-passed over
    /// [`CUP_RESPONSE_S`] (the load a compliant cup passes on to its seal: a step's jolt of the
    /// light end link as a held part leaves the belt's contact is not a sustained acceleration).
    pub(crate) fn track(&mut self, phys: &PhysicsWorld) {
        let l = phys.bodies[self.tool0].linvel();
        let v = Vector3::new(l.x as f64, l.y as f64, l.z as f64);
        let raw = (v - self.tool0_vel) / DT_S;
        let k = DT_S / (CUP_RESPONSE_S + DT_S);
        self.tool0_accel += (raw - self.tool0_accel) * k;
        self.tool0_vel = v;
    }

    /// The suction head on tool0: its cups' lips `ur5.tool_length_mm` out along tool0's +z,
    /// facing along it, so the head frame (cups along −z) is tool0 moved out by the tool's length
    /// and turned by π about x. Rotation rates are not modelled in its load.
    pub(crate) fn carrier(&self, phys: &PhysicsWorld) -> Carrier {
        let pose = self.tool0_pose(phys) * Translation3::new(0.0, 0.0, self.tool_length_m) * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        Carrier { body: self.tool0, motion: HeadMotion { pose, accel: self.tool0_accel, omega: 0.0, alpha: 0.0 } }
    }

    /// tool0's pose in the cell frame.
    pub(crate) fn tool0_pose(&self, phys: &PhysicsWorld) -> Isometry3<f64> {
        to_iso(phys.bodies[self.tool0].position())
    }

    /// Every link's pose in the cell frame, in URDF order.
    pub(crate) fn link_poses(&self, phys: &PhysicsWorld) -> Vec<Isometry3<f64>> {
        self.links.iter().map(|h| to_iso(phys.bodies[*h].position())).collect()
    }

    /// The base's pose in the cell frame.
    pub(crate) fn base_pose(&self, phys: &PhysicsWorld) -> Isometry3<f64> {
        to_iso(phys.bodies[self.links[0]].position())
    }
}
