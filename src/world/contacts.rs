//! Which bodies touch a frame, from the narrow phase's contact manifolds (truth, for `trial`'s
//! forensics): the belt, the place fixture, a pallet's pocket floor or one of its four rims, a
//! stopper blade, another frame.

use rapier3d::prelude::*;

use crate::port::Station;
use super::{FrameId, PalletId, World};

/// Contact points closer than this count as touching, m (the solver's contacts start a little
/// before the surfaces meet).
const TOUCH_M: f64 = 1e-4;

/// One of a pallet pocket's four rims, by the side of the pocket it bounds (pallet frame: x along
/// the pallet's length).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum RimSide {
    /// The rim along the −y side.
    MinusY,
    /// The rim across the −x end.
    MinusX,
    /// The rim along the +y side.
    PlusY,
    /// The rim across the +x end.
    PlusX,
}

impl RimSide {
    /// The side's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            RimSide::MinusY => "−y side",
            RimSide::MinusX => "−x end",
            RimSide::PlusY => "+y side",
            RimSide::PlusX => "+x end",
        }
    }
}

/// A body that touches a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Toucher {
    /// The conveyor belt.
    Belt,
    /// The place fixture's plate.
    Fixture,
    /// A pallet's pocket floor.
    PocketFloor(PalletId),
    /// One of a pallet pocket's rims.
    PocketRim(PalletId, RimSide),
    /// A station's stopper blade.
    Stopper(Station),
    /// Another frame.
    Frame(FrameId),
    /// Anything else (an arm link).
    Other,
}

impl Toucher {
    /// The body's name in reports, e.g. `pallet 0 rim (+x end)`.
    pub fn name(&self) -> String {
        match self {
            Toucher::Belt => "belt".into(),
            Toucher::Fixture => "place fixture".into(),
            Toucher::PocketFloor(p) => format!("pallet {} pocket floor", p.0),
            Toucher::PocketRim(p, side) => format!("pallet {} rim ({})", p.0, side.name()),
            Toucher::Stopper(s) => format!("{s:?} stopper").to_lowercase(),
            Toucher::Frame(f) => format!("frame {}", f.0),
            Toucher::Other => "another body".into(),
        }
    }
}

impl World {
    /// The bodies touching frame `id` now, sorted, each once (empty for a frame taken away or
    /// one this world never gave out).
    pub fn frame_contacts(&self, id: FrameId) -> Vec<Toucher> {
        let Some(frame) = self.frames.get(id.0).filter(|f| !f.gone) else { return Vec::new() };
        let mut out = Vec::new();
        for pair in self.phys.narrow_phase.contact_pairs_with(frame.collider) {
            let PairContacts::Rigid(rigid) = &pair.contacts else { continue };
            let frame_first = pair.collider1 == frame.collider;
            let other = if frame_first { pair.collider2 } else { pair.collider1 };
            for m in rigid.manifolds.iter().filter(|m| m.points.iter().any(|p| f64::from(p.dist) <= TOUCH_M)) {
                out.push(self.toucher(other, if frame_first { m.subshape2 } else { m.subshape1 }));
            }
        }
        out.sort();
        out.dedup();
        out
    }

    /// What collider `co` (its part `subshape`, for a pallet's compound) is.
    fn toucher(&self, co: ColliderHandle, subshape: u32) -> Toucher {
        if co == self.belt.collider {
            return Toucher::Belt;
        }
        if Some(co) == self.fixture {
            return Toucher::Fixture;
        }
        if let Some(i) = self.pallets.iter().position(|p| p.collider == co) {
            let rims = [RimSide::MinusY, RimSide::MinusX, RimSide::PlusY, RimSide::PlusX];
            return match subshape {
                0 => Toucher::PocketFloor(PalletId(i)),
                k => rims.get(k as usize - 1).map_or(Toucher::Other, |&side| Toucher::PocketRim(PalletId(i), side)),
            };
        }
        if let Some(i) = self.frames.iter().position(|f| f.collider == co) {
            return Toucher::Frame(FrameId(i));
        }
        for (station, dev) in [Station::Loading, Station::Unloading].into_iter().zip(&self.stations) {
            if dev.stopper == co {
                return Toucher::Stopper(station);
            }
        }
        Toucher::Other
    }
}
