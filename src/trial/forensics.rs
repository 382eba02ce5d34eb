//! Failure forensics from the truth: what physically happened to a trial's frame, stage by stage.
//!
//! A [`Recorder`] rides along a trial's cell and takes the truth at the moments that matter: the
//! exposure, the seal forming (the frame relative to the head, and every cup's disk point by point
//! over the true frame), the vacuum switched off (just before release, or at a pick that never
//! sealed), the head starting to lift away, and the cycle's end; after every world step it notes
//! which bodies touch the frame. [`Recorder::finish`] turns that into [`Forensics`]: the chain of
//! the frame's true poses, the place error split by the stage that added it, the contacts of each
//! stage, per cup the sealed fraction and where the leaking part of its disk lay (over which hole,
//! past the edge, or over material too far below the lip: a gap, the frame tilted), and one
//! [`Finding`] that names the physical cause and the stage of a failure.
//!
//! The place error's split (all in the fixture's frame, where the placement is scored, so that
//! the stages' shares add up to the place error): with E the pipeline's estimate of the frame
//! (the guidance's `frame_centre_mm`, `frame_yaw_deg`), H1 and H3 the commanded head poses at the
//! pick and the place, F the fixture, and true head poses H and frame poses X, the frame would
//! land at F⁻¹·H3·H1⁻¹·E (guidance: the controller's own arithmetic), F⁻¹·H3·H1⁻¹·X_exposure
//! (adding the vision's error), F⁻¹·H3·H_seal⁻¹·X_seal (adding what moved at the pick), and lands at
//! F⁻¹·X_before_release (carry), F⁻¹·X_lift (release) and F⁻¹·X_end (settle). Each stage's share
//! is the difference of consecutive ones.
//!
//! Only `trial` uses this: it reads the truth. The pipeline never sees it.

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{Isometry2, Isometry3, Point2, Point3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::OutcomeClass;
use crate::control::{CycleFault, CycleReport};
use crate::control::guidance::wrap_deg;
use crate::geom::P2;
use crate::scenario::{FrameModel, ScenarioFile};
use crate::world::{CupProbe, FrameId, NOZZLES, Toucher, World};

/// How far below a cup's lip the probe looks for the frame's surface, m.
const PROBE_REACH_M: f64 = 0.02;
/// A frame tilted by more than this does not lie flat, degrees.
const TILT_DEG: f64 = 0.05;

/// A stage of a trial, in the order the frame goes through them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// The frame in its pallet, before the photo.
    Arrival,
    /// The changeover plan (the grasp and its cup angle γ).
    Plan,
    /// The controller's guidance arithmetic from the estimate to the commanded poses.
    Guidance,
    /// The online vision's estimate of the frame's pose.
    Vision,
    /// From the photo to the seal: the head's position at the pick and what moved the frame.
    Pick,
    /// Held, from the seal to the vacuum switched off.
    Carry,
    /// From the vacuum switched off to the head lifting away.
    Release,
    /// From the head lifting away to the cycle's end.
    Settle,
}

impl Stage {
    /// The stage's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Arrival => "arrival",
            Stage::Plan => "plan",
            Stage::Guidance => "guidance",
            Stage::Vision => "vision",
            Stage::Pick => "pick",
            Stage::Carry => "carry",
            Stage::Release => "release",
            Stage::Settle => "settle",
        }
    }
}

/// The physical cause of a failure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cause {
    /// A cup's disk lay partly over a hole.
    CupOverHole,
    /// A cup's disk reached past the frame's edge.
    CupPastEdge,
    /// The frame did not lie flat: a cup's lip met a gap (e.g. resting on the pocket's rim).
    FrameTilted,
    /// A cup over material lay too far above it, the frame flat.
    SealGap,
    /// The vision's estimate was off by more than the tolerance allows.
    VisionError,
    /// The cups would have had to turn beyond their adjustment range.
    CupAngleRange,
    /// The frame lay beyond the placement play.
    BeyondPlay,
    /// The frame moved between the photo and the seal, or the head reached the pick off target.
    ShiftAtPick,
    /// The frame moved in the grip while carried (the head's accelerations, a weak seal).
    SlipInGrip,
    /// The held frame hit a body.
    CollisionWhileCarried,
    /// The seal broke while carried: the load exceeded what the sealed area holds.
    GripForce,
    /// The frame moved as it was let go.
    ReleaseMotion,
    /// The frame moved after the head left it.
    SettleMotion,
    /// The vision did not find the frame.
    NotLocated,
    /// A target lay beyond the gantry's travel.
    OutOfReach,
    /// The pallet's clamp did not close.
    Clamp,
    /// The truth shows nothing that explains the outcome.
    Unexplained,
}

impl Cause {
    /// The cause's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Cause::CupOverHole => "cup_over_hole",
            Cause::CupPastEdge => "cup_past_edge",
            Cause::FrameTilted => "frame_tilted",
            Cause::SealGap => "seal_gap",
            Cause::VisionError => "vision_error",
            Cause::CupAngleRange => "cup_angle_range",
            Cause::BeyondPlay => "beyond_play",
            Cause::ShiftAtPick => "shift_at_pick",
            Cause::SlipInGrip => "slip_in_grip",
            Cause::CollisionWhileCarried => "collision_while_carried",
            Cause::GripForce => "grip_force",
            Cause::ReleaseMotion => "release_motion",
            Cause::SettleMotion => "settle_motion",
            Cause::NotLocated => "not_located",
            Cause::OutOfReach => "out_of_reach",
            Cause::Clamp => "clamp",
            Cause::Unexplained => "unexplained",
        }
    }
}

/// A frame's true pose in the plane with its tilt, mm and degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FramePose {
    /// x, mm.
    pub x_mm: f64,
    /// y, mm.
    pub y_mm: f64,
    /// Rotation about z, degrees.
    pub yaw_deg: f64,
    /// Angle between the frame's normal and the reference's z, degrees (0: flat).
    pub tilt_deg: f64,
}

impl FramePose {
    fn of(p: &Isometry3<f64>) -> FramePose {
        let t = p.translation.vector;
        FramePose { x_mm: t.x * 1e3, y_mm: t.y * 1e3, yaw_deg: p.rotation.euler_angles().2.to_degrees(), tilt_deg: tilt_deg(p) }
    }
}

fn tilt_deg(p: &Isometry3<f64>) -> f64 {
    (p.rotation * Vector3::z()).angle(&Vector3::z()).to_degrees()
}

/// The chain of the frame's true poses through a trial.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseChain {
    /// In the cell at the online exposure.
    pub at_exposure: Option<FramePose>,
    /// Relative to the head (the TCP's tip plane) when the seal formed.
    pub in_head_at_seal: Option<FramePose>,
    /// Relative to the fixture just before the vacuum was switched off.
    pub before_release: Option<FramePose>,
    /// Relative to the fixture when the head began to lift away.
    pub at_lift: Option<FramePose>,
    /// Relative to the fixture when the cycle ended.
    pub settled: Option<FramePose>,
}

/// What one stage added to the place error (fixture frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StageShare {
    /// The stage.
    pub stage: Stage,
    /// Along the fixture's x, mm.
    pub x_mm: f64,
    /// Along its y, mm.
    pub y_mm: f64,
    /// In angle, degrees.
    pub yaw_deg: f64,
}

/// The bodies that touched the frame during one stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageContacts {
    /// The stage.
    pub stage: Stage,
    /// The bodies, by name.
    pub bodies: Vec<String>,
}

/// Where part of a cup's disk did not seal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "over", rename_all = "snake_case")]
pub enum LeakPlace {
    /// Over hole `index` of the frame model (`holes[index]`).
    Hole {
        /// The hole's index in the model.
        index: usize,
    },
    /// Past the frame's outline.
    Edge,
    /// Over material, but too far below the cup's lip (or facing away).
    Gap {
        /// The largest depth of the surface below the tip plane over the leaking part, mm.
        depth_mm: f64,
    },
}

/// A leaking part of a cup's disk.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Leak {
    /// Where.
    pub place: LeakPlace,
    /// Its share of the cup's disk, 0–1.
    pub fraction: f64,
}

/// One cup over the true frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CupForensics {
    /// Sealed fraction of its disk, 0–1.
    pub sealed_fraction: f64,
    /// Its centre in the frame model's coordinates (true), mm.
    pub centre_mm: [f64; 2],
    /// Smallest distance from its disk's edge to a hole's or the outline's edge on the true
    /// geometry, mm (negative: the disk overlaps).
    pub clearance_mm: f64,
    /// Where its disk leaked, largest share first.
    pub leaks: Vec<Leak>,
}

/// The cups over the frame at the pick: when the head first gripped it (the seal held it, its
/// switches closed or not), or when a pick that never gripped was given up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PickCups {
    /// Whether the head gripped the frame (the sealed area held it).
    pub sealed: bool,
    /// The cup's radius, mm.
    pub radius_mm: f64,
    /// The four cups, numbered as the vacuum switches.
    pub cups: Vec<CupForensics>,
    /// How far the cups sat on the frame from where the plan meant them, mm (largest over the
    /// cups): by the vision's estimate and by what moved at the pick.
    pub off_plan_mm: OffPlan,
}

/// How far the cups sat from where the plan meant them on the frame, mm.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct OffPlan {
    /// Through the vision's estimate (where the commanded pick puts them on the true frame at
    /// the exposure, against the plan).
    pub vision_mm: f64,
    /// Through the pick (where they were against where the commanded pick put them).
    pub pick_mm: f64,
    /// Both together.
    pub total_mm: f64,
    /// The smallest clearance of the cups where the plan meant them, on the true geometry, mm.
    pub planned_clearance_mm: f64,
}

/// The physical cause of a failure and the stage it arose in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Finding {
    /// The stage.
    pub stage: Stage,
    /// The cause.
    pub cause: Cause,
    /// In words, with the numbers.
    pub summary: String,
}

/// What the truth says happened to a trial's frame.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Forensics {
    /// The frame's true poses.
    pub chain: PoseChain,
    /// The place error split by stage (as far as the trial got), fixture frame.
    pub stages: Vec<StageShare>,
    /// The bodies that touched the frame, by stage (stages with none left out).
    pub contacts: Vec<StageContacts>,
    /// The cups over the frame at the pick.
    #[serde(default)]
    pub pick: Option<PickCups>,
    /// A failure's cause and stage (none on success).
    #[serde(default)]
    pub finding: Option<Finding>,
}

/// The head and the frame at one instant.
#[derive(Debug, Clone)]
struct Snapshot {
    head: Isometry3<f64>,
    frame: Isometry3<f64>,
}

/// Takes the truth along a trial (see the module's documentation).
#[derive(Debug)]
pub struct Recorder {
    frame: FrameId,
    stage: Stage,
    contacts: BTreeMap<Stage, BTreeSet<Toucher>>,
    exposure: Option<Isometry3<f64>>,
    seal: Option<(Snapshot, [CupProbe; NOZZLES])>,
    no_seal: Option<(Snapshot, [CupProbe; NOZZLES])>,
    before_release: Option<Snapshot>,
    at_lift: Option<Isometry3<f64>>,
    /// The stage in which a held frame was lost.
    dropped_in: Option<Stage>,
    vacuum_on: bool,
    holding: bool,
    /// Held, the frame has come free of everything it lay on.
    lifted_free: bool,
}

impl Recorder {
    /// A recorder for frame `frame`.
    pub fn new(frame: FrameId) -> Recorder {
        Recorder {
            frame,
            stage: Stage::Arrival,
            contacts: BTreeMap::new(),
            exposure: None,
            seal: None,
            no_seal: None,
            before_release: None,
            at_lift: None,
            dropped_in: None,
            vacuum_on: false,
            holding: false,
            lifted_free: false,
        }
    }

    fn snapshot(&self, world: &World) -> Option<Snapshot> {
        let truth = world.truth();
        let frame = truth.frames.iter().find(|f| f.id == self.frame)?.pose;
        Some(Snapshot { head: truth.suction_head, frame })
    }

    /// The online camera is exposed now.
    pub fn on_capture(&mut self, world: &World) {
        self.exposure = self.snapshot(world).map(|s| s.frame);
        self.stage = Stage::Pick;
    }

    /// The vacuum is about to be switched `on` (or off).
    pub fn on_vacuum(&mut self, world: &World, on: bool) {
        if !on && self.vacuum_on {
            if self.holding {
                self.before_release = self.snapshot(world);
                self.stage = Stage::Release;
            } else if self.seal.is_none()
                && let (Some(s), Some(probe)) = (self.snapshot(world), world.seal_probe(self.frame, PROBE_REACH_M))
            {
                self.no_seal = Some((s, probe));
            }
        }
        self.vacuum_on = on;
    }

    /// The gantry is about to be commanded.
    pub fn on_move(&mut self, world: &World) {
        if self.stage == Stage::Release && self.at_lift.is_none() {
            self.at_lift = self.snapshot(world).map(|s| s.frame);
            self.stage = Stage::Settle;
        }
    }

    /// The world has stepped.
    pub fn after_step(&mut self, world: &World) {
        let touching = world.frame_contacts(self.frame);
        // Held, the frame is still lifted off its pallet until it first touches nothing: those
        // contacts belong to the pick.
        self.lifted_free |= self.stage == Stage::Carry && touching.is_empty();
        let stage = if self.stage == Stage::Carry && !self.lifted_free { Stage::Pick } else { self.stage };
        if !touching.is_empty() {
            self.contacts.entry(stage).or_default().extend(touching);
        }
        let held = world.seal().holding == Some(self.frame);
        if held && !self.holding && self.seal.is_none() {
            if let (Some(s), Some(probe)) = (self.snapshot(world), world.seal_probe(self.frame, PROBE_REACH_M)) {
                self.seal = Some((s, probe));
            }
            self.stage = Stage::Carry;
        }
        if self.holding && !held && self.vacuum_on {
            self.dropped_in.get_or_insert(self.stage);
        }
        self.holding = held;
    }

    /// The forensics of the finished trial, with the world as the cycle left it.
    pub fn finish(self, world: &World, ctx: &Context) -> Forensics {
        let fixture = world.truth().fixture;
        let end = self.snapshot(world).map(|s| s.frame);
        let rel = |p: &Isometry3<f64>| FramePose::of(&(fixture.inverse() * p));
        let chain = PoseChain {
            at_exposure: self.exposure.as_ref().map(FramePose::of),
            in_head_at_seal: self.seal.as_ref().map(|(s, _)| FramePose::of(&(s.head.inverse() * s.frame))),
            before_release: self.before_release.as_ref().map(|s| rel(&s.frame)),
            at_lift: self.at_lift.as_ref().map(rel),
            settled: end.as_ref().map(rel),
        };
        let stages = self.stage_shares(ctx, &planar(&fixture), end.as_ref());
        let contacts = self.contacts.iter().map(|(&stage, bodies)| StageContacts { stage, bodies: bodies.iter().map(Toucher::name).collect() }).collect();
        let pick = self.pick_cups(ctx);
        let mut forensics = Forensics { chain, stages, contacts, pick, finding: None };
        forensics.finding = explain(&forensics, &self, ctx);
        forensics
    }

    /// The cumulative predicted placements, then their differences (see the module's docs).
    fn stage_shares(&self, ctx: &Context, fixture: &Isometry2<f64>, end: Option<&Isometry3<f64>>) -> Vec<StageShare> {
        let Some(g) = &ctx.report.guidance else { return Vec::new() };
        let estimate = planar_mm(g.frame_centre_mm, g.frame_yaw_deg);
        let h1 = planar_mm([g.p1.x_mm, g.p1.y_mm], g.p1.r_deg);
        let h3 = planar_mm([g.p3.x_mm, g.p3.y_mm], g.p3.r_deg);
        let at_fixture = |p: Isometry2<f64>| fixture.inverse() * p;
        let mut cumulative = vec![(Stage::Guidance, at_fixture(h3 * h1.inverse() * estimate))];
        if let Some(x) = &self.exposure {
            cumulative.push((Stage::Vision, at_fixture(h3 * h1.inverse() * planar(x))));
        }
        if let Some((s, _)) = &self.seal {
            cumulative.push((Stage::Pick, at_fixture(h3 * planar(&s.head).inverse() * planar(&s.frame))));
        }
        // A cycle that faulted let go where it was, not at the place.
        let released = self.before_release.as_ref().map(|s| s.frame).filter(|_| ctx.report.fault.is_none());
        for (stage, pose) in [(Stage::Carry, released.as_ref()), (Stage::Release, self.at_lift.as_ref()), (Stage::Settle, end)] {
            match pose {
                Some(p) if self.seal.is_some() && released.is_some() => cumulative.push((stage, at_fixture(planar(p)))),
                _ => break,
            }
        }
        let mut last: Isometry2<f64> = Isometry2::identity();
        cumulative
            .into_iter()
            .map(|(stage, c)| {
                let share = StageShare {
                    stage,
                    x_mm: (c.translation.x - last.translation.x) * 1e3,
                    y_mm: (c.translation.y - last.translation.y) * 1e3,
                    yaw_deg: wrap_deg((c.rotation.angle() - last.rotation.angle()).to_degrees()),
                };
                last = c;
                share
            })
            .collect()
    }

    /// The cups over the true frame at the seal (or at the pick given up), with where each leaked.
    fn pick_cups(&self, ctx: &Context) -> Option<PickCups> {
        let ((snap, probe), sealed) = match (&self.seal, &self.no_seal) {
            (Some(s), _) => (s, true),
            (None, Some(s)) => (s, false),
            (None, None) => return None,
        };
        let model = ctx.model;
        let radius = probe[0].radius_m;
        let head_to_frame = snap.frame.inverse() * snap.head;
        let on_frame = |p: [f64; 2]| {
            let q = head_to_frame * Point3::new(p[0], p[1], 0.0);
            P2::new(q.x, q.y)
        };
        let cups = probe
            .iter()
            .map(|cup| {
                let n = cup.samples.len().max(1) as f64;
                let mut holes: BTreeMap<usize, usize> = BTreeMap::new();
                let (mut edge, mut gap, mut deepest, mut sealed_n) = (0usize, 0usize, f64::NEG_INFINITY, 0usize);
                for s in &cup.samples {
                    if s.sealed {
                        sealed_n += 1;
                        continue;
                    }
                    let p = on_frame(s.at_m);
                    if !model.outline.contains(p) {
                        edge += 1;
                    } else if let Some(k) = model.holes.iter().position(|h| h.contains(p)) {
                        *holes.entry(k).or_default() += 1;
                    } else {
                        gap += 1;
                        deepest = deepest.max(s.depth_m.unwrap_or(PROBE_REACH_M));
                    }
                }
                let mut leaks: Vec<Leak> = holes.into_iter().map(|(index, k)| Leak { place: LeakPlace::Hole { index }, fraction: k as f64 / n }).collect();
                if edge > 0 {
                    leaks.push(Leak { place: LeakPlace::Edge, fraction: edge as f64 / n });
                }
                if gap > 0 {
                    leaks.push(Leak { place: LeakPlace::Gap { depth_mm: deepest * 1e3 }, fraction: gap as f64 / n });
                }
                leaks.sort_by(|a, b| b.fraction.total_cmp(&a.fraction));
                let c = on_frame(cup.centre_m);
                CupForensics { sealed_fraction: sealed_n as f64 / n, centre_mm: [c.x * 1e3, c.y * 1e3], clearance_mm: clearance(model, c, radius) * 1e3, leaks }
            })
            .collect();
        Some(PickCups { sealed, radius_mm: radius * 1e3, cups, off_plan_mm: self.off_plan(ctx, probe, snap) })
    }

    /// How far the cups sat from the plan on the frame (see [`OffPlan`]).
    fn off_plan(&self, ctx: &Context, probe: &[CupProbe; NOZZLES], snap: &Snapshot) -> OffPlan {
        let (Some(g), Some(exposure)) = (&ctx.report.guidance, &self.exposure) else { return OffPlan::default() };
        let h1 = planar_mm([g.p1.x_mm, g.p1.y_mm], g.p1.r_deg);
        let estimate = planar_mm(g.frame_centre_mm, g.frame_yaw_deg);
        let (aimed, actual) = (planar(exposure).inverse() * h1, planar(&snap.frame).inverse() * planar(&snap.head));
        let planned = estimate.inverse() * h1;
        let largest = |a: &Isometry2<f64>, b: &Isometry2<f64>| {
            probe.iter().map(|c| ((a * Point2::from(c.centre_m)) - (b * Point2::from(c.centre_m))).norm()).fold(0.0, f64::max) * 1e3
        };
        let planned_clearance_mm = probe.iter().map(|c| clearance(ctx.model, planned * Point2::from(c.centre_m), c.radius_m)).fold(f64::INFINITY, f64::min) * 1e3;
        OffPlan { vision_mm: largest(&aimed, &planned), pick_mm: largest(&actual, &aimed), total_mm: largest(&actual, &planned), planned_clearance_mm }
    }
}

/// What the forensics needs to know beyond the truth: the frame model, the cell's nominal specs,
/// what the controller did, the plan's cup angle and the outcome's class.
#[derive(Debug, Clone, Copy)]
pub struct Context<'a> {
    /// The frame model (its true geometry).
    pub model: &'a FrameModel,
    /// The scenario's specs.
    pub spec: &'a ScenarioFile,
    /// The cycle's report.
    pub report: &'a CycleReport,
    /// The plan's cup angle γ, degrees (image sense).
    pub gamma_deg: f64,
    /// How the trial was classified.
    pub class: OutcomeClass,
}

/// A 3D pose projected on the plane: translation x, y and the rotation about z.
fn planar(p: &Isometry3<f64>) -> Isometry2<f64> {
    Isometry2::new(Vector2::new(p.translation.x, p.translation.y), p.rotation.euler_angles().2)
}

/// A planar pose from mm and degrees.
fn planar_mm(xy_mm: [f64; 2], yaw_deg: f64) -> Isometry2<f64> {
    Isometry2::new(Vector2::new(xy_mm[0] * 1e-3, xy_mm[1] * 1e-3), yaw_deg.to_radians())
}

/// Distance from a cup disk (centre `c`, radius `r`, frame-local m) to the nearest hole or the
/// outline's edge (negative: the disk overlaps one).
fn clearance(model: &FrameModel, c: P2, r: f64) -> f64 {
    let edge = -model.outline.signed_distance(c);
    model.holes.iter().map(|h| h.signed_distance(c)).fold(edge, f64::min) - r
}

/// The finding of a failed trial from its forensics.
fn explain(f: &Forensics, rec: &Recorder, ctx: &Context) -> Option<Finding> {
    let finding = |stage, cause, summary: String| Some(Finding { stage, cause, summary: summary + &resting(f) });
    let g = ctx.report.guidance.as_ref();
    match ctx.class {
        OutcomeClass::Success => None,
        OutcomeClass::ClampFault => finding(Stage::Arrival, Cause::Clamp, "the pallet's clamp did not close".into()),
        OutcomeClass::OutOfReach => finding(Stage::Guidance, Cause::OutOfReach, "a target of the guidance lay beyond the gantry's travel".into()),
        OutcomeClass::NotLocated => finding(Stage::Vision, Cause::NotLocated, "the online vision did not find the frame".into()),
        OutcomeClass::RotationBeyondAdjustRange => explain_rotation(f, ctx),
        OutcomeClass::SlippedOrDropped => {
            if let Some(stage) = rec.dropped_in {
                let touched = bodies_in(f, stage);
                return if touched.is_empty() {
                    finding(stage, Cause::GripForce, format!("the seal broke during the {}: the load exceeded what the sealed area holds{}", stage.name(), sealed_at_pick(f)))
                } else {
                    finding(stage, Cause::CollisionWhileCarried, format!("the held frame hit {} during the {} and the seal broke", touched.join(", "), stage.name()))
                };
            }
            match &f.pick {
                Some(p) if matches!(ctx.report.fault, Some(CycleFault::NoSeal { .. })) => explain_no_seal(f, p),
                _ if g.is_some() && f.chain.before_release.is_some() => {
                    let s = f.chain.settled;
                    let at = s.map_or("is gone".to_string(), |s| format!("lies at ({:+.2}, {:+.2}) mm, {:+.2}° from the fixture, tilted {:.1}°", s.x_mm, s.y_mm, s.yaw_deg, s.tilt_deg));
                    let (stage, cause) = if f.chain.at_lift.is_some_and(|l| l.tilt_deg > 1.0 || l.x_mm.hypot(l.y_mm) > 5.0) { (Stage::Release, Cause::ReleaseMotion) } else { (Stage::Settle, Cause::SettleMotion) };
                    let touched = bodies_in(f, stage);
                    finding(stage, cause, format!("the frame {at}{}", if touched.is_empty() { String::new() } else { format!(", touching {}", touched.join(", ")) }))
                }
                _ => finding(Stage::Carry, Cause::Unexplained, "the frame was not held to the fixture, and the truth shows no broken seal".into()),
            }
        }
        OutcomeClass::PlacedOutOfTolerance => explain_misplacement(f, ctx),
    }
}

/// Whether the frame lay tilted at the exposure, on a pocket's rim or by more than a
/// frame settles by on a flat floor.
fn rests_tilted(f: &Forensics) -> bool {
    let on_rim = bodies_in(f, Stage::Arrival).iter().any(|b| b.contains("rim"));
    f.chain.at_exposure.is_some_and(|e| e.tilt_deg > if on_rim { TILT_DEG } else { 4.0 * TILT_DEG })
}

/// The frame's resting state at the exposure, when it did not lie flat, as a clause.
fn resting(f: &Forensics) -> String {
    match f.chain.at_exposure {
        Some(e) if e.tilt_deg > TILT_DEG => {
            let rims: Vec<String> = bodies_in(f, Stage::Arrival).into_iter().filter(|b| b.contains("rim")).collect();
            let on = if rims.is_empty() { String::new() } else { format!(" resting on {}", rims.join(" and ")) };
            format!("; at the exposure the frame lay tilted {:.2}°{on}", e.tilt_deg)
        }
        _ => String::new(),
    }
}

fn bodies_in(f: &Forensics, stage: Stage) -> Vec<String> {
    f.contacts.iter().find(|c| c.stage == stage).map(|c| c.bodies.clone()).unwrap_or_default()
}

fn sealed_at_pick(f: &Forensics) -> String {
    match &f.pick {
        Some(p) => format!(" (sealed at the pick: {})", p.cups.iter().map(|c| format!("{:.0} %", 100.0 * c.sealed_fraction)).collect::<Vec<_>>().join(", ")),
        None => String::new(),
    }
}

/// A leak's place in words.
pub fn leak_words(place: &LeakPlace) -> String {
    match place {
        LeakPlace::Hole { index } => format!("over holes[{index}]"),
        LeakPlace::Edge => "past the edge".into(),
        LeakPlace::Gap { depth_mm } => format!("over a gap (the surface {depth_mm:.2} mm below the lip)"),
    }
}

fn explain_no_seal(f: &Forensics, p: &PickCups) -> Option<Finding> {
    let (k, worst) = p.cups.iter().enumerate().min_by(|a, b| a.1.sealed_fraction.total_cmp(&b.1.sealed_fraction))?;
    let Some(leak) = worst.leaks.first() else {
        return Some(Finding { stage: Stage::Pick, cause: Cause::Unexplained, summary: "no cup leaked at the pick, yet a switch stayed open".into() });
    };
    let tilted = rests_tilted(f);
    let off = p.off_plan_mm;
    let (stage, cause) = match leak.place {
        LeakPlace::Gap { .. } if tilted => (Stage::Arrival, Cause::FrameTilted),
        LeakPlace::Gap { .. } => (Stage::Pick, Cause::SealGap),
        place => {
            let cause = if matches!(place, LeakPlace::Edge) { Cause::CupPastEdge } else { Cause::CupOverHole };
            let stage = if off.planned_clearance_mm < 0.0 {
                Stage::Plan
            } else if off.vision_mm >= off.pick_mm {
                Stage::Vision
            } else {
                Stage::Pick
            };
            (stage, cause)
        }
    };
    let details: Vec<String> = worst.leaks.iter().map(|l| format!("{:.0} % {}", 100.0 * l.fraction, leak_words(&l.place))).collect();
    let summary = format!(
        "cup {} sealed {:.0} % of its disk ({}); its disk {}; the cups sat {:.2} mm off the plan on the frame (vision {:.2} mm, pick {:.2} mm), where the plan's cups {}",
        k + 1,
        100.0 * worst.sealed_fraction,
        details.join(", "),
        clear_words(worst.clearance_mm),
        off.total_mm,
        off.vision_mm,
        off.pick_mm,
        clear_words(off.planned_clearance_mm)
    );
    Some(Finding { stage, cause, summary: summary + &resting(f) })
}

/// A clearance in words: how far clear of every hole and edge, or how far into one.
fn clear_words(clearance_mm: f64) -> String {
    if clearance_mm >= 0.0 { format!("lay {clearance_mm:.2} mm clear of every hole and edge") } else { format!("reached {:.2} mm into a hole or past the edge", -clearance_mm) }
}

fn explain_rotation(f: &Forensics, ctx: &Context) -> Option<Finding> {
    let g = ctx.report.guidance.as_ref()?;
    let range = ctx.spec.suction.adjust_range_deg;
    let play = ctx.spec.placement.angle_deg;
    // The cups' angle relative to the frame, robot sense: what the plan asks on top of the frame's yaw.
    let gamma = residue(g.cup_angle_deg - g.frame_yaw_deg);
    let true_yaw = f.chain.at_exposure.map_or(g.frame_yaw_deg, |e| e.yaw_deg);
    let needed = residue(true_yaw + gamma);
    let (stage, cause, why) = if needed.abs() <= range {
        (Stage::Vision, Cause::VisionError, format!("the frame truly needed {needed:+.2}°, within range: the vision's angle was {:+.2}° off", g.frame_yaw_deg - true_yaw))
    } else if true_yaw.abs() > play + 1e-6 {
        (Stage::Arrival, Cause::BeyondPlay, format!("the frame lay turned {true_yaw:+.2}° in its pocket, beyond the ±{play}° play"))
    } else {
        (Stage::Plan, Cause::CupAngleRange, format!("the plan turns the cups by γ = {gamma:+.2}° and leaves ±{:.2}° of the ±{range}° range for a ±{play}° play", (range - gamma.abs()).max(0.0)))
    };
    Some(Finding { stage, cause, summary: format!("the cups had to turn {:+.2}° (frame at {true_yaw:+.2}°): {why}", g.cup_angle_deg) + &resting(f) })
}

/// An angle reduced by quarter turns into (−45°, 45°], degrees.
fn residue(deg: f64) -> f64 {
    let r = deg.rem_euclid(90.0);
    if r > 45.0 { r - 90.0 } else { r }
}

fn explain_misplacement(f: &Forensics, ctx: &Context) -> Option<Finding> {
    let a = &ctx.spec.acceptance;
    let weight = |s: &StageShare| (s.x_mm.abs() / a.place_tolerance_mm).max(s.y_mm.abs() / a.place_tolerance_mm).max(s.yaw_deg.abs() / a.place_tolerance_deg);
    let worst = f.stages.iter().max_by(|a, b| weight(a).total_cmp(&weight(b)))?;
    let touched = bodies_in(f, worst.stage);
    let cause = match worst.stage {
        // The frame that came to rest on the rim carries its tilt through every stage after.
        _ if rests_tilted(f) => Cause::FrameTilted,
        Stage::Vision => Cause::VisionError,
        Stage::Pick => Cause::ShiftAtPick,
        Stage::Carry if touched.is_empty() => Cause::SlipInGrip,
        Stage::Carry => Cause::CollisionWhileCarried,
        Stage::Release => Cause::ReleaseMotion,
        Stage::Settle => Cause::SettleMotion,
        _ => Cause::Unexplained,
    };
    let shares: Vec<String> = f.stages.iter().map(|s| format!("{} {:+.2} mm, {:+.2} mm, {:+.3}°", s.stage.name(), s.x_mm, s.y_mm, s.yaw_deg)).collect();
    let contact = if touched.is_empty() { String::new() } else { format!(" while {} touched the frame", touched.join(", ")) };
    Some(Finding {
        stage: worst.stage,
        cause,
        summary: format!("the {} added the most ({:+.2} mm, {:+.2} mm, {:+.3}°){contact}; by stage: {}", worst.stage.name(), worst.x_mm, worst.y_mm, worst.yaw_deg, shares.join("; ")) + &resting(f),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn residues_fold_by_quarter_turns() {
        assert_eq!(residue(10.0), 10.0);
        assert!((residue(-13.7 - 4.0) + 17.7).abs() < 1e-12);
        assert!((residue(80.0) + 10.0).abs() < 1e-12);
        assert!((residue(-100.0) + 10.0).abs() < 1e-12);
    }
}
