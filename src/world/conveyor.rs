//! The conveyor: a fixed belt collider whose contacts get the belt's surface speed as a tangent
//! velocity, and the two stations of seed 000 Section 3.2 (loading and unloading), each with a
//! stopper, a photo-eye across the belt and a pallet clamp.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

use super::part::PalletBody;
use super::to_pose;
use crate::port::StationSignals;
use crate::scenario::ScenarioFile;

/// Belt slab thickness below its surface, m.
const BELT_THICKNESS_M: f64 = 0.01;
/// Stopper blade thickness along the belt, m.
const STOPPER_THICKNESS_M: f64 = 0.005;
/// How far outside the belt's edges the photo-eye's emitter and reflector stand, m.
const BEAM_MARGIN_M: f64 = 0.02;

/// The belt: a fixed slab; its frame has its origin on the surface above the loading station and
/// x along the direction of travel.
pub(crate) struct Belt {
    pub(crate) body: RigidBodyHandle,
    pub(crate) collider: ColliderHandle,
    pub(crate) frame: Isometry3<f64>,
    pub(crate) speed_m_s: f64,
    /// How far the belt has travelled since the cell started, m.
    pub(crate) travel_m: f64,
    /// The encoder's travel per count, m.
    count_m: f64,
}

impl Belt {
    pub(crate) fn build(phys: &mut PhysicsWorld, spec: &ScenarioFile) -> Belt {
        let c = &spec.conveyor;
        let l = &spec.layout;
        let frame = Isometry3::from_parts(
            Translation3::new(l.loading_station_mm[0] * 1e-3, l.loading_station_mm[1] * 1e-3, l.belt_height_mm * 1e-3),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), c.direction_deg.to_radians()),
        );
        let size_m = [c.length_mm * 1e-3, c.width_mm * 1e-3];
        let body = phys.insert_body(RigidBodyBuilder::fixed());
        let slab = frame * Translation3::new(0.0, 0.0, -BELT_THICKNESS_M / 2.0);
        let co = ColliderBuilder::cuboid((size_m[0] / 2.0) as Real, (size_m[1] / 2.0) as Real, (BELT_THICKNESS_M / 2.0) as Real)
            .position(to_pose(&slab))
            .friction(0.8)
            .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS);
        let collider = phys.insert_collider(co, Some(body));
        Belt { body, collider, frame, speed_m_s: c.speed_mm_s * 1e-3, travel_m: 0.0, count_m: c.encoder_mm_per_count * 1e-3 }
    }

    /// Advance the belt's travel by one step of `dt_s`.
    pub(crate) fn advance(&mut self, dt_s: f64) {
        self.travel_m += self.speed_m_s * dt_s;
    }

    /// The belt encoder's count: whole counts of travel.
    pub(crate) fn encoder_counts(&self) -> i64 {
        (self.travel_m / self.count_m).floor() as i64
    }

    /// The belt-frame pose `along_m` downstream of the loading station, on the surface.
    pub(crate) fn pose_along(&self, along_m: f64) -> Isometry3<f64> {
        self.frame * Translation3::new(along_m, 0.0, 0.0)
    }

    /// The belt surface's velocity in the cell frame.
    pub(crate) fn surface_velocity(&self) -> Vector {
        let v = self.frame.rotation * Vector3::new(self.speed_m_s, 0.0, 0.0);
        Vector::new(v.x as Real, v.y as Real, v.z as Real)
    }
}

/// The contact hook that makes the fixed belt move its load.
pub(crate) struct BeltHooks {
    pub(crate) belt: ColliderHandle,
    pub(crate) velocity: Vector,
}

impl PhysicsHooks for BeltHooks {
    fn modify_solver_contacts(&self, ctx: &mut ContactModificationContext) {
        // The solver drives the contact's relative tangent velocity (body 1 relative to body 2)
        // toward `tangent_velocity`; the belt's surface moves with `velocity`.
        let v = if ctx.collider1 == self.belt {
            self.velocity
        } else if ctx.collider2 == self.belt {
            -self.velocity
        } else {
            return;
        };
        if let Some(m) = ctx.rigid_mut() {
            for c in m.solver_contacts.iter_mut() {
                c.tangent_velocity = v;
            }
        }
    }
}

/// A station's devices and their state.
pub(crate) struct StationDevice {
    pub(crate) stopper: ColliderHandle,
    /// The stopper blade's centre.
    pub(crate) blade: Isometry3<f64>,
    beam_origin: Vector3<f64>,
    beam_dir: Vector3<f64>,
    beam_length_m: f64,
    /// The pallet whose body the photo-eye sees, if any.
    seen: Option<usize>,
    /// The pallet the clamp holds, if any.
    clamped: Option<usize>,
    pub(crate) signals: StationSignals,
}

impl StationDevice {
    pub(crate) fn build_both(phys: &mut PhysicsWorld, spec: &ScenarioFile, belt_body: RigidBodyHandle) -> [StationDevice; 2] {
        let l = &spec.layout;
        let dir = spec.conveyor.direction_deg.to_radians();
        let along = |p: [f64; 2]| {
            let d = [(p[0] - l.loading_station_mm[0]) * 1e-3, (p[1] - l.loading_station_mm[1]) * 1e-3];
            d[0] * dir.cos() + d[1] * dir.sin()
        };
        [
            Self::build(phys, spec, belt_body, 0.0),
            Self::build(phys, spec, belt_body, along(l.unloading_station_mm)),
        ]
    }

    fn build(phys: &mut PhysicsWorld, spec: &ScenarioFile, belt_body: RigidBodyHandle, along_m: f64) -> StationDevice {
        let c = &spec.conveyor;
        let p = &spec.pallet;
        let l = &spec.layout;
        let frame = Isometry3::from_parts(
            Translation3::new(l.loading_station_mm[0] * 1e-3, l.loading_station_mm[1] * 1e-3, l.belt_height_mm * 1e-3),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), c.direction_deg.to_radians()),
        );
        let (pl, ph) = (p.size_mm[0] * 1e-3, p.size_mm[2] * 1e-3);
        let half_w = c.width_mm * 1e-3 / 2.0;
        let blade = frame * Translation3::new(along_m + pl / 2.0 + STOPPER_THICKNESS_M / 2.0, 0.0, ph / 2.0 + 0.001);
        let co = ColliderBuilder::cuboid((STOPPER_THICKNESS_M / 2.0) as Real, half_w as Real, (ph / 2.0) as Real).position(to_pose(&blade)).friction(0.2);
        let stopper = phys.insert_collider(co, Some(belt_body));
        let beam_origin = (frame * nalgebra::Point3::new(along_m, -half_w - BEAM_MARGIN_M, ph / 2.0)).coords;
        let beam_dir = frame.rotation * Vector3::y();
        StationDevice {
            stopper,
            blade,
            beam_origin,
            beam_dir,
            beam_length_m: 2.0 * (half_w + BEAM_MARGIN_M),
            seen: None,
            clamped: None,
            signals: StationSignals { pallet_present: false, clamped: false, stopper_up: true },
        }
    }

    /// Read the photo-eye: is its beam interrupted by a pallet?
    pub(crate) fn sense(&mut self, phys: &PhysicsWorld, pallets: &[PalletBody]) {
        let o = self.beam_origin;
        let d = self.beam_dir;
        let ray = Ray::new(Vector::new(o.x as Real, o.y as Real, o.z as Real), Vector::new(d.x as Real, d.y as Real, d.z as Real));
        self.seen = pallets.iter().position(|p| {
            let co = &phys.colliders[p.collider];
            if p.gone {
                return false;
            }
            co.shape().cast_ray(co.position(), &ray, self.beam_length_m as Real, true).is_some()
        });
        self.signals.pallet_present = self.seen.is_some();
        self.signals.clamped = self.clamped.is_some();
    }

    /// Raise or lower the stopper blade (waking the pallets it held back).
    pub(crate) fn set_stopper(&mut self, phys: &mut PhysicsWorld, up: bool) {
        phys.colliders[self.stopper].set_enabled(up);
        phys.wake_up_all(true);
        self.signals.stopper_up = up;
    }

    /// Close the clamp on the pallet the photo-eye sees (it is held still), or open it.
    pub(crate) fn set_clamp(&mut self, phys: &mut PhysicsWorld, pallets: &[PalletBody], close: bool) {
        match (close, self.clamped) {
            (true, None) => {
                if let Some(i) = self.seen {
                    let rb = &mut phys.bodies[pallets[i].body];
                    rb.set_linvel(Vector::ZERO, false);
                    rb.set_angvel(AngVector::ZERO, false);
                    rb.set_body_type(RigidBodyType::KinematicPositionBased, true);
                    self.clamped = Some(i);
                }
            }
            (false, Some(i)) => {
                phys.bodies[pallets[i].body].set_body_type(RigidBodyType::Dynamic, true);
                phys.wake_up_all(true);
                self.clamped = None;
            }
            _ => {}
        }
        self.signals.clamped = self.clamped.is_some();
    }

    /// The pallet the clamp holds, if any.
    pub(crate) fn clamped_pallet(&self) -> Option<usize> {
        self.clamped
    }
}
