//! The world's side of the pipeline's narrow interface ([`crate::port`]): commands in,
//! observations out. Nothing here returns a body pose: the port holds the world in a private
//! field and every method either issues a command or returns IO signals, encoder counts or the
//! time. Code handed a `&mut dyn CellIo` (or `&mut dyn ArmIo`) cannot reach the truth.

use super::World;
use crate::port::{ArmIo, ArmObservation, CameraId, CellIo, CommandError, GantryTarget, IoSignals, Observation, Station};

/// A camera trigger the pipeline issued; the trial renders it from the poses at `time_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraTrigger {
    /// Which camera.
    pub camera: CameraId,
    /// Simulated time of the exposure, s.
    pub time_s: f64,
    /// Whether the ring light was on.
    pub light_on: bool,
}

/// The port to a [`World`]: the only [`CellIo`] implementation. It borrows the world privately,
/// so pipeline code given a port (or a `&mut dyn CellIo`) has no path to a body pose:
///
/// ```compile_fail
/// fn pipeline(port: &mut celltwin::world::CellPort<'_>) {
///     let _truth = port.world.truth(); // error: field `world` is private
/// }
/// ```
pub struct CellPort<'w> {
    world: &'w mut World,
}

impl<'w> CellPort<'w> {
    pub(super) fn new(world: &'w mut World) -> Self {
        CellPort { world }
    }
}

fn station_index(s: Station) -> usize {
    match s {
        Station::Loading => 0,
        Station::Unloading => 1,
    }
}

impl CellIo for CellPort<'_> {
    fn move_gantry(&mut self, target: GantryTarget) -> Result<(), CommandError> {
        let w = &mut *self.world;
        w.gantry.command(target, w.time_s, &mut w.rng)
    }

    fn set_vacuum(&mut self, on: bool) {
        let w = &mut *self.world;
        w.suction.set_vacuum(&mut w.phys, &w.frames, on);
    }

    fn set_clamp(&mut self, station: Station, closed: bool) {
        let w = &mut *self.world;
        w.stations[station_index(station)].set_clamp(&mut w.phys, &w.pallets, closed);
    }

    fn set_stopper(&mut self, station: Station, up: bool) {
        let w = &mut *self.world;
        w.stations[station_index(station)].set_stopper(&mut w.phys, up);
    }

    fn set_light(&mut self, on: bool) {
        self.world.light_on = on;
    }

    fn trigger_camera(&mut self, camera: CameraId) {
        let w = &mut *self.world;
        w.camera_triggers.push(CameraTrigger { camera, time_s: w.time_s, light_on: w.light_on });
    }

    fn observe(&self) -> Observation {
        self.world.observe()
    }
}

impl ArmIo for CellPort<'_> {
    fn move_arm(&mut self, joints_rad: [f64; 6], duration_s: f64) -> Result<(), CommandError> {
        let now = self.world.time_s;
        self.world.arm.as_mut().ok_or(CommandError::NoArm)?.servo(joints_rad, duration_s, now)
    }

    fn set_suction(&mut self, on: bool) {
        let w = &mut *self.world;
        w.suction.set_vacuum(&mut w.phys, &w.frames, on);
    }

    fn observe_arm(&self) -> Result<ArmObservation, CommandError> {
        self.world.observe_arm()
    }
}

impl World {
    /// What the port's [`CellIo::observe`] reads: IO signals, encoder readings and the time —
    /// no pose. Offered on `&World` so adapters around the port need not cache it.
    pub fn observe(&self) -> Observation {
        let w = self;
        Observation {
            time_s: w.time_s,
            io: IoSignals {
                loading: w.stations[0].signals,
                unloading: w.stations[1].signals,
                vacuum_on: w.suction.vacuum_on,
                vacuum_ok: w.suction.switches(),
                light_on: w.light_on,
            },
            gantry: w.gantry.reading(w.time_s),
        }
    }

    /// What the port's [`ArmIo::observe_arm`] reads: the arm's encoders and the time.
    pub fn observe_arm(&self) -> Result<ArmObservation, CommandError> {
        let arm = self.arm.as_ref().ok_or(CommandError::NoArm)?;
        Ok(ArmObservation {
            time_s: self.time_s,
            joints_rad: arm.joint_positions(&self.phys),
            belt_counts: self.belt.encoder_counts(),
            vacuum_on: self.suction.vacuum_on,
            cup_sealed: self.suction.all_sealed(),
        })
    }
}
