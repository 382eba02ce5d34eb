//! Ground truth, for `trial`, `metrics` and the renderer only: every body's pose and state, the
//! placed pose on the fixture, and the list of visual bodies with their poses.

use nalgebra::Isometry3;

use super::suction::SealState;
use super::{FrameId, PalletId, World, part, to_iso};
use crate::port::Station;

/// A frame resting within this height of the fixture's surface counts as placed, m.
const PLACED_HEIGHT_TOL_M: f64 = 5e-4;

/// The truth about one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameTruth {
    /// Which frame.
    pub id: FrameId,
    /// Index of its model in the scenario.
    pub model: usize,
    /// Its frame-local origin (outline centre, bottom face) in the cell frame.
    pub pose: Isometry3<f64>,
    /// Held by the suction head.
    pub held: bool,
    /// Its pose relative to the place fixture's frame (top-face centre), when it lies free on the
    /// fixture: what the placement is scored on.
    pub placed: Option<Isometry3<f64>>,
    /// The UR5 cell's bin (the part type's index) it lies in, when it lies free in one.
    pub in_bin: Option<usize>,
}

/// The truth about one pallet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PalletTruth {
    /// Which pallet.
    pub id: PalletId,
    /// Its bottom face's centre in the cell frame.
    pub pose: Isometry3<f64>,
    /// Linear speed in the cell frame, m/s.
    pub speed_m_s: f64,
    /// Held by a station's clamp.
    pub clamped: bool,
}

/// The world's ground truth at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// Simulated time, s.
    pub time_s: f64,
    /// The frames in the cell (those taken away are not listed).
    pub frames: Vec<FrameTruth>,
    /// The pallets in the cell.
    pub pallets: Vec<PalletTruth>,
    /// The gantry TCP's true pose (tip plane, z up; the head's R rotation about z).
    pub tcp: Isometry3<f64>,
    /// The suction head's tip plane (cups along −z): on the gantry it is the TCP; in a UR5 cell
    /// it hangs from tool0.
    pub suction_head: Isometry3<f64>,
    /// The suction head's seal and grip.
    pub seal: SealState,
    /// The place fixture's frame (top-face centre).
    pub fixture: Isometry3<f64>,
    /// The UR5's tool0 pose in the cell frame, if mounted.
    pub arm_tool0: Option<Isometry3<f64>>,
}

/// What a visual body is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VisualTag {
    /// The belt; pose: its surface's centre, x along the travel.
    Belt,
    /// The place fixture; pose: its top face's centre.
    Fixture,
    /// A station's stopper blade (listed while up); pose: the blade's centre.
    Stopper(Station),
    /// A pallet; pose: its bottom face's centre.
    Pallet(PalletId),
    /// A phone frame of scenario model `model`; pose: its frame-local origin.
    Frame {
        /// Which frame.
        id: FrameId,
        /// Its model's index in the scenario.
        model: usize,
    },
    /// The gantry's head carriage; pose: the TCP in the tip plane.
    GantryHead,
    /// The four-nozzle suction head (on the gantry, or on the UR5's tool0 in a UR5 cell); pose:
    /// its tip plane, cups along −z.
    SuctionHead,
    /// UR5 link `i` of `assets/ur5.urdf` (in file order); pose: the link's frame.
    Ur5Link(usize),
}

/// A visual body and its current pose in the cell frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisualPose {
    /// What it is.
    pub tag: VisualTag,
    /// Where it is.
    pub pose: Isometry3<f64>,
}

pub(super) fn collect(w: &World) -> Truth {
    let fixture = part::fixture_pose(&w.scenario.spec);
    let [fl, fw] = w.scenario.spec.pallet.pocket_mm.map(|v| v * 1e-3 / 2.0);
    let seal = w.suction.state();
    let frames = w
        .frames
        .iter()
        .enumerate()
        .filter(|(_, f)| !f.gone)
        .map(|(i, f)| {
            let pose = to_iso(w.phys.bodies[f.body].position());
            let held = seal.holding == Some(FrameId(i));
            let rel = fixture.inverse() * pose;
            let t = rel.translation.vector;
            let on = !held && t.z.abs() < PLACED_HEIGHT_TOL_M && t.x.abs() < fl && t.y.abs() < fw;
            let centre = pose * nalgebra::Point3::from(f.com_local);
            let in_bin = if held { None } else { w.bins.iter().position(|b| b.contains(&centre)) };
            FrameTruth { id: FrameId(i), model: f.model, pose, held, placed: on.then_some(rel), in_bin }
        })
        .collect();
    let clamped: Vec<usize> = w.stations.iter().filter_map(|s| s.clamped_pallet()).collect();
    let pallets = w
        .pallets
        .iter()
        .enumerate()
        .filter(|(_, p)| !p.gone)
        .map(|(i, p)| {
            let rb = &w.phys.bodies[p.body];
            PalletTruth { id: PalletId(i), pose: to_iso(rb.position()), speed_m_s: rb.linvel().length() as f64, clamped: clamped.contains(&i) }
        })
        .collect();
    Truth {
        time_s: w.time_s,
        frames,
        pallets,
        tcp: to_iso(w.phys.bodies[w.gantry.body].position()),
        suction_head: w.carrier(w.time_s).motion.pose,
        seal,
        fixture,
        arm_tool0: w.arm.as_ref().map(|a| a.tool0_pose(&w.phys)),
    }
}

pub(super) fn visual_poses(w: &World) -> Vec<VisualPose> {
    let mut out = vec![
        VisualPose { tag: VisualTag::Belt, pose: w.belt.frame },
        VisualPose { tag: VisualTag::Fixture, pose: part::fixture_pose(&w.scenario.spec) },
    ];
    for (s, dev) in [Station::Loading, Station::Unloading].into_iter().zip(&w.stations) {
        if dev.signals.stopper_up {
            out.push(VisualPose { tag: VisualTag::Stopper(s), pose: dev.blade });
        }
    }
    for (i, p) in w.pallets.iter().enumerate().filter(|(_, p)| !p.gone) {
        out.push(VisualPose { tag: VisualTag::Pallet(PalletId(i)), pose: to_iso(w.phys.bodies[p.body].position()) });
    }
    for (i, f) in w.frames.iter().enumerate().filter(|(_, f)| !f.gone) {
        out.push(VisualPose { tag: VisualTag::Frame { id: FrameId(i), model: f.model }, pose: to_iso(w.phys.bodies[f.body].position()) });
    }
    out.push(VisualPose { tag: VisualTag::GantryHead, pose: to_iso(w.phys.bodies[w.gantry.body].position()) });
    out.push(VisualPose { tag: VisualTag::SuctionHead, pose: w.carrier(w.time_s).motion.pose });
    if let Some(arm) = &w.arm {
        for (i, pose) in arm.link_poses(&w.phys).into_iter().enumerate() {
            out.push(VisualPose { tag: VisualTag::Ur5Link(i), pose });
        }
    }
    out
}
