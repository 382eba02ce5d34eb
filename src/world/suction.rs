//! The suction head: four equal circular nozzles in a square (pitch, radius and the offset L of
//! the square's centre from the TCP from the scenario) and the physical vacuum model.
//!
//! A nozzle seals where its cup lies on material: each cup's disk is sampled at equal-area points
//! and a ray is cast down from each against the frames' colliders (the truth: this is the physics,
//! not the pipeline). A point seals if material lies within the cup's compliant stroke below it;
//! over a hole or past the edge it leaks. The sealed points make a pressure field: a uniform part
//! that carries the load `m·(a − g)` and a linear part that balances the load's moment about the
//! sealed area (the off-centre grip). The part is held while the safety factor times the field's
//! peak stays at or below the vacuum's pressure difference (for a centred grip this is exactly
//! `required force × safety factor ≤ Δp × sealed area`); otherwise the seal breaks and it drops.
//! While held, the part hangs from the head by a fixed joint at the relative pose it had when it
//! sealed. A seal that broke stays broken until the vacuum is switched off and on again (the
//! controller must re-place the cup: the twin does not model a cup catching a part in flight).

use nalgebra::{Isometry3, Matrix2, Point3, Vector2, Vector3};
use rapier3d::prelude::*;

use super::gantry::HeadMotion;
use super::part::FrameBody;
use super::{FrameId, GRAVITY_M_S2, to_iso, to_pose};
use crate::port::NOZZLES;
use crate::scenario;

/// Sample points per cup disk.
pub const CUP_SAMPLES: usize = 128;
/// How far a cup's bellows let it be pressed up (the seal still forms), m.
const CUP_STROKE_M: f64 = 0.003;
/// The largest gap below a cup's lip that still seals, m.
const SEAL_GAP_M: f64 = 0.0002;
/// A nozzle's vacuum switch closes at this sealed fraction.
const SWITCH_FRACTION: f64 = 0.95;
/// Frames farther than this from the head are not ray cast, m.
const REACH_M: f64 = 0.3;

/// The head's seal and grip, as the truth sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SealState {
    /// Vacuum commanded on.
    pub vacuum_on: bool,
    /// Sealed fraction of each nozzle's cup, 0–1 (nozzles counter-clockwise from (+x, +y) in the
    /// head frame; a single-cup tool's cup is the first, the others stay 0).
    pub fractions: [f64; NOZZLES],
    /// The frame the head holds.
    pub holding: Option<FrameId>,
    /// How many times a held part has been lost because the force balance failed.
    pub drops: u32,
}

/// What carries the suction head at an instant: the body the held part is jointed to, and the
/// head's motion (its pose is the tip plane's, cups facing −z).
pub(crate) struct Carrier {
    pub(crate) body: RigidBodyHandle,
    pub(crate) motion: HeadMotion,
}

/// The head's model and state.
pub(crate) struct SuctionHead {
    /// Nozzle centres in the head frame (TCP at the origin, tip plane z = 0), m.
    nozzles: [Vector2<f64>; NOZZLES],
    /// How many of `nozzles` the head has: 4, or 1 for a single suction cup at the TCP.
    active: usize,
    radius_m: f64,
    dp_pa: f64,
    safety: f64,
    /// Unit-disk sample offsets (equal area each).
    samples: Vec<Vector2<f64>>,
    pub(crate) vacuum_on: bool,
    pub(crate) fractions: [f64; NOZZLES],
    /// Sealed sample points of the current seal, head frame, m.
    sealed: Vec<Vector2<f64>>,
    /// The frame the seal is on and, once gripped, the joint holding it.
    pub(crate) target: Option<usize>,
    pub(crate) joint: Option<ImpulseJointHandle>,
    pub(crate) drops: u32,
    /// A seal broke since the vacuum was last switched on.
    broken: bool,
}

impl SuctionHead {
    pub(crate) fn new(s: &scenario::Suction) -> SuctionHead {
        SuctionHead {
            nozzles: nozzle_centres(s),
            active: NOZZLES,
            radius_m: s.nozzle_radius_mm * 1e-3,
            dp_pa: s.vacuum_kpa * 1e3,
            safety: s.safety_factor,
            samples: disk_samples(CUP_SAMPLES),
            vacuum_on: false,
            fractions: [0.0; NOZZLES],
            sealed: Vec::new(),
            target: None,
            joint: None,
            drops: 0,
            broken: false,
        }
    }

    /// A single suction cup of `cup_radius_mm` at the TCP (the UR5's tool), with `s`'s vacuum
    /// and safety factor.
    pub(crate) fn single_cup(s: &scenario::Suction, cup_radius_mm: f64) -> SuctionHead {
        let mut head = SuctionHead::new(s);
        head.nozzles[0] = Vector2::zeros();
        head.active = 1;
        head.radius_m = cup_radius_mm * 1e-3;
        head
    }

    /// Turn the vacuum on or off; off releases a held part.
    pub(crate) fn set_vacuum(&mut self, phys: &mut PhysicsWorld, frames: &[FrameBody], on: bool) {
        if on && !self.vacuum_on {
            self.broken = false;
        }
        self.vacuum_on = on;
        if !on {
            self.release(phys, frames);
        }
    }

    fn release(&mut self, phys: &mut PhysicsWorld, frames: &[FrameBody]) {
        if let Some(j) = self.joint.take() {
            phys.remove_impulse_joint(j);
            if let Some(i) = self.target {
                // Free again, it may fall fast: continuous collision detection back on.
                phys.bodies[frames[i].body].enable_ccd(true);
            }
        }
        self.target = None;
        self.fractions = [0.0; NOZZLES];
        self.sealed.clear();
    }

    /// The per-nozzle vacuum switches.
    pub(crate) fn switches(&self) -> [bool; NOZZLES] {
        self.fractions.map(|f| self.vacuum_on && f >= SWITCH_FRACTION)
    }

    /// Every cup of the head has sealed (its vacuum switch is closed).
    pub(crate) fn all_sealed(&self) -> bool {
        self.switches()[..self.active].iter().all(|s| *s)
    }

    /// The truth about the seal.
    pub(crate) fn state(&self) -> SealState {
        SealState {
            vacuum_on: self.vacuum_on,
            fractions: self.fractions,
            holding: self.joint.and(self.target).map(FrameId),
            drops: self.drops,
        }
    }

    /// Before a step: while a part is held, check the force balance under the carrier's motion;
    /// if it fails, the seal breaks and the part drops.
    pub(crate) fn update_hold(&mut self, phys: &mut PhysicsWorld, carrier: &Carrier, frames: &[FrameBody]) {
        let (Some(_), Some(i)) = (self.joint, self.target) else { return };
        let frame_pose = to_iso(phys.bodies[frames[i].body].position());
        if !self.holds(&carrier.motion, &frames[i], &frame_pose) {
            self.release(phys, frames);
            self.drops += 1;
            self.broken = true;
        }
    }

    /// After a step: with the vacuum on and nothing held, find which cups seal on which frame,
    /// and grip it if the force balance holds.
    pub(crate) fn update_seal(&mut self, phys: &mut PhysicsWorld, carrier: &Carrier, frames: &[FrameBody]) {
        if !self.vacuum_on || self.broken || self.joint.is_some() {
            return;
        }
        let head = carrier.motion.pose;
        let mut best: Option<(usize, [f64; NOZZLES], Vec<Vector2<f64>>)> = None;
        for (i, f) in frames.iter().enumerate().filter(|(_, f)| !f.gone) {
            let co = &phys.colliders[f.collider];
            let c = co.compute_aabb().center();
            if (Vector3::new(c.x as f64, c.y as f64, c.z as f64) - head.translation.vector).norm() > REACH_M {
                continue;
            }
            let (fr, pts) = self.seal_on(co, &head);
            let total: f64 = fr.iter().sum();
            if total > 0.0 && best.as_ref().is_none_or(|b| total > b.1.iter().sum::<f64>()) {
                best = Some((i, fr, pts));
            }
        }
        let Some((i, fractions, sealed)) = best else {
            self.fractions = [0.0; NOZZLES];
            self.sealed.clear();
            self.target = None;
            return;
        };
        self.fractions = fractions;
        self.sealed = sealed;
        self.target = Some(i);
        let frame_pose = to_iso(phys.bodies[frames[i].body].position());
        if self.holds(&carrier.motion, &frames[i], &frame_pose) {
            let rel = to_iso(phys.bodies[carrier.body].position()).inverse() * frame_pose;
            let joint = FixedJointBuilder::new().local_frame1(to_pose(&rel)).local_frame2(Pose::IDENTITY).contacts_enabled(false);
            self.joint = Some(phys.insert_impulse_joint(carrier.body, frames[i].body, joint));
            // Carried, it moves with the head: no need for continuous collision detection.
            phys.bodies[frames[i].body].enable_ccd(false);
        }
    }

    /// Sealed fractions and sealed sample points (head frame) of the cups over one collider.
    fn seal_on(&self, co: &Collider, head: &Isometry3<f64>) -> ([f64; NOZZLES], Vec<Vector2<f64>>) {
        let mut fractions = [0.0; NOZZLES];
        let mut pts = Vec::new();
        for (k, n) in self.nozzles[..self.active].iter().enumerate() {
            let mut hits = 0;
            for s in &self.samples {
                let p = n + s * self.radius_m;
                if cast_down(co, head, p, CUP_STROKE_M + SEAL_GAP_M).is_some_and(|(_, facing_up)| facing_up) {
                    hits += 1;
                    pts.push(p);
                }
            }
            fractions[k] = hits as f64 / CUP_SAMPLES as f64;
        }
        (fractions, pts)
    }

    /// Every cup's sample points over one collider with what lies below each, down to `reach_m`
    /// below the tip plane (the seal test of [`SuctionHead::update_seal`], kept point by point).
    pub(crate) fn probe(&self, co: &Collider, head: &Isometry3<f64>, reach_m: f64) -> [CupProbe; NOZZLES] {
        self.nozzles.map(|n| CupProbe {
            centre_m: [n.x, n.y],
            radius_m: self.radius_m,
            samples: self
                .samples
                .iter()
                .map(|s| {
                    let p = n + s * self.radius_m;
                    let hit = cast_down(co, head, p, CUP_STROKE_M + reach_m.max(SEAL_GAP_M));
                    let depth_m = hit.map(|(toi, _)| toi - CUP_STROKE_M);
                    let sealed = hit.is_some_and(|(toi, up)| up && toi <= CUP_STROKE_M + SEAL_GAP_M);
                    SampleProbe { at_m: [p.x, p.y], depth_m, sealed }
                })
                .collect(),
        })
    }

    /// Whether the sealed area holds the frame under the head's motion.
    fn holds(&self, motion: &HeadMotion, frame: &FrameBody, frame_pose: &Isometry3<f64>) -> bool {
        let com_world = frame_pose * Point3::from(frame.com_local);
        let r = com_world - Point3::from(motion.pose.translation.vector);
        let r_h = Vector3::new(r.x, r.y, 0.0);
        let a_com = motion.accel + Vector3::z().cross(&r_h) * motion.alpha - r_h * motion.omega * motion.omega;
        let load_world = (a_com + Vector3::new(0.0, 0.0, GRAVITY_M_S2)) * frame.mass_kg;
        let load = motion.pose.rotation.inverse() * load_world;
        let com = motion.pose.inverse_transform_point(&com_world).coords;
        let da = std::f64::consts::PI * self.radius_m * self.radius_m / CUP_SAMPLES as f64;
        peak_pressure(&self.sealed, da, com, load) * self.safety <= self.dp_pa
    }
}

/// The nozzle centres of a suction head in its frame (TCP at the origin, tip plane z = 0), m:
/// counter-clockwise from (+x, +y), the square's centre `tcp_offset_mm` along +x.
pub fn nozzle_centres(s: &scenario::Suction) -> [Vector2<f64>; NOZZLES] {
    let (h, l) = (s.pitch_mm * 1e-3 / 2.0, s.tcp_offset_mm * 1e-3);
    [Vector2::new(l + h, h), Vector2::new(l - h, h), Vector2::new(l - h, -h), Vector2::new(l + h, -h)]
}

/// `n` points of the unit disk, each standing for an equal share of its area (a sunflower
/// spiral): where a cup's seal is sampled.
pub fn disk_samples(n: usize) -> Vec<Vector2<f64>> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|j| {
            let r = ((j as f64 + 0.5) / n as f64).sqrt();
            let a = j as f64 * golden;
            Vector2::new(r * a.cos(), r * a.sin())
        })
        .collect()
}

/// The first surface of `co` below the head-frame point `p` (tip plane), cast straight down
/// along the head's −z from the top of the cup's stroke, at most `max_m` along: its distance from
/// the ray's start, and whether it faces up (a surface a cup can seal on).
fn cast_down(co: &Collider, head: &Isometry3<f64>, p: Vector2<f64>, max_m: f64) -> Option<(f64, bool)> {
    let down = head.rotation * -Vector3::z();
    let dir = Vector::new(down.x as Real, down.y as Real, down.z as Real);
    let o = head * Point3::new(p.x, p.y, CUP_STROKE_M);
    let ray = Ray::new(Vector::new(o.x as Real, o.y as Real, o.z as Real), dir);
    co.shape().cast_ray_and_get_normal(co.position(), &ray, max_m as Real, false).map(|hit| (f64::from(hit.time_of_impact), hit.normal.dot(dir) < -0.9))
}

/// One cup's sample points over a frame, as [`crate::world::World::seal_probe`] found them.
#[derive(Debug, Clone, PartialEq)]
pub struct CupProbe {
    /// The cup's centre in the head frame (tip plane, TCP at the origin), m.
    pub centre_m: [f64; 2],
    /// The cup's radius, m.
    pub radius_m: f64,
    /// Its equal-area sample points.
    pub samples: Vec<SampleProbe>,
}

/// One sample point of a cup's disk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleProbe {
    /// The point in the head frame, m.
    pub at_m: [f64; 2],
    /// How far below the tip plane the frame's surface lies under it, m (negative: above it, the
    /// cup's bellows pressed up); `None` when no surface lies within the probe's reach.
    pub depth_m: Option<f64>,
    /// Whether it seals (a surface facing up within the stroke and the seal gap).
    pub sealed: bool,
}

/// The peak suction pressure the sealed points (head frame, tip plane, each of area `da`) must
/// supply to carry `load` (the force the cups exert on the part, head frame) acting on a part
/// whose centre of mass is at `com` (head frame, below the tip plane): a uniform pressure for the
/// load's magnitude plus the linear field that balances its moment. Infinite with no seal.
pub fn peak_pressure(sealed: &[Vector2<f64>], da: f64, com: Vector3<f64>, load: Vector3<f64>) -> f64 {
    if sealed.is_empty() {
        return f64::INFINITY;
    }
    let area = da * sealed.len() as f64;
    let c = sealed.iter().sum::<Vector2<f64>>() / sealed.len() as f64;
    let j = sealed.iter().fold(Matrix2::zeros(), |acc, p| acc + (p - c) * (p - c).transpose() * da);
    let h = -com.z;
    let shear = Vector2::new(load.x, load.y);
    let normal = load.z;
    // Moment balance about the centre of mass: Σ pᵢ dA (xᵢ − com) = h · shear.
    let rhs = shear * h - (c - com.xy()) * normal;
    let Some(j_inv) = j.try_inverse() else { return f64::INFINITY };
    let g = j_inv * rhs;
    let p0 = load.norm() / area;
    p0 + sealed.iter().map(|p| g.dot(&(p - c))).fold(f64::NEG_INFINITY, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disk(center: Vector2<f64>, r: f64, n: usize) -> Vec<Vector2<f64>> {
        disk_samples(n).into_iter().map(|s| center + s * r).collect()
    }

    #[test]
    fn a_centred_grip_needs_the_load_over_the_sealed_area() {
        let pts: Vec<_> = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
            .iter()
            .flat_map(|&(x, y)| disk(Vector2::new(x * 0.018, y * 0.018), 0.004, 128))
            .collect();
        let da = std::f64::consts::PI * 0.004f64.powi(2) / 128.0;
        let load = Vector3::new(0.0, 0.0, 1.0);
        let p = peak_pressure(&pts, da, Vector3::new(0.0, 0.0, -0.00075), load);
        let expect = 1.0 / (4.0 * std::f64::consts::PI * 0.004f64.powi(2));
        assert!((p / expect - 1.0).abs() < 0.02, "{p} vs {expect}");
        // An off-centre load needs more.
        let p_off = peak_pressure(&pts, da, Vector3::new(0.01, 0.0, -0.00075), load);
        assert!(p_off > 1.3 * p, "{p_off} vs {p}");
    }
}
