//! The UR5 of seed 001 in the world: the truth, loaded from `assets/ur5.urdf` through
//! rapier3d-urdf as a multibody whose joints are driven by position motors. (The pipeline's
//! nominal model of it — DH, kinematics, trajectories — is `control::arm`.)

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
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

/// The mounted arm.
pub(crate) struct Ur5Arm {
    /// Link bodies in URDF order (`base`, six moving links, `tool0`).
    links: Vec<RigidBodyHandle>,
    tool0: RigidBodyHandle,
    joints: [MultibodyJointHandle; 6],
    limits: [[f64; 2]; 6],
    targets: [f64; 6],
    /// The targets changed since the motors were last written (the arm must wake).
    moved: bool,
    /// tool0's velocity and acceleration at the last step, cell frame.
    tool0_vel: Vector3<f64>,
    tool0_accel: Vector3<f64>,
}

impl Ur5Arm {
    /// Load the URDF and mount the arm's base at the scenario's pose, joints at 0 and held there.
    pub(crate) fn mount(phys: &mut PhysicsWorld, u: &scenario::Ur5) -> Result<Ur5Arm, WorldError> {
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
        let (robot, urdf) = UrdfRobot::from_str(UR5_URDF, options, std::path::Path::new(".")).map_err(|e| err(e.to_string()))?;
        let limits: Vec<[f64; 2]> = urdf.joints.iter().filter(|j| j.joint_type != urdf_rs::JointType::Fixed).map(|j| [j.limit.lower, j.limit.upper]).collect();
        let handles = robot.insert_using_multibody_joints(&mut phys.bodies, &mut phys.colliders, &mut phys.multibody_joints, UrdfMultibodyOptions::DISABLE_SELF_CONTACTS);
        let moving: Vec<MultibodyJointHandle> = handles.joints.iter().take(6).filter_map(|j| j.joint).collect();
        let (Ok(joints), Ok(limits)) = (<[MultibodyJointHandle; 6]>::try_from(moving), <[[f64; 2]; 6]>::try_from(limits)) else {
            return Err(err("expected six revolute joints before tool0's fixed joint".into()));
        };
        let links: Vec<RigidBodyHandle> = handles.links.iter().map(|l| l.body).collect();
        let tool0 = *links.last().ok_or_else(|| err("the URDF has no links".into()))?;
        let mut arm = Ur5Arm { links, tool0, joints, limits, targets: [0.0; 6], moved: true, tool0_vel: Vector3::zeros(), tool0_accel: Vector3::zeros() };
        arm.drive(phys);
        Ok(arm)
    }

    /// Set the joint position targets (checked against the URDF's limits).
    pub(crate) fn set_targets(&mut self, q: [f64; 6]) -> Result<(), CommandError> {
        for (i, (&v, [lo, hi])) in q.iter().zip(self.limits).enumerate() {
            if !v.is_finite() {
                return Err(CommandError::NonFinite { what: "UR5 joint target" });
            }
            if v < lo || v > hi {
                return Err(CommandError::JointOutOfRange { joint: i + 1, target_deg: v.to_degrees(), min_deg: lo.to_degrees(), max_deg: hi.to_degrees() });
            }
        }
        self.targets = q;
        self.moved = true;
        Ok(())
    }

    /// Write the targets into the joints' position motors (waking the arm if they changed).
    pub(crate) fn drive(&mut self, phys: &mut PhysicsWorld) {
        if !std::mem::take(&mut self.moved) {
            return;
        }
        for h in &self.links {
            phys.wake_up(*h, true);
        }
        for (h, &t) in self.joints.iter().zip(&self.targets) {
            if let Some((mb, id)) = phys.multibody_joints.get_mut(*h)
                && let Some(link) = mb.link_mut(id)
            {
                link.joint.data.set_motor_position(JointAxis::AngX, t as Real, MOTOR_STIFFNESS, MOTOR_DAMPING);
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
        self.drive(phys);
        Ok(())
    }

    /// After a step: differentiate tool0's velocity into its acceleration.
    pub(crate) fn track(&mut self, phys: &PhysicsWorld) {
        let l = phys.bodies[self.tool0].linvel();
        let v = Vector3::new(l.x as f64, l.y as f64, l.z as f64);
        self.tool0_accel = (v - self.tool0_vel) / DT_S;
        self.tool0_vel = v;
    }

    /// The suction head on tool0: its cups face along tool0's +z, so the head frame (cups along
    /// −z) is tool0 turned by π about x. Rotation rates are not modelled in its load.
    pub(crate) fn carrier(&self, phys: &PhysicsWorld) -> Carrier {
        let pose = self.tool0_pose(phys) * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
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
