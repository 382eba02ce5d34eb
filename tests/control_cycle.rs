//! The loading cycle's state machine against the real world: a pallet flowing in is clamped only
//! once it rests against the stopper, and a frame the camera cannot see ends the cycle with the
//! vacuum off and the pallet released.

use std::sync::OnceLock;

use celltwin::control::{Camera, ControlError, CycleFault, LoadCycle};
use celltwin::scenario::Scenario;
use celltwin::trial::{OutcomeClass, PipelineOptions, Twin};
use celltwin::port::{CameraId, CellIo, CommandError, GantryTarget, Observation, Station};
use celltwin::world::World;
use image::GrayImage;

fn twin() -> &'static Twin {
    static TWIN: OnceLock<Twin> = OnceLock::new();
    TWIN.get_or_init(|| Twin::new(&Scenario::default_embedded().unwrap(), PipelineOptions::default()).unwrap())
}

#[test]
fn a_pallet_flowing_in_is_clamped_at_rest_against_the_stopper_and_its_frame_placed() {
    let twin = twin();
    let mut world = World::for_trial(&twin.scenario, 7).unwrap();
    let (_, frame) = world.add_pallet(-0.2, Some(0)).unwrap();
    let run = twin.run_cycle(&mut world, 7, 0, frame.unwrap(), 0).unwrap();
    let r = &run.record.pipeline;
    let (seen, clamped) = (r.pallet_in_s.unwrap(), r.clamped_s.unwrap());
    eprintln!("photo-eye at {seen:.3} s, clamp at {clamped:.3} s, outcome {:?}", run.record.outcome);
    assert!(seen > 1.0, "the pallet started 200 mm upstream: the eye sees it after ~2.7 s, not at {seen}");
    assert!(clamped - seen >= twin.setup.config.pallet_settle_s - 1e-9);
    let x = world.truth().pallets[0].pose.translation.x * 1e3;
    assert!((x - twin.scenario.spec.layout.loading_station_mm[0]).abs() < 1.0, "pallet clamped at x = {x} mm");
    assert_eq!(run.record.outcome.class, OutcomeClass::Success, "{:?}", run.record.outcome);
}

/// The world's port with a camera that sees nothing.
struct BlindCell<'w> {
    world: &'w mut World,
}

impl CellIo for BlindCell<'_> {
    fn move_gantry(&mut self, target: GantryTarget) -> Result<(), CommandError> {
        self.world.port().move_gantry(target)
    }
    fn set_vacuum(&mut self, on: bool) {
        self.world.port().set_vacuum(on);
    }
    fn set_clamp(&mut self, station: Station, closed: bool) {
        self.world.port().set_clamp(station, closed);
    }
    fn set_stopper(&mut self, station: Station, up: bool) {
        self.world.port().set_stopper(station, up);
    }
    fn set_light(&mut self, on: bool) {
        self.world.port().set_light(on);
    }
    fn trigger_camera(&mut self, camera: CameraId) {
        self.world.port().trigger_camera(camera);
    }
    fn observe(&self) -> Observation {
        self.world.observe()
    }
}

impl Camera for BlindCell<'_> {
    fn capture(&mut self, camera: CameraId) -> Result<GrayImage, ControlError> {
        self.world.port().trigger_camera(camera);
        Ok(GrayImage::new(720, 540))
    }
}

#[test]
fn a_frame_the_camera_cannot_see_ends_the_cycle_not_located_with_the_vacuum_off_and_the_pallet_released() {
    let twin = twin();
    let mut world = World::for_trial(&twin.scenario, 3).unwrap();
    world.add_pallet(0.0, Some(0)).unwrap();
    let mut cell = BlindCell { world: &mut world };
    let mut cycle = LoadCycle::new(&twin.setup, 0, 0).unwrap();
    let mut clamped_seen = false;
    while !cycle.is_done() {
        cycle.step(&mut cell).unwrap();
        clamped_seen |= cell.observe().io.loading.clamped;
        cell.world.step();
        assert!(cell.world.time_s() < 10.0, "the cycle did not end");
    }
    let report = cycle.into_report();
    assert!(clamped_seen, "the pallet was clamped before the photo");
    assert!(matches!(report.fault, Some(CycleFault::NotLocated { .. })), "{:?}", report.fault);
    assert!(report.guidance.is_none());
    let io = cell.world.port().observe().io;
    assert!(!io.vacuum_on && !io.loading.clamped, "{io:?}");
}
